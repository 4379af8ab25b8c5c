"""Threading benchmark, beside the paper's Table IV (threading 42–48 ms, 2008 machine).

Run by hand: ``python bench/bench_threading.py``. Targets: ≤ 2 ms to thread the groups of three
8 × 8 designs; ≤ 0.3 s for a 64 × 64 sheet with every hinge creased; time linear in the sheet
(16, 32, 64, 128). Times are the median of repeated runs of :func:`planner.threads.threading_plan`
(formula, 2-SAT, threads, actuators), one core; ``validate_threading`` is run once per case.

The three 8 × 8 designs are synthetic stand-ins with the shape of the paper's airplane, boat and
table inputs: flat folds in several phases, a few ±90° folds (dropped by the thread model) and
hinges shared between designs with opposite signs (bidirectional), grouped by signature
(paper §4, Theorem 1) exactly as the multi-design planner groups them.
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from planner.design import Crease, Design  # noqa: E402
from planner.sheet import Sheet  # noqa: E402
from planner.threads import threading_formula, threading_plan, validate_threading  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from measure import Row, peak_mib  # noqa: E402


def _design(name, creases):
    """(design, phase of each crease): ``creases`` are (from, to, angle, phase)."""
    d = Design.from_creases(name, 8, 8, [Crease(a, b, ang) for a, b, ang, _ in creases])
    phase = np.full(d.sheet.num_edges, -1)
    from planner.design import unit_hinges

    for a, b, _, p in creases:
        phase[unit_hinges(d.sheet, a, b, name)] = p
    return d, phase


def three_designs():
    """Three 8 × 8 designs in 2–3 phases each, overlapping with opposite signs."""
    pleats = _design("pleats", [
        ((0, 2), (8, 2), 180, 0), ((0, 4), (8, 4), -180, 0), ((0, 6), (8, 6), 180, 1),
        ((4, 0), (4, 2), 90, 2),
    ])
    fan = _design("fan", [
        ((0, 0), (8, 8), 180, 0), ((0, 8), (8, 0), -180, 1), ((2, 0), (2, 8), 180, 1),
        ((6, 0), (6, 8), -180, 2), ((0, 4), (4, 4), 180, 2),  # shares (0,4)-(4,4) with pleats, opposite sign
    ])
    box = _design("box", [
        ((0, 2), (8, 2), -180, 0), ((0, 6), (8, 6), -180, 0),  # bidirectional with pleats
        ((2, 0), (2, 2), 90, 1), ((6, 2), (6, 6), 90, 1), ((4, 4), (8, 4), 180, 1),
        ((4, 0), (6, 2), -180, 2), ((1, 3), (3, 5), 180, 2),
    ])
    return [pleats, fan, box]


def conflicting_designs():
    """Like :func:`three_designs`, but the box also folds (1,1)-(3,3) as a mountain: at (2,2) two
    bidirectional hinges then meet in one tile and no threading exists."""
    pleats, fan, box = three_designs()
    extra = _design("box2", [((0, 2), (8, 2), -180, 0), ((1, 1), (3, 3), -180, 2)])
    return [pleats, fan, extra]


def signature_groups(designs_phases):
    """Groups = angled edges with equal (design, phase) signatures (paper §4, Theorem 1)."""
    signature: dict = {}
    for k, (d, phase) in enumerate(designs_phases):
        for e in d.creases.tolist():
            signature.setdefault((e, float(d.fold_angles[e])), []).append((k, int(phase[e])))
    groups: dict = {}
    for (e, a), sig in signature.items():
        groups.setdefault(tuple(sorted(sig)), []).append((e, a))
    return [groups[s] for s in sorted(groups)]


def every_hinge(n, mixed=False, seed=0):
    sheet = Sheet(n, n)
    if mixed:
        signs = np.random.default_rng(seed).choice([-180.0, 180.0], size=len(sheet.hinges))
        return sheet, [[(int(e), float(a)) for e, a in zip(sheet.hinges, signs)]]
    return sheet, [[(int(e), 180.0) for e in sheet.hinges]]


def timed(sheet, groups, repeats):
    threading_plan(sheet, groups)  # warm: per-sheet hole topology is cached
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        th = threading_plan(sheet, groups)
        times.append(time.perf_counter() - t)
    return th, statistics.median(times), min(times)


def row(label, sheet, groups, repeats, rows=None, case=None, target=None, peak=False):
    """Times one case and prints its line; with ``rows``, appends its :class:`~measure.Row` (``case``
    the family without the size, ``target`` in seconds, ``peak`` one more traced run)."""
    th, med, best = timed(sheet, groups, repeats)
    formula = threading_formula(sheet, groups)
    problems = validate_threading(sheet, groups, th)
    folds = len(formula.folds_edge)
    print(f"{label:<28s} {len(groups):>6d} {folds:>7d} {len(formula.clauses):>8d} {th.num_threads:>7d} "
          f"{len(th.dropped):>7d} {1e3 * med:>9.2f} {1e3 * best:>8.2f} {1e6 * med / max(folds, 1):>8.2f} "
          f"{'ok' if not problems else problems[0]:>6s}")
    if rows is not None:
        rows.append(Row("threading", case or label.strip(), sheet.nx if sheet.nx == sheet.ny else None, len(sheet.hinges),
                        med, target, peak_mib(lambda: threading_plan(sheet, groups)) if peak else None,
                        f"{len(groups)} groups, {folds} folds, {th.num_threads} threads, min {1e3 * best:.2f} ms, "
                        + ("valid" if not problems else problems[0])))
    return med, best


def bench_rows(sheet_sizes=(16, 32, 64, 128), repeats=200, peak=False) -> list[Row]:
    """Prints the table and returns its :class:`~measure.Row` s: ``sheet_sizes`` of the every-hinge sheets
    (the summary needs 64), ``repeats`` for the 8 × 8 cases (the larger ones: 21, 7 at 128 × 128)."""
    rows: list[Row] = []
    print("paper Table IV: threading 42–48 ms (three 8 × 8 designs, their 2008 machine)")
    print(f"{'case':<28s} {'groups':>6s} {'folds':>7s} {'clauses':>8s} {'threads':>7s} {'dropped':>7s} "
          f"{'median ms':>9s} {'min ms':>8s} {'µs/fold':>8s} {'valid':>6s}")
    sheet = Sheet(8, 8)
    designs = three_designs()
    t3, _ = row("3 designs 8×8 (groups)", sheet, signature_groups(designs), repeats, rows, "3 designs (groups)", 0.002, peak)
    try:
        row("3 designs, conflicting", sheet, signature_groups(conflicting_designs()), 1)
    except Exception as err:  # the expected outcome: report how fast the conflict is found
        groups = signature_groups(conflicting_designs())
        times = []
        for _ in range(repeats):
            t = time.perf_counter()
            try:
                threading_plan(sheet, groups)
            except type(err):
                pass
            times.append(time.perf_counter() - t)
        print(f"{'3 designs, conflicting':<28s} {len(groups):>6d} {'':>7s} {'':>8s} {'none':>7s} {'':>7s} "
              f"{1e3 * statistics.median(times):>9.2f} {1e3 * min(times):>8.2f} {'':>8s} {'unsat':>6s}")
        print(f"    {str(err)[:160]}…")
        rows.append(Row("threading, conflict found", "3 designs, conflicting", 8, len(sheet.hinges),
                        statistics.median(times), None, None, "unsat, as expected"))
    for d, phase in designs:
        row(f"  {d.name} alone (phases)", sheet, signature_groups([(d, phase)]), repeats, rows, f"{d.name} alone", None, peak)
    row("8×8 Fig. 22 all valley", *every_hinge(8), repeats, rows, "all valley", None, peak)
    sizes = {}
    big = max(3, repeats // 10 + 1)
    for n in sheet_sizes:
        sizes[n] = row(f"{n}×{n} all valley", *every_hinge(n), big if n < 128 else max(3, big // 3), rows, "all valley",
                       0.3 if n == 64 else None, peak)
    for n in sheet_sizes:
        row(f"{n}×{n} random M/V, 1 group", *every_hinge(n, mixed=True), big if n < 128 else max(3, big // 3), rows,
            "random M/V, 1 group", None, peak)
    print()
    print(f"three 8×8 designs: {1e3 * t3:.2f} ms median (target ≤ 2 ms)" + (
          f"; 64×64 every hinge: {1e3 * sizes[64][0]:.1f} ms median (target ≤ 300 ms)" if 64 in sizes else ""))
    print("growth of the min time per doubling of the side (×4 hinges; linear = 4.0): "
          + ", ".join(f"{a}→{b}: ×{sizes[b][1] / sizes[a][1]:.2f}" for a, b in zip((16, 32, 64), (32, 64, 128))
                      if a in sizes and b in sizes))
    return rows


def main():
    bench_rows()


if __name__ == "__main__":
    main()
