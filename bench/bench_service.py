"""Load test of the web service (docs/design.md §5): run by hand, prints latency percentiles.

    .venv/bin/python bench/bench_service.py [--clients 8] [--seconds 900] [--plans SPEC,SPEC,…]

Starts the app (``app.server.create_app`` under uvicorn, the real planner in worker processes,
no viewer) on a fresh data directory and a free port, queues the plans given, all at once, and
while they run ``--clients`` threads poll ``GET /api/health`` and ``GET /api/plans/{id}`` as fast
as they answer for ``--seconds`` (or until every plan is done). Prints, per route, the number of
requests, p50 / p95 / max latency and errors, each plan's status and time, and the time until all
were done. The target is p95 ≤ 100 ms for health while plans run.

A plan SPEC is one or more designs joined by ``+``, each a sample name, optionally refined:
``tray8:2`` is the tray8 sample with every hinge split in two (16 × 16; uploaded as a design
first). The default, :data:`MIX`, is 30 plans of mixed samples and sizes: single designs of every
sample at 4 × 4 and 8 × 8 (twice), six samples refined to 16 × 16, and eight plans of 2–3 designs.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGET_P95_MS = 100.0

#: 30 plans of mixed samples and sizes (see the module docstring).
MIX = ",".join(
    ["airplane", "boat", "table", "tray", "cup", "bench", "elephant", "tray8"] * 2
    + ["tray:2", "tray8:2", "bench:2", "table:2", "airplane:2", "cup:2"]
    + ["airplane+boat", "table+tray8", "bench+table", "tray+tray8", "cup+elephant", "airplane+bench+table",
       "boat+cup", "tray:2+table"]
)

SERVER = """
import sys, uvicorn
from app.server import create_app
uvicorn.run(create_app(sys.argv[1], workers=int(sys.argv[3])), host="127.0.0.1", port=int(sys.argv[2]),
            log_level="warning")
"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def request(url: str, body: dict | None = None, timeout: float = 30.0):
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(url, data=data, headers={"Content-Type": "application/json"} if data else {})
    with urllib.request.urlopen(req, timeout=timeout) as r:
        return r.status, json.loads(r.read() or b"null")


def wait_up(base: str, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    t0 = time.time()
    while time.time() - t0 < timeout:
        if proc.poll() is not None:
            raise SystemExit(f"server exited with {proc.returncode}")
        try:
            request(base + "/api/health", timeout=2)
            return
        except (urllib.error.URLError, ConnectionError, OSError):
            time.sleep(0.2)
    raise SystemExit("server did not start")


def upload_json(base: str, filename: str, data: bytes) -> dict:
    """POST /api/designs with one file (multipart, by hand: urllib has no encoder)."""
    boundary = "selffold-bench-boundary"
    body = (f"--{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"{filename}\"\r\n"
            "Content-Type: application/json\r\n\r\n").encode() + data + f"\r\n--{boundary}--\r\n".encode()
    req = urllib.request.Request(base + "/api/designs", data=body,
                                 headers={"Content-Type": f"multipart/form-data; boundary={boundary}"})
    with urllib.request.urlopen(req, timeout=120) as r:
        return json.loads(r.read())


def design_refs(base: str, spec: str, uploaded: dict) -> list[str]:
    """The designs of one plan SPEC as the API takes them: sample names, or the ids of refined
    samples (uploaded once each)."""
    refs = []
    for part in spec.split("+"):
        name, _, times = part.partition(":")
        if not times or int(times) == 1:
            refs.append(name)
            continue
        if part not in uploaded:
            from planner.formats.design_json import write_design_json
            from planner.samples import load_sample

            d = load_sample(name).refined(int(times))
            uploaded[part] = upload_json(base, f"{name}-x{times}.json", write_design_json(d).encode())["id"]
        refs.append(uploaded[part])
    return refs


def percentile(xs: list[float], q: float) -> float:
    if not xs:
        return float("nan")
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--clients", type=int, default=8, help="concurrent polling threads")
    ap.add_argument("--seconds", type=float, default=900.0, help="longest polling time")
    ap.add_argument("--plans", default=MIX, help="comma-separated plan specs (sample[:refine][+sample…]), one plan "
                                                 "each; default: 30 plans of mixed samples and sizes")
    ap.add_argument("--workers", type=int, default=2, help="planning worker processes")
    args = ap.parse_args(argv)

    data = tempfile.mkdtemp(prefix="selffold-bench-")
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen([sys.executable, "-c", SERVER, data, str(port), str(args.workers)], cwd=ROOT, env=env)
    try:
        wait_up(base, proc)
        specs = [p for p in args.plans.split(",") if p]
        uploaded: dict[str, str] = {}
        bodies = [{"designs": design_refs(base, spec, uploaded)} for spec in specs]  # uploads before the clock
        t_plans = time.perf_counter()
        ids = [request(base + "/api/plans", body)[1]["id"] for body in bodies]
        spec_of = dict(zip(ids, specs))
        lat: dict[str, list[float]] = {"health": [], "plan status": []}
        errors = {k: 0 for k in lat}
        done_at: dict[str, float] = {}
        stop = threading.Event()
        lock = threading.Lock()

        def poll(k: int):
            n = 0
            while not stop.is_set():
                route, url = (("health", base + "/api/health") if n % 2 == 0 else
                              ("plan status", f"{base}/api/plans/{ids[(n // 2 + k) % len(ids)]}"))
                n += 1
                t = time.perf_counter()
                try:
                    status, body = request(url, timeout=10)
                    ok = status == 200
                except (urllib.error.URLError, OSError):
                    ok, body = False, None
                dt = (time.perf_counter() - t) * 1e3
                with lock:
                    lat[route].append(dt)
                    errors[route] += not ok
                    if route == "plan status" and isinstance(body, dict) and body.get("status") in ("done", "failed"):
                        done_at.setdefault(body["id"], time.perf_counter() - t_plans)

        threads = [threading.Thread(target=poll, args=(k,), daemon=True) for k in range(args.clients)]
        for th in threads:
            th.start()
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < args.seconds and len(done_at) < len(ids):
            time.sleep(0.1)
        stop.set()
        for th in threads:
            th.join()
        elapsed = time.perf_counter() - t0

        print(f"{args.clients} clients for {elapsed:.1f} s while {len(ids)} plan(s) ran, {args.workers} workers")
        print(f"{'route':<12s} {'requests':>8s} {'p50 ms':>8s} {'p95 ms':>8s} {'max ms':>8s} {'errors':>6s}")
        for route, xs in lat.items():
            print(f"{route:<12s} {len(xs):8d} {statistics.median(xs) if xs else float('nan'):8.1f} "
                  f"{percentile(xs, 0.95):8.1f} {max(xs, default=float('nan')):8.1f} {errors[route]:6d}")
        counts: dict[str, int] = {}
        for pid in ids:
            status = request(f"{base}/api/plans/{pid}")[1]
            counts[status.get("status")] = counts.get(status.get("status"), 0) + 1
            took = f"{done_at[pid]:.1f} s" if pid in done_at else "still running"
            err = f" — {status.get('error')}" if status.get("error") else ""
            sheet = (status.get("metrics") or {}).get("sheet") or ""
            print(f"plan {pid} {spec_of[pid]:<22s} {status.get('status')} ({took}){' ' + str(sheet) if sheet else ''}{err}")
        if len(done_at) == len(ids):
            print(f"all {len(ids)} plans finished {max(done_at.values()):.1f} s after they were queued: "
                  + ", ".join(f"{n} {k}" for k, n in sorted(counts.items())))
        else:
            print(f"{len(done_at)} of {len(ids)} plans finished within {args.seconds:g} s")
        p95 = percentile(lat["health"], 0.95)
        print(f"health p95 {p95:.1f} ms (target ≤ {TARGET_P95_MS:g} ms; here / target {p95 / TARGET_P95_MS:.2f})")
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
        shutil.rmtree(data, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
