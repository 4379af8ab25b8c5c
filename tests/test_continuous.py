"""Continuous planner (planner/continuous.py): kinematic oracles, the tray, simple-fold stacks."""

import math

import numpy as np
import pytest

from helpers import tray4
from planner.collision import motion_penetration
from planner.continuous import (
    closure_error,
    continuous_plan,
    folded_line_groups,
    pattern_linkage,
    rigid_unfold,
    simple_fold_design,
    star_linkage,
)
from planner.design import Crease, Design
from planner.errors import PlanningError
from planner.folded_state import folded_state, vertex_closure
from planner.samples import load_sample, sample_names


# ------------------------------------------------------------------ degree-4 vertex laws
def _sectors(rng):
    a = rng.uniform(0.15, 1.45)
    b = rng.uniform(0.15, 1.45)
    if abs(a - b) < 0.05:
        b = a + 0.1
    return a, b


@pytest.mark.parametrize("seed", range(6))
def test_degree4_mode_I_tan_law(seed):
    """docs/design.md §3.2: sectors (α, β, π−α, π−β); mode I ρ3 = ρ1, ρ4 = −ρ2, tan(ρ2/2) = −p tan(ρ1/2)."""
    rng = np.random.default_rng(seed)
    a, b = _sectors(rng)
    link = star_linkage(np.degrees([a, b, math.pi - a, math.pi - b]))
    p = math.cos((a + b) / 2) / math.cos((a - b) / 2)
    r1 = rng.uniform(0.5, 2.9) * rng.choice([-1, 1])
    r2 = 2 * math.atan(-p * math.tan(r1 / 2))
    path = rigid_unfold(link, np.array([r1, r2, r1, -r2]))
    A = path.fold_angles
    assert path.reached_flat and np.all(A[-1] == 0)
    assert len(A) > 20
    assert np.abs(np.tan(A[:, 1] / 2) + p * np.tan(A[:, 0] / 2)).max() < 1e-6
    assert np.abs(A[:, 2] - A[:, 0]).max() < 1e-6
    assert np.abs(A[:, 3] + A[:, 1]).max() < 1e-6
    assert max(closure_error(link, r).max() for r in A) < 1e-8
    assert np.degrees(np.abs(np.diff(A, axis=0))).max() < 3.0


@pytest.mark.parametrize("seed", range(6))
def test_degree4_mode_II_tan_law(seed):
    """Mode II: ρ3 = −ρ1, ρ4 = ρ2, tan(ρ1/2) = q tan(ρ2/2), q = sin((α−β)/2)/sin((α+β)/2)."""
    rng = np.random.default_rng(100 + seed)
    a, b = _sectors(rng)
    link = star_linkage(np.degrees([a, b, math.pi - a, math.pi - b]))
    q = math.sin((a - b) / 2) / math.sin((a + b) / 2)
    r2 = rng.uniform(0.5, 2.9) * rng.choice([-1, 1])
    r1 = 2 * math.atan(q * math.tan(r2 / 2))
    path = rigid_unfold(link, np.array([r1, r2, -r1, r2]))
    A = path.fold_angles
    assert path.reached_flat
    assert np.abs(np.tan(A[:, 0] / 2) - q * np.tan(A[:, 1] / 2)).max() < 1e-6
    assert np.abs(A[:, 2] + A[:, 0]).max() < 1e-6
    assert np.abs(A[:, 3] - A[:, 1]).max() < 1e-6


def test_box_pleat_degree4_reference():
    """α = 45°, β = 90°: ρ1 = 90° gives (90, −45, 90, 45), and the flow keeps p = √2 − 1."""
    link = star_linkage([45, 90, 135, 90])
    rho = np.radians([90, -45, 90, 45])
    assert closure_error(link, rho).max() < 1e-14
    A = rigid_unfold(link, rho).fold_angles
    assert np.abs(np.tan(A[:, 1] / 2) + (math.sqrt(2) - 1) * np.tan(A[:, 0] / 2)).max() < 1e-6


def _miura(n=4, shift=0.6, h=1.0):
    """An n × n grid of Miura-ori vertices: straight rows y = j·h, zigzag columns offset by ``shift``."""
    idx = lambda i, j: i * n + j  # noqa: E731
    xy = np.array([[i + (j % 2) * shift, j * h] for i in range(n) for j in range(n)], float)
    ev, kind = [], []
    for i in range(n):
        for j in range(n):
            if i + 1 < n:
                ev.append((idx(i, j), idx(i + 1, j)))
                kind.append(("straight", i, j))
            if j + 1 < n:
                ev.append((idx(i, j), idx(i, j + 1)))
                kind.append(("zigzag", i, j))
    interior = [idx(i, j) for i in range(1, n - 1) for j in range(1, n - 1)]
    boundary = [
        (k == "zigzag" and i in (0, n - 1)) or (k == "straight" and j in (0, n - 1)) for k, i, j in kind
    ]
    return xy, np.array(ev), kind, interior, np.array(boundary)


def test_miura_cell_follows_its_law():
    """Miura-ori (α = β): |tan(ρ_straight/2)| = cos α |tan(ρ_zigzag/2)| at every vertex, every sample."""
    xy, ev, kind, interior, boundary = _miura()
    link = pattern_linkage(xy, ev, interior)
    alpha = math.atan2(1.0, 0.6)  # sector between a straight crease and a zigzag crease
    rz = 2.4
    rs = 2 * math.atan(math.cos(alpha) * math.tan(rz / 2))
    rho = np.array(
        [rz * (-1) ** i if k == "zigzag" else -rs * (-1) ** (i + j) for k, i, j in kind], float
    )
    rho[boundary] = 0.0
    assert closure_error(link, rho).max() < 1e-12
    A = rigid_unfold(link, rho).fold_angles
    z = np.array([k == "zigzag" for k, _, _ in kind]) & ~boundary
    s = np.array([k == "straight" for k, _, _ in kind]) & ~boundary
    tz, ts = np.abs(np.tan(A[:, z] / 2)), np.abs(np.tan(A[:, s] / 2))
    assert np.ptp(tz, axis=1).max() < 1e-6 and np.ptp(ts, axis=1).max() < 1e-6
    assert np.abs(ts - math.cos(alpha) * tz[:, :1]).max() < 1e-6
    assert np.all(A[-1] == 0) and len(A) > 50


# ------------------------------------------------------------------ the tray
def _interp(motion, edge, value, others):
    """Angles of ``others`` where ``edge`` passes ``value`` (linear between bracketing samples)."""
    a = motion.fold_angles[:, edge]
    k = int(np.flatnonzero((a[:-1] - value) * (a[1:] - value) <= 0)[0])
    t = (value - a[k]) / (a[k + 1] - a[k])
    return [(1 - t) * motion.fold_angles[k, e] + t * motion.fold_angles[k + 1, e] for e in others]


@pytest.mark.parametrize("branch", ["inside", "outside"])
def test_tray_unfolds_on_its_branch(branch):
    d = tray4(branch)
    m = continuous_plan(d)
    s = d.sheet
    wall = s.edge_at((1, 1), (2, 1))
    side, diag, other = s.edge_at((0, 1), (1, 1)), s.edge_at((0, 0), (1, 1)), s.edge_at((1, 0), (1, 1))
    A = m.fold_angles
    assert np.all(A[0] == 0) and np.array_equal(A[-1], d.fold_angles)
    assert m.closure.max() <= 1e-8
    sign = 1 if branch == "inside" else -1
    # the diagonal keeps the sign it was given all the way (it never wraps through ±180°)
    assert np.all(sign * A[1:, diag] < 0)
    got = _interp(m, wall, 60.0, [side, diag, other])
    want = [108.7, -120.0, 108.7] if branch == "inside" else [-26.9, 120.0, -26.9]
    assert np.allclose(got, want, atol=0.1), got
    assert motion_penetration(m) is None


def _tall_box(flaps):
    """6 × 6 box: base [2,4]² (2 wide), walls 2 high, corner flaps 2 high (docs/design.md §3.2 (d))."""
    sign = 1 if flaps == "inside" else -1
    base = [((2, 2), (4, 2)), ((4, 2), (4, 4)), ((2, 4), (4, 4)), ((2, 2), (2, 4))]
    d = Design.from_creases("tall box", 6, 6, [Crease(p, q, 90) for p, q in base])
    c = Design.from_creases(
        "corner", 6, 6,
        [Crease((0, 2), (2, 2), 90), Crease((0, 0), (2, 2), -180 * sign), Crease((2, 0), (2, 2), 180 * sign)],
    )
    a = d.fold_angles + c.fold_angles
    for r in ("r90", "r180", "r270"):
        a = a + c.oriented(r).fold_angles
    return d.with_angles(a)


def test_tall_box_flaps_inside_are_refused_outside_fold():
    inside, outside = _tall_box("inside"), _tall_box("outside")
    assert folded_state(inside).max_closure < 1e-12 and folded_state(outside).max_closure < 1e-12
    with pytest.raises(PlanningError, match="cannot unfold.*would cross tile.*sampling fallback.*supply a folding motion"):
        continuous_plan(inside, time_limit=2.0)
    m = continuous_plan(outside)
    assert np.array_equal(m.fold_angles[-1], outside.fold_angles)


# ------------------------------------------------------------------ simple-fold stacks
STACKS = [
    (4, [("x", 2, 180), ("y", 2, -180), ("x", 1, 90)]),
    (4, [("d", 0, 180), ("x", 2, 180), ("y", 2, 90)]),
    (8, [("x", 4, 180), ("y", 4, 180), ("d", 0, 180), ("x", 2, 90)]),
    (8, [("y", 4, -180), ("x", 4, 180), ("x", 2, -180), ("y", 2, 90)]),
    (8, [("a", 8, 180), ("x", 4, 180), ("y", 2, 90)]),
    (12, [("x", 6, 180), ("y", 6, -180), ("x", 3, 180), ("y", 3, 90)]),
    (16, [("x", 8, 180), ("y", 8, -180), ("x", 4, 180), ("y", 4, 90)]),
]


@pytest.mark.parametrize("n,folds", STACKS, ids=[f"{n}x{n}-{len(f)}folds" for n, f in STACKS])
def test_simple_fold_stacks_unfold(n, folds):
    d = simple_fold_design("stack", n, n, folds)
    assert folded_state(d).max_closure < 1e-9
    m = continuous_plan(d, check_penetration=False)
    A = m.fold_angles
    assert np.all(A[0] == 0) and np.array_equal(A[-1], d.fold_angles)
    assert np.abs(A).max() <= 180.0
    assert np.abs(np.diff(A, axis=0)).max() <= 3.0
    assert np.all(np.diff(m.times) >= 0) and m.times[0] == 0 and m.times[-1] == 1
    closure = [vertex_closure(d.sheet, np.radians(a)).max() for a in A]
    assert max(closure) <= 1e-8
    # only the design's creases ever move
    moving = np.flatnonzero(np.abs(A).max(axis=0) > 0)
    assert set(moving) <= set(d.creases)
    assert motion_penetration(m) is None


@pytest.mark.parametrize("name", sample_names())
def test_every_sample_unfolds(name):
    d = load_sample(name)
    m = continuous_plan(d)  # checks penetration along the whole motion itself
    assert np.all(m.fold_angles[0] == 0) and np.array_equal(m.fold_angles[-1], d.fold_angles)
    assert m.closure.max() <= 1e-8
    assert np.abs(m.fold_angles).max() <= 180.0
    assert np.abs(np.diff(m.fold_angles, axis=0)).max() <= 3.0


def test_flipped_180_sign_is_reported_unreachable():
    """Fold in half, then in half again with the same valley on both layers: it closes, but
    Maekawa fails at the centre and no penetration-free motion reaches it."""
    d = simple_fold_design("quarter", 4, 4, [("x", 2, 180), ("y", 2, 180)])
    s = d.sheet
    a = d.fold_angles.copy()
    for i in range(4):
        a[s.edge_at((i, 2), (i + 1, 2))] = 180.0
    bad = d.with_angles(a)
    assert folded_state(bad).max_closure < 1e-9
    with pytest.raises(PlanningError) as err:
        continuous_plan(bad, time_limit=2.0)
    msg = str(err.value)
    assert "cannot unfold" in msg and "(2,2)" in msg
    assert err.value.configuration.shape == (s.num_edges,)


def test_flipped_sign_on_one_straight_crease_is_caught():
    """One hinge of a straight half fold flipped to −180°: it still closes (Rot(π) = Rot(−π)) but
    the two hinges meeting at (2,1) must stay equal, so no motion within ±180° reaches it."""
    d = simple_fold_design("half", 4, 4, [("x", 2, 180)])
    a = d.fold_angles.copy()
    a[d.sheet.edge_at((2, 0), (2, 1))] = -180.0
    bad = d.with_angles(a)
    assert folded_state(bad).max_closure < 1e-9
    with pytest.raises(PlanningError, match=r"cannot unfold.*\(2,1\)"):
        continuous_plan(bad, time_limit=2.0)


def _random_stack(rng, n):
    while True:
        k = int(rng.integers(2, 5))
        folds = [
            (str(rng.choice(list("xyda"))), int(rng.integers(-n, 2 * n + 1)), (90 if i == k - 1 else 180) * int(rng.choice([-1, 1])))
            for i in range(k)
        ]
        try:
            return simple_fold_design("random", n, n, folds)
        except ValueError:
            continue


@pytest.mark.parametrize("seed", range(8))
def test_random_simple_fold_stacks_unfold(seed):
    rng = np.random.default_rng(1000 + seed)
    d = _random_stack(rng, 4 if seed % 2 else 8)
    m = continuous_plan(d)  # raises if stuck, wrapped or penetrating
    assert np.array_equal(m.fold_angles[-1], d.fold_angles) and np.all(m.fold_angles[0] == 0)
    assert m.closure.max() <= 1e-8


def test_open_design_is_refused():
    d = Design.from_creases("bad", 2, 2, [Crease((1, 1), (2, 1), 90)])
    with pytest.raises(PlanningError, match="does not close"):
        continuous_plan(d)


def test_flat_design_and_progress():
    d = Design.from_creases("flat", 2, 2, [])
    m = continuous_plan(d)
    assert m.num_samples >= 1 and np.all(m.fold_angles == 0)
    seen = []
    d = simple_fold_design("half", 4, 4, [("x", 2, 90)])
    m = continuous_plan(d, progress=seen.append)
    assert seen and seen[-1] == 1.0 and all(b >= a for a, b in zip(seen, seen[1:]))
    assert m.info["steps"] > 0 and m.info["wall_time_s"] > 0 and "strategy" in m.info


def test_folded_line_groups_of_a_stack():
    d = simple_fold_design("s", 8, 8, [("x", 4, 180), ("y", 4, 180), ("d", 0, 180)])
    groups = folded_line_groups(d, np.radians(d.fold_angles), d.creases)
    # the x = 4 and y = 4 creases land on one line after the diagonal fold; the diagonals on another
    assert sorted(len(g) for g in groups) == [16, 16]
    assert sum(len(g) for g in groups) == len(d.creases)


def test_min_norm_solve_matches_the_pseudoinverse():
    """The corrector's ``C⁺ b`` (regularised normal equations, LAPACK) on rank-deficient
    systems, dense and sparse, against numpy's SVD pseudoinverse; empty systems too."""
    import scipy.sparse as sp

    from planner.continuous import _System

    rng = np.random.default_rng(5)
    for rows, cols, rank in [(12, 8, 5), (30, 40, 20), (9, 9, 9), (24, 6, 3)]:
        C = rng.normal(size=(rows, rank)) @ rng.normal(size=(rank, cols))
        b = C @ rng.normal(size=cols)  # consistent right-hand side, as in the corrector
        want = np.linalg.pinv(C) @ b
        for M in (C, sp.csr_matrix(C)):
            got = _System.min_norm(M, b)
            assert np.abs(got - want).max() <= 1e-8 * (1 + np.abs(want).max())
    assert _System.min_norm(np.zeros((0, 4)), np.zeros(0)).shape == (4,)


# ------------------------------------------------------------------ the sampling fallback
def test_sampling_fallback_solves_what_the_unfolding_cannot():
    """With releases disabled the unfolding holds the ±180° fold for ever and fails; the
    RRT-Connect fallback finds a motion that the project's validator accepts."""
    from planner.user_motion import validate_motion

    d = simple_fold_design("half", 4, 4, [("x", 2, 180)])
    with pytest.raises(PlanningError, match="not released"):
        continuous_plan(d, release=False, fallback=False)
    m = continuous_plan(d, release=False, time_limit=20.0)
    assert m.info["method"] == "sampling" and "not released" in m.info["unfolding_failure"]
    assert np.all(m.fold_angles[0] == 0) and np.array_equal(m.fold_angles[-1], d.fold_angles)
    assert m.closure.max() <= 1e-8 and np.abs(m.fold_angles).max() <= 180.0
    assert np.abs(np.diff(m.fold_angles, axis=0)).max() <= 3.0 + 1e-9
    validate_motion(d, m.times, m.fold_angles)
    assert continuous_plan(d).info["method"] == "unfolding"


def test_both_failing_says_what_was_reached_and_suggests_a_motion():
    d = simple_fold_design("quarter", 4, 4, [("x", 2, 180), ("y", 2, 180)])
    s = d.sheet
    a = d.fold_angles.copy()
    for i in range(4):
        a[s.edge_at((i, 2), (i + 1, 2))] = 180.0
    with pytest.raises(PlanningError) as err:
        continuous_plan(d.with_angles(a), time_limit=1.0)
    msg = str(err.value)
    assert "cannot unfold" in msg and "reached" in msg and "blocking vertices" in msg
    assert "sampling fallback (RRT-Connect" in msg and "supply a folding motion" in msg
    assert err.value.configuration.shape == (s.num_edges,)


# ------------------------------------------------------------------ fast paths = reference paths
def _random_states(rng, linkage, creases, k):
    """Angles of every kind the planner meets: anywhere, near 0 (nearly closed stars) and at ±π."""
    out = []
    for i in range(k):
        rho = np.zeros(linkage.num_edges)
        kind = i % 3
        if kind == 0:
            rho[creases] = rng.uniform(-math.pi, math.pi, len(creases))
        elif kind == 1:
            rho[creases] = rng.normal(scale=1e-3, size=len(creases))
        else:
            rho[creases] = rng.choice([-math.pi, 0.0, math.pi], len(creases)) + rng.normal(scale=1e-6, size=len(creases))
        out.append(rho)
    return out


def test_fused_kernel_equals_closure_terms():
    """The per-step kernel (closure products, crease directions, residual), the index-planned
    constraint matrix and the short log map give the reference functions' numbers: products
    and directions bit for bit, on sheets, single stars and a Miura pattern."""
    from planner.continuous import _log_vee_fast, _System, closure_terms, log_vee, sheet_linkage

    rng = np.random.default_rng(11)
    cases = [(sheet_linkage(load_sample(n).sheet), load_sample(n).creases) for n in ("tray", "boat", "cup")]
    cases.append((star_linkage([45, 90, 45, 45, 45, 45, 22.5, 22.5]), np.arange(8)))
    xy, ev, _, inner, _ = _miura()
    cases.append((pattern_linkage(xy, ev, inner), np.arange(len(ev))))
    for linkage, creases in cases:
        system = _System(linkage, creases)
        for rho in _random_states(rng, linkage, creases, 9):
            F0, W0 = closure_terms(system.compact, rho)
            F, Wk, err = system.kernel(rho)
            assert np.array_equal(F, F0) and np.array_equal(Wk.transpose(1, 0, 2), W0)
            assert math.isclose(err, np.linalg.norm(F0 - np.eye(3), axis=(1, 2)).max(), rel_tol=1e-12, abs_tol=1e-300)
            F1, W1 = system.terms(rho)
            assert np.array_equal(F1, F0) and np.array_equal(W1, W0)
            free = rng.choice(creases, max(1, len(creases) // 2), replace=False)
            col_of = np.full(linkage.num_edges, -1)
            col_of[free] = np.arange(len(free))
            assert np.array_equal(system.build(Wk, system.plan(free)), system.matrix(W0, col_of, len(free)))
            assert np.array_equal(_log_vee_fast(F0), log_vee(F0))


def test_sparse_plan_equals_the_sparse_matrix():
    from planner.continuous import _System, sheet_linkage

    d = simple_fold_design("s", 16, 16, [("x", 8, 180), ("y", 8, 180), ("x", 4, 90)])
    linkage = sheet_linkage(d.sheet)
    system = _System(linkage, d.creases)
    system.DENSE_LIMIT = 0  # force the sparse branch
    rng = np.random.default_rng(2)
    for rho in _random_states(rng, linkage, d.creases, 3):
        F, Wk, _ = system.kernel(rho)
        free = d.creases[rng.random(len(d.creases)) < 0.7]
        col_of = np.full(linkage.num_edges, -1)
        col_of[free] = np.arange(len(free))
        system._plans.clear()
        got = system.build(Wk, system.plan(free))
        want = system.matrix(Wk.transpose(1, 0, 2), col_of, len(free))
        assert (got != want).nnz == 0


@pytest.mark.parametrize("name", ["tray", "airplane", "stack"])
def test_fast_path_plans_the_reference_motion(name, monkeypatch):
    """Whole plans on the fused kernels equal the plans on the reference functions
    (closure_terms, matrix, log_vee) to round-off, and pass the user-motion validator."""
    import planner.continuous as continuous
    from planner.user_motion import validate_motion

    d = (
        simple_fold_design("s", 8, 8, [("x", 4, 180), ("y", 4, 180), ("d", 0, 180), ("x", 2, 90)])
        if name == "stack"
        else load_sample(name)
    )
    fast = continuous_plan(d, check_penetration=False)
    monkeypatch.setattr(continuous, "_REFERENCE", True)
    ref = continuous_plan(d, check_penetration=False)
    assert fast.fold_angles.shape == ref.fold_angles.shape
    assert np.abs(fast.fold_angles - ref.fold_angles).max() <= 1e-9
    validate_motion(d, fast.times, fast.fold_angles)


def test_box_corner_lines_of_several_folds_come_after_all_held():
    """At the cup's box corners a folded line joining one corner crease to creases of other
    folds (coincident images) is tried after the corner creases and all held creases: the cup
    unfolds without backtracking, to a motion the validator accepts."""
    from planner.continuous import _several_folds
    from planner.user_motion import validate_motion

    d = load_sample("cup")
    s = d.sheet
    one = np.array([s.edge_at((0, 1), (1, 1)), s.edge_at((1, 1), (2, 1))])
    two = np.array([s.edge_at((0, 1), (1, 1)), s.edge_at((5, 3), (6, 3))])
    assert not _several_folds(s, one) and _several_folds(s, two)
    m = continuous_plan(d, check_penetration=False)
    assert m.info["backtracks"] == 0 and m.info["method"] == "unfolding"
    validate_motion(d, m.times, m.fold_angles)


def test_pieces_equal_scipy_components():
    """The union–find on facets that cuts the sheet along held creases gives scipy's
    connected components of the tile graph, count and labels."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    from planner.continuous import _pieces

    rng = np.random.default_rng(4)
    for name in ("tray", "boat", "cup"):
        d = load_sample(name)
        s = d.sheet
        h, ef = s.hinges, s.edges_faces
        for _ in range(12):
            cut = d.creases[rng.random(len(d.creases)) < rng.random()]
            keep = h[~np.isin(h, cut)]
            adj = sp.coo_matrix((np.ones(len(keep)), (ef[keep, 0], ef[keep, 1])), shape=(s.num_faces,) * 2)
            want = connected_components(adj, directed=False)
            got = _pieces(d, cut)
            assert got[0] == want[0] and np.array_equal(got[1], want[1])


def test_a_refined_design_is_planned_on_its_coarse_grid_and_the_motion_holds_on_the_fine_one():
    from planner.user_motion import validate_motion

    d = load_sample("tray").refined(4)  # 16 × 16, 20 creases of 4 hinges
    m = continuous_plan(d)
    assert m.info["coarsened"] == 4 and m.design is d
    # the project's validator recomputes closure at every fine vertex and checks fine tiles for crossing
    v = validate_motion(d, m.times, m.fold_angles)
    assert v.closure.max() <= 1e-9
    assert np.array_equal(m.fold_angles[-1], d.fold_angles) and not m.fold_angles[0].any()
