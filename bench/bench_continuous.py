"""Benchmark of the continuous planner (paper §3.2, Table I): run by hand, prints a table.

    /tmp/venv/bin/python bench/bench_continuous.py [--no-samples] [--no-penetration] [--big]

For every bundled sample and a set of simple-fold stacks (4 × 4 … 32 × 32): steps, samples,
largest closure residual, planning wall time, penetration-check time, and the release decisions
taken. The paper's continuous planner took 0.8–8.4 s per 8 × 8 design on its 2008 machine
(Table I); our targets are ≤ 0.1 s median per 8 × 8 sample and ≤ 5 s for a 32 × 32 design.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small dense systems: threads only add overhead

import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from planner.collision import motion_penetration  # noqa: E402
from planner.continuous import continuous_plan, simple_fold_design  # noqa: E402
from planner.errors import PlanningError  # noqa: E402

PAPER_TABLE_I = "0.8–8.4 s per 8 × 8 design (paper, Table I)"

STACKS = [
    ("stack4", 4, [("x", 2, 180), ("y", 2, -180), ("x", 1, 90)]),
    ("stack8", 8, [("x", 4, 180), ("y", 4, 180), ("d", 0, 180), ("x", 2, 90)]),
    ("stack16", 16, [("x", 8, 180), ("y", 8, 180), ("x", 4, -180), ("y", 4, 180), ("x", 2, 90)]),
    ("stack32", 32, [("x", 16, 180), ("y", 16, -180), ("x", 8, 180), ("y", 8, 180), ("x", 4, 90)]),
]


def run(name, design, penetration=True):
    t = time.perf_counter()
    try:
        m = continuous_plan(design, check_penetration=False)
    except PlanningError as e:
        return {"name": name, "sheet": f"{design.sheet.nx}x{design.sheet.ny}", "error": str(e)[:90],
                "plan": time.perf_counter() - t}
    plan = time.perf_counter() - t
    pen_t, pen = float("nan"), "-"
    if penetration:
        t = time.perf_counter()
        p = motion_penetration(m)
        pen_t = time.perf_counter() - t
        pen = "none" if p is None else f"sample {p.sample}"
    return {
        "name": name,
        "sheet": f"{design.sheet.nx}x{design.sheet.ny}",
        "creases": len(design.creases),
        "steps": m.info["steps"],
        "samples": m.num_samples,
        "residual": m.closure.max(),
        "plan": plan,
        "pen_t": pen_t,
        "pen": pen,
        "releases": len(m.info["releases"]),
        "backtracks": m.info["backtracks"],
    }


def main(argv):
    rows = []
    if "--no-samples" not in argv:
        from planner.samples import load_sample, sample_names

        for n in sample_names():
            rows.append(run(n, load_sample(n), "--no-penetration" not in argv))
    for name, n, folds in STACKS:
        if n > 16 and "--big" not in argv and name != "stack32":
            continue
        rows.append(run(name, simple_fold_design(name, n, n, folds), "--no-penetration" not in argv and n <= 16))
    head = f"{'design':10} {'sheet':6} {'creases':>7} {'steps':>6} {'samples':>7} {'residual':>9} {'plan s':>7} {'check s':>8} {'crossing':>9} {'rel':>4} {'bt':>3}"
    print(head)
    print("-" * len(head))
    for r in rows:
        if "error" in r:
            print(f"{r['name']:10} {r['sheet']:6} FAILED after {r['plan']:.2f} s: {r['error']}")
            continue
        print(
            f"{r['name']:10} {r['sheet']:6} {r['creases']:7d} {r['steps']:6d} {r['samples']:7d} {r['residual']:9.1e} "
            f"{r['plan']:7.3f} {r['pen_t']:8.3f} {r['pen']:>9} {r['releases']:4d} {r['backtracks']:3d}"
        )
    eight = [r["plan"] for r in rows if r.get("sheet") == "8x8" and "error" not in r]
    if eight:
        print(f"\nmedian planning time per 8 × 8 design: {statistics.median(eight):.3f} s "
              f"(target ≤ 0.1 s; {PAPER_TABLE_I})")
    big = [r for r in rows if r.get("sheet") == "32x32" and "error" not in r]
    for r in big:
        print(f"32 × 32 design {r['name']}: {r['plan']:.2f} s planning (target ≤ 5 s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
