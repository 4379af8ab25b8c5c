"""The 3-D viewer: a viser server showing a plan's sheet folding, one scene per browser (docs/design.md §5).

Three rooms: :mod:`app.view_model` (what is shown: the plan reduced to tracks of fold angles,
built from the planner's ``Plan``), :mod:`app.scene` (how it is drawn: one scene builder shared
with the offline animation) and this module, the viser GUI: per browser its own scene, time,
design, colour mode and track — the **planned motion** or the **simulated execution**, which
plays phase by phase with the hinges of the running phase highlighted and a failing phase shown
in red where it stops, with its reason. The plan a browser shows is chosen by the ``plan`` query
of its websocket URL (the page embeds ``/?websocket=ws://host:port/?plan=ID``), else the newest
finished plan; ``panel=min`` starts the control panel minimised (narrow frames).

Every string that comes from a user (design names and descriptions, file names) is escaped
before it reaches viser's markdown (:func:`md_text`), so it shows as text, never as HTML. An
error in a callback or while drawing is logged and shown in the panel, never swallowed.
"""

from __future__ import annotations

import contextlib
import functools
import html
import io
import logging
import re
import threading
import time
from urllib.parse import parse_qs, urlsplit

from .scene import (  # noqa: F401  (re-exported: the server and tests import them from here)
    ANIMATION_BYTES, BIDIRECTIONAL, COLOR_MODES, FAILED, GROUP_PALETTE, MAX_ANIMATION_FRAMES, MOUNTAIN, NEUTRAL,
    PLAY_SECONDS, VALLEY, SheetGeometry, SheetScene, animation_frame_times, animation_html, camera_pose,
    configure_lighting, motion_bounds,
)
from .view_model import ViewDesign, ViewExecution, ViewPhase, ViewPlan, view_plan_bytes  # noqa: F401

log = logging.getLogger("selffold.viewer")

TRACKS = ("planned motion", "simulated execution")
#: The label of the viewer's controls (their panel's one tab; the bar they collapse to on a phone).
CONTROLS_TAB = "selffold: plan, time, colours"
_MD_SPECIAL = re.compile(r"([\\`*_{}\[\]()#+\-.!|~<>&])")


def md_text(s, limit: int | None = None) -> str:
    """``s`` as literal text inside viser markdown: HTML special characters become entities and
    markdown punctuation is backslash-escaped, so ``<iframe src=x>`` or ``[x](javascript:…)``
    show as typed. Line breaks become spaces; ``limit`` truncates with an ellipsis."""
    s = " ".join(str(s).split())
    if limit is not None and len(s) > limit:
        s = s[: limit - 1] + "…"
    return _MD_SPECIAL.sub(lambda m: "&#%d;" % ord(m.group(1)), s)


def plain_text(s, limit: int = 60) -> str:
    """``s`` on one line, truncated (for dropdown options, which viser renders as text)."""
    s = " ".join(str(s).split())
    return s if len(s) <= limit else s[: limit - 1] + "…"


def _swatch(rgb, text: str) -> str:
    return f'<span style="color:rgb{tuple(int(x) for x in rgb)}">&#9632;</span> {md_text(text)}'


# ============================================================================= viewer
class ClientView:
    """One browser's scene, GUI and state. All mutation goes through ``self.lock``."""

    def __init__(self, viewer: "Viewer", client, plan_id: str | None, panel: str | None = None):
        self.viewer, self.client = viewer, client
        self.lock = threading.RLock()
        self.plan_id: str | None = None
        self.plan: ViewPlan | None = None
        self.k = 0
        self.t = 1.0
        self.track_name = TRACKS[0]
        self.playing = False
        self.speed = 1.0
        self.color_mode = COLOR_MODES[0]
        self.frames = 0
        self.errors: list[str] = []
        self.sheet_scene: SheetScene | None = None
        self._suppress = False
        self._camera_key = None
        self._build_gui()
        if panel == "min":  # a narrow frame: the controls start collapsed to a bar, the sheet in view
            self.panel.minimize()
            client.gui.main_panel.minimize()
        self.show_plan(plan_id)

    @contextlib.contextmanager
    def _quiet(self):
        """Set controls from Python without their callbacks acting on it (viser runs
        ``on_update`` at once in the calling thread)."""
        before, self._suppress = self._suppress, True
        try:
            yield
        finally:
            self._suppress = before

    def show_error(self, what: str, exc: BaseException) -> None:
        """Log ``exc`` with its traceback and show one line of it in the panel."""
        log.error("viewer: %s", what, exc_info=exc)
        self.errors.append(f"{what}: {type(exc).__name__}: {exc}")
        try:
            self.error_md.content = ('<span style="color:#b00020">&#9888; ' + md_text(self.errors[-1], 300)
                                     + "</span>")
            self.error_md.visible = True
        except Exception:  # the GUI itself is gone (browser closed): the log has it
            log.exception("viewer: showing an error")

    def _guard(self, what: str):
        """Decorator for GUI callbacks: an exception is logged and shown, not lost in viser's pool."""
        def wrap(fn):
            @functools.wraps(fn)
            def run(*args, **kwargs):
                try:
                    return fn(*args, **kwargs)
                except Exception as e:
                    self.show_error(what, e)
            return run
        return wrap

    # ------------------------------------------------------------------------- GUI
    def _build_gui(self):
        """The controls, in a panel of their own (one tab) docked below viser's main panel, whose
        body keeps only the error line (so an error shows even with the controls collapsed).

        Why a panel: at phone width (a canvas under 576 px) viser 1.1.1 turns its controls into a
        bottom sheet that starts open and covers most of the canvas, and neither
        ``configure_theme(control_layout=...)`` (deprecated: every layout is "floating") nor
        ``main_panel.minimize()`` closes it; a standalone panel there is a section of the sheet
        that starts collapsed — one tap opens it — so the sheet is what a phone shows first."""
        gui = self.client.gui
        self.error_md = gui.add_markdown("", visible=False)
        self.panel = gui.add_panel()
        self.tab = self.panel.add_tab(CONTROLS_TAB)
        self.panel.dock_right()
        gui.main_panel.minimize()
        with self.tab:
            self._build_controls(gui)

    def _build_controls(self, gui):
        self.title = gui.add_markdown("**selffold** — no plan yet: run one on the page.")
        self.plan_dd = gui.add_dropdown("Plan", self.viewer.plan_options() or ["(none)"])
        self.design_dd = gui.add_dropdown("Design", ["(none)"])
        self.track_dd = gui.add_dropdown("Show", [TRACKS[0]], initial_value=TRACKS[0],
                                         hint="the planned motion, or the simulated execution of the phased plan "
                                              "(quasi-static actuation, phase by phase)")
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
        @self._guard("switching plans")
        def _(_):
            if self._suppress:
                return
            pid = self.plan_dd.value.split(" ")[0]
            if pid and pid != self.plan_id and pid != "(none)":
                self.show_plan(pid)

        @self.design_dd.on_update
        @self._guard("switching designs")
        def _(_):
            if self._suppress or self.plan is None:
                return
            labels = self._design_labels()
            if self.design_dd.value in labels:
                with self.lock:
                    self.k = labels.index(self.design_dd.value)
                    self._sync_track_options()
                    self._rebuild_scene()

        @self.track_dd.on_update
        @self._guard("switching between planned motion and simulated execution")
        def _(_):
            if not self._suppress:
                self.set_track(self.track_dd.value)

        @self.time_slider.on_update
        @self._guard("moving in time")
        def _(_):
            if not self._suppress:
                self.set_time(float(self.time_slider.value), from_slider=True)

        @self.play_cb.on_update
        @self._guard("playing")
        def _(_):
            with self.lock:
                self.playing = bool(self.play_cb.value)
                if self.playing and self.t >= 1.0:
                    self.t = 0.0

        @self.speed_slider.on_update
        def _(_):
            self.speed = float(self.speed_slider.value)

        @self.prev_btn.on_click
        @self._guard("stepping to the previous phase")
        def _(_):
            self.step_phase(-1)

        @self.next_btn.on_click
        @self._guard("stepping to the next phase")
        def _(_):
            self.step_phase(+1)

        @self.color_dd.on_update
        @self._guard("recolouring the creases")
        def _(_):
            with self.lock:
                self.color_mode = self.color_dd.value
                if self.sheet_scene is not None:
                    self.sheet_scene.set_color_mode(self.color_mode)
                self._legend()

        @self.threads_cb.on_update
        @self._guard("showing threads")
        def _(_):
            with self.lock:
                if self.sheet_scene is not None:
                    self.sheet_scene.set_visible(threads=bool(self.threads_cb.value))

        @self.actuators_cb.on_update
        @self._guard("showing actuators")
        def _(_):
            with self.lock:
                if self.sheet_scene is not None:
                    self.sheet_scene.set_visible(actuators=bool(self.actuators_cb.value))

    def _design_labels(self) -> list[str]:
        return [plain_text(d.name) for d in self.plan.designs] if self.plan is not None else []

    def refresh_plan_options(self):
        opts = self.viewer.plan_options() or ["(none)"]
        with self.lock:
            with self._quiet():
                cur = self.plan_dd.value
                self.plan_dd.options = opts
                match = [o for o in opts if self.plan_id and o.startswith(self.plan_id)]
                self.plan_dd.value = match[0] if match else (cur if cur in opts else opts[0])

    def _sync_track_options(self):
        """Offer "simulated execution" only for a design that has one."""
        d = self.plan.designs[self.k] if self.plan is not None else None
        has = d is not None and d.execution is not None
        opts = list(TRACKS) if has else [TRACKS[0]]
        if not has:
            self.track_name = TRACKS[0]
        with self._quiet():
            self.track_dd.options = opts
            self.track_dd.value = self.track_name
            self.track_dd.disabled = not has

    # ------------------------------------------------------------------- state
    @property
    def design(self) -> ViewDesign | None:
        return None if self.plan is None else self.plan.designs[self.k]

    @property
    def track(self):
        """What plays: the design's planned motion, or its simulated execution."""
        d = self.design
        if d is not None and self.track_name == TRACKS[1] and d.execution is not None:
            return d.execution
        return d

    def show_plan(self, plan_id: str | None):
        """Load a plan (None: the newest finished one) and draw its first design folded."""
        plan = self.viewer.load(plan_id) if plan_id else None
        if plan is None:  # none asked for, or an unknown id: the newest finished plan
            plan_id = self.viewer.latest_plan()
            plan = self.viewer.load(plan_id) if plan_id else None
        with self.lock:
            self.plan_id, self.plan, self.k, self.t, self.playing = (plan_id if plan else None), plan, 0, 1.0, False
            self.track_name = TRACKS[0]
            with self._quiet():
                self.play_cb.value = False
                self.time_slider.value = 1.0
                if plan is not None:
                    labels = self._design_labels()
                    self.design_dd.options = labels
                    self.design_dd.value = labels[0]
            self._sync_track_options()
            self.refresh_plan_options()
            self._rebuild_scene()

    def set_track(self, name: str):
        """Switch between the planned motion and the simulated execution (from the flat sheet)."""
        with self.lock:
            if name not in TRACKS or name == self.track_name:
                return
            self.track_name = name if (name == TRACKS[0] or (self.design and self.design.execution)) else TRACKS[0]
            with self._quiet():
                self.track_dd.value = self.track_name
            self.set_time(0.0 if self.track_name == TRACKS[1] else self.t)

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
            b = self.track.boundaries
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
        """0-based phase of the current track at the current time."""
        return self.track.phase_at(self.t)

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
    def _rebuild_scene(self):
        if self.sheet_scene is not None:
            self.sheet_scene.remove()
            self.sheet_scene = None
        if self.plan is None:
            self.title.content = "**selffold** — no finished plan yet: run one on the page."
            self.phase_md.content = ""
            self.legend_md.content = ""
            return
        plan, d = self.plan, self.design
        geom = self.viewer.geometry(plan.sheet)
        self.sheet_scene = SheetScene(self.client.scene, plan, self.k, geom, self.track.angles_at(self.t),
                                      color_mode=self.color_mode, threads=bool(self.threads_cb.value),
                                      actuators=bool(self.actuators_cb.value))
        self._legend()
        desc = f"  \n<small>{md_text(d.description, 160)}</small>" if d.description else ""
        self.title.content = (f"**{md_text(d.name, 80)}** — plan {md_text(self.plan_id)} · {md_text(plan.model)} model · "
                              f"{len(plan.designs)} design(s) on {plan.nx}×{plan.ny}{desc}")
        self._highlight()
        self._phase_text()
        key = (self.plan_id, self.k)
        if self._camera_key == key:
            return  # switching colours or tracks keeps the user's camera
        self._camera_key = key
        self.frame_camera()

    def frame_camera(self):
        """Point this browser's camera at the whole motion (flat and folded) of the design shown."""
        if self.sheet_scene is None:
            return
        cam = self.client.camera
        try:
            fov, aspect = float(cam.fov), float(cam.aspect)
        except Exception as e:  # the browser has not reported its camera yet: viser's defaults
            log.debug("viewer: camera not reported yet (%s)", e)
            fov, aspect = 75.0 * 3.141592653589793 / 180.0, 1.0
        position, look_at = self.viewer.camera_for(self.plan_id, self.k, self.sheet_scene, fov, aspect)
        try:
            cam.up_direction = (0.0, 0.0, 1.0)
            cam.position = position
            cam.look_at = look_at
        except Exception as e:
            self.show_error("pointing the camera", e)

    def _firing(self) -> tuple:
        """(edges to highlight, failed?) for the current time and track."""
        tr, d = self.track, self.design
        p = tr.phase_at(self.t)
        if isinstance(tr, ViewExecution):
            if not tr.phases:
                return (), False
            ph = tr.phases[p]
            failed = not ph.reached
            if self.t >= 1.0 and not failed:
                return (), False
            edges = ph.commanded or tuple(self.plan.group_edges(ph.groups))
            return edges, failed
        if not d.phase_groups or not 0.0 < self.t < 1.0 or p >= len(d.phase_groups):
            return (), False
        return tuple(self.plan.group_edges(d.phase_groups[p])), False

    def _highlight(self):
        if self.sheet_scene is not None:
            edges, failed = self._firing()
            self.sheet_scene.set_firing(list(edges), failed)

    def _legend(self):
        """What the crease colours mean in the current mode (HTML colour swatches)."""
        if self.sheet_scene is None:
            self.legend_md.content = ""
            return
        parts = [_swatch(rgb, text) for rgb, text in self.sheet_scene.legend(self.color_mode)]
        if self.color_mode == "group" and len(parts) == 1:
            parts.insert(0, "this plan reports no groups")
        self.legend_md.content = " &nbsp; ".join(parts)

    def _phase_text(self):
        tr, d = self.track, self.design
        groups = self.plan.groups
        if isinstance(tr, ViewExecution):
            n = len(tr.phases)
            head = f"Simulated execution ({md_text(tr.model)}): "
            fp = tr.failed_phase
            head += "reaches the design" if fp is None else f"stops in phase {fp + 1} of {n}"
            if not n:
                self.phase_md.content = head + f"  \nt = {self.t:.3f}"
                return
            p = tr.phase_at(self.t)
            ph = tr.phases[p]
            fire = ", ".join(md_text(groups[g]["id"]) for g in ph.groups if 0 <= g < len(groups)) or "—"
            text = f"{head}  \nPhase **{p + 1}** of {n} · t = {self.t:.3f}  \ngroups firing: {fire}"
            if not ph.reached:
                why = md_text(ph.reason or "did not reach its targets", 240)
                text += (f'  \n<span style="color:rgb{FAILED}"><b>phase {p + 1} stops here</b>: {why}</span>')
            self.phase_md.content = text
            return
        if not d.phase_groups:
            self.phase_md.content = f"t = {self.t:.3f}"
            return
        p = self.current_phase()
        fire = [md_text(groups[g]["id"]) for g in d.phase_groups[p]] if p < len(d.phase_groups) else []
        self.phase_md.content = (f"Phase **{p + 1}** of {len(d.phase_groups)} · t = {self.t:.3f}  \n"
                                 f"groups firing: {', '.join(fire) or '—'}")

    def _update_frame(self):
        """Recompute the folded state at ``self.t`` on the current track and send only the moving arrays."""
        if self.plan is None or self.sheet_scene is None:
            return
        with self.client.atomic():
            self.sheet_scene.update(self.track.angles_at(self.t))
            self._highlight()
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
        self._bounds: dict = {}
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
        self.server.gui.configure_theme(control_width="small", show_logo=False, show_share_button=False)
        self.server.gui.main_panel.dock_right()  # the controls beside the sheet, not over it; minimisable
        self.server.scene.set_up_direction("+z")
        configure_lighting(self.server.scene)  # the lights the sheet's colours are computed for (app.scene)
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
        """Dropdown labels ``"<id> (<names>)"``, newest first (viser renders them as text)."""
        out = []
        if self.store is not None:
            for rec in reversed(self.store.list_plans("done")):
                names = ", ".join(d["name"] for d in rec.request.get("resolved", []))
                out.append(f"{rec.id} ({plain_text(names, 60)})")
        with self._lock:
            out += [f"{pid} (local)" for pid in self._plans if not any(o.startswith(pid) for o in out)]
        return out

    def plan_finished(self, plan_id: str) -> None:
        """Job callback: offer the new plan in every browser's plan list."""
        for cv in list(self.clients.values()):
            try:
                cv.refresh_plan_options()
            except Exception as e:
                cv.show_error("refreshing the plan list", e)

    def geometry(self, sheet) -> SheetGeometry:
        key = (sheet.nx, sheet.ny)
        with self._lock:
            if key not in self._geoms:
                self._geoms[key] = SheetGeometry(sheet)
            return self._geoms[key]

    def camera_for(self, plan_id, k: int, sheet_scene: SheetScene, fov: float, aspect: float):
        """Camera pose for design ``k`` of a plan (its motion's bounding box, cached per design)."""
        key = (plan_id, k, id(sheet_scene.view))
        with self._lock:
            box = self._bounds.get(key)
        if box is None:
            box = motion_bounds(sheet_scene.design, [sheet_scene.d, sheet_scene.d.execution])
            with self._lock:
                if len(self._bounds) > 64:
                    self._bounds.pop(next(iter(self._bounds)))
                self._bounds[key] = box
        return camera_pose(box[0], box[1], fov, aspect, sheet_scene.offset)

    # -------------------------------------------------------------------- clients
    def _query(self, client) -> dict:
        """The query of this browser's websocket URL (set by the page's iframe): ``plan``, ``panel``."""
        try:
            conn = self.server._websock_server._live_connections.get(client.client_id)
            path = conn.request.path
        except AttributeError as e:
            log.debug("viewer: no websocket path for client %s (%s)", client.client_id, e)
            return {}
        return {k: v[0] for k, v in parse_qs(urlsplit(path).query).items() if v}

    def _connect(self, client) -> None:
        q = self._query(client)
        try:
            cv = ClientView(self, client, q.get("plan"), q.get("panel"))
        except Exception as e:
            log.exception("viewer: building the scene for client %s", client.client_id)
            try:
                client.gui.add_markdown('<span style="color:#b00020">&#9888; the viewer could not draw this plan: '
                                        + md_text(f"{type(e).__name__}: {e}", 300) + "</span>")
            except Exception:
                log.exception("viewer: showing the error to client %s", client.client_id)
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
                    except Exception as e:
                        cv.playing = False
                        cv.show_error("playing the motion", e)
            time.sleep(max(0.0, period - (time.perf_counter() - now)))
