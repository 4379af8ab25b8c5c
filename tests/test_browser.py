"""End to end in headless Chromium: the page, the API, the planner and the 3-D viewer together.

Open the page, upload a design file (and a broken one), run a plan, see the metrics, download
plan.json, and check the embedded viewer rendered the folded sheet (a screenshot that is not
blank). Needs Debian's /usr/bin/chromium (never ``playwright install``); skipped without it.
"""

import io
import json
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


@pytest.fixture
def live_app(tmp_path):
    import uvicorn

    from app.server import create_app
    from app.viewer import Viewer

    pytest.importorskip("planner.pipeline")
    viewer = Viewer(port=0)
    app = create_app(tmp_path / "data", viewer, workers=1)
    port = _free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    t = threading.Thread(target=server.run, daemon=True)
    t.start()
    t0 = time.time()
    while not server.started:
        assert time.time() - t0 < 30 and t.is_alive(), "server did not start"
        time.sleep(0.05)
    yield f"http://127.0.0.1:{port}", viewer
    server.should_exit = True
    t.join(timeout=15)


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
            assert page.locator("#plot svg polyline").count() == 20  # one line per crease (Fig. 8)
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
