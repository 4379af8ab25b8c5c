"""Folded-state benchmark: median time to fold n × n designs, one core.

Run by hand: ``python bench/bench_folded_state.py``. Target: a 108 × 108 design (~35k hinges)
folds in ≤ 10 ms (median), other sizes scaled linearly in hinges; ``ratio`` is here / target
(≤ 1 meets it); ``+corners`` the time with every tile's 3-D corners formed too (they are
formed on first use) and ``ref ×`` how many times faster that is than the first implementation
(:func:`~planner.folded_state.folded_state_reference`, measured in the same run, so the
factor does not depend on the machine's load). ``pleat`` designs are a pleat every 4 rows plus a 90° fold, so every
tile moves; ``full`` designs crease every hinge (one facet per tile: 131,072 at 256 × 256, where
facet-pair keys pass 2³¹). Each row also shows peak traced memory (tracemalloc).
"""

from __future__ import annotations

import os
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from planner.design import Crease, Design  # noqa: E402
from planner.folded_state import folded_state, folded_state_reference  # noqa: E402
from planner.kinematics import _facet_walk, facet_walk  # noqa: E402
from planner.sheet import sheet_for  # noqa: E402

from measure import Row, peak_mib  # noqa: E402


def pleated(n: int) -> Design:
    # Horizontal pleats at ±180°, crossed by a vertical 90° fold whose sign flips at every layer.
    creases, rows, x = [], list(range(2, n - 1, 4)), n // 2 + 1
    for k, j in enumerate(rows):
        creases.append(Crease((0, j), (n, j), 180.0 if k % 2 == 0 else -180.0))
    for k, (a, b) in enumerate(zip([0] + rows, rows + [n])):
        creases.append(Crease((x, a), (x, b), 90.0 if k % 2 == 0 else -90.0))
    return Design.from_creases(f"pleat{n}", n, n, creases)


def fully_creased(n: int, seed: int = 0) -> Design:
    """Every hinge creased, closing exactly: horizontal hinge (i, j)–(i+1, j) at α_j(−1)^i, all
    vertical and diagonal hinges at ±180° (tests/test_folded_state.py checks it against a slow
    reference). n facets = n tiles, so facet-pair keys pass 2³¹ from 216 × 216."""
    rng = np.random.default_rng(seed)
    alpha = rng.uniform(15.0, 165.0, n + 1) * rng.choice([-1.0, 1.0], n + 1)
    s = sheet_for(n, n)
    c = s.vertices_coords[s.edges_vertices]
    (i0, j0), (i1, j1) = c[:, 0].T, c[:, 1].T
    a = np.where(j0 == j1, alpha[j0] * np.where(i0 % 2 == 0, 1.0, -1.0), np.where((7 * i0 + 3 * j0 + i1) % 2 == 1, 180.0, -180.0))
    a[~s.edges_is_hinge] = 0.0
    return Design(f"full{n}", s, a)


def _cold(d: Design):
    """A first fold of ``d``: the facet walk is built (topology stays cached per sheet)."""
    _facet_walk.cache_clear()
    return folded_state(d)


ROWS = [("pleat", pleated, n) for n in (16, 64, 108, 128, 256)] + [("full", fully_creased, n) for n in (108, 128, 256)]


def bench_rows(rows=ROWS, repeats=15) -> list[Row]:
    """Median warm time (walk cached per crease pattern), one cold fold (walk built), the peak
    traced memory (tracemalloc) of a warm and a cold fold, the target and the reference: prints
    the table and returns one :class:`~measure.Row` per design."""
    out = []
    print(f"{'design':>6s} {'sheet':>9s} {'hinges':>7s} {'creased':>8s} {'facets':>7s} {'median ms':>10s} {'target':>7s} "
          f"{'ratio':>6s} {'+corners':>9s} {'ref ×':>6s} {'cold ms':>8s} {'peak MiB':>9s} {'cold MiB':>9s} {'closure':>9s}")
    for kind, build, n in rows:
        d = build(n)
        folded_state(d)  # the sheet's topology (stars, corners) is built once per sheet
        t = time.perf_counter()
        state = _cold(d)
        cold = time.perf_counter() - t
        reps = repeats if n <= 128 else max(3, repeats // 3)
        times, corners, ref = [], [], []
        for _ in range(reps):
            t = time.perf_counter()
            state = folded_state(d)
            times.append(time.perf_counter() - t)
            state.faces_coords  # the per-tile corners (formed on first use)
            corners.append(time.perf_counter() - t)
        for _ in range(max(3, reps // 3)):
            t = time.perf_counter()
            folded_state_reference(d)
            ref.append(time.perf_counter() - t)
        peak, cold_peak = peak_mib(lambda: folded_state(d).faces_coords), peak_mib(lambda: _cold(d).faces_coords)
        facets = facet_walk(d.sheet, d.fold_angles != 0, d.root_tile).num
        med = statistics.median(times)
        target = 0.010 * len(d.sheet.hinges) / 34_776
        print(f"{kind:>6s} {n:>4d} × {n:<3d} {len(d.sheet.hinges):>7d} {len(d.creases):>8d} {facets:>7d} "
              f"{1e3 * med:>10.2f} {1e3 * target:>7.1f} {med / target:>6.2f} {1e3 * statistics.median(corners):>9.2f} "
              f"{statistics.median(ref) / statistics.median(corners):>6.1f} {1e3 * cold:>8.1f} "
              f"{peak:>9.1f} {cold_peak:>9.1f} {state.max_closure:>9.1e}")
        out.append(Row("folded state", kind, n, len(d.sheet.hinges), med, target, peak,
                       f"{facets} facets; +corners {1e3 * statistics.median(corners):.1f} ms; cold {1e3 * cold:.1f} ms; "
                       f"first implementation ×{statistics.median(ref) / statistics.median(corners):.1f}"))
    return out


def main(rows=ROWS, repeats=15):
    bench_rows(rows, repeats)


if __name__ == "__main__":
    main()
