"""Scale benchmark: every stage up to 256 × 256, its median time, peak memory and target.

Run by hand: ``python bench/bench_scale.py [--quick] [--maze PATH] [--continuous-sizes 64,256]``.
One table, one row per (stage, case): median wall time over a few runs, the target, ``here / target`` (≤ 1 meets it),
and the peak traced memory of one run (tracemalloc: numpy buffers included, the interpreter's
own baseline not). The machine is shared, so medians and ratios matter, not single numbers.

Targets: as stated for the stage (docs/design.md, the README's Measured table); where a target
is only stated at a smaller size, it is scaled linearly in hinges to the size measured and the
row says "lin." (e.g. the folded state's 10 ms at 108 × 108 is 56 ms at 256 × 256).

Cases: ``pleat`` — horizontal ±180° pleats every 4 rows crossed by a 90° fold whose sign flips
at every layer (every tile moves, deep flat stacks); ``full`` — every hinge creased (one facet
per tile: 131,072 at 256 × 256); ``maze-8x8`` — Rabbit Ear's maze-folding file (Demaine,
Demaine, Ku), read from ``tests/data/external/rabbit-ear/maze-8x8.fold`` or ``--maze`` when
present (108 × 108 grid, 1,437 faces).
"""

from __future__ import annotations

import argparse
import functools
import os
import statistics
import sys
import time
import tracemalloc
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))
print = functools.partial(print, flush=True)  # noqa: A001

import numpy as np  # noqa: E402

from bench_folded_state import fully_creased, pleated  # noqa: E402
from planner.design import Crease, Design  # noqa: E402
from planner.motion import Motion  # noqa: E402

from measure import Row, sheet_hinges  # noqa: E402

MAZE = ROOT / "tests" / "data" / "external" / "rabbit-ear" / "maze-8x8.fold"
HINGES_108 = 34_776


hinges = sheet_hinges


def measure(fn, repeats: int = 3):
    """(median seconds, peak MiB of one traced run, last result)."""
    out = fn()  # warm-up (caches per sheet are built once in real use too)
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
    tracemalloc.start()
    try:
        fn()
        peak = tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()
    return statistics.median(ts), peak, out


ROWS: list[Row] = []


def row(stage: str, case: str, seconds: float, target: float | None, peak: float, note: str = "", *, n: int | None = None):
    """Prints one line and keeps its :class:`~measure.Row` in :data:`ROWS` (case without " n×n")."""
    ratio = f"{seconds / target:6.2f}" if target else "     —"
    tgt = f"{target * 1e3:10.1f}" if target else "         —"
    print(f"{stage:<30s} {case:<22s} {seconds * 1e3:10.1f} {tgt} {ratio} {peak:9.1f}  {note}")
    family = case.replace(f" {n}×{n}", "").replace(f"{n}×{n}", "").strip() if n else case
    ROWS.append(Row(stage, family or "one fold", n, hinges(n) if n else None, seconds, target, peak, note))


def header():
    print(f"{'stage':<30s} {'case':<22s} {'here ms':>10s} {'target ms':>10s} {'ratio':>6s} {'peak MiB':>9s}  note")


def staged_motion(n: int, rng, T: int = 120) -> Motion:
    """Parallel full-length ±90/±180° line folds on their own time windows (every sample closes)."""
    cs = [c for c in range(1, n) if rng.random() < 0.3] or [n // 2]
    lines = [Crease((0, c), (n, c), float(rng.choice([-180, -90, 90, 180]))) for c in cs]
    d = Design.from_creases(f"pleats{n}", n, n, lines)
    t = np.linspace(0, 1, T)
    a = np.zeros((T, d.sheet.num_edges))
    for ln in lines:
        part = Design.from_creases("x", n, n, [ln]).fold_angles
        t0 = rng.uniform(0, 0.7)
        a += np.outer(np.clip((t - t0) / rng.uniform(0.05, 0.3), 0, 1), part)
    return Motion(d, t, a, np.zeros(T))


def bench_maze(path: Path, repeats: int):
    from planner.collision import folded_state_penetration
    from planner.folded_state import folded_state, folded_state_reference, validate_closure
    from planner.formats.fold import import_fold, write_fold

    text = path.read_text()
    s, p, imp = measure(lambda: import_fold(text, path.name), repeats)
    d = imp.design
    m = d.sheet.nx if d.sheet.nx == d.sheet.ny else None
    row("import FOLD", f"maze-8x8 {d.sheet.nx}×{d.sheet.ny}", s, None, p, f"{len(text) / 1e6:.2f} MB file", n=m)
    s, p, _ = measure(lambda: folded_state(d), max(repeats, 7))
    ref, _, _ = measure(lambda: folded_state_reference(d), max(repeats, 7))
    row("folded state", "maze-8x8", s, 0.010, p, f"first implementation {ref * 1e3:.1f} ms in this run (×{ref / s:.1f}); Rabbit Ear: 9–17 ms on the file's 1,437 faces", n=m)
    s, p, _ = measure(lambda: folded_state(import_fold(text, path.name).design), repeats)
    row("import + fold", "maze-8x8", s, 0.060, p, n=m)

    def validate():
        st = validate_closure(import_fold(text, path.name).design)
        return folded_state_penetration(st)

    s, p, _ = measure(validate, repeats)
    row("validate (closure+penetration)", "maze-8x8", s, 0.5, p, "was 5.1 s", n=m)
    st = folded_state(d)
    s, p, out = measure(lambda: write_fold(d, st), repeats)
    full = write_fold(d, st, full_grid=True)
    row("write FOLD (own pattern)", "maze-8x8", s, None, p, f"{len(out) / 1e6:.3f} MB (full grid {len(full) / 1e6:.2f} MB; Rabbit Ear 0.20 MB)", n=m)
    def cli_fold():
        dd = import_fold(text, path.name).design
        return write_fold(dd, validate_closure(dd))

    s, p, _ = measure(cli_fold, repeats)
    row("selffold fold (in process)", "maze-8x8", s, 0.4, p, "read + fold + write", n=m)


def bench_sheet(kind: str, n: int, repeats: int):
    from planner.collision import folded_state_penetration
    from planner.folded_state import folded_state
    from planner.formats.fold import import_fold, write_fold

    d = pleated(n) if kind == "pleat" else fully_creased(n)
    case = f"{kind} {n}×{n}"
    lin = 0.010 * hinges(n) / HINGES_108
    s, p, st = measure(lambda: folded_state(d), repeats)
    row("folded state", case, s, lin, p, "lin. from 10 ms at 108×108", n=n)
    s, p, text = measure(lambda: write_fold(d, st), max(1, repeats // 2))
    row("write FOLD (own pattern)", case, s, None, p, f"{len(text) / 1e6:.2f} MB", n=n)
    s, p, imp = measure(lambda: import_fold(text, "x.fold"), max(1, repeats // 2))
    assert np.array_equal(imp.design.fold_angles, d.fold_angles)
    row("import FOLD", case, s, 0.060 * hinges(n) / HINGES_108, p, "lin. from 60 ms (import + fold) at 108×108", n=n)
    s, p, pairs = measure(lambda: folded_state_penetration(st, limit=10_000), max(1, repeats // 2))
    found = f"≥ {len(pairs)}" if len(pairs) >= 10_000 else f"{len(pairs)}"
    row("penetration, one state", case, s, 0.5 * hinges(n) / HINGES_108, p, f"{found} crossing pairs (validate's limit 10,000); lin. from 0.5 s", n=n)


def bench_motion_penetration(kind: str, n: int):
    from planner.collision import motion_penetration

    d = pleated(n) if kind == "pleat" else fully_creased(n)
    t = np.linspace(0, 1, 3)
    m = Motion(d, t, t[:, None] * d.fold_angles[None], np.zeros(3))
    s, p, r = measure(lambda: motion_penetration(m), 1)
    was = {"pleat": "was 78 s", "full": "was 35 GiB"}[kind]
    row("motion penetration, 3 samples", f"{kind} {n}×{n}", s, 10.0, p, f"{'crossing at sample ' + str(r.sample) if r else 'none'}; {was}; target 10 s chosen", n=n)


def bench_motion_files(repeats: int):
    from planner.continuous import continuous_plan
    from planner.formats.fold import write_motion_fold
    from planner.samples import load_sample

    m = continuous_plan(load_sample("tray"))
    for s_ in (32, 64):
        M = m.refined(s_)
        n = M.design.sheet.nx
        sec, p, text = measure(lambda: write_motion_fold(M), 1)
        row("write motion FOLD", f"tray {n}×{n}, {M.num_samples} samples", sec, None, p,
            f"{len(text) / 1e6:.2f} MB (≤ 30 MB for the whole 128×128 plan; was 287 MB)", n=n)


def bench_discrete(repeats: int):
    from planner.discrete import phase_plan
    from planner.groups import group_plan
    from planner.orientation import orientation_search

    base = None
    for n in (8, 256):
        rng = np.random.default_rng(n)
        ms = [staged_motion(n, rng) for _ in range(3)]
        s, p, plans = measure(lambda: [phase_plan(m) for m in ms], repeats if n < 256 else 1)
        base = base or s
        row("discrete plan ×3", f"staged {n}×{n}", s, None if n == 8 else base * 70 / 64 * hinges(n) / hinges(8), p,
            "lin. from 8×8 (×70/64 slack)" if n > 8 else "", n=n)
        s, p, _ = measure(lambda: group_plan(plans), repeats if n < 256 else 1)
        row("groups ×3", f"staged {n}×{n}", s, 0.001 * hinges(n) / hinges(8), p, "lin. from 1 ms at 8×8", n=n)
        s, p, _ = measure(lambda: orientation_search(plans, "actuators"), 1)
        row("orientation search k=3", f"staged {n}×{n}", s, 0.010 * hinges(n) / hinges(8), p, "lin. from 10 ms at 8×8", n=n)


def bench_threading():
    from planner.threads import threading_plan

    n = 256
    d = fully_creased(n)
    flat = np.flatnonzero(np.abs(d.fold_angles) == 180.0)
    groups = [[(int(e), float(d.fold_angles[e])) for e in flat]]
    s, p, th = measure(lambda: threading_plan(d.sheet, groups), 1)
    row("threading, one group", f"full {n}×{n} ±180° hinges", s, 0.070 * hinges(n) / hinges(64), p,
        f"{th.num_threads} threads; lin. from 70 ms at 64×64", n=n)


def bench_thread_search():
    import bench_discrete as bd
    from planner.discrete import phase_plan
    from planner.groups import scaled_phase_plans
    from planner.orientation import thread_orientation_search as _thread_orientation_search
    from planner.threads import NoThreadingError

    motions = bd.sample_motions(None)
    if not motions or len(motions) < 6:
        return
    plans = [phase_plan(m) for m in motions[:6]]
    sheet, _, scaled = scaled_phase_plans(plans)

    def run():
        try:
            return _thread_orientation_search(sheet, scaled)
        except NoThreadingError:
            return None

    s, p, r = measure(run, 1)
    row("thread orientation search k=6", "+".join(m.design.name for m in motions[:6])[:22], s, 2.0, p,
        "no combination threads" if r is None else f"{r['combinations']} combinations, {r['unthreadable']} unthreadable",
        n=sheet.nx if sheet.nx == sheet.ny else None)


def bench_continuous(sizes=(64, 256)):
    from planner.continuous import continuous_plan, simple_fold_design

    for n in sizes:
        d = simple_fold_design(f"fold{n}", n, n, [("x", n // 2, 180)])
        try:
            s, p, m = measure(lambda: continuous_plan(d, time_limit=60.0), 1)
            row("continuous plan (one fold)", f"{n}×{n}", s, None, p, f"{m.num_samples} samples (planner owned elsewhere: measured only)", n=n)
        except Exception as e:  # report and go on
            print(f"  continuous plan {n}×{n}: {type(e).__name__}: {str(e)[:80]}")


def bench_rows(argv=None) -> list[Row]:
    """Runs the bench as ``argv`` asks (None: the command line), prints its table and returns
    :data:`ROWS` (one :class:`~measure.Row` per line printed)."""
    ROWS.clear()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the slowest rows (motion penetration, continuous)")
    ap.add_argument("--maze", type=Path, default=MAZE, help="Rabbit Ear's maze-8x8.fold (skipped when absent)")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--continuous-sizes", default="64,256", help="sheet sides of the one-fold continuous plans (256: minutes, GiBs)")
    args = ap.parse_args(argv)
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} (shared: read medians and ratios)")
    header()
    if args.maze.exists():
        bench_maze(args.maze, args.repeat)
    else:
        print(f"  (maze-8x8 not found at {args.maze}: rows skipped)")
    for kind in ("pleat", "full"):
        for n in (128, 256):
            bench_sheet(kind, n, args.repeat)
    bench_motion_files(args.repeat)
    bench_discrete(args.repeat)
    bench_threading()
    bench_thread_search()
    if not args.quick:
        for kind in ("pleat", "full"):
            bench_motion_penetration(kind, 256)
        bench_continuous(tuple(int(x) for x in args.continuous_sizes.split(",") if x))
    met = sum(1 for r in ROWS if r.target and r.seconds <= r.target)
    with_target = sum(1 for r in ROWS if r.target)
    print(f"\n{met} of {with_target} rows with a target meet it")
    return list(ROWS)


def main(argv=None):
    bench_rows(argv)


if __name__ == "__main__":
    main()
