"""The view model: a plan reduced to what the 3-D viewer and the page's plots show (docs/design.md §5).

A :class:`ViewPlan` is built from the planner's :class:`planner.pipeline.Plan` directly — its
index arrays (edges, tiles, group ids), never by parsing plan.json's hinge names back to indices —
by the worker that ran the plan, and stored beside the plan files (:meth:`ViewPlan.to_bytes`), so
a restarted server shows the same plan. Per design it holds two *tracks* the viewer can play:

* the **planned motion**: the continuous motion's fold angles over normalised time, its phase
  boundaries (the pauses of the discrete plan, paper §3.3) and the groups firing in each phase;
* the **simulated execution** (when the plan carries one): the frames of the quasi-static
  actuation of the phased plan, phase by phase, with per phase whether it reached its targets,
  why not, and the hinges it commands.

Both tracks share one interface (``times``, ``motion``, ``phase_times``, :meth:`angles_at`,
:meth:`boundaries`, :meth:`phase_at`), so the scene builder draws either one.
"""

from __future__ import annotations

import io
import json
import logging
from dataclasses import dataclass, field

import numpy as np

from planner.design import Design
from planner.pipeline import file_stem
from planner.sheet import sheet_for

log = logging.getLogger("selffold.viewer")

VIEW_SCHEMA = "selffold.view/1"
EXECUTION_MODEL = "quasi-static actuation"


# ===================================================================================== tracks
class _Track:
    """Fold angles over normalised time with phase boundaries (``times``, ``motion``, ``phase_times``)."""

    times: np.ndarray
    motion: np.ndarray
    phase_times: tuple[float, ...]

    def angles_at(self, t: float) -> np.ndarray:
        """Fold angles (degrees, per edge) at time ``t`` by linear interpolation between samples."""
        ts = self.times
        if t <= ts[0]:
            return self.motion[0].astype(float)
        if t >= ts[-1]:
            return self.motion[-1].astype(float)
        k = int(np.searchsorted(ts, t, side="right")) - 1
        w = (t - ts[k]) / max(ts[k + 1] - ts[k], 1e-12)
        return (1.0 - w) * self.motion[k] + w * self.motion[k + 1]

    @property
    def boundaries(self) -> list[float]:
        return [0.0] + [float(x) for x in self.phase_times] + [1.0]

    def phase_at(self, t: float) -> int:
        """0-based index of the phase running at time ``t``."""
        b = self.boundaries
        return int(min(max(np.searchsorted(b, t, side="right") - 1, 0), len(b) - 2))


@dataclass(frozen=True, eq=False)
class ViewPhase:
    """One simulated phase: did it reach its targets, why not, the hinges it commands (edge
    indices) and the groups that fire in it (indices into :attr:`ViewPlan.groups`)."""

    reached: bool
    reason: str | None = None
    commanded: tuple[int, ...] = ()
    groups: tuple[int, ...] = ()
    max_error: float | None = None
    frames: int | None = None


@dataclass(frozen=True, eq=False)
class ViewExecution(_Track):
    """The simulated execution of one design (docs/design.md §3.4).

    ``motion[k]`` (T, E) are the simulated fold angles of frame k; ``phase_of_frame[k]`` is 0 for
    the flat first frame and p for the frames of the p-th phase (1-based, ``phases[p - 1]``). The
    frames are spread evenly over normalised time, so phase p starts at the time of its first
    frame. A phase that fails ends the frames where the simulation stopped.
    """

    motion: np.ndarray  # (T, E) degrees
    phase_of_frame: np.ndarray  # (T,) int
    phases: tuple[ViewPhase, ...]
    file: str | None = None
    model: str = EXECUTION_MODEL
    margin: dict | None = None

    @property
    def times(self) -> np.ndarray:
        T = len(self.motion)
        return np.linspace(0.0, 1.0, T) if T > 1 else np.zeros(1)

    @property
    def phase_times(self) -> tuple[float, ...]:
        """Time of the first frame of every phase after the first."""
        ts, pf = self.times, np.asarray(self.phase_of_frame)
        out = []
        for p in range(2, len(self.phases) + 1):
            k = np.flatnonzero(pf == p)
            if len(k):
                out.append(float(ts[max(int(k[0]) - 1, 0)]))  # the phase starts where the last one ended
        return tuple(out)

    @property
    def reached(self) -> bool:
        return all(p.reached for p in self.phases)

    @property
    def failed_phase(self) -> int | None:
        """0-based index of the first phase that did not reach its targets, else None."""
        return next((i for i, p in enumerate(self.phases) if not p.reached), None)

    def phase_at(self, t: float) -> int:
        """0-based index of the phase running at time ``t``; at the end of the frames of an
        execution that fails, the failed phase (also when it stopped before its first frame)."""
        if not self.phases:
            return 0
        fp = self.failed_phase
        if fp is not None and t >= 1.0:
            return fp
        return min(super().phase_at(t), len(self.phases) - 1)


@dataclass(frozen=True, eq=False)
class ViewDesign(_Track):
    """One design of a plan as the viewer animates it.

    ``motion[k]`` are the fold angles (degrees, per edge) at ``times[k]`` (rising 0 → 1);
    ``phase_times`` are the pauses that separate its phases (paper §3.3), so phase p runs from
    ``([0] + phase_times)[p]`` to ``(phase_times + [1])[p]``; ``phase_groups[p]`` are the groups
    that fire in phase p. ``root`` is the tile held fixed (None: the centre tile), ``files`` the
    plan's files of this design by kind (``motion``, ``stl``, ``glb``, ``execution``) and
    ``execution`` the simulated execution (None when the plan has none).
    """

    name: str
    orientation: str
    fold_angles: np.ndarray  # (E,)
    times: np.ndarray  # (T,)
    motion: np.ndarray  # (T, E)
    phase_times: tuple[float, ...] = ()
    phase_groups: tuple[tuple[int, ...], ...] = ()
    root: int | None = None
    description: str = ""
    files: dict = field(default_factory=dict)
    execution: ViewExecution | None = None

    def design(self, sheet):
        """This design as a :class:`planner.design.Design` on ``sheet`` (root tile kept)."""
        return Design(self.name, sheet, self.fold_angles, self.description, self.root)


def design_files(name: str, execution_file: str | None = None) -> dict:
    """The plan's files of one design by kind, named as :meth:`planner.pipeline.Plan.files` names them."""
    stem = file_stem(name)
    out = {"motion": f"motion-{stem}.fold", "stl": f"{stem}.stl", "glb": f"{stem}.glb"}
    if execution_file:
        out["execution"] = str(execution_file)
    return out


# ====================================================================================== plan
@dataclass(frozen=True, eq=False)
class ViewPlan:
    """A plan reduced to what the viewer and the page's plots need (see module docstring).

    ``groups`` are dicts ``{"id", "edges": [edge index…], "angles": [deg…], "signature":
    [[design, phase]…]}``; ``actuators`` dicts ``{"kind": "edge"|"thread", "edge"}`` (thread
    actuators add ``"thread"`` and ``"tile"``); ``threads`` dicts ``{"group", "vertex", "holes":
    [[tile, corner]…], "crosses": [[edge, +1 top / −1 bottom]…]}`` (``crosses[k]`` lies between
    holes k and k+1); ``bidirectional`` edge indices folded both ways.
    """

    nx: int
    ny: int
    model: str
    designs: tuple[ViewDesign, ...]
    groups: tuple[dict, ...] = ()
    bidirectional: tuple[int, ...] = ()
    actuators: tuple[dict, ...] = ()
    threads: tuple[dict, ...] = ()

    @property
    def sheet(self):
        return sheet_for(self.nx, self.ny)

    @property
    def has_execution(self) -> bool:
        return any(d.execution is not None for d in self.designs)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_motions(cls, motions, model: str = "edge", orientations=None, phase_times=None,
                     phase_groups=None, groups=(), actuators=(), threads=(), executions=None) -> "ViewPlan":
        """From :class:`planner.motion.Motion` objects on one sheet (no plan needed)."""
        sheet = motions[0].design.sheet
        designs = []
        for k, m in enumerate(motions):
            if m.design.sheet != sheet:
                raise ValueError("all motions of a plan share one sheet")
            ex = executions[k] if executions is not None and k < len(executions) else None
            designs.append(ViewDesign(
                m.design.name, (orientations or ["id"] * len(motions))[k], np.asarray(m.design.fold_angles, float),
                np.asarray(m.times, float), np.asarray(m.fold_angles, np.float32),
                tuple(float(x) for x in (phase_times[k] if phase_times else ())),
                tuple(tuple(int(g) for g in p) for p in (phase_groups[k] if phase_groups else ())),
                root=m.design.root, description=m.design.description or "",
                files=design_files(m.design.name, getattr(ex, "file", None)),
                execution=ex if isinstance(ex, ViewExecution) or ex is None else
                view_execution(ex, sheet.num_edges, groups, k),
            ))
        finals = np.array([d.fold_angles for d in designs])
        bi = np.flatnonzero((finals > 0).any(axis=0) & (finals < 0).any(axis=0))
        return cls(sheet.nx, sheet.ny, model, tuple(designs), tuple(groups), tuple(int(e) for e in bi),
                   tuple(actuators), tuple(threads))

    @classmethod
    def from_plan(cls, plan) -> "ViewPlan":
        """From a :class:`planner.pipeline.Plan`: its designs, motions, phase plans, group plan and
        threading (index arrays), and its simulated executions when it has them."""
        sheet = plan.sheet
        gp = plan.group_plan
        groups = tuple({"id": g.id, "edges": [int(e) for e, _ in g.folds], "angles": [float(a) for _, a in g.folds],
                        "signature": [[int(d), int(p)] for d, p in g.signature]} for g in gp.groups)
        gid_index = {g["id"]: i for i, g in enumerate(groups)}
        if plan.threading is not None:
            th = plan.threading
            threads = tuple({"group": th.group_ids[t.group], "vertex": int(t.vertex),
                             "holes": [[int(h) // 3, int(h) % 3] for h in t.holes],
                             "crosses": [[int(e), 1 if s == "top" else -1] for e, s in zip(t.crosses, t.sides)]}
                            for t in th.threads)
            actuators = tuple({"kind": "thread", "edge": int(a.edge), "thread": int(a.thread), "tile": int(a.tile)}
                              for a in th.actuators)
        else:
            threads = ()
            actuators = tuple({"kind": "edge", "edge": int(e)} for e in gp.edge_actuators)
        executions = getattr(plan, "executions", None) or ()
        pj_designs = (getattr(plan, "plan_json", None) or {}).get("designs", [])
        designs = []
        for k, (d, m, pp) in enumerate(zip(plan.designs, plan.motions, plan.phases)):
            entry = pj_designs[k] if k < len(pj_designs) and isinstance(pj_designs[k], dict) else {}
            ex_json = entry.get("execution") if isinstance(entry.get("execution"), dict) else None
            ex = executions[k] if k < len(executions) else None
            vex = None
            if ex is not None:
                try:
                    vex = view_execution(ex, sheet.num_edges, groups, k, ex_json,
                                         plan_phase_groups=gp.phase_groups[k], gid_index=gid_index)
                except (AttributeError, TypeError, ValueError) as e:  # a malformed execution: show the plan
                    log.warning("design %s: execution not shown (%s)", d.name, e)
            designs.append(ViewDesign(
                d.name, plan.orientations[k], np.asarray(d.fold_angles, float), np.asarray(m.times, float),
                np.asarray(m.fold_angles, np.float32), tuple(float(x) for x in pp.pause_times),
                tuple(tuple(gid_index[g] for g in ph if g in gid_index) for ph in gp.phase_groups[k]),
                root=d.root, description=d.description or "",
                files=design_files(d.name, (ex_json or {}).get("file") or (vex.file if vex else None)),
                execution=vex,
            ))
        return cls(sheet.nx, sheet.ny, plan.model, tuple(designs), groups,
                   tuple(int(e) for e in gp.bidirectional_edges), actuators, threads)

    # ---------------------------------------------------------------- (de)serialise
    def to_bytes(self) -> bytes:
        meta = {
            "schema": VIEW_SCHEMA, "nx": self.nx, "ny": self.ny, "model": self.model,
            "groups": list(self.groups), "bidirectional": [int(e) for e in self.bidirectional],
            "actuators": list(self.actuators), "threads": list(self.threads),
            "designs": [_design_meta(d) for d in self.designs],
        }
        arrays = {"meta": np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)}
        for k, d in enumerate(self.designs):
            arrays[f"final{k}"] = np.asarray(d.fold_angles, float)
            arrays[f"times{k}"] = np.asarray(d.times, float)
            arrays[f"motion{k}"] = np.asarray(d.motion, np.float32)
            if d.execution is not None:
                arrays[f"exec{k}"] = np.asarray(d.execution.motion, np.float32)
                arrays[f"execphase{k}"] = np.asarray(d.execution.phase_of_frame, np.int32)
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        return buf.getvalue()

    @classmethod
    def from_bytes(cls, data: bytes) -> "ViewPlan":
        """Read :meth:`to_bytes` output (also the older blobs without roots, files or executions)."""
        z = np.load(io.BytesIO(data), allow_pickle=False)
        meta = json.loads(z["meta"].tobytes().decode())
        designs = []
        for k, m in enumerate(meta["designs"]):
            ex = None
            if m.get("execution") is not None and f"exec{k}" in z.files:
                e = m["execution"]
                ex = ViewExecution(z[f"exec{k}"], z[f"execphase{k}"],
                                   tuple(ViewPhase(bool(p["reached"]), p.get("reason"), tuple(p.get("commanded", ())),
                                                   tuple(p.get("groups", ())), p.get("max_error"), p.get("frames"))
                                         for p in e.get("phases", [])),
                                   e.get("file"), e.get("model", EXECUTION_MODEL), e.get("margin"))
            designs.append(ViewDesign(
                m["name"], m["orientation"], z[f"final{k}"], z[f"times{k}"], z[f"motion{k}"],
                tuple(m["phase_times"]), tuple(tuple(g) for g in m["phase_groups"]),
                root=m.get("root"), description=m.get("description", ""),
                files=m.get("files") or design_files(m["name"]), execution=ex))
        return cls(meta["nx"], meta["ny"], meta["model"], tuple(designs), tuple(meta["groups"]),
                   tuple(meta["bidirectional"]), tuple(meta["actuators"]), tuple(meta["threads"]))

    # ---------------------------------------------------------------------- queries
    def edge_groups(self, k: int) -> np.ndarray:
        """(E,) index into ``groups`` of the group that folds each edge in design k, else −1."""
        E = self.sheet.num_edges
        out = np.full(E, -1)
        final = self.designs[k].fold_angles
        fired = {gi for p in self.designs[k].phase_groups for gi in p}
        for gi, g in enumerate(self.groups):
            if fired and gi not in fired:
                continue
            for e, a in zip(g["edges"], g["angles"]):
                if e is not None and 0 <= e < E and np.sign(final[e]) == np.sign(a) and final[e] != 0:
                    out[e] = gi
        return out

    def group_edges(self, group_indices) -> np.ndarray:
        """Sorted edges folded by the given groups (indices into ``groups``)."""
        es = [e for gi in group_indices if 0 <= gi < len(self.groups) for e in self.groups[gi]["edges"]]
        return np.unique(np.asarray(es, int)) if es else np.zeros(0, int)

    def crease_edges(self) -> np.ndarray:
        """Hinges that are a crease in any design of the plan."""
        finals = np.array([d.fold_angles for d in self.designs])
        return np.flatnonzero((finals != 0).any(axis=0))

    def summary(self, samples: int = 200) -> dict:
        """JSON for the page: per design each crease's angle over time, the phase boundaries, the
        design's files by kind and, when simulated, its execution (reached per phase, the
        executed angles of each crease)."""
        s = self.sheet
        out = {"sheet": {"nx": self.nx, "ny": self.ny}, "model": self.model, "designs": [],
               "groups": [{"id": g["id"], "signature": g["signature"], "size": len(g["edges"])} for g in self.groups],
               "bidirectional": [s.edge_name(e) for e in self.bidirectional]}
        for k, d in enumerate(self.designs):
            T = len(d.times)
            idx = np.unique(np.linspace(0, T - 1, min(samples, T)).round().astype(int))
            moving = np.flatnonzero(np.abs(d.motion).max(axis=0) > 0)
            eg = self.edge_groups(k)
            entry = {
                "name": d.name, "orientation": d.orientation, "files": dict(d.files),
                "times": [round(float(t), 5) for t in d.times[idx]],
                "phase_times": [float(x) for x in d.phase_times],
                "phase_groups": [[self.groups[g]["id"] for g in p] for p in d.phase_groups],
                "creases": [{"hinge": s.edge_name(int(e)), "final": float(d.fold_angles[e]),
                             "group": self.groups[eg[e]]["id"] if eg[e] >= 0 else None,
                             "angles": [round(float(a), 3) for a in d.motion[idx, e]]} for e in moving],
                "execution": None,
            }
            ex = d.execution
            if ex is not None:
                TE = len(ex.motion)
                jdx = np.unique(np.linspace(0, TE - 1, min(samples, TE)).round().astype(int))
                entry["execution"] = {
                    "reached": ex.reached, "model": ex.model, "file": ex.file, "margin": ex.margin,
                    "times": [round(float(t), 5) for t in ex.times[jdx]],
                    "phase_times": [float(x) for x in ex.phase_times],
                    "phases": [{"phase": i + 1, "reached": p.reached, "reason": p.reason, "max_error": p.max_error,
                                "groups": [self.groups[g]["id"] for g in p.groups if 0 <= g < len(self.groups)]}
                               for i, p in enumerate(ex.phases)],
                }
                for c, e in zip(entry["creases"], moving):
                    c["executed"] = [round(float(a), 3) for a in ex.motion[jdx, e]]
            out["designs"].append(entry)
        return out


def _design_meta(d: ViewDesign) -> dict:
    m = {"name": d.name, "orientation": d.orientation, "phase_times": list(d.phase_times),
         "phase_groups": [list(g) for g in d.phase_groups], "root": None if d.root is None else int(d.root),
         "description": d.description, "files": dict(d.files), "execution": None}
    ex = d.execution
    if ex is not None:
        m["execution"] = {"file": ex.file, "model": ex.model, "margin": ex.margin,
                          "phases": [{"reached": p.reached, "reason": p.reason, "commanded": list(p.commanded),
                                      "groups": list(p.groups), "max_error": p.max_error, "frames": p.frames}
                                     for p in ex.phases]}
    return m


def view_execution(ex, num_edges: int, groups=(), k: int = 0, ex_json: dict | None = None,
                   plan_phase_groups=None, gid_index=None) -> ViewExecution:
    """A planner ``Execution`` (``.fold_angles`` (T, E) degrees, ``.phase_of_frame`` (T,),
    ``.phases`` with ``.reached``, ``.reason``, ``.commanded``) as a :class:`ViewExecution`.

    The groups firing in each phase are the plan's own when the execution has as many phases as
    the plan (``plan_phase_groups``, group ids), else the groups of design ``k`` that fold a
    commanded hinge. ``ex_json`` (plan.json's ``designs[k].execution``) adds the file name, the
    margin and each phase's maximum error when the object does not carry them.
    """
    angles = np.asarray(ex.fold_angles, np.float32)
    if angles.ndim != 2 or angles.shape[1] != num_edges or len(angles) == 0:
        raise ValueError(f"execution angles have shape {angles.shape}, the sheet has {num_edges} edges")
    pof = np.asarray(getattr(ex, "phase_of_frame", np.zeros(len(angles))), np.int32)
    if pof.shape != (len(angles),):
        raise ValueError(f"phase_of_frame has shape {pof.shape} for {len(angles)} frames")
    ex_json = ex_json or {}
    json_phases = [p for p in ex_json.get("phases", []) if isinstance(p, dict)]
    src = list(getattr(ex, "phases", None) or [])
    same = plan_phase_groups is not None and len(plan_phase_groups) == len(src) and gid_index is not None
    phases = []
    for i, ph in enumerate(src):
        commanded = tuple(int(e) for e in (getattr(ph, "commanded", None) if getattr(ph, "commanded", None) is not None
                                           else ()))
        if same:
            fire = tuple(gid_index[g] for g in plan_phase_groups[i] if g in gid_index)
        else:
            cset = set(commanded)
            fire = tuple(gi for gi, g in enumerate(groups)
                         if cset & set(g["edges"]) and any(int(dd) == k for dd, _ in g.get("signature", [])))
        pj = json_phases[i] if i < len(json_phases) else {}
        max_error = getattr(ph, "max_error", None)
        if max_error is None:
            max_error = pj.get("max_error")
        reason = getattr(ph, "reason", None)
        if reason is None:
            reason = pj.get("reason")
        reached = getattr(ph, "reached", None)
        if reached is None:
            reached = pj.get("reached", True)
        frames = getattr(ph, "frames", None)
        if frames is None:
            frames = pj.get("frames")
        phases.append(ViewPhase(bool(reached), None if reason is None else str(reason), commanded, fire,
                                None if max_error is None else float(max_error),
                                None if frames is None else int(frames)))
    margin = getattr(ex, "margin", None)
    if margin is None:
        margin = ex_json.get("margin")
    if margin is not None and not isinstance(margin, dict):
        margin = {k2: getattr(margin, k2) for k2 in ("held", "compliant") if hasattr(margin, k2)} or None
    return ViewExecution(angles, pof, tuple(phases), ex_json.get("file") or getattr(ex, "file", None),
                         ex_json.get("model") or EXECUTION_MODEL, margin)


def view_plan_bytes(plan) -> bytes:
    """What the worker stores beside a finished plan's files."""
    return ViewPlan.from_plan(plan).to_bytes()
