"""Format benchmark: write and read times of design JSON, FOLD and SVG (run by hand).

    python bench/bench_formats.py

Random designs (a third of the hinges creased at actuator angles) on 16 × 16, 64 × 64 and
128 × 128 sheets, plus the external files of tests/data/external. Prints a table of median
wall times (5 runs) and file sizes; every read is checked to give back the design exactly.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import numpy as np

from planner.design import Design
from planner.folded_state import folded_state
from planner.formats import read_design_json, read_fold, read_svg, write_design_json, write_fold, write_svg
from planner.formats.mesh import glb_bytes, stl_bytes
from planner.sheet import sheet_for

EXTERNAL = Path(__file__).resolve().parent.parent / "tests" / "data" / "external"


def median_time(fn, runs: int = 5) -> float:
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def random_design(n: int, seed: int = 0) -> Design:
    rng = np.random.default_rng(seed)
    s = sheet_for(n, n)
    a = np.zeros(s.num_edges)
    h = rng.choice(s.hinges, len(s.hinges) // 3, replace=False)
    a[h] = rng.choice([-180.0, -90.0, 90.0, 180.0], len(h))
    return Design(f"random{n}", s, a)


def main() -> None:
    print(f"{'case':<34}{'format':<8}{'size':>10}{'write ms':>10}{'read ms':>10}")
    for n in (16, 64, 128):
        d = random_design(n)
        for name, write, read in (
            ("json", write_design_json, read_design_json),
            ("fold", write_fold, read_fold),
            ("svg", write_svg, read_svg),
        ):
            text = write(d)
            back = read(text, f"bench.{name}")
            assert back.sheet == d.sheet and np.array_equal(back.fold_angles, d.fold_angles)
            tw = median_time(lambda: write(d), 3)
            tr = median_time(lambda: read(text, f"bench.{name}"), 3)
            print(f"{f'random {n}×{n} ({len(d.creases)} creases)':<34}{name:<8}{len(text) / 1024:>8.0f}kB{tw * 1e3:>10.1f}{tr * 1e3:>10.1f}")
        state = folded_state(d)
        for name, fn in (("stl", stl_bytes), ("glb", glb_bytes)):
            data = fn(state)
            tw = median_time(lambda: fn(state), 3)
            print(f"{f'random {n}×{n}':<34}{name:<8}{len(data) / 1024:>8.0f}kB{tw * 1e3:>10.1f}{'':>10}")
    for path in sorted(EXTERNAL.glob("*/*")):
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
        print(f"{path.name:<34}{path.suffix[1:]:<8}{len(text) / 1024:>8.0f}kB{'':>10}{tr * 1e3:>10.1f}  {result}")


def _try(read, text, name):
    try:
        read(text, name)
    except ValueError:
        pass


if __name__ == "__main__":
    main()
