"""Execution margins against hand-made cases whose margin is known (docs/design.md §3.9)."""

from __future__ import annotations

import numpy as np
import pytest

from planner.design import Design
from planner.execution import PhaseCommand, simulate_execution
from planner.families import simple_fold_design
from planner.kinematics import vertex_closure
from planner.margin import MARGIN_HI, MARGIN_RESOLUTION, execution_margin


def _cmd(design, edges):
    e = np.asarray(edges, np.int64)
    return PhaseCommand(e, design.fold_angles[e])


def test_single_straight_fold_has_the_whole_range():
    # a straight fold reaches wherever its actuator stops: no shortfall in [0, 3°] stops it
    d = simple_fold_design("line", 4, 4, [("x", 2, 90)])
    assert execution_margin(d, [_cmd(d, d.creases)]) == {"held": MARGIN_HI, "compliant": MARGIN_HI}


def test_second_fold_through_a_stack_needs_compliant_holding():
    # fold 1 stacks the sheet on x = 2 (180°); fold 2 runs y = 2 through both layers. Held, the
    # first fold stopped δ short leaves the layers at an angle and the y line cannot fold
    # (margin 0); compliant, the first fold is re-seated on 180° and the second runs.
    d = simple_fold_design("stack", 4, 4, [("x", 2, 180), ("y", 2, -180)])
    s = d.sheet
    x_line = [s.edge_at((2, j), (2, j + 1)) for j in range(4)]
    y_line = [s.edge_at((i, 2), (i + 1, 2)) for i in range(4)]
    cmds = [_cmd(d, x_line), _cmd(d, y_line)]
    m = execution_margin(d, cmds)
    assert m["held"] == 0.0
    assert m["compliant"] > 0.0
    stuck = simulate_execution(d, cmds, holding="held", shortfall=0.25)
    assert stuck.phases[0].reached and stuck.phases[1].status == "stuck"
    assert simulate_execution(d, cmds, holding="compliant", shortfall=m["compliant"]).reached


@pytest.fixture(scope="module")
def corner():
    # one box corner (a tray corner on a 2 × 2 sheet): two walls at 90°, the gusset's diagonal
    # at −180° and the hinge beside it at 180°, all in one phase
    c = Design.from_creases("corner", 2, 2, [((0, 1), (1, 1), 90), ((1, 1), (2, 1), 90), ((1, 0), (1, 1), 180),
                                             ((1, 1), (1, 2), 90), ((0, 0), (1, 1), -180)])
    assert vertex_closure(c.sheet, np.deg2rad(c.fold_angles)).max() < 1e-9
    return c


def test_box_corner_margin_is_set_by_the_reach_tolerance(corner):
    # With every actuator δ short the corner cannot close at all the stops at once; the flow
    # settles at a compromise about halfway between the stops and the nominal targets, so each
    # hinge is within the 0.5° reach tolerance of its stop or of its target only while δ/2 is:
    # the margin is twice the tolerance. One phase: the two holding models are the same.
    cmds = [_cmd(corner, corner.creases)]
    m = execution_margin(corner, cmds)
    assert m["held"] == m["compliant"]
    assert 0.9 < m["held"] < 1.1
    assert simulate_execution(corner, cmds, shortfall=m["held"]).reached
    assert not simulate_execution(corner, cmds, shortfall=m["held"] + MARGIN_RESOLUTION).reached
