"""End-to-end plan benchmark: wall time of ``selffold plan … -o DIR`` and the size of what it writes.

    python bench/bench_plan.py [--quick] [--repeat N]

Each case runs the command line in a fresh interpreter (as a user would: start-up and imports
included), writing every file to a fresh directory; the row is the median wall time over
``--repeat`` runs (default 3, 1 for the 128 × 128 cases) and the files' total size.

Cases and targets (the project's scale targets: a 3-design 8 × 8 plan ≤ 1 s end to end with all
files; the 128 × 128 tray ≤ 15 s and ≤ 30 MB of outputs):

* ``airplane boat table`` — the paper's three designs on one 8 × 8 sheet, with the default
  execution simulation, refinement and execution margins, and again with ``--no-margin``;
* ``tray ×32`` — the 4 × 4 tray refined onto a 128 × 128 sheet (planned on its coarse grid,
  docs/design.md §1 "Coarsening"; wiring, drawings and fabrication on the full sheet);
* ``simple folds`` — a random simple-fold design of three folds on a 64 × 64 and a 128 × 128 sheet
  whose creases lie on no coarser grid (so the planner works on every tile: no target, for growth).
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

import numpy as np  # noqa: E402

from measure import Row  # noqa: E402
from planner.families import random_simple_fold_design  # noqa: E402
from planner.formats.design_json import write_design_json  # noqa: E402
from planner.samples import load_sample  # noqa: E402

SELFFOLD = [sys.executable, "-m", "app.cli"]


def _hinges(n: int) -> int:
    return n * (n + 1) * 2 + n * n - 4 * n


def _run(args: list[str], work: Path) -> tuple[float, int, int]:
    """(wall seconds, bytes written, exit code) of one ``selffold plan`` into a fresh directory."""
    out = work / "out"
    shutil.rmtree(out, ignore_errors=True)
    t = time.perf_counter()
    proc = subprocess.run(SELFFOLD + ["plan", *args, "-o", str(out), "-q"], cwd=ROOT, capture_output=True, text=True)
    seconds = time.perf_counter() - t
    size = sum(p.stat().st_size for p in out.glob("*")) if out.exists() else 0
    if proc.returncode != 0:
        sys.stderr.write(proc.stderr[-2000:])
    return seconds, size, proc.returncode


def bench_rows(quick: bool = False, repeat: int = 3) -> list[Row]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        tray128 = work / "tray128.json"
        tray128.write_text(write_design_json(load_sample("tray").refined(32)), encoding="utf-8")
        simple = {}
        for n in (64, 128):
            d, folds = random_simple_fold_design(np.random.default_rng(3), n, max_folds=3)
            simple[n] = (work / f"simple{n}.json", folds)
            simple[n][0].write_text(write_design_json(d), encoding="utf-8")
        cases = [
            ("plan end to end", "airplane boat table", 8, ["airplane", "boat", "table"], 1.0, repeat),
            ("plan end to end, --no-margin", "airplane boat table", 8, ["airplane", "boat", "table", "--no-margin"],
             1.0, repeat),
            ("plan end to end", "tray ×32", 128, [str(tray128)], 15.0, 1),
        ]
        if not quick:
            cases += [("plan end to end", "simple folds", n, [str(simple[n][0])], None, 1) for n in (64, 128)]
        for stage, case, n, args, target, runs in cases:
            times, size, code = [], 0, 0
            for _ in range(runs):
                s, size, code = _run(args, work)
                times.append(s)
            mb = size / 1e6
            note = f"{mb:.1f} MB written" + ("" if code == 0 else f"; exit {code}")
            if n == 128:
                note += f" (target ≤ 30 MB: {mb / 30:.2f})"
            if case == "simple folds":
                note += f"; folds {simple[n][1]}"
            sec = statistics.median(times) if code == 0 else float("nan")
            rows.append(Row(stage, case, n, _hinges(n), sec, target, None, note))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the simple-fold cases")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    print(f"{'stage':<30} {'case':<22} {'sheet':>8} {'wall s':>8} {'target':>7} {'ratio':>6}  note")
    for r in bench_rows(args.quick, args.repeat):
        ratio = f"{r.ratio:6.2f}" if r.ratio is not None else "     —"
        tgt = f"{r.target:7.1f}" if r.target else "      —"
        print(f"{r.stage:<30} {r.case:<22} {f'{r.n}×{r.n}':>8} {r.seconds:8.2f} {tgt} {ratio}  {r.note}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
