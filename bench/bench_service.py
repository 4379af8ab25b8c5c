"""Load test of the web service (docs/design.md §5): run by hand, prints latency percentiles.

    .venv/bin/python bench/bench_service.py [--clients 8] [--seconds 10] [--plans airplane,boat,table]

Starts the app (``app.server.create_app`` under uvicorn, the real planner in worker processes,
no viewer) on a fresh data directory and a free port, queues the plans given (sample names; each
a separate plan), and while they run ``--clients`` threads poll ``GET /api/health`` and
``GET /api/plans/{id}`` as fast as they answer for ``--seconds`` (or until every plan is done).
Prints, per route, the number of requests, p50 / p95 / max latency and errors, and how long the
plans took. The target is p95 ≤ 100 ms for health while plans run.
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


def percentile(xs: list[float], q: float) -> float:
    if not xs:
        return float("nan")
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--clients", type=int, default=8, help="concurrent polling threads")
    ap.add_argument("--seconds", type=float, default=10.0, help="longest polling time")
    ap.add_argument("--plans", default="airplane,boat,table", help="comma-separated sample names, one plan each")
    ap.add_argument("--workers", type=int, default=2, help="planning worker processes")
    args = ap.parse_args(argv)

    data = tempfile.mkdtemp(prefix="selffold-bench-")
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen([sys.executable, "-c", SERVER, data, str(port), str(args.workers)], cwd=ROOT, env=env)
    try:
        wait_up(base, proc)
        t_plans = time.perf_counter()
        ids = [request(base + "/api/plans", {"designs": [name]})[1]["id"] for name in args.plans.split(",") if name]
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

        print(f"{args.clients} clients for {elapsed:.1f} s while {len(ids)} plan(s) ran ({args.plans}), "
              f"{args.workers} workers")
        print(f"{'route':<12s} {'requests':>8s} {'p50 ms':>8s} {'p95 ms':>8s} {'max ms':>8s} {'errors':>6s}")
        for route, xs in lat.items():
            print(f"{route:<12s} {len(xs):8d} {statistics.median(xs) if xs else float('nan'):8.1f} "
                  f"{percentile(xs, 0.95):8.1f} {max(xs, default=float('nan')):8.1f} {errors[route]:6d}")
        for pid in ids:
            status = request(f"{base}/api/plans/{pid}")[1]
            took = f"{done_at[pid]:.1f} s" if pid in done_at else "still running"
            print(f"plan {pid}: {status.get('status')} ({took})")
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
