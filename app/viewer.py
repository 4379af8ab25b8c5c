"""The 3-D viewer: a viser server showing a plan's sheet folding, one scene per browser.

What it draws comes from :class:`ViewPlan`, the plan reduced to what a viewer needs (per design:
the continuous motion as fold angles over time, the phase boundaries and which groups fire in
each phase; the groups, bidirectional hinges, actuators and threads), computed once by the
worker that ran the plan and stored beside the plan files, so a restarted server shows the same
plan. The page's fold-angle plot (paper Fig. 8) reads the same data (:meth:`ViewPlan.summary`).

Rendering (notes-viser.md): the tiles are two meshes sharing one vertex array — the top side
with counter-clockwise faces, the bottom side with the faces reversed, both single-sided, so
each side shows its own colour; animation assigns ``.vertices`` (only that array is sent).
Creases are line segments drawn just above and below the surface, coloured by mountain/valley,
by group, or with bidirectional hinges highlighted. Every browser gets its own handles
(``client.scene``/``client.gui``) and its own time, design and colour mode, so two users never
fight over one scene. The plan a browser shows is chosen by the ``plan`` query of its websocket
URL (the page embeds ``/?websocket=ws://host:port/?plan=ID``), else the newest finished plan.
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import threading
import time
from dataclasses import dataclass, field
from urllib.parse import parse_qs, urlsplit

import numpy as np

from planner import colours

log = logging.getLogger("selffold.viewer")

# Colours (RGB 0-255) of planner/colours.py: the paper's red mountains and blue valleys.
MOUNTAIN = colours.rgb(colours.MOUNTAIN)
VALLEY = colours.rgb(colours.VALLEY)
NEUTRAL = colours.rgb(colours.NEUTRAL)
BIDIRECTIONAL = colours.rgb(colours.BIDIRECTIONAL)
TOP_SIDE = colours.rgb(colours.TOP_SIDE)
BOTTOM_SIDE = colours.rgb(colours.BOTTOM_SIDE)
GROUP_PALETTE = tuple(colours.rgb(c) for c in colours.GROUP_PALETTE)
COLOR_MODES = ("mountain/valley", "group", "bidirectional")

#: Seconds one full motion takes at speed 1.
PLAY_SECONDS = 8.0


# =============================================================================== data
@dataclass(frozen=True, eq=False)
class ViewDesign:
    """One design of a plan as the viewer animates it.

    ``motion[k]`` are the fold angles (degrees, per edge) at ``times[k]`` (rising 0 → 1);
    ``phase_times`` are the pauses that separate its phases (paper §3.3), so phase p runs from
    ``([0] + phase_times)[p]`` to ``(phase_times + [1])[p]``; ``phase_groups[p]`` are the groups
    that fire in phase p.
    """

    name: str
    orientation: str
    fold_angles: np.ndarray  # (E,)
    times: np.ndarray  # (T,)
    motion: np.ndarray  # (T, E)
    phase_times: tuple[float, ...] = ()
    phase_groups: tuple[tuple[int, ...], ...] = ()

    def angles_at(self, t: float) -> np.ndarray:
        """Fold angles at time ``t`` by linear interpolation between samples."""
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


@dataclass(frozen=True, eq=False)
class ViewPlan:
    """A plan reduced to what the viewer and the page's plots need (see module docstring).

    ``groups`` are dicts ``{"id", "edges": [edge index…], "angles": [deg…], "signature"}``;
    ``actuators`` dicts with ``"edge"`` (edge model) or ``"tile"``/``"vertex"``/``"edge"``
    (thread model); ``threads`` dicts ``{"group", "vertex", "holes": [[tile, corner]…],
    "crosses": [[edge, +1 top / −1 bottom]…]}`` (``crosses[k]`` lies between holes k and k+1).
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
        from planner.sheet import sheet_for

        return sheet_for(self.nx, self.ny)

    # ---------------------------------------------------------------- (de)serialise
    def to_bytes(self) -> bytes:
        meta = {
            "schema": "selffold.view/1", "nx": self.nx, "ny": self.ny, "model": self.model,
            "groups": list(self.groups), "bidirectional": [int(e) for e in self.bidirectional],
            "actuators": list(self.actuators), "threads": list(self.threads),
            "designs": [{"name": d.name, "orientation": d.orientation, "phase_times": list(d.phase_times),
                         "phase_groups": [list(g) for g in d.phase_groups]} for d in self.designs],
        }
        arrays = {"meta": np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)}
        for k, d in enumerate(self.designs):
            arrays[f"final{k}"] = np.asarray(d.fold_angles, float)
            arrays[f"times{k}"] = np.asarray(d.times, float)
            arrays[f"motion{k}"] = np.asarray(d.motion, np.float32)
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        return buf.getvalue()

    @classmethod
    def from_bytes(cls, data: bytes) -> "ViewPlan":
        z = np.load(io.BytesIO(data), allow_pickle=False)
        meta = json.loads(z["meta"].tobytes().decode())
        designs = tuple(
            ViewDesign(m["name"], m["orientation"], z[f"final{k}"], z[f"times{k}"], z[f"motion{k}"],
                       tuple(m["phase_times"]), tuple(tuple(g) for g in m["phase_groups"]))
            for k, m in enumerate(meta["designs"])
        )
        return cls(meta["nx"], meta["ny"], meta["model"], designs, tuple(meta["groups"]),
                   tuple(meta["bidirectional"]), tuple(meta["actuators"]), tuple(meta["threads"]))

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_motions(cls, motions, model: str = "edge", orientations=None, phase_times=None,
                     phase_groups=None, groups=(), actuators=(), threads=()) -> "ViewPlan":
        """From :class:`planner.motion.Motion` objects on one sheet (no plan needed)."""
        sheet = motions[0].design.sheet
        designs = []
        for k, m in enumerate(motions):
            if m.design.sheet != sheet:
                raise ValueError("all motions of a plan share one sheet")
            designs.append(ViewDesign(
                m.design.name, (orientations or ["id"] * len(motions))[k], np.asarray(m.design.fold_angles, float),
                np.asarray(m.times, float), np.asarray(m.fold_angles, np.float32),
                tuple(float(x) for x in (phase_times[k] if phase_times else ())),
                tuple(tuple(int(g) for g in p) for p in (phase_groups[k] if phase_groups else ())),
            ))
        finals = np.array([d.fold_angles for d in designs])
        bi = np.flatnonzero((finals > 0).any(axis=0) & (finals < 0).any(axis=0))
        return cls(sheet.nx, sheet.ny, model, tuple(designs), tuple(groups), tuple(int(e) for e in bi),
                   tuple(actuators), tuple(threads))

    @classmethod
    def from_plan(cls, plan) -> "ViewPlan":
        """From a ``planner.pipeline.Plan`` (its motions, ``plan_json`` and phase times)."""
        pj = plan.plan_json
        sheet = getattr(plan, "sheet", None) or plan.motions[0].design.sheet
        hinge_edge = _hinge_lookup(sheet)
        groups = []
        for g in pj.get("groups", []):
            folds = g.get("folds", [])
            groups.append({
                "id": g.get("id"),
                "edges": [hinge_edge(f["hinge"]) for f in folds],
                "angles": [float(f["angle"]) for f in folds],
                "signature": g.get("signature", []),
            })
        gid_index = {g["id"]: i for i, g in enumerate(groups)}
        names = [d["name"] for d in pj.get("designs", [])]
        phase_times, phase_groups = [], []
        for k, m in enumerate(plan.motions):
            phase_times.append(_phase_times(plan, k))
            n_phases = len(pj["designs"][k].get("phases", [])) if k < len(pj.get("designs", [])) else 0
            fire = [[] for _ in range(n_phases)]
            for gi, g in enumerate(groups):
                for d, p in g["signature"]:
                    dk = names.index(d) if isinstance(d, str) and d in names else d
                    if dk == k and isinstance(p, int) and 0 <= p < n_phases:
                        fire[p].append(gi)
            for p, ph in enumerate(pj["designs"][k].get("phases", []) if n_phases else []):
                if "groups" in ph:  # the pipeline lists each phase's groups itself
                    fire[p] = [gid_index[g] for g in ph["groups"] if g in gid_index]
            phase_groups.append(fire)
        actuators = [_actuator(a, hinge_edge, gid_index) for a in pj.get("actuators", [])]
        threads = [_thread(t, sheet, gid_index) for t in pj.get("threads", [])]
        view = cls.from_motions(
            list(plan.motions), model=pj.get("model", "edge"),
            orientations=[d.get("orientation", "id") for d in pj.get("designs", [])] or None,
            phase_times=phase_times, phase_groups=phase_groups, groups=groups,
            actuators=[a for a in actuators if a is not None], threads=[t for t in threads if t is not None],
        )
        return view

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

    def summary(self, samples: int = 200) -> dict:
        """JSON for the page: per design each crease's angle over time and the phase boundaries."""
        s = self.sheet
        out = {"sheet": {"nx": self.nx, "ny": self.ny}, "model": self.model, "designs": [],
               "groups": [{"id": g["id"], "signature": g["signature"], "size": len(g["edges"])} for g in self.groups],
               "bidirectional": [s.edge_name(e) for e in self.bidirectional]}
        for k, d in enumerate(self.designs):
            T = len(d.times)
            idx = np.unique(np.linspace(0, T - 1, min(samples, T)).round().astype(int))
            moving = np.flatnonzero(np.abs(d.motion).max(axis=0) > 0)
            eg = self.edge_groups(k)
            out["designs"].append({
                "name": d.name, "orientation": d.orientation,
                "times": [round(float(t), 5) for t in d.times[idx]],
                "phase_times": [float(x) for x in d.phase_times],
                "phase_groups": [[self.groups[g]["id"] for g in p] for p in d.phase_groups],
                "creases": [{"hinge": s.edge_name(int(e)), "final": float(d.fold_angles[e]),
                             "group": self.groups[eg[e]]["id"] if eg[e] >= 0 else None,
                             "angles": [round(float(a), 3) for a in d.motion[idx, e]]} for e in moving],
            })
        return out


def view_plan_bytes(plan) -> bytes:
    """What the worker stores beside a finished plan's files."""
    return ViewPlan.from_plan(plan).to_bytes()


def _hinge_lookup(sheet):
    def edge(h):
        try:
            (a, b), (c, d) = h
            return int(sheet.edge_at((int(a), int(b)), (int(c), int(d))))
        except (TypeError, ValueError):
            return None
    return edge


def _phase_times(plan, k: int) -> list[float]:
    """Pause times of design k's discrete plan, from whatever the pipeline exposes."""
    phases = getattr(plan, "phases", None)
    if phases is None:
        return []
    try:
        p = phases[k]
    except (TypeError, IndexError, KeyError):
        return []
    for attr in ("pause_times", "pauses", "boundaries"):
        v = getattr(p, attr, None) if not isinstance(p, dict) else p.get(attr)
        if v is not None:
            ts = [float(x) for x in np.ravel(v)]
            return [t for t in ts if 0.0 < t < 1.0]
    return []


def _actuator(a: dict, hinge_edge, gid_index) -> dict | None:
    if not isinstance(a, dict):
        return None
    out = {"kind": a.get("kind", "thread" if "thread" in a else "edge")}
    if "hinge" in a:
        out["edge"] = hinge_edge(a["hinge"])
    elif "edge" in a and isinstance(a["edge"], list):
        out["edge"] = hinge_edge(a["edge"])
    for key in ("thread", "group"):
        if key in a:
            out[key] = a[key]
    if "corner" in a or "vertex" in a:
        out["vertex"] = a.get("corner", a.get("vertex"))
    return out if out.get("edge") is not None else None


def _thread(t: dict, sheet, gid_index) -> dict | None:
    """plan.json's thread (holes as tile + corner, crosses as hinge + side) as sheet indices:
    ``{"group", "vertex", "holes": [[tile, corner k]…], "crosses": [[edge, ±1]…]}``."""
    if not isinstance(t, dict) or "holes" not in t:
        return None
    try:
        tiles = _tile_lookup(sheet)
        fv = sheet.faces_vertices
        holes = []
        for h in t["holes"]:
            f = tiles[tuple(sorted(int(sheet.vertex_index(*p)) for p in h["tile"]))]
            v = int(sheet.vertex_index(*h["corner"]))
            holes.append([int(f), int(np.flatnonzero(fv[f] == v)[0])])
        crosses = []
        for c in t.get("crosses", []):
            (a, b), (p, q) = c["hinge"]
            crosses.append([int(sheet.edge_at((a, b), (p, q))), 1 if c.get("side") == "top" else -1])
        vertex = int(sheet.vertex_index(*t["vertex"])) if "vertex" in t else None
    except (KeyError, TypeError, ValueError, IndexError):
        return None
    return {"group": t.get("group"), "vertex": vertex, "holes": holes, "crosses": crosses}


def _tile_lookup(sheet) -> dict:
    return {tuple(sorted(int(x) for x in f)): k for k, f in enumerate(sheet.faces_vertices.tolist())}


# ============================================================================ geometry
class SheetGeometry:
    """Index arrays that turn a folded state into mesh and line arrays (vectorised, cached)."""

    def __init__(self, sheet, shrink: float = 0.015):
        self.sheet = sheet
        self.shrink = shrink
        F = sheet.num_faces
        self.top_faces = np.arange(3 * F, dtype=np.uint32).reshape(F, 3)
        self.bottom_faces = self.top_faces[:, ::-1].copy()
        fv, ef, ev = sheet.faces_vertices, sheet.edges_faces, sheet.edges_vertices
        # Each edge is drawn from the tile on its left (or the only tile, on the boundary).
        f = np.where(ef[:, 0] >= 0, ef[:, 0], ef[:, 1])
        self.edge_face = f
        self.edge_corners = np.stack([(fv[f] == ev[:, k : k + 1]).argmax(axis=1) for k in (0, 1)], axis=1)
        self.hinges = sheet.hinges
        self.boundary = np.flatnonzero(~sheet.edges_is_hinge)

    def tiles(self, faces_coords: np.ndarray) -> np.ndarray:
        """(3F, 3) float32 mesh vertices, each tile shrunk a little towards its centre."""
        c = faces_coords.mean(axis=1, keepdims=True)
        return (faces_coords + self.shrink * (c - faces_coords)).reshape(-1, 3).astype(np.float32)

    def segments(self, faces_coords: np.ndarray, edges: np.ndarray, lift: float = 0.004) -> np.ndarray:
        """(2N, 2, 3) float32: each edge just above and just below its tile's surface."""
        f = self.edge_face[edges]
        fc = faces_coords[f]  # (N, 3, 3)
        k = self.edge_corners[edges]
        p = np.take_along_axis(fc, k[:, :, None].repeat(3, axis=2), axis=1)  # (N, 2, 3)
        n = np.cross(fc[:, 1] - fc[:, 0], fc[:, 2] - fc[:, 0])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        off = lift * n[:, None, :]
        return np.concatenate([p + off, p - off]).astype(np.float32)

    def thread_route(self, faces_coords, holes, crosses, vertex=None, inset=0.22, lift=0.05) -> np.ndarray:
        """(2H − 1, 3) points: hole, crossing, hole, … for one thread around its vertex."""
        fc = faces_coords
        pts = []
        fv, ev = self.sheet.faces_vertices, self.sheet.edges_vertices
        for k, (f, c) in enumerate(holes):
            corner = fc[f, c]
            pts.append(corner + inset * (fc[f].mean(axis=0) - corner))
            if k < len(crosses):
                e, side = crosses[k]
                g = self.edge_face[e]
                n = np.cross(fc[g, 1] - fc[g, 0], fc[g, 2] - fc[g, 0])
                n /= max(np.linalg.norm(n), 1e-12)
                ku, kv = self.edge_corners[e]
                pu, pv = fc[g, ku], fc[g, kv]
                if vertex is not None and ev[e, 1] == vertex:
                    pu, pv = pv, pu
                pts.append(pu + inset * (pv - pu) + side * lift * n)
        return np.asarray(pts, float)

    def points(self, faces_coords: np.ndarray, vertices: np.ndarray) -> np.ndarray:
        """World position of lattice vertices (from the first tile found at each)."""
        fv = self.sheet.faces_vertices
        V = self.sheet.num_vertices
        where = np.full((V, 2), -1)
        f_idx, k_idx = np.nonzero(fv >= 0)
        where[fv[f_idx, k_idx]] = np.stack([f_idx, k_idx], axis=1)
        w = where[vertices]
        return faces_coords[w[:, 0], w[:, 1]]


def camera_pose(nx: int, ny: int, folded_faces_coords: np.ndarray) -> tuple[tuple, tuple]:
    """Camera ``(position, look_at)`` in scene coordinates (the sheet drawn centred on the
    origin) that frames both the flat sheet and its folded shape, seen from the front-right."""
    pts = np.concatenate([folded_faces_coords.reshape(-1, 3), [[0, 0, 0], [nx, ny, 0]]])
    pts = pts - np.array([nx / 2, ny / 2, 0.0])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = (lo + hi) / 2
    size = float(np.linalg.norm(hi - lo))
    direction = np.array([0.45, -1.0, 0.85])
    position = centre + 0.62 * size * direction / np.linalg.norm(direction)
    return tuple(float(x) for x in position), tuple(float(x) for x in centre)


# ============================================================================= viewer
class ClientView:
    """One browser's scene, GUI and state. All mutation goes through ``self.lock``."""

    def __init__(self, viewer: "Viewer", client, plan_id: str | None):
        self.viewer, self.client = viewer, client
        self.lock = threading.RLock()
        self.plan_id: str | None = None
        self.plan: ViewPlan | None = None
        self.k = 0
        self.t = 1.0
        self.playing = False
        self.speed = 1.0
        self.color_mode = COLOR_MODES[0]
        self.frames = 0
        self.handles: dict = {}
        self._suppress = False
        self._camera_plan: str | None = None
        self._build_gui()
        self.show_plan(plan_id)

    @contextlib.contextmanager
    def _quiet(self):
        """Set controls from Python without their callbacks acting on it (viser runs
        ``on_update`` at once in the calling thread, notes-viser.md)."""
        before, self._suppress = self._suppress, True
        try:
            yield
        finally:
            self._suppress = before

    # ------------------------------------------------------------------------- GUI
    def _build_gui(self):
        gui = self.client.gui
        self.title = gui.add_markdown("**selffold** — no plan yet: run one on the page.")
        self.plan_dd = gui.add_dropdown("Plan", self.viewer.plan_options() or ["(none)"])
        self.design_dd = gui.add_dropdown("Design", ["(none)"])
        self.time_slider = gui.add_slider("Time", min=0.0, max=1.0, step=0.001, initial_value=1.0,
                                          hint="normalised time: 0 = the flat sheet, 1 = the folded design")
        self.play_cb = gui.add_checkbox("Play", False)
        self.speed_slider = gui.add_slider("Speed", min=0.1, max=4.0, step=0.1, initial_value=1.0,
                                           hint=f"× normal: the whole motion plays in {PLAY_SECONDS:g} s at 1")
        self.prev_btn = gui.add_button("◀ Previous phase")
        self.next_btn = gui.add_button("Next phase ▶")
        self.phase_md = gui.add_markdown("")
        self.color_dd = gui.add_dropdown("Creases", COLOR_MODES, initial_value=COLOR_MODES[0],
                                         hint="colour the creases by fold direction, by group, or show bidirectional hinges")
        self.legend_md = gui.add_markdown("")
        self.threads_cb = gui.add_checkbox("Threads", True)
        self.actuators_cb = gui.add_checkbox("Actuators", True)

        @self.plan_dd.on_update
        def _(_):
            if self._suppress:
                return
            pid = self.plan_dd.value.split(" ")[0]
            if pid and pid != self.plan_id and pid != "(none)":
                self.show_plan(pid)

        @self.design_dd.on_update
        def _(_):
            if self._suppress or self.plan is None:
                return
            names = [d.name for d in self.plan.designs]
            if self.design_dd.value in names:
                with self.lock:
                    self.k = names.index(self.design_dd.value)
                    self._rebuild_scene()

        @self.time_slider.on_update
        def _(_):
            if not self._suppress:
                self.set_time(float(self.time_slider.value), from_slider=True)

        @self.play_cb.on_update
        def _(_):
            with self.lock:
                self.playing = bool(self.play_cb.value)
                if self.playing and self.t >= 1.0:
                    self.t = 0.0

        @self.speed_slider.on_update
        def _(_):
            self.speed = float(self.speed_slider.value)

        @self.prev_btn.on_click
        def _(_):
            self.step_phase(-1)

        @self.next_btn.on_click
        def _(_):
            self.step_phase(+1)

        @self.color_dd.on_update
        def _(_):
            with self.lock:
                self.color_mode = self.color_dd.value
                self._recolor()

        @self.threads_cb.on_update
        def _(_):
            with self.lock:
                for h in self.handles.get("threads", []):
                    h.visible = bool(self.threads_cb.value)

        @self.actuators_cb.on_update
        def _(_):
            with self.lock:
                h = self.handles.get("actuators")
                if h is not None:
                    h.visible = bool(self.actuators_cb.value)

    def refresh_plan_options(self):
        opts = self.viewer.plan_options() or ["(none)"]
        with self.lock:
            with self._quiet():
                cur = self.plan_dd.value
                self.plan_dd.options = opts
                match = [o for o in opts if self.plan_id and o.startswith(self.plan_id)]
                self.plan_dd.value = match[0] if match else (cur if cur in opts else opts[0])

    # ------------------------------------------------------------------- state
    def show_plan(self, plan_id: str | None):
        """Load a plan (None: the newest finished one) and draw its first design folded."""
        plan = self.viewer.load(plan_id) if plan_id else None
        if plan is None:  # none asked for, or an unknown id: the newest finished plan
            plan_id = self.viewer.latest_plan()
            plan = self.viewer.load(plan_id) if plan_id else None
        with self.lock:
            self.plan_id, self.plan, self.k, self.t, self.playing = (plan_id if plan else None), plan, 0, 1.0, False
            with self._quiet():
                self.play_cb.value = False
                self.time_slider.value = 1.0
                if plan is not None:
                    self.design_dd.options = [d.name for d in plan.designs]
                    self.design_dd.value = plan.designs[0].name
            self.refresh_plan_options()
            self._rebuild_scene()

    def set_time(self, t: float, from_slider: bool = False):
        with self.lock:
            self.t = float(min(max(t, 0.0), 1.0))
            if not from_slider:
                with self._quiet():
                    self.time_slider.value = round(self.t, 3)
            self._update_frame()

    def step_phase(self, direction: int):
        with self.lock:
            if self.plan is None:
                return
            b = self.plan.designs[self.k].boundaries
            eps = 1e-6
            if direction > 0:
                nxt = [x for x in b if x > self.t + eps]
                t = nxt[0] if nxt else 1.0
            else:
                prv = [x for x in b if x < self.t - eps]
                t = prv[-1] if prv else 0.0
            self.playing = False
            with self._quiet():
                self.play_cb.value = False
            self.set_time(t)

    def current_phase(self) -> int:
        b = self.plan.designs[self.k].boundaries
        return int(min(max(np.searchsorted(b, self.t, side="right") - 1, 0), len(b) - 2))

    def advance(self, dt: float) -> None:
        """Play: move time on by ``dt`` seconds of wall clock at the current speed."""
        with self.lock:
            if not self.playing or self.plan is None:
                return
            t = self.t + dt * self.speed / PLAY_SECONDS
            if t >= 1.0:
                t, self.playing = 1.0, False
                with self._quiet():
                    self.play_cb.value = False
            self.set_time(t)

    # ---------------------------------------------------------------- drawing
    def _clear_scene(self):
        for key, h in list(self.handles.items()):
            for x in h if isinstance(h, list) else [h]:
                try:
                    x.remove()
                except Exception:
                    pass
        self.handles = {}

    def _rebuild_scene(self):
        from planner.design import Design
        from planner.folded_state import folded_state

        self._clear_scene()
        scene = self.client.scene
        if self.plan is None:
            self.title.content = "**selffold** — no finished plan yet: run one on the page."
            self.phase_md.content = ""
            return
        plan, d = self.plan, self.plan.designs[self.k]
        self.geom = self.viewer.geometry(plan.sheet)
        self.design = Design(d.name, plan.sheet, d.fold_angles)
        state = folded_state(self.design, d.angles_at(self.t))
        fc = state.faces_coords
        scene.add_frame("/plan", show_axes=False, position=(-plan.nx / 2, -plan.ny / 2, 0.0))
        g = self.geom
        v = g.tiles(fc)
        self.handles["top"] = scene.add_mesh_simple("/plan/top", v, g.top_faces, color=TOP_SIDE, side="front",
                                                    flat_shading=True)
        self.handles["bottom"] = scene.add_mesh_simple("/plan/bottom", v, g.bottom_faces, color=BOTTOM_SIDE,
                                                       side="front", flat_shading=True)
        other = np.setdiff1d(np.union1d(g.hinges, g.boundary), self._crease_edges())
        self.grid_edges = other
        self.handles["grid"] = scene.add_line_segments("/plan/grid", g.segments(fc, other), colors=(90, 90, 90),
                                                       thickness=1.0, thickness_units="screen")
        ce = self._crease_edges()
        self.crease_edges = ce
        self.handles["creases"] = scene.add_line_segments(
            "/plan/creases", g.segments(fc, ce), colors=self._crease_colors(), thickness=4.0,
            thickness_units="screen")
        self._add_actuators(fc)
        self._add_threads(fc)
        self._legend()
        self.title.content = (f"**{d.name}** — plan `{self.plan_id}` · {plan.model} model · "
                              f"{len(plan.designs)} design(s) on {plan.nx}×{plan.ny}")
        self._phase_text()
        if self._camera_plan == self.plan_id:
            return  # switching design or colours keeps the user's camera
        self._camera_plan = self.plan_id
        position, look_at = camera_pose(plan.nx, plan.ny, folded_state(self.design).faces_coords)
        try:
            self.client.camera.up_direction = (0.0, 0.0, 1.0)
            self.client.camera.position = position
            self.client.camera.look_at = look_at
        except Exception:
            pass

    def _crease_edges(self) -> np.ndarray:
        """Hinges that are a crease in any design of the plan (all get an actuator)."""
        finals = np.array([d.fold_angles for d in self.plan.designs])
        return np.flatnonzero((finals != 0).any(axis=0))

    def _crease_colors(self) -> np.ndarray:
        ce = self.crease_edges
        final = self.plan.designs[self.k].fold_angles[ce]
        col = np.tile(np.array(NEUTRAL, np.uint8), (len(ce), 1))
        if self.color_mode == "mountain/valley":
            col[final < 0] = MOUNTAIN
            col[final > 0] = VALLEY
        elif self.color_mode == "group":
            eg = self.plan.edge_groups(self.k)[ce]
            pal = np.array(GROUP_PALETTE, np.uint8)
            col[eg >= 0] = pal[eg[eg >= 0] % len(pal)]
        else:
            bi = np.isin(ce, np.asarray(self.plan.bidirectional, int))
            col[bi] = BIDIRECTIONAL
        col2 = np.concatenate([col, col])  # top and bottom copies
        return np.repeat(col2[:, None, :], 2, axis=1)

    def _recolor(self):
        h = self.handles.get("creases")
        if h is not None:
            h.colors = self._crease_colors()
        self._legend()

    def _legend(self):
        """What the crease colours mean in the current mode (HTML colour swatches)."""
        if self.plan is None:
            self.legend_md.content = ""
            return

        def sw(rgb, text):
            return f'<span style="color:rgb{tuple(rgb)}">&#9632;</span> {text}'

        if self.color_mode == "mountain/valley":
            parts = [sw(MOUNTAIN, "mountain"), sw(VALLEY, "valley"), sw(NEUTRAL, "flat in this design")]
        elif self.color_mode == "group":
            eg = self.plan.edge_groups(self.k)
            used = sorted({int(g) for g in eg[self.crease_edges] if g >= 0}) if len(self.crease_edges) else []
            parts = [sw(GROUP_PALETTE[g % len(GROUP_PALETTE)], f"group {self.plan.groups[g]['id']}") for g in used]
            parts = parts or ["this plan reports no groups"]
            parts.append(sw(NEUTRAL, "not in this design"))
        else:
            parts = [sw(BIDIRECTIONAL, f"bidirectional ({len(self.plan.bidirectional)} hinges)"),
                     sw(NEUTRAL, "one direction")]
        self.legend_md.content = " &nbsp; ".join(parts)

    def _add_actuators(self, fc):
        acts = [a for a in self.plan.actuators if a.get("edge") is not None]
        if not acts:
            return
        self.act_edges = np.array([a["edge"] for a in acts], int)
        pts = self.geom.segments(fc, self.act_edges, lift=0.03)[: len(acts)].mean(axis=1)
        col = np.tile(np.array((40, 40, 40), np.uint8), (len(acts), 1))
        col[np.isin(self.act_edges, np.asarray(self.plan.bidirectional, int))] = BIDIRECTIONAL
        self.handles["actuators"] = self.client.scene.add_point_cloud(
            "/plan/actuators", pts, colors=col, point_size=0.05, point_shape="diamond")
        self.handles["actuators"].visible = bool(self.actuators_cb.value)

    def _add_threads(self, fc):
        self.handles["threads"] = []
        self.drawn_threads = []
        pal = np.array(GROUP_PALETTE, np.uint8)
        gid = {g["id"]: i for i, g in enumerate(self.plan.groups)}
        for i, th in enumerate(self.plan.threads):
            pts = self._thread_points(fc, th)
            if len(pts) < 2:
                continue
            c = tuple(int(x) for x in pal[gid.get(th.get("group"), i) % len(pal)])
            h = self.client.scene.add_spline_catmull_rom(f"/plan/thread{i}", pts, color=c, thickness=4.0, thickness_units="screen")
            h.visible = bool(self.threads_cb.value)
            self.handles["threads"].append(h)
            self.drawn_threads.append(th)

    def _thread_points(self, fc, th) -> np.ndarray:
        """The route: through each hole (a tile corner pulled towards the tile's centre), over
        (top) or under (bottom) each hinge crossed between two holes (paper §5)."""
        return self.geom.thread_route(fc, th["holes"], th["crosses"], th.get("vertex"))

    def _phase_text(self):
        d = self.plan.designs[self.k]
        if not d.phase_groups:
            self.phase_md.content = f"t = {self.t:.3f}"
            return
        p = self.current_phase()
        fire = [str(self.plan.groups[g]["id"]) for g in d.phase_groups[p]] if p < len(d.phase_groups) else []
        self.phase_md.content = (f"Phase **{p + 1}** of {len(d.phase_groups)} · t = {self.t:.3f}  \n"
                                 f"groups firing: {', '.join(fire) or '—'}")

    def _update_frame(self):
        """Recompute the folded state at ``self.t`` and send only the moving arrays."""
        from planner.folded_state import folded_state

        if self.plan is None or "top" not in self.handles:
            return
        d = self.plan.designs[self.k]
        fc = folded_state(self.design, d.angles_at(self.t)).faces_coords
        g = self.geom
        with self.client.atomic():
            v = g.tiles(fc)
            self.handles["top"].vertices = v
            self.handles["bottom"].vertices = v
            self.handles["grid"].points = g.segments(fc, self.grid_edges)
            self.handles["creases"].points = g.segments(fc, self.crease_edges)
            if "actuators" in self.handles:
                self.handles["actuators"].points = g.segments(fc, self.act_edges, lift=0.03)[: len(self.act_edges)].mean(axis=1)
            for h, th in zip(self.handles.get("threads", []), self.drawn_threads):
                h.points = self._thread_points(fc, th)
        self._phase_text()
        self.frames += 1


class Viewer:
    """The viser server of the app. ``start(store)`` binds ``host:port`` (a busy port is replaced
    by the next free one: read :attr:`port`); ``stop()`` frees it."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8080, fps: float = 60.0):
        self.host, self.requested_port, self.fps = host, port, fps
        self.server = None
        self.store = None
        self.clients: dict[int, ClientView] = {}
        self._lock = threading.Lock()
        self._plans: dict[str, ViewPlan] = {}
        self._geoms: dict = {}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # -------------------------------------------------------------------- lifecycle
    @property
    def running(self) -> bool:
        return self.server is not None

    @property
    def port(self) -> int | None:
        return None if self.server is None else int(self.server.get_port())

    @property
    def url(self) -> str | None:
        if self.server is None:
            return None
        h = "127.0.0.1" if self.host in ("0.0.0.0", "::", "") else self.host
        return f"http://{h}:{self.port}/"

    def start(self, store=None) -> "Viewer":
        import viser

        if self.server is not None:
            return self
        self.store = store
        # viser prints its own URL banner; the app prints the one URL to open (the page).
        with contextlib.redirect_stdout(io.StringIO()):
            self.server = viser.ViserServer(host=self.host, port=self.requested_port, verbose=False)
        self.server.gui.configure_theme(control_width="medium", show_logo=False, show_share_button=False)
        self.server.gui.main_panel.dock_right()  # the controls beside the sheet, not over it
        self.server.scene.set_up_direction("+z")
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)
        self._stop.clear()
        self._thread = threading.Thread(target=self._play_loop, name="selffold-viewer-play", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
            self._thread = None
        if self.server is not None:
            with contextlib.redirect_stdout(io.StringIO()):
                self.server.stop()
            self.server = None
        self.clients.clear()

    # ---------------------------------------------------------------------- plans
    def add_plan(self, plan_id: str, plan: ViewPlan) -> None:
        """Show a plan that is not in the store (tests, benchmarks)."""
        with self._lock:
            self._plans[plan_id] = plan

    def load(self, plan_id: str) -> ViewPlan | None:
        with self._lock:
            if plan_id in self._plans:
                return self._plans[plan_id]
        if self.store is None:
            return None
        blob = self.store.plan_view(plan_id)
        if blob is None:
            return None
        plan = ViewPlan.from_bytes(blob)
        with self._lock:
            if len(self._plans) > 16:
                self._plans.pop(next(iter(self._plans)))
            self._plans[plan_id] = plan
        return plan

    def latest_plan(self) -> str | None:
        if self.store is not None:
            pid = self.store.latest_done_plan()
            if pid is not None:
                return pid
        with self._lock:
            return next(reversed(self._plans), None) if self._plans else None

    def plan_options(self) -> list[str]:
        out = []
        if self.store is not None:
            for rec in reversed(self.store.list_plans("done")):
                names = ", ".join(d["name"] for d in rec.request.get("resolved", []))
                out.append(f"{rec.id} ({names})")
        with self._lock:
            out += [f"{pid} (local)" for pid in self._plans if not any(o.startswith(pid) for o in out)]
        return out

    def plan_finished(self, plan_id: str) -> None:
        """Job callback: offer the new plan in every browser's plan list."""
        for cv in list(self.clients.values()):
            try:
                cv.refresh_plan_options()
            except Exception:
                log.exception("refreshing plan list")

    def geometry(self, sheet) -> SheetGeometry:
        key = (sheet.nx, sheet.ny)
        with self._lock:
            if key not in self._geoms:
                self._geoms[key] = SheetGeometry(sheet)
            return self._geoms[key]

    # -------------------------------------------------------------------- clients
    def _requested_plan(self, client) -> str | None:
        """The ``plan`` query of this browser's websocket URL (set by the page's iframe)."""
        try:
            conn = self.server._websock_server._live_connections.get(client.client_id)
            path = conn.request.path
        except AttributeError:
            return None
        q = parse_qs(urlsplit(path).query).get("plan")
        return q[0] if q else None

    def _connect(self, client) -> None:
        try:
            cv = ClientView(self, client, self._requested_plan(client))
        except Exception:
            log.exception("viewer: building the scene for client %s", client.client_id)
            return
        self.clients[client.client_id] = cv

    def _disconnect(self, client) -> None:
        self.clients.pop(client.client_id, None)

    def _play_loop(self) -> None:
        period = 1.0 / self.fps
        last = time.perf_counter()
        while not self._stop.is_set():
            now = time.perf_counter()
            dt, last = now - last, now
            for cv in list(self.clients.values()):
                if cv.playing:
                    try:
                        cv.advance(dt)
                    except Exception:
                        log.exception("viewer: animation step")
                        cv.playing = False
            time.sleep(max(0.0, period - (time.perf_counter() - now)))


# ========================================================================= animation
#: Most frames one downloadable animation records (the motion is resampled evenly in time).
MAX_ANIMATION_FRAMES = 120
#: Budget of raw frame data (bytes) one animation records; large sheets get fewer frames.
ANIMATION_BYTES = 40_000_000


def animation_frame_times(design: ViewDesign, frames: int = MAX_ANIMATION_FRAMES) -> np.ndarray:
    """Times (0 → 1) of an animation's frames: one per motion sample when there are at most
    ``frames`` samples, else ``frames`` evenly spaced times; phase boundaries are always frames
    (the recording pauses on them)."""
    ts = np.asarray(design.times, float)
    if len(ts) > frames:
        ts = np.linspace(float(ts[0]), float(ts[-1]), max(int(frames), 2))
    ts = np.union1d(ts, [t for t in design.phase_times if ts[0] < t < ts[-1]])
    return ts


def animation_html(view: ViewPlan, k: int = 0, frames: int = MAX_ANIMATION_FRAMES,
                   seconds: float = PLAY_SECONDS, pause: float = 0.6) -> tuple[str, int]:
    """A self-contained HTML page (viser's scene serializer; its own play button and scrubber)
    that plays design ``k``'s motion: the two-sided tiles, the creases in mountain/valley
    colours and the thread routes, ``seconds`` long plus ``pause`` seconds held on every phase
    boundary and at the end. Returns ``(html, number of frames)``; large sheets record fewer
    frames (at most :data:`ANIMATION_BYTES` of frame data, at least 10 frames).

    Recording needs a viser server of its own (the app's one draws per browser): a temporary
    one on a free loopback port, stopped before returning.
    """
    import viser

    from planner.design import Design
    from planner.folded_state import folded_state

    d = view.designs[k]
    sheet = view.sheet
    geom = SheetGeometry(sheet)
    design = Design(d.name, sheet, d.fold_angles)
    # per frame: the tile vertices (shared by both sides) and two copies of every edge segment
    per_frame = 36 * sheet.num_faces + 48 * sheet.num_edges
    frames = max(10, min(int(frames), ANIMATION_BYTES // per_frame))
    ts = animation_frame_times(d, frames)
    finals = np.array([x.fold_angles for x in view.designs])
    creases = np.flatnonzero((finals != 0).any(axis=0))
    grid = np.setdiff1d(np.union1d(geom.hinges, geom.boundary), creases)
    col = np.tile(np.array(NEUTRAL, np.uint8), (len(creases), 1))
    col[d.fold_angles[creases] < 0] = MOUNTAIN
    col[d.fold_angles[creases] > 0] = VALLEY
    col = np.repeat(np.concatenate([col, col])[:, None, :], 2, axis=1)
    pal = np.array(GROUP_PALETTE, np.uint8)
    gid = {g["id"]: i for i, g in enumerate(view.groups)}
    boundaries = set(float(x) for x in d.phase_times)

    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        scene = server.scene
        scene.set_up_direction("+z")
        ser = server.get_scene_serializer()
        fc = folded_state(design, d.angles_at(float(ts[0]))).faces_coords
        position, look_at = camera_pose(view.nx, view.ny, folded_state(design).faces_coords)
        server.initial_camera.up_direction = (0.0, 0.0, 1.0)
        server.initial_camera.position = position
        server.initial_camera.look_at = look_at
        scene.add_frame("/plan", show_axes=False, position=(-view.nx / 2, -view.ny / 2, 0.0))
        v = geom.tiles(fc)
        top = scene.add_mesh_simple("/plan/top", v, geom.top_faces, color=TOP_SIDE, side="front", flat_shading=True)
        bottom = scene.add_mesh_simple("/plan/bottom", v, geom.bottom_faces, color=BOTTOM_SIDE, side="front",
                                       flat_shading=True)
        grid_h = scene.add_line_segments("/plan/grid", geom.segments(fc, grid), colors=(90, 90, 90), thickness=1.0,
                                         thickness_units="screen")
        crease_h = scene.add_line_segments("/plan/creases", geom.segments(fc, creases), colors=col, thickness=4.0,
                                           thickness_units="screen")
        threads = []
        for i, th in enumerate(view.threads):
            pts = geom.thread_route(fc, th["holes"], th["crosses"], th.get("vertex"))
            if len(pts) < 2:
                continue
            c = tuple(int(x) for x in pal[gid.get(th.get("group"), i) % len(pal)])
            threads.append((scene.add_spline_catmull_rom(f"/plan/thread{i}", pts, color=c, thickness=4.0,
                                                         thickness_units="screen"), th))
        n = max(view.nx, view.ny)
        bounds = d.boundaries

        def caption(t: float) -> str:
            p = int(min(max(np.searchsorted(bounds, t, side="right") - 1, 0), len(bounds) - 2))
            return f"{d.name} · phase {p + 1} of {len(bounds) - 1} · t = {t:.2f}"

        label = scene.add_label("/plan/title", caption(float(ts[0])), position=(view.nx / 2, -0.1 * n, 0.0))
        step = seconds / max(len(ts) - 1, 1)
        ser.insert_sleep(pause)
        for i, t in enumerate(ts[1:], start=1):
            fc = folded_state(design, d.angles_at(float(t))).faces_coords
            v = geom.tiles(fc)
            top.vertices = v
            bottom.vertices = v
            grid_h.points = geom.segments(fc, grid)
            crease_h.points = geom.segments(fc, creases)
            for h, th in threads:
                h.points = geom.thread_route(fc, th["holes"], th["crosses"], th.get("vertex"))
            label.text = caption(float(t))
            ser.insert_sleep(step + (pause if float(t) in boundaries or i == len(ts) - 1 else 0.0))
        html = ser.as_html()
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
    return html, len(ts)
