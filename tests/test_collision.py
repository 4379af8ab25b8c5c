"""Tile–tile penetration (planner/collision.py): single states and motions."""

import numpy as np

from planner.collision import (
    FacetWalk,
    _FacetMotion,
    LayerOrder,
    candidate_pairs,
    coplanar_overlaps,
    layer_side,
    motion_penetration,
    motion_penetration_stepwise,
    penetrating_pairs,
    tile_label,
)
from planner.continuous import continuous_plan, simple_fold_design
from planner.design import Crease, Design
from planner.folded_state import folded_state, vertex_closure
from planner.motion import Motion
from planner.sheet import sheet_for


def _two_tiles(A, B):
    """A 3 × 1 sheet's tiles 0 and 5 (no shared vertex) placed at A and B, the others far away."""
    sheet = sheet_for(3, 1)
    fc = np.zeros((sheet.num_faces, 3, 3))
    for f in range(sheet.num_faces):
        fc[f] = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]]) + 100.0 * (f + 1)
    fc[0], fc[5] = A, B
    return sheet, fc


def _segment_hits_interior(p, q, T, eps=1e-9):
    """Independent oracle: segment pq crosses the open triangle T (Möller–Trumbore)."""
    e1, e2 = T[1] - T[0], T[2] - T[0]
    d = q - p
    h = np.cross(d, e2)
    a = e1 @ h
    if abs(a) < 1e-12:
        return False
    f = 1.0 / a
    s = p - T[0]
    u = f * (s @ h)
    qv = np.cross(s, e1)
    v = f * (d @ qv)
    t = f * (e2 @ qv)
    return u > eps and v > eps and u + v < 1 - eps and eps < t < 1 - eps


def test_random_pairs_match_edge_through_interior_oracle():
    """For generic non-coplanar triangles, interiors cross iff an edge of one pierces the other."""
    rng = np.random.default_rng(7)
    agree = hits = 0
    for _ in range(1500):
        A, B = rng.normal(size=(3, 3)), rng.normal(size=(3, 3)) * 0.8 + 0.3
        sheet, fc = _two_tiles(A, B)
        got = len(penetrating_pairs(sheet, fc)) > 0
        want = any(_segment_hits_interior(X[i], X[(i + 1) % 3], Y) for X, Y in ((A, B), (B, A)) for i in range(3))
        agree += got == want
        hits += want
    assert hits > 200  # the sample exercises both answers
    assert agree == 1500


def test_shared_vertex_crossing_and_touching():
    sheet = sheet_for(2, 2)
    # Tiles 0 and 3 share lattice vertex (1, 1)? Find two tiles sharing exactly one vertex.
    fv = sheet.faces_vertices
    a, b = next((i, j) for i in range(len(fv)) for j in range(i + 1, len(fv)) if len(set(fv[i]) & set(fv[j])) == 1)
    v = (set(fv[a]) & set(fv[b])).pop()
    fc = np.zeros((sheet.num_faces, 3, 3))
    for f in range(sheet.num_faces):
        fc[f] = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]]) + 50.0 * (f + 1)
    ia, ib = list(fv[a]).index(v), list(fv[b]).index(v)
    # crossing: both fans through the origin, B's plane cuts A's interior
    A = np.array([[0, 0, 0], [2, -1, 0], [2, 1, 0]], float)
    B = np.array([[0, 0, 0], [1, 0, -1], [1, 0, 1]], float)
    fc[a] = np.roll(A, ia, axis=0)
    fc[b] = np.roll(B, ib, axis=0)
    assert {tuple(p) for p in penetrating_pairs(sheet, fc).tolist()} == {(min(a, b), max(a, b))}
    # touching only at the vertex: B rotated away from A's wedge
    fc[b] = np.roll(np.array([[0, 0, 0], [-1, 0, -1], [-1, 0, 1]], float), ib, axis=0)
    assert len(penetrating_pairs(sheet, fc)) == 0


def test_flat_fold_stack_touches_but_does_not_penetrate():
    d = simple_fold_design("half", 4, 4, [("x", 2, 180)])
    fc = folded_state(d).faces_coords
    assert len(penetrating_pairs(d.sheet, fc)) == 0
    stacked = coplanar_overlaps(d.sheet, fc)
    # every tile of one half lies on its mirror image in the other
    assert len(stacked) >= d.sheet.num_faces // 2
    assert len(coplanar_overlaps(d.sheet, folded_state(d, np.zeros(d.sheet.num_edges)).faces_coords)) == 0


def test_folded_states_without_crossing():
    for folds in ([("x", 2, 180), ("y", 2, 180)], [("x", 4, 180), ("y", 4, -180), ("d", 0, 180), ("x", 2, 90)]):
        n = 8 if folds[0][1] == 4 else 4
        d = simple_fold_design("s", n, n, folds)
        assert len(penetrating_pairs(d.sheet, folded_state(d).faces_coords)) == 0


def test_overfolded_flaps_are_caught():
    """5 × 1 strip, flaps of width 2 hinged at x = 2 and x = 3: at +150° they lean in and cross."""
    sheet = sheet_for(5, 1)
    d = Design.from_creases("strip", 5, 1, [Crease((2, 0), (2, 1), 150), Crease((3, 0), (3, 1), 150)])
    hit = penetrating_pairs(sheet, folded_state(d).faces_coords)
    assert len(hit) > 0
    xs = sheet.vertices_coords[sheet.faces_vertices[hit]][..., 0]  # (K, 2 tiles, 3 corners)
    assert ((xs[:, 0].max(axis=1) <= 2) & (xs[:, 1].min(axis=1) >= 3)).all()
    ok = d.with_angles(np.where(d.fold_angles != 0, 60.0, 0.0))  # flaps lean outwards
    assert len(penetrating_pairs(sheet, folded_state(ok).faces_coords)) == 0


def test_broad_phase_finds_every_overlapping_box():
    rng = np.random.default_rng(3)
    fc = rng.uniform(0, 6, size=(120, 3, 3))
    got = {tuple(p) for p in candidate_pairs(fc, 0.0).tolist()}
    lo, hi = fc.min(axis=1), fc.max(axis=1)
    want = {
        (i, j)
        for i in range(120)
        for j in range(i + 1, 120)
        if ((lo[i] <= hi[j]) & (lo[j] <= hi[i])).all()
    }
    assert got == want


def _strip_motion(order):
    """3 × 1 strip; crease x=1 (left flap L) and x=2 (right flap R) both valley to +180.

    ``order`` lists (crease, start, stop) moves; each move is sampled every 5°.
    """
    sheet = sheet_for(3, 1)
    eL, eR = sheet.edge_at((1, 0), (1, 1)), sheet.edge_at((2, 0), (2, 1))
    d = Design.from_creases("strip", 3, 1, [Crease((1, 0), (1, 1), 180), Crease((2, 0), (2, 1), 180)])
    a = np.zeros(sheet.num_edges)
    rows = [a.copy()]
    for which, start, stop in order:
        e = eL if which == "L" else eR
        for x in np.linspace(start, stop, int(abs(stop - start) / 5) + 1)[1:]:
            a[e] = x
            rows.append(a.copy())
    A = np.array(rows)
    closure = np.array([vertex_closure(sheet, np.deg2rad(r)).max(initial=0.0) for r in A])
    return Motion(d.with_angles(A[-1]), np.linspace(0, 1, len(A)), A, closure)


def test_layers_sweeping_through_a_flat_stack_are_caught():
    # L folds onto the middle, R folds on top of L, then L unfolds: it must pass through R.
    bad = _strip_motion([("L", 0, 180), ("R", 0, 180), ("L", 180, 0)])
    pen = motion_penetration(bad)
    assert pen is not None
    sheet = bad.design.sheet
    left = {f for f in range(sheet.num_faces) if sheet.vertices_coords[sheet.faces_vertices[f]][:, 0].max() <= 1}
    right = {f for f in range(sheet.num_faces) if sheet.vertices_coords[sheet.faces_vertices[f]][:, 0].min() >= 2}
    a, b = pen.pair
    assert {a, b} & left and {a, b} & right
    assert np.abs(bad.fold_angles[pen.sample - 1]).max() == 180  # the first step out of the stack
    assert "tile (" in tile_label(sheet, a)
    # Unfolding in the reverse order (R first) is a valid motion.
    good = _strip_motion([("L", 0, 180), ("R", 0, 180), ("R", 180, 0), ("L", 180, 0)])
    assert motion_penetration(good) is None


def test_wrapping_a_hinge_through_180_is_caught():
    bad = _strip_motion([("L", 0, 180), ("L", 180, 180)])
    A = np.vstack([bad.fold_angles, bad.fold_angles[-1] * np.where(bad.fold_angles[-1] == 180, -1, 1)])
    A[-1] = np.where(A[-2] == 180, -175, A[-2])
    closure = np.zeros(len(A))
    m = Motion(bad.design.with_angles(A[-1]), np.linspace(0, 1, len(A)), A, closure)
    assert motion_penetration(m) is not None


def test_layer_order_is_time_symmetric():
    bad = _strip_motion([("L", 0, 180), ("R", 0, 180), ("L", 180, 0)])
    rev = Motion(bad.design, bad.times, bad.fold_angles[::-1], bad.closure[::-1])
    assert motion_penetration(rev) is not None
    order = LayerOrder(bad.design.sheet)
    found = [order.update(folded_state(bad.design, a).faces_coords) for a in bad.fold_angles]
    assert any(x is not None for x in found)


def test_a_hair_of_drift_between_stacked_tiles_is_no_pass_but_a_real_one_is():
    """Two tiles stacked in one plane: drifting 5e-7 above and then below each other (rounding
    noise, under SIDE_TOL) is not a layer passing through another; lifting 1e-3 above, landing and
    leaving 1e-3 below is."""
    from planner.collision import SIDE_TOL, TOL

    sheet = sheet_for(1, 1)
    base = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0]])

    def state(lift):
        fc = np.zeros((sheet.num_faces, 3, 3))
        fc[:] = [[5.0, 5, 5], [6, 5, 5], [6, 6, 5]]  # the other tiles far away
        fc[0] = base
        fc[1] = base + [0, 0, lift]
        return fc

    def passes(lifts):
        order = LayerOrder(sheet)
        return [order.update(state(z)) for z in lifts]

    assert TOL < 5e-7 < SIDE_TOL
    assert all(x is None for x in passes([1e-2, 0.0, 5e-7, 0.0, -5e-7, 0.0, 1e-2]))
    assert any(x is not None for x in passes([1e-3, 0.0, -1e-3]))


def test_large_stack():
    d = simple_fold_design("s", 16, 16, [("x", 8, 180), ("y", 8, 180), ("x", 4, 180)])
    fc = folded_state(d).faces_coords
    assert len(penetrating_pairs(d.sheet, fc)) == 0
    # 8 layers over every point of the 4 × 8 image: each tile overlaps the 7 others above it
    stacked = coplanar_overlaps(d.sheet, fc)
    assert len(stacked) >= d.sheet.num_faces * 7 // 2


# ------------------------------------------------------------------ batched motion check
def _random_strip_motion(rng, n=6, moves=5):
    """n × 1 strip, creases x = 1 … n−1 moved one at a time in 10° steps to random targets.

    A strip has no interior vertex, so every state closes exactly; random orders stack and
    unstack the flaps, passing layers through each other or not.
    """
    sheet = sheet_for(n, 1)
    es = [sheet.edge_at((x, 0), (x, 1)) for x in range(1, n)]
    a = np.zeros(sheet.num_edges)
    rows = [a.copy()]
    for _ in range(moves):
        e = es[int(rng.integers(len(es)))]
        stop = float(rng.choice([-180, -90, 0, 90, 180]))
        for x in np.linspace(a[e], stop, int(abs(stop - a[e]) / 10) + 1)[1:]:
            a[e] = x
            rows.append(a.copy())
    A = np.array(rows)
    creases = [Crease((x, 0), (x, 1), A[-1, e]) for x, e in zip(range(1, n), es) if A[-1, e] != 0]
    d = Design.from_creases("strip", n, 1, creases)
    return Motion(d, np.linspace(0, 1, len(A)), A, np.zeros(len(A)))


def test_batched_motion_check_matches_the_stepwise_reference():
    """Facets, changed-pair filtering and the per-chunk vectorisation give the same first
    penetrating sample as the plain sample-by-sample tile check, on 80 random strip motions."""
    rng = np.random.default_rng(11)
    found = 0
    for trial in range(80):
        m = _random_strip_motion(rng, n=int(rng.integers(4, 8)))
        want = motion_penetration_stepwise(m)
        for chunk in (None, 1, 7):
            got = motion_penetration(m, chunk=chunk)
            assert (got is None) == (want is None), (trial, chunk, got, want)
            if want is not None:
                assert got.sample == want.sample, (trial, chunk, got, want)
        if want is not None:
            found += 1
            # the pair reported crosses at that sample, or is a layer pair that changed side
            fc = folded_state(m.design, m.fold_angles[got.sample]).faces_coords
            crossing = {tuple(p) for p in penetrating_pairs(m.design.sheet, fc).tolist()}
            prev = folded_state(m.design, m.fold_angles[got.sample - 1]).faces_coords
            sides = layer_side(fc, [got.pair]), layer_side(prev, [got.pair])
            assert got.pair in crossing or sides[0][0] != sides[1][0] or sides[0][0] == 0
    assert 15 <= found <= 70  # both answers are exercised


def test_batched_check_with_substeps_and_planned_motions():
    bad = _strip_motion([("L", 0, 180), ("R", 0, 180), ("L", 180, 0)])
    for sub in (1, 3):
        a, b = motion_penetration(bad, substeps=sub), motion_penetration_stepwise(bad, substeps=sub)
        assert a is not None and a.sample == b.sample
    d = simple_fold_design("s", 8, 8, [("x", 4, 180), ("y", 4, -180), ("x", 2, 90)])
    m = continuous_plan(d, check_penetration=False)
    assert motion_penetration(m) is None and motion_penetration_stepwise(m) is None
    # the facet walk, batched over samples, places every tile where the folded state does
    fm = _FacetMotion(d.sheet, np.deg2rad(m.fold_angles), d.root_tile)
    F = d.sheet.num_faces
    for k in (0, len(m.fold_angles) // 3, len(m.fold_angles) - 1):
        got = fm.tiles(np.full(F, k), np.arange(F))
        assert np.abs(got - folded_state(d, m.fold_angles[k]).faces_coords).max() < 1e-9
        walk = FacetWalk(d.sheet, np.isin(np.arange(d.sheet.num_edges), d.creases), d.root_tile)
        one = walk.faces_coords(np.deg2rad(m.fold_angles[k]))
        assert np.abs(one - folded_state(d, m.fold_angles[k]).faces_coords).max() < 1e-9


def test_facet_labels_skip_only_pairs_that_cannot_meet():
    """Tiles of one flat facet never cross or stack: with facet labels the single-state checks
    give the same answers as without, on crossing and flat-folded states."""
    strip = Design.from_creases("strip", 5, 1, [Crease((2, 0), (2, 1), 150), Crease((3, 0), (3, 1), 150)])
    stack = simple_fold_design("s", 8, 8, [("x", 4, 180), ("y", 4, 180), ("x", 2, 180)])
    for d in (strip, stack):
        walk = FacetWalk(d.sheet, np.isin(np.arange(d.sheet.num_edges), d.creases), d.root_tile)
        assert walk.num < d.sheet.num_faces
        fc = folded_state(d).faces_coords
        with_f = penetrating_pairs(d.sheet, fc, facets=walk.label)
        assert np.array_equal(with_f, penetrating_pairs(d.sheet, fc))
        a, b = LayerOrder(d.sheet, facets=walk.label), LayerOrder(d.sheet)
        flat = folded_state(d, np.zeros(d.sheet.num_edges)).faces_coords
        for state in (flat, fc):
            assert a.update(state) == b.update(state)
            assert np.array_equal(np.sort(a.pairs, axis=0), np.sort(b.pairs, axis=0))
    assert len(penetrating_pairs(strip.sheet, folded_state(strip).faces_coords)) > 0


# ------------------------------------------------------------- fast paths = references
from hypothesis import given as _given, settings as _settings  # noqa: E402
from hypothesis import strategies as _st  # noqa: E402

from planner.samples import load_sample  # noqa: E402


@_settings(max_examples=30, deadline=None)
@_given(_st.integers(2, 200), _st.integers(1, 50), _st.integers(0, 2**32 - 1))
def test_batched_sweep_is_the_sweep(n, max_pairs, seed):
    from planner.collision import _sweep, _sweep_batches

    rng = np.random.default_rng(seed)
    lo = rng.uniform(0, 10, (n, 3))
    hi = lo + rng.uniform(0, 3, (n, 3))
    group = rng.integers(0, 3, n)
    for g in (None, group):
        i, j = _sweep(lo, hi, g)
        want = set(zip(np.minimum(i, j).tolist(), np.maximum(i, j).tolist()))
        got = [(a, b) for I, J in _sweep_batches(lo, hi, g, max_pairs) for a, b in zip(np.minimum(I, J).tolist(), np.maximum(I, J).tolist())]
        assert len(got) == len(set(got)) and set(got) == want


@_settings(max_examples=25, deadline=None)
@_given(_st.integers(2, 9), _st.floats(0.05, 0.9), _st.integers(0, 2**32 - 1), _st.sampled_from([10**6, 7]))
def test_state_penetration_equals_penetrating_pairs(n, density, seed, max_pairs):
    """Random fold angles (most states cross themselves): the facet-wise check reports exactly
    the tile pairs the plain check does."""
    from planner.collision import penetrating_pairs, state_penetration
    from planner.kinematics import facet_walk
    from planner.sheet import sheet_for

    rng = np.random.default_rng(seed)
    s = sheet_for(n, n)
    a = np.zeros(s.num_edges)
    h = s.hinges[rng.random(len(s.hinges)) < density]
    a[h] = rng.choice([-180.0, -90.0, 90.0, 180.0, 60.0, -135.0], len(h))
    d = Design("r", s, a)
    st = folded_state(d)
    walk = facet_walk(s, a != 0, d.root_tile)
    want = penetrating_pairs(s, st.faces_coords)
    got = state_penetration(s, st.faces_coords, walk.label, max_pairs=max_pairs)
    assert set(map(tuple, got.tolist())) == set(map(tuple, np.sort(want, axis=1).tolist()))


def test_state_penetration_of_the_samples_and_a_crossing():
    from planner.collision import folded_state_penetration, penetrating_pairs

    for name in ("tray", "boat", "cup"):
        st = folded_state(load_sample(name))
        assert len(folded_state_penetration(st)) == 0
    # a strip folded over itself by more than 180° in two steps: the last flap crosses the first
    d = Design.from_creases("x", 6, 1, [Crease((2, 0), (2, 1), 150.0), Crease((4, 0), (4, 1), 150.0)])
    st = folded_state(d)
    assert len(penetrating_pairs(d.sheet, st.faces_coords)) > 0
    assert set(map(tuple, folded_state_penetration(st).tolist())) == set(map(tuple, np.sort(penetrating_pairs(d.sheet, st.faces_coords), axis=1).tolist()))


def test_motion_check_in_small_batches_equals_the_reference():
    """Batched sweeps and tile stages (a few candidates at a time), the flat-state skip and the
    early exit give the stepwise reference's first sample."""
    rng = np.random.default_rng(5)
    for trial in range(30):
        m = _random_strip_motion(rng, n=int(rng.integers(4, 7)))
        want = motion_penetration_stepwise(m)
        for chunk, max_pairs in ((None, 5), (1, 3), (4, 50)):
            got = motion_penetration(m, chunk=chunk, max_pairs=max_pairs)
            assert (got is None) == (want is None), (trial, chunk, got, want)
            if want is not None:
                assert got.sample == want.sample, (trial, chunk, got, want)


def test_state_penetration_limit_returns_a_subset():
    from planner.collision import state_penetration
    from planner.kinematics import facet_walk

    rng = np.random.default_rng(2)
    s = sheet_for(8, 8)
    a = np.zeros(s.num_edges)
    a[s.hinges] = rng.choice([-180.0, 180.0, 120.0, -120.0], len(s.hinges))
    d = Design("ball", s, a)
    st = folded_state(d)
    labels = facet_walk(s, a != 0, d.root_tile).label
    every = {tuple(p) for p in state_penetration(s, st.faces_coords, labels).tolist()}
    some = {tuple(p) for p in state_penetration(s, st.faces_coords, labels, max_pairs=50, limit=20).tolist()}
    assert len(every) > 20 and 20 <= len(some) and some <= every
