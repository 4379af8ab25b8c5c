"""Plans that pass their own simulation: refine a phased plan until its execution folds (docs/design.md §3.9).

:func:`executable_phase_plan` simulates a design's phases (:func:`planner.execution.simulate_execution`)
and, while a phase does not reach, tries refinements of that phase. Every phase target stays on the
actuator angle set {0, ±90°, ±180°}. In the order tried:

* ``lines``: the phase's hinges grouped by the line of the *folded* sheet they lie on before the
  phase (the hinges of all stacked layers along one line of the stack). The lines that fold
  alone — a rigid rotation of everything on one side, so every layer of the stack turns by the
  same angle and the layers stay together — are first driven to at most ±90° in one sub-phase,
  then the phase runs to its own targets. This is the stacked-layer case: a phase that folds a
  line through a stack made by earlier ±180° folds lets the coincident layers split apart on the
  first step (their split is a free mode of the rigid linkage, chosen by round-off) and pass
  through each other; folded as whole lines first they cannot split;
* ``lines one by one``: the same lines, one sub-phase each, in the order the continuous motion
  moves them (the unfolding released one folded line at a time; reversed, the folding folds one
  line at a time);
* ``hold``: keep the folds finished in earlier phases commanded (at their targets) during the
  phase, so the stack they made can flex instead of locking;
* ``cut``: split the phase at a time of the continuous motion into two sub-phases — first to
  the motion's angles at that time, rounded to actuator angles (nearest, or away from zero),
  then to the phase's own targets;
* ``staged``: fold every hinge of the phase to at most ±90° first, then to ±180°;
* ``order``: fire the hinges the motion finishes early first, the rest in a second sub-phase;
* ``merge``: fire the phase together with the one before it.

Each candidate is simulated only from the state before the phase it changes (the execution so far
is continued with ``prefix=``, see :func:`planner.execution.simulate_execution`), so a refinement
costs the simulation of the phases it changes and of those after it. A refinement is kept when
the simulation gets further (a later phase of the original plan is the first to fail, or nothing
fails); the search then continues from the refined plan, within a time budget. When several
candidates execute, the one with the largest compliant execution margin (:mod:`planner.margin`)
is preferred, as far as ``margin_budget`` allows. Each kept refinement is described in words for
the report. If nothing executes, the best plan found is returned with its failing execution: the
caller marks it not executable. Groups, actuators and threads are computed afterwards from the
refined phases.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .continuous import folded_line_groups
from .design import snap_to_actuator_angle
from .discrete import Phase, PhasePlan
from .execution import Execution, commands_of, simulate_execution
from .kinematics import vertex_closure
from .margin import execution_margin
from .motion import Motion

#: Default wall-time budget of the refinement search per design (seconds).
TIME_LIMIT = 15.0
#: Default wall time spent comparing the execution margins of refinements that execute (seconds).
#: Off by default: a margin costs several whole-plan simulations (about 1–2 s for an 8 × 8
#: design), more than the refinement itself; pass ``margin_budget=2.0`` to prefer robust plans.
MARGIN_BUDGET = 0.0
#: A margin (degrees) that is good enough: no further candidates are compared once one has it.
GOOD_MARGIN = 1.0
#: Angle (degrees) of the small rigid rotation that tests whether a line folds alone.
_PROBE_DEG = 1.0


@dataclass(frozen=True)
class Refinement:
    """The refined plan, its simulated execution, and what was changed (one line each).

    ``margins`` holds the execution margins (degrees, by holding model) of the chosen plan when
    the search computed them (it does when it compared refinements), else it is empty.
    """

    phase_plan: PhasePlan
    execution: Execution
    changes: tuple[str, ...]
    source: tuple[int, ...]  # for each refined phase, the original phase it came from (0-based)
    margins: dict = field(default_factory=dict)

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


def _cap90(a: np.ndarray) -> np.ndarray:
    return np.sign(a) * np.minimum(np.abs(a), 90.0)


def _prefix(ex: Execution, k: int) -> Execution | None:
    """The execution of its first ``k`` phases (all reached), or None for ``k = 0``."""
    if k <= 0:
        return None
    keep = ex.phase_of_frame <= k
    return Execution(ex.design, ex.fold_angles[keep], ex.phase_of_frame[keep], ex.energy[keep], ex.closure[keep],
                     ex.phases[:k], ex.holding, ex.shortfall, {})


# ----------------------------------------------------------------------------------------------
def folded_lines(design, before_deg: np.ndarray, edges: np.ndarray) -> list[np.ndarray]:
    """``edges`` grouped by the straight line of the folded sheet (at ``before_deg``) they lie on
    (:func:`planner.continuous.folded_line_groups`), in order of their first edge.

    In a flat stack made by ±180° folds, the hinges of every layer along one line of the stack
    form one group.
    """
    groups = folded_line_groups(design, np.deg2rad(before_deg), np.asarray(edges, np.int64))
    return sorted((np.sort(g) for g in groups), key=lambda g: int(g[0]))


def _folds_alone(design, before_rad: np.ndarray, edges: np.ndarray, signs: np.ndarray) -> bool:
    """Whether turning ``edges`` together by a small angle (signs ``signs``) keeps every vertex closed."""
    trial = before_rad.copy()
    trial[edges] += np.deg2rad(_PROBE_DEG) * signs
    if (np.abs(trial) > np.pi + 1e-12).any():
        return False
    base = float(vertex_closure(design.sheet, before_rad).max(initial=0.0))
    return float(vertex_closure(design.sheet, trial).max(initial=0.0)) <= base + 1e-9


def _line_candidates(design, phases: list[Phase], p: int, motion: Motion, before: np.ndarray):
    """The ``lines`` and ``lines one by one`` refinements of phase p (module doc)."""
    ph = phases[p]
    goal = ph.angles
    cap = _cap90(goal)
    move = (cap != before[ph.edges]) & (np.abs(goal) >= 90)
    if not move.any():
        return
    target = dict(zip(ph.edges.tolist(), cap.tolist()))
    rad = np.deg2rad(before)
    lo, hi = np.searchsorted(motion.times, [ph.start, ph.end])
    hi = min(max(hi, lo + 1), motion.num_samples - 1)
    lines = []
    for line in folded_lines(design, before, ph.edges[move]):
        tgt = np.array([target[int(e)] for e in line])
        signs = np.sign(tgt - before[line])
        if not _folds_alone(design, rad, line, signs):
            continue
        # when the motion has moved the line half-way to its sub-phase target
        traj = np.abs(motion.fold_angles[lo : hi + 1, line] - before[line]).mean(axis=1)
        half = 0.5 * np.abs(tgt - before[line]).mean()
        at = int(np.argmax(traj >= half)) if (traj >= half).any() else hi - lo + 1
        lines.append((at, int(line[0]), line, tgt, signs))
    if not lines:
        return
    lines.sort(key=lambda x: (x[0], x[1]))  # the motion's order
    full = _phase(ph.edges, ph.angles, ph.start, ph.end)
    seen = set()
    # as many lines as fold together, the longest first (a line through more layers) or in the
    # motion's order; each set all at once, then one line at a time in the motion's order
    for rank in (lambda x: (-len(x[2]), x[0], x[1]), lambda x: (x[0], x[1])):
        chosen, e_all, s_all = [], np.zeros(0, np.int64), np.zeros(0)
        for item in sorted(lines, key=rank):
            e = np.concatenate([e_all, item[2]])
            sg = np.concatenate([s_all, item[4]])
            if chosen and not _folds_alone(design, rad, e, sg):
                continue
            chosen.append(item)
            e_all, s_all = e, sg
        key = tuple(sorted(int(x[1]) for x in chosen))
        if key in seen:
            continue
        seen.add(key)
        chosen.sort(key=lambda x: (x[0], x[1]))
        n = sum(len(x[2]) for x in chosen)
        first = _phase(np.concatenate([x[2] for x in chosen]), np.concatenate([x[3] for x in chosen]), ph.start, ph.start)
        if not (len(first) == len(ph) and np.array_equal(first.angles, ph.angles)):
            yield ("lines", f"first folds {len(chosen)} line(s) of the stack as a whole ({n} hinges through every "
                            f"layer, to at most ±90°), then the rest", [first, full], [0, 0])
        if len(chosen) > 1:
            subs = [_phase(x[2], x[3], ph.start, ph.start) for x in chosen]
            yield ("lines one by one", f"folds {len(chosen)} lines of the stack ({n} hinges through every layer) one "
                                       f"at a time in the motion's order, to at most ±90°, then the rest",
                   subs + [full], [0] * (len(subs) + 1))


def _candidates(design, phases: list[Phase], p: int, motion: Motion):
    """(name, description, new phases, which original index each keeps) for failing phase p."""
    ph = phases[p]
    before = np.zeros(motion.design.sheet.num_edges)
    for q in phases[:p]:
        before[q.edges] = q.angles
    yield from _line_candidates(design, phases, p, motion, before)
    # hold: earlier folds stay commanded at their angles
    done = np.flatnonzero(before != 0)
    extra = done[~np.isin(done, ph.edges)]
    if len(extra):
        held = _phase(np.concatenate([ph.edges, extra]), np.concatenate([ph.angles, before[extra]]), ph.start, ph.end)
        yield ("hold", f"keeps {len(extra)} earlier folds commanded", [held], [0])
    # cut: sub-phases at times of the motion
    for frac in (0.5, 0.25, 0.75):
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
    half = _cap90(ph.angles)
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
    margin_budget: float = MARGIN_BUDGET,
    **simulate_options,
) -> Refinement:
    """The phase plan, refined until its simulated execution reaches the design (module doc).

    ``motion`` is the continuous motion the plan came from (its times locate the cuts and order
    the lines). Returns the first plan whose execution reaches — or, among those found while
    ``margin_budget`` seconds last, the one with the largest compliant margin — or the one that
    got furthest. A plan that executes as it is is returned unchanged (no margins computed).
    """
    design = phase_plan.design
    phases = list(phase_plan.phases)
    source = tuple(range(len(phases)))

    def run(ph, prefix=None, first=0):
        cmds = commands_of(PhasePlan(design, tuple(ph[first:]), phase_plan.epsilon))
        return simulate_execution(design, cmds, holding=holding, prefix=prefix, **simulate_options)

    ex = run(phases)
    changes: list[str] = []
    margins: dict = {}
    t0 = time.perf_counter()
    while not ex.reached and time.perf_counter() - t0 < time_limit:
        bad = ex.first_failure
        p = bad.phase - 1
        best = None
        executing = []
        for name, words, new, keep in _candidates(design, phases, p, motion):
            if time.perf_counter() - t0 >= time_limit:
                break
            lo = p - 1 if keep == [-1] else p
            cand = phases[:lo] + new + phases[p + 1 :]
            cand_source = source[:lo] + tuple(source[p] for _ in new) + source[p + 1 :]
            cex = run(cand, _prefix(ex, lo), lo)
            score = _progress(cex, cand_source)
            if score > _progress(ex, source) and (best is None or score > best[0]):
                best = (score, cand, cand_source, cex, f"phase {source[p] + 1}: {words}")
            if cex.reached:
                executing.append((cand, cand_source, cex, f"phase {source[p] + 1}: {words}"))
                if margin_budget <= 0 or time.perf_counter() - t0 >= time_limit:
                    break
                if _choose_robust(design, executing, holding, margin_budget, simulate_options):
                    break
        if executing:
            cand, cand_source, cex, note, margins = _most_robust(design, executing, holding, simulate_options)
            best = (None, cand, cand_source, cex, note)
        if best is None:
            break
        _, phases, source, ex, note = best
        changes.append(note)
    refined = PhasePlan(design, tuple(phases), phase_plan.epsilon, phase_plan.steps if not changes else None)
    return Refinement(refined, ex, tuple(changes), tuple(source), margins)


def _margins_of(design, phases, holding, simulate_options, deadline) -> dict:

    opts = {k: v for k, v in simulate_options.items() if k not in ("shortfall", "seed", "progress")}
    left = max(deadline - time.perf_counter(), 0.05)
    cmds = commands_of(PhasePlan(design, tuple(phases), 0.0))
    return execution_margin(design, cmds, holdings=("compliant",), time_limit=left, **opts)


def _choose_robust(design, executing: list, holding, budget: float, simulate_options) -> bool:
    """Compute the compliant margin of the newest executing candidate; True to stop searching
    (its margin is good enough, or the budget is spent)."""
    state = executing[-1]
    if len(state) == 4:
        start = time.perf_counter()
        spent = sum(x[5] for x in executing[:-1] if len(x) > 5)
        if spent >= budget:
            return True
        m = _margins_of(design, state[0], holding, simulate_options, start + budget - spent)
        executing[-1] = state + (m, time.perf_counter() - start)
    spent = sum(x[5] for x in executing)
    return executing[-1][4].get("compliant", 0.0) >= GOOD_MARGIN or spent >= budget


def _most_robust(design, executing: list, holding, simulate_options):
    """The executing candidate with the largest compliant margin (the first among equals)."""
    best = max(range(len(executing)),
               key=lambda i: (executing[i][4].get("compliant", -1.0) if len(executing[i]) > 4 else -1.0, -i))
    c = executing[best]
    return c[0], c[1], c[2], c[3], (c[4] if len(c) > 4 else {})
