"""Grid fitting: segments in file coordinates onto the coarsest box-pleat grid (docs/design.md §1, §4).

The FOLD and SVG readers are tested end to end in test_fold.py and test_svg.py; these tests call
the fit directly on segments.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.design import Design
from planner.errors import DesignError, FormatError
from planner.formats.grid_fit import design_from_fit, fit_box_pleat_grid

SQUARE = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], float)


def border(pts=SQUARE):
    return pts, np.roll(pts, -1, axis=0)


def fit(creases, angles, pts=SQUARE, **kw):
    """Fit the rectangle ``pts``'s border plus ``creases`` [(p, q), …]; returns (fit, design)."""
    bp, bq = border(pts)
    P = np.concatenate([bp, np.array([c[0] for c in creases], float).reshape(-1, 2)])
    Q = np.concatenate([bq, np.array([c[1] for c in creases], float).reshape(-1, 2)])
    a = np.r_[np.zeros(len(bp)), angles]
    b = np.r_[np.ones(len(bp), bool), np.zeros(len(creases), bool)]
    labels = lambda k: f"segment {k}"  # noqa: E731
    g = fit_box_pleat_grid(P, Q, a, b, labels, "t", **kw)
    return g, design_from_fit(g, a, labels, "t", "", "t")


def test_a_diagonal_of_the_wrong_parity_doubles_the_grid():
    # "\" across a unit square is not on the 1 × 1 grid's "/" diagonal: the fit picks 2 × 2.
    g, d = fit([((2, 0), (0, 2))], [180.0])
    assert (g.sheet.nx, g.sheet.ny) == (2, 2) and np.allclose(g.unit, [1, 1]) and not g.stretched
    s = d.sheet
    assert {tuple(map(tuple, s.edge_name(e))) for e in d.creases} == {((0, 2), (1, 1)), ((1, 1), (2, 0))}


def test_origin_unit_and_lattice_coordinates():
    pts = np.array([[10, -4], [16, -4], [16, 0], [10, 0]], float)  # 6 × 4 at (10, -4)
    g, d = fit([((12, -4), (12, 0))], [-90.0], pts)
    assert (g.sheet.nx, g.sheet.ny) == (3, 2)
    assert np.allclose(g.origin, [10, -4]) and np.allclose(g.unit, [2, 2])
    assert np.allclose(g.to_lattice([[12, -2]]), [[1, 1]])
    assert d.fold_angles[d.sheet.edge_at((1, 0), (1, 1))] == -90


def test_collinear_pieces_and_a_long_segment_cover_their_hinges():
    pts = np.array([[0, 0], [4, 0], [4, 2], [0, 2]], float)
    g, d = fit([((0, 1), (1.5, 1)), ((1.5, 1), (4, 1)), ((2, 1), (2, 2))], [90.0, 90.0, -45.0], pts)
    s = d.sheet
    assert (s.nx, s.ny) == (4, 2)
    assert all(d.fold_angles[s.edge_at((i, 1), (i + 1, 1))] == 90 for i in range(4))
    assert d.fold_angles[s.edge_at((2, 1), (2, 2))] == -45 and len(d.creases) == 5
    # a hinge split at x = 1.5 goes to the piece holding its probe point (0.382 along): one owner each
    assert [len(h) for h in g.segment_hinges[4:]] == [2, 2, 1]


@settings(max_examples=30, deadline=None)
@given(st.floats(0.01, 100), st.floats(-100, 100), st.floats(-100, 100))
def test_noise_of_three_decimals_is_absorbed(scale, bx, by):
    pts = np.round(SQUARE * scale + [bx, by], 3)
    crease = np.round(np.array([[1, 0], [1, 2]]) * scale + [bx, by], 3)
    # 3 decimals of a tiny sheet are no longer noise: rounding moves a difference by up to 1e-3,
    # the tolerance is 2e-3 of the 2·scale side (e.g. scale 0.0625: 0.0625 → 0.062 is a misfit)
    if scale < 0.25:
        return
    g, d = fit([tuple(crease)], [90.0], pts)
    assert (g.sheet.nx, g.sheet.ny) == (2, 2)
    assert d.fold_angles[d.sheet.edge_at((1, 0), (1, 1))] == 90


def test_axis_parallel_creases_on_non_square_cells_are_stretched():
    pts = np.array([[0, 0], [300, 0], [300, 200.3], [0, 200.3]], float)  # no square grid up to 256
    g, d = fit([((100, 0), (100, 200.3)), ((0, 100.15), (300, 100.15))], [90.0, -90.0], pts)
    assert g.stretched and (g.sheet.nx, g.sheet.ny) == (3, 2)
    assert np.allclose(g.unit, [100, 100.15])
    assert "stretched to unit squares" in d.description


@pytest.mark.parametrize(
    "creases, angles, pts, fragment",
    [
        ([((0, 0), (2, 2 * np.tan(np.pi / 8)))], [90.0], SQUARE, "creases at 22.5° are not on any box-pleat grid"),
        ([((1, 0), (1, 3))], [90.0], SQUARE, "segment 4 ends at (1, 3), outside the sheet"),
        ([((200 / np.pi, 0), (200 / np.pi, 200))], [90.0], 100 * SQUARE, "do not lie on any box-pleat grid"),
    ],
)
def test_no_grid_fits_is_a_located_format_error(creases, angles, pts, fragment):
    with pytest.raises(FormatError) as info:
        fit(creases, angles, pts)
    assert str(info.value).startswith("t: ") and fragment in str(info.value), str(info.value)


def test_segments_that_disagree_on_a_hinge_are_refused():
    with pytest.raises(DesignError, match="inconsistent angles"):
        fit([((1, 0), (1, 2)), ((1, 1), (1, 2))], [90.0, -90.0])


def test_a_fitted_design_is_a_design():
    _, d = fit([((0, 1), (2, 1))], [120.0])
    assert isinstance(d, Design) and d.name == "t" and d.root is None


# ------------------------------------------------------------------- the probe fast path
def _random_segments(rng, n, scale, offset, noise, diag_bad=False):
    """A random box-pleat crease set on an n × n grid, in file units (scale, offset, noise)."""
    from planner.sheet import sheet_for

    s = sheet_for(n, n)
    h = rng.choice(s.hinges, max(1, len(s.hinges) // 4), replace=False)
    c = s.vertices_coords[s.edges_vertices[h]].astype(float)
    bp, bq = border(np.array([[0, 0], [n, 0], [n, n], [0, n]], float))
    P = np.concatenate([bp, c[:, 0]]) * scale + offset
    Q = np.concatenate([bq, c[:, 1]]) * scale + offset
    P[4:] += rng.uniform(-noise, noise, P[4:].shape)  # noisy crease ends, a clean border
    Q[4:] += rng.uniform(-noise, noise, Q[4:].shape)
    a = np.r_[np.zeros(4), rng.choice([-180.0, -90.0, 90.0, 180.0], len(h))]
    b = np.r_[np.ones(4, bool), np.zeros(len(h), bool)]
    return P, Q, a, b


@settings(max_examples=25, deadline=None)
@given(st.integers(4, 40), st.floats(0.05, 30.0), st.floats(-50, 50), st.sampled_from([0.0, 2e-4]), st.integers(0, 2**32 - 1))
def test_probe_fast_path_fits_exactly_as_the_full_loop(n, scale, offset, noise, seed):
    import planner.formats.grid_fit as gf

    rng = np.random.default_rng(seed)
    P, Q, a, b = _random_segments(rng, n, scale, offset, noise * scale)
    labels = lambda k: f"segment {k}"  # noqa: E731

    def outcome():
        try:
            return fit_box_pleat_grid(P, Q, a, b, labels, "t")
        except FormatError as e:
            return str(e)

    fast = outcome()
    old = gf.PROBE_POINTS
    try:
        gf.PROBE_POINTS = 10**9  # the fast path is off: every candidate unit runs the block loop
        slow = outcome()
    finally:
        gf.PROBE_POINTS = old
    if isinstance(fast, str) or isinstance(slow, str):
        assert fast == slow
        return
    assert fast.sheet == slow.sheet and np.array_equal(fast.unit, slow.unit) and fast.tolerance == slow.tolerance
    assert all(np.array_equal(x, y) for x, y in zip(fast.segment_hinges, slow.segment_hinges))


def test_probe_fast_path_keeps_the_failure_message():
    import planner.formats.grid_fit as gf

    rng = np.random.default_rng(3)
    P, Q, a, b = _random_segments(rng, 30, 1.0, 0.0, 0.0)
    P[-1] += 0.37  # one crease end off every grid
    labels = lambda k: f"segment {k}"  # noqa: E731
    msgs = []
    for probe in (gf.PROBE_POINTS, 10**9):
        old, gf.PROBE_POINTS = gf.PROBE_POINTS, probe
        try:
            with pytest.raises(FormatError) as e:
                fit_box_pleat_grid(P, Q, a, b, labels, "t")
            msgs.append(str(e.value))
        finally:
            gf.PROBE_POINTS = old
    assert msgs[0] == msgs[1]
