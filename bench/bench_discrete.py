"""Benchmark: discrete planner, groups and orientation search beside the paper's Tables II, III, V.

Run by hand: ``python bench/bench_discrete.py [--repeat N] [--synthetic]``. Prints tables.

* Table II (discrete planner, 22–27 ms per 8 × 8 design on the paper's machine): phase plans of
  the sample designs' continuous motions (or, without samples / with ``--synthetic``, staged
  simple-fold motions). Target ≤ 2 ms per 8 × 8 design.
* Table III (multi-design planner, 1.6 ms; 45–73 ms with orientation optimisation): groups of
  three designs (target ≤ 1 ms) and the exact orientation search for k = 3 (≤ 10 ms) and k = 6
  (≤ 1 s), with the paper's brute force over 8^k for comparison.
* Table V (airplane + boat + table: 76–92 edge actuators, 5–7 groups, 10–26 bidirectional edges
  over best/worst orientations): best and worst of each objective.
* Scaling: the same staged pleat designs on 8 × 8 … 64 × 64 (target: 64 × 64 within 70× of 8 × 8,
  i.e. linear in hinges — 64 × 64 has 64× the hinges), and 128 × 128 with fewer samples.

Every table has a target column and ``ratio`` = here / target (≤ 1 meets it); the machine is
shared, so ratios of one run matter more than single times.
"""

from __future__ import annotations

import argparse
import functools
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
print = functools.partial(print, flush=True)  # noqa: A001  (tables appear as they are computed)

from planner.design import Crease, Design  # noqa: E402
from planner.discrete import greedy_segments, phase_plan  # noqa: E402
from planner.groups import group_plan, scaled_phase_plans  # noqa: E402
from planner.motion import Motion  # noqa: E402
from planner.orientation import OBJECTIVES, brute_force_orientations, orientation_search  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from measure import Row, peak_mib  # noqa: E402


def timed(fn, repeat: int) -> tuple[float, object]:
    """Median wall time in ms over ``repeat`` runs (after one warm-up) and the last result."""
    out = fn()
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        ts.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(ts), out


# ------------------------------------------------------------------ synthetic designs
def line(n: int, kind: str, c: int):
    if kind == "h":
        return (0, c), (n, c)
    if kind == "v":
        return (c, 0), (c, n)
    lo, hi = max(0, -c), min(n, n - c)
    return (lo, lo + c), (hi, hi + c)


def staged(name: str, n: int, lines: list, rng, T: int = 360) -> Motion:
    """Parallel full-length line folds, each on its own time window (every sample closes)."""
    design = Design.from_creases(name, n, n, [Crease(*line(n, k, c), a) for k, c, a in lines])
    t = np.linspace(0, 1, T)
    a = np.zeros((T, design.sheet.num_edges))
    for kind, c, angle in lines:
        part = Design.from_creases("x", n, n, [Crease(*line(n, kind, c), angle)])
        t0 = rng.uniform(0, 0.7)
        frac = np.clip((t - t0) / rng.uniform(0.05, 0.3), 0, 1)
        a += np.outer(frac, part.fold_angles)
    # a little planner-like noise so trajectories of one line are not bit-identical
    noise = rng.normal(scale=1e-9, size=a.shape) * (a != 0)
    a[1:-1] += noise[1:-1]
    return Motion(design, t, a, np.zeros(T))


def synthetic_set(n: int, rng, k: int = 7) -> list[Motion]:
    kinds = ["h", "v", "d", "h", "v", "d", "h"]
    out = []
    for i in range(k):
        kind = kinds[i % len(kinds)]
        cs = range(2 - n + 2, n - 2, 2) if kind == "d" else range(1, n)
        cs = [c for c in cs if rng.random() < 0.6] or [list(cs)[0]]
        lines = [(kind, int(c), float(rng.choice([-180, -90, 90, 180]))) for c in cs]
        out.append(staged(f"{kind}-pleats-{i}", n, lines, rng))
    return out


def _cached_motion(design: Design) -> Motion:
    """The continuous plan of a design, cached on disk by the design's angles (planning the
    samples takes seconds to minutes; this bench is about the stages after it)."""
    import hashlib
    import tempfile

    from planner.continuous import continuous_plan

    key = hashlib.sha1(design.fold_angles.tobytes() + repr(design.sheet).encode()).hexdigest()[:16]
    path = Path(tempfile.gettempdir()) / "selffold-bench-motions" / f"{design.name}-{key}.npz"
    if path.exists():
        z = np.load(path)
        return Motion(design, z["times"], z["fold_angles"], z["closure"])
    t0 = time.perf_counter()
    m = continuous_plan(design)
    print(f"  continuous plan {design.name}: {m.num_samples} samples, {time.perf_counter() - t0:.2f} s")
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, times=m.times, fold_angles=m.fold_angles, closure=m.closure)
    return m


def sample_motions(names: list[str] | None) -> list[Motion] | None:
    try:
        from planner.samples import load_sample, sample_names
    except ImportError:
        return None
    out = []
    for name in names or sample_names():
        try:
            out.append(_cached_motion(load_sample(name)))
        except Exception as e:  # report and go on: this bench is about the discrete stages
            print(f"  (continuous plan of {name} failed: {e})")
    return out or None


# ------------------------------------------------------------------------------ tables
def _n(sheet):
    return sheet.nx if sheet.nx == sheet.ny else None


def table_discrete(motions, repeat, rows=None, peak=False):
    print("\nTable II — discrete planner per design (paper: 22–27 ms; target ≤ 2 ms per 8 × 8)")
    print("  (sweep: greedy_segments as the planner calls it; scalar: the same with the sample-by-sample")
    print("   sweep, method='rows', the reference the fast paths must equal — they do, checked here)")
    print(f"{'design':<16s} {'sheet':>7s} {'samples':>7s} {'creases':>7s} {'steps':>6s} {'phases':>6s} "
          f"{'sweep ms':>9s} {'scalar ms':>9s} {'ms':>8s} {'target':>7s} {'ratio':>6s}")
    plans = []
    for m in motions:
        ms, pp = timed(lambda: phase_plan(m), repeat)
        plans.append(pp)
        x = m.fold_angles.T[pp.steps.edges]
        sweep_ms, fast = timed(lambda: greedy_segments(x, pp.epsilon), repeat)
        scalar_ms, ref = timed(lambda: greedy_segments(x, pp.epsilon, "rows"), max(1, repeat // 4))
        assert np.array_equal(fast, ref), m.design.name
        s = m.design.sheet
        target = 2.0 * len(s.hinges) / 176  # 2 ms per 8 × 8 design, linear in hinges
        print(f"{m.design.name:<16s} {f'{s.nx}×{s.ny}':>7s} {m.num_samples:7d} {len(pp.steps.edges):7d} "
              f"{int(pp.steps.steps.sum()):6d} {pp.num_phases:6d} {sweep_ms:9.3f} {scalar_ms:9.3f} {ms:8.3f} {target:7.2f} {ms / target:6.2f}")
        if rows is not None:
            rows.append(Row("discrete plan", m.design.name, _n(s), len(s.hinges), ms / 1e3, target / 1e3,
                            peak_mib(lambda: phase_plan(m)) if peak else None,
                            f"{m.num_samples} samples, {pp.num_phases} phases"))
    return plans


def table_multi(plans, repeat, names, triple, rows=None, peak=False):
    print("\nTable III — multi-design planner (paper: 1.6 ms; 45–73 ms with orientation optimisation)")
    sheet, _, scaled = scaled_phase_plans([plans[i] for i in triple])
    ms, gp = timed(lambda: group_plan(scaled), repeat)
    print(f"groups of {' + '.join(names[i] for i in triple)}: {ms:.3f} ms, target 1 ms, ratio {ms / 1.0:.2f}; metrics {gp.metrics}")
    three = "+".join(names[i] for i in triple)
    if rows is not None:
        rows.append(Row("groups", three, _n(sheet), len(sheet.hinges), ms / 1e3, 0.001,
                        peak_mib(lambda: group_plan(scaled)) if peak else None,
                        ", ".join(f"{k} {v}" for k, v in gp.metrics.items())))
    print(f"\n{'k':>2s} {'objective':<10s} {'best':>5s} {'worst':>6s} {'nodes':>7s} {'space':>7s} {'ms':>9s} {'target':>7s} {'ratio':>6s}  best orientations")
    for k in (3, 6):
        idx = (list(triple) + [i for i in range(len(plans)) if i not in triple])[:k]
        if len(idx) < k:
            idx = (idx * k)[:k]
        sheet_k, _, sc = scaled_phase_plans([plans[i] for i in idx])
        total, each = 0.0, []
        for obj in OBJECTIVES:
            ms, r = timed(lambda: orientation_search(sc, obj), max(1, repeat // 4))
            total += ms
            each.append(f"{obj} {ms:.1f}")
            target = 10.0 / 3 if k == 3 else 1000.0
            print(f"{k:2d} {obj:<10s} {r.best_value:5d} {r.worst_value:6d} {r.nodes:7d} {r.combinations:7d} {ms:9.2f} {target:7.1f} {ms / target:6.2f}  {' '.join(r.best)}")
        target = 10.0 if k == 3 else 3000.0
        print(f"   all three objectives, best and worst: {total:.1f} ms, target {target:.0f} ms, ratio {total / target:.2f}")
        if rows is not None:
            rows.append(Row(f"orientation search k={k} (3 obj.)", "+".join(names[i] for i in idx), _n(sheet_k), len(sheet_k.hinges),
                            total / 1e3, target / 1e3, None, "best and worst of each objective, ms: " + ", ".join(each)))
    _, _, sc = scaled_phase_plans([plans[i] for i in triple])
    t0 = time.perf_counter()
    brute = brute_force_orientations(sc)
    brute_s = time.perf_counter() - t0
    print(f"brute force over 8^3 (the paper's method), all objectives: {brute_s * 1e3:.1f} ms → {brute}")
    if rows is not None:
        rows.append(Row("orientation brute force 8^3", three, _n(sheet), len(sheet.hinges), brute_s, None, None,
                        "one run, all objectives (the paper's method)"))
    print("\nTable V — best / worst per objective (paper, airplane+boat+table: actuators 76–92, groups 5–7, biedges 10–26)")
    for obj in OBJECTIVES:
        r = orientation_search(sc, obj)
        print(f"  {obj:<10s} best {r.best_value:4d} ({' '.join(r.best)})   worst {r.worst_value:4d} ({' '.join(r.worst)})")


def table_scaling(repeat, rows=None, peak=False, sizes=(8, 16, 32, 64, 128)):
    print("\nScaling — staged pleat designs, three per sheet (target: 64 × 64 within 70× of 8 × 8)")
    print(f"{'sheet':>7s} {'samples':>7s} {'hinges':>7s} {'creases':>8s} {'discrete ms':>12s} {'groups ms':>10s} {'search ms':>10s} "
          f"{'total':>9s} {'× 8×8':>7s} {'target ×':>9s} {'ratio':>6s}")
    base = None
    for n, T in ((n, 360 if n < 128 else 90) for n in sizes):
        rng = np.random.default_rng(n)
        motions = synthetic_set(n, rng, k=3)
        if T != 360:  # fewer samples on the largest sheet (memory); scaled back to 360 below
            motions = [Motion(m.design, m.times[:: 360 // T], m.fold_angles[:: 360 // T], m.closure[:: 360 // T]) for m in motions]
        hinges = len(motions[0].design.sheet.hinges)
        creases = sum(len(m.design.creases) for m in motions)
        r = max(3, repeat // (n // 8))
        d_ms, plans = timed(lambda: [phase_plan(m) for m in motions], r)
        g_ms, _ = timed(lambda: group_plan(plans), r)
        s_ms, _ = timed(lambda: orientation_search(plans, "actuators"), max(1, r // 2))
        total = d_ms * 360 / T + g_ms + s_ms
        base = base or total
        target = 70.0 * hinges / 12160  # 70× at 64 × 64 (12,160 hinges), linear in hinges
        print(f"{f'{n}×{n}':>7s} {T:7d} {hinges:7d} {creases:8d} {d_ms:12.2f} {g_ms:10.2f} {s_ms:10.2f} {total:9.2f} "
              f"{total / base:7.1f} {target:9.1f} {total / base / target:6.2f}")
        if rows is not None:
            rows.append(Row("discrete + groups + search ×3", "staged pleats", n, hinges, total / 1e3, target * base / 1e3,
                            peak_mib(lambda: [phase_plan(m) for m in motions]) if peak else None,
                            f"{total / base:.1f}× the 8×8 time, target {target:.1f}×; {T} samples"
                            + (" (discrete time scaled to 360)" if T != 360 else "")))


def bench_rows(argv=None, peak=False, scaling_sizes=(8, 16, 32, 64, 128)) -> list[Row]:
    """Runs the bench as ``argv`` asks (None: the command line), prints its tables and returns their
    :class:`~measure.Row` s; ``peak``: the peak traced memory of one more run of the cheap stages."""
    rows: list[Row] = []
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--synthetic", action="store_true", help="use staged simple-fold motions, not the samples")
    ap.add_argument("--samples", default=None, help="comma-separated sample names (default: all)")
    args = ap.parse_args(argv)
    motions = None if args.synthetic else sample_motions(args.samples.split(",") if args.samples else None)
    if motions is None:
        print("using synthetic staged simple-fold motions (8 × 8)")
        motions = synthetic_set(8, np.random.default_rng(0))
    names = [m.design.name for m in motions]
    triple = [names.index(n) for n in ("airplane", "boat", "table") if n in names]
    if len(triple) < 3:
        triple = [0, 1, 2][: len(motions)]
    plans = table_discrete(motions, args.repeat, rows, peak)
    if len(plans) >= 3:
        table_multi(plans, args.repeat, names, triple, rows, peak)
    table_scaling(args.repeat, rows, peak, scaling_sizes)
    return rows


def main(argv=None):
    bench_rows(argv)


if __name__ == "__main__":
    main()
