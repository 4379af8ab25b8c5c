import dataclasses

import numpy as np
import pytest

from helpers import tray4
from planner.design import Crease, Design, refined_tile, snap_to_actuator_angle, tile_at, tile_containing, tile_name
from planner.errors import DesignError
from planner.folded_state import folded_state
from planner.samples import load_sample
from planner.sheet import ORIENTATIONS, compose_orientations, sheet_for


def test_long_creases_split_into_unit_hinges():
    d = Design.from_creases("x", 8, 8, [Crease((0, 4), (8, 4), 90), Crease((0, 0), (8, 8), -180)])
    assert len(d.creases) == 16
    s = d.sheet
    for k in range(8):
        assert d.fold_angles[s.edge_at((k, 4), (k + 1, 4))] == 90
        assert d.fold_angles[s.edge_at((k, k), (k + 1, k + 1))] == -180


def test_reversed_endpoints_name_the_same_hinges():
    a = Design.from_creases("a", 4, 4, [Crease((4, 2), (0, 2), 90)])
    b = Design.from_creases("b", 4, 4, [Crease((0, 2), (4, 2), 90)])
    assert np.array_equal(a.fold_angles, b.fold_angles)


@pytest.mark.parametrize(
    "crease,needle",
    [
        (Crease((0, 1), (2, 0), 90), "neither along a grid line nor a 45° diagonal"),
        (Crease((1, 0), (0, 1), 90), "square (0,0) carries the other diagonal"),
        (Crease((0, 0), (4, 0), 90), "boundary"),
        (Crease((0, 2), (5, 2), 90), "off the 4×4 sheet"),
        (Crease((0.5, 2), (4, 2), 90), "not a lattice point"),
        (Crease((0, 2), (4, 2), 190), "outside [-180, 180]"),
        (Crease((0, 2), (4, 2), float("nan")), "outside [-180, 180]"),
        (Crease((0, 2), (4, 2), "ninety"), "not a number"),
        (Crease((1, 1), (1, 1), 90), "zero length"),
    ],
)
def test_bad_creases_say_what_and_where(crease, needle):
    with pytest.raises(DesignError) as err:
        Design.from_creases("x", 4, 4, [Crease((0, 1), (4, 1), 90), crease], where="x.json")
    msg = str(err.value)
    assert needle in msg
    assert msg.startswith("x.json: crease 1 (")


def test_inconsistent_overlapping_creases_are_refused():
    with pytest.raises(DesignError, match=r"hinge \(2,2\)-\(3,2\).*inconsistent"):
        Design.from_creases("x", 4, 4, [Crease((0, 2), (4, 2), 90), Crease((2, 2), (3, 2), -90)])
    same = Design.from_creases("x", 4, 4, [Crease((0, 2), (4, 2), 90), Crease((2, 2), (3, 2), 90)])
    assert len(same.creases) == 4


def test_large_sheets_are_accepted_and_absurd_ones_refused():
    d = Design.from_creases("big", 128, 128, [Crease((0, 64), (128, 64), 90)])
    assert len(d.creases) == 128
    with pytest.raises(DesignError, match="larger than"):
        Design.from_creases("huge", 100000, 4, [])


def test_orientations_act_as_a_group_on_designs():
    d = Design.from_creases("x", 4, 4, [Crease((0, 1), (4, 1), 90), Crease((1, 1), (2, 2), -180)])
    for a in ORIENTATIONS:
        for b in ORIENTATIONS:
            ab = d.oriented(b).oriented(a)
            assert np.array_equal(ab.fold_angles, d.oriented(compose_orientations(a, b)).fold_angles)
    r = d.oriented("r90")
    # r90 maps (i, j) -> (4 - j, i): the horizontal line y = 1 becomes the vertical line x = 3
    assert all(r.fold_angles[r.sheet.edge_at((3, k), (3, k + 1))] == 90 for k in range(4))
    # mirrors keep signs
    m = d.oriented("mx")
    assert sorted(m.fold_angles[m.creases]) == sorted(d.fold_angles[d.creases])


def test_refined_design_keeps_angles_on_every_sub_hinge():
    d = Design.from_creases("x", 2, 2, [Crease((0, 1), (2, 1), 90), Crease((1, 1), (2, 2), -180)])
    f = d.refined(3)
    assert (f.sheet.nx, f.sheet.ny) == (6, 6)
    assert len(f.creases) == 3 * len(d.creases)
    assert all(f.fold_angles[f.sheet.edge_at((k, 3), (k + 1, 3))] == 90 for k in range(6))
    assert all(f.fold_angles[f.sheet.edge_at((3 + k, 3 + k), (4 + k, 4 + k))] == -180 for k in range(3))


def test_snap_to_actuator_angle():
    assert list(snap_to_actuator_angle([0, 44, 46, 135, -135, 179, -91, 20])) == [0, 0, 90, 180, -180, 180, -90, 0]


# ------------------------------------------------------------------------------ the root tile
def _scaled_match(coarse: Design, s: int) -> float:
    """Largest distance between the fine folded vertices at the coarse lattice points and the
    coarse folded vertices scaled by s."""
    fine = coarse.refined(s)
    a = folded_state(coarse).vertices_coords
    b = folded_state(fine).vertices_coords
    c = coarse.sheet.vertices_coords
    return float(np.abs(b[fine.sheet.vertex_index(s * c[:, 0], s * c[:, 1])] - s * a).max())


def test_airplane_root_survives_refinement_and_folds_scaled():
    airplane = load_sample("airplane")
    assert airplane.root == 30
    for s in (2, 3):
        fine = airplane.refined(s)
        assert fine.root == refined_tile(airplane.sheet, 30, s)
        assert _scaled_match(airplane, s) < 1e-12
    assert airplane.refined(2).root_corners == [[2, 14], [3, 14], [3, 15]]  # inside (1,7),(2,7),(2,8)


@pytest.mark.parametrize("s", [2, 3, 4])
def test_refined_root_of_every_tile_keeps_the_placement(s):
    d = tray4("inside")
    for f in range(d.sheet.num_faces):
        rooted = dataclasses.replace(d, root=f)
        assert _scaled_match(rooted, s) < 1e-12, f
        # the fine root lies inside the coarse one
        fine = d.sheet.refine(s)
        centre = fine.vertices_coords[fine.faces_vertices[refined_tile(d.sheet, f, s)]].mean(0) / s
        assert tile_containing(d.sheet, centre) == f


def test_root_kept_by_with_angles_and_oriented():
    d = dataclasses.replace(tray4("inside"), root=5)
    assert d.with_angles(d.fold_angles * 0.5).root == 5
    o = d.oriented("r90")
    assert o.root == int(d.sheet.orientation("r90").faces[5])
    assert Design("x", d.sheet, d.fold_angles).root is None and d.refined(2).refined(1).root == d.refined(2).root


def test_tile_names_round_trip_and_bad_roots():
    s = sheet_for(3, 2)
    for f in range(s.num_faces):
        assert tile_at(s, tile_name(s, f)) == f
        assert tile_containing(s, s.vertices_coords[s.faces_vertices[f]].mean(0)) == f
    assert tile_containing(s, (0.5, 0.5)) == -1  # on a diagonal
    assert tile_containing(s, (3.5, 0.5)) == -1  # off the sheet
    with pytest.raises(DesignError, match="other diagonal"):
        tile_at(s, [(0, 0), (1, 0), (0, 1)], "here")
    with pytest.raises(DesignError, match="root tile 12 is not a tile of the 3×2 sheet"):
        Design("x", s, np.zeros(s.num_edges), root=12)


@pytest.mark.parametrize("name, s", [("tray", 2), ("tray", 3), ("airplane", 4), ("boat", 2)])
def test_coarsening_finds_the_refinement_and_undoes_it(name, s):
    d = load_sample(name)
    fine = d.refined(s)
    k = fine.coarsening()
    assert k % s == 0 and d.coarsening() == k // s  # the coarsest grid, not just the one refined from
    coarse = fine.coarsened(k)
    assert np.array_equal(coarse.refined(k).fold_angles, fine.fold_angles)
    # the coarse root holds the fine root: both place the folded sheet the same way, scaled by k
    a = folded_state(coarse).vertices_coords * k
    b = folded_state(fine).vertices_coords[fine.sheet.vertex_index(*(coarse.sheet.vertices_coords * k).T)]
    assert np.abs(a - b).max() < 1e-9


def test_coarsening_is_one_when_a_crease_breaks_the_coarse_grid():
    fine = load_sample("tray").refined(2)
    assert fine.coarsening() == 2
    a = np.array(fine.fold_angles)
    h = int(fine.coarsened(2).refined(2).creases[0])
    a[h] = -a[h] if a[h] != 0 else 90.0  # one sub-hinge of a coarse hinge folds the other way
    assert fine.with_angles(a).coarsening() == 1
    b = np.array(fine.fold_angles)
    s = fine.sheet
    inner = next(e for e in s.hinges if b[e] == 0 and not s.edges_is_diagonal[e]
                 and (s.vertices_coords[s.edges_vertices[e]] % 2 == 1).all(axis=1).any())
    b[inner] = 90.0  # a hinge off the coarse grid
    assert fine.with_angles(b).coarsening() == 1
    with pytest.raises(ValueError):
        fine.with_angles(b).coarsened(2)


# ------------------------------------------------------------ creases as arrays (crease_angles)
def _reference_angles(sheet, creases):
    """Crease by crease, as Design.from_creases read them before it worked on arrays: the
    angles, or ``(crease, message)`` of the first crease refused."""
    from planner.design import unit_hinges

    angles = np.zeros(sheet.num_edges)
    owner = np.full(sheet.num_edges, -1)
    for k, (p, q, a) in enumerate(creases):
        try:
            hinges = unit_hinges(sheet, p, q, "")
        except DesignError as e:
            return k, e.message
        for e in hinges:
            if owner[e] >= 0 and angles[e] != a:
                return k, f"{sheet.edge_label(e)} given {angles[e]:g} by {owner[e]}"
            angles[e], owner[e] = a, k
    return angles


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("chunk", [1, 7, 1 << 21])
def test_crease_angles_is_the_crease_by_crease_reading(seed, chunk):
    """Random long creases (on and off the sheet, along and across the grid, overlapping with
    equal and unequal angles): the vectorised split, taken in chunks of any size, gives the
    angles of the crease-by-crease reading, or refuses the same first crease for the same reason."""
    from planner.design import crease_angles, unit_hinges

    rng = np.random.default_rng(seed)
    s = sheet_for(6, 5)
    for _ in range(40):
        n = int(rng.integers(0, 30))
        P = rng.integers(-1, 8, (n, 2))
        Q = P + rng.integers(-4, 5, (n, 2)) * (rng.random((n, 1)) < 0.7)  # mostly short, some 0
        diag = rng.random(n) < 0.4
        Q[diag, 1] = P[diag, 1] + np.abs(Q[diag, 0] - P[diag, 0]) * rng.choice([-1, 1], int(diag.sum()))
        A = rng.choice([-90.0, 90.0, 180.0], n)
        creases = [(tuple(p), tuple(q), a) for p, q, a in zip(P.tolist(), Q.tolist(), A.tolist())]
        want = _reference_angles(s, creases)
        got, problem = crease_angles(s, P, Q, A, chunk_units=chunk)
        if isinstance(want, tuple):
            assert problem is not None and problem.crease == want[0]
            if problem.edge is None:
                with pytest.raises(DesignError) as info:
                    unit_hinges(s, creases[want[0]][0], creases[want[0]][1], "")
                assert info.value.message == want[1]
            else:
                assert want[1] == f"{s.edge_label(problem.edge)} given {problem.previous_angle:g} by {problem.previous_crease}"
        else:
            assert problem is None and np.array_equal(got, want)


@pytest.mark.parametrize(
    "bad, message",
    [
        (Crease((2, 2), (2, 9), 90), "endpoint (2,9) is off the 8×8 sheet"),
        (Crease((1, 1), (2, 3), 90), "crease is neither along a grid line nor a 45° diagonal"),
        (Crease((3, 4), (5, 6), 90), "segment (3,4)-(4,5) is not a hinge of the box-pleat grid (square (3,4) carries the other diagonal)"),
        (Crease((0, 8), (3, 8), 90), "segment (0,8)-(1,8) lies on the sheet boundary"),
        (Crease((2, 2), (2.5, 4), 90), "endpoint (2.5,4) is not a lattice point of the grid"),
        (Crease((2, 2), (2, 4), 181), "fold angle 181 is outside [-180, 180]"),
        (Crease((2, 2), (2, 4), "steep"), "fold angle 'steep' is not a number"),
        (Crease((1, 5), (6, 5), -90), "hinge (1,5)-(2,5) is given angle 90 by crease {j} and -90 by crease {k}: inconsistent angles"),
    ],
)
def test_one_bad_crease_among_many_is_named(bad, message):
    """The creases are split as arrays; the one bad crease among hundreds is named by its index
    and endpoints with the message the crease-by-crease reading gave."""
    s = sheet_for(8, 8)
    creases = [Crease(*map(tuple, s.edge_name(e)), 90.0) for e in s.hinges]
    j = creases.index(Crease((1, 5), (2, 5), 90.0))
    k = 150
    creases.insert(k, bad)
    with pytest.raises(DesignError) as info:
        Design.from_creases("x", 8, 8, creases, where="x.json")
    shown = lambda p: "(" + ",".join(f"{float(v):g}" for v in p) + ")"  # noqa: E731
    assert str(info.value) == f"x.json: crease {k} ({shown(bad.start)}-{shown(bad.end)}): " + message.format(j=j, k=k)
    tuples = [(c.start, c.end, c.angle) for c in creases]  # the same as plain tuples
    with pytest.raises(DesignError) as again:
        Design.from_creases("x", 8, 8, tuples, where="x.json")
    assert str(again.value) == str(info.value)
