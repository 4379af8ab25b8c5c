"""Benchmark of the continuous planner on the simple-fold family: run by hand, prints a table.

    .venv/bin/python bench/bench_families.py [--count N] [--sizes 4,8,16] [--no-validate] [--time-limit S]
    .venv/bin/python bench/bench_families.py --long      # the second family (below)

Every design of :func:`planner.families.simple_fold_sweep` (by default 72 seeded designs on
each of 4 × 4, 6 × 6, 8 × 8, 12 × 12, 16 × 16, 24 × 24 and 32 × 32: 504 designs) is planned with
:func:`planner.continuous.continuous_plan`, and the motion is checked by the project's own
validator (:func:`planner.user_motion.validate_motion`: closure recomputed, steps, ±180°, no
crossing tiles). Per size: designs, successes, success rate, the method that produced the
motions, median and largest planning time, largest number of backtracks; failures are listed
with their fold lists. The bar is 100 % (docs/design.md §3.2 (c)).

``--long`` runs the second family instead: longer stacks on square and oblong sheets — 20 seeded
designs on each of 4 × 6, 6 × 4, 5 × 7, 7 × 5, 8 × 12, 12 × 8, 4 × 4, 6 × 6, 8 × 8, 12 × 12 and
16 × 16 (``--sizes`` takes ``NxM`` too), each of 1 … 10 simple folds (``--max-folds``) drawn by
:func:`planner.families.random_simple_folds` with ``numpy.random.default_rng([nx, ny, seed, 7])``,
planned by the unfolding alone (no sampling fallback) within 60 s each (``--unfold-time-limit``).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import statistics
import sys
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from planner.continuous import continuous_plan  # noqa: E402
from planner.errors import PlanningError  # noqa: E402
from planner.families import SWEEP_SIZES, random_simple_folds, simple_fold_design, simple_fold_sweep  # noqa: E402

LONG_SIZES = "4x6,6x4,5x7,7x5,8x12,12x8,4x4,6x6,8x8,12x12,16x16"


def _long_family(sizes, count, start, max_folds):
    """The second family: ``(label, seed, design, folds)`` for each ``(nx, ny)`` and seed."""
    import numpy as np

    for nx, ny in sizes:
        for seed in range(start, start + count):
            folds = random_simple_folds(np.random.default_rng([nx, ny, seed, 7]), nx, ny, max_folds)
            if folds:
                yield f"{nx}x{ny}", seed, simple_fold_design(f"long-{nx}x{ny}-{seed}", nx, ny, folds), folds
from planner.user_motion import validate_motion  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=72, help="designs per size (default 72)")
    ap.add_argument("--sizes", default=",".join(map(str, SWEEP_SIZES)))
    ap.add_argument("--start", type=int, default=0, help="first seed")
    ap.add_argument("--no-validate", action="store_true", help="skip validate_motion")
    ap.add_argument("--time-limit", type=float, default=30.0, help="seconds of the sampling fallback")
    ap.add_argument("--long", action="store_true", help="the second family: longer stacks, oblong sheets, no fallback")
    ap.add_argument("--max-folds", type=int, default=10, help="with --long: most folds per design (default 10)")
    ap.add_argument("--unfold-time-limit", type=float, default=None, help="seconds of the unfolding search")
    ap.add_argument("--no-rigid-pass", action="store_true",
                    help="only the full unfolding search (as before its rigid-release pass), for comparison")
    args = ap.parse_args(argv)
    if args.long:
        if args.sizes == ",".join(map(str, SWEEP_SIZES)):
            args.sizes = LONG_SIZES
        if args.count == 72:
            args.count = 20
        if args.unfold_time_limit is None:
            args.unfold_time_limit = 60.0
    sizes = [tuple(int(v) for v in x.split("x")) if "x" in x else (int(x), int(x)) for x in args.sizes.split(",")]
    plan_kw = {"time_limit": args.time_limit}
    if args.unfold_time_limit is not None:
        plan_kw["unfold_time_limit"] = args.unfold_time_limit
    if args.long:
        plan_kw["fallback"] = False
    if args.no_rigid_pass:
        plan_kw["rigid_pass"] = False
    rows, failures = [], []
    print(f"{'sheet':>7} {'designs':>7} {'ok':>5} {'rate':>7} {'methods':>22} {'median s':>9} {'max s':>7} {'max bt':>6}", flush=True)
    t_all = time.perf_counter()
    for nx, ny in sizes:
        ok, times, bts, methods = 0, [], [], Counter()
        label = f"{nx}x{ny}"
        if args.long:
            cases = _long_family([(nx, ny)], args.count, args.start, args.max_folds)
        else:
            cases = simple_fold_sweep([nx], args.count, args.start)
        for _, seed, d, folds in cases:
            t = time.perf_counter()
            try:
                m = continuous_plan(d, **plan_kw)
                if not args.no_validate:
                    validate_motion(d, m.times, m.fold_angles, where=d.name)
                ok += 1
                bts.append(m.info.get("backtracks", 0))
                methods[m.info.get("method", "?")] += 1
            except PlanningError as e:
                failures.append((label, seed, folds, str(e)[:200]))
            times.append(time.perf_counter() - t)
        total = len(times)
        meth = ", ".join(f"{k} {v}" for k, v in sorted(methods.items()))
        rows.append((label, total, ok))
        print(
            f"{label:>7} {total:7d} {ok:5d} {100.0 * ok / max(total, 1):6.1f}% {meth:>22} "
            f"{statistics.median(times):9.2f} {max(times):7.2f} {max(bts, default=0):6d}",
            flush=True,
        )
    total = sum(r[1] for r in rows)
    ok = sum(r[2] for r in rows)
    print(f"{'all':>7} {total:7d} {ok:5d} {100.0 * ok / max(total, 1):6.1f}%   ({time.perf_counter() - t_all:.0f} s)")
    for label, seed, folds, msg in failures:
        print(f"FAILED {label} seed {seed}: {folds}\n    {msg}")
    return 0 if ok == total else 1


if __name__ == "__main__":
    raise SystemExit(main())
