"""The pure parts of bench/run_all.py (growth fit, ratio, table): no bench is run, nothing is timed."""

import math
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parent.parent / "bench"
sys.path.insert(0, str(BENCH))

import run_all  # noqa: E402
from measure import Row, sheet_hinges  # noqa: E402


def test_growth_exponent_of_a_power_law():
    hinges = [176, 736, 3008, 12160, 48896, 196096]
    seconds = [2.5e-7 * h**1.5 for h in hinges]
    assert abs(run_all.growth_exponent(hinges, seconds) - 1.5) < 1e-9
    assert abs(run_all.growth_exponent(hinges, [4e-3 * h / h for h in hinges])) < 1e-9  # constant time: 0
    with pytest.raises(ValueError):
        run_all.growth_exponent([100, 100], [1.0, 2.0])


def test_growth_fits_group_by_stage_and_case_and_skip_single_sizes():
    rows = [Row("fold", "pleat", n, sheet_hinges(n), 1e-6 * sheet_hinges(n) ** 1.5, None) for n in (64, 16, 32)]
    rows += [Row("fold", "full", 8, 176, 0.01), Row("fold", "full", 8, 176, 0.02)]  # one size: no fit
    rows += [Row("plan", "stack", 4, 40, 0.1), Row("plan", "stack", 8, 176, float("nan"), note="FAILED")]
    rows += [Row("read", "external.fold", None, None, 0.01)]
    fits = run_all.growth_fits(rows)
    assert [(f[0], f[1]) for f in fits] == [("fold", "pleat")]
    stage, case, k, hinges, sides = fits[0]
    assert abs(k - 1.5) < 1e-9 and hinges == sorted(hinges) and sides == [16, 32, 64]
    assert run_all.growth_fits(rows, min_sizes=4) == []


def test_ratio_is_here_over_target():
    assert Row("s", "c", 8, 176, 0.05, 0.1).ratio == pytest.approx(0.5)
    assert Row("s", "c", 8, 176, 0.05, None).ratio is None
    assert Row("s", "c", 8, 176, float("nan"), 0.1).ratio is None
    assert sheet_hinges(8) == 176 and sheet_hinges(108) == 34_776


def test_format_table_and_summary():
    rows = [
        Row("folded state", "pleat", 108, 34_776, 0.0048, 0.010, 4.8, "56 facets"),
        Row("continuous plan", "tray", 4, 40, 0.049, 0.030, None, "x" * 200),
        Row("write fold", "random", 16, 736, 0.0033, None, 0.7),
        Row("continuous plan", "stack", 8, 176, float("nan"), 0.1, None, "FAILED: boom"),
    ]
    text = run_all.format_table(rows, note_width=40).splitlines()
    assert text[0].split()[:4] == ["stage", "case", "sheet", "hinges"] and set(text[1]) == {"-"}
    assert len(text) == 2 + len(rows)
    assert "108×108" in text[2] and "34,776" in text[2] and "4.80 ms" in text[2] and "10.0 ms" in text[2]
    assert " 0.48 " in text[2] and " 4.8 " in text[2]
    assert " 1.63 " in text[3] and text[3].endswith("…") and len(text[3]) < 200
    assert "—" in text[4] and "failed" in text[5]
    met, total, missed = run_all.target_summary(rows)
    assert (met, total) == (1, 3) and [r.case for r in missed] == ["tray", "stack"]
    assert "ratio 1.63" in run_all.miss_line(missed[0]) and "63 % over" in run_all.miss_line(missed[0])
    assert "failed" in run_all.miss_line(missed[1])


def test_fmt_seconds_units():
    assert run_all.fmt_seconds(0.000215) == "0.215 ms"
    assert run_all.fmt_seconds(0.0048) == "4.80 ms"
    assert run_all.fmt_seconds(0.048) == "48.0 ms"
    assert run_all.fmt_seconds(1.911) == "1.91 s"
    assert run_all.fmt_seconds(None) == "—" and run_all.fmt_seconds(math.nan) == "failed"
