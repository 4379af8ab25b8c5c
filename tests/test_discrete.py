"""Discrete planner (paper §3.3): optimal step functions, pauses and phases."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.design import Crease, Design
from planner.discrete import (
    DEFAULT_EPSILON,
    fewest_steps,
    greedy_segments,
    phase_plan,
    step_functions,
)
from planner.motion import Motion


def dp_fewest_steps(x: np.ndarray, eps: float) -> int:
    """Exact minimum by dynamic programming over all segmentations, O(T²)."""
    T = len(x)
    best = [0] + [10**9] * T  # best[j] = fewest steps covering x[:j]
    for j in range(1, T + 1):
        hi = lo = x[j - 1]
        for i in range(j - 1, -1, -1):  # last step covers x[i:j]
            hi, lo = max(hi, x[i]), min(lo, x[i])
            if hi - lo > 2 * eps + 1e-9:
                break
            best[j] = min(best[j], best[i] + 1)
    return best[T]


series = st.lists(st.floats(-180, 180, allow_nan=False), min_size=1, max_size=40)


@settings(max_examples=300, deadline=None)
@given(st.lists(series, min_size=1, max_size=4), st.sampled_from([0.5, 2.0, 5.0, 20.0]))
def test_greedy_equals_exact_dp(rows, eps):
    T = min(len(r) for r in rows)
    x = np.array([r[:T] for r in rows])
    got = fewest_steps(x, eps)
    assert got.tolist() == [dp_fewest_steps(r, eps) for r in x]


@settings(max_examples=150, deadline=None)
@given(st.lists(st.integers(-20, 20), min_size=2, max_size=60), st.sampled_from([1.0, 5.0, 10.0]))
def test_step_values_within_epsilon_and_change_only_at_steps(walk, eps):
    """Random walks (lots of equal runs and ties at exactly 2ε)."""
    x = np.cumsum(np.array(walk, float) * 2.5)
    design = Design(
        "w", _sheet(), np.where(np.arange(_sheet().num_edges) == _H, x[-1], 0.0)
    )
    angles = np.zeros((len(x), _sheet().num_edges))
    angles[:, _H] = x
    m = Motion(design, np.linspace(0, 1, len(x)), angles, np.zeros(len(x)))
    sf = step_functions(m, eps)
    assert sf.edges.tolist() == ([_H] if np.any(x != 0) or x[-1] != 0 else [])
    if len(sf.edges):
        v = sf.values[0]
        assert np.all(np.abs(v - x) <= eps + 1e-9)
        changes = int((v[1:] != v[:-1]).sum())
        assert changes + 1 == sf.steps[0] == dp_fewest_steps(x, eps)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 60), st.integers(1, 80), st.sampled_from([0.5, 3.0, 10.0]))
def test_row_and_column_sweeps_agree(seed, C, T, eps):
    rng = np.random.default_rng(seed)
    x = np.round(rng.normal(size=(C, T)).cumsum(axis=1) * 3)  # integer steps: many exact ties
    assert np.array_equal(greedy_segments(x, eps, "rows"), greedy_segments(x, eps, "blocks"))


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([1.0, 2.5, 5.0]), st.sampled_from([0.0, 1e-9, 1e-7]))
def test_near_equal_rows_segment_exactly_like_their_own_sweeps(seed, eps, noise):
    """Rows equal up to round-off share one sweep only where that is provably exact: samples
    on exact 2ε ties (integer walks) make the noise flip cuts, and those rows are redone."""
    rng = np.random.default_rng(seed)
    base = np.round(rng.normal(size=(3, 70)).cumsum(axis=1) * 2.5)
    x = base[rng.integers(0, 3, size=30)] + rng.normal(scale=noise, size=(30, 70))
    got = greedy_segments(x, eps)
    want = np.stack([greedy_segments(x[r : r + 1], eps, "rows")[0] for r in range(len(x))])
    assert np.array_equal(got, want)


def test_duplicate_rows_segment_like_distinct_rows():
    rng = np.random.default_rng(1)
    base = rng.normal(size=(3, 50)).cumsum(axis=1) * 4
    x = base[[0, 1, 0, 2, 1, 0]]
    got = greedy_segments(x, 3.0)
    for r in range(6):
        assert np.array_equal(got[r], greedy_segments(x[r : r + 1], 3.0)[0])


# ------------------------------------------------------------------ phases on synthetic motions
def _sheet():
    return Design.from_creases("x", 4, 4, []).sheet


_H = Design.from_creases("x", 4, 4, [Crease((0, 2), (1, 2), 90)]).creases[0]


def ramp(t, t0, t1):
    return np.clip((t - t0) / (t1 - t0), 0.0, 1.0)


def synthetic_motion(design, schedule, T=401):
    """Each crease follows ``schedule[e](t)`` (fraction of its final angle) — any time series."""
    t = np.linspace(0, 1, T)
    a = np.zeros((T, design.sheet.num_edges))
    for e in design.creases:
        a[:, e] = design.fold_angles[e] * schedule(e, t)
    return Motion(design, t, a, np.zeros(T))


TWO_FOLDS = Design.from_creases(
    "two", 4, 4, [Crease((0, 2), (4, 2), 90), Crease((2, 0), (2, 2), -90)]
)


def test_sequential_folds_give_one_phase_each():
    d = TWO_FOLDS
    horizontal = {e for e in d.creases if d.fold_angles[e] > 0}
    m = synthetic_motion(d, lambda e, t: ramp(t, 0.1, 0.45) if e in horizontal else ramp(t, 0.55, 0.9))
    pp = phase_plan(m)
    assert pp.num_phases == 2
    assert set(pp.phases[0].edges.tolist()) == horizontal
    assert set(pp.phases[1].edges.tolist()) == set(d.creases.tolist()) - horizontal
    assert np.all(pp.phases[0].angles == 90) and np.all(pp.phases[1].angles == -90)
    # The pause lies between the two ramps (within the ε-wide ends of the steps).
    assert 0.40 <= pp.phases[0].end <= pp.phases[1].start <= 0.60
    assert np.array_equal(pp.fold_angles_after(), d.fold_angles)


def test_simultaneous_folds_give_one_phase():
    d = TWO_FOLDS
    m = synthetic_motion(d, lambda e, t: ramp(t, 0.0, 1.0) ** (1 + (e % 3)))
    pp = phase_plan(m)
    assert pp.num_phases == 1
    assert sorted(pp.phases[0].edges.tolist()) == sorted(d.creases.tolist())
    assert np.array_equal(pp.fold_angles_after(), d.fold_angles)


def test_overshoot_pauses_at_the_global_maximum_and_rounds_ties_away_from_zero():
    """Crease A rises to 135° (its max), holds while B folds, then settles at 90°.

    While A holds at its max and B is at 0, every crease is stationary: a pause. The phase
    ending there records A at 135° rounded — a tie, which goes away from zero (180°)."""
    d = Design.from_creases("o", 4, 4, [Crease((0, 2), (4, 2), 90), Crease((2, 0), (2, 2), -90)])
    t = np.linspace(0, 1, 601)
    a = np.zeros((len(t), d.sheet.num_edges))
    A = [e for e in d.creases if d.fold_angles[e] > 0]
    B = [e for e in d.creases if d.fold_angles[e] < 0]
    a[:, A] = (135 * ramp(t, 0.0, 0.3) - 45 * ramp(t, 0.7, 0.9))[:, None]
    a[:, B] = (-90 * ramp(t, 0.4, 0.6))[:, None]
    pp = phase_plan(Motion(d, t, a, np.zeros(len(t))))
    assert pp.num_phases == 3
    p0, p1, p2 = pp.phases
    assert set(p0.edges.tolist()) == set(A) and np.all(p0.angles == 180)
    assert set(p1.edges.tolist()) == set(B) and np.all(p1.angles == -90)
    assert set(p2.edges.tolist()) == set(A) and np.all(p2.angles == 90)
    assert np.array_equal(pp.fold_angles_after(), d.fold_angles)


def test_fold_and_unfold_a_temporary_crease():
    """A hinge that is not a crease of the design folds and unfolds: it appears with angle 0."""
    d = Design.from_creases("u", 4, 4, [Crease((0, 2), (4, 2), 90)])
    tmp = d.sheet.edge_at((2, 0), (2, 1))
    t = np.linspace(0, 1, 301)
    a = np.zeros((len(t), d.sheet.num_edges))
    a[:, tmp] = 90 * ramp(t, 0.0, 0.3) - 90 * ramp(t, 0.7, 1.0)
    a[:, d.creases] = (90 * ramp(t, 0.35, 0.65))[:, None]
    pp = phase_plan(Motion(d, t, a, np.zeros(len(t))))
    assert [len(p) for p in pp.phases] == [1, len(d.creases), 1]
    assert pp.phases[0].edges.tolist() == [tmp] and pp.phases[0].angles.tolist() == [90]
    assert pp.phases[2].edges.tolist() == [tmp] and pp.phases[2].angles.tolist() == [0]
    assert np.array_equal(pp.fold_angles_after(), d.fold_angles)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 0.8), st.floats(0.05, 0.2)), min_size=3, max_size=3),
       st.sampled_from([1.0, 5.0, 10.0]))
def test_random_ramps_phases_end_at_design_and_partition_moves(ramps, eps):
    """Three crease lines ramp on random windows: the phases end at the design, every crease
    moves in at least one phase, and disjoint ramp windows (well separated) are in different
    phases."""
    d = Design.from_creases(
        "r", 4, 4, [Crease((0, 1), (4, 1), 90), Crease((0, 3), (4, 3), -90), Crease((2, 0), (2, 4), 180)]
    )
    line = {e: int(d.sheet.edge_name(e)[0][1] if d.sheet.edge_name(e)[0][1] == d.sheet.edge_name(e)[1][1] else 2) for e in d.creases}
    idx = {1: 0, 3: 1, 2: 2}
    w = [(a, a + b) for a, b in ramps]
    m = synthetic_motion(d, lambda e, t: ramp(t, *w[idx[line[e]]]), T=501)
    pp = phase_plan(m, eps)
    assert np.array_equal(pp.fold_angles_after(), d.fold_angles)
    moved = set().union(*(set(p.edges.tolist()) for p in pp.phases))
    assert moved == set(d.creases.tolist())
    grid = np.linspace(0, 1, 2001)
    for a in range(3):
        for b in range(3):
            gap = (grid > w[a][1]) & (grid < w[b][0])
            free = gap & ~np.any([(grid >= c0) & (grid <= c1) for c0, c1 in w], axis=0)
            if _longest_run(free) * (grid[1] - grid[0]) >= 0.02:
                pa = {i for i, p in enumerate(pp.phases) if any(idx[line[e]] == a for e in p.edges)}
                pb = {i for i, p in enumerate(pp.phases) if any(idx[line[e]] == b for e in p.edges)}
                assert max(pa) < min(pb)


def _longest_run(mask):
    best = run = 0
    for m in mask:
        run = run + 1 if m else 0
        best = max(best, run)
    return best


def test_oriented_and_refined_phase_plans_permute_hinges():
    d = TWO_FOLDS
    m = synthetic_motion(d, lambda e, t: ramp(t, 0.1, 0.45) if d.fold_angles[e] > 0 else ramp(t, 0.55, 0.9))
    pp = phase_plan(m)
    for o in d.sheet.allowed_orientations:
        po = pp.oriented(o)
        assert np.array_equal(po.fold_angles_after(), d.oriented(o).fold_angles)
        # Orienting the plan = planning the oriented motion.
        direct = phase_plan(m.oriented(o))
        assert [p.edges.tolist() for p in po.phases] == [p.edges.tolist() for p in direct.phases]
        assert [p.angles.tolist() for p in po.phases] == [p.angles.tolist() for p in direct.phases]
    pr = pp.refined(2)
    assert np.array_equal(pr.fold_angles_after(), d.refined(2).fold_angles)
    assert [len(p) for p in pr.phases] == [2 * len(p) for p in pp.phases]


def test_flat_motion_has_no_phases_and_epsilon_must_be_positive():
    d = Design.from_creases("flat", 4, 4, [])
    m = Motion(d, [0.0, 1.0], np.zeros((2, d.sheet.num_edges)), [0.0, 0.0])
    assert phase_plan(m).num_phases == 0
    with pytest.raises(ValueError):
        phase_plan(m, 0.0)
    assert DEFAULT_EPSILON < 45


# ------------------------------------------------------- fast sweeps equal the scalar sweep
@settings(max_examples=120, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.integers(1, 12),
    st.integers(2, 90),
    st.sampled_from([0.5, 3.0, 10.0]),
    st.sampled_from(["walk", "ties", "uniform", "ramps"]),
)
def test_monotone_piece_sweep_equals_scalar_sweep(seed, C, T, eps, kind):
    """The piece sweep (one binary search per monotone piece or step) and the method the
    planner picks for large inputs make exactly the scalar greedy's cuts: integer walks with
    exact 2ε ties, plateaus, noise, and ramps like planned motions."""
    from planner.discrete import _sweep_checked, _sweep_pieces, _sweep_rows

    rng = np.random.default_rng(seed)
    if kind == "walk":
        x = np.round(rng.normal(size=(C, T)).cumsum(axis=1) * 3)
    elif kind == "ties":
        x = np.cumsum(rng.choice([0.0, 0.0, 1.0, -1.0], size=(C, T)), axis=1) * eps
    elif kind == "uniform":
        x = rng.uniform(-180, 180, size=(C, T))
    else:
        t = np.linspace(0, 1, T)
        x = np.clip((t - rng.uniform(0, 0.7, (C, 1))) / 0.2, 0, 1) * rng.choice([-180, -90, 90, 180], (C, 1))
        x += rng.normal(scale=1e-9, size=x.shape) * (x != 0)
    width = 2 * eps + 1e-9
    want = _sweep_rows(x, width)
    assert np.array_equal(_sweep_pieces(x, width), want)
    assert np.array_equal(_sweep_checked(x, width), want)
    assert np.array_equal(greedy_segments(x, eps, "pieces"), greedy_segments(x, eps, "rows"))


def test_fast_sweep_equals_scalar_sweep_on_planned_motions():
    """Real continuous plans (two samples' motions, planned here) and staged simple folds:
    every method gives the scalar sweep's step functions."""
    import sys
    from pathlib import Path

    from planner.continuous import continuous_plan
    from planner.samples import load_sample

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
    from bench_discrete import synthetic_set

    series = [m.fold_angles for m in synthetic_set(8, np.random.default_rng(3), k=4)]
    series += [continuous_plan(load_sample(name)).fold_angles for name in ("bench", "airplane")]
    for a in series:
        x = a[:, (a != 0).any(axis=0)].T
        want = greedy_segments(x, DEFAULT_EPSILON, "rows")
        for method in ("auto", "pieces", "blocks"):
            assert np.array_equal(greedy_segments(x, DEFAULT_EPSILON, method), want), method


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([1.0, 5.0, 10.0]))
def test_pauses_and_phase_times_equal_the_definition_sample_by_sample(seed, eps):
    """Pauses from the step functions' values at every sample (the definition, O(C·T)) give
    the phase boundaries and the moved creases the planner finds: random ramps, overshoots,
    returns to 0 and simultaneous moves on four creases."""
    rng = np.random.default_rng(seed)
    sheet = _sheet()
    hinges = rng.choice(sheet.hinges, size=4, replace=False)
    T = 121
    t = np.linspace(0, 1, T)
    a = np.zeros((T, sheet.num_edges))
    for e in hinges:
        for _ in range(rng.integers(1, 3)):
            t0 = rng.choice([0.1, 0.3, 0.5, 0.7]) + rng.uniform(0, 0.05)
            a[:, e] += rng.choice([-180, -90, 45, 90, 180]) * ramp(t, t0, t0 + rng.uniform(0.05, 0.2))
    d = Design("r", sheet, a[-1].copy())
    m = Motion(d, t, a, np.zeros(T))
    pp = phase_plan(m, eps)
    sf = pp.steps
    v = sf.values  # (C, T)
    stationary = (v == 0) | (v == v.min(axis=1, keepdims=True)) | (v == v.max(axis=1, keepdims=True))
    change = np.any(v[:, 1:] != v[:, :-1], axis=0)
    heads = np.concatenate([[0], np.flatnonzero(change) + 1])
    pause = stationary[:, heads].all(axis=0)
    pause[0] = pause[-1] = True
    pauses = np.flatnonzero(pause)
    ends = np.concatenate([heads[1:] - 1, [T - 1]])
    assert len(pp.phases) == len(pauses) - 1
    for i, ph in enumerate(pp.phases):
        assert ph.start == t[ends[pauses[i]]] and ph.end == t[heads[pauses[i + 1]]]
        lo, hi = ends[pauses[i]], heads[pauses[i + 1]]
        moved = np.flatnonzero(np.any(v[:, lo + 1 : hi + 1] != v[:, lo:hi], axis=1))
        assert ph.edges.tolist() == sf.edges[moved].tolist()
