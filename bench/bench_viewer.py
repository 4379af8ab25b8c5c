"""Viewer frame rate on 16 × 16 and larger sheets (the target is ≥ 30 updates/s on 16 × 16).

Starts the viser viewer, connects headless Chromium (Debian's /usr/bin/chromium) so the updates
really go over the websocket to a browser, then measures for each sheet size:

* ``frame ms``: one animation frame on the server — interpolate the motion, fold the sheet
  (``folded_state``), rebuild tile/crease/actuator arrays and send them (median of 200 frames);
* ``play fps``: frames the play loop actually delivered per second over 4 s of playback;
* ``browser fps``: frames per second the browser itself rendered meanwhile (requestAnimationFrame
  in the viewer page), i.e. whether the client keeps up; ``idle fps`` the same with nothing
  changing — on a headless machine both are bound by software WebGL (SwiftShader), not by the
  server, so compare them with each other, not with a desktop browser.

Then the downloadable animation (``animation_html``): build time, frames and HTML size.

Run by hand:  /tmp/venv/bin/python bench/bench_viewer.py   (``--animation``: only the animation table)
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from app.viewer import ViewPlan, Viewer, animation_html  # noqa: E402
from helpers import tray4  # noqa: E402
from planner.motion import Motion  # noqa: E402

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run", "--enable-unsafe-swiftshader"]


def motion(design, T=400):
    t = np.linspace(0, 1, T)
    return Motion(design, t, t[:, None] * design.fold_angles[None, :], np.zeros(T))


def main():
    from playwright.sync_api import sync_playwright

    cases = [("16x16 tray ×4", tray4().refined(4)), ("32x32 tray ×8", tray4().refined(8))]
    rows = []
    v = Viewer(port=0).start()
    try:
        with sync_playwright() as p:
            b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            for label, d in cases:
                pid = label.split()[0]
                v.add_plan(pid, ViewPlan.from_motions([motion(d)]))
                page = b.new_page(viewport={"width": 900, "height": 600})
                page.goto(f"http://127.0.0.1:{v.port}/?websocket=ws://127.0.0.1:{v.port}/%3Fplan%3D{pid}")
                t0 = time.time()
                while not v.clients and time.time() - t0 < 30:
                    time.sleep(0.1)
                (cv,) = v.clients.values()
                time.sleep(3)
                times = []
                for k in range(200):
                    s = time.perf_counter()
                    cv.set_time(k / 199)
                    times.append(time.perf_counter() - s)
                page.evaluate("""() => { window.__frames = 0; const f = () => { window.__frames++;
                                  requestAnimationFrame(f); }; requestAnimationFrame(f); }""")
                time.sleep(3.0)
                idle_fps = page.evaluate("() => window.__frames") / 3.0
                page.evaluate("() => { window.__frames = 0; }")
                cv.set_time(0.0)
                cv.speed = 8.0 / 4.0  # whole motion in 4 s
                f0 = cv.frames
                cv.playing = True
                s = time.perf_counter()
                time.sleep(4.0)
                cv.playing = False
                dt = time.perf_counter() - s
                play_fps = (cv.frames - f0) / dt
                browser_fps = page.evaluate("() => window.__frames") / dt
                F = d.sheet.num_faces
                rows.append((label, F, len(d.creases), statistics.median(times) * 1e3, play_fps, browser_fps, idle_fps))
                page.close()
                time.sleep(0.5)
            b.close()
    finally:
        v.stop()
    print(f"{'sheet':<16}{'tiles':>7}{'creases':>9}{'frame ms':>10}{'play fps':>10}{'browser fps':>13}{'idle fps':>10}")
    for r in rows:
        print(f"{r[0]:<16}{r[1]:>7}{r[2]:>9}{r[3]:>10.2f}{r[4]:>10.1f}{r[5]:>13.1f}{r[6]:>10.1f}")
    animations(cases)


def animations(cases):
    """The downloadable animation (GET /api/plans/{id}/animation/{design}): build time and size."""
    print()
    print(f"{'animation':<16}{'samples':>8}{'frames':>8}{'build s':>9}{'HTML MB':>9}")
    for label, d in cases:
        for T in (50, 400):
            view = ViewPlan.from_motions([motion(d, T)])
            s = time.perf_counter()
            html, frames = animation_html(view, 0)
            dt = time.perf_counter() - s
            print(f"{label:<16}{T:>8}{frames:>8}{dt:>9.2f}{len(html) / 2**20:>9.2f}")


if __name__ == "__main__":
    if "--animation" in sys.argv:
        animations([("8x8 tray ×2", tray4().refined(2)), ("16x16 tray ×4", tray4().refined(4)),
                    ("32x32 tray ×8", tray4().refined(8))])
    else:
        main()
