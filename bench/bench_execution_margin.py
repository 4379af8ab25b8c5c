"""Refinement and execution margins per bundled sample (run by hand; docs/design.md §3.9).

    python bench/bench_execution_margin.py [--margin-budget S] [SAMPLE ...]

Prints, per sample: whether the discrete plan executes as discretised, after refinement, the
refinements made, the refinement time, the execution margins (largest actuator shortfall in
[0, 3°] that still folds) under held and compliant holding, and the margin time. Targets:
refinement ≤ 2 s and margin ≤ 2 s per 8 × 8 design; compliant margin ≥ 1°.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from planner.continuous import continuous_plan
from planner.discrete import phase_plan
from planner.execution import commands_of, simulate_execution
from planner.formats import load_design
from planner.margin import execution_margin
from planner.refinement import MARGIN_BUDGET, executable_phase_plan
from planner.samples import sample_names

sys.path.insert(0, str(Path(__file__).resolve().parent))
from measure import Row  # noqa: E402


def bench_rows(argv=None) -> list[Row]:
    """Runs the bench as ``argv`` asks (None: the command line), prints its table and returns a
    refinement and a margin :class:`~measure.Row` per sample (targets on 8 × 8 sheets)."""
    rows = []
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("samples", nargs="*")
    ap.add_argument("--margin-budget", type=float, default=MARGIN_BUDGET)
    args = ap.parse_args(argv)
    names = args.samples or list(sample_names())
    print(f"{'sample':<10s} {'sheet':>7s} {'as is':>6s} {'refined':>7s} {'ref. s':>7s} {'held °':>7s} "
          f"{'compl. °':>8s} {'margin s':>8s}  refinements")
    for name in names:
        d = load_design(name)
        m = continuous_plan(d)
        pp = phase_plan(m)
        as_is = simulate_execution(d, commands_of(pp)).reached
        t = time.perf_counter()
        r = executable_phase_plan(pp, m, margin_budget=args.margin_budget)
        t_ref = time.perf_counter() - t
        t = time.perf_counter()
        mg = execution_margin(d, commands_of(r.phase_plan), exact={"held": r.execution})
        t_m = time.perf_counter() - t
        sheet = f"{d.sheet.nx}×{d.sheet.ny}"
        print(f"{name:<10s} {sheet:>7s} {str(as_is):>6s} {str(r.executable):>7s} {t_ref:7.2f} {mg['held']:7.2f} "
              f"{mg['compliant']:8.2f} {t_m:8.2f}  {'; '.join(r.changes) or '-'}", flush=True)
        n = d.sheet.nx if d.sheet.nx == d.sheet.ny else None
        target = 2.0 if min(d.sheet.nx, d.sheet.ny) >= 8 else None
        rows.append(Row("refinement", name, n, len(d.sheet.hinges), t_ref, target, None,
                        f"as is {as_is}, executable {r.executable}, {len(r.changes)} refinement(s)"))
        rows.append(Row("execution margin", name, n, len(d.sheet.hinges), t_m, target, None,
                        f"held {mg['held']:.2f}°, compliant {mg['compliant']:.2f}° (target ≥ 1°)"))
    return rows


def main(argv=None):
    bench_rows(argv)


if __name__ == "__main__":
    main()
