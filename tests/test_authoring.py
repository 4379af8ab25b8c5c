"""The authoring helper: simple folds of the stack, pleats and box corners (planner/authoring.py)."""

import itertools

import numpy as np
import pytest

from helpers import tray4
from planner.authoring import Box, Fold, Legs, Pleat, author, author_stack, box_creases
from planner.errors import DesignError
from planner.folded_state import folded_state


def angle_at(design, p, q):
    return design.fold_angles[design.sheet.edge_at(p, q)]


# ------------------------------------------------------------------------------ simple folds
def test_one_fold_creases_one_line():
    d = author("half", 4, 4, [Fold((2, 0), (2, 4), 180.0)])
    line = {d.sheet.edge_at((2, j), (2, j + 1)) for j in range(4)}
    assert set(d.creases.tolist()) == line
    assert (d.fold_angles[list(line)] == 180).all()


def test_folding_a_stack_alternates_mountain_and_valley_on_its_layers():
    # Fold in half along x = 2 (the left of the upward line, x < 2, turns over and lies face
    # down), then the stack along y = 2: the face-up layer gets a valley, the face-down layer a
    # mountain (the same fold seen from below).
    d = author("quarters", 4, 4, [Fold((2, 0), (2, 4), 180.0), Fold((0, 2), (4, 2), 180.0)])
    for i in range(2):
        assert angle_at(d, (i, 2), (i + 1, 2)) == -180  # layer x < 2, face down
        assert angle_at(d, (3 - i, 2), (4 - i, 2)) == 180  # layer x > 2, face up
    assert angle_at(d, (2, 0), (2, 1)) == 180 and angle_at(d, (2, 3), (2, 4)) == 180


def test_a_stack_folded_four_times_lies_in_one_square_and_is_flat_foldable():
    ops = [Fold((4, 8), (4, 0)), Fold((0, 4), (8, 4)), Fold((2, 0), (2, 8)), Fold((0, 2), (8, 2), -180.0)]
    stack = author_stack(8, 8, ops)
    fc = stack.faces_coords
    # Each fold turns the left of its line over: 16 layers over the square [2,4] × [0,2].
    assert (fc[..., 0].min(), fc[..., 0].max(), fc[..., 1].min(), fc[..., 1].max()) == (2, 4, 0, 2)
    d = stack.design()
    assert folded_state(d).max_closure < 1e-12
    # Maekawa's theorem at every interior vertex of a flat fold: |#M − #V| = 2 where creased.
    s = d.sheet
    for v in s.interior_vertices:
        a = d.fold_angles[s.vertices_edges[v]]
        a = a[a != 0]
        if len(a):
            assert set(np.abs(a)) == {180.0}
            assert abs((a < 0).sum() - (a > 0).sum()) == 2
    # Layers alternate facing: a tile's facing is the parity of the folds it crossed.
    assert sorted(np.unique(stack.facing)) == [-1, 1]


def test_diagonal_fold_of_the_whole_stack():
    ops = [Fold((0, 4), (8, 4)), Fold((0, 0), (4, 4))]  # half, then the stack along y = x
    d = author("diag", 8, 8, ops)
    assert angle_at(d, (0, 0), (1, 1)) == 180
    # The upper half lies face down over the lower, so its image of y = x (sheet y = 8 - x) is a mountain.
    assert angle_at(d, (0, 8), (1, 7)) == -180


def test_only_folds_the_chosen_layers_like_airplane_wings():
    ops = [
        Fold((0, 4), (8, 4)),
        Fold((8, 2), (0, 2), -90.0, only=(0, 0, 8, 4)),
        Fold((8, 2), (0, 2), 90.0, only=(0, 4, 8, 8)),
    ]
    d = author("wings", 8, 8, ops)
    st = folded_state(d)
    assert st.max_closure < 1e-12
    # Both layers' folds are valleys/mountains of the sheet as seen by that layer.
    assert angle_at(d, (0, 2), (1, 2)) == -90 and angle_at(d, (0, 6), (1, 6)) == -90
    z = st.faces_coords[..., 2]
    s = d.sheet
    c = s.vertices_coords[s.faces_vertices].mean(axis=1)
    lower_wing, upper_wing = c[:, 1] < 2, c[:, 1] > 6
    assert np.sign(z[lower_wing].mean()) == -np.sign(z[upper_wing].mean()) != 0


def test_a_right_angle_fold_across_a_folded_corner_creases_each_layer_on_its_own_line():
    # The table's corner: strips folded under along y = 1 and x = 1, then the corner of the
    # stack folds down along x + y = 4. The top layer is creased on x + y = 4 itself, the strip
    # folded under y = 1 (face down) on its image x - y = 2 with the sign flipped; the corner
    # square, folded twice, lies wholly on the corner's side and is not creased.
    d = author("corner", 8, 8, [Fold((8, 1), (0, 1), -180.0), Fold((1, 0), (1, 8), -180.0), Fold((3, 1), (1, 3), -90.0)])
    assert angle_at(d, (2, 2), (3, 1)) == -90 and angle_at(d, (1, 3), (2, 2)) == -90
    assert angle_at(d, (2, 0), (3, 1)) == 90  # the strip under y = 1, face down
    assert angle_at(d, (0, 1), (1, 0)) == 0  # inside the corner square
    st = folded_state(d, root=2 * (4 * 8 + 4))
    assert st.max_closure < 1e-12
    # The stack's corner (sheet (1, 1)) hangs the triangle's altitude, √2, below the hinge's
    # midpoint (2, 2); the sheet corner (0, 0), folded onto the hinge line, stays up.
    s = d.sheet
    assert np.allclose(st.vertices_coords[s.vertex_index(1, 1)], [2, 2, -np.sqrt(2)])
    assert np.allclose(st.vertices_coords[s.vertex_index(0, 0)], [2, 2, 0])


def test_only_folds_a_free_flap_under_the_stack_like_the_elephants_forelegs():
    # The corner (8, 0) folds under along x - y = 4; its tip is a free layer under the sheet,
    # joined to the rest only along that line, so its last triangle can fold down on its own.
    ops = [Fold((8, 4), (4, 0), -180.0), Fold((4, 2), (6, 4), -90.0, only=(6, 0, 8, 2))]
    d = author("flap", 8, 8, ops)
    # Stack line (4,2)-(6,4) is the sheet line (6,0)-(8,2) on the flap, which lies face down.
    assert angle_at(d, (6, 0), (7, 1)) == angle_at(d, (7, 1), (8, 2)) == 90
    assert len(d.creases) == 4 + 2
    st = folded_state(d, root=2 * (2 * 8 + 2))
    assert st.max_closure < 1e-12
    assert np.allclose(st.vertices_coords[d.sheet.vertex_index(8, 0)], [5, 3, -np.sqrt(2)])
    assert abs(st.faces_coords[..., 2].min() + np.sqrt(2)) < 1e-12
    # Choosing layers the flap is not cut off from tears the sheet and is refused.
    with pytest.raises(DesignError, match="tear the sheet"):
        author("bad", 8, 8, [ops[0], Fold((4, 2), (6, 4), -90.0, only=(4, 0, 8, 4))])


def test_pleat_is_a_valley_and_a_mountain():
    # The left of x = 3 folds over to the right (valley), then the moved layer folds back one
    # unit further right, at its sheet line x = 2 (a mountain on that face-down layer).
    stack = author_stack(8, 4, [Pleat((3, 0), (3, 4), 1.0)])
    d = stack.design()
    for j in range(4):
        assert angle_at(d, (3, j), (3, j + 1)) == 180
        assert angle_at(d, (2, j), (2, j + 1)) == -180
    assert set(d.creases.tolist()) == {d.sheet.edge_at((x, j), (x, j + 1)) for x in (2, 3) for j in range(4)}
    # The sheet is two units narrower: x ∈ [3, 8] stays, [2, 3] reverses onto [3, 4], [0, 2]
    # shifts by +2 onto [2, 4].
    fc = stack.faces_coords
    assert fc[..., 0].min() == 2 and fc[..., 0].max() == 8
    cx = d.sheet.vertices_coords[d.sheet.faces_vertices].mean(axis=1)[:, 0]
    assert np.array_equal(stack.facing, np.where((cx > 2) & (cx < 3), -1, 1))


# ---------------------------------------------------------------------------------- corner legs
def test_legs_stand_a_straight_leg_under_each_corner_of_the_top():
    d = author("legs", 8, 8, [Legs((2, 2, 6, 6))])
    s = d.sheet
    # Base edges under (−180°); at corner (2, 2) the 45° lines to the sheet's edge +90°, the
    # corner square's diagonal −180°, and the strips' lines past the corner stay flat.
    assert angle_at(d, (2, 2), (3, 2)) == angle_at(d, (2, 2), (2, 3)) == -180
    assert angle_at(d, (1, 3), (2, 2)) == angle_at(d, (2, 2), (3, 1)) == 90
    assert angle_at(d, (1, 1), (2, 2)) == angle_at(d, (0, 0), (1, 1)) == -180
    assert angle_at(d, (1, 2), (2, 2)) == angle_at(d, (2, 1), (2, 2)) == 0
    assert len(d.creases) == 4 * 4 + 4 * (2 + 2 + 2)
    st = folded_state(d, root=2 * (3 * 8 + 3))
    assert st.max_closure < 1e-12
    # Each sheet corner hangs 2√2 straight below the top's corner, the leg's outer edge (the
    # corner square's diagonal) vertical; the strips' far corners (0, 4), (4, 0) … lie under
    # the top's centre, where the four braces meet.
    for sheet_corner, top_corner in [((0, 0), (2, 2)), ((8, 0), (6, 2)), ((8, 8), (6, 6)), ((0, 8), (2, 6))]:
        assert np.allclose(st.vertices_coords[s.vertex_index(*sheet_corner)], [*top_corner, -2 * np.sqrt(2)])
        assert np.allclose(st.vertices_coords[s.vertex_index(1 + (sheet_corner[0] > 4) * 6, 1 + (sheet_corner[1] > 4) * 6)],
                           [*top_corner, -np.sqrt(2)])
    for p in [(0, 4), (4, 0), (8, 4), (4, 8)]:
        assert np.allclose(st.vertices_coords[s.vertex_index(*p)], [4, 4, 0])
    z = st.faces_coords[..., 2]
    assert z.max() < 1e-12 and abs(z.min() + 2 * np.sqrt(2)) < 1e-12


def test_legs_need_equal_strips_and_even_corners():
    with pytest.raises(DesignError, match="same distance"):
        author("uneven", 8, 8, [Legs((1, 1, 7, 5))])
    with pytest.raises(DesignError, match="i \\+ j odd"):
        author("odd", 7, 7, [Legs((2, 2, 5, 5))])
    with pytest.raises(DesignError, match="flat stack"):
        author("late", 8, 8, [Fold((0, 1), (8, 1), -90.0), Legs((2, 2, 6, 6))])


# ------------------------------------------------------------------------------- box corners
@pytest.mark.parametrize("branch", ["inside", "outside"])
def test_box_reproduces_design_reference_tray(branch):
    d = author("tray", 4, 4, [Box((1, 1, 3, 3), 1, flaps=branch)])
    assert np.array_equal(d.fold_angles, tray4(branch).fold_angles)


def test_box_scales_with_the_sheet():
    small = author("tray", 4, 4, [Box((1, 1, 3, 3), 1)])
    big = author("tray8", 8, 8, [Box((2, 2, 6, 6), 2)])
    assert np.array_equal(small.refined(2).fold_angles, big.fold_angles)
    huge = author("tray16", 16, 16, [Box((4, 4, 12, 12), 4, flaps="outside")])
    assert folded_state(huge).max_closure < 1e-9


@pytest.mark.parametrize(
    "flaps,walls,turn",
    list(itertools.product(["inside", "outside", "extend"], ["up", "down"], ["ccw", "cw"])),
)
def test_every_box_variant_closes_with_walls_at_right_angles(flaps, walls, turn):
    # Tucked-in flaps must be lower than the base is wide (docs/design.md §3.2 (d)): a square base for them.
    (nx, ny), (x0, y0, x1, y1) = ((8, 8), (2, 2, 6, 6)) if flaps == "inside" else ((8, 6), (2, 2, 6, 4))
    d = author("box", nx, ny, [Box((x0, y0, x1, y1), 2, flaps=flaps, walls=walls, turn=turn)])
    st = folded_state(d)
    assert st.max_closure < 1e-12
    # Base flat at z = 0 and every wall tile vertical, on the side the walls go.
    s = d.sheet
    c = s.vertices_coords[s.faces_vertices].mean(axis=1)
    base = (c[:, 0] > x0) & (c[:, 0] < x1) & (c[:, 1] > y0) & (c[:, 1] < y1)
    assert np.abs(st.faces_coords[base][..., 2]).max() < 1e-12
    z = st.faces_coords[..., 2]
    assert (z >= -1e-12).all() if walls == "up" else (z <= 1e-12).all()
    assert np.isclose(np.abs(z).max(), 2)
    n = st.tile_rotations[~base][:, 2, 2]
    assert np.abs(n).max() < 1e-12


def test_box_turn_is_the_mirror_image():
    ccw = author("a", 8, 8, [Box((2, 2, 6, 6), 2, turn="ccw")])
    cw = author("b", 8, 8, [Box((2, 2, 6, 6), 2, turn="cw")])
    assert np.array_equal(ccw.oriented("md").fold_angles, cw.fold_angles)


def test_box_on_a_folded_stack_creases_every_layer():
    # Strips folded under first, then the box on the doubled sheet: the face-down layer carries
    # the box's creases with mountain and valley swapped.
    d = author("punt", 8, 8, [Fold((8, 2), (0, 2), -180.0), Fold((0, 6), (8, 6), -180.0), Box((1, 3, 7, 5), 1)])
    assert angle_at(d, (1, 3), (2, 3)) == 90  # base edge, top layer
    assert angle_at(d, (1, 1), (2, 1)) == -90  # its image on the layer folded under (y -> 4 - y)
    assert folded_state(d).max_closure < 1e-12


def test_box_with_material_beyond_a_wall_continues_the_wall_like_a_trunk():
    # Half folded under, a 4 × 2 box with its front flaps against the front wall; the sheet beyond
    # the front wall (x > 6) hangs on as a trunk, then folds forward and up. The pattern creases on
    # the trunk's side parts, turned over by the flaps, get the opposite sign.
    ops = [
        Fold((0, 4), (8, 4)),
        Box((1, 1, 5, 3), 1, flaps="outside", walls="down", turn=("ccw", "ccw", "cw", "cw")),
        Fold((6, 0), (6, 4), 90.0),
    ]
    d = author("trunk", 8, 8, ops)
    assert angle_at(d, (6, 1), (6, 2)) == 90 and angle_at(d, (6, 0), (6, 1)) == -90
    assert angle_at(d, (6, 1), (7, 1)) == angle_at(d, (5, 1), (6, 1)) == 180  # the flap line runs on
    st = folded_state(d, root=2 * (2 * 8 + 1))  # a tile of the top, square (2, 1)
    assert st.max_closure < 1e-12
    s = d.sheet
    c = s.vertices_coords[s.faces_vertices].mean(axis=1)
    trunk = st.faces_coords[(c[:, 0] > 6) & (c[:, 1] < 4)]
    assert np.allclose(trunk[..., 2], -1)  # lies on the floor, one unit below the top


@pytest.mark.parametrize("turn", ["ccw", "cw"])
def test_box_tuck_folds_a_flap_taller_than_its_wall_back_within_the_wall(turn):
    # A 2 × 2 base with walls 3 high: each 3-unit flap reaches one unit past its 2-unit wall;
    # tucked, that unit folds back over the flap (both layers, ±180° on the lines at distance
    # 2 from the corner edge), and the box ends exactly at its walls.
    plain = author("cup", 8, 8, [Box((3, 3, 5, 5), 3, flaps="outside", turn=turn)])
    d = author("cup", 8, 8, [Box((3, 3, 5, 5), 3, flaps="outside", turn=turn, tuck=True)])
    new = np.flatnonzero(d.fold_angles != plain.fold_angles)
    assert len(new) == 8 and np.all(plain.fold_angles[new] == 0) and set(np.abs(d.fold_angles[new])) == {180.0}
    assert abs(angle_at(d, (0, 1), (1, 1))) == abs(angle_at(d, (1, 0), (1, 1))) == 180  # corner (3, 3)
    st = folded_state(d, root=2 * (3 * 8 + 3))
    assert st.max_closure < 1e-12
    V = st.vertices_coords
    assert np.allclose(V.min(axis=0), [3, 3, 0]) and np.allclose(V.max(axis=0), [5, 5, 3])
    V0 = folded_state(plain, root=2 * (3 * 8 + 3)).vertices_coords
    assert np.ptp(V0[:, :2], axis=0).max() > 2 + 1e-9  # untucked, the flaps stick out as fins
    # A flap no taller than its wall has nothing to tuck.
    assert np.array_equal(author("t", 8, 8, [Box((2, 2, 6, 6), 2, tuck=True)]).fold_angles,
                          author("t", 8, 8, [Box((2, 2, 6, 6), 2)]).fold_angles)


def test_box_creases_count():
    cr = box_creases(Box((2, 2, 6, 6), 2))
    assert len(cr) == 4 + 4 * 3
    assert sorted(abs(a) for *_, a in cr) == [90.0] * 8 + [180.0] * 8


# ----------------------------------------------------------------------------------- errors
@pytest.mark.parametrize(
    "n,ops,message",
    [
        (4, [Fold((0, 0), (2, 1))], "neither a grid line nor a 45° diagonal"),
        (4, [Fold((1, 1), (1, 1))], "zero length"),
        (4, [Fold((0, 1), (3, 4))], "cuts through tile"),  # x - y = -1: squares carry the other diagonal
        (4, [Fold((0, 2), (4, 2), 180.0, only=(0, 0, 2, 4))], "tear the sheet"),
        (4, [Box((1, 1, 4, 4), 1)], "does not fit in the stack"),
        (8, [Box((1, 1, 3, 3), 1)], "do not close"),  # sheet left beyond the corners
        (4, [Fold((9, 0), (9, 4))], "does not cross"),
        (4, [Fold((2, 0), (2, 4), 200.0)], "within [-180, 180]"),
        (8, [Box((2, 2, 6, 6), 2, flaps="sideways")], "flaps must be one of"),
        (8, [Box((3, 3, 5, 5), 3, flaps="inside")], "fold them outside"),
        (8, [Fold((4, 0), (4, 8)), Fold((6, 0), (6, 8), 90.0), Pleat((5, 0), (5, 8), 1.0)], "flat stack"),
    ],
)
def test_bad_operations_say_what_and_where(n, ops, message):
    with pytest.raises(DesignError) as e:
        author("bad", n, n, ops)
    assert message in str(e.value)
    assert "operation" in str(e.value)
