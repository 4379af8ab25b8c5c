"""The bundled sample designs: valid, on actuator angles, no crossing tiles,
and each the object it claims to be (checked on the folded geometry, not on pictures)."""

import importlib.util
import itertools

import numpy as np
import pytest

from conftest import ROOT
from helpers import tray4
from planner.errors import FormatError
from planner.folded_state import folded_state
from planner.samples import SAMPLE_ROOTS, SAMPLES_DIR, load_sample, sample_names

NAMES = ["airplane", "bench", "boat", "cup", "elephant", "table", "tray", "tray8"]
TOL = 1e-9


def _build_module():
    spec = importlib.util.spec_from_file_location("samples_build", ROOT / "samples" / "build.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def build():
    return _build_module()


def state_of(name):
    return folded_state(load_sample(name))


# ----------------------------------------------------------------- independent penetration check
def crossing_pairs(T: np.ndarray, tol: float = 1e-7) -> np.ndarray:
    """Pairs of triangles (F, 3, 3) whose interiors cross (Möller's interval test, written here
    independently of planner.collision). Touching (a vertex or an edge on the other's plane, on
    one side) and coplanar contact (stacked layers) do not count."""
    F = len(T)
    i, j = np.triu_indices(F, 1)
    A, B = T[i], T[j]
    nA = np.cross(A[:, 1] - A[:, 0], A[:, 2] - A[:, 0])
    nB = np.cross(B[:, 1] - B[:, 0], B[:, 2] - B[:, 0])
    nA /= np.linalg.norm(nA, axis=1, keepdims=True)
    nB /= np.linalg.norm(nB, axis=1, keepdims=True)
    dB = np.einsum("nkj,nj->nk", B - A[:, :1], nA)  # B's corners against A's plane
    dA = np.einsum("nkj,nj->nk", A - B[:, :1], nB)
    D = np.cross(nA, nB)
    ok = np.linalg.norm(D, axis=1) > 1e-9
    ok &= (dB.max(1) > tol) & (dB.min(1) < -tol) & (dA.max(1) > tol) & (dA.min(1) < -tol)
    if not ok.any():
        return np.zeros((0, 2), dtype=int)
    A, B, dA, dB, D = A[ok], B[ok], dA[ok], dB[ok], D[ok]

    def interval(P, d):
        lo = np.full(len(P), np.inf)
        hi = np.full(len(P), -np.inf)
        for k in range(3):
            m = (k + 1) % 3
            cross = d[:, k] * d[:, m] < 0
            w = np.where(cross, d[:, k] / np.where(cross, d[:, k] - d[:, m], 1.0), 0.0)
            x = P[:, k] + w[:, None] * (P[:, m] - P[:, k])
            t = np.einsum("nj,nj->n", x, D)
            lo, hi = np.where(cross, np.minimum(lo, t), lo), np.where(cross, np.maximum(hi, t), hi)
            on = np.abs(d[:, k]) <= tol
            t = np.einsum("nj,nj->n", P[:, k], D)
            lo, hi = np.where(on, np.minimum(lo, t), lo), np.where(on, np.maximum(hi, t), hi)
        return lo, hi

    la, ha = interval(A, dA)
    lb, hb = interval(B, dB)
    hit = np.minimum(ha, hb) - np.maximum(la, lb) > tol
    return np.stack([i[ok][hit], j[ok][hit]], axis=1)


def test_independent_penetration_check_sees_a_crossing_and_ignores_contact():
    a = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0]], float)
    through = np.array([[0.5, 0.5, -1], [0.5, 0.5, 1], [1.5, -1, 0.2]], float)
    touching = np.array([[0.5, 0.5, 0], [0.5, 0.5, 1], [1.0, -1, 1]], float)  # an edge end on a
    stacked = a + [0.1, 0.1, 0]  # coplanar layer
    assert len(crossing_pairs(np.stack([a, through]))) == 1
    assert len(crossing_pairs(np.stack([a, touching]))) == 0
    assert len(crossing_pairs(np.stack([a, stacked]))) == 0


# ------------------------------------------------------------------------------ every sample
def test_sample_names_and_files():
    assert sample_names() == NAMES
    assert SAMPLES_DIR == ROOT / "samples"
    assert set(SAMPLE_ROOTS) == set(NAMES)


@pytest.mark.parametrize("name", [n for n in NAMES if n != "boat"])
def test_sample_file_names_its_root_tile(name):
    """samples/build.py writes the root into the file (docs/design.md §4), the tile SAMPLE_ROOTS names."""
    import json

    doc = json.loads((SAMPLES_DIR / f"{name}.json").read_text(encoding="utf-8"))
    d = load_sample(name)
    i, j, k = SAMPLE_ROOTS[name]
    assert "root" in doc and d.root == 2 * (i * d.sheet.ny + j) + k
    assert sorted(map(tuple, doc["root"])) == sorted(map(tuple, d.root_corners))


def test_unknown_sample_is_a_format_error_listing_the_samples():
    with pytest.raises(FormatError) as e:
        load_sample("giraffe")
    assert "giraffe" in str(e.value) and "elephant" in str(e.value) and "tray8" in str(e.value)


@pytest.mark.parametrize("name", NAMES)
def test_sample_is_valid_on_actuator_angles(name):
    d = load_sample(name)
    assert d.name == name and len(d.description) > 80
    assert (d.sheet.nx, d.sheet.ny) == ((4, 4) if name == "tray" else (8, 8))
    a = d.fold_angles[d.creases]
    assert len(a) > 0 and set(np.abs(a).tolist()) <= {90.0, 180.0}
    st = folded_state(d)
    assert st.max_closure <= TOL
    assert st.vertex_spread.max() < 1e-9
    # The root tile is face up and flat at z = 0, so the object stands the right way up.
    r = d.root_tile
    assert np.allclose(st.tile_rotations[r], np.eye(3)) and np.allclose(st.faces_coords[r][:, 2], 0)


@pytest.mark.parametrize("name", NAMES)
def test_sample_file_is_what_its_recipe_builds(name, build):
    assert np.array_equal(build.build(name).fold_angles, load_sample(name).fold_angles)


@pytest.mark.parametrize("name", NAMES)
def test_no_two_tiles_cross(name):
    st = state_of(name)
    assert len(crossing_pairs(st.faces_coords)) == 0
    collision = pytest.importorskip("planner.collision")
    assert len(collision.penetrating_pairs(st.design.sheet, st.faces_coords)) == 0


# ----------------------------------------------------------------------- geometric claims
def _tiles(state, x0, y0, x1, y1):
    """Folded corners (n, 3, 3) of the tiles whose *sheet* centroid lies in the rectangle."""
    s = state.design.sheet
    c = s.vertices_coords[s.faces_vertices].mean(axis=1)
    m = (c[:, 0] > x0) & (c[:, 0] < x1) & (c[:, 1] > y0) & (c[:, 1] < y1)
    return state.faces_coords[m]


def covered(points: np.ndarray, faces: np.ndarray, tol: float = 1e-7) -> np.ndarray:
    """(P,) whether each point lies on some tile (in its plane and inside it)."""
    P = points[:, None, :]
    a, b, c = faces[None, :, 0], faces[None, :, 1], faces[None, :, 2]
    n = np.cross(b - a, c - a)
    n2 = np.einsum("pfj,pfj->pf", n, n)
    on_plane = np.abs(np.einsum("pfj,pfj->pf", P - a, n)) / np.sqrt(n2) < tol
    # Barycentric coordinates by areas.
    u = np.einsum("pfj,pfj->pf", np.cross(b - P, c - P), n) / n2
    v = np.einsum("pfj,pfj->pf", np.cross(c - P, a - P), n) / n2
    w = 1 - u - v
    inside = (u > -tol) & (v > -tol) & (w > -tol)
    return (on_plane & inside).any(axis=1)


def _grid(p0, du, dv, n=7):
    """Points strictly inside the rectangle p0 + s du + t dv, 0 < s, t < 1."""
    s = (np.arange(n) + 0.5) / n
    S, T = np.meshgrid(s, s, indexing="ij")
    return np.asarray(p0, float) + S.reshape(-1, 1) * np.asarray(du, float) + T.reshape(-1, 1) * np.asarray(dv, float)


def assert_holds_water(state, x0, y0, x1, y1, h):
    """A box on the base [x0,x1]×[y0,y1] (z = 0) with walls h high: the base and every wall
    are covered by tiles, nothing enters the open box, nothing is below the base or above h."""
    F = state.faces_coords
    z = F[..., 2]
    assert z.min() > -TOL and abs(z.max() - h) < TOL
    assert covered(_grid((x0, y0, 0), (x1 - x0, 0, 0), (0, y1 - y0, 0)), F).all(), "base has a hole"
    for p0, du in [((x0, y0, 0), (x1 - x0, 0, 0)), ((x1, y0, 0), (0, y1 - y0, 0)),
                   ((x0, y1, 0), (x1 - x0, 0, 0)), ((x0, y0, 0), (0, y1 - y0, 0))]:
        assert covered(_grid(p0, du, (0, 0, h)), F).all(), f"wall from {p0} along {du} has a hole"
    inside = (F[..., 0] > x0 + TOL) & (F[..., 0] < x1 - TOL) & (F[..., 1] > y0 + TOL) & (F[..., 1] < y1 - TOL)
    assert not (inside & (z > TOL)).any(), "a tile enters the box"


def test_tray_is_design_reference_and_holds_water():
    d = load_sample("tray")
    assert np.array_equal(d.fold_angles, tray4("inside").fold_angles)
    st = folded_state(d)
    s = d.sheet
    assert np.allclose(st.vertices_coords[s.vertex_index(0, 0)], [2, 1, 1], atol=1e-12)  # wall-top midpoint
    assert_holds_water(st, 1, 1, 3, 3, 1)


def test_tray8_is_the_tray_at_twice_the_scale():
    assert np.array_equal(load_sample("tray8").fold_angles, load_sample("tray").refined(2).fold_angles)
    assert_holds_water(state_of("tray8"), 2, 2, 6, 6, 2)


def test_cup_holds_water_with_walls_three_high_and_flaps_flat_on_them():
    st = state_of("cup")
    assert_holds_water(st, 3, 3, 5, 5, 3)
    # Every wall is vertical: the tiles off the base stand in the planes x, y ∈ {3, 5}.
    F = _tiles(st, 0, 0, 8, 8)
    off = np.abs(F[..., 2]).max(axis=1) > TOL
    planar = [np.abs(F[off][..., ax] - c).max(axis=1) < TOL for ax in (0, 1) for c in (3, 5)]
    assert np.logical_or.reduce(planar).all()
    # Nothing reaches past the walls: the cup is exactly the 2 × 2 × 3 box (no fins).
    V = st.vertices_coords
    assert np.allclose(V.min(axis=0), [3, 3, 0]) and np.allclose(V.max(axis=0), [5, 5, 3])
    # Corner flaps (corner squares) lie flat in the plane of one wall each, outside the cup,
    # never inside it; each wall carries the flap of one corner.
    walls = []
    for sq in [(0, 0, 3, 3), (5, 0, 8, 3), (5, 5, 8, 8), (0, 5, 3, 8)]:
        T = _tiles(st, *sq)
        c = T.mean(axis=1)
        assert not ((c[:, 0] > 3) & (c[:, 0] < 5) & (c[:, 1] > 3) & (c[:, 1] < 5)).any()
        plane = [(ax, v) for ax in (0, 1) for v in (3, 5) if np.abs(T[..., ax] - v).max() < TOL]
        assert len(plane) == 1, f"corner flap {sq} is not flat against one wall"
        walls.append(plane[0])
    assert len(set(walls)) == 4


def test_boat_is_a_hull_that_floats():
    st = state_of("boat")
    assert_holds_water(st, 1, 3, 7, 5, 1)
    # The hull is long and low: 6 × 2 × 1.
    assert np.allclose(np.ptp(st.vertices_coords, axis=0), [6, 2, 1])


def _flood(items, linked) -> list[np.ndarray]:
    """Connected groups of ``items`` under the relation ``linked(g, h)``: a plain flood fill."""
    groups, seen = [], set()
    for f in items:
        if f in seen:
            continue
        group, todo = [], [f]
        seen.add(f)
        while todo:
            g = todo.pop()
            group.append(g)
            for h in items:
                if h not in seen and linked(g, h):
                    seen.add(h)
                    todo.append(h)
        groups.append(np.array(sorted(group)))
    return groups


def _legs(state, z_below):
    """Tiles reaching below ``z_below``, grouped into legs: connected through shared edges
    (sheet adjacency), found by a plain flood fill over the tiles' corners."""
    s = state.design.sheet
    F = state.faces_coords
    low = np.flatnonzero(F[..., 2].min(axis=1) < z_below)
    key = {f: set(s.faces_vertices[f].tolist()) for f in low}
    return _flood(low, lambda g, h: len(key[g] & key[h]) == 2)  # neighbours share a hinge


def _hanging_parts(state, z_below):
    """Tiles reaching below ``z_below``, grouped by the 3-D points below ``z_below`` they share
    (coincident layers count as one part; parts touching only higher up are apart)."""
    F = state.faces_coords
    low = np.flatnonzero(F[..., 2].min(axis=1) < z_below)
    keys = {f: {tuple(p) for p in np.round(F[f], 6).tolist() if p[2] < z_below} for f in low}
    return _flood(low, lambda g, h: bool(keys[g] & keys[h]))


def _feet(state):
    """Distinct 3-D points at the lowest height (the feet), as (n, 3)."""
    V = state.vertices_coords
    low = V[np.abs(V[:, 2] - V[:, 2].min()) < TOL]
    return np.unique(np.round(low, 9), axis=0)


def test_table_stands_on_four_straight_legs_at_the_corners_of_a_flat_top():
    st = state_of("table")
    s = st.design.sheet
    F, z = st.faces_coords, st.faces_coords[..., 2]
    n = st.tile_rotations[:, :, 2]
    # The top: the sheet's [2, 6]² (never moved, the root among it), every tile at z = 0 and
    # horizontal, covered without holes; nothing rises above it or reaches past its edges.
    top = _tiles(st, 2, 2, 6, 6)
    c = s.vertices_coords[s.faces_vertices].mean(axis=1)
    in_top = (c[:, 0] > 2) & (c[:, 0] < 6) & (c[:, 1] > 2) & (c[:, 1] < 6)
    assert np.abs(top[..., 2]).max() < TOL and np.allclose(np.abs(n[in_top, 2]), 1)
    assert z.max() < TOL
    assert covered(_grid((2, 2, 0), (4, 0, 0), (0, 4, 0)), F).all(), "the top has a hole"
    V = st.vertices_coords
    assert np.allclose(V.min(axis=0)[:2], [2, 2]) and np.allclose(V.max(axis=0)[:2], [6, 6])
    # Four legs: everything below the top is one of four vertical panels, one per corner.
    legs = _hanging_parts(st, -1e-6)
    assert len(legs) == 4
    corners = {(2, 2), (6, 2), (2, 6), (6, 6)}
    found = set()
    for leg in legs:
        P = F[leg].reshape(-1, 3)
        assert np.abs(n[leg][:, 2]).max() < 1e-9  # vertical tiles
        normal = n[leg][0]
        assert np.ptp(P @ normal) < TOL  # one plane
        # A straight leg: the panel's lowest point is a single foot right under a corner of the
        # top, and the panel holds the whole vertical segment from that corner down to the foot.
        low = P[np.abs(P[:, 2] - P[:, 2].min()) < TOL]
        assert np.ptp(low, axis=0).max() < TOL, "a leg ends in more than one foot"
        foot = low[0]
        corner = (round(foot[0]), round(foot[1]))
        assert corner in corners and np.allclose(foot[:2], corner, atol=1e-9)
        segment = np.array([[corner[0], corner[1], t * foot[2]] for t in np.linspace(0.02, 0.98, 9)])
        assert covered(segment, F[leg]).all(), "the leg's outer edge is not vertical under the corner"
        found.add(corner)
    assert found == corners  # one leg at each corner
    # One floor, 2√2 below the top: a leg taller than half the top is wide.
    feet = _feet(st)
    assert len(feet) == 4 and np.allclose(feet[:, 2], -2 * np.sqrt(2)) and abs(z.min() + 2 * np.sqrt(2)) < TOL


def test_bench_has_a_flat_seat_a_back_and_legs_on_one_floor():
    st = state_of("bench")
    seat, front, back, rear = (_tiles(st, *r) for r in [(1, 0, 3, 8), (0, 0, 1, 8), (3, 0, 5, 8), (5, 0, 8, 8)])
    assert np.abs(seat[..., 2]).max() < TOL
    # Front leg and back legs vertical and reaching the same floor, one unit below the seat.
    for leg in (front, rear):
        assert abs(leg[..., 2].min() + 1) < TOL
        assert np.ptp(leg[..., 0]) < TOL  # vertical panel (constant x)
    assert abs(st.faces_coords[..., 2].min() + 1) < TOL
    # The back rises two units above the seat at the seat's rear edge, and the back legs hang
    # behind it (never over the seat).
    assert abs(back[..., 2].max() - 2) < TOL and np.ptp(back[..., 0]) < TOL
    seat_x = (seat[..., 0].min(), seat[..., 0].max())
    assert np.allclose(back[..., 0], seat_x[1]) and np.allclose(rear[..., 0], seat_x[1])
    assert np.allclose(front[..., 0], seat_x[0])
    # Seat horizontal, back and legs vertical (tile normals).
    s = st.design.sheet
    c = s.vertices_coords[s.faces_vertices].mean(axis=1)
    n = st.tile_rotations[:, :, 2]
    assert np.allclose(np.abs(n[(c[:, 0] > 1) & (c[:, 0] < 3), 2]), 1)
    assert np.abs(n[(c[:, 0] < 1) | (c[:, 0] > 3), 2]).max() < 1e-9


def test_airplane_has_level_wings_on_both_sides_of_a_fuselage_below():
    st = state_of("airplane")
    F = st.faces_coords
    n = st.tile_rotations[:, :, 2]
    level = np.abs(n[:, 2]) > 1 - 1e-9
    upright = np.abs(n[:, 2]) < 1e-9
    assert (level | upright).all() and level.any() and upright.any()
    # Wings: all level tiles in one plane z = 0; fuselage: all upright tiles in one vertical plane,
    # hanging below the wings.
    assert np.abs(F[level][..., 2]).max() < TOL
    fus = F[upright]
    normal = n[upright][0]
    offsets = np.einsum("fkj,j->fk", fus, normal)
    assert np.ptp(offsets) < TOL and fus[..., 2].max() < TOL and abs(fus[..., 2].min() + 2) < TOL
    # The wings reach equally far on both sides of the fuselage plane, two units each.
    side = np.einsum("fkj,j->fk", F[level], normal) - offsets.mean()
    assert abs(side.max() - 2) < TOL and abs(side.min() + 2) < TOL
    # The nose is a point: the fuselage is eight units long and its front end tapers.
    along = np.cross(normal, [0, 0, 1])
    t = np.einsum("fkj,j->fk", F, along)
    assert abs(np.ptp(t) - 8) < TOL


def test_elephant_stands_on_four_legs_and_has_a_trunk():
    st = state_of("elephant")
    s = st.design.sheet
    F, V, z = st.faces_coords, st.vertices_coords, st.faces_coords[..., 2]
    back = _tiles(st, 2, 2, 6, 6)
    assert np.abs(back[..., 2]).max() < TOL and z.max() < TOL  # a flat back on top
    # Four feet on one floor √2 below the back: two hind feet at the back corners, two
    # forefeet further forward (+x, towards the trunk), each pair apart across the body.
    feet = _feet(st)
    assert len(feet) == 4 and abs(z.min() + np.sqrt(2)) < TOL
    hind, fore = feet[feet[:, 0] < 3], feet[feet[:, 0] > 3]
    assert len(hind) == len(fore) == 2
    assert fore[:, 0].min() - hind[:, 0].max() > 3 - TOL
    assert np.ptp(hind[:, 1]) > 2 - TOL and np.ptp(fore[:, 1]) > 2 - TOL
    # The back (the level tiles at z = 0) is longer, along the trunk's direction, than wide.
    level = (np.abs(st.tile_rotations[:, 2, 2]) > 1 - 1e-9) & (np.abs(z).max(axis=1) < TOL)
    span = np.ptp(F[level].reshape(-1, 3), axis=0)
    assert span[0] > span[1] + 1 and np.allclose(span[:2], [6, 4])
    # Four distinct legs: below the trunk's height (z = -1) the hanging tiles form four groups,
    # one per foot, and no two legs share a point below the back (each pair meets at one point
    # of the back's edge, (0, 4) behind and (6, 4) in front, and spreads apart down to the floor).
    legs = _legs(st, -1 - 1e-6)
    assert len(legs) == 4
    pts = [np.unique(np.round(F[leg].reshape(-1, 3), 9), axis=0) for leg in legs]
    for p, q in itertools.combinations(pts, 2):
        common = {tuple(r) for r in p} & {tuple(r) for r in q}
        assert all(c[2] > -TOL for c in common), "two legs touch below the back"
    # The trunk: the sheet's point (8, 4) hangs from the head line x = 6, one unit down the
    # head and one unit forward, its tip in front of everything and above the floor.
    hinge, bend, tip = (V[s.vertex_index(*p)] for p in [(6, 4), (7, 4), (8, 4)])
    assert np.allclose(hinge, [6, 4, 0]) and np.allclose(bend, [6, 4, -1]) and np.allclose(tip, [7, 4, -1])
    assert tip[0] > V[:, 0].max() - TOL and tip[2] > z.min() + 0.4
    trunk = np.linalg.norm(bend - hinge) + np.linalg.norm(tip - bend)
    assert trunk > np.sqrt(2) + 0.5  # longer than a leg
    head = _tiles(st, 6, 3, 7, 5)  # the top layer's head, between the forelegs' lines
    assert head.size and np.allclose(head[..., 0], 6)


@pytest.mark.parametrize("name", ["tray", "tray8", "cup", "table", "bench", "airplane", "elephant"])
def test_sample_plans_and_its_phased_plan_executes(name):
    """Built from safe blocks, so the continuous planner finds a motion (with its penetration
    checks), and the execution simulator reaches the design running the discrete plan's phases
    (docs/design.md §3.2, §3.3, §3.9). The boat is not here: its phased plan does not execute
    yet (docs/samples.md)."""
    continuous = pytest.importorskip("planner.continuous")
    from planner.discrete import phase_plan
    from planner.execution import commands_of, simulate_execution

    d = load_sample(name)
    m = continuous.continuous_plan(d)
    assert np.allclose(m.fold_angles[0], 0) and np.allclose(m.fold_angles[-1], d.fold_angles)
    ex = simulate_execution(d, commands_of(phase_plan(m)))
    assert ex.reached, ex.first_failure and ex.first_failure.reason


def test_render_png_draws_both_sides_and_creases(tmp_path):
    pytest.importorskip("matplotlib")
    from PIL import Image

    from planner.render import BOTTOM_COLOUR, MOUNTAIN_COLOUR, TOP_COLOUR, VALLEY_COLOUR, render_png

    path = render_png(state_of("tray"), tmp_path / "tray.png", title="tray", view=(28, -60))
    im = np.asarray(Image.open(path).convert("RGB")).reshape(-1, 3).astype(int)
    for colour in (TOP_COLOUR, BOTTOM_COLOUR, MOUNTAIN_COLOUR, VALLEY_COLOUR):
        rgb = np.array([int(colour[k : k + 2], 16) for k in (1, 3, 5)])
        assert (np.abs(im - rgb).max(axis=1) <= 12).sum() > 20, colour
