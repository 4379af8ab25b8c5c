"""SVG drawings of plans: crease patterns, groups with a legend, actuators."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from planner.colours import MOUNTAIN, VALLEY
from planner.design import Crease, Design
from planner.discrete import Phase, PhasePlan
from planner.drawings import actuators_svg, crease_pattern_svg, group_colours, groups_svg
from planner.groups import group_plan
from planner.sheet import sheet_for
from tests.helpers import tray4

NS = "{http://www.w3.org/2000/svg}"


def elements(svg: str, cls: str):
    root = ET.fromstring(svg)
    return [el for el in root.iter() if cls in (el.get("class") or "").split()]


def test_crease_pattern_colours_and_counts():
    d = tray4()
    svg = crease_pattern_svg(d)
    m, v = elements(svg, "mountain"), elements(svg, "valley")
    assert len(m) == int((d.fold_angles < 0).sum()) and len(v) == int((d.fold_angles > 0).sum())
    assert {el.get("stroke") for el in m} == {MOUNTAIN} and {el.get("stroke") for el in v} == {VALLEY}
    # ±90° dashed, ±180° solid.
    dashed = [el for el in m + v if el.get("stroke-dasharray")]
    assert len(dashed) == int((np.abs(d.fold_angles) == 90).sum())
    assert len(elements(svg, "grid")) == len(d.sheet.hinges)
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
