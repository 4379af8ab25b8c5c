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
            assert errors == []
        finally:
            browser.close()


def plan_id_from(page) -> str:
    src = page.get_attribute("#viewer", "src")
    from urllib.parse import parse_qs, unquote, urlsplit

    ws = unquote(parse_qs(urlsplit(src).query)["websocket"][0])
    return parse_qs(urlsplit(ws).query)["plan"][0]
