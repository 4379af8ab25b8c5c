"""Execution simulation: the phased plan driven the way the sheet's actuators run it (docs/design.md §3.9).

The paper's discrete plan (§3.3) is an approximation of the continuous motion that "needs
testing either in simulation or in a real system". This module is that test. The sheet is rigid
tiles on hinges; in phase p every hinge the phase commands is a torsional spring pulling toward
its target angle, and every other hinge is *held* at its angle (or, in the ``compliant`` model,
is a stiff spring at the last target it was commanded to). The sheet moves quasi-statically
(overdamped, no inertia, no gravity, no torque limits): from where phase p − 1 ended it follows
the projected gradient flow of the actuation energy

    E_p(θ) = ½ Σ_h w_h (θ_h − τ_h)²

over the rigid-origami constraint manifold (every interior vertex closes, ‖Π Rot − I‖_F ≤ 1e-9),
with Tachi's predictor–corrector (docs/design.md §3.2): predictor ``Δθ = −h (I − C⁺C) ∇E``
capped per hinge, Newton corrector ``Δθ = −C⁺ log Π``, and a step accepted only if E does not
rise and no hinge moves more than :data:`MAX_FRAME_DEG`. A phase *reaches* when every commanded
hinge is within :data:`REACH_TOL_DEG` of where its actuator stops (or of its nominal target, where
the rest of the sheet holds it there); it is *stuck* when the
projected gradient vanishes or the corrector cannot follow (the reason names the hinges left and
the vertices whose closure blocks, from the constraint's Lagrange multipliers, and says when a
hinge went the other way — another branch of the folding); it *crosses* when tiles pass through
each other at a sample (docs/design.md §3.10), which is a failure of that phase, not something
to skip. Flat and ±180° singular starts need no special case: the energy picks the branch.

Entry point: :func:`simulate_execution`. The refinement of plans that do not execute lives in
:mod:`planner.plan_refinement`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
from threadpoolctl import threadpool_limits

from .collision import describe_penetration, motion_penetration
from .continuous import _Flow, _System, closure_error_batch, sheet_linkage
from .design import Design, coarse_edges, fine_to_coarse
from .motion import Motion

#: A commanded hinge within this of where its actuator stops has reached (degrees).
REACH_TOL_DEG = 0.5
#: Largest per-hinge change of a predictor step (degrees).
MAX_STEP_DEG = 1.5
#: Largest per-hinge change between consecutive frames (degrees).
MAX_FRAME_DEG = 5.0
#: Models of the hinges a phase does not command.
HOLDING = ("held", "compliant")
#: Weight of a compliant hinge's spring relative to an actuator's.
COMPLIANT_WEIGHT = 100.0
#: Steps after which a long phase is checked for crossing tiles before it runs on (then every 4×).
_EARLY_CHECK = 10
#: Name of the model, as written to plan.json.
MODEL = "quasi-static actuation"

_PI = math.pi


@dataclass(frozen=True)
class PhaseCommand:
    """What one phase commands: hinges (edge indices) and their target angles (degrees)."""

    edges: np.ndarray
    angles: np.ndarray


@dataclass(frozen=True, eq=False)
class PhaseExecution:
    """The simulated run of one phase (``phase`` counts from 1; frame 0 is the flat start)."""

    phase: int
    commanded: np.ndarray  # edge indices
    targets: np.ndarray  # nominal target angles (degrees)
    reached: bool
    max_error: float  # degrees, largest |θ − actuator stop| over commanded hinges at the end
    frames: int  # frames this phase added
    reason: str | None = None
    status: str = "reached"  # reached | stuck | crossing | not run
    blocking_vertices: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class Execution:
    """A simulated execution of one design's phased plan.

    ``fold_angles`` (T, E) degrees, frame 0 flat; ``phase_of_frame`` (T,) 0 for the first frame,
    p for frames of phase p; ``energy`` (T,) the actuation energy of the frame's phase (radians², ½ Σ w (θ − τ)²);
    ``closure`` (T,) the largest vertex residual of each frame.
    """

    design: Design
    fold_angles: np.ndarray
    phase_of_frame: np.ndarray
    energy: np.ndarray
    closure: np.ndarray
    phases: tuple[PhaseExecution, ...]
    holding: str = "held"
    shortfall: float = 0.0
    info: dict = field(default_factory=dict)

    @property
    def reached(self) -> bool:
        return all(p.reached for p in self.phases)

    @property
    def first_failure(self) -> PhaseExecution | None:
        return next((p for p in self.phases if not p.reached), None)

    def as_motion(self) -> Motion:
        """The executed frames as a :class:`Motion` (times evenly spaced in [0, 1])."""
        T = len(self.fold_angles)
        return Motion(self.design, np.linspace(0.0, 1.0, max(T, 1)), self.fold_angles, self.closure, {"method": "execution"})

    def _mapped(self, design: Design, angles: np.ndarray, edge_map) -> "Execution":
        phases = tuple(
            PhaseExecution(r.phase, *edge_map(r.commanded, r.targets), r.reached, r.max_error, r.frames, r.reason,
                           r.status, r.blocking_vertices)
            for r in self.phases
        )
        return Execution(design, angles, self.phase_of_frame, self.energy, self.closure, phases, self.holding,
                         self.shortfall, dict(self.info))

    def refined(self, s: int) -> "Execution":
        """The same execution on the s-times finer sheet (each hinge's angle on its s sub-hinges)."""
        if s == 1:
            return self
        m = self.as_motion().refined(s)
        fine = self.design.sheet.refinement_edges(s)
        return self._mapped(m.design, m.fold_angles, lambda e, a: (fine[e].ravel(), np.repeat(a, s)))

    def oriented(self, orientation: str) -> "Execution":
        """The same execution on the sheet turned by a D4 element (a permutation of hinges)."""
        if orientation == "id":
            return self
        m = self.as_motion().oriented(orientation)
        o = self.design.sheet.orientation(orientation)
        return self._mapped(m.design, m.fold_angles, lambda e, a: (o.edges[e], a))

    def to_json(self, file: str | None = None) -> dict:
        """The ``designs[i].execution`` entry of plan.json (docs/design.md §4)."""
        out = {
            "file": file,
            "reached": self.reached,
            "model": MODEL,
            "holding": self.holding,
            "phases": [
                {
                    "phase": p.phase,
                    "reached": p.reached,
                    "status": p.status,
                    "max_error": round(float(p.max_error), 4),
                    "frames": int(p.frames),
                    "reason": p.reason,
                }
                for p in self.phases
            ],
        }
        return out


def commands_of(phase_plan) -> list[PhaseCommand]:
    """The commands of a :class:`planner.discrete.PhasePlan` (one per phase)."""
    return [PhaseCommand(np.asarray(ph.edges, np.int64), np.asarray(ph.angles, float)) for ph in phase_plan.phases]


# ----------------------------------------------------------------------------------------------
class _Kinematics:
    """Closure rows of the plan's hinges: the continuous planner's Newton corrector
    (:meth:`planner.continuous._Flow.correct`) and the projection of an energy gradient."""

    def __init__(self, design: Design, hinges: np.ndarray, tol: float):
        linkage = sheet_linkage(design.sheet)
        self.flow = _Flow(linkage, hinges, np.ones(linkage.num_edges), math.radians(MAX_STEP_DEG), tol=tol)
        self.system = self.flow.system
        self.tol = tol

    def correct(self, rho: np.ndarray, free: np.ndarray):
        """Newton on the full residual over ``free``; None when it does not converge."""
        return self.flow.correct(rho, free)

    def _matrix(self, rho: np.ndarray, free: np.ndarray):
        _, Wk, _ = self.system.kernel(rho)
        return self.system.build(Wk, self.system.plan(free))

    def projected(self, rho: np.ndarray, free: np.ndarray, g: np.ndarray):
        """``−(I − C⁺C) g`` over ``free``, and the constraint matrix C."""
        C = self._matrix(rho, free)
        return -(g - _System.min_norm(C, C @ g)), C

    def straight_line(self, rho, free, d, to_target, max_step):
        """Samples of the straight path to the targets, when the flow is one.

        If the projected gradient is the whole gradient (``d`` = ``to_target``: nothing blocks)
        and the closure stays exact along ``θ + s (τ − θ)``, ``s ∈ [0, 1]`` — a rigid rotation
        about fixed lines, the usual straight fold — the gradient flow of the quadratic energy
        follows that line, with the energy falling as (1 − s)². The line is sampled at
        ``max_step`` and accepted when every sample closes (one batched evaluation).
        """
        size = float(np.abs(to_target).max(initial=0.0))
        if size < 2 * max_step or np.abs(d - to_target).max() > 1e-9 * max(1.0, size):
            return None
        n = int(np.ceil(size / max_step))
        s = np.arange(1, n + 1) / n
        states = np.repeat(rho[None], n, axis=0)
        states[:, free] += s[:, None] * to_target[None]
        if np.abs(states[:, free]).max() > _PI + 1e-12:
            return None
        if closure_error_batch(self.system.compact, states).max(initial=0.0) > self.tol:
            return None
        return list(states)

    def blocking(self, rho: np.ndarray, free: np.ndarray, g: np.ndarray, top: int = 3) -> tuple[str, ...]:
        """Vertices whose closure holds the gradient back most (largest Lagrange multipliers)."""
        if len(free) == 0:
            return ()
        C = self._matrix(rho, free)
        Cg = C @ g
        A = C @ C.T
        A = A.toarray() if hasattr(A, "toarray") else A
        lam = np.linalg.lstsq(A + 1e-12 * np.eye(len(A)), Cg, rcond=None)[0]
        size = np.linalg.norm(lam.reshape(-1, 3), axis=1)
        order = np.argsort(-size)[:top]
        names = self.system.compact.vertex_names
        return tuple(names[i] for i in order if size[i] > 1e-6 * max(size.max(), 1e-30))


def _hinge_list(sheet, edges, values=None, limit: int = 3) -> str:
    items = []
    for k, e in enumerate(edges[:limit]):
        s = sheet.edge_label(int(e))
        if values is not None:
            s += f" at {values[k]:.3g}°"
        items.append(s)
    more = len(edges) - limit
    return ", ".join(items) + (f" and {more} more" if more > 0 else "")


def _actuator_stops(targets: np.ndarray, start: np.ndarray, shortfall: float, rng) -> np.ndarray:
    """Where each actuator stops: ``shortfall`` degrees short of its target (toward where the
    hinge starts), or, with ``rng``, a uniform error in [−shortfall, shortfall]; within ±180°."""
    if shortfall <= 0:
        return targets.copy()
    if rng is not None:
        stop = targets + rng.uniform(-shortfall, shortfall, size=len(targets))
    else:
        direction = np.sign(targets - start)
        direction[direction == 0] = -np.sign(targets[direction == 0])  # at its target: relax back
        stop = targets - shortfall * direction
    return np.clip(stop, -180.0, 180.0)


def simulate_execution(design: Design, commands: Sequence[PhaseCommand], **options) -> Execution:
    """Simulate ``commands`` (one per phase, in order) on ``design``'s sheet from flat.

    Options (keywords): ``holding`` is ``"held"`` (hinges a phase does not command are fixed at
    their angle) or ``"compliant"`` (hinges commanded in an earlier phase are springs of weight
    ``compliant_weight`` at their last nominal target, so a later phase can re-seat them).
    ``shortfall`` δ ≥ 0 makes every actuator stop δ degrees short of its target, or, with
    ``seed``, at a uniform random error in [−δ, δ]. A phase reaches when every commanded hinge
    is within ``reach_tol`` (0.5°) of where its actuator stops. The run stops at the first phase
    that does not reach (later phases are reported "not run"). ``prefix`` (an :class:`Execution`
    that reached, run with the same holding and shortfall) continues that execution: the result
    is its frames and phases followed by those of ``commands`` (numbered on), as one run of all
    the commands would give (with ``seed``, other random draws). Every frame closes to 1e-9;
    consecutive frames differ by at most :data:`MAX_FRAME_DEG` per hinge; the phase's energy
    never rises. Cost: O(frames × (closure terms + one constraint solve)) plus one penetration
    sweep per phase.
    """
    # multithreaded BLAS on these small dense systems is many times slower on a busy machine
    with threadpool_limits(limits=1, user_api="blas"):
        coarse = _coarse_execution(design, commands, options)
        return coarse if coarse is not None else _simulate(design, commands, **options)


def execution_reaches(design: Design, commands: Sequence[PhaseCommand], **options) -> bool:
    """``simulate_execution(design, commands, **options).reached``, with failing runs too on the
    coarsest grid the design lies on (only the outcome is returned, so no hinge needs naming):
    what the margin's bisection asks many times (docs/design.md §3.9)."""
    with threadpool_limits(limits=1, user_api="blas"):
        coarse = _coarse_execution(design, commands, options, failures=True)
        return (coarse if coarse is not None else _simulate(design, commands, **options)).reached


def _coarse_execution(design: Design, commands: Sequence[PhaseCommand], options: dict,
                      failures: bool = False) -> Execution | None:
    """The execution simulated on the coarsest grid the design and every command lie on
    (:meth:`Design.coarsening`), refined back; None when there is no coarser grid, when the run
    continues a ``prefix`` or a ``start``, when actuators get random errors (``seed``: each fine
    hinge has its own actuator), or when the coarse run fails (the design's own run then names
    its own hinges; with ``failures`` a failed coarse run is returned as it is, for callers that
    only read ``reached``). Uncreased, uncommanded hinges are held flat, so the fine tiles of a coarse
    tile move as one rigid piece and both runs are the same mechanism."""
    if any(options.get(k) is not None for k in ("seed", "start", "prefix")):
        return None
    s = design.coarsening()
    if s == 1:
        return None
    f2c = fine_to_coarse(design.sheet, s)
    coarse_cmds = []
    for cmd in commands:
        edges, angles = np.asarray(cmd.edges, np.int64), np.asarray(cmd.angles, float)
        ce = f2c[edges]
        if (ce < 0).any() or len(np.unique(edges)) != len(edges):
            return None
        u, inv, counts = np.unique(ce, return_inverse=True, return_counts=True)
        lo = np.full(len(u), np.inf)
        hi = np.full(len(u), -np.inf)
        np.minimum.at(lo, inv, angles)
        np.maximum.at(hi, inv, angles)
        if (counts != s).any() or (lo != hi).any():
            return None
        coarse_cmds.append(PhaseCommand(u, lo))
    ex = _simulate(design.coarsened(s), coarse_cmds, **options)
    if not ex.reached:
        return ex if failures else None
    idx = coarse_edges(design.sheet, s)
    A = np.zeros((len(ex.fold_angles), design.sheet.num_edges))
    A[:, idx] = ex.fold_angles[:, :, None]
    phases = tuple(
        PhaseExecution(r.phase, np.asarray(cmd.edges, np.int64), np.asarray(cmd.angles, float), r.reached,
                       r.max_error, r.frames, r.reason, r.status, r.blocking_vertices)
        for r, cmd in zip(ex.phases, commands)
    )
    return Execution(design, A, ex.phase_of_frame, ex.energy, ex.closure, phases, ex.holding, ex.shortfall,
                     dict(ex.info, coarsened=s))


def _simulate(
    design: Design,
    commands: Sequence[PhaseCommand],
    *,
    holding: str = "held",
    shortfall: float = 0.0,
    seed: int | None = None,
    reach_tol: float = REACH_TOL_DEG,
    max_step_deg: float = MAX_STEP_DEG,
    max_steps_per_phase: int = 4000,
    compliant_weight: float = COMPLIANT_WEIGHT,
    check_penetration: bool = True,
    segments: bool = True,
    start: np.ndarray | None = None,
    prefix: "Execution | None" = None,
    progress: Callable[[float], None] | None = None,
) -> Execution:
    if holding not in HOLDING:
        raise ValueError(f"holding must be one of {HOLDING}, got {holding!r}")
    if not (math.isfinite(shortfall) and shortfall >= 0):
        raise ValueError("shortfall must be a finite number of degrees ≥ 0")
    sheet = design.sheet
    E = sheet.num_edges
    commands = list(commands)
    before = [] if prefix is None else [r.commanded for r in prefix.phases]
    hinges = np.unique(np.concatenate([design.creases] + [c.edges for c in commands] + before + [np.zeros(0, np.int64)]))
    kin = _Kinematics(design, hinges.astype(np.int64), 1e-10)
    rng = np.random.default_rng(seed) if seed is not None else None
    rho = np.zeros(E) if start is None else np.deg2rad(np.asarray(start, float))
    frames = [rho.copy()]
    phase_of = [0]
    energy = [0.0]
    results: list[PhaseExecution] = []
    last_target = np.full(E, np.nan)  # nominal target each hinge was last commanded to (degrees)
    if prefix is not None:
        # continue an execution that reached: its frames, phases and last targets come first
        if not prefix.reached or start is not None:
            raise ValueError("prefix must be an execution that reached, and excludes start")
        frames = list(np.deg2rad(prefix.fold_angles))
        phase_of, energy, results = list(prefix.phase_of_frame), list(prefix.energy), list(prefix.phases)
        rho = frames[-1].copy()
        for r in prefix.phases:
            last_target[r.commanded] = r.targets
    max_step = math.radians(max_step_deg)
    frame_cap = math.radians(MAX_FRAME_DEG)
    tol = math.radians(reach_tol)
    failed = False
    p0 = len(results)
    for p, cmd in enumerate(commands, start=p0 + 1):
        if failed:
            results.append(PhaseExecution(p, np.asarray(cmd.edges, np.int64), np.asarray(cmd.angles, float), False,
                                          float("nan"), 0, "not run: an earlier phase failed", "not run"))
            continue
        cmd_e = np.asarray(cmd.edges, np.int64)
        stop_deg = _actuator_stops(np.asarray(cmd.angles, float), np.rad2deg(rho[cmd_e]), shortfall, rng)
        tau = np.zeros(E)
        w = np.zeros(E)
        tau[cmd_e] = np.deg2rad(stop_deg)
        w[cmd_e] = 1.0
        if holding == "compliant":
            springs = np.flatnonzero(~np.isnan(last_target))
            springs = springs[~np.isin(springs, cmd_e)]
            tau[springs] = np.deg2rad(last_target[springs])
            w[springs] = compliant_weight
            free_all = np.union1d(cmd_e, springs)
        else:
            free_all = cmd_e
        n0 = len(frames)
        status, reason, blocking = "reached", None, ()

        def E_of(r):
            d = r[free_all] - tau[free_all]
            return 0.5 * float((w[free_all] * d * d).sum())

        nominal = np.deg2rad(np.asarray(cmd.angles, float))

        def offsets(r):
            # a hinge is where it should be at its actuator's stop, or on its nominal target when
            # the rest of the sheet holds it there (a stack keeps a 179.7° actuator's hinge at 180°)
            return np.minimum(np.abs(r[cmd_e] - tau[cmd_e]), np.abs(r[cmd_e] - nominal))

        def err_of(r):
            return float(offsets(r).max(initial=0.0))

        clamped = np.zeros(E, bool)
        try_lines = segments
        e_now = E_of(rho)
        steps = 0
        stall = 0
        next_check = _EARLY_CHECK
        while err_of(rho) > tol:
            if steps >= max_steps_per_phase:
                status, reason = "stuck", f"no convergence after {max_steps_per_phase} steps"
                break
            free = free_all[~clamped[free_all]]
            g = w[free] * (rho[free] - tau[free])
            d, _ = kin.projected(rho, free, g) if len(free) else (np.zeros(0), None)
            size = float(np.abs(d).max(initial=0.0))
            if size < 1e-9:
                status = "stuck"
                blocking = kin.blocking(rho, free, g)
                reason = "the projected gradient vanishes"
                break
            line = kin.straight_line(rho, free, d, -(g / w[free]), max_step) if try_lines else None
            if line is not None:
                # the flow is a straight line to the targets (a rigid rotation): one batch
                for r in line:
                    frames.append(r)
                    phase_of.append(p)
                    energy.append(E_of(r))
                rho, e_now = line[-1], energy[-1]
                steps += len(line)
                continue
            try_lines = False
            h = min(1.0, max_step / size)
            accepted = None
            while h * size >= 1e-7:
                trial = rho.copy()
                trial[free] += h * d
                f = free
                newly = np.zeros(E, bool)
                c = None
                for _ in range(4):
                    over = np.abs(trial[f]) > _PI
                    if over.any():
                        trial[f[over]] = np.sign(trial[f[over]]) * _PI
                        newly[f[over]] = True
                        f = f[~over]
                    c = kin.correct(trial, f)
                    if c is None or (np.abs(c[f]) <= _PI).all():
                        break
                    trial = c
                if c is not None and (np.abs(c[f]) <= _PI + 1e-12).all():
                    e_new = E_of(c)
                    if e_new <= e_now + 1e-12 * max(1.0, e_now) and np.abs(c - rho).max() <= frame_cap:
                        accepted = (c, newly, e_new)
                        break
                h *= 0.5
            if accepted is None:
                status = "stuck"
                blocking = kin.blocking(rho, free, g)
                reason = "the sheet cannot move further along the energy (the closure constraints lock it)"
                break
            c, newly, e_new = accepted
            stall = stall + 1 if e_now - e_new < 1e-12 * max(1.0, e_now) else 0
            rho, e_now = c, e_new
            clamped |= newly
            frames.append(rho.copy())
            phase_of.append(p)
            energy.append(e_now)
            steps += 1
            if check_penetration and steps >= next_check:
                next_check *= 4
                # a long phase: stop early if tiles already crossed (the check after the phase cuts there)
                if motion_penetration(_execution(design, kin, frames, phase_of, energy, results, holding,
                                                 shortfall).as_motion()) is not None:
                    break
            if stall > 50:
                status = "stuck"
                blocking = kin.blocking(rho, free_all[~clamped[free_all]], w[free_all[~clamped[free_all]]] * (rho - tau)[free_all[~clamped[free_all]]])
                reason = "the energy no longer decreases"
                break
        err = math.degrees(err_of(rho))
        if status == "stuck":
            off = cmd_e[offsets(rho) > tol]
            cur = np.rad2deg(rho[off])
            tgt = np.rad2deg(tau[off])
            wrong = off[(np.sign(cur) != np.sign(tgt)) & (np.abs(cur) > reach_tol) & (tgt != 0)]
            msg = f"stuck: {_hinge_list(sheet, off, cur)} short of target"
            if len(wrong):
                k = int(np.flatnonzero(off == wrong[0])[0])
                msg += (f"; {sheet.edge_label(int(wrong[0]))} went to {cur[k]:.3g}° against a target of "
                        f"{tgt[k]:+.3g}° (another branch of the folding)")
            if blocking:
                msg += f"; blocked at vertex {', '.join(blocking)}"
            reason = f"{msg} ({reason})"
            failed = True
        results.append(PhaseExecution(p, cmd_e, np.asarray(cmd.angles, float), status == "reached", err,
                                      len(frames) - n0, reason, status, tuple(blocking)))
        last_target[cmd_e] = cmd.angles
        if check_penetration and len(frames) > n0:
            # a crossing fails the phase where it happens; later phases do not run
            ex = _execution(design, kin, frames, phase_of, energy, results, holding, shortfall)
            cut = _with_penetration(ex)
            if cut is not ex:
                frames, phase_of, energy = list(np.deg2rad(cut.fold_angles)), list(cut.phase_of_frame), list(cut.energy)
                results = list(cut.phases)
                failed = True
        if progress is not None:
            progress((p - p0) / max(len(commands), 1))
    return _execution(design, kin, frames, phase_of, energy, results, holding, shortfall)


def _execution(design, kin, frames, phase_of, energy, results, holding, shortfall) -> Execution:
    rho = np.array(frames)
    return Execution(design, np.rad2deg(rho), np.array(phase_of, np.int64), np.array(energy, float),
                     _closure(kin, rho), tuple(results), holding, float(shortfall))


def _closure(kin: _Kinematics, rho: np.ndarray, chunk: int = 256) -> np.ndarray:
    out = np.empty(len(rho))
    for i in range(0, len(rho), chunk):
        part = rho[i : i + chunk]
        out[i : i + chunk] = closure_error_batch(kin.system.compact, part)
    return out


def _with_penetration(ex: Execution) -> Execution:
    """The execution cut at its first frame where tiles cross; that phase fails as "crossing"."""
    pen = motion_penetration(ex.as_motion())
    if pen is None:
        return ex
    k = int(pen.sample)
    p = int(ex.phase_of_frame[k])
    what = describe_penetration(ex.design.sheet, pen)
    phases = []
    for r in ex.phases:
        if r.phase < p:
            phases.append(r)
        elif r.phase == p:
            first = int(np.flatnonzero(ex.phase_of_frame == p)[0])
            at = float(np.abs(ex.fold_angles[k, r.commanded] - r.targets).max(initial=0.0))
            phases.append(PhaseExecution(r.phase, r.commanded, r.targets, False, at, k - first + 1,
                                         f"tiles cross in frame {k - first + 1} of the phase: {what}", "crossing"))
        else:
            phases.append(PhaseExecution(r.phase, r.commanded, r.targets, False, float("nan"), 0,
                                         "not run: an earlier phase failed", "not run"))
    keep = slice(0, k + 1)
    return Execution(ex.design, ex.fold_angles[keep], ex.phase_of_frame[keep], ex.energy[keep], ex.closure[keep],
                     tuple(phases), ex.holding, ex.shortfall, dict(ex.info, crossing_frame=k))
