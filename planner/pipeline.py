"""The planning pipeline: designs → one sheet, its groups, actuators and phased plan (paper Fig. 2).

:func:`plan` composes the stages of docs/design.md §3 — continuous plan per design (§3.2), discrete
plan (§3.3), common scale (§4), orientation search (§6), groups and actuators (§4, Theorem 1),
threading for the thread model (§5) — and returns a frozen :class:`Plan` that holds every
intermediate result and renders the output files (docs/design.md §4). The CLI, the REST API and the
viewer all call this one function. Motions are planned once per design, in the design's own
frame; scaling and orienting only permute hinges of the resulting phase plans.
"""

from __future__ import annotations

import json
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from . import drawings, limits
from .continuous import continuous_plan
from .design import Design
from .discrete import DEFAULT_EPSILON, PhasePlan, phase_plan
from .errors import DesignError, PlanningError
from .execution import Execution, commands_of
from .fabrication import fabrication_builders
from .folded_state import folded_state
from .formats.fold import write_motion_fold
from .formats.names import design_files, file_stem
from .formats.plan import PLAN_SCHEMA, phases_csv, plan_json  # noqa: F401 (PLAN_SCHEMA re-exported)
from .groups import Group, GroupPlan, group_plan, scaled_phase_plans
from .margin import execution_margin
from .motion import Motion
from .orientation import METRIC, OBJECTIVES, OrientationSearch, orientation_searches, thread_groups, thread_orientation_search
from .refinement import Refinement, executable_phase_plan
from .sheet import Sheet
from .threads import threading_plan
from .user_motion import validate_motion
from .wiring import DEFAULT_LAYERS, check_wiring_parameters, wiring_for_plan

__all__ = ["DEFAULT_EPSILON", "MODELS", "Plan", "plan", "write_outputs"]

MODELS = ("edge", "thread")

Progress = Callable[[str, float], None]


@dataclass(frozen=True, eq=False)
class Plan:
    """A complete plan for one sheet and k designs (docs/design.md §3, §4).

    ``designs``, ``motions`` and ``phases`` are per design, scaled to the common ``sheet`` and
    oriented by ``orientations``; ``scales`` the integer refinement of each; ``groups`` the
    minimum groups; ``group_plan`` the union with edge actuators and bidirectional hinges;
    ``threading`` the thread model's threads and actuators (None for the edge model);
    ``searches`` the orientation search per objective; ``report`` best and worst per objective
    (paper Table V); ``metrics`` the chosen plan's numbers; ``plan_json`` the plan.json document.
    """

    sheet: Sheet
    model: str
    objective: str
    epsilon: float
    designs: tuple[Design, ...]
    motions: tuple[Motion, ...]
    orientations: tuple[str, ...]
    scales: tuple[int, ...]
    phases: tuple[PhasePlan, ...]
    groups: tuple[Group, ...]
    group_plan: GroupPlan
    threading: object | None
    searches: dict
    metrics: dict
    report: dict
    plan_json: dict
    timings: dict = field(default_factory=dict)
    executions: tuple[Execution | None, ...] = ()
    refinements: tuple[tuple[str, ...], ...] = ()
    margins: tuple[dict | None, ...] = ()
    wiring: object | None = None  # planner.wiring.Wiring (docs/design.md §3.11)

    @property
    def executable(self) -> bool:
        """Every design's simulated execution reaches it (True when execution was not simulated)."""
        return all(ex is None or ex.reached for ex in self.executions)

    def file_builders(self) -> dict[str, Callable[[], bytes]]:
        """Every output file by name, as a function that writes it: plan.json, phases.csv, the
        SVG drawings, each design's motion and simulated execution as FOLD animations and its
        folded shape as STL and GLB, and for a wired plan the fabrication drawings and bill of
        materials (docs/design.md §4). The web app builds heavy files only when downloaded."""
        out: dict[str, Callable[[], bytes]] = {
            "plan.json": lambda: (json.dumps(self.plan_json, indent=1) + "\n").encode(),
            "phases.csv": lambda: phases_csv(self).encode(),
        }
        for name, draw in drawings.drawing_builders(self, file_stem).items():
            out[name] = lambda draw=draw: draw().encode()
        for d, m in zip(self.designs, self.motions):
            out[design_files(d.name)["motion"]] = lambda m=m: write_motion_fold(m).encode()
        for d, ex in zip(self.designs, self.executions):
            if ex is not None:
                out[design_files(d.name)["execution"]] = lambda ex=ex: write_motion_fold(
                    ex.as_motion(), {"selffold:phase": ex.phase_of_frame.tolist()}
                ).encode()
        for d in self.designs:
            names = design_files(d.name)
            out[names["stl"]] = lambda d=d: _mesh_bytes(d, "stl")
            out[names["glb"]] = lambda d=d: _mesh_bytes(d, "glb")
        if self.wiring is not None:  # fabrication drawings and bill of materials (docs/design.md §3.11)
            out.update(fabrication_builders(self))
        return out

    def files(self) -> dict[str, bytes]:
        """Every output file by name (:meth:`file_builders`, written)."""
        return {name: write() for name, write in self.file_builders().items()}


def _mesh_bytes(design: Design, kind: str) -> bytes:
    from .formats.mesh import glb_bytes, stl_bytes  # trimesh: ~200 ms, only when meshes are written

    return (stl_bytes if kind == "stl" else glb_bytes)(folded_state(design))


def execution_file(name: str) -> str:
    """File name of a design's simulated execution (docs/design.md §4)."""
    return design_files(name)["execution"]


def write_outputs(plan: Plan, directory) -> list[Path]:
    """Write :meth:`Plan.files` into ``directory`` (created if needed); returns the paths."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, data in plan.files().items():
        p = d / name
        p.write_bytes(data)
        paths.append(p)
    return paths


# ------------------------------------------------------------------------------ stages
def _unique_names(designs: Sequence[Design]) -> list[Design]:
    seen: dict[str, int] = {}
    out = []
    for d in designs:
        stem = file_stem(d.name)
        n = seen.get(stem, 0) + 1
        seen[stem] = n
        out.append(d if n == 1 else Design(f"{d.name}-{n}", d.sheet, d.fold_angles, d.description, d.root))
    return out


def _check_motion(design: Design, motion: Motion, k: int, supplied: bool = False) -> Motion:
    if motion.design.sheet != design.sheet:
        raise DesignError(
            f"the motion is on a {motion.design.sheet.nx}×{motion.design.sheet.ny} sheet but the design is "
            f"{design.sheet.nx}×{design.sheet.ny}",
            f"motion {k} ({design.name})",
        )
    if supplied:
        # A caller's motion is checked like a motion file, closure recomputed, never taken from
        # motion.closure (docs/design.md §3.2).
        checked = validate_motion(design, motion.times, motion.fold_angles, where=f"motion {k} ({design.name})")
        info = {**checked.info, **{key: motion.info[key] for key in ("source", "frames") if key in motion.info}}
        return Motion(design, checked.times, checked.fold_angles, checked.closure, info)
    if motion.num_samples < 2 or not np.allclose(motion.fold_angles[0], 0.0, atol=1e-6):
        raise DesignError("a motion must have at least two samples and start flat", f"motion {k} ({design.name})")
    last = motion.fold_angles[-1]
    if not np.allclose(last, design.fold_angles, atol=1e-6):
        e = int(np.argmax(np.abs(last - design.fold_angles)))
        raise DesignError(
            f"the motion ends at {last[e]:g}° on {design.sheet.edge_label(e)}, the design has {design.fold_angles[e]:g}°",
            f"motion {k} ({design.name})",
        )
    if motion.design is not design:
        motion = Motion(design, motion.times, motion.fold_angles, motion.closure, dict(motion.info))
    return motion


def _thread_groups(groups: Sequence[Group]):
    return thread_groups(groups)


def plan(
    designs: Sequence[Design],
    *,
    model: str = "edge",
    objective: str = "actuators",
    epsilon: float = DEFAULT_EPSILON,
    motions: Sequence[Motion | None] | None = None,
    progress: Progress | None = None,
    simulate: bool = True,
    refine_time_limit: float = 15.0,
    margins: bool = False,
    margin_time_limit: float = 5.0,
    layers: int = DEFAULT_LAYERS,
    connector: str = "left",
    sampling_time_limit: float = limits.SAMPLING_SECONDS,
) -> Plan:
    """Plan one self-folding sheet for ``designs`` (paper Figs. 2, 7 and 12).

    1. a motion from flat per design (``motions[k]`` if given, else
       :func:`planner.continuous.continuous_plan`), 2. its phases (:func:`phase_plan`, step
    functions within ±``epsilon`` degrees), 3. every design's phases refined onto the common
    sheet (least common multiple resolution), 4. the orientation of each design that minimises
    ``objective`` — ``"actuators"`` (edge actuators, or threads in the thread model), ``"groups"``,
    ``"biedges"`` (bidirectional hinges), or ``"none"`` (every design as given) — with the best and
    worst value of every objective in ``report`` (paper Table V), 5. the minimum groups, edge
    actuators and bidirectional hinges of the oriented designs, 6. for ``model="thread"`` the
    threading and thread actuators of the ±180° folds (paper §5).

    With ``simulate`` (default) every design's phases are driven as the actuators would run
    them (:func:`planner.execution.simulate_execution`, docs/design.md §3.9) and refined until
    the simulation reaches the design (:func:`planner.refinement.executable_phase_plan`, within
    ``refine_time_limit`` seconds per design); groups and actuators are computed from the
    refined phases. A design whose execution still fails is kept, marked not executable in
    ``plan_json`` with its phase and reason. With ``margins`` each design's execution margin
    (the largest actuator shortfall under which it still folds, held and compliant holding,
    :func:`planner.margin.execution_margin`, within ``margin_time_limit`` seconds) is measured.

    Last, each group and the shared return are wired to pins on the ``connector`` side on
    ``layers`` layers (:func:`planner.wiring.wiring_for_plan`, docs/design.md §3.11); a wiring
    that cannot be routed is kept with its problems and the fix found.

    A design without a motion whose unfolding fails gets the sampling fallback for
    ``sampling_time_limit`` seconds (:func:`planner.continuous.continuous_plan`'s ``time_limit``).

    ``progress(stage, fraction)`` is called as stages complete (fraction in [0, 1]).
    Raises :class:`SelffoldError` subclasses for bad input (incompatible sheets, a motion that
    does not match its design, an unthreadable combination).
    """
    report_progress = progress or (lambda stage, fraction: None)
    epsilon, layers, connector = _checked_arguments(model, objective, epsilon, layers, connector)
    sampling_time_limit = checked_sampling_time_limit(sampling_time_limit)
    designs = _unique_names(list(designs))
    if not designs:
        raise DesignError("no designs given")
    k = len(designs)
    motions = list(motions) if motions is not None else [None] * k
    if len(motions) != k:
        raise DesignError(f"{len(motions)} motions given for {k} designs")
    timings: dict[str, float] = {}

    # 1. Continuous plans (the expensive stage: 70% of the progress bar).
    with _timed(timings, "continuous"):
        planned = _continuous_plans(designs, motions, report_progress, sampling_time_limit)

    # 2. Discrete plans, in each design's own frame.
    report_progress("discrete plan", 0.72)
    with _timed(timings, "discrete"):
        own = [phase_plan(m, epsilon) for m in planned]

    # 2b. Executable plans: each design's phases simulated as the actuators run them, refined.
    refined: list[Refinement | None] = [None] * k
    margin_of: list[dict | None] = [None] * k
    if simulate:
        with _timed(timings, "execution"):
            refined = _executable_plans(own, planned, refine_time_limit, margins, report_progress)
        own = [r.phase_plan for r in refined]
        if margins:
            with _timed(timings, "margin"):
                margin_of = _margins(refined, margin_time_limit, report_progress)

    # 3. Common sheet.
    sheet, scales, scaled = scaled_phase_plans(own)

    # 4. Orientation search (exact) for every objective, for the report.
    report_progress("orientation search", 0.78)
    with _timed(timings, "orientation"):
        searches: dict[str, OrientationSearch] = orientation_searches(scaled, OBJECTIVES)
    thread_search = None
    if model == "thread":
        report_progress("threading every orientation", 0.85)
        thread_search = thread_orientation_search(sheet, scaled)
    if objective == "none":
        chosen = tuple("id" for _ in designs)
    elif model == "thread" and objective == "actuators":
        chosen = thread_search["best_orientations"]
    else:
        chosen = searches[objective].best

    # 5. Groups and actuators of the chosen orientations.
    report_progress("groups", 0.92)
    with _timed(timings, "groups"):
        phases = tuple(pp.oriented(o) for pp, o in zip(scaled, chosen))
        gp = group_plan(phases)

    # 6. Threading.
    th = None
    if model == "thread":
        report_progress("threading", 0.95)
        with _timed(timings, "threading"):
            th = threading_plan(sheet, _thread_groups(gp.groups), group_ids=[g.id for g in gp.groups])

    # Everything on the plan's sheet, in the chosen orientations.
    executions = tuple(
        None if r is None else r.execution.refined(s).oriented(o) for r, s, o in zip(refined, scales, chosen)
    )
    metrics = dict(gp.metrics)
    metrics["edge_actuators"] = metrics["actuators"]
    metrics["threads"] = int(th.num_threads) if th is not None else 0
    if th is not None:
        metrics["actuators"] = metrics["threads"]
    if simulate:
        metrics["executable"] = f"{sum(ex.reached for ex in executions)}/{k}"
    report = _report(searches, thread_search)
    report["user_motions"] = [d.name for d, m in zip(designs, motions) if m is not None]
    # which method produced each design's motion: "user", "unfolding" or "sampling"
    report["motion_methods"] = {d.name: m.method for d, m in zip(designs, planned)}
    out = Plan(
        sheet=sheet,
        model=model,
        objective=objective,
        epsilon=epsilon,
        designs=tuple(pp.design for pp in phases),
        motions=tuple(m.refined(s).oriented(o) for m, s, o in zip(planned, scales, chosen)),
        orientations=tuple(chosen),
        scales=tuple(scales),
        phases=phases,
        groups=gp.groups,
        group_plan=gp,
        threading=th,
        searches=searches,
        metrics=metrics,
        report=report,
        plan_json={},
        timings=timings,
        executions=executions,
        refinements=tuple(() if r is None else r.changes for r in refined),
        margins=tuple(margin_of),
    )
    # 7. Wiring of every group and the return (docs/design.md §3.11).
    report_progress("wiring", 0.97)
    with _timed(timings, "wiring"):
        wired = wiring_for_plan(out, layers=layers, connector=connector)
    object.__setattr__(out, "wiring", wired)
    metrics["wire_length"] = round(wired.total_length, 3)
    metrics["pins"] = len(wired.pins)
    object.__setattr__(out, "plan_json", plan_json(out, [d.sheet for d in designs]))
    report_progress("done", 1.0)
    return out


@contextmanager
def _timed(timings: dict, stage: str):
    """Adds the wall time of the block to ``timings[stage]`` (seconds)."""
    t0 = time.perf_counter()
    try:
        yield
    finally:
        timings[stage] = timings.get(stage, 0.0) + time.perf_counter() - t0


def _checked_arguments(model, objective, epsilon, layers, connector) -> tuple[float, int, str]:
    """The plan's options, checked: one located :class:`PlanningError` for each bad one."""
    if model not in MODELS:
        raise PlanningError(f"unknown model {model!r}; use edge or thread", "model")
    if objective not in OBJECTIVES + ("none",):
        raise PlanningError(f"unknown objective {objective!r}; use actuators, groups, biedges or none", "objective")
    try:
        epsilon = float(epsilon)
    except (TypeError, ValueError):
        raise PlanningError(f"epsilon must be a number of degrees, got {epsilon!r}", "epsilon") from None
    if not 0 < epsilon < limits.MAX_EPSILON:
        raise PlanningError(
            f"epsilon = {epsilon:g}° is outside (0, {limits.MAX_EPSILON:g}): steps must stay closer to their samples than "
            "half the 90° between actuator angles",
            "epsilon",
        )
    layers, connector, _ = check_wiring_parameters(layers, connector)
    return epsilon, layers, connector


def checked_sampling_time_limit(seconds) -> float:
    """The sampling fallback's budget per design, checked: a :class:`PlanningError` located at
    ``time_limit`` unless it is a number of seconds in (0, MAX_SAMPLING_SECONDS]."""
    try:
        s = float(seconds)
    except (TypeError, ValueError):
        raise PlanningError(f"the time limit must be a number of seconds, got {seconds!r}", "time_limit") from None
    if isinstance(seconds, bool) or not (0 < s <= limits.MAX_SAMPLING_SECONDS):
        raise PlanningError(
            f"the time limit of the sampling fallback must be above 0 and at most {limits.MAX_SAMPLING_SECONDS:g} s, "
            f"got {seconds!r}",
            "time_limit",
        )
    return s


def _continuous_plans(designs: Sequence[Design], motions: Sequence[Motion | None], report_progress,
                      sampling_time_limit: float = limits.SAMPLING_SECONDS) -> list[Motion]:
    """Stage 1 (paper §3.2): each design's motion — the caller's, checked like a motion file, or
    planned — with the first 70% of the progress bar shared among the designs."""
    k = len(designs)
    planned: list[Motion] = []
    for i, (d, m) in enumerate(zip(designs, motions)):
        if m is None:
            lo, hi = 0.7 * i / k, 0.7 * (i + 1) / k

            def sub(*args, lo=lo, hi=hi, name=d.name):
                # continuous_plan reports a fraction (optionally preceded by a stage name).
                fraction = float(args[-1]) if args else 0.0
                report_progress(f"continuous plan {name}", lo + (hi - lo) * min(max(fraction, 0.0), 1.0))

            report_progress(f"continuous plan {d.name}", lo)
            m = continuous_plan(d, progress=sub, time_limit=sampling_time_limit)
        planned.append(_check_motion(d, m, i, supplied=motions[i] is not None))
    return planned


def _executable_plans(own: Sequence[PhasePlan], planned: Sequence[Motion], time_limit: float, robust: bool,
                      report_progress) -> list[Refinement]:
    """Stage 2b (docs/design.md §3.9): each design's phases simulated and refined until they
    execute; with ``robust``, among refinements that execute the one with the largest margin."""
    k = len(own)
    out = []
    for i, (pp, m) in enumerate(zip(own, planned)):
        report_progress(f"simulating execution {pp.design.name}", 0.72 + 0.05 * i / k)
        out.append(executable_phase_plan(pp, m, time_limit=time_limit, margin_budget=2.0 if robust else 0.0))
    return out


def _margins(refined: Sequence[Refinement], time_limit: float, report_progress) -> list[dict]:
    """Each design's execution margin under both holding models (0° for a plan that does not
    execute), reusing the margins measured while refinements were compared."""
    out = []
    for i, r in enumerate(refined):
        report_progress(f"execution margin {r.phase_plan.design.name}", 0.77 + 0.01 * i / len(refined))
        if not r.executable:
            out.append({"held": 0.0, "compliant": 0.0})
            continue
        known = dict(r.margins)
        missing = [h for h in ("held", "compliant") if h not in known]
        if missing:
            known.update(execution_margin(r.phase_plan.design, commands_of(r.phase_plan), holdings=missing,
                                          exact={"held": r.execution}, time_limit=time_limit))
        out.append({h: known[h] for h in ("held", "compliant")})
    return out


def _report(searches: dict, thread_search: dict | None) -> dict:
    """Best and worst value of every objective (the paper's Table V), with orientations.

    In the thread model ``actuators`` is the thread count (metric ``threads``) and the edge
    model's count moves to ``edge_actuators``.
    """
    rep = {}
    for o in OBJECTIVES:
        s = searches[o]
        rep[o] = {
            "metric": METRIC[o],
            "best": s.best_value,
            "worst": s.worst_value,
            "best_orientations": list(s.best),
            "worst_orientations": list(s.worst),
            "nodes": s.nodes,
            "combinations": s.combinations,
        }
    if thread_search is not None:
        # In the thread model the actuators objective counts threads (one actuator each).
        rep["edge_actuators"] = rep.pop("actuators")
        rep["actuators"] = {
            "metric": "threads",
            "best": thread_search["best"],
            "worst": thread_search["worst"],
            "best_orientations": list(thread_search["best_orientations"]),
            "worst_orientations": list(thread_search["worst_orientations"]),
            "combinations": thread_search["combinations"],
            "unthreadable": thread_search["unthreadable"],
        }
    return rep


# -------------------------------------------------------------------------- plan.json
