"""Multi-design planner (paper §4, Theorem 1): common scale, signatures, groups, actuators."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.design import Crease, Design
from planner.discrete import Phase, PhasePlan, phase_plan
from planner.errors import DesignError
from planner.groups import (
    bidirectional_edges,
    common_scale,
    edge_actuators,
    group_plan,
    groups,
    scaled_phase_plans,
    signatures,
)
from planner.motion import Motion
from planner.sheet import sheet_for

ANGLES = (-180.0, -90.0, 0.0, 90.0, 180.0)


def random_phase_plan(rng, sheet, name="r", max_phases=4, max_folds=6, pool=None) -> PhasePlan:
    """Random phases over a small pool of hinges (so designs share hinges, as real ones do)."""
    pool = sheet.hinges if pool is None else pool
    phases = []
    for p in range(rng.integers(1, max_phases + 1)):
        n = rng.integers(1, max_folds + 1)
        e = np.sort(rng.choice(pool, size=min(n, len(pool)), replace=False))
        a = rng.choice(ANGLES, size=len(e))
        phases.append(Phase(e, a, p / 4, (p + 1) / 4))
    pp = PhasePlan(Design(name, sheet, np.zeros(sheet.num_edges)), tuple(phases), 5.0)
    return PhasePlan(Design(name, sheet, pp.fold_angles_after()), pp.phases, 5.0)


def random_instance(seed, k=3, nx=4):
    rng = np.random.default_rng(seed)
    sheet = sheet_for(nx, nx)
    pool = rng.choice(sheet.hinges, size=10, replace=False)
    return [random_phase_plan(rng, sheet, f"d{d}", pool=pool) for d in range(k)]


def check_groups(plans):
    gp = group_plan(plans)
    members = {g.id: set(g.folds) for g in gp.groups}
    # Every angled edge is in exactly one group.
    all_folds = [f for g in gp.groups for f in g.folds]
    assert len(all_folds) == len(set(all_folds))
    commanded = {(int(e), float(a)) for pp in plans for ph in pp.phases for e, a in zip(ph.edges, ph.angles)}
    assert set(all_folds) == commanded
    # Every phase of every design is exactly the union of the groups that fire in it.
    for d, pp in enumerate(plans):
        for p, ph in enumerate(pp.phases):
            union = set().union(*(members[g] for g in gp.phase_groups[d][p])) if gp.phase_groups[d][p] else set()
            assert union == {(int(e), float(a)) for e, a in zip(ph.edges, ph.angles)}
    # No two groups could be merged: some phase contains one and not the other.
    for g, h in itertools.combinations(gp.groups, 2):
        assert any((g.id in fired) != (h.id in fired) for per in gp.phase_groups for fired in per)
    return gp


def brute_force_min_groups(plans) -> int:
    """Fewest groups by brute force: the smallest partition of the angled edges such that every
    phase is a union of blocks (set partitions of up to ~8 elements)."""
    folds = sorted({(int(e), float(a)) for pp in plans for ph in pp.phases for e, a in zip(ph.edges, ph.angles)})
    phases = [{(int(e), float(a)) for e, a in zip(ph.edges, ph.angles)} for pp in plans for ph in pp.phases]

    def partitions(items):
        if not items:
            yield []
            return
        first, rest = items[0], items[1:]
        for part in partitions(rest):
            for i in range(len(part)):
                yield part[:i] + [[first] + part[i]] + part[i + 1 :]
            yield [[first]] + part

    best = len(folds)
    for part in partitions(folds):
        if len(part) >= best:
            continue
        if all(all(set(b) <= ph or not (set(b) & ph) for b in part) for ph in phases):
            best = len(part)
    return best


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10**6), st.integers(1, 4))
def test_random_instances_groups_are_a_minimal_partition(seed, k):
    check_groups(random_instance(seed, k))


def test_group_count_equals_brute_force_minimum():
    rng = np.random.default_rng(7)
    sheet = sheet_for(2, 2)
    pool = sheet.hinges[:4]
    checked = 0
    while checked < 15:
        plans = [random_phase_plan(rng, sheet, f"d{d}", max_phases=3, max_folds=3, pool=pool) for d in range(2)]
        folds = {(int(e), float(a)) for pp in plans for ph in pp.phases for e, a in zip(ph.edges, ph.angles)}
        if len(folds) > 8:  # set-partition brute force stays small
            continue
        assert len(groups(plans)) == brute_force_min_groups(plans)
        checked += 1


def test_signatures_edge_actuators_and_bidirectional_by_hand():
    sheet = sheet_for(4, 4)
    h = sheet.hinges
    a = PhasePlan(Design("a", sheet, np.zeros(sheet.num_edges)),
                  (Phase(np.array([h[0], h[1]]), np.array([90.0, -90.0]), 0, 0.5),
                   Phase(np.array([h[2]]), np.array([180.0]), 0.5, 1)), 5.0)
    b = PhasePlan(Design("b", sheet, np.zeros(sheet.num_edges)),
                  (Phase(np.array([h[0], h[1], h[3]]), np.array([90.0, 90.0, -180.0]), 0, 1),), 5.0)
    sig = signatures([a, b])
    assert sig[(int(h[0]), 90.0)] == ((0, 0), (1, 0))
    assert sig[(int(h[1]), -90.0)] == ((0, 0),)
    assert sig[(int(h[1]), 90.0)] == ((1, 0),)
    assert sig[(int(h[2]), 180.0)] == ((0, 1),)
    gs = groups([a, b])
    assert [g.signature for g in gs] == [((0, 0),), ((0, 0), (1, 0)), ((0, 1),), ((1, 0),)]
    assert gs[3].folds == ((int(h[1]), 90.0), (int(h[3]), -180.0))
    assert edge_actuators([a, b]).tolist() == sorted(int(x) for x in h[:4])
    assert bidirectional_edges([a, b]).tolist() == [int(h[1])]
    assert group_plan([a, b]).metrics == {"actuators": 4, "groups": 4, "bidirectional_edges": 1, "phases": 3}


def test_common_scale_lcm_and_refusal():
    assert common_scale([sheet_for(4, 4), sheet_for(8, 8)]) == (sheet_for(8, 8), (2, 1))
    assert common_scale([sheet_for(4, 4), sheet_for(6, 6)]) == (sheet_for(12, 12), (3, 2))
    assert common_scale([sheet_for(2, 4), sheet_for(3, 6)]) == (sheet_for(6, 12), (3, 2))
    with pytest.raises(DesignError, match="aspect ratio 2:3.*cannot share"):
        common_scale([sheet_for(4, 4), sheet_for(4, 6)], ["tray", "long"])
    with pytest.raises(DesignError, match="larger than the supported"):
        common_scale([sheet_for(255, 255), sheet_for(254, 254)])


def _line_motion(design, T=121):
    t = np.linspace(0, 1, T)
    return Motion(design, t, np.outer(t, design.fold_angles), np.zeros(T))


def test_tray_4x4_scaled_into_an_8x8_plan():
    """A 4 × 4 design with an 8 × 8 one: the 4 × 4 is scaled by 2 and its phases end at the
    refined design on the 8 × 8 sheet."""
    small = Design.from_creases("small", 4, 4, [Crease((0, 2), (4, 2), 180)])
    big = Design.from_creases("big", 8, 8, [Crease((4, 0), (4, 8), -90)])
    plans = [phase_plan(_line_motion(small)), phase_plan(_line_motion(big))]
    sheet, scales, scaled = scaled_phase_plans(plans)
    assert (sheet.nx, sheet.ny, scales) == (8, 8, (2, 1))
    assert np.array_equal(scaled[0].fold_angles_after(), small.refined(2).fold_angles)
    assert np.array_equal(scaled[1].fold_angles_after(), big.fold_angles)
    gp = check_groups(scaled)
    # Both lines cross the centre: the 4 × 4 fold at y = 2 is the 8 × 8 line y = 4.
    assert gp.metrics == {"actuators": 16, "groups": 2, "bidirectional_edges": 0, "phases": 2}


def _reference_signatures(phase_plans):
    """The definition, directly: for every commanded (hinge, angle), the (design, phase) pairs."""
    out = {}
    for d, pp in enumerate(phase_plans):
        for p, ph in enumerate(pp.phases):
            for e, a in zip(ph.edges.tolist(), ph.angles.tolist()):
                out.setdefault((e, float(a)), set()).add((d, p))
    return {k: tuple(sorted(v)) for k, v in sorted(out.items())}


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 5))
def test_vectorised_signatures_and_groups_equal_the_definition(seed, k):
    rng = np.random.default_rng(seed)
    sheet = sheet_for(4, 4)
    pool = rng.choice(sheet.hinges, size=10, replace=False)
    plans = [random_phase_plan(rng, sheet, f"d{i}", pool=pool) for i in range(k)]
    want = _reference_signatures(plans)
    got = signatures(plans)
    assert list(got.items()) == list(want.items())
    by_sig = {}
    for ae, sig in want.items():
        by_sig.setdefault(sig, []).append(ae)
    assert [(g.id, g.folds, g.signature) for g in groups(plans)] == [
        (i + 1, tuple(sorted(by_sig[s])), s) for i, s in enumerate(sorted(by_sig))
    ]
    gp = group_plan(plans)
    hinges = {e for e, _ in want}
    assert gp.edge_actuators.tolist() == sorted(hinges)
    assert gp.bidirectional_edges.tolist() == sorted(
        e for e in hinges if (e, 90.0) in want or (e, 180.0) in want if (e, -90.0) in want or (e, -180.0) in want
    )
