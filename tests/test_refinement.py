"""Refinement of phased plans that do not execute (docs/design.md §3.9).

The boat's third phase folds lines through the stack made by its first two ±180° folds; driven
as written, the coincident layers split on the first step and pass through each other. The
refinement detects the crossing and folds the stack's lines as a whole first, which executes.
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.continuous import continuous_plan
from planner.design import ACTUATOR_ANGLES
from planner.discrete import phase_plan
from planner.execution import REACH_TOL_DEG, commands_of, simulate_execution
from planner.formats import load_design
from planner.refinement import executable_phase_plan, folded_lines


@pytest.fixture(scope="module")
def boat():
    d = load_design("boat")
    m = continuous_plan(d)
    return d, m, phase_plan(m)


def test_boat_crossing_phase_is_detected(boat):
    d, _, pp = boat
    ex = simulate_execution(d, commands_of(pp))
    assert not ex.reached
    bad = ex.first_failure
    assert bad.phase == 3 and bad.status == "crossing"
    assert [r.status for r in ex.phases[:2]] == ["reached", "reached"]


def test_boat_is_refined_into_a_plan_that_executes(boat):
    d, m, pp = boat
    r = executable_phase_plan(pp, m, margin_budget=0)
    assert r.executable, [p.reason for p in r.execution.phases]
    assert len(r.changes) >= 1 and r.changes[0].startswith("phase 3: ")
    assert "line" in r.changes[0]
    # the first two phases are kept; every refined phase comes from phase 3 (0-based 2)
    assert r.source[:2] == (0, 1) and set(r.source[2:]) == {2}
    assert r.phase_plan.num_phases == len(r.source) > pp.num_phases
    for ph in r.phase_plan.phases:
        assert set(np.unique(ph.angles)) <= set(ACTUATOR_ANGLES)
    # the refined plan ends at the design and its execution is the one reported
    np.testing.assert_allclose(r.phase_plan.fold_angles_after(), pp.fold_angles_after())
    np.testing.assert_allclose(r.execution.fold_angles[-1][d.creases], d.fold_angles[d.creases], atol=REACH_TOL_DEG)
    again = simulate_execution(d, commands_of(r.phase_plan))
    assert again.reached
    np.testing.assert_allclose(again.fold_angles, r.execution.fold_angles, atol=1e-9)


def test_folded_lines_group_the_layers_of_a_stack(boat):
    d, _, pp = boat
    s = d.sheet
    before = pp.fold_angles_after(2)
    ph = pp.phases[2]
    lines = folded_lines(d, before, ph.edges)
    assert sum(len(x) for x in lines) == len(ph.edges)
    label = {int(e): s.edge_label(int(e)) for e in ph.edges}
    # y = 1 of the flap folded behind by the y = 2 fold lies on y = 3 of the middle layer
    wall = next(x for x in lines if "hinge (0,3)-(1,3)" in [label[int(e)] for e in x])
    names = {label[int(e)] for e in wall}
    assert "hinge (0,1)-(1,1)" in names and len(wall) == 16


def test_a_plan_that_executes_is_unchanged():
    d = load_design("airplane")
    m = continuous_plan(d)
    pp = phase_plan(m)
    r = executable_phase_plan(pp, m)
    assert r.executable and r.changes == () and r.phase_plan.phases == pp.phases
    assert r.source == tuple(range(pp.num_phases))
