"""Orientation search (paper §6): exact best and worst, equal to brute force over 8^k."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.discrete import PhasePlan
from planner.orientation import (
    METRIC,
    OBJECTIVES,
    brute_force_orientations,
    distinct_orientations,
    enumerate_orientations,
    orientation_search,
    plan_metrics,
)
from planner.sheet import ORIENTATIONS, compose_orientations, sheet_for
from tests.helpers import tray4
from tests.test_groups import random_phase_plan


def instance(seed, k, nx=4, ny=None, pool_size=12, symmetric_first=False):
    rng = np.random.default_rng(seed)
    sheet = sheet_for(nx, ny or nx)
    pool = rng.choice(sheet.hinges, size=min(pool_size, len(sheet.hinges)), replace=False)
    plans = [random_phase_plan(rng, sheet, f"d{d}", max_phases=3, max_folds=5, pool=pool) for d in range(k)]
    if symmetric_first:
        plans[0] = symmetric_plan(sheet)
    return plans


def symmetric_plan(sheet):
    """A rotation-symmetric plan (the tray's creases, one phase)."""
    from planner.discrete import Phase

    d = tray4() if sheet.nx == 4 else tray4().refined(sheet.nx // 4)
    e = d.creases
    return PhasePlan(d, (Phase(e, np.sign(d.fold_angles[e]) * np.where(np.abs(d.fold_angles[e]) > 135, 180.0, 90.0), 0, 1),), 5.0)


def check_against_brute_force(plans):
    brute = brute_force_orientations(plans)
    for objective in OBJECTIVES:
        res = orientation_search(plans, objective)
        lo, hi = brute[objective]
        assert (res.best_value, res.worst_value) == (lo, hi), objective
        # The returned orientations attain the values.
        metric = METRIC[objective]
        assert plan_metrics([pp.oriented(o) for pp, o in zip(plans, res.best)])[metric] == lo
        assert plan_metrics([pp.oriented(o) for pp, o in zip(plans, res.worst)])[metric] == hi
        assert res.best[0] == res.worst[0] == "id"


@settings(max_examples=12, deadline=None)
@given(st.integers(0, 10**6), st.integers(1, 3))
def test_search_equals_brute_force_random(seed, k):
    check_against_brute_force(instance(seed, k))


@pytest.mark.parametrize("seed", range(3))
def test_search_equals_brute_force_with_a_symmetric_first_design(seed):
    """The first design's own symmetry reduces the second design's choices; still exact."""
    check_against_brute_force(instance(seed, 3, symmetric_first=True))


def test_search_equals_brute_force_on_a_rectangular_sheet():
    """A 4 × 2 sheet allows only id, r180, mx, my."""
    plans = instance(5, 3, nx=4, ny=2, pool_size=8)
    assert len(plans[0].design.sheet.allowed_orientations) == 4
    check_against_brute_force(plans)


def test_global_symmetry_leaves_every_metric_unchanged():
    plans = instance(11, 3)
    rng = np.random.default_rng(0)
    for _ in range(10):
        combo = rng.choice(ORIENTATIONS, size=3)
        base = plan_metrics([pp.oriented(o) for pp, o in zip(plans, combo)])
        for g in ORIENTATIONS:
            turned = [pp.oriented(compose_orientations(g, o)) for pp, o in zip(plans, combo)]
            assert plan_metrics(turned) == base
            # composing orientations = orienting twice
            assert all(
                np.array_equal(t.fold_angles_after(), pp.oriented(o).oriented(g).fold_angles_after())
                for t, pp, o in zip(turned, plans, combo)
            )


def test_symmetric_design_orientations_are_tried_once():
    """The tray is 4-fold rotation symmetric but chiral (its corner flaps all turn one way):
    two distinct oriented plans, a mirror apart."""
    sheet = sheet_for(4, 4)
    sym = distinct_orientations(symmetric_plan(sheet))
    assert sym.names == ("id", "mx") and set(sym.stabilizer) == {"id", "r90", "r180", "r270"}
    generic = distinct_orientations(instance(3, 1)[0])
    assert len(generic.names) == 8 and generic.stabilizer == ("id",)


def _fast_metric(objective):
    """Independent set-based evaluators of one combination of oriented plans."""

    def folds(pp):
        return [(int(e), float(a), p) for p, ph in enumerate(pp.phases) for e, a in zip(ph.edges, ph.angles)]

    def evaluate(plans):
        rows = [(e, a, d, p) for d, pp in enumerate(plans) for e, a, p in folds(pp)]
        if objective == "actuators":
            return len({e for e, _, _, _ in rows})
        if objective == "biedges":
            return len({e for e, a, _, _ in rows if a > 0} & {e for e, a, _, _ in rows if a < 0})
        sig = {}
        for e, a, d, p in rows:
            sig.setdefault((e, a), set()).add((d, p))
        return len({frozenset(v) for v in sig.values()})

    return evaluate


@pytest.mark.parametrize("objective,k", [("actuators", 6), ("biedges", 6), ("groups", 5)])
def test_large_k_search_is_exact_against_enumeration(objective, k):
    """k up to 6 (8^5 = 32768 combinations once the first is fixed): the bounded search equals
    plain enumeration of the space, and scores fewer nodes than the enumeration has leaves."""
    plans = instance(2, k, pool_size=10)
    res = orientation_search(plans, objective)
    (_, lo), (_, hi), count = enumerate_orientations(plans, _fast_metric(objective))
    assert res.distinct[0] == 8 and count == np.prod(res.distinct[1:]) >= 8 ** (k - 2)
    assert (res.best_value, res.worst_value) == (lo, hi)
    assert res.nodes < 2 * count


def test_enumerate_orientations_matches_search_for_small_k():
    plans = instance(4, 3)
    for objective in OBJECTIVES:
        metric = METRIC[objective]
        (bn, lo), (wn, hi), count = enumerate_orientations(plans, lambda pls: plan_metrics(pls)[metric])
        res = orientation_search(plans, objective)
        assert (lo, hi) == (res.best_value, res.worst_value)
        assert count == 64
