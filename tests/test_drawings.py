"""SVG drawings of plans: crease patterns, groups with a legend, actuators; on large sheets the
grid is a path of maximal lines and the creases merged runs that cover exactly the creased hinges."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import numpy as np

from planner.colours import MOUNTAIN, VALLEY
from planner.design import Crease, Design
from planner.discrete import Phase, PhasePlan
from planner.drawings import _unit, actuators_svg, crease_pattern_svg, group_colours, groups_svg
from planner.formats.design_json import long_runs
from planner.groups import group_plan
from planner.sheet import sheet_for
from tests.helpers import tray4

NS = "{http://www.w3.org/2000/svg}"


def elements(svg: str, cls: str):
    root = ET.fromstring(svg)
    return [el for el in root.iter() if cls in (el.get("class") or "").split()]


def path_segments(d: str) -> np.ndarray:
    """(N, 2, 2) the straight segments of path data made of ``M x y L x y`` subpaths."""
    nums = [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?", d)]
    assert re.fullmatch(r"(M[-\d.]+ [-\d.]+L[-\d.]+ [-\d.]+)*", d), d[:200]
    return np.array(nums).reshape(-1, 2, 2)


def line_segment(el) -> np.ndarray:
    return np.array([[float(el.get("x1")), float(el.get("y1"))], [float(el.get("x2")), float(el.get("y2"))]])


def lattice_to_svg(sheet, pts) -> np.ndarray:
    """Lattice points (N, 2) where the drawings put them (margin 20, y flipped)."""
    u = _unit(sheet, None)
    pts = np.asarray(pts, float)
    return np.stack([20.0 + pts[:, 0] * u, 20.0 + (sheet.ny - pts[:, 1]) * u], axis=1)


def on_segments(pts: np.ndarray, segs: np.ndarray, tol: float = 0.02) -> np.ndarray:
    """(N, S) point k lies on segment s (within ``tol``, drawing units)."""
    a, b = segs[None, :, 0], segs[None, :, 1]
    d = b - a
    L2 = (d * d).sum(-1)
    t = ((pts[:, None] - a) * d).sum(-1) / L2
    foot = a + np.clip(t, 0, 1)[..., None] * d
    return np.linalg.norm(pts[:, None] - foot, axis=-1) <= tol


def edge_midpoints(sheet, edges) -> np.ndarray:
    c = sheet.vertices_coords.astype(float)
    ev = sheet.edges_vertices[np.asarray(edges, int)]
    return lattice_to_svg(sheet, (c[ev[:, 0]] + c[ev[:, 1]]) / 2)


def assert_grid_is_the_hinges(svg: str, sheet):
    """The grid is one path whose segments cover every hinge and no boundary edge."""
    (grid,) = elements(svg, "grid")
    segs = path_segments(grid.get("d"))
    assert on_segments(edge_midpoints(sheet, sheet.hinges), segs).any(axis=1).all()
    boundary = np.flatnonzero(~sheet.edges_is_hinge)
    assert not on_segments(edge_midpoints(sheet, boundary), segs).any()
    return segs


def test_crease_pattern_colours_and_counts():
    d = tray4()
    svg = crease_pattern_svg(d)
    m, v = elements(svg, "mountain"), elements(svg, "valley")
    assert len(m) == int((d.fold_angles < 0).sum()) and len(v) == int((d.fold_angles > 0).sum())
    assert {el.get("stroke") for el in m} == {MOUNTAIN} and {el.get("stroke") for el in v} == {VALLEY}
    # ±90° dashed, ±180° solid.
    dashed = [el for el in m + v if el.get("stroke-dasharray")]
    assert len(dashed) == int((np.abs(d.fold_angles) == 90).sum())
    assert_grid_is_the_hinges(svg, d.sheet)
    assert all(el.find(f"{NS}title") is not None for el in m + v)  # one titled line per hinge
    # y is flipped: the crease (1,1)-(3,1) lies near the bottom of the drawing.
    ys = [float(el.get("y1")) for el in v]
    assert max(ys) > min(ys)


def _two_plans():
    sheet = sheet_for(4, 4)
    h = lambda p, q: sheet.edge_at(p, q)  # noqa: E731
    a = PhasePlan(Design("a", sheet, np.zeros(sheet.num_edges)), (
        Phase(np.array([h((0, 2), (1, 2)), h((1, 2), (2, 2))]), np.array([90.0, 180.0]), 0, 0.5),
        Phase(np.array([h((2, 0), (2, 1))]), np.array([-90.0]), 0.5, 1)), 5.0)
    b = PhasePlan(Design("b", sheet, np.zeros(sheet.num_edges)), (
        Phase(np.array([h((0, 2), (1, 2)), h((2, 0), (2, 1))]), np.array([90.0, 90.0]), 0, 1),), 5.0)
    return group_plan([a, b])


def test_groups_drawing_has_one_colour_and_legend_entry_per_group():
    gp = _two_plans()
    svg = groups_svg(gp, names=["a", "b"])
    assert len(gp.groups) == 4
    for g in gp.groups:
        lines = elements(svg, f"g{g.id}")
        strokes = {el.get("stroke") for el in lines if el.tag == NS + "line"}
        assert len([el for el in lines if el.tag == NS + "line"]) == len(g.folds)
        assert len(strokes) == 1
        assert len([el for el in lines if el.tag == NS + "rect"]) == 1  # legend swatch
    colours = [next(el.get("stroke") for el in elements(svg, f"g{g.id}") if el.tag == NS + "line") for g in gp.groups]
    assert len(set(colours)) == len(colours)
    # (2,0)-(2,1) is valley in b and mountain in a: one bidirectional ring on the sheet.
    rings = [el for el in elements(svg, "bidirectional") if "legend" not in el.get("class")]
    assert len(rings) == len(gp.bidirectional_edges) == 1


def test_actuators_drawing_one_bar_per_actuator():
    gp = _two_plans()
    svg = actuators_svg(gp)
    bars = elements(svg, "actuator")
    assert len(bars) == len(gp.edge_actuators) == 3
    assert len(elements(svg, "bidirectional")) >= 1
    assert {b.get("class") for b in bars} == {"actuator valley", "actuator bidirectional"}


def test_many_distinct_group_colours():
    c = group_colours(60)
    assert len(set(c)) == 60


def test_threads_drawn_in_their_groups_colours():
    """A thread has the colour its group has in the groups drawing (one colour table)."""
    from planner.drawings import threads_svg
    from planner.threads import threading_plan

    gp = _two_plans()
    th = threading_plan(gp.sheet, [list(g.folds) for g in gp.groups], group_ids=[g.id for g in gp.groups])
    assert th.num_threads > 0
    groups = groups_svg(gp)
    want = {g.id: next(el.get("stroke") for el in elements(groups, f"g{g.id}") if el.tag == NS + "line") for g in gp.groups}
    for route in elements(threads_svg(th), "thread"):
        assert {line.get("stroke") for line in route} == {want[int(route.get("data-group"))]}


def _tray32_group_plan():
    d = tray4().refined(8)
    a = d.fold_angles
    phases = tuple(Phase(np.flatnonzero(a == v), a[a == v], 0, 1) for v in np.unique(a[d.creases]))
    return d, group_plan([PhasePlan(d, phases, 5.0)])


def test_large_drawings_grow_with_the_side_and_draw_exactly_the_creases():
    """On a 32 × 32 tray the grid is a path of maximal lines (linear in the side, not one per
    hinge) and the merged crease lines cover exactly the creased hinges, each in its colour."""
    small, large = tray4().refined(4), tray4().refined(8)  # 16 × 16 (one line per hinge) and 32 × 32
    n = {}
    for d in (small, large):
        s = d.sheet
        svg = crease_pattern_svg(d)
        n[s.nx] = len(assert_grid_is_the_hinges(svg, s))
        assert n[s.nx] <= 4 * (s.nx + s.ny) < len(s.hinges)
        creases = elements(svg, "crease")
        assert all(el.tag == NS + "line" and el.find(f"{NS}title") is not None for el in creases)
        segs = np.stack([line_segment(el) for el in creases])
        hit = on_segments(edge_midpoints(s, np.arange(s.num_edges)), segs)  # (E, lines)
        a = d.fold_angles
        creased = np.zeros(s.num_edges, bool)
        creased[d.creases] = True
        assert not hit[~creased].any()  # no uncreased hinge (or boundary) is drawn as a crease
        for e in d.creases:
            (k,) = np.flatnonzero(hit[e])  # exactly one line, of the hinge's colour and dash
            el = creases[k]
            assert el.get("stroke") == (MOUNTAIN if a[e] < 0 else VALLEY)
            assert (el.get("stroke-dasharray") is not None) == (abs(a[e]) <= 135)
        if s.nx == 16:
            assert len(creases) == len(d.creases)  # small sheets: one line per hinge
        else:
            # one line per maximal run of equal angle (as the design file writes its creases)
            assert len(creases) == len(long_runs(s, a, d.creases)) < len(d.creases)
    assert n[32] <= 2.2 * n[16]  # linear in the side


def test_large_groups_and_actuators_drawings():
    """32 × 32: each group's merged lines cover exactly its folds; one bar per actuator."""
    d, gp = _tray32_group_plan()
    s = d.sheet
    svg = groups_svg(gp, names=["tray"])
    assert_grid_is_the_hinges(svg, s)
    for g in gp.groups:
        lines = [el for el in elements(svg, f"g{g.id}") if el.tag == NS + "line"]
        assert len(lines) < len(g.folds)
        hit = on_segments(edge_midpoints(s, np.arange(s.num_edges)), np.stack([line_segment(el) for el in lines]))
        folded = np.zeros(s.num_edges, bool)
        folded[[e for e, _ in g.folds]] = True
        assert hit[folded].any(axis=1).all() and not hit[~folded].any()
    svg = actuators_svg(gp)
    bars = elements(svg, "actuator")
    assert len(bars) == len(gp.edge_actuators) and all(b.tag == NS + "line" for b in bars)
    root = ET.fromstring(svg)
    kinds = {g.get("data-kind"): g.get("stroke") for g in root.iter(NS + "g") if g.get("class") == "actuator-bars"}
    assert kinds == {"valley": VALLEY, "mountain": MOUNTAIN}
