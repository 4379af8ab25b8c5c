"""Execution simulation: time per bundled sample and on random simple-fold stacks (run by hand).

    python bench/bench_execution.py [--designs N] [--sizes 4,8,16,32] [--seed S]

Prints, per bundled sample, the simulation time of its discrete plan (held model, penetration
checked per phase), frames, hinges × frames, and whether it reached; then, for random simple-fold
designs of :func:`planner.families.random_simple_fold_design`, the share whose plan executes as
discretised, after refinement, and the simulation time per size. Target: ≤ 0.2 s per 8 × 8
design; growth roughly linear in hinges × frames.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from planner.continuous import continuous_plan
from planner.discrete import phase_plan
from planner.errors import PlanningError
from planner.execution import commands_of, simulate_execution
from planner.families import random_simple_fold_design
from planner.formats import load_design
from planner.refinement import executable_phase_plan
from planner.samples import sample_names

sys.path.insert(0, str(Path(__file__).resolve().parent))
from measure import Row, peak_mib, sheet_hinges  # noqa: E402


def _time(fn, repeat=3):
    best, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best.append(time.perf_counter() - t)
    return statistics.median(best), out


def samples_table(peak=False) -> list[Row]:
    rows = []
    print(f"{'sample':<10s} {'sheet':>7s} {'phases':>6s} {'hinges':>6s} {'frames':>6s} {'time s':>7s} {'µs/(hinge·frame)':>17s} {'target':>7s} {'ratio':>6s}  reached")
    for name in sample_names():
        d = load_design(name)
        pp = phase_plan(continuous_plan(d))
        cmds = commands_of(pp)
        t, ex = _time(lambda: simulate_execution(d, cmds))
        hinges = len(np.unique(np.concatenate([c.edges for c in cmds])))
        frames = len(ex.fold_angles)
        target = 0.2 if d.sheet.nx >= 8 else 0.1
        print(f"{name:<10s} {d.sheet.nx:>3d}×{d.sheet.ny:<3d} {len(cmds):>6d} {hinges:>6d} {frames:>6d} {t:>7.3f} "
              f"{1e6 * t / max(hinges * frames, 1):>17.2f} {target:>7.2f} {t / target:>6.2f}  {ex.reached}")
        rows.append(Row("execution simulation", name, d.sheet.nx if d.sheet.nx == d.sheet.ny else None, len(d.sheet.hinges),
                        t, target, peak_mib(lambda: simulate_execution(d, cmds)) if peak else None,
                        f"{len(cmds)} phases, {hinges} hinges × {frames} frames, reached {ex.reached}"))
    return rows


def family_table(n_designs: int, sizes, seed: int, peak=False) -> list[Row]:
    rows = []
    rng = np.random.default_rng(seed)
    print(f"\nrandom simple-fold designs, {n_designs} per size (seed {seed})")
    print(f"{'size':>5s} {'planned':>7s} {'as is':>6s} {'refined':>7s} {'median sim s':>12s} {'max sim s':>9s}")
    for n in sizes:
        planned = as_is = refined = 0
        times, traced = [], None
        for k in range(n_designs):
            d, _ = random_simple_fold_design(rng, n, name=f"r{n}-{k}")
            try:
                m = continuous_plan(d)
            except PlanningError:
                continue
            planned += 1
            pp = phase_plan(m)
            t = time.perf_counter()
            ex = simulate_execution(d, commands_of(pp))
            times.append(time.perf_counter() - t)
            if peak and traced is None:
                traced = peak_mib(lambda: simulate_execution(d, commands_of(pp)))
            as_is += ex.reached
            if not ex.reached:
                refined += executable_phase_plan(pp, m).executable
            else:
                refined += 1
        med = statistics.median(times) if times else float("nan")
        mx = max(times) if times else float("nan")
        print(f"{n:>5d} {planned:>7d} {as_is:>6d} {refined:>7d} {med:>12.3f} {mx:>9.3f}")
        rows.append(Row("execution simulation", "random simple folds", n, sheet_hinges(n), med, None, traced,
                        f"median of {len(times)}: {planned}/{n_designs} planned, {as_is} execute as is, {refined} refined; max {mx:.3f} s"))
    return rows


def bench_rows(argv=None, peak=False) -> list[Row]:
    """Runs the bench as ``argv`` asks (None: the command line), prints its tables and returns their
    :class:`~measure.Row` s; ``peak``: the peak traced memory of one more simulation per row."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--designs", type=int, default=20)
    ap.add_argument("--sizes", default="4,8,16,32")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args(argv)
    rows = samples_table(peak)
    return rows + family_table(a.designs, [int(s) for s in a.sizes.split(",")], a.seed, peak)


def main():
    bench_rows()


if __name__ == "__main__":
    main()
