"""app/view_model.py, app/scene.py, app/viewer.py: the plan's view data, the mesh/line geometry, per-browser scenes.

The last test connects two headless Chromium pages to a live viser server (marked ``browser``;
skipped when /usr/bin/chromium is missing); tests/test_browser.py checks the rendered pixels.
"""

import html
import re
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from app.scene import motion_bounds
from app.view_model import ViewExecution, view_execution
from app.viewer import (MAX_ANIMATION_FRAMES, ClientView, SheetGeometry, ViewDesign, ViewPlan, Viewer,
                        animation_frame_times, animation_html, camera_pose, md_text)
from helpers import line_fold, tray4
from planner.folded_state import folded_state
from planner.motion import Motion

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run", "--enable-unsafe-swiftshader"]


def linear_motion(design, T=21):
    t = np.linspace(0, 1, T)
    return Motion(design, t, t[:, None] * design.fold_angles[None, :], np.zeros(T))


def test_view_plan_round_trip():
    a, b = line_fold(4, 4, (2, 0), (2, 4), 90), line_fold(4, 4, (2, 0), (2, 4), -180)
    groups = [{"id": 1, "edges": [3], "angles": [90.0], "signature": [[0, 0]]}]
    v = ViewPlan.from_motions([linear_motion(a), linear_motion(b)], phase_times=[[0.5], []],
                              phase_groups=[[[0], []], [[]]], groups=groups,
                              threads=[{"group": 1, "vertex": 6, "holes": [[0, 1], [1, 2]], "crosses": [[3, 1]]}])
    w = ViewPlan.from_bytes(v.to_bytes())
    assert (w.nx, w.ny, w.model, w.groups, w.threads) == (4, 4, "edge", tuple(groups), v.threads)
    for x, y in zip(v.designs, w.designs):
        assert x.name == y.name and x.phase_times == y.phase_times and x.phase_groups == y.phase_groups
        assert np.array_equal(x.fold_angles, y.fold_angles) and np.array_equal(x.times, y.times)
        assert np.allclose(x.motion, y.motion, atol=1e-4)  # stored as float32
    # the line's 4 hinges are valley in one design and mountain in the other
    assert sorted(w.bidirectional) == sorted(a.creases.tolist())


def test_angles_at_interpolates_samples():
    d = tray4()
    m = linear_motion(d, T=5)
    vd = ViewDesign("tray", "id", d.fold_angles, m.times, m.fold_angles.astype(np.float32))
    assert np.allclose(vd.angles_at(0.25), m.fold_angles[1])
    assert np.allclose(vd.angles_at(0.375), (m.fold_angles[1] + m.fold_angles[2]) / 2)
    assert np.allclose(vd.angles_at(-1), 0) and np.allclose(vd.angles_at(2), d.fold_angles)
    assert vd.boundaries == [0.0, 1.0]


def test_geometry_follows_the_folded_state():
    d = tray4()
    s = d.sheet
    g = SheetGeometry(s, shrink=0.0)
    st = folded_state(d)
    tiles = g.tiles(st.faces_coords)
    assert tiles.shape == (3 * s.num_faces, 3) and np.allclose(tiles, st.faces_coords.reshape(-1, 3), atol=1e-6)
    assert np.array_equal(g.bottom_faces[:, ::-1], g.top_faces)  # the bottom side is the top reversed
    seg = g.segments(st.faces_coords, s.hinges, lift=0.0)
    H = len(s.hinges)
    ends = st.vertices_coords[s.edges_vertices[s.hinges]]
    assert np.allclose(seg[:H], ends, atol=1e-6) and np.allclose(seg[H:], ends, atol=1e-6)
    lifted = g.segments(st.faces_coords, s.hinges, lift=0.01)
    assert np.allclose(np.linalg.norm(lifted[:H] - seg[:H], axis=2), 0.01, atol=1e-6)
    assert np.allclose(g.points(st.faces_coords, np.arange(s.num_vertices)), st.vertices_coords, atol=1e-12)


def test_edge_groups_and_summary():
    d = tray4()
    s = d.sheet
    walls = [int(e) for e in d.creases if d.fold_angles[e] == 90]
    rest = [int(e) for e in d.creases if d.fold_angles[e] != 90]
    groups = [{"id": "g1", "edges": walls, "angles": [90.0] * len(walls), "signature": [["tray", 0]]},
              {"id": "g2", "edges": rest, "angles": [float(d.fold_angles[e]) for e in rest], "signature": [["tray", 1]]}]
    v = ViewPlan.from_motions([linear_motion(d)], phase_times=[[0.6]], phase_groups=[[[0], [1]]], groups=groups)
    eg = v.edge_groups(0)
    assert set(np.flatnonzero(eg == 0)) == set(walls) and set(np.flatnonzero(eg == 1)) == set(rest)
    summ = v.summary(samples=6)
    (sd,) = summ["designs"]
    assert sd["phase_times"] == [0.6] and sd["phase_groups"] == [["g1"], ["g2"]]
    assert len(sd["times"]) == 6 and len(sd["creases"]) == 20
    c = sd["creases"][0]
    assert c["angles"][0] == 0 and c["angles"][-1] == c["final"] and c["group"] in ("g1", "g2")
    assert s.edge_at(tuple(c["hinge"][0]), tuple(c["hinge"][1])) >= 0


# ------------------------------------------------------------------- with a browser
browser = pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="needs /usr/bin/chromium")


@pytest.fixture
def live_viewer():
    v = Viewer(port=0).start()
    d = tray4().refined(2)
    v.add_plan("p1", ViewPlan.from_motions([linear_motion(d), linear_motion(line_fold(8, 8, (4, 0), (4, 8), 90))],
                                           phase_times=[[0.5], []], phase_groups=[[[], []], [[]]]))
    yield v
    v.stop()


def _wait(pred, timeout=30):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if pred():
            return True
        time.sleep(0.05)
    return False


@browser
@pytest.mark.browser
def test_two_browsers_have_their_own_scene_and_time(live_viewer):
    from playwright.sync_api import sync_playwright

    v = live_viewer
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            pages = [b.new_page(viewport={"width": 800, "height": 600}) for _ in range(2)]
            for pg in pages:
                pg.goto(f"http://127.0.0.1:{v.port}/?websocket=ws://127.0.0.1:{v.port}/%3Fplan%3Dp1")
            assert _wait(lambda: len(v.clients) == 2)
            c1, c2 = list(v.clients.values())
            assert c1.plan_id == c2.plan_id == "p1" and isinstance(c1, ClientView)
            c1.set_time(0.0)  # flat
            assert c1.t == 0.0 and c2.t == 1.0  # the other browser keeps its time
            c1.step_phase(+1)
            assert c1.t == 0.5 and c1.current_phase() == 1
            c1.step_phase(-1)
            assert c1.t == 0.0
            # design selector and colour modes on one browser only
            c2.design_dd.value = c2.plan.designs[1].name
            assert _wait(lambda: c2.k == 1) and c1.k == 0
            for mode in ("group", "bidirectional", "mountain/valley"):
                c2.color_dd.value = mode
                assert _wait(lambda: c2.color_mode == mode)
            # play advances time on that browser only
            c1.play_cb.value = True
            assert _wait(lambda: c1.t > 0.05, 10) and c2.t == 1.0
            c1.play_cb.value = False
            frames = c1.frames
            assert frames > 2
        finally:
            b.close()


def test_view_plan_from_a_real_thread_plan():
    """plan.json's threads, actuators, phases and groups map onto sheet indices the viewer draws."""
    pipeline = pytest.importorskip("planner.pipeline")
    from app.viewer import view_plan_bytes

    p = pipeline.plan([tray4()], model="thread", objective="none", epsilon=5)
    v = ViewPlan.from_bytes(view_plan_bytes(p))
    pj = p.plan_json
    assert v.model == "thread" and (v.nx, v.ny) == (p.sheet.nx, p.sheet.ny)
    assert len(v.threads) == len(pj["threads"]) == p.metrics["threads"] > 0
    assert len(v.actuators) == len(pj["actuators"])
    (d,) = v.designs
    assert [[v.groups[g]["id"] for g in ph] for ph in d.phase_groups] == [ph["groups"] for ph in pj["designs"][0]["phases"]]
    assert d.phase_times == tuple(p.phases[0].pause_times)
    assert np.array_equal(d.fold_angles, p.designs[0].fold_angles)
    assert d.root == p.designs[0].root  # the tile held fixed is the plan's, not the centre tile
    ex = (getattr(p, "executions", None) or (None,))[0]
    if ex is not None:  # the plan's simulated execution, frame for frame, with its phases
        assert d.execution is not None and np.allclose(d.execution.motion, ex.fold_angles, atol=1e-4)
        assert np.array_equal(d.execution.phase_of_frame, ex.phase_of_frame)
        assert [ph.reached for ph in d.execution.phases] == [ph.reached for ph in ex.phases]
        assert d.files["execution"] == pj["designs"][0]["execution"]["file"]
    s = p.sheet
    g = SheetGeometry(s)
    fc = folded_state(p.designs[0]).faces_coords
    for th, src in zip(v.threads, pj["threads"]):
        assert len(th["holes"]) == len(src["holes"]) and len(th["crosses"]) == len(src["crosses"])
        route = g.thread_route(fc, th["holes"], th["crosses"], th["vertex"], lift=0.05)
        assert route.shape == (2 * len(th["holes"]) - 1, 3)
        for k, (f, c) in enumerate(th["holes"]):
            # each hole lies on its tile, next to the thread's vertex
            n = np.cross(fc[f, 1] - fc[f, 0], fc[f, 2] - fc[f, 0])
            assert abs(np.dot(route[2 * k] - fc[f, 0], n / np.linalg.norm(n))) < 1e-9
            assert s.faces_vertices[f, c] == th["vertex"]
        for k, (e, side) in enumerate(th["crosses"]):
            assert side in (1, -1) and th["vertex"] in s.edges_vertices[e]


# ---------------------------------------------------------------- animation download
def decode_animation(html: str) -> tuple[dict, list[bytes]]:
    """The recording inside viser's standalone page (viser's own format: base64 → zstd → an
    8-byte length, msgpack, then the 8-byte-aligned binary buffers the messages point to)."""
    import base64
    import re

    import msgspec
    import zstandard

    raw = base64.b64decode(re.search(r'window.__VISER_EMBED_DATA__="([^"]+)"', html).group(1))
    inner = zstandard.ZstdDecompressor().decompress(raw[8:], max_output_size=int.from_bytes(raw[:8], "little"))
    n = int.from_bytes(inner[:8], "little")
    doc = msgspec.msgpack.decode(inner[8 : 8 + n])
    buffers, at = [], 8 + n
    for size in doc["binaryBufferLengths"]:
        at += (8 - at % 8) % 8
        buffers.append(inner[at : at + size])
        at += size
    return doc, buffers


def test_animation_frame_times_one_per_sample_or_bounded():
    d = tray4()
    few = ViewDesign("tray", "id", d.fold_angles, np.linspace(0, 1, 21), np.zeros((21, d.sheet.num_edges), np.float32),
                     phase_times=(0.5, 0.73))
    ts = animation_frame_times(few)
    assert np.array_equal(ts, np.union1d(np.linspace(0, 1, 21), [0.73]))  # every sample, and each boundary
    many = ViewDesign("tray", "id", d.fold_angles, np.linspace(0, 1, 5000),
                      np.zeros((5000, d.sheet.num_edges), np.float32), phase_times=(0.3333,))
    ts = animation_frame_times(many, frames=50)
    assert len(ts) == 51 and 0.3333 in ts and ts[0] == 0 and ts[-1] == 1 and np.all(np.diff(ts) > 0)


def test_animation_html_is_self_contained_with_one_frame_per_sample():
    import re

    d = tray4()
    v = ViewPlan.from_motions([linear_motion(d, T=11)], phase_times=[[0.55]], phase_groups=[[[], []]])
    html, frames = animation_html(v, 0, seconds=4.0, pause=0.5)
    assert frames == 12  # 11 samples and the phase boundary
    assert html.lstrip().lower().startswith("<!doctype html")
    # nothing is fetched from elsewhere: no external script, style sheet, image or frame
    assert not re.search(r"""(?:src|href)\s*=\s*["']?(?:https?:)?//""", html, re.I)
    assert "__VISER_EMBED_DATA__" in html
    rec, buffers = decode_animation(html)
    updates = [(t, m["updates"]["vertices"]) for t, m in rec["messages"]
               if m.get("name") == "/plan/top" and m.get("type") == "SceneNodeUpdateMessage"]
    times = [t for t, _ in updates]
    assert len(updates) == frames - 1 and times == sorted(times)  # the first frame creates the mesh
    # 4 s of motion plus 0.5 s before the start, on the boundary and at the end
    assert abs(rec["durationSeconds"] - (4.0 + 3 * 0.5)) < 1e-9 and times[-1] < rec["durationSeconds"]
    # the recorded tiles are the folded state at each frame's time: halfway, and the design at the end
    g = SheetGeometry(d.sheet)
    ts = animation_frame_times(v.designs[0])
    for k in (5, len(ts) - 1):
        ref = updates[k - 1][1]
        got = np.frombuffer(buffers[ref["__binary_index"]], dtype=ref["dtype"]).reshape(-1, 3)
        want = g.tiles(folded_state(d, v.designs[0].angles_at(float(ts[k]))).faces_coords)
        assert np.allclose(got, want, atol=1e-5)
    assert np.allclose(want, g.tiles(folded_state(d).faces_coords), atol=1e-5)


def test_camera_frames_the_whole_motion_flat_and_folded():
    d = tray4()
    track = ViewPlan.from_motions([linear_motion(d)]).designs[0]
    lo, hi = motion_bounds(d, [track], samples=11)
    fc = folded_state(d).faces_coords.reshape(-1, 3)
    assert np.all(lo <= fc.min(axis=0) + 1e-9) and np.all(hi >= fc.max(axis=0) - 1e-9)
    assert np.all(lo <= [0, 0, 0]) and np.all(hi >= [4, 4, 0])  # the flat sheet too
    fov = np.radians(75)
    for aspect in (0.5, 1.0, 2.0):
        pos, look = camera_pose(lo, hi, fov, aspect, offset=(-2, -2, 0))
        assert np.allclose(look, (lo + hi) / 2 + [-2, -2, 0])
        assert pos[2] > look[2] and pos[1] < look[1]  # above, in front
        # every corner of the box lies inside the view frustum, and the box fills it on one side
        ahead = np.subtract(look, pos) / np.linalg.norm(np.subtract(look, pos))
        right = np.cross(ahead, [0, 0, 1.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, ahead)
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]) - [2, 2, 0]
        v = corners - pos
        depth = v @ ahead
        fx = np.abs(v @ right) / depth / (np.tan(fov / 2) * aspect)
        fy = np.abs(v @ up) / depth / np.tan(fov / 2)
        assert np.all(depth > 0) and np.all(fx < 1) and np.all(fy < 1)
        assert max(fx.max(), fy.max()) > 0.9
    # a narrow (portrait) frame puts the camera further away than a wide one
    assert np.linalg.norm(np.subtract(*camera_pose(lo, hi, fov, 0.5))) > np.linalg.norm(np.subtract(*camera_pose(lo, hi, fov, 2.0)))


# ------------------------------------------------------------------ user strings are text
NASTY = ["<iframe src=x>", "<img src=x onerror=alert(1)>", "<script>alert(1)</script>", "[click](javascript:alert(1))",
         "**bold** _it_ `code`", "a & b; &lt;"]


def test_md_text_escapes_html_and_markdown():
    for s in NASTY:
        out = md_text(s)
        assert not re.search(r"[<>\[\]()`*_&](?![#0-9]*;)", out.replace("&#", "")), out
        assert "<" not in out and ">" not in out and "[" not in out and "`" not in out
        assert html.unescape(out) == s  # the entities spell the original text
    assert md_text("a\nb   c") == "a b c" and md_text("x" * 50, limit=10) == "x" * 9 + "…"


class _FakeClient:
    """Stands in for a viser client: every GUI and scene call returns a recording mock."""

    def __init__(self):
        from unittest.mock import MagicMock

        def element(kind):
            def make(label="", *args, **kwargs):
                h = MagicMock()
                if kind == "add_markdown":
                    h.content = label
                h.options = list(args[0]) if args and isinstance(args[0], (list, tuple)) else None
                h.value = kwargs.get("initial_value", args[0] if args and not isinstance(args[0], (list, tuple)) else None)
                h.visible = kwargs.get("visible", True)
                h.disabled = False
                return h
            return make

        self.client_id = 1
        self.gui = MagicMock()
        for kind in ("add_markdown", "add_dropdown", "add_slider", "add_checkbox", "add_button"):
            setattr(self.gui, kind, element(kind))
        self.scene = MagicMock()
        self.scene.add_line_segments = lambda *a, **k: MagicMock()
        self.camera = MagicMock()
        self.camera.fov = np.radians(75)
        self.camera.aspect = 1.5
        self.atomic = MagicMock()


def _client_view(view, plan_id="p"):
    v = Viewer()
    v.add_plan(plan_id, view)
    return ClientView(v, _FakeClient(), plan_id)


def test_viewer_panel_shows_user_strings_as_text():
    d = tray4()
    from planner.design import Design

    nasty = Design(NASTY[0], d.sheet, d.fold_angles, NASTY[1])
    cv = _client_view(ViewPlan.from_motions([linear_motion(nasty)]))
    title = cv.title.content
    assert "<iframe" not in title and "<img" not in title
    assert html.unescape(re.sub(r"\\(.)", r"\1", title)).count(NASTY[0]) == 1
    assert "&#60;img src=x onerror=alert&#40;1&#41;&#62;" in title
    assert all("<" not in str(o) or "<iframe" in str(o) for o in cv.design_dd.options)  # dropdowns render text


# ------------------------------------------------------------------ simulated execution
def _fake_execution(design, fail_second=False):
    """An Execution-like object as planner/execution.py makes it: 1 flat frame, then 5 frames per
    phase; phase 1 folds the walls, phase 2 the corners (or stops halfway when ``fail_second``)."""
    walls = [int(e) for e in design.creases if design.fold_angles[e] == 90]
    rest = [int(e) for e in design.creases if design.fold_angles[e] != 90]
    final = design.fold_angles
    frames, phase_of = [np.zeros_like(final)], [0]
    a = np.zeros_like(final)
    for w in np.linspace(0.2, 1, 5):
        a = np.zeros_like(final)
        a[walls] = w * final[walls]
        frames.append(a)
        phase_of.append(1)
    for w in np.linspace(0.2, 0.4 if fail_second else 1, 5 if not fail_second else 2):
        b = a.copy()
        b[rest] = w * final[rest]
        frames.append(b)
        phase_of.append(2)
    phases = [SimpleNamespace(reached=True, reason=None, commanded=walls),
              SimpleNamespace(reached=not fail_second, commanded=rest,
                              reason="tiles <b>3</b> and 7 cross at vertex (2,2)" if fail_second else None)]
    return SimpleNamespace(fold_angles=np.array(frames), phase_of_frame=np.array(phase_of), phases=phases), walls, rest


def _tray_groups(d, walls, rest):
    return [{"id": 1, "edges": walls, "angles": [90.0] * len(walls), "signature": [[0, 0]]},
            {"id": 2, "edges": rest, "angles": [float(d.fold_angles[e]) for e in rest], "signature": [[0, 1]]}]


def test_execution_view_from_an_execution_like_object():
    d = tray4()
    ex, walls, rest = _fake_execution(d, fail_second=True)
    groups = _tray_groups(d, walls, rest)
    ve = view_execution(ex, d.sheet.num_edges, groups, 0, {"file": "execution-tray.fold", "margin": {"held": 3.5, "compliant": 1.0},
                                                            "phases": [{"max_error": 0.2}, {"max_error": 41.0}]})
    assert isinstance(ve, ViewExecution) and len(ve.motion) == 8 and not ve.reached and ve.failed_phase == 1
    assert [p.groups for p in ve.phases] == [(0,), (1,)]  # derived from the commanded hinges
    assert ve.phases[1].max_error == 41.0 and ve.file == "execution-tray.fold" and ve.margin["held"] == 3.5
    assert ve.phase_at(0.0) == 0 and ve.phase_at(1.0) == 1 and ve.phase_at(4 / 7) == 0 and ve.phase_at(5 / 7) == 1
    assert ve.phase_times == pytest.approx((5 / 7,))  # phase 2 starts where phase 1 ended (frame 5 of 0..7)
    assert np.allclose(ve.angles_at(1.0), ex.fold_angles[-1])
    v = ViewPlan.from_motions([linear_motion(d)], phase_times=[[0.6]], phase_groups=[[[0], [1]]], groups=groups,
                              executions=[ve])
    assert v.designs[0].files["execution"] == "execution-tray.fold" and v.designs[0].files["motion"] == "motion-tray.fold"
    w = ViewPlan.from_bytes(v.to_bytes())
    we = w.designs[0].execution
    assert np.allclose(we.motion, ve.motion) and np.array_equal(we.phase_of_frame, ve.phase_of_frame)
    assert [(p.reached, p.reason, p.commanded, p.groups) for p in we.phases] == \
        [(p.reached, p.reason, p.commanded, p.groups) for p in ve.phases]
    s = w.summary(samples=8)["designs"][0]
    assert s["execution"]["reached"] is False and [p["reached"] for p in s["execution"]["phases"]] == [True, False]
    assert s["execution"]["phases"][1]["groups"] == [2] and s["files"]["execution"] == "execution-tray.fold"
    assert all(len(c["executed"]) == 8 for c in s["creases"])
    # an old plan (no execution) still reads, shows and summarises
    old = ViewPlan.from_motions([linear_motion(d)])
    assert old.designs[0].execution is None and old.summary()["designs"][0]["execution"] is None
    with pytest.raises(ValueError):
        view_execution(SimpleNamespace(fold_angles=np.zeros((3, 5)), phase_of_frame=np.zeros(3), phases=[]),
                       d.sheet.num_edges)


def test_viewer_plays_the_execution_phase_by_phase_and_shows_where_it_fails():
    d = tray4()
    ex, walls, rest = _fake_execution(d, fail_second=True)
    groups = _tray_groups(d, walls, rest)
    v = ViewPlan.from_motions([linear_motion(d)], phase_times=[[0.6]], phase_groups=[[[0], [1]]], groups=groups,
                              executions=[ex])
    cv = _client_view(v)
    assert cv.track_dd.options == ["planned motion", "simulated execution"] and cv.track_dd.disabled is False
    cv.set_time(0.3)  # planned motion, phase 1: the walls' group fires
    assert cv.current_phase() == 0 and set(cv.sheet_scene.firing) == set(walls) and not cv.sheet_scene.failed
    cv.set_track("simulated execution")
    assert cv.t == 0.0 and cv.track is v.designs[0].execution
    assert "stops in phase 2 of 2" in cv.phase_md.content
    cv.step_phase(+1)  # to the start of phase 2
    cv.set_time(0.9)
    assert cv.current_phase() == 1 and set(cv.sheet_scene.firing) == set(rest) and cv.sheet_scene.failed
    cv.set_time(1.0)  # the end of the frames: where it stopped, still red, with the reason as text
    text = cv.phase_md.content
    assert "phase 2 stops here" in text and "<b>3</b>" not in text and "&#60;b&#62;3&#60;/b&#62;" in text
    assert cv.sheet_scene.failed and set(cv.sheet_scene.firing) == set(rest)
    # the scene shows the simulated angles, not the planned ones
    assert np.allclose(cv.track.angles_at(1.0), ex.fold_angles[-1])
    cv.set_track("planned motion")
    cv.set_time(1.0)
    assert len(cv.sheet_scene.firing) == 0 and "Phase **2** of 2" in cv.phase_md.content
    # a design without an execution offers only the planned motion
    cv2 = _client_view(ViewPlan.from_motions([linear_motion(d)]))
    assert cv2.track_dd.options == ["planned motion"] and cv2.track_dd.disabled is True
    cv2.set_track("simulated execution")
    assert cv2.track_name == "planned motion"


def test_callback_errors_are_logged_and_shown(caplog):
    d = tray4()
    cv = _client_view(ViewPlan.from_motions([linear_motion(d)]))
    cv.show_error("testing", RuntimeError("<b>boom</b>"))
    assert "boom" in caplog.text and cv.error_md.visible is True
    assert "&#60;b&#62;boom" in cv.error_md.content and "<b>" not in cv.error_md.content


@browser
@pytest.mark.browser
def test_live_viewer_shows_nasty_names_as_text():
    from playwright.sync_api import sync_playwright

    from planner.design import Design

    d = tray4()
    v = Viewer(port=0).start()
    v.add_plan("p1", ViewPlan.from_motions([linear_motion(Design(NASTY[0], d.sheet, d.fold_angles, NASTY[1]))]))
    try:
        with sync_playwright() as p:
            b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            try:
                page = b.new_page(viewport={"width": 900, "height": 600})
                alerts = []
                page.on("dialog", lambda dl: (alerts.append(dl.message), dl.dismiss()))
                page.goto(f"http://127.0.0.1:{v.port}/?websocket=ws://127.0.0.1:{v.port}/%3Fplan%3Dp1")
                assert _wait(lambda: len(v.clients) == 1)
                page.wait_for_function("t => document.body.innerText.includes(t)", arg=NASTY[0], timeout=20_000)
                body = page.inner_text("body")
                assert NASTY[0] in body and NASTY[1] in body
                assert page.evaluate("() => document.querySelectorAll('iframe').length") == 0
                assert page.evaluate("() => [...document.images].filter(i => i.getAttribute('src') === 'x').length") == 0
                assert alerts == []
            finally:
                b.close()
    finally:
        v.stop()


# ------------------------------------------------------------------ colours as shown, and the phone layout
def test_colours_sent_to_viser_show_as_intended():
    """viser 1.1.1 tone-maps (ACES filmic) and reads per-vertex line colours as linear: sent raw,
    the mountain red showed as (233, 128, 124). What the scene sends is pre-compensated so that
    the model of what viser shows gives back the intended colour: creases and groups (per-vertex
    lines), threads and overlays (single line colours), the two sides of the flat sheet (lit)."""
    from app.scene import (BOTTOM_SIDE, GRID, GROUP_PALETTE, MOUNTAIN, NEUTRAL, TOP_SIDE, VALLEY, aces,
                           aces_inverse, line_rgb, shown_rgb, surface_rgb, vertex_rgb)
    from planner import colours

    assert np.abs(shown_rgb(MOUNTAIN, "vertex") - (233, 128, 124)).max() <= 2  # the washed-out red, reproduced
    assert MOUNTAIN == colours.rgb(colours.MOUNTAIN) and VALLEY == colours.rgb(colours.VALLEY)
    assert GROUP_PALETTE[: len(colours.GROUP_PALETTE)] == tuple(colours.rgb(c) for c in colours.GROUP_PALETTE)
    for c in (MOUNTAIN, VALLEY, NEUTRAL, GRID, BOTTOM_SIDE):
        assert np.abs(shown_rgb(vertex_rgb(c), "vertex") - c).max() <= 3, c
        assert np.abs(shown_rgb(line_rgb(c), "line") - c).max() <= 3, c
    for c in GROUP_PALETTE[:12]:  # the brightest (orange, cyan) lie a little beyond the tone mapping's reach
        assert np.abs(shown_rgb(vertex_rgb(c), "vertex") - c).max() <= 45, c
        assert np.abs(shown_rgb(line_rgb(c), "line") - c).max() <= 45, c
    for c, normal in ((TOP_SIDE, (0, 0, 1)), (BOTTOM_SIDE, (0, 0, -1))):
        assert np.abs(shown_rgb(surface_rgb(c, normal), "surface", normal) - c).max() <= 3, c
    x = np.random.default_rng(0).uniform(0, 1, (50, 3))
    assert np.abs(aces_inverse(aces(x)) - x).max() < 1e-6
    # colours the tone mapping cannot reach come out as close as it goes, never wrapped round
    white = shown_rgb(vertex_rgb((255, 255, 255)), "vertex")
    assert white.min() > 220 and vertex_rgb((255, 255, 255)).tolist() == [255, 255, 255]


def test_scene_sends_compensated_colours_under_its_own_lights():
    from unittest.mock import MagicMock

    from app.scene import TOP_SIDE, SheetScene, configure_lighting, surface_rgb, vertex_rgb

    scene = MagicMock()
    configure_lighting(scene)
    scene.configure_environment_map.assert_called_once_with(hdri=None)
    assert scene.configure_default_lights.call_args.kwargs["enabled"] is False
    assert scene.add_light_ambient.call_count == 1 and scene.add_light_directional.call_count == 2
    d = tray4()
    view = ViewPlan.from_motions([linear_motion(d)])
    scene = MagicMock()
    sc = SheetScene(scene, view, 0, SheetGeometry(view.sheet), np.zeros(view.sheet.num_edges))
    sent = {c.args[0]: c.kwargs for c in scene.add_line_segments.call_args_list}
    np.testing.assert_array_equal(sent["/plan/creases"]["colors"], vertex_rgb(sc.crease_colors()))
    meshes = {c.args[0]: c.kwargs for c in scene.add_mesh_simple.call_args_list}
    assert meshes["/plan/top"]["color"] == surface_rgb(TOP_SIDE, (0, 0, 1))
    sc.set_color_mode("group")
    np.testing.assert_array_equal(sc.handles["creases"].colors, vertex_rgb(sc.crease_colors("group")))


def test_controls_are_a_panel_collapsed_in_a_narrow_frame():
    """The controls live in a standalone panel (at phone width viser shows it as a section of its
    bottom sheet that starts collapsed); the main panel keeps the error line; ``panel=min``
    minimises both."""
    view = ViewPlan.from_motions([linear_motion(tray4())])
    for panel in (None, "min"):
        v = Viewer()
        v.add_plan("p", view)
        client = _FakeClient()
        cv = ClientView(v, client, "p", panel)
        client.gui.add_panel.assert_called_once()
        cv.tab.__enter__.assert_called_once()
        assert cv.panel.minimize.called is (panel == "min")
        client.gui.main_panel.minimize.assert_called()
        assert cv.error_md.visible is False and cv.plan is view
