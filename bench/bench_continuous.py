"""Benchmark of the continuous planner (paper §3.2, Table I): run by hand, prints a table.

    .venv/bin/python bench/bench_continuous.py [--repeat N] [--no-samples] [--no-penetration] [--big] [--stepwise]

For every bundled sample and a set of simple-fold stacks (4 × 4 … 32 × 32): steps, samples,
largest closure residual, release decisions and backtracks, then the *median* over ``--repeat``
runs (default 5; 3 for 32 × 32) of the planning time and of the penetration check (the batched
facet check :func:`planner.collision.motion_penetration`; with ``--stepwise`` also the
sample-by-sample reference :func:`~planner.collision.motion_penetration_stepwise`, 16 × 16 and
smaller), printed as **here / target / ratio** and beside the medians measured before the
fused solver kernel (``BEFORE``, same bench on the same machine) with the speed-up.

Targets (docs/design.md §3.2): the 4 × 4 tray ≤ 30 ms of planning; every 8 × 8 design ≤ 0.1 s
planning plus penetration check; a 32 × 32 design ≤ 5 s. The paper's continuous planner took
0.8–8.4 s per 8 × 8 design on its 2008 machine (Table I).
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
from measure import Row, peak_mib  # noqa: E402

PAPER_TABLE_I = "0.8–8.4 s per 8 × 8 design (paper, Table I)"

STACKS = [
    ("stack4", 4, [("x", 2, 180), ("y", 2, -180), ("x", 1, 90)]),
    ("stack8", 8, [("x", 4, 180), ("y", 4, 180), ("d", 0, 180), ("x", 2, 90)]),
    ("stack16", 16, [("x", 8, 180), ("y", 8, 180), ("x", 4, -180), ("y", 4, 180), ("x", 2, 90)]),
    ("stack32", 32, [("x", 16, 180), ("y", 16, -180), ("x", 8, 180), ("y", 8, 180), ("x", 4, 90)]),
]

#: Medians (seconds: planning, penetration check) of this bench on the planner as it was before
#: the fused solver kernel, the box-corner candidate order and the facet union-find (commit
#: 8e2afc9, run from an exported tree right before the run it is compared with), on the same
#: 2-core machine shared with other jobs (load average ≈ 1 then), 5 runs (3 for 32 × 32). The
#: table is the four-legged table of the current samples, planned by that old planner.
BEFORE = {
    "airplane": (0.035, 0.016), "bench": (0.011, 0.005), "boat": (0.240, 0.187), "cup": (1.488, 0.027),
    "elephant": (0.054, 0.038), "table": (0.103, 0.015), "tray": (0.073, 0.015), "tray8": (0.123, 0.017),
    "stack4": (0.015, 0.011), "stack8": (0.061, 0.052), "stack16": (0.363, 0.235), "stack32": (1.661, 0.609),
}


def target(name: str, sheet: str):
    """(seconds, what is timed) of a design's target, or None."""
    if name == "tray":
        return 0.030, "plan"
    if sheet == "8x8":
        return 0.1, "plan+check"
    if sheet == "32x32":
        return 5.0, "plan"
    return None


def run(name, design, penetration=True, stepwise=False, repeat=5, peak=False):
    """The bench's measurements of one design (a dict); ``peak``: also the peak traced memory of one
    more planning + check (tracemalloc; not part of the timed runs)."""
    plans, checks = [], []
    for _ in range(repeat):
        t = time.perf_counter()
        try:
            m = continuous_plan(design, check_penetration=False)
        except PlanningError as e:
            return {"name": name, "sheet": f"{design.sheet.nx}x{design.sheet.ny}", "error": str(e)[:90],
                    "plan": time.perf_counter() - t, "hinges": len(design.sheet.hinges)}
        plans.append(time.perf_counter() - t)
        if penetration:
            t = time.perf_counter()
            p = motion_penetration(m)
            checks.append(time.perf_counter() - t)
    pen = "-" if not penetration else ("none" if p is None else f"sample {p.sample}")
    ref_t = float("nan")
    if stepwise and hasattr(_collision, "motion_penetration_stepwise") and design.sheet.nx <= 16:
        t = time.perf_counter()
        q = _collision.motion_penetration_stepwise(m)
        ref_t = time.perf_counter() - t
        assert (q is None) == (p is None) and (q is None or q.sample == p.sample), (name, p, q)
    traced = None
    if peak:
        def once():
            mm = continuous_plan(design, check_penetration=False)
            if penetration:
                motion_penetration(mm)

        traced = peak_mib(once)
    return {
        "name": name,
        "sheet": f"{design.sheet.nx}x{design.sheet.ny}",
        "creases": len(design.creases),
        "steps": m.info["steps"],
        "samples": m.num_samples,
        "residual": m.closure.max(),
        "plan": statistics.median(plans),
        "pen_t": statistics.median(checks) if checks else float("nan"),
        "pen": pen,
        "ref_t": ref_t,
        "releases": len(m.info["releases"]),
        "backtracks": m.info["backtracks"],
        "hinges": len(design.sheet.hinges),
        "peak": traced,
    }


def rows_of(r) -> list[Row]:
    """:class:`~measure.Row` s of one :func:`run` result: the planning time (every design but the 8 × 8
    samples, whose target times planning + check), planning + check where that is the target, and
    for the stacks the penetration check alone. Stacks share the case ``stack`` (one size each)."""
    nx, ny = (int(x) for x in r["sheet"].split("x"))
    n = nx if nx == ny else None
    stack = r["name"].startswith("stack")
    case = "stack" if stack else r["name"]
    if "error" in r:
        return [Row("continuous plan", case, n, r["hinges"], float("nan"), None, None,
                    f"{r['name']} FAILED after {r['plan']:.2f} s: {r['error']}")]
    tg = target(r["name"], r["sheet"])
    note = f"{r['samples']} samples, {r['creases']} creases; check {r['pen_t']:.3f} s"
    out = []
    if tg is None or tg[1] == "plan" or stack:
        out.append(Row("continuous plan", case, n, r["hinges"], r["plan"], tg[0] if tg and tg[1] == "plan" else None,
                       r["peak"], note))
    if tg is not None and tg[1] == "plan+check" and r["pen_t"] == r["pen_t"]:
        out.append(Row("continuous plan + check", case, n, r["hinges"], r["plan"] + r["pen_t"], tg[0], r["peak"],
                       note + (f" ({r['name']})" if stack else "")))
    if stack and r["pen_t"] == r["pen_t"]:
        out.append(Row("penetration check (motion)", case, n, r["hinges"], r["pen_t"], None, None,
                       f"{r['samples']} samples, crossing {r['pen']}"))
    return out


def _ratio_cols(r):
    tg = target(r["name"], r["sheet"])
    before = BEFORE.get(r["name"])
    if tg is None:
        here, goal, ratio = r["plan"], "-", "-"
    else:
        here = r["plan"] + (r["pen_t"] if tg[1] == "plan+check" and r["pen_t"] == r["pen_t"] else 0.0)
        goal, ratio = f"{tg[0]:.3f}", f"{here / tg[0]:.2f}"
    if before is None:
        was = "-"
    else:
        b = before[0] + (before[1] if tg is not None and tg[1] == "plan+check" else 0.0)
        was = f"{b:.3f}"
    return f"{here:7.3f} {goal:>7} {ratio:>6} {was:>8} " + (f"{float(was) / here:6.1f}x" if was != "-" else "      -")


def bench_rows(argv, peak=False) -> list[Row]:
    """Runs the bench as ``argv`` asks, prints its table and returns its :class:`~measure.Row` s
    (:func:`rows_of`); ``peak``: each design's peak traced memory too (one more run each)."""
    rows = []
    pen, ref = "--no-penetration" not in argv, "--stepwise" in argv
    repeat = int(argv[argv.index("--repeat") + 1]) if "--repeat" in argv else 5
    if "--no-samples" not in argv:
        from planner.samples import load_sample, sample_names

        for n in sample_names():
            rows.append(run(n, load_sample(n), pen, ref, repeat, peak))
    for name, n, folds in STACKS:
        if n > 16 and "--big" not in argv and name != "stack32":
            continue
        rows.append(run(name, simple_fold_design(name, n, n, folds), pen, ref, repeat if n < 32 else min(repeat, 3), peak))
    print(f"medians of {repeat} runs (32 × 32: {min(repeat, 3)}); 'here' is what the target times "
          "(planning, plus the penetration check for 8 × 8 designs); 'before' the same before the fused kernel")
    head = (
        f"{'design':10} {'sheet':6} {'creases':>7} {'steps':>6} {'samples':>7} {'residual':>9} {'plan s':>7} "
        f"{'check s':>8} {'stepwise':>8} {'crossing':>9} {'rel':>4} {'bt':>3} | {'here':>7} {'target':>7} "
        f"{'ratio':>6} {'before':>8} {'speedup':>7}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        if "error" in r:
            print(f"{r['name']:10} {r['sheet']:6} FAILED after {r['plan']:.2f} s: {r['error']}")
            continue
        print(
            f"{r['name']:10} {r['sheet']:6} {r['creases']:7d} {r['steps']:6d} {r['samples']:7d} {r['residual']:9.1e} "
            f"{r['plan']:7.3f} {r['pen_t']:8.3f} {r['ref_t']:8.3f} {r['pen']:>9} {r['releases']:4d} {r['backtracks']:3d} | "
            + _ratio_cols(r)
        )
    eight = [r["plan"] + (r["pen_t"] if r["pen_t"] == r["pen_t"] else 0.0)
             for r in rows if r.get("sheet") == "8x8" and "error" not in r]
    if eight:
        med = statistics.median(eight)
        print(f"\nmedian planning + check per 8 × 8 design: {med:.3f} s / 0.100 s target / ratio {med / 0.1:.2f} "
              f"({PAPER_TABLE_I})")
    checks = [r["pen_t"] for r in rows if r.get("sheet") == "8x8" and "error" not in r and r["pen_t"] == r["pen_t"]]
    if checks:
        print(f"median penetration check per 8 × 8 design: {statistics.median(checks):.3f} s")
    big = [r for r in rows if r.get("sheet") == "32x32" and "error" not in r]
    for r in big:
        print(f"32 × 32 design {r['name']}: {r['plan']:.2f} s planning / 5 s target / ratio {r['plan'] / 5:.2f}, "
              f"{r['pen_t']:.2f} s penetration check")
    return [x for r in rows for x in rows_of(r)]


def main(argv):
    bench_rows(argv)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
