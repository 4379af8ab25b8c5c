"""Measuring helpers shared by the benchmarks (run by hand; imported as ``measure`` from bench/)."""

from __future__ import annotations

import statistics
import time
import tracemalloc


def median_time(fn, runs: int = 5) -> float:
    """Median wall time of ``fn()`` over ``runs`` calls (seconds)."""
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def peak_mib(fn) -> float:
    """Peak memory allocated by Python objects while ``fn()`` runs (MiB, tracemalloc)."""
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()
