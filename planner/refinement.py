"""Plans that pass their own simulation: refine a phased plan until its execution folds (docs/design.md §3.9).

:func:`executable_phase_plan` simulates a design's phases (:func:`planner.execution.simulate_execution`)
and, while a phase does not reach, tries refinements of that phase, re-simulating each:

* ``hold``: keep the folds finished in earlier phases commanded (as springs at their targets)
  during the phase, so the stack they made can flex instead of locking;
* ``cut``: split the phase at a time of the continuous motion into two sub-phases — first to
  the motion's angles at that time, rounded to actuator angles (nearest, or away from zero),
  then to the phase's own targets;
* ``staged``: fold every hinge of the phase to at most ±90° first, then to ±180°;
* ``order``: fire the hinges the motion finishes early first, the rest in a second sub-phase;
* ``merge``: fire the phase together with the one before it.

A refinement is kept when the simulation gets further (a later phase of the original plan is
the first to fail, or nothing fails); the search then continues from the refined plan, within a
time budget. Each kept refinement is described in words for the report. If nothing executes, the
best plan found is returned with its failing execution: the caller marks it not executable.
Groups, actuators and threads are computed afterwards from the refined phases.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .design import snap_to_actuator_angle
from .discrete import Phase, PhasePlan
from .execution import Execution, commands_of, simulate_execution
from .motion import Motion

#: Default wall-time budget of the refinement search per design (seconds).
TIME_LIMIT = 15.0


@dataclass(frozen=True)
class Refinement:
    """The refined plan, its simulated execution, and what was changed (one line each)."""

    phase_plan: PhasePlan
    execution: Execution
    changes: tuple[str, ...]
    source: tuple[int, ...]  # for each refined phase, the original phase it came from (0-based)

    @property
    def executable(self) -> bool:
        return self.execution.reached


def _progress(ex: Execution, source: tuple[int, ...]) -> tuple[int, int]:
    """How far an execution got: (original phase of the first failure, refined phases reached)."""
    bad = ex.first_failure
    if bad is None:
        return (10**9, len(ex.phases))
    return (source[bad.phase - 1], bad.phase - 1)


def _phase(edges, angles, start, end) -> Phase:
    e = np.asarray(edges, np.int64)
    a = np.asarray(angles, float)
    order = np.argsort(e, kind="stable")
    return Phase(e[order], a[order], float(start), float(end))


def _angles_at(motion: Motion, t: float, edges: np.ndarray) -> np.ndarray:
    k = int(np.clip(np.searchsorted(motion.times, t), 0, motion.num_samples - 1))
    return motion.fold_angles[k, edges]


def _round_away(a: np.ndarray) -> np.ndarray:
    """Actuator angle at or beyond |a| (within 20°): 134° → 180°, 95° → 90°."""
    return np.sign(a) * np.minimum(np.ceil(np.abs(a) / 90.0 - 0.22) * 90.0, 180.0)


def _candidates(phases: list[Phase], p: int, motion: Motion):
    """(name, description, new phases, which original index each keeps) for failing phase p."""
    ph = phases[p]
    before = np.zeros(motion.design.sheet.num_edges)
    for q in phases[:p]:
        before[q.edges] = q.angles
    # hold: earlier folds stay commanded at their angles
    done = np.flatnonzero(before != 0)
    extra = done[~np.isin(done, ph.edges)]
    if len(extra):
        held = _phase(np.concatenate([ph.edges, extra]), np.concatenate([ph.angles, before[extra]]), ph.start, ph.end)
        yield ("hold", f"keeps {len(extra)} earlier folds commanded", [held], [0])
    # cut: sub-phases at times of the motion
    for frac in (0.5, 0.25, 0.75, 0.375, 0.625):
        t = ph.start + frac * (ph.end - ph.start)
        a = _angles_at(motion, t, ph.edges)
        for rule, rounded in (("nearest", snap_to_actuator_angle(a)), ("away", _round_away(a))):
            start_angles = before[ph.edges]
            move = rounded != start_angles
            if not move.any() or np.array_equal(rounded, ph.angles):
                continue
            first = _phase(ph.edges[move], rounded[move], ph.start, t)
            yield (f"cut {frac:g} {rule}", f"split at t = {t:.3f} of the motion (targets rounded {rule})",
                   [first, _phase(ph.edges, ph.angles, t, ph.end)], [0, 0])
    # staged: ±90 first
    start_angles = before[ph.edges]
    half = np.sign(ph.angles) * np.minimum(np.abs(ph.angles), 90.0)
    if (np.abs(ph.angles) == 180).any() and (np.abs(start_angles) < 90).any():
        yield ("staged", "folds its ±180° hinges to ±90° first",
               [_phase(ph.edges, half, ph.start, ph.end), _phase(ph.edges, ph.angles, ph.start, ph.end)], [0, 0])
    # order: hinges the motion finishes early go first
    lo, hi = np.searchsorted(motion.times, [ph.start, ph.end])
    hi = min(max(hi, lo + 1), motion.num_samples - 1)
    traj = motion.fold_angles[lo : hi + 1, ph.edges]
    close = np.abs(traj - ph.angles[None]) <= 5.0
    done_at = np.where(close.any(axis=0), np.argmax(close, axis=0), len(traj))
    early = done_at <= np.median(done_at)
    if 0 < early.sum() < len(early):
        yield ("order", f"fires {int(early.sum())} hinges the motion finishes first, then the other {int((~early).sum())}",
               [_phase(ph.edges[early], ph.angles[early], ph.start, ph.end), _phase(ph.edges, ph.angles, ph.start, ph.end)],
               [0, 0])
    # merge with the previous phase
    if p > 0:
        prev = phases[p - 1]
        keep = ~np.isin(prev.edges, ph.edges)
        merged = _phase(np.concatenate([prev.edges[keep], ph.edges]), np.concatenate([prev.angles[keep], ph.angles]),
                        prev.start, ph.end)
        yield ("merge", "fires it together with the phase before", [merged], [-1])


def executable_phase_plan(
    phase_plan: PhasePlan,
    motion: Motion,
    *,
    holding: str = "held",
    time_limit: float = TIME_LIMIT,
    **simulate_options,
) -> Refinement:
    """The phase plan, refined until its simulated execution reaches the design (module doc).

    ``motion`` is the continuous motion the plan came from (its times locate the cuts).
    Returns the first plan whose execution reaches, or the one that got furthest.
    """
    design = phase_plan.design
    phases = list(phase_plan.phases)
    source = tuple(range(len(phases)))

    def run(ph):
        return simulate_execution(design, commands_of(PhasePlan(design, tuple(ph), phase_plan.epsilon)),
                                  holding=holding, **simulate_options)

    ex = run(phases)
    changes: list[str] = []
    t0 = time.perf_counter()
    while not ex.reached and time.perf_counter() - t0 < time_limit:
        bad = ex.first_failure
        p = bad.phase - 1
        best = None
        for name, words, new, keep in _candidates(phases, p, motion):
            if time.perf_counter() - t0 >= time_limit:
                break
            lo = p - 1 if keep == [-1] else p
            cand = phases[:lo] + new + phases[p + 1 :]
            cand_source = source[:lo] + tuple(source[p] for _ in new) + source[p + 1 :]
            cex = run(cand)
            score = _progress(cex, cand_source)
            if score > _progress(ex, source) and (best is None or score > best[0]):
                best = (score, cand, cand_source, cex, f"phase {source[p] + 1}: {words}")
                if cex.reached:
                    break
        if best is None:
            break
        _, phases, source, ex, note = best
        changes.append(note)
    refined = PhasePlan(design, tuple(phases), phase_plan.epsilon, phase_plan.steps if not changes else None)
    return Refinement(refined, ex, tuple(changes), tuple(source))
