"""The thread-model orientation search prunes unthreadable prefixes (docs/design.md §3.6, §6):
it must give exactly the enumeration's best, worst, counts and error."""

from __future__ import annotations

import numpy as np
import pytest

from planner.design import Crease, Design
from planner.discrete import phase_plan
from planner.groups import group_plan, scaled_phase_plans
from planner.motion import Motion
from planner.orientation import reduced_combinations, thread_groups, thread_orientation_search
from planner.threads import NoThreadingError, threading_plan


def _staged(rng, n, name):
    """Full-length ±180° line folds on an n × n sheet, each on its own time window."""
    lines = []
    for _ in range(int(rng.integers(1, 4))):
        kind = rng.choice(["h", "v", "d"])
        c = int(rng.integers(1, n))
        if kind == "h":
            p, q = (0, c), (n, c)
        elif kind == "v":
            p, q = (c, 0), (c, n)
        else:
            c = 2 * int(rng.integers(-(n // 2) + 1, n // 2))
            lo, hi = max(0, -c), min(n, n - c)
            p, q = (lo, lo + c), (hi, hi + c)
        lines.append(Crease(p, q, float(rng.choice([-180.0, 180.0]))))
    seen, uniq = set(), []
    for ln in lines:
        if (ln.start, ln.end) not in seen:
            seen.add((ln.start, ln.end))
            uniq.append(ln)
    d = Design.from_creases(name, n, n, uniq)
    T = 60
    t = np.linspace(0, 1, T)
    a = np.zeros((T, d.sheet.num_edges))
    for ln in uniq:
        part = Design.from_creases("x", n, n, [ln]).fold_angles
        t0 = rng.uniform(0, 0.6)
        a += np.outer(np.clip((t - t0) / 0.3, 0, 1), part)
    return Motion(d, t, a, np.zeros(T))


@pytest.mark.parametrize("seed", range(6))
def test_pruned_thread_search_equals_the_enumeration(seed):
    rng = np.random.default_rng(seed)
    k = 3 if seed % 2 else 4
    plans = [phase_plan(_staged(rng, 4, f"d{i}")) for i in range(k)]
    sheet, _, scaled = scaled_phase_plans(plans)
    outcomes = []
    for search in (thread_orientation_search, _thread_orientation_search_enumerated):
        try:
            outcomes.append(search(sheet, scaled))
        except NoThreadingError as e:
            outcomes.append(str(e))
    assert outcomes[0] == outcomes[1]


def _thread_orientation_search_enumerated(sheet, scaled) -> dict:
    """:func:`planner.orientation.thread_orientation_search` by threading every combination (the reference)."""
    failures: list[NoThreadingError] = []
    best = worst = None
    count = 0
    for names, plans in reduced_combinations(scaled):
        count += 1
        gp = group_plan(plans)
        try:
            n = threading_plan(sheet, thread_groups(gp.groups), group_ids=[g.id for g in gp.groups]).num_threads
        except NoThreadingError as e:
            failures.append(e)
            continue
        if best is None or n < best[1]:
            best = (names, n)
        if worst is None or n > worst[1]:
            worst = (names, n)
    if best is None:
        raise failures[0]
    return {
        "best": int(best[1]),
        "worst": int(worst[1]),
        "best_orientations": best[0],
        "worst_orientations": worst[0],
        "combinations": count,
        "unthreadable": len(failures),
    }
