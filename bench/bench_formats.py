"""Format benchmark: write and read times of design JSON, FOLD and SVG (run by hand).

    python bench/bench_formats.py

Random designs (a third of the hinges creased at actuator angles) on 16 × 16, 64 × 64,
128 × 128 and 256 × 256 sheets, plus the external files of tests/data/external. Prints a table
of median wall times (3 runs), file sizes and peak traced memory (tracemalloc) of one write and
one read; every read is checked to give back the design exactly. FOLD is written both ways:
``fold`` the design's own crease pattern (the default above 16 × 16), ``fold-full`` every hinge.

Targets (``here / target``, ≤ 1 meets it): a read within 60 ms and a write within 340 ms per
34,776 hinges (the maze-8x8's 108 × 108 grid: import + fold ≤ 60 ms, ``selffold fold`` ≤ 0.4 s),
scaled linearly in hinges.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from planner.design import Design
from planner.folded_state import folded_state
from planner.formats import read_design_json, read_fold, read_svg, write_design_json, write_fold, write_svg
from planner.formats.mesh import glb_bytes, stl_bytes
from planner.sheet import sheet_for

from measure import Row, median_time, peak_mib

EXTERNAL = Path(__file__).resolve().parent.parent / "tests" / "data" / "external"


def random_design(n: int, seed: int = 0) -> Design:
    rng = np.random.default_rng(seed)
    s = sheet_for(n, n)
    a = np.zeros(s.num_edges)
    h = rng.choice(s.hinges, len(s.hinges) // 3, replace=False)
    a[h] = rng.choice([-180.0, -90.0, 90.0, 180.0], len(h))
    return Design(f"random{n}", s, a)


def bench_rows(sizes=(16, 64, 128, 256), external: bool = True) -> list[Row]:
    """Prints the table and returns its rows: a write and a read row per size and format, a write
    row per mesh format, a read row per external file."""
    rows = []
    print(f"{'case':<34}{'format':<10}{'size':>10}{'write ms':>10}{'target':>8}{'ratio':>7}{'read ms':>10}{'target':>8}{'ratio':>7}{'peak MiB':>9}")
    for n in sizes:
        d = random_design(n)
        per = len(d.sheet.hinges) / 34_776
        tw_target, tr_target = 0.340 * per, 0.060 * per
        for name, write, read in (
            ("json", write_design_json, read_design_json),
            ("fold", lambda x: write_fold(x, full_grid=False), read_fold),
            ("fold-full", lambda x: write_fold(x, full_grid=True), read_fold),
            ("svg", write_svg, read_svg),
        ):
            text = write(d)
            back = read(text, f"bench.{name}")
            assert back.sheet == d.sheet and np.array_equal(back.fold_angles, d.fold_angles)
            tw = median_time(lambda: write(d), 3)
            tr = median_time(lambda: read(text, f"bench.{name}"), 3)
            peak_w, peak_r = peak_mib(lambda: write(d)), peak_mib(lambda: read(text, f"bench.{name}"))
            peak = max(peak_w, peak_r)
            print(f"{f'random {n}×{n} ({len(d.creases)} creases)':<34}{name:<10}{len(text) / 1024:>8.0f}kB{tw * 1e3:>10.1f}"
                  f"{tw_target * 1e3:>8.1f}{tw / tw_target:>7.2f}{tr * 1e3:>10.1f}{tr_target * 1e3:>8.1f}{tr / tr_target:>7.2f}{peak:>9.1f}")
            note = f"{len(text) / 1024:.0f} kB, {len(d.creases)} creases"
            rows.append(Row(f"write {name}", "random", n, len(d.sheet.hinges), tw, tw_target, peak_w, note))
            rows.append(Row(f"read {name}", "random", n, len(d.sheet.hinges), tr, tr_target, peak_r, note))
        state = folded_state(d)
        for name, fn in (("stl", stl_bytes), ("glb", glb_bytes)):
            data = fn(state)
            tw = median_time(lambda: fn(state), 3)
            peak = peak_mib(lambda: fn(state))
            print(f"{f'random {n}×{n}':<34}{name:<10}{len(data) / 1024:>8.0f}kB{tw * 1e3:>10.1f}{'—':>8}{'—':>7}{'':>10}{'':>8}{'':>7}{peak:>9.1f}")
            rows.append(Row(f"write {name}", "random (folded)", n, len(d.sheet.hinges), tw, None, peak, f"{len(data) / 1024:.0f} kB"))
    for path in sorted(EXTERNAL.glob("*/*")) if external else ():
        if path.suffix not in (".fold", ".svg"):
            continue
        text = path.read_text()
        read = read_svg if path.suffix == ".svg" else read_fold
        try:
            d = read(text, path.name)
            result = f"{d.sheet.nx}×{d.sheet.ny}"
        except ValueError as e:
            result = "refused: " + str(e).split(": ", 1)[1][:40]
        tr = median_time(lambda: _try(read, text, path.name))
        peak = peak_mib(lambda: _try(read, text, path.name))
        print(f"{path.name:<34}{path.suffix[1:]:<10}{len(text) / 1024:>8.0f}kB{'':>10}{'':>8}{'':>7}{tr * 1e3:>10.1f}{'':>8}{'':>7}"
              f"{peak:>9.1f}  {result}")
        rows.append(Row(f"read {path.suffix[1:]} (external)", path.name, None, None, tr, None, peak, result))
    return rows


def main() -> None:
    bench_rows()


def _try(read, text, name):
    try:
        read(text, name)
    except ValueError:
        pass


if __name__ == "__main__":
    main()
