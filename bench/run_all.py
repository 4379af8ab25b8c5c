"""Every benchmark in one run and one table (run by hand): ``python bench/run_all.py [--quick]``.

Runs the benches' ``bench_rows`` functions in this process (their own tables are kept out of
stdout; ``--verbose`` sends them to stderr), then prints one table: stage, case, sheet (n × n) and
hinges, median time, target, ratio (here / target, ≤ 1 meets it) and peak traced memory
(tracemalloc, one extra run where the bench itself does not trace), followed by

* a log-log growth exponent per (stage, case) measured at several sizes: the least-squares slope
  of log time against log hinges (1 = linear in hinges), with the sizes it was fitted on;
* Rabbit Ear (the npm package ``rabbit-ear``) folding the same FOLD files' faces beside our
  ``folded_state``, when node finds it from bench/ (``cd bench && npm install --no-save
  rabbit-ear``, or NODE_PATH); otherwise one line saying it is absent and how to install it;
* "N of M rows with a target meet it" and the rows that miss, with their ratio.

The header names the machine (CPU, cores, RAM, Python, numpy) and the load average; the footer the
load average at the end and the run time. The machine is shared: read medians and ratios.

Options: ``--quick`` (fewer repeats and sizes, no margin bench, no 256 × 256 rows of bench_scale,
no formats at 128 × 128 and up: ≤ 3 min on 2 loaded cores); default the full run (≈ 10–15 min: all
but bench_scale's 256 × 256 one-fold continuous plan, which alone takes minutes and GiBs);
``--maze PATH`` Rabbit Ear's maze-8x8.fold when tests/data/external/rabbit-ear/ does not hold it;
``--only NAME,…`` some benches; ``--with-service`` / ``--with-viewer`` also run bench_service.py / bench_viewer.py (they
start a server / a browser) and print their output after the table.
"""

from __future__ import annotations

import os

if __name__ == "__main__":
    # as bench_folded_state / bench_continuous / bench_scale do, before numpy is imported: one core each
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import importlib  # noqa: E402
import io  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import shutil  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import traceback  # noqa: E402
from pathlib import Path  # noqa: E402

BENCH = Path(__file__).resolve().parent
ROOT = BENCH.parent
for p in (str(ROOT), str(BENCH)):
    if p not in sys.path:
        sys.path.insert(0, p)

from measure import Row  # noqa: E402

INSTALL_RABBIT_EAR = "cd bench && npm install --no-save rabbit-ear"


# ----------------------------------------------------------------------------- pure parts
def growth_exponent(hinges, seconds) -> float:
    """Least-squares slope of log(seconds) against log(hinges) (1.0: time linear in hinges)."""
    x = [math.log(h) for h in hinges]
    y = [math.log(s) for s in seconds]
    if len(set(x)) < 2:
        raise ValueError("a growth exponent needs at least two sizes")
    mx, my = statistics.fmean(x), statistics.fmean(y)
    return sum((a - mx) * (b - my) for a, b in zip(x, y)) / sum((a - mx) ** 2 for a in x)


def growth_fits(rows, min_sizes: int = 2) -> list[tuple[str, str, float, list[int], list[int | None]]]:
    """(stage, case, exponent, hinges, sides) for every (stage, case) timed at ``min_sizes`` or more
    hinge counts (rows without a time or hinges are left out), in the rows' order."""
    groups: dict = {}
    for r in rows:
        if r.hinges and r.hinges > 0 and math.isfinite(r.seconds) and r.seconds > 0:
            groups.setdefault((r.stage, r.case), []).append(r)
    out = []
    for (stage, case), rs in groups.items():
        if len({r.hinges for r in rs}) >= min_sizes:
            rs = sorted(rs, key=lambda r: r.hinges)
            out.append((stage, case, growth_exponent([r.hinges for r in rs], [r.seconds for r in rs]),
                        [r.hinges for r in rs], [r.n for r in rs]))
    return out


def fmt_seconds(s: float | None) -> str:
    """A time in the unit that reads best: "0.215 ms", "4.80 ms", "48.0 ms", "1.91 s"; "—" for none."""
    if s is None:
        return "—"
    if not math.isfinite(s):
        return "failed"
    if s < 0.001:
        return f"{s * 1e3:.3f} ms"
    if s < 0.01:
        return f"{s * 1e3:.2f} ms"
    if s < 1.0:
        return f"{s * 1e3:.1f} ms"
    return f"{s:.2f} s"


def fmt_ratio(r: Row) -> str:
    ratio = r.ratio
    return "—" if ratio is None else f"{ratio:.2f}"


def fmt_size(r: Row) -> tuple[str, str]:
    """(sheet, hinges) columns: "108×108", "34,776"."""
    return (f"{r.n}×{r.n}" if r.n else "—"), (f"{r.hinges:,}" if r.hinges else "—")


def format_table(rows, note_width: int = 72, case_width: int = 28) -> str:
    """The one table: a header line, a rule and a line per row (columns padded to fit)."""
    head = ("stage", "case", "sheet", "hinges", "median", "target", "ratio", "peak MiB", "note")
    body = []
    for r in rows:
        sheet, hinges = fmt_size(r)
        note = r.note if len(r.note) <= note_width else r.note[: note_width - 1] + "…"
        case = r.case if len(r.case) <= case_width else r.case[: case_width - 1] + "…"
        peak = "—" if r.peak_mib is None else f"{r.peak_mib:.1f}"
        body.append((r.stage, case, sheet, hinges, fmt_seconds(r.seconds), fmt_seconds(r.target), fmt_ratio(r), peak, note))
    widths = [max(len(x[i]) for x in [head, *body]) for i in range(len(head))]
    right = {2, 3, 4, 5, 6, 7}

    def line(cells):
        return "  ".join(c.rjust(w) if i in right else c.ljust(w) for i, (c, w) in enumerate(zip(cells, widths))).rstrip()

    return "\n".join([line(head), "-" * len(line(head)), *(line(b) for b in body)])


def target_summary(rows) -> tuple[int, int, list[Row]]:
    """(rows meeting their target, rows with a target, the rows that miss — failed ones included)."""
    with_target = [r for r in rows if r.target]
    missed = [r for r in with_target if r.ratio is None or r.ratio > 1.0]
    return len(with_target) - len(missed), len(with_target), missed


def miss_line(r: Row) -> str:
    sheet, _ = fmt_size(r)
    where = f"{r.stage} / {r.case}" + (f" / {sheet}" if r.n else "")
    if r.ratio is None:
        return f"  {where}: failed ({r.note})"
    return (f"  {where}: ratio {r.ratio:.2f} — {fmt_seconds(r.seconds)} against {fmt_seconds(r.target)}, "
            f"{100 * (r.ratio - 1):.0f} % over")


def fits_lines(fits) -> list[str]:
    out = []
    for stage, case, k, hinges, sides in fits:
        sizes = ", ".join(f"{n}×{n}" if n else f"{h:,} h" for n, h in zip(sides, hinges))
        out.append(f"  {stage} / {case}: {k:.2f}  (fitted on {len(hinges)} sizes: {sizes}; "
                   f"{hinges[0]:,}–{hinges[-1]:,} hinges)")
    return out


# ----------------------------------------------------------------------------- the machine
def machine() -> dict:
    """CPU model, cores, RAM, Python and numpy versions (and git HEAD) of this run."""
    import numpy as np

    cpu = "?"
    with contextlib.suppress(OSError):
        for ln in Path("/proc/cpuinfo").read_text().splitlines():
            if ln.startswith("model name"):
                cpu = ln.split(":", 1)[1].strip()
                break
    ram = None
    with contextlib.suppress(OSError, ValueError):
        for ln in Path("/proc/meminfo").read_text().splitlines():
            if ln.startswith("MemTotal:"):
                ram = int(ln.split()[1]) / 2**20  # kB → GiB
    head = "?"
    with contextlib.suppress(Exception):
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              timeout=10).stdout.strip() or "?"
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.splitlines()
        where = sorted({ln[3:].split("/")[0] + ("/" if "/" in ln[3:] else "") for ln in dirty if len(ln) > 3})
        if where:
            head += " + uncommitted changes in " + ", ".join(where)
    return {"cpu": cpu, "cores": os.cpu_count(), "ram_gib": ram, "python": platform.python_version(),
            "numpy": np.__version__, "git": head}


def loadavg() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "?"


# ----------------------------------------------------------------------------- the benches
def _bench(name):
    return importlib.import_module(name)


def run_folded_state(quick, maze):
    b = _bench("bench_folded_state")
    return b.bench_rows(b.ROWS, repeats=5 if quick else 15)


def run_formats(quick, maze):
    return _bench("bench_formats").bench_rows(sizes=(16, 64) if quick else (16, 64, 128, 256))


def run_continuous(quick, maze):
    return _bench("bench_continuous").bench_rows(["--repeat", "1"] if quick else [], peak=not quick)


def run_execution(quick, maze):
    argv = ["--designs", "3", "--sizes", "4,8,16"] if quick else []
    return _bench("bench_execution").bench_rows(argv, peak=not quick)


def run_margin(quick, maze):
    return _bench("bench_execution_margin").bench_rows([])


def run_discrete(quick, maze):
    b = _bench("bench_discrete")
    if quick:
        return b.bench_rows(["--repeat", "3"], peak=False, scaling_sizes=(8, 16, 32, 64))
    return b.bench_rows([], peak=True)


def run_threading(quick, maze):
    b = _bench("bench_threading")
    return b.bench_rows((16, 32, 64), repeats=30) if quick else b.bench_rows(peak=True)


def run_wiring(quick, maze):
    return _bench("bench_wiring").bench_rows([], peak=not quick)


def run_scale(quick, maze):
    b = _bench("bench_scale")
    if quick:  # its rows but the 256 × 256 sheets, the motion files and the motion penetration
        b.ROWS.clear()
        b.header()
        if maze:
            b.bench_maze(maze, 1)
        for kind in ("pleat", "full"):
            b.bench_sheet(kind, 128, 1)
        b.bench_discrete(1)
        b.bench_threading()
        b.bench_thread_search()
        rows = list(b.ROWS)
    else:  # all its rows but the 256 × 256 one-fold continuous plan (minutes and GiBs alone)
        rows = b.bench_rows(["--continuous-sizes", "64"] + (["--maze", str(maze)] if maze else []))
    # bench_folded_state times the same pleat / full folded states with more repeats: keep those
    return [r for r in rows if not (r.stage == "folded state" and r.case in ("pleat", "full"))]


def run_plan(quick, maze):
    return _bench("bench_plan").bench_rows(quick=quick, repeat=1 if quick else 3)


#: (name, runner, in --quick): the order they run in.
BENCHES = [
    ("folded_state", run_folded_state, True),
    ("formats", run_formats, True),
    ("continuous", run_continuous, True),
    ("execution", run_execution, True),
    ("execution_margin", run_margin, False),
    ("discrete", run_discrete, True),
    ("threading", run_threading, True),
    ("wiring", run_wiring, True),
    ("scale", run_scale, True),
    ("plan", run_plan, True),
]


def progress(msg: str) -> None:
    print(f"[run_all {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


class Heartbeat(io.StringIO):
    """Keeps what a bench prints and, at most every ``every`` seconds, says on stderr that it is
    still running, with the start of the line it printed last."""

    def __init__(self, name: str, every: float = 30.0):
        super().__init__()
        self.name, self.every, self.t0 = name, every, time.perf_counter()
        self.last = self.t0

    def write(self, text: str) -> int:
        n = super().write(text)
        now = time.perf_counter()
        if now - self.last >= self.every:
            self.last = now
            lines = [ln for ln in self.getvalue().splitlines() if ln.strip()]
            progress(f"  bench_{self.name} still running ({now - self.t0:.0f} s): {lines[-1].strip()[:70] if lines else ''}")
        return n


def run_bench(name, fn, quick, maze, verbose) -> tuple[list[Row], str | None]:
    """(rows, None) or ([], the error) — a bench that fails is reported, not fixed."""
    out = Heartbeat(name)
    sink = sys.stderr if verbose else out
    try:
        with contextlib.redirect_stdout(sink):
            rows = fn(quick, maze)
        return list(rows), None
    except Exception as e:  # report and go on with the other benches
        if not verbose:
            sys.stderr.write(out.getvalue()[-4000:])
        traceback.print_exc(file=sys.stderr)
        return [], f"{type(e).__name__}: {str(e).splitlines()[0][:160] if str(e) else ''}"


# ----------------------------------------------------------------------------- Rabbit Ear
def find_rabbit_ear() -> tuple[str | None, str]:
    """(node binary, "where it was found") or (None, why not): node resolves ``rabbit-ear`` (or
    ``ear``) from bench/ upwards — bench/node_modules, the repo's, its parents' — and NODE_PATH."""
    node = shutil.which("node")
    if not node:
        return None, "node is not installed"
    probe = ("for (const n of ['rabbit-ear', 'ear']) { try { console.log(n + ' ' + require.resolve(n)); "
             "process.exit(0); } catch (e) {} } process.exit(1);")
    try:
        p = subprocess.run([node, "-e", probe], cwd=BENCH, capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as e:
        return None, f"node failed: {e}"
    if p.returncode != 0:
        return None, "no rabbit-ear (or ear) module where node looks from bench/ (node_modules, NODE_PATH)"
    return node, p.stdout.strip()


def rabbit_ear_time(node: str, path: Path, runs: int) -> dict:
    p = subprocess.run([node, str(BENCH / "rabbit_ear_fold.js"), str(path), str(runs)], cwd=BENCH,
                       capture_output=True, text=True, timeout=900)
    if p.returncode != 0:
        raise RuntimeError((p.stdout + p.stderr).strip().splitlines()[-1][:200])
    return json.loads(p.stdout.strip().splitlines()[-1])


def peer_files(maze: Path | None, quick: bool, tmp: Path) -> list[tuple[str, Path]]:
    """FOLD files both fold: the maze (when found), and our pleat / every-hinge 108 × 108 designs
    written by write_fold (crease pattern frame + folded frame)."""
    from bench_folded_state import fully_creased, pleated
    from planner.folded_state import folded_state
    from planner.formats.fold import write_fold

    files = [("maze-8x8 (Rabbit Ear's file)", maze)] if maze else []
    for label, build in (("pleat 108×108 (own pattern)", pleated), ("full 108×108 (every hinge)", fully_creased)):
        if quick and label.startswith("full"):
            continue  # Rabbit Ear's face adjacency of 23,328 faces alone takes ~12 s
        d = build(108)
        path = tmp / f"{d.name}.fold"
        path.write_text(write_fold(d, folded_state(d)))
        files.append((label, path))
    return files


def peer_rows(node: str, files, runs: int) -> list[dict]:
    from planner.folded_state import folded_state
    from planner.formats.fold import import_fold

    out = []
    for label, path in files:
        progress(f"  Rabbit Ear: {label}")
        try:
            ear = rabbit_ear_time(node, path, runs)
        except Exception as e:  # noqa: BLE001 — reported in the peer table
            out.append({"label": label, "error": str(e)})
            continue
        d = import_fold(path.read_text(), path.name).design
        folded_state(d)
        ts, tc = [], []
        for _ in range(runs):
            t = time.perf_counter()
            st = folded_state(d)
            ts.append(time.perf_counter() - t)
            st.faces_coords
            tc.append(time.perf_counter() - t)
        out.append({"label": label, "ear": ear, "ours": statistics.median(ts), "ours_corners": statistics.median(tc),
                    "tiles": d.sheet.num_faces, "sheet": f"{d.sheet.nx}×{d.sheet.ny}"})
    return out


def peer_lines(rows: list[dict], where: str) -> list[str]:
    lines = [f"Rabbit Ear beside our folded_state, same FOLD files ({where}; medians; Rabbit Ear: "
             "ear.graph.makeVerticesCoordsFolded with the face adjacency built once, ours: folded_state with "
             "the sheet's topology cached, and + the 3-D tile corners)"]
    head = (f"  {'file':<30} {'RE faces':>8} {'RE median':>10} {'RE cold':>9} {'our tiles':>9} {'ours':>9} {'+corners':>9} "
            f"{'ours / RE':>9} {'+corners / RE':>13}")
    lines += [head]
    for r in rows:
        if "error" in r:
            lines.append(f"  {r['label']:<30} Rabbit Ear failed: {r['error']}")
            continue
        e = r["ear"]
        lines.append(f"  {r['label']:<30} {e['faces']:>8,} {fmt_seconds(e['median_s']):>10} {fmt_seconds(e['cold_s']):>9} "
                     f"{r['tiles']:>9,} {fmt_seconds(r['ours']):>9} {fmt_seconds(r['ours_corners']):>9} "
                     f"{r['ours'] / e['median_s']:>9.2f} {r['ours_corners'] / e['median_s']:>13.2f}")
    if rows and "ear" in rows[0]:
        e = rows[0]["ear"]
        lines.append(f"  (Rabbit Ear {e.get('version', '?')} under node {e.get('node', '?')}; ours / RE < 1: ours faster; "
                     "'RE cold' includes building its face adjacency)")
    return lines


# ----------------------------------------------------------------------------- optional servers
def run_script(script: str, argv: list[str]) -> str:
    p = subprocess.run([sys.executable, str(BENCH / script), *argv], cwd=ROOT, capture_output=True, text=True, timeout=3600)
    return p.stdout + (f"\n(exit {p.returncode})\n{p.stderr[-2000:]}" if p.returncode else "")


# ----------------------------------------------------------------------------- main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and sizes, skip the slowest rows (≤ 3 min)")
    ap.add_argument("--maze", type=Path, default=None, help="Rabbit Ear's maze-8x8.fold (default: bench_scale's path)")
    ap.add_argument("--only", default="", help="comma-separated bench names: " + ",".join(b[0] for b in BENCHES))
    ap.add_argument("--no-peer", action="store_true", help="do not run Rabbit Ear even when it is installed")
    ap.add_argument("--with-service", action="store_true", help="also run bench_service.py (starts a server)")
    ap.add_argument("--with-viewer", action="store_true", help="also run bench_viewer.py (starts a browser)")
    ap.add_argument("--verbose", action="store_true", help="each bench's own table to stderr as it runs")
    args = ap.parse_args(argv)
    t_start, load_start = time.perf_counter(), loadavg()
    m = machine()
    maze = args.maze
    if maze is None:
        default = ROOT / "tests" / "data" / "external" / "rabbit-ear" / "maze-8x8.fold"
        maze = default if default.exists() else None
    elif not maze.exists():
        progress(f"--maze {maze} does not exist: maze rows skipped")
        maze = None
    only = {x.strip() for x in args.only.split(",") if x.strip()}
    unknown = only - {b[0] for b in BENCHES}
    if unknown:
        ap.error(f"unknown bench(es): {', '.join(sorted(unknown))}")

    rows: list[Row] = []
    failures: list[tuple[str, str]] = []
    timings: list[tuple[str, float]] = []
    for name, fn, in_quick in BENCHES:
        if (only and name not in only) or (args.quick and not in_quick and not only):
            continue
        progress(f"bench_{name} …")
        t = time.perf_counter()
        got, err = run_bench(name, fn, args.quick, maze, args.verbose)
        timings.append((name, time.perf_counter() - t))
        if err:
            failures.append((name, err))
            progress(f"bench_{name} FAILED after {timings[-1][1]:.0f} s: {err}")
        else:
            rows += got
            progress(f"bench_{name}: {len(got)} rows in {timings[-1][1]:.0f} s (load {loadavg()})")

    peer: list[str] = []
    if not args.no_peer and (not only or "folded_state" in only):
        node, where = find_rabbit_ear()
        if node is None:
            peer = [f"Rabbit Ear: not installed ({where}); to compare with it: `{INSTALL_RABBIT_EAR}` "
                    "(npm package rabbit-ear), then run this again"]
        else:
            progress(f"Rabbit Ear ({where}) …")
            with tempfile.TemporaryDirectory(prefix="run_all-") as tmp:
                try:
                    pr = peer_rows(node, peer_files(maze, args.quick, Path(tmp)), 5 if args.quick else 15)
                    peer = peer_lines(pr, str(Path(where.split(" ", 1)[-1]).parent))
                except Exception as e:  # noqa: BLE001 — reported, the table stands
                    traceback.print_exc(file=sys.stderr)
                    peer = [f"Rabbit Ear: found ({where}) but the comparison failed: {type(e).__name__}: {e}"]
        if not maze:
            peer.append("  (maze-8x8.fold not found: pass --maze PATH to Rabbit Ear's maze-8x8.fold for the maze rows)")

    extra = []
    if args.with_service:
        progress("bench_service …")
        extra.append(("bench_service.py", run_script("bench_service.py", ["--seconds", "60", "--plans", "tray,airplane,boat"]
                                                     if args.quick else [])))
    if args.with_viewer:
        progress("bench_viewer.py …")
        extra.append(("bench_viewer.py", run_script("bench_viewer.py", [])))

    ram = f"{m['ram_gib']:.1f} GiB RAM" if m["ram_gib"] else "RAM ?"
    print(f"machine: {m['cpu']}, {m['cores']} cores, {ram}; Python {m['python']}, numpy {m['numpy']}; "
          f"OMP/OPENBLAS threads {os.environ.get('OMP_NUM_THREADS')}/{os.environ.get('OPENBLAS_NUM_THREADS')}")
    print(f"code: git {m['git']}; run: python bench/run_all.py{' --quick' if args.quick else ''}"
          f"{' --maze ' + str(args.maze) if args.maze else ''}{' --only ' + args.only if only else ''}")
    print(f"load average at start: {load_start} (1, 5, 15 min; the machine is shared: read medians and ratios)")
    print()
    print(format_table(rows))
    for name, err in failures:
        print(f"bench_{name}: FAILED to run — {err}")
    fits = growth_fits(rows)
    if fits:
        print("\ngrowth exponents (least-squares slope of log time vs log hinges; 1 = linear in hinges):")
        print("\n".join(fits_lines(fits)))
    if peer:
        print()
        print("\n".join(peer))
    for script, text in extra:
        print(f"\n{script}:\n{text.rstrip()}")
    met, total, missed = target_summary(rows)
    print(f"\n{met} of {total} rows with a target meet it" + ("; these miss:" if missed else ""))
    for r in missed:
        print(miss_line(r))
    print(f"\nload average at end: {loadavg()}; run time {time.perf_counter() - t_start:.0f} s "
          f"({', '.join(f'{n} {s:.0f} s' for n, s in timings)})")
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
