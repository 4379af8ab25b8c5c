"""Folded-state benchmark: median time to fold n × n designs, one core.

Run by hand: ``python bench/bench_folded_state.py``. Target: a 108 × 108 design (~35k hinges)
folds in ≤ 20 ms (median). Designs are a pleat every 4 rows plus a 90° fold, so every tile moves.
"""

from __future__ import annotations

import os
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from planner.design import Crease, Design  # noqa: E402
from planner.folded_state import folded_state  # noqa: E402


def pleated(n: int) -> Design:
    # Horizontal pleats at ±180°, crossed by a vertical 90° fold whose sign flips at every layer.
    creases, rows, x = [], list(range(2, n - 1, 4)), n // 2 + 1
    for k, j in enumerate(rows):
        creases.append(Crease((0, j), (n, j), 180.0 if k % 2 == 0 else -180.0))
    for k, (a, b) in enumerate(zip([0] + rows, rows + [n])):
        creases.append(Crease((x, a), (x, b), 90.0 if k % 2 == 0 else -90.0))
    return Design.from_creases(f"pleat{n}", n, n, creases)


def main(sizes=(16, 64, 108, 128), repeats=15):
    print(f"{'sheet':>9s} {'hinges':>7s} {'creased':>8s} {'median ms':>10s} {'min ms':>8s} {'closure':>9s}")
    for n in sizes:
        d = pleated(n)
        state = folded_state(d)  # warm: topology and BFS tree are cached per sheet
        times = []
        for _ in range(repeats):
            t = time.perf_counter()
            state = folded_state(d)
            times.append(time.perf_counter() - t)
        print(f"{n:>4d} × {n:<3d} {len(d.sheet.hinges):>7d} {len(d.creases):>8d} "
              f"{1e3 * statistics.median(times):>10.2f} {1e3 * min(times):>8.2f} {state.max_closure:>9.1e}")


if __name__ == "__main__":
    main()
