import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.optimize import least_squares

from helpers import line_fold, single_vertex, tray4
from planner.design import Crease, Design
from planner.errors import DesignError
from planner.folded_state import folded_state, validate_closure
from planner.sheet import Sheet


@pytest.mark.parametrize("branch", ["inside", "outside"])
def test_tray_reference_closes_on_both_branches(branch):
    state = folded_state(tray4(branch))
    assert state.max_closure < 1e-12
    assert state.vertex_spread.max() < 1e-12


def test_tray_inside_branch_puts_sheet_corner_at_a_wall_top_midpoint():
    state = folded_state(tray4("inside"))
    s = state.design.sheet
    # base [1,3]² stays at z = 0; walls stand 1 high; (0,0) lands on the middle of the wall y = 1.
    assert np.allclose(state.vertices_coords[s.vertex_index(0, 0)], [2, 1, 1], atol=1e-12)
    base = [s.vertex_index(i, j) for i in (1, 2, 3) for j in (1, 2, 3)]
    assert np.allclose(state.vertices_coords[base, 2], 0, atol=1e-12)
    wall_tops = [s.vertex_index(i, 0) for i in (1, 2, 3)]
    assert np.allclose(state.vertices_coords[wall_tops], [[1, 1, 1], [2, 1, 1], [3, 1, 1]], atol=1e-12)


@pytest.mark.parametrize("branch,guess", [("inside", (108.7, -120.0)), ("outside", (-26.9, 120.0))])
def test_tray_at_walls_60_degrees_matches_the_reference_branches(branch, guess):
    def residual(x):
        return folded_state(tray4(wall=60, corner=(x[0], x[1], x[0]))).closure

    sol = least_squares(residual, guess, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    assert residual(sol.x).max() < 1e-6
    assert np.allclose(sol.x, guess, atol=0.05)


def test_line_fold_matches_closed_form():
    for rho in (-180, -120, -45, 30, 90, 180):
        d = line_fold(4, 4, (2, 0), (2, 4), rho)
        state = folded_state(d)
        s = d.sheet
        r = np.deg2rad(rho)
        # the root tile lies right of the directed line (2,0)→(2,4); the left half turns by +ρ about +y
        assert np.allclose(state.vertices_coords[s.vertex_index(0, 0)], [2 - 2 * np.cos(r), 0, 2 * np.sin(r)], atol=1e-12)
        assert np.allclose(state.vertices_coords[s.vertex_index(4, 3)], [4, 3, 0], atol=1e-12)
        assert state.max_closure < 1e-12


P = np.sqrt(2) - 1  # docs/design.md §3: box-pleat p = -q = √2 − 1 for α = 45°, β = 90°


def _degree4(r1, r2, r3, r4):
    # creases at 0°, 45°, 135°, 270° around (1,1): sectors α=45, β=90, π−α, π−β; c1 at 0°
    return single_vertex({(2, 1): r1, (2, 2): r2, (0, 2): r3, (1, 0): r4})


@given(st.floats(-179.0, 179.0))
@settings(max_examples=60, deadline=None)
def test_degree4_mode_I_closes(r1):
    r2 = np.rad2deg(2 * np.arctan(-P * np.tan(np.deg2rad(r1) / 2)))
    assert folded_state(_degree4(r1, r2, r1, -r2)).max_closure < 1e-12


@given(st.floats(-179.0, 179.0))
@settings(max_examples=60, deadline=None)
def test_degree4_mode_II_closes(r1):
    q = -P
    r2 = np.rad2deg(2 * np.arctan(np.tan(np.deg2rad(r1) / 2) / q))
    assert folded_state(_degree4(r1, r2, -r1, r2)).max_closure < 1e-12


def test_degree4_reference_state_and_wrong_signs():
    assert folded_state(_degree4(90, -45, 90, 45)).max_closure < 1e-12
    # flipping one sign breaks closure: the residual measures the full rotation, not its skew part
    assert folded_state(_degree4(90, 45, 90, 45)).max_closure > 0.1


def test_full_residual_sees_a_rotation_by_pi():
    # one valley at 180° alone on a degree-8 vertex is a rotation by π: skew part 0, full residual 2√2
    d = single_vertex({(2, 1): 180})
    assert folded_state(d).max_closure == pytest.approx(2 * np.sqrt(2))


@given(st.integers(0, 1_000_000))
@settings(max_examples=20, deadline=None)
def test_shape_does_not_depend_on_the_root_tile(seed):
    rng = np.random.default_rng(seed)
    rho = rng.uniform(-180, 180)
    d = line_fold(6, 4, (0, 2), (6, 2), rho)
    a = folded_state(d, root=0).vertices_coords
    b = folded_state(d, root=int(rng.integers(d.sheet.num_faces))).vertices_coords
    da = np.linalg.norm(a[:, None] - a[None], axis=-1)
    db = np.linalg.norm(b[:, None] - b[None], axis=-1)
    assert np.allclose(da, db, atol=1e-9)


def test_tiles_stay_rigid():
    state = folded_state(tray4("inside"))
    fc = state.faces_coords
    flat = np.concatenate([state.design.sheet.vertices_coords[state.design.sheet.faces_vertices], np.zeros((32, 3, 1))], -1)
    for a, b in [(0, 1), (1, 2), (2, 0)]:
        assert np.allclose(np.linalg.norm(fc[:, a] - fc[:, b], axis=1), np.linalg.norm(flat[:, a] - flat[:, b], axis=1))


def test_invalid_design_names_the_vertex():
    d = Design.from_creases("bad", 4, 4, [Crease((0, 2), (2, 2), 90)])  # crease stops inside the sheet
    with pytest.raises(DesignError, match=r"vertex \(2,2\)"):
        validate_closure(d)


def test_validate_closure_uses_its_tolerance():
    d = _degree4(90, -45, 90, 45.01)  # 0.01° off the reference state: residual ~1e-4
    residual = folded_state(d).max_closure
    assert 1e-6 < residual < 1e-3
    with pytest.raises(DesignError, match=r"vertex \(1,1\)"):
        validate_closure(d)  # the default tolerance refuses it
    assert validate_closure(d, tol=1e-3).max_closure == residual
    with pytest.raises(DesignError):
        validate_closure(_degree4(90, -45, 90, 45), tol=-1.0)  # a negative tolerance refuses even a closed vertex


def test_large_sheet_folds():
    s = Sheet(128, 128)
    d = line_fold(128, 128, (0, 64), (128, 64), 90)
    state = folded_state(d)
    assert state.max_closure < 1e-12
    assert np.allclose(state.vertices_coords[s.vertex_index(0, 0)], [0, 64, 64], atol=1e-9)


def _naive_walk(design):
    """Paper §3.1 literally: BFS over tiles, one rotation per hinge crossed (pure Python)."""
    from collections import deque

    from planner.folded_state import rotations

    s = design.sheet
    rad = np.deg2rad(design.fold_angles)
    root = design.root_tile
    T = {root: (np.eye(3), np.zeros(3))}
    queue = deque([root])
    while queue:
        f = queue.popleft()
        for e in s.faces_edges[f]:
            left, right = s.edges_faces[e]
            g = right if left == f else left
            if g < 0 or g in T:
                continue
            u, v = s.edges_vertices[e]
            p = np.append(s.vertices_coords[u], 0.0)
            d = np.append(s.vertices_coords[v] - s.vertices_coords[u], 0.0)
            d /= np.linalg.norm(d)
            Rl = rotations(d, (1.0 if g == left else -1.0) * rad[e])
            R, t = T[f]
            T[g] = (R @ Rl, R @ (p - Rl @ p) + t)
            queue.append(g)
    return T


@pytest.mark.parametrize("name", ["tray", "cup", "boat", "airplane"])
def test_facet_walk_equals_the_naive_tile_walk(name):
    from planner.samples import load_sample

    d = load_sample(name)
    state = folded_state(d)
    for f, (R, t) in _naive_walk(d).items():
        assert np.allclose(state.tile_rotations[f], R, atol=1e-9)
        assert np.allclose(state.tile_translations[f], t, atol=1e-9)


# ---------------------------------------------------------------- every hinge creased, 256 × 256
def _full_crease_angle(p, q, alpha):
    """A valid state with every hinge creased: horizontal hinge (i,j)–(i+1,j) at α_j(−1)^i, every
    vertical and diagonal hinge at ±180° (sign by a parity rule). At each interior vertex the
    rotations by π compose, between the two horizontal hinges, to a half turn about +y, which
    conjugates Rot(x, ρ) into Rot(x, −ρ): the product is Rot(x, ρ_+x + ρ_−x) = I."""
    (i0, j0), (i1, j1) = p, q
    if j0 == j1:
        return alpha[j0] * (1.0 if i0 % 2 == 0 else -1.0)
    return 180.0 if (7 * i0 + 3 * j0 + i1) % 2 else -180.0


def _fully_creased(n: int, seed: int = 0) -> tuple[Design, np.ndarray]:
    rng = np.random.default_rng(seed)
    alpha = rng.uniform(15.0, 165.0, n + 1) * rng.choice([-1.0, 1.0], n + 1)
    s = Sheet(n, n)
    c = s.vertices_coords[s.edges_vertices]  # (E, 2, 2) sorted endpoints
    (i0, j0), (i1, j1) = c[:, 0].T, c[:, 1].T
    a = np.where(j0 == j1, alpha[j0] * np.where(i0 % 2 == 0, 1.0, -1.0), np.where((7 * i0 + 3 * j0 + i1) % 2 == 1, 180.0, -180.0))
    a[~s.edges_is_hinge] = 0.0
    return Design("full", s, a), alpha


def _reference_tile_placements(design, alpha, targets):
    """Slow and independent: a plain Python BFS over tiles (adjacency from shared corners), then
    3 × 3 rotations (scipy's rotation vectors, angles from the lattice rule) composed along the
    BFS path from the root to each target tile."""
    from collections import deque

    from scipy.spatial.transform import Rotation

    s = design.sheet
    corners = [tuple(map(tuple, t)) for t in s.vertices_coords[s.faces_vertices].tolist()]
    by_side = {}
    for f, tri in enumerate(corners):
        for k in range(3):
            by_side.setdefault(tuple(sorted((tri[k], tri[(k + 1) % 3]))), []).append(f)
    neighbours = [[] for _ in corners]
    for (p, q), fs in by_side.items():
        if len(fs) == 2:
            a, b = fs
            neighbours[a].append((b, p, q))
            neighbours[b].append((a, p, q))
    root = design.root_tile
    parent = {root: None}
    queue = deque([root])
    while queue:
        f = queue.popleft()
        for g, p, q in neighbours[f]:
            if g not in parent:
                parent[g] = (f, p, q)
                queue.append(g)
    out = {}
    for target in targets:
        path, f = [], target
        while parent[f] is not None:
            path.append((f,) + parent[f])
            f = parent[f][0]
        R, t = np.eye(3), np.zeros(3)
        for g, f, p, q in reversed(path):  # root first: crossing from f into g over p→q
            u, v = np.array(p + (0,), float), np.array(q + (0,), float)
            w = [x for x in corners[g] if x not in (p, q)][0]
            left = (v[0] - u[0]) * (w[1] - u[1]) - (v[1] - u[1]) * (w[0] - u[0]) > 0
            rho = np.deg2rad(_full_crease_angle(p, q, alpha)) * (1.0 if left else -1.0)
            axis = (v - u) / np.linalg.norm(v - u)
            Rl = Rotation.from_rotvec(rho * axis).as_matrix()
            R, t = R @ Rl, R @ (u - Rl @ u) + t
        out[target] = np.array([R @ np.array(x + (0,), float) + t for x in corners[target]])
    return out


def test_fully_creased_256_sheet_folds_and_matches_a_slow_reference():
    # 131,072 facets: keys of facet pairs pass 2³¹ (the walk once raised IndexError here)
    d, alpha = _fully_creased(256)
    assert (d.fold_angles[d.sheet.hinges] != 0).all()
    state = folded_state(d)
    assert state.max_closure < 1e-9
    assert state.vertex_spread.max() < 1e-8
    F = d.sheet.num_faces
    targets = [0, F - 1, 2 * 255, F - 2 * 256, 12345, 98765, d.root_tile]
    for f, want in _reference_tile_placements(d, alpha, targets).items():
        assert np.allclose(state.faces_coords[f], want, atol=1e-8), f
        assert np.allclose(state.vertices_coords[d.sheet.faces_vertices[f]], want, atol=1e-8), f


def test_fully_creased_small_sheet_matches_the_naive_tile_walk():
    d, _ = _fully_creased(9, seed=3)
    state = folded_state(d)
    assert state.max_closure < 1e-12
    for f, (R, t) in _naive_walk(d).items():
        assert np.allclose(state.tile_rotations[f], R, atol=1e-9)
        assert np.allclose(state.tile_translations[f], t, atol=1e-9)
