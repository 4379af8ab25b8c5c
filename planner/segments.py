"""Straight segments on the box-pleat directions: direction classes and the vectorised merge of
touching collinear pieces into maximal segments.

Shared by the FOLD/SVG grid fitter (:mod:`planner.formats.grid_fit`, which merges the pieces of a
drawn crease before fitting) and the drawings (:mod:`planner.drawings`, which draw the grid and
the creases of large sheets as maximal lines).
"""

from __future__ import annotations

import numpy as np

__all__ = ["AXES", "NORMALS", "direction_class", "merge_collinear", "lattice_runs"]

#: The four box-pleat directions (class 0 horizontal, 1 vertical, 2 along (1, 1), 3 along
#: (1, -1)) and a normal of each.
AXES = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, -1.0]])
NORMALS = np.array([[0.0, 1.0], [1.0, 0.0], [1.0, -1.0], [1.0, 1.0]])


def direction_class(d: np.ndarray, tol: float) -> np.ndarray:
    """0 horizontal, 1 vertical, 2 along (1, 1), 3 along (1, -1), -1 none; ``d`` (N, 2)."""
    ax, ay = np.abs(d[:, 0]), np.abs(d[:, 1])
    out = np.full(len(d), -1)
    out[ay <= tol] = 0
    out[(ax <= tol) & (out < 0)] = 1
    diag = (np.abs(ax - ay) <= 2 * tol) & (out < 0)
    out[diag & (d[:, 0] * d[:, 1] > 0)] = 2
    out[diag & (d[:, 0] * d[:, 1] < 0)] = 3
    return out


def merge_collinear(P, Q, cls, angle, tol):
    """Merge touching collinear pieces of equal angle into maximal segments (vectorised).

    Returns (P, Q, cls, index of one source segment) of the merged segments.
    """
    if not len(P):
        return P.reshape(0, 2), Q.reshape(0, 2), np.zeros(0, int), np.zeros(0, int)
    # column by column, with the direction's components looked up per class: (N, 2) arrays are
    # walked row by row, ten times slower (same values as the (N, 2) products summed)
    dx, dy = AXES[:, 0][cls], AXES[:, 1][cls]
    dd = dx * dx + dy * dy
    px, py, qx, qy = P[:, 0], P[:, 1], Q[:, 0], Q[:, 1]
    t0, t1 = (px * dx + py * dy) / dd, (qx * dx + qy * dy) / dd
    lo, hi = np.minimum(t0, t1), np.maximum(t0, t1)
    offset = px * NORMALS[:, 0][cls] + py * NORMALS[:, 1][cls]
    line = np.round(offset / (4 * tol))
    # Sort by line (class, angle, offset), then along it; a run restarts where the line changes
    # or a piece starts beyond everything before it on the line.
    order = np.lexsort((lo, line, angle, cls))
    c, a, ln, l, h = cls[order], angle[order], line[order], lo[order], hi[order]
    new_line = np.r_[True, (c[1:] != c[:-1]) | (a[1:] != a[:-1]) | (ln[1:] != ln[:-1])]
    group = np.cumsum(new_line) - 1
    span = float(max(np.abs(lo).max(), np.abs(hi).max()) * 2 + 1)
    reach = np.maximum.accumulate(h + group * span) - group * span
    start = new_line | np.r_[True, l[1:] > reach[:-1] + 2 * tol]
    first = np.flatnonzero(start)
    run_lo = l[first]
    run_hi = np.maximum.reduceat(h, first)
    src = order[first]
    dc = AXES[cls[src]]
    base = P[src] - t0[src, None] * dc  # the line's point at parameter 0
    return base + run_lo[:, None] * dc, base + run_hi[:, None] * dc, cls[src], src


def lattice_runs(P, Q, label=None):
    """Unit lattice segments ``P[k]``–``Q[k]`` (N, 2; integer coordinates along the four
    directions) merged into maximal straight runs of equal ``label`` (N,; default all equal):
    :func:`merge_collinear` with a tolerance that separates lattice lines and unit gaps.

    Returns (P, Q, index of one source segment) of the runs, ordered by direction, label, line and
    position along it.
    """
    P = np.asarray(P, float).reshape(-1, 2)
    Q = np.asarray(Q, float).reshape(-1, 2)
    lab = np.zeros(len(P)) if label is None else np.asarray(label, float)
    cls = direction_class(Q - P, 0.25)
    mp, mq, _, src = merge_collinear(P, Q, cls, lab, 0.25)
    return mp, mq, src
