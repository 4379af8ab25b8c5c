"""Benchmark of the continuous planner (paper §3.2, Table I): run by hand, prints a table.

    /tmp/venv/bin/python bench/bench_continuous.py [--no-samples] [--no-penetration] [--big] [--stepwise]

For every bundled sample and a set of simple-fold stacks (4 × 4 … 32 × 32): steps, samples,
largest closure residual, planning wall time, penetration-check time (the batched facet check
:func:`planner.collision.motion_penetration`; with ``--stepwise`` also the sample-by-sample
reference :func:`~planner.collision.motion_penetration_stepwise`, 16 × 16 and smaller), and
the release decisions taken. The paper's continuous planner took 0.8–8.4 s per 8 × 8 design on its 2008 machine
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

import planner.collision as _collision  # noqa: E402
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


def run(name, design, penetration=True, stepwise=False):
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
    ref_t = float("nan")
    if stepwise and hasattr(_collision, "motion_penetration_stepwise") and design.sheet.nx <= 16:
        t = time.perf_counter()
        q = _collision.motion_penetration_stepwise(m)
        ref_t = time.perf_counter() - t
        assert (q is None) == (p is None) and (q is None or q.sample == p.sample), (name, p, q)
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
        "ref_t": ref_t,
        "releases": len(m.info["releases"]),
        "backtracks": m.info["backtracks"],
    }


def main(argv):
    rows = []
    pen, ref = "--no-penetration" not in argv, "--stepwise" in argv
    if "--no-samples" not in argv:
        from planner.samples import load_sample, sample_names

        for n in sample_names():
            rows.append(run(n, load_sample(n), pen, ref))
    for name, n, folds in STACKS:
        if n > 16 and "--big" not in argv and name != "stack32":
            continue
        rows.append(run(name, simple_fold_design(name, n, n, folds), pen, ref))
    head = f"{'design':10} {'sheet':6} {'creases':>7} {'steps':>6} {'samples':>7} {'residual':>9} {'plan s':>7} {'check s':>8} {'stepwise':>8} {'crossing':>9} {'rel':>4} {'bt':>3}"
    print(head)
    print("-" * len(head))
    for r in rows:
        if "error" in r:
            print(f"{r['name']:10} {r['sheet']:6} FAILED after {r['plan']:.2f} s: {r['error']}")
            continue
        print(
            f"{r['name']:10} {r['sheet']:6} {r['creases']:7d} {r['steps']:6d} {r['samples']:7d} {r['residual']:9.1e} "
            f"{r['plan']:7.3f} {r['pen_t']:8.3f} {r['ref_t']:8.3f} {r['pen']:>9} {r['releases']:4d} {r['backtracks']:3d}"
        )
    eight = [r["plan"] for r in rows if r.get("sheet") == "8x8" and "error" not in r]
    if eight:
        print(f"\nmedian planning time per 8 × 8 design: {statistics.median(eight):.3f} s "
              f"(target ≤ 0.1 s; {PAPER_TABLE_I})")
    checks = [r["pen_t"] for r in rows if r.get("sheet") == "8x8" and "error" not in r and r["pen_t"] == r["pen_t"]]
    if checks:
        print(f"median penetration check per 8 × 8 design: {statistics.median(checks):.3f} s")
    big = [r for r in rows if r.get("sheet") == "32x32" and "error" not in r]
    for r in big:
        print(f"32 × 32 design {r['name']}: {r['plan']:.2f} s planning (target ≤ 5 s), {r['pen_t']:.2f} s penetration check")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
