"""Output benchmark: size and write time of every file a plan writes (run by hand).

    python bench/bench_outputs.py [--sizes 32 64 128] [--no-sample] [--cache DIR]

Plans of the 4 × 4 tray refined to 32 × 32, 64 × 64 and 128 × 128
(``load_sample("tray").refined(n // 4)``) and the 8 × 8 sample plan (airplane + boat + table),
each built once with the pipeline (``planner.pipeline.plan([...], margins=False)``); then every
builder of ``Plan.file_builders()`` is timed once, and the table lists each file's size and write
time and their totals (``selffold plan -o DIR`` writes exactly these bytes).

Target: at 128 × 128 the files total at most 30 MB (:data:`TARGET_MB`) and write within
:data:`TARGET_S` seconds, so a whole 128 × 128 plan stays within 15 s once planning is fast.

The tray's plans are planned on its 4 × 4 grid and refined (docs/design.md §1, "Coarsening"), so
building even the 128 × 128 plan takes seconds. ``--cache DIR`` pickles each built plan into DIR and reuses it
on the next run, so the writers can be re-timed without planning again.

``bench_rows()`` gives the same as ``measure.Row`` rows (stage ``outputs``) for bench/run_all.py.

Measured once per file (2 shared, loaded cores), before → after the compact drawings and
fabrication writers:

* 128 × 128: crease-tray.svg, groups.svg, actuators.svg 6.7 MB each (1.1–1.3 s each) → 11 kB,
  11 kB, 96 kB (0.03 s); fabrication.dxf 13.6 MB in 21.7 s → 12.1 MB in 0.6 s; fabrication.svg
  10.5 MB in 4.6 s → 2.5 MB in 0.4–0.7 s; all files 49.1 MB in 31.7 s → 19.7 MB in 1.9–2.1 s.
* 64 × 64: all files 13.4 MB in 8.0 s → 5.8 MB in 0.6–2.1 s (fabrication.dxf 3.7 MB in 4.9 s →
  3.2 MB in 0.2–0.7 s).
* 8 × 8 samples: 7.1 MB → 6.8 MB (the FOLD animations dominate); drawings 0.20 → 0.08 MB,
  fabrication.svg 225 → 65 kB.
"""

from __future__ import annotations

import argparse
import pickle
import sys
import time
from pathlib import Path

#: Targets of the 128 × 128 tray plan: all files (MB) and their write time (s).
TARGET_MB = 30.0
TARGET_S = 5.0


def tray_plan(n: int):
    """The pipeline's plan of the tray refined to ``n × n`` (n a multiple of 4)."""
    from planner.pipeline import plan
    from planner.samples import load_sample

    # planned on the tray's own 4 × 4 grid and refined (docs/design.md §1, "Coarsening"): seconds
    return plan([load_sample("tray").refined(n // 4)], margins=False), ""


def sample_plan():
    """The 8 × 8 sample plan: airplane + boat + table."""
    from planner.pipeline import plan
    from planner.samples import load_sample

    return plan([load_sample(n) for n in ("airplane", "boat", "table")], margins=False), ""


def cached(name: str, build, cache: Path | None):
    path = cache / f"{name}.pkl" if cache else None
    if path and path.exists():
        with path.open("rb") as f:
            return pickle.load(f), "cached plan"
    t = time.perf_counter()
    p, note = build()
    note = f"planned in {time.perf_counter() - t:.0f} s" + (f"; {note}" if note else "")
    if path:
        cache.mkdir(parents=True, exist_ok=True)
        with path.open("wb") as f:
            pickle.dump(p, f)
    return p, note


def time_files(p) -> list[tuple[str, int, float]]:
    """(file name, bytes, seconds) of every output file, each written once."""
    out = []
    for name, write in p.file_builders().items():
        t = time.perf_counter()
        data = write()
        out.append((name, len(data), time.perf_counter() - t))
    return out


def bench_rows(sizes=(32, 64), sample: bool = True, cache: Path | None = None) -> list:
    """One ``measure.Row`` per plan (stage ``outputs``): the total write time of its files, the
    total size in ``note``; the 128 × 128 row carries the :data:`TARGET_S` target."""
    from measure import Row

    cases = ([("samples-8x8", sample_plan)] if sample else []) + [(f"tray-{n}x{n}", lambda n=n: tray_plan(n)) for n in sizes]
    rows = []
    for name, build in cases:
        p, note = cached(name, build, cache)
        files = time_files(p)
        mb, secs = sum(r[1] for r in files) / 1e6, sum(r[2] for r in files)
        n = p.sheet.nx if p.sheet.nx == p.sheet.ny else None
        rows.append(Row("outputs", name.split("-")[0], n, len(p.sheet.hinges), secs,
                        TARGET_S if n == 128 else None, None, f"{mb:.1f} MB of files; {note}"))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[32, 64, 128], help="tray sheet sides (multiples of 4)")
    ap.add_argument("--no-sample", action="store_true", help="leave out the 8 × 8 sample plan")
    ap.add_argument("--cache", type=Path, default=None, help="pickle built plans here and reuse them")
    args = ap.parse_args(argv)
    sys.setrecursionlimit(100_000)  # pickling a large plan
    cases = [] if args.no_sample else [("samples-8x8", sample_plan)]
    cases += [(f"tray-{n}x{n}", lambda n=n: tray_plan(n)) for n in args.sizes]
    ok = True
    for name, build in cases:
        p, note = cached(name, build, args.cache)
        rows = time_files(p)
        print(f"\n{name} ({note})")
        print(f"{'file':<30}{'MB':>10}{'write s':>10}")
        for fname, size, secs in rows:
            print(f"{fname:<30}{size / 1e6:>10.3f}{secs:>10.2f}")
        mb, secs = sum(r[1] for r in rows) / 1e6, sum(r[2] for r in rows)
        line = f"{'total':<30}{mb:>10.3f}{secs:>10.2f}"
        if name == "tray-128x128":
            met = mb <= TARGET_MB and secs <= TARGET_S
            ok &= met
            line += f"   target ≤ {TARGET_MB:g} MB, ≤ {TARGET_S:g} s: {'met' if met else 'NOT met'}"
        print(line)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
