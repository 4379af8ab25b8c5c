"""Measuring helpers shared by the benchmarks (run by hand; imported as ``measure`` from bench/)."""

from __future__ import annotations

import math
import statistics
import time
import tracemalloc
from typing import NamedTuple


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


def sheet_hinges(n: int) -> int:
    """Hinges of an n × n sheet (interior unit edges and tile diagonals): 176 at 8 × 8, 34,776 at 108 × 108."""
    return n * (n + 1) * 2 + n * n - 4 * n


class Row(NamedTuple):
    """One measured row, as every bench's ``bench_rows`` returns them (bench/run_all.py tabulates them;
    each bench's own printer shows more columns). ``case`` names the design family without its size,
    so rows of one (stage, case) at several sizes give a growth exponent; ``n`` is the side of an
    n × n sheet (None when the case is not one square sheet); ``seconds`` is NaN when the stage failed
    (``note`` says why); ``target`` in seconds or None; ``peak_mib`` from tracemalloc or None."""

    stage: str
    case: str
    n: int | None
    hinges: int | None
    seconds: float
    target: float | None = None
    peak_mib: float | None = None
    note: str = ""

    @property
    def ratio(self) -> float | None:
        """here / target (≤ 1 meets it), or None without a target or a time."""
        if not self.target or not math.isfinite(self.seconds):
            return None
        return self.seconds / self.target
