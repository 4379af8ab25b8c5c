"""Benchmark of the continuous planner on the simple-fold family: run by hand, prints a table.

    .venv/bin/python bench/bench_families.py [--count N] [--sizes 4,8,16] [--no-validate] [--time-limit S]

Every design of :func:`planner.families.simple_fold_sweep` (by default 72 seeded designs on
each of 4 × 4, 6 × 6, 8 × 8, 12 × 12, 16 × 16, 24 × 24 and 32 × 32: 504 designs) is planned with
:func:`planner.continuous.continuous_plan`, and the motion is checked by the project's own
validator (:func:`planner.user_motion.validate_motion`: closure recomputed, steps, ±180°, no
crossing tiles). Per size: designs, successes, success rate, the method that produced the
motions, median and largest planning time, largest number of backtracks; failures are listed
with their fold lists. The bar is 100 % (docs/design.md §3.2 (c)).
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
from planner.families import SWEEP_SIZES, simple_fold_sweep  # noqa: E402
from planner.user_motion import validate_motion  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=72, help="designs per size (default 72)")
    ap.add_argument("--sizes", default=",".join(map(str, SWEEP_SIZES)))
    ap.add_argument("--start", type=int, default=0, help="first seed")
    ap.add_argument("--no-validate", action="store_true", help="skip validate_motion")
    ap.add_argument("--time-limit", type=float, default=30.0)
    args = ap.parse_args(argv)
    sizes = [int(x) for x in args.sizes.split(",")]
    rows, failures = [], []
    print(f"{'sheet':>7} {'designs':>7} {'ok':>5} {'rate':>7} {'methods':>22} {'median s':>9} {'max s':>7} {'max bt':>6}", flush=True)
    t_all = time.perf_counter()
    for n in sizes:
        ok, times, bts, methods = 0, [], [], Counter()
        for _, seed, d, folds in simple_fold_sweep([n], args.count, args.start):
            t = time.perf_counter()
            try:
                m = continuous_plan(d, time_limit=args.time_limit)
                if not args.no_validate:
                    validate_motion(d, m.times, m.fold_angles, where=d.name)
                ok += 1
                bts.append(m.info.get("backtracks", 0))
                methods[m.info.get("method", "?")] += 1
            except PlanningError as e:
                failures.append((n, seed, folds, str(e)[:200]))
            times.append(time.perf_counter() - t)
        total = len(times)
        meth = ", ".join(f"{k} {v}" for k, v in sorted(methods.items()))
        rows.append((n, total, ok))
        print(
            f"{n:>3}x{n:<3} {total:7d} {ok:5d} {100.0 * ok / max(total, 1):6.1f}% {meth:>22} "
            f"{statistics.median(times):9.2f} {max(times):7.2f} {max(bts, default=0):6d}",
            flush=True,
        )
    total = sum(r[1] for r in rows)
    ok = sum(r[2] for r in rows)
    print(f"{'all':>7} {total:7d} {ok:5d} {100.0 * ok / max(total, 1):6.1f}%   ({time.perf_counter() - t_all:.0f} s)")
    for n, seed, folds, msg in failures:
        print(f"FAILED {n}x{n} seed {seed}: {folds}\n    {msg}")
    return 0 if ok == total else 1


if __name__ == "__main__":
    raise SystemExit(main())
