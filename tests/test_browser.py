"""End to end in headless Chromium: the page, the API, the planner and the 3-D viewer together.

Open the page, upload a design file (and a broken one), run a plan, see the metrics, download
plan.json, and check the embedded viewer rendered the folded sheet (a screenshot that is not
blank). Needs Debian's /usr/bin/chromium (never ``playwright install``); skipped without it.
"""

import contextlib
import io
import json
import re
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import tray4

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run", "--enable-unsafe-swiftshader"]

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="needs /usr/bin/chromium"),
]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def _serve(data_dir, viewer):
    """The app on ``data_dir`` served by uvicorn in a thread; yields its base URL."""
    import uvicorn

    from app.server import create_app

    pytest.importorskip("planner.pipeline")
    app = create_app(data_dir, viewer, workers=1)
    port = _free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    t = threading.Thread(target=server.run, daemon=True)
    t.start()
    t0 = time.time()
    while not server.started:
        assert time.time() - t0 < 30 and t.is_alive(), "server did not start"
        time.sleep(0.05)
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        t.join(timeout=15)


@pytest.fixture
def live_app(tmp_path):
    from app.viewer import Viewer

    viewer = Viewer(port=0)
    with _serve(tmp_path / "data", viewer) as url:
        yield url, viewer


def _sample_file(tmp_path) -> Path:
    """A sample's design file if the samples are installed, else the docs/design.md §2 tray."""
    root = Path(__file__).resolve().parent.parent / "samples"
    if (root / "tray.json").exists():
        return root / "tray.json"
    from planner.formats.design_json import write_design_json

    p = tmp_path / "tray.json"
    p.write_text(write_design_json(tray4()))
    return p


def test_upload_plan_metrics_download_and_viewer(live_app, tmp_path):
    from PIL import Image
    from playwright.sync_api import sync_playwright

    url, viewer = live_app
    good = _sample_file(tmp_path)
    bad = tmp_path / "broken.json"
    bad.write_text('{"schema": "selffold.design/1", "name": ')
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 1000}, accept_downloads=True)
            errors = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(url + "/")
            # Drag and drop of several files at once: one accepted, one refused with the server's message.
            page.evaluate("""([a, b]) => {
                const dt = new DataTransfer();
                dt.items.add(new File([a.text], a.name, {type: "application/json"}));
                dt.items.add(new File([b.text], b.name, {type: "application/json"}));
                const dz = document.getElementById("dropzone");
                for (const type of ["dragenter", "dragover", "drop"])
                    dz.dispatchEvent(new DragEvent(type, {dataTransfer: dt, bubbles: true, cancelable: true}));
            }""", [{"name": good.name, "text": good.read_text()}, {"name": bad.name, "text": bad.read_text()}])
            page.wait_for_selector("#upload-messages li.err")
            page.wait_for_selector("#upload-messages li.ok")
            assert "broken.json" in page.inner_text("#upload-messages li.err")
            assert "invalid JSON" in page.inner_text("#upload-messages li.err")
            assert "tray" in page.inner_text("#upload-messages li.ok")
            assert page.is_checked("#designs input[type=checkbox]")
            page.select_option("#objective", "none")
            page.click("#run")
            page.wait_for_selector("#results:not([hidden])", timeout=90_000)
            metrics = page.inner_text("#metrics")
            assert "actuators" in metrics and "groups" in metrics and "20" in metrics  # the tray's 20 edge actuators
            assert page.locator("#plot svg polyline.crease-line").count() == 20  # one line per crease (Fig. 8)
            assert page.locator("#plot svg polyline.executed-line").count() == 20  # and as executed, overlaid
            assert page.locator("#drawing line.crease").count() > 0
            with page.expect_download() as dl:
                page.click("#downloads a[download='plan.json']")
            plan = json.loads(Path(dl.value.path()).read_text())
            assert plan["schema"] == "selffold.plan/1" and plan["designs"][0]["name"] == "tray"
            # the motion as a self-contained animation page, one link per design
            with page.expect_download() as dl:
                page.click("#downloads a.animation[download='animation-tray.html']")
            anim = Path(dl.value.path()).read_text()
            assert dl.value.suggested_filename == "animation-tray.html" and "__VISER_EMBED_DATA__" in anim
            assert "Done" in page.inner_text("#progress-text")
            # The embedded viewer shows the same plan, folded.
            frame = page.locator("#viewer")
            frame.scroll_into_view_if_needed()
            t0 = time.time()
            while not viewer.clients and time.time() - t0 < 30:
                time.sleep(0.1)
            (cv,) = viewer.clients.values()
            assert cv.plan_id == plan_id_from(page) and cv.plan is not None
            time.sleep(8)  # software WebGL needs a few seconds for the first frames
            shot = np.asarray(Image.open(io.BytesIO(frame.screenshot())).convert("RGB")).astype(int)
            assert shot.std() > 5  # the iframe shows something (scene and GUI)
            # The WebGL canvas alone (no GUI, no notifications), as the browser drew it.
            render = cv.client.get_render(300, 400).astype(int)[..., :3]
            sheet_px = (np.abs(render - 255).sum(axis=2) > 60).mean()
            assert sheet_px > 0.01, f"viewer canvas looks blank ({sheet_px:.4f} non-white)"
            cv.set_time(0.0)  # flat sheet: a different picture
            time.sleep(1)
            flat = cv.client.get_render(300, 400).astype(int)[..., :3]
            assert np.abs(flat - render).sum(axis=2).astype(bool).mean() > 0.01
            # The plan's page at phone width: nothing overflows sideways; the viewer starts minimised.
            phone = browser.new_page(viewport={"width": 420, "height": 860})
            phone.on("pageerror", lambda e: errors.append(str(e)))
            phone.goto(url + "/")
            phone.wait_for_selector("#plans li[data-status=done] a")
            assert "executes" not in phone.inner_text("#plans") or "executes:" in phone.inner_text("#plans")
            phone.click("#plans li[data-status=done] a")
            phone.wait_for_selector("#results:not([hidden])")
            phone.wait_for_selector("#plot svg")
            sw, iw = phone.evaluate("() => [document.documentElement.scrollWidth, innerWidth]")
            assert sw <= iw, f"420 px: the plan page is {sw} px wide"
            assert "panel%3Dmin" in phone.get_attribute("#viewer", "src")
            phone.screenshot(path="/tmp/selffold-shots/plan-420.png", full_page=True)
            assert errors == []
        finally:
            browser.close()


def plan_id_from(page) -> str:
    src = page.get_attribute("#viewer", "src")
    from urllib.parse import parse_qs, unquote, urlsplit

    ws = unquote(parse_qs(urlsplit(src).query)["websocket"][0])
    return parse_qs(urlsplit(ws).query)["plan"][0]


LONG = "a-very-long-design-name-that-goes-on-and-on-and-on-forever-and-ever-without-any-space"


def _upload(page, name: str, text: str):
    page.set_input_files("#file-input", files=[{"name": name, "mimeType": "application/json", "buffer": text.encode()}])
    page.wait_for_function("n => [...document.querySelectorAll('#upload-messages li.ok')].some(li => li.textContent.startsWith(n))",
                           arg=name)
    page.wait_for_function("() => !document.querySelector('#designs .muted') || document.querySelector('#designs label')")


def test_selections_say_what_they_do_and_the_page_fits_every_width(live_app, tmp_path):
    """The plan button lists what it plans and refuses duplicates; an upload is not ticked on top of
    a selection; at phone width nothing overflows sideways and every delete button stays visible;
    screenshots at the four widths (/tmp/selffold-shots) for a person to look at."""
    from playwright.sync_api import sync_playwright

    url, _ = live_app
    tray = json.loads(_sample_file(tmp_path).read_text())
    shots = Path("/tmp/selffold-shots")
    shots.mkdir(exist_ok=True)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            errors = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(url + "/")
            page.wait_for_selector("#samples input[value=tray]")
            assert "tick designs first" in page.inner_text("#run")
            page.check("#samples input[value=tray]")
            page.check("#samples input[value=boat]")
            assert page.inner_text("#run") == "Plan 2 designs: boat, tray"
            # an upload while something is ticked: added, not ticked
            long = dict(tray, name=LONG)
            _upload(page, "long.json", json.dumps(long))
            assert "not ticked" in page.inner_text("#upload-messages li.ok")
            assert not page.is_checked(f"#designs input[data-name='{LONG}']")
            assert page.inner_text("#run") == "Plan 2 designs: boat, tray"
            # a second tray ticked: the button says so and the plan is refused with a message
            _upload(page, "tray.json", json.dumps(tray))
            page.check("#designs input[data-name='tray']")
            assert page.inner_text("#run") == "Plan 3 designs: boat, tray, tray"
            assert "ticked twice" in page.inner_text("#plan-note")
            n_plans = len(json.loads(page.evaluate("() => fetch('/api/plans').then(r => r.text())")))
            page.click("#run")
            page.wait_for_selector("#plan-error:not([hidden])")
            assert "tray is ticked twice" in page.inner_text("#plan-error")
            assert len(json.loads(page.evaluate("() => fetch('/api/plans').then(r => r.text())"))) == n_plans
            # with nothing ticked, an upload is ticked
            for cb in page.query_selector_all("#samples input:checked, #designs input:checked"):
                cb.uncheck()
            _upload(page, "tray2.json", json.dumps(dict(tray, name="tray-two")))
            assert page.is_checked("#designs input[data-name='tray-two']")
            assert page.inner_text("#run") == "Plan 1 design: tray-two"
            page.check(f"#designs input[data-name='{LONG}']")
            for w, h in ((1400, 900), (1024, 768), (768, 1000), (420, 860)):
                pg = browser.new_page(viewport={"width": w, "height": h})
                pg.on("pageerror", lambda e: errors.append(str(e)))
                pg.goto(url + "/")
                pg.wait_for_selector(f"#designs input[data-name='{LONG}']")
                pg.wait_for_selector("#samples svg")
                sw, iw = pg.evaluate("() => [document.documentElement.scrollWidth, innerWidth]")
                assert sw <= iw, f"{w} px: the page is {sw} px wide"
                for btn in pg.query_selector_all("#designs button.delete"):
                    box = btn.bounding_box()
                    assert box is not None and box["x"] >= 0 and box["x"] + box["width"] <= iw, f"{w} px: delete ✕ out of view"
                name = pg.query_selector(f"#designs label:has(input[data-name='{LONG}']) .name")
                assert name.get_attribute("title") == LONG
                assert pg.evaluate("e => e.scrollWidth > e.clientWidth", name)  # truncated with an ellipsis
                pg.screenshot(path=str(shots / f"page-{w}.png"), full_page=True)
                pg.close()
            assert errors == []
        finally:
            browser.close()


# ------------------------------------------------------------------ failed plans, user motions, execution, wiring
SHOTS = Path("/tmp/selffold-shots")
FOLD45 = {"schema": "selffold.design/1", "name": "fold45", "sheet": {"nx": 4, "ny": 4},
          "creases": [{"from": [0, 2], "to": [4, 2], "angle": 45}]}


def _get(url: str):
    """(status, body) of a GET; 4xx/5xx as their status, not an exception."""
    import urllib.error
    import urllib.request

    try:
        with urllib.request.urlopen(url, timeout=30) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


def _post(url: str, body=None, files=None):
    """(status, JSON) of a POST with a JSON body or one multipart file ``(name, bytes)``."""
    import urllib.error
    import urllib.request

    headers = {}
    if files is not None:
        boundary = "selffoldtestboundary"
        name, data = files
        body = (f"--{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"{name}\"\r\n"
                "Content-Type: application/octet-stream\r\n\r\n").encode() + data + f"\r\n--{boundary}--\r\n".encode()
        headers["content-type"] = f"multipart/form-data; boundary={boundary}"
    elif body is not None:
        body = json.dumps(body).encode()
        headers["content-type"] = "application/json"
    req = urllib.request.Request(url, data=body or b"", headers=headers, method="POST")
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return r.status, json.loads(r.read() or b"null")
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read() or b"null")


def _wait_plan(url: str, pid: str, timeout: float = 300) -> dict:
    t0 = time.time()
    while True:
        status, body = _get(f"{url}/api/plans/{pid}")
        p = json.loads(body)
        if p["status"] in ("done", "failed"):
            return p
        assert time.time() - t0 < timeout, f"plan {pid} still {p['status']} ({p['stage']}) after {timeout:g} s"
        time.sleep(0.5)


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """One server (no 3-D viewer: the page without its iframe) with a finished plan of airplane +
    boat + table, shared by the tests below (one real plan, not one per test)."""
    data = tmp_path_factory.mktemp("served") / "data"
    with _serve(data, None) as url:
        status, r = _post(f"{url}/api/plans", {"designs": ["airplane", "boat", "table"]})
        assert status == 202, r
        plan = _wait_plan(url, r["id"])
        assert plan["status"] == "done", plan
        yield {"url": url, "db": data / "selffold.db", "plan": plan}


@pytest.fixture
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            yield b
        finally:
            b.close()


def _page(browser, width=1400, height=1000):
    page = browser.new_page(viewport={"width": width, "height": height}, accept_downloads=True)
    page.errors = []
    page.on("pageerror", lambda e: page.errors.append(str(e)))
    return page


def test_failed_plan_is_red_with_its_detail_and_reruns(served, browser):
    """A failed plan in the list: red, its one-line cause, the full text (escaped, not markup)
    behind a disclosure, and a re-run button that queues the same request as a new plan."""
    from app.routers.plans import resolve_design
    from app.store import Store

    url = served["url"]
    store = Store(served["db"])
    try:
        rec = store.add_plan({"designs": ["tray"], "model": "edge", "objective": "none", "epsilon": 5.0,
                              "resolved": [resolve_design(store, "tray")]})
        line = "interrupted: the server stopped while the plan ran <b>re-run it</b>"
        detail = ("Traceback (most recent call last):\n  File \"planner/pipeline.py\", line 1, in plan\n"
                  "<img src=x onerror=\"window.__injected = 1\"><script>window.__injected = 2</script>\n"
                  + "a long line of the traceback " * 40)
        assert store.fail_plan(rec.id, line, detail)
    finally:
        store.close()
    page = _page(browser)
    page.goto(url + "/")
    # the worker's stages are the live status, by name
    for stage in ("planned", "writing files", "viewer data", "storing"):
        live = page.evaluate("s => progressText({status: 'running', stage: s, progress: 0.93})", stage)
        assert live == f"Running: {stage} — 93%"
    li = page.locator(f"#plans li[data-plan='{rec.id}'][data-status=failed]")
    li.wait_for()
    box = li.locator(".plan-failed")
    assert box.locator(".error-line").inner_text() == f"failed: {line}"  # as text, tags and all
    r, g, b = (int(x) for x in box.evaluate("e => getComputedStyle(e).color").strip("rgb()").split(",")[:3])
    assert r > 100 and r > 2 * g and r > 2 * b, "a failed plan is shown in red"
    assert not box.locator("pre").is_visible()  # the detail is folded away…
    box.locator("details.error-detail summary").click()
    assert box.locator("pre").is_visible()  # …and opens
    assert box.locator("pre").text_content() == detail
    assert box.locator("img, script, b").count() == 0 and page.evaluate("() => window.__injected") is None
    n_before = len(json.loads(_get(f"{url}/api/plans")[1]))
    box.locator("button.rerun").click()
    page.wait_for_function("n => document.querySelectorAll('#plans li').length > n", arg=n_before)
    plans = json.loads(_get(f"{url}/api/plans")[1])
    new = [p for p in plans if p["id"] not in (rec.id, served["plan"]["id"])]
    assert len(new) == 1 and new[0]["request"]["names"] == ["tray"]
    # the re-run is watched like any plan: its live stage, then the finished plan is shown
    page.wait_for_selector("#results:not([hidden])", timeout=120_000)
    assert page.inner_text("#plan-id") == new[0]["id"]
    assert page.locator(f"#plans li[data-plan='{new[0]['id']}'][data-status=done]").count() == 1
    # the list redrew while the re-run ran; the opened disclosure stayed open
    assert page.locator(f"#plans li[data-plan='{rec.id}'] details.error-detail").get_attribute("open") is not None
    assert page.errors == []


def test_upload_warnings_and_a_user_motion_attached_refused_and_removed(served, browser, tmp_path):
    """An upload's warnings show next to the design; a bad motion shows the server's detail word for
    word (422 and 400); a good one shows its file and frames with a download, plans of the design
    say they used it, and remove detaches it."""
    from planner.continuous import continuous_plan
    from planner.formats import load_design
    from planner.formats.fold import write_motion_fold

    url = served["url"]
    page = _page(browser)
    page.goto(url + "/")
    page.wait_for_selector("#samples input[value=tray]")
    _upload(page, "fold45.json", json.dumps(FOLD45))
    ok = page.locator("#upload-messages li.ok")
    assert "45°" in ok.locator(".warnings li").first.inner_text()
    item = page.locator("#designs .design-item[data-item-name=fold45]")
    assert "45°" in item.locator(".warnings").inner_text()
    (design,) = [d for d in json.loads(_get(f"{url}/api/designs")[1]) if d["name"] == "fold45"]
    assert item.locator(".warnings li").all_inner_texts() == design["validation"]["messages"]
    row = item.locator(".motion-row")
    assert row.locator("input.motion-input").get_attribute("accept") == ".fold,.csv"
    # refused: the detail as the API gives it, word for word
    bad_csv = b"time,(0,2)-(1,2)\n0,0\n1,30\n"
    for name, data, code in (("bad.csv", bad_csv, 422), ("bad.fold", b"{\n", 400)):
        status, expect = _post(f"{url}/api/designs/{design['id']}/motion", files=(name, data))
        assert status == code, expect
        page.set_input_files(f"#designs .design-item[data-item-name=fold45] input.motion-input",
                             files=[{"name": name, "mimeType": "text/plain", "buffer": data}])
        page.wait_for_function("t => { const m = document.querySelector("
                               "'#designs .design-item[data-item-name=fold45] .motion-msg.err'); "
                               "return m && m.textContent === t; }", arg=expect["detail"])
    assert "does not close" in _post(f"{url}/api/designs/{design['id']}/motion", files=("bad.csv", bad_csv))[1]["detail"]
    assert json.loads(_get(f"{url}/api/designs/{design['id']}")[1])["motion"] is None  # nothing stored
    # accepted
    good = write_motion_fold(continuous_plan(load_design_from(FOLD45, tmp_path, load_design)))
    page.set_input_files("#designs .design-item[data-item-name=fold45] input.motion-input",
                         files=[{"name": "good.fold", "mimeType": "application/json", "buffer": good.encode()}])
    page.wait_for_selector("#designs .design-item[data-item-name=fold45] .motion-msg.ok")
    motion = json.loads(_get(f"{url}/api/designs/{design['id']}/motion")[1])
    status_text = page.inner_text("#designs .design-item[data-item-name=fold45] .motion-status")
    assert status_text == f"motion: good.fold ({motion['frames']} frames)"
    link = page.locator("#designs .design-item[data-item-name=fold45] a.motion-source")
    assert link.get_attribute("href") == motion["source"]
    status, body = _get(url + link.get_attribute("href"))
    assert status == 200 and body == good.encode()
    # a plan of the design says it used the user motion
    for cb in page.query_selector_all("#samples input:checked, #designs input:checked"):
        cb.uncheck()
    page.check("#designs input[data-name='fold45']")
    page.select_option("#objective", "none")
    page.click("#run")
    page.wait_for_selector("#results:not([hidden])", timeout=120_000)
    assert "user motion: fold45" in page.inner_text("#plan-summary")
    pid = page.inner_text("#plan-id")
    page.wait_for_selector(f"#plans li[data-plan='{pid}'] .user-motions")
    assert page.inner_text(f"#plans li[data-plan='{pid}'] .user-motions") == "user motion: fold45"
    # removed
    page.click("#designs .design-item[data-item-name=fold45] button.motion-remove")
    page.wait_for_function("() => document.querySelector('#designs .design-item[data-item-name=fold45] .motion-status')"
                           ".textContent === 'planned motion'")
    assert _get(f"{url}/api/designs/{design['id']}/motion")[0] == 404
    assert page.errors == []


def load_design_from(doc: dict, tmp_path: Path, load_design):
    p = tmp_path / f"{doc['name']}.json"
    p.write_text(json.dumps(doc))
    return load_design(str(p))


def test_finished_plan_executes_with_its_files_wiring_and_fits_420(served, browser):
    """A finished plan of airplane + boat + table: every design says "executes: yes" with its margins
    and an execution file that downloads; the Fig. 8 plot overlays the executed angles; the
    wiring drawing has every trace of plan.json and the fabrication files download; screenshots at
    1400 and 420 px, and nothing overflows sideways at 420."""
    url, plan = served["url"], served["plan"]
    pid = plan["id"]
    pj = json.loads(_get(f"{url}/api/plans/{pid}/files/plan.json")[1])
    SHOTS.mkdir(exist_ok=True)
    for width, height in ((1400, 1000), (420, 860)):
        page = _page(browser, width, height)
        page.goto(url + "/")
        page.click(f"#plans li[data-plan='{pid}'][data-status=done] a")
        page.wait_for_selector("#results:not([hidden])")
        page.wait_for_selector("#plot svg")
        rows = page.locator("#metrics tr.exec")
        assert rows.count() == 3
        for k, d in enumerate(plan["design_files"]):
            row = page.locator(f"#metrics tr.exec[data-design='{d['name']}']")
            text = row.inner_text()
            assert d["executable"] is True and "executes: yes" in text
            m = pj["designs"][k]["execution"]["margin"]
            assert f"margin: held {m['held']:g}°, compliant {m['compliant']:g}°" in text
            a = row.locator("a.execution-file")
            assert a.inner_text() == d["execution"] == pj["designs"][k]["execution"]["file"]
            status, body = _get(url + a.get_attribute("href"))
            assert status == 200 and json.loads(body)["file_spec"]
        view = json.loads(_get(f"{url}/api/plans/{pid}/view?samples=240")[1])
        n_exec = sum(len(d["creases"]) for d in view["designs"] if d.get("execution"))
        assert page.locator("#plot polyline.executed-line").count() == n_exec > 0
        page.uncheck("#plot-exec")
        assert page.locator("#plot polyline.executed-line").count() == 0
        page.check("#plot-exec")
        w = pj.get("wiring")
        if w:
            assert page.is_visible("#wiring svg")
            segs = sum(len(n["segments"]) for n in w["nets"])
            assert page.locator("#wiring line.trace").count() == segs
            layer2 = sum(1 for n in w["nets"] for sg in n["segments"] if sg["layer"] > 1)
            assert page.locator("#wiring line.trace[stroke-dasharray]").count() == layer2
            assert page.locator("#wiring circle.via").count() == sum(len(n["vias"]) for n in w["nets"])
            assert page.locator("#wiring rect.pin").count() == len(w["pins"])
        for name in ("fabrication.svg", "fabrication.dxf", "bom.csv"):
            if name in plan["files"]:
                href = page.get_attribute(f"#fabrication a[download='{name}']", "href")
                assert _get(url + href)[0] == 200
        sw, iw = page.evaluate("() => [document.documentElement.scrollWidth, innerWidth]")
        assert sw <= iw, f"{width} px: the plan page is {sw} px wide"
        page.screenshot(path=str(SHOTS / f"plan-{width}.png"), full_page=True)
        assert page.errors == []
        page.close()


# ------------------------------------------------------------------ the API docs with no internet
def _offline_context(browser, blocked: list):
    """A browser context whose requests go to this machine only; everything else is aborted and
    listed in ``blocked`` (the API docs must not need a CDN)."""
    from urllib.parse import urlsplit

    ctx = browser.new_context(viewport={"width": 1400, "height": 1000})

    def route(r):
        u = r.request.url
        if u.startswith(("data:", "blob:")) or urlsplit(u).hostname in ("127.0.0.1", "localhost"):
            r.continue_()
        else:
            blocked.append(u)
            r.abort()

    ctx.route("**/*", route)
    return ctx


def test_api_docs_render_with_the_network_blocked(tmp_path, browser):
    """Swagger UI at /docs lists every operation and ReDoc at /redoc renders, with every request
    off this machine refused: their assets are served by the app (docs/design.md §5)."""
    with _serve(tmp_path / "data", None) as url:
        blocked = []
        ctx = _offline_context(browser, blocked)
        page = ctx.new_page()
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(url + "/")
        with ctx.expect_page() as docs_page:
            page.click("header a.docs")  # the page's "API docs" link opens a new tab
        docs = docs_page.value
        docs.on("pageerror", lambda e: errors.append(str(e)))
        docs.wait_for_selector(".swagger-ui .opblock .opblock-summary-path", timeout=30_000)
        assert urlsplit_path(docs.url) == "/docs"
        ops = {(m.strip().upper(), p.strip()) for m, p in zip(
            docs.locator(".opblock .opblock-summary-method").all_inner_texts(),
            docs.locator(".opblock .opblock-summary-path").all_inner_texts())}
        spec = json.loads(_get(url + "/openapi.json")[1])
        expected = {(m.upper(), p) for p, item in spec["paths"].items() for m in item}
        assert ops == expected and ("GET", "/api/health") in ops and ("POST", "/api/plans") in ops
        assert "selffold" in docs.inner_text(".swagger-ui .info .title")
        # try one operation from the docs: GET /api/health answers through Swagger UI
        op = docs.locator(".opblock-get:has(.opblock-summary-path[data-path='/api/health'])")
        op.locator(".opblock-summary").click()
        op.locator("button.try-out__btn").click()
        op.locator("button.execute").click()
        status = op.locator(".live-responses-table tbody td.response-col_status").first
        status.wait_for()
        assert status.inner_text().strip() == "200"
        docs.screenshot(path=str(SHOTS / "docs-offline.png"))
        assert blocked == [], f"Swagger UI asked for {blocked}"
        # ReDoc renders the same operations
        redoc = ctx.new_page()
        redoc.on("pageerror", lambda e: errors.append(str(e)))
        redoc.goto(url + "/redoc")
        redoc.wait_for_selector("[data-section-id^='tag/']", timeout=30_000)
        redoc.wait_for_function("() => document.body.innerText.includes('/api/health')", timeout=30_000)
        assert "selffold" in redoc.inner_text("h1")
        for op_id in (o["operationId"] for item in spec["paths"].values() for o in item.values()):
            assert redoc.locator(f"[data-section-id$='/{op_id}']").count() >= 1, op_id
        # ReDoc's only request off this machine is its "powered by" logo, which hides itself when
        # it cannot load: nothing the docs need
        redoc.wait_for_function("() => !document.querySelector('img[alt=\\'redocly logo\\']')", timeout=10_000)
        assert set(blocked) <= {"https://cdn.redoc.ly/redoc/logo-mini.svg"}, f"ReDoc asked for {blocked}"
        redoc.screenshot(path=str(SHOTS / "redoc-offline.png"))
        assert errors == []
        ctx.close()


def urlsplit_path(u: str) -> str:
    from urllib.parse import urlsplit

    return urlsplit(u).path


# ------------------------------------------------------------------ no threading: the conflict drawn
VALLEYS = {"schema": "selffold.design/1", "name": "valleys", "sheet": {"nx": 2, "ny": 1},
           "creases": [{"from": [1, 0], "to": [1, 1], "angle": 180}, {"from": [0, 0], "to": [1, 1], "angle": 180}]}
MOUNTAINS = dict(VALLEYS, name="mountains", creases=[dict(c, angle=-180) for c in VALLEYS["creases"]])


def test_unthreadable_plan_shows_the_conflict_on_the_crease_pattern(tmp_path, browser):
    """A thread plan of two designs no threading serves fails in red with the conflict drawn on
    the crease pattern (the conflicting hinges and holes highlighted), also when the failed plan
    is picked from the list later."""
    import xml.etree.ElementTree as ET

    with _serve(tmp_path / "data", None) as url:
        page = _page(browser, 1400, 1000)
        page.goto(url + "/")
        page.wait_for_selector("#samples input[value=tray]")
        _upload(page, "valleys.json", json.dumps(VALLEYS))
        _upload(page, "mountains.json", json.dumps(MOUNTAINS))
        page.check("#designs input[data-name='valleys']")
        page.check("#designs input[data-name='mountains']")
        page.select_option("#model", "thread")
        page.select_option("#objective", "none")
        page.click("#run")
        page.wait_for_selector("#plan-error:not([hidden]) figure.conflict img", timeout=120_000)
        assert "no threading exists" in page.inner_text("#plan-error .error-line")
        img = page.locator("#plan-error figure.conflict img")
        page.wait_for_function("i => i.complete && i.naturalWidth > 0", arg=img.element_handle())
        box = img.bounding_box()
        assert box["width"] > 300 and box["height"] > 100
        src = img.get_attribute("src")
        status, body = _get(url + src)
        assert status == 200
        root = ET.fromstring(body)
        ns = "{http://www.w3.org/2000/svg}"
        hinges = sorted(e.get("data-hinge") for e in root.iter(f"{ns}line") if e.get("class") == "conflict-hinge")
        assert hinges == ["(0,0)-(1,1)", "(1,0)-(1,1)"]
        assert any(e.get("class") == "conflict-hole" for e in root.iter(f"{ns}circle"))
        SHOTS.mkdir(exist_ok=True)
        page.locator("#plan-error").screenshot(path=str(SHOTS / "threading-conflict.png"))
        # later, from the list of plans: the failed plan's name shows the same
        pid = src.split("/")[3]
        page.reload()
        li = page.locator(f"#plans li[data-plan='{pid}'][data-status=failed]")
        li.wait_for()
        assert page.is_hidden("#plan-error")
        li.locator("a.names").click()
        page.wait_for_selector("#plan-error:not([hidden]) figure.conflict img")
        assert page.get_attribute("#plan-error figure.conflict img", "src") == src
        # at phone width the drawing fits
        phone = _page(browser, 420, 860)
        phone.goto(url + "/")
        phone.locator(f"#plans li[data-plan='{pid}'] a.names").click()
        phone.wait_for_selector("#plan-error:not([hidden]) figure.conflict img")
        phone.wait_for_function("() => { const i = document.querySelector('#plan-error figure.conflict img'); "
                                "return i.complete && i.naturalWidth > 0; }")
        sw, iw = phone.evaluate("() => [document.documentElement.scrollWidth, innerWidth]")
        assert sw <= iw, f"420 px: the page is {sw} px wide with the conflict drawing"
        assert page.errors == [] and phone.errors == []


# ------------------------------------------------------------------ the 3-D viewer: drawn, and framed
def sheet_pixels(with_sheet: np.ndarray, without: np.ndarray, tol: int = 12) -> np.ndarray:
    """Mask of the canvas pixels that show the sheet: where the canvas with the sheet drawn differs
    from the same canvas with the sheet hidden (tiles, grid, creases, actuators, as lit; the
    viewer's own chrome — edges, shadows — is in both and drops out)."""
    return np.abs(with_sheet - without).max(axis=2) > tol


def _sheet_visible(cv, on: bool) -> None:
    """Show or hide everything the viewer draws of the sheet (this browser's scene)."""
    scene = cv.sheet_scene
    if not hasattr(scene, "_saved_visible"):
        scene._saved_visible = {k: bool(h.visible) for k, h in scene.handles.items()}
    for k, h in scene.handles.items():
        h.visible = scene._saved_visible[k] if on else False


def _panel_cover(frame_locator) -> float:
    """Fraction of the viewer's canvas under viser's controls when they lie over it — in its
    phone layout (canvas under 576 px) a bottom sheet, fixed over the canvas's bottom right; the
    viewer makes it start collapsed to its handle and the controls' bar."""
    return frame_locator.locator("canvas").first.evaluate("""(canvas) => {
        const c = canvas.getBoundingClientRect();
        let covered = 0;
        for (const el of document.querySelectorAll("body *")) {
            if (getComputedStyle(el).position !== "fixed" || !el.innerText.includes("Connected")) continue;
            const r = el.getBoundingClientRect();
            const w = Math.max(0, Math.min(r.right, c.right) - Math.max(r.left, c.left));
            const h = Math.max(0, Math.min(r.bottom, c.bottom) - Math.max(r.top, c.top));
            covered = Math.max(covered, w * h);
        }
        return covered / (c.width * c.height);
    }""")


def _near(rgb: np.ndarray, colour, tol: int = 40) -> np.ndarray:
    """Mask of the pixels within ``tol`` of ``colour`` in every channel (ΔRGB ≤ tol)."""
    return np.abs(rgb - np.asarray(colour)).max(axis=2) <= tol


def _dismiss_notifications(frame_locator) -> None:
    """Close viser's notifications (headless Chromium's "Software WebGL rendering detected"),
    which lie over the canvas; a real GPU browser shows none."""
    for _ in range(5):
        close = frame_locator.locator(".mantine-Notification-root button, [class*='Notification'] button[class*='close']")
        if close.count() == 0:
            return
        close.first.click()
        time.sleep(0.3)


def _canvas_rgb(frame_locator):
    """The viewer's WebGL canvas as the page shows it (a screenshot of the element), (H, W, 3)."""
    from PIL import Image

    canvas = frame_locator.locator("canvas").first
    canvas.wait_for()
    return np.asarray(Image.open(io.BytesIO(canvas.screenshot())).convert("RGB")).astype(int)


def _wait_client(viewer, before: set, timeout: float = 30.0):
    t0 = time.time()
    while time.time() - t0 < timeout:
        new = [cv for cid, cv in list(viewer.clients.items()) if cid not in before]
        if new and new[0].plan is not None:
            return new[0]
        time.sleep(0.1)
    raise AssertionError("the page's viewer did not connect")


def _settled_canvas(frame_locator, timeout: float = 30.0, min_std: float = 8.0):
    """A canvas screenshot once software WebGL has drawn the scene (two shots in a row agree)."""
    t0 = time.time()
    last = None
    while True:
        rgb = _canvas_rgb(frame_locator)
        if last is not None and rgb.shape == last.shape and rgb.std() > min_std and np.abs(rgb - last).max() <= 2:
            return rgb
        assert time.time() - t0 < timeout, f"the viewer canvas did not settle (std {rgb.std():.1f})"
        last = rgb
        time.sleep(1.0)


@pytest.mark.parametrize("width,height", [(1400, 900), (420, 860)])
def test_viewer_canvas_is_drawn_and_frames_the_whole_sheet(live_app, browser, width, height):
    """The embedded viewer's canvas is not blank at t = 0 and t = 1 (pixel spread above a
    threshold), and at t = 0 the whole flat sheet is inside it: no sheet colour on the canvas's
    border rows or columns (the camera frames the whole motion, flat and folded)."""
    from PIL import Image

    url, viewer = live_app
    status, r = _post(f"{url}/api/plans", {"designs": ["boat"], "objective": "none"})
    assert status == 202, r
    plan = _wait_plan(url, r["id"])
    assert plan["status"] == "done", plan
    page = _page(browser, width, height)
    page.goto(url + "/")
    before = set(viewer.clients)
    page.click(f"#plans li[data-plan='{plan['id']}'][data-status=done] a")
    page.wait_for_selector("#results:not([hidden])")
    page.locator("#viewer").scroll_into_view_if_needed()
    cv = _wait_client(viewer, before)
    assert cv.plan_id == plan["id"]
    fl = page.frame_locator("#viewer")
    fl.locator("canvas").first.wait_for()
    time.sleep(2)
    _dismiss_notifications(fl)
    SHOTS.mkdir(exist_ok=True)
    canvas_w = fl.locator("canvas").first.bounding_box()["width"]
    if canvas_w < 576:  # viser's phone layout: the controls start collapsed, the sheet in view
        cover = _panel_cover(fl)
        assert cover < 0.12, f"{width} px: viser's controls cover {cover:.2f} of the canvas at load"
    for t in (0.0, 1.0):
        cv.set_time(t)
        rgb = _settled_canvas(fl)
        if t == 0.0:  # the flat crease pattern in the colours intended (not washed out by the rendering)
            from app.scene import MOUNTAIN, TOP_SIDE, VALLEY

            for name, colour in (("mountain", MOUNTAIN), ("valley", VALLEY)):
                n = int(_near(rgb, colour).sum())
                assert n >= 20, f"{width} px: {n} canvas pixels within ΔRGB 40 of the {name} colour {colour}"
        Image.fromarray(rgb.astype(np.uint8)).save(SHOTS / f"viewer-{width}-t{t:g}.png")
        h, w, _ = rgb.shape
        assert w >= 0.5 * page.locator("#viewer").bounding_box()["width"], "the canvas fills most of the frame"
        assert rgb.std() > 12, f"{width} px, t = {t:g}: the viewer canvas looks blank (std {rgb.std():.1f})"
        _sheet_visible(cv, False)
        empty = _settled_canvas(fl, min_std=0.0)
        _sheet_visible(cv, True)
        sheet = sheet_pixels(rgb, empty)
        assert sheet.mean() > 0.03, f"{width} px, t = {t:g}: the sheet covers {sheet.mean():.3f} of the canvas"
        if t == 0.0:
            top = (_near(rgb, TOP_SIDE, 25) & sheet).sum() / sheet.sum()
            assert top > 0.5, f"{width} px: {top:.2f} of the flat sheet shows its top side's colour {TOP_SIDE}"
        if t == 0.0:
            border = np.concatenate([sheet[:2].ravel(), sheet[-2:].ravel(), sheet[:, :2].ravel(), sheet[:, -2:].ravel()])
            assert not border.any(), (f"{width} px, t = 0: the flat sheet touches the canvas border "
                                      f"({int(border.sum())} border pixels of the sheet's colour)")
    page.locator(".viewer-wrap").screenshot(path=str(SHOTS / f"viewer-frame-{width}.png"))
    if width == 420:
        page.screenshot(path=str(SHOTS / "page-420.png"), full_page=True)
    assert page.errors == []


# ------------------------------------------------------------------ user strings are text everywhere
def test_markup_in_design_names_is_text_on_the_page_in_the_viewer_and_the_animation(live_app, browser):
    """Designs named ``<iframe src=x>``, ``<img src=x onerror=…>``, ``<script>…``, a markdown
    ``javascript:`` link, and an SVG upload whose <title> is ``<svg onload=…>``: uploaded through the
    page, planned, and shown — the design list, the plan list and summary, the download names, the
    drawings, the viewer's panel for each design and the offline animation — as the same text,
    with no element made of it and no script run (tests/test_escaping.py checks the files)."""
    from test_escaping import ALL_NAMES, NASTY_NAMES, nasty_svg_upload

    from test_api import design_doc

    url, viewer = live_app
    files = [{"name": f"d{k}.json", "type": "application/json",
              "text": design_doc(n, creases=(((1 + k % 3, 0), (1 + k % 3, 4), 90),)).decode()}
             for k, n in enumerate(NASTY_NAMES)]
    files.append({"name": "title.svg", "type": "image/svg+xml", "text": nasty_svg_upload().decode()})
    page = _page(browser)
    dialogs = []
    page.on("dialog", lambda d: (dialogs.append(d.message), d.dismiss()))
    page.add_init_script("window.alert = (m) => { window.__alerted = (window.__alerted || 0) + 1; };")
    page.goto(url + "/")
    page.evaluate("""(files) => {
        const dt = new DataTransfer();
        for (const f of files) dt.items.add(new File([f.text], f.name, {type: f.type}));
        const dz = document.getElementById("dropzone");
        for (const type of ["dragenter", "dragover", "drop"])
            dz.dispatchEvent(new DragEvent(type, {dataTransfer: dt, bubbles: true, cancelable: true}));
    }""", files)
    page.wait_for_function("() => document.querySelectorAll('#designs .design-item').length === 5", timeout=60_000)
    page.wait_for_function("() => document.querySelectorAll('#upload-messages li.ok').length === 5")
    names = page.eval_on_selector_all("#designs b.name", "els => els.map((e) => e.textContent)")
    assert sorted(names) == sorted(ALL_NAMES)
    messages = page.inner_text("#upload-messages")
    assert all(n in messages for n in ALL_NAMES), messages

    def no_markup(where: str, scope: str = "body"):
        bad = page.evaluate("""(scope) => [...document.querySelectorAll(scope + ' iframe:not(#viewer), ' + scope +
            ' img[src=x], ' + scope + ' script:not([src]):not([type]), ' + scope + ' a[href^="javascript:" i]')]
            .filter((e) => !e.closest('head')).map((e) => e.outerHTML.slice(0, 80))""", scope)
        assert bad == [], f"{where}: {bad}"
        assert page.evaluate("() => window.__alerted") is None and dialogs == [], where

    no_markup("the design list")
    for box in page.locator("#designs input[type=checkbox]").all():
        box.check()
    page.select_option("#objective", "none")
    page.click("#run")
    page.wait_for_selector("#results:not([hidden])", timeout=180_000)
    summary = page.inner_text("#plan-summary")
    assert " + ".join(ALL_NAMES) in summary or all(n in summary for n in ALL_NAMES), summary
    plans = page.inner_text("#plans")
    assert any(n in plans for n in ALL_NAMES), plans
    downloads = page.inner_text("#downloads")
    for a in page.locator("#downloads a[download]").all():
        assert re.fullmatch(r"[A-Za-z0-9._-]+", a.get_attribute("download")), a.get_attribute("download")
    assert all(n in downloads for n in ALL_NAMES), downloads  # each design's row is labelled with its name
    # the drawings shown inline: the crease pattern of each design and the groups legend
    options = page.eval_on_selector_all("#svg-file option", "els => els.map((e) => e.textContent)")
    crease = [o for o in options if o.startswith("crease-")]
    assert len(crease) == len(ALL_NAMES), options
    shown = []
    for option in crease + ["groups.svg"]:
        page.select_option("#svg-file", label=option)
        page.wait_for_function("(n) => (document.querySelector('#svg-view svg title') || {}).textContent !== n",
                               arg=shown[-1][1] if shown else "")
        page.wait_for_timeout(200)
        shown.append((option, page.text_content("#svg-view svg title"), page.inner_text("#svg-view")))
        no_markup(f"the drawing {option}")
    assert sorted(t for o, t, _ in shown if o.startswith("crease-")) == sorted(ALL_NAMES)  # each its own title
    assert all(n in shown[-1][2] for n in ALL_NAMES), shown[-1][2]  # the groups legend names every design
    no_markup("the plan page")
    # the viewer's panel, one design after another
    pid = page.inner_text("#plan-id")
    before = set()
    page.locator("#viewer").scroll_into_view_if_needed()
    cv = _wait_client(viewer, before)
    assert cv.plan_id == pid
    fl = page.frame_locator("#viewer")
    fl.locator("canvas").first.wait_for()
    for k, name in enumerate(ALL_NAMES):
        with cv.lock:
            cv.k = k
            cv._sync_track_options()
            cv._rebuild_scene()
        # the panel's title (viser markdown) holds the name as a text node (attached: the panel may be folded)
        fl.locator("body").get_by_text(name, exact=False).first.wait_for(state="attached", timeout=20_000)
        inside = fl.locator("body").evaluate(
            """(b) => [...b.querySelectorAll("iframe, img[src=x], script:not([src]), a[href^='javascript:' i]")]
                .map((e) => e.outerHTML.slice(0, 120))""")
        assert inside == [], f"viewer, design {k}: injected elements {inside}"
    assert page.evaluate("() => window.__alerted") is None and dialogs == []
    # the offline animation of each design
    for k, name in enumerate(ALL_NAMES):
        anim = _page(browser)
        anim.on("dialog", lambda d: (dialogs.append(d.message), d.dismiss()))
        anim.add_init_script("window.alert = (m) => { window.__alerted = (window.__alerted || 0) + 1; };")
        status, html_bytes = _get(f"{url}/api/plans/{pid}/animation/{k}")  # served as a download
        assert status == 200
        anim.set_content(html_bytes.decode(), wait_until="load")
        anim.wait_for_selector("canvas", timeout=30_000)
        time.sleep(1)  # its caption ("<name> · phase 1 of …") is drawn by WebGL, as text, not in the DOM
        assert anim.evaluate("() => document.querySelectorAll('iframe, img[src=x], a[href^=\"javascript:\" i]').length") == 0
        assert anim.evaluate("() => window.__alerted") is None and dialogs == [], f"animation {k}"
        anim.close()
    assert page.errors == []
