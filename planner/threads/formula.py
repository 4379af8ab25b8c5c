"""The 2-SAT formula of the thread model (paper §5; docs/design.md §3.6).

In the thread model every tile has a hole at each of its three corners. A thread of group ``i``
closes a ±180° crease ``(u, v)`` by passing through the two holes next to ``u`` (or next to ``v``)
of the tiles on either side of it, over the sheet's top for a valley and under it for a mountain;
pulling the thread folds the crease flat. Two creases of one group that are consecutive around
``u`` share the hole of the tile between them, so one thread can close both — provided it can
alternate sides there, i.e. one is a valley and the other a mountain.

This module keeps the ±180° folds of each group and writes the 2-CNF of docs/design.md §3.6 —
variables ``x(u, v, i)`` "group ``i`` closes crease ``(u, v)`` at ``u``", clauses (1) every fold is
closed at an end, (2) two groups never use the same hole pair, (3) consecutive creases around
``u`` never share the hole between them unless one thread of one group can pass it. Holes are
numbered ``3 * tile + k`` for corner ``k`` of ``faces_vertices`` (:func:`hole_topology`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import numpy as np

from ..errors import PlanningError
from ..sheet import Sheet

#: Fold angles the thread model can actuate (degrees, up to this tolerance).
FLAT_FOLD = 180.0
ANGLE_TOL = 1e-6

#: Clause kinds, numbered as in docs/design.md §3.6.
CLOSE_AT_AN_END, ONE_GROUP_PER_HOLE_PAIR, SHARED_HOLE = 1, 2, 3


@dataclass(frozen=True)
class Fold:
    """An angled edge of one group: ``group`` (index into the groups given), hinge ``edge``."""

    group: int
    edge: int
    angle: float


@dataclass(frozen=True)
class ThreadingFormula:
    """The 2-CNF of docs/design.md §3.6 for the ±180° folds of some groups.

    Variable ``2 f + s`` is x(u, v, i) for fold ``f`` (group ``folds_group[f]``, hinge
    ``folds_edge[f]``) closed at end ``s`` of its edge (``u = edges_vertices[e, s]``).
    ``clauses`` (m, 2) are literals (:mod:`planner.twosat`), ``clauses_kind`` (m,) 1–3 and
    ``clauses_hole`` (m,) the shared hole of a kind-3 clause (-1 otherwise).
    """

    folds_group: np.ndarray
    folds_edge: np.ndarray
    folds_angle: np.ndarray
    clauses: np.ndarray
    clauses_kind: np.ndarray
    clauses_hole: np.ndarray
    dropped: tuple[Fold, ...]

    @property
    def num_vars(self) -> int:
        return 2 * len(self.folds_edge)


# ------------------------------------------------------------------- hole topology
@dataclass(frozen=True)
class HoleTopology:
    """Hole ``h = 3 t + k`` sits at corner ``k`` of tile ``t``; arrays cached per sheet size."""

    vertex: np.ndarray  # (3F,) the corner vertex
    cw_edge: np.ndarray  # (3F,) the tile's edge at that corner on the clockwise side
    ccw_edge: np.ndarray  # (3F,) ... on the counter-clockwise side
    edges_ccw_hole: np.ndarray  # (E, 2) hole of the tile ccw of edge e at its end s, -1 if none
    edges_cw_hole: np.ndarray  # (E, 2) hole of the tile cw of edge e at its end s, -1 if none


@lru_cache(maxsize=16)
def hole_topology(nx: int, ny: int) -> HoleTopology:
    """The holes of an ``nx × ny`` sheet and the hinges beside them (cached per size)."""
    s = Sheet(nx, ny)
    fv, fe, ev = s.faces_vertices, s.faces_edges, s.edges_vertices
    vertex = fv.ravel()
    # tile (c0, c1, c2) is ccw, so at corner k the edge to corner k+1 is its clockwise side
    cw_edge = fe.ravel()
    ccw_edge = np.roll(fe, 1, axis=1).ravel()
    h = np.arange(len(vertex))
    ccw_hole = np.full((s.num_edges, 2), -1, dtype=np.int64)
    cw_hole = np.full((s.num_edges, 2), -1, dtype=np.int64)
    ccw_hole[cw_edge, (ev[cw_edge, 1] == vertex).astype(int)] = h
    cw_hole[ccw_edge, (ev[ccw_edge, 1] == vertex).astype(int)] = h
    return HoleTopology(vertex, cw_edge, ccw_edge, ccw_hole, cw_hole)


def _ragged_arange(counts: np.ndarray) -> np.ndarray:
    """Concatenation of ``arange(c)`` for each count."""
    counts = np.asarray(counts, dtype=np.int64)
    total = int(counts.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    starts = np.cumsum(counts) - counts
    return np.arange(total) - np.repeat(starts, counts)


# ---------------------------------------------------------------------- the formula
def _fold_table(sheet: Sheet, groups) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[Fold, ...]]:
    """Validate the groups and split them into kept ±180° folds and dropped other folds."""
    rows = []
    for g, group in enumerate(groups):
        a = np.asarray(list(group), dtype=float).reshape(-1, 2)
        rows.append(np.column_stack([np.full(len(a), g, dtype=float), a]))
    table = np.concatenate(rows) if rows else np.zeros((0, 3))
    group, edge, angle = table[:, 0].astype(np.int64), table[:, 1], table[:, 2]
    bad = np.flatnonzero((edge != np.round(edge)) | (edge < 0) | (edge >= sheet.num_edges))
    if len(bad):
        k = bad[0]
        raise PlanningError(f"edge index {edge[k]:g} is not an edge of the {sheet.nx}×{sheet.ny} sheet", f"group {group[k]}")
    edge = edge.astype(np.int64)
    bad = np.flatnonzero(~np.isfinite(angle) | (np.abs(angle) > FLAT_FOLD + ANGLE_TOL))
    if len(bad):
        k = bad[0]
        raise PlanningError(f"fold angle {angle[k]:g} is outside [-180, 180]", f"group {group[k]}, {sheet.edge_label(edge[k])}")
    folded = angle != 0
    bad = np.flatnonzero(folded & ~sheet.edges_is_hinge[edge])
    if len(bad):
        k = bad[0]
        raise PlanningError("a boundary edge cannot fold", f"group {group[k]}, {sheet.edge_label(edge[k])}")
    group, edge, angle = group[folded], edge[folded], angle[folded]
    # a group folds each hinge to one angle
    order = np.lexsort((angle, edge, group))
    group, edge, angle = group[order], edge[order], angle[order]
    same = (group[1:] == group[:-1]) & (edge[1:] == edge[:-1])
    clash = np.flatnonzero(same & (angle[1:] != angle[:-1]))
    if len(clash):
        k = clash[0]
        raise PlanningError(
            f"listed twice in one group, with angles {angle[k]:g} and {angle[k + 1]:g}",
            f"group {group[k]}, {sheet.edge_label(edge[k])}",
        )
    keep = np.concatenate([[True], ~same]) if len(group) else np.zeros(0, dtype=bool)
    group, edge, angle = group[keep], edge[keep], angle[keep]
    flat = np.abs(np.abs(angle) - FLAT_FOLD) <= ANGLE_TOL
    dropped = tuple(Fold(int(g), int(e), float(a)) for g, e, a in zip(group[~flat], edge[~flat], angle[~flat]))
    group, edge, angle = group[flat], edge[flat], np.sign(angle[flat]) * FLAT_FOLD
    # number folds along the sheet (by their edge's first vertex): the implication graph links
    # folds at nearby vertices, so this keeps the SCC search's memory accesses local
    ev = sheet.edges_vertices
    order = np.lexsort((group, ev[edge, 1], ev[edge, 0]))
    return group[order], edge[order], angle[order], dropped


def threading_formula(sheet: Sheet, groups: Sequence[Sequence[tuple[int, float]]]) -> ThreadingFormula:
    """The 2-CNF whose models are the threadings of these groups (paper §5, docs/design.md §3.6).

    For every kept fold f = (hinge (u, v), group i): (1) ``x(u,v,i) ∨ x(v,u,i)``; (2) for every
    other group j folding the same hinge, ``¬x(u,v,i) ∨ ¬x(u,v,j)`` and the same at v; (3) for
    every fold (u, w) of a group j consecutive to (u, v) around u (the two share the tile between
    them, and its hole at u) ``¬x(u,v,i) ∨ ¬x(u,w,j)`` unless i = j and the two have opposite
    directions (then one thread passes that hole, changing sides). The paper prints the second
    literal of (3) with i; the shared-hole argument needs j. Built vectorised, O(folds).
    """
    group, edge, angle, dropped = _fold_table(sheet, groups)
    holes = hole_topology(sheet.nx, sheet.ny)
    ev = sheet.edges_vertices
    nf = len(edge)
    f = np.arange(nf)

    def lit(fold, end, positive):
        return 4 * fold + 2 * end + (0 if positive else 1)

    # (1) every fold is closed at one of its ends
    c1 = np.stack([lit(f, 0, True), lit(f, 1, True)], axis=1)

    # folds grouped by hinge: folds_by_edge[start[e] : start[e] + count[e]]
    by_edge = np.argsort(edge, kind="stable")
    count = np.bincount(edge, minlength=sheet.num_edges)
    start = np.cumsum(count) - count

    # (2) two groups folding one hinge cannot both close it at the same end (same hole pair)
    pos = np.arange(nf)
    later = start[edge[by_edge]] + count[edge[by_edge]] - 1 - pos  # folds after this one on its hinge
    a = np.repeat(by_edge, later)
    b = by_edge[np.repeat(pos, later) + 1 + _ragged_arange(later)]
    c2 = np.concatenate(
        [np.stack([lit(a, s, False), lit(b, s, False)], axis=1) for s in (0, 1)]
    ).reshape(-1, 2)

    # (3) creases consecutive around u share the hole at u of the tile between them
    e1, e2 = holes.cw_edge, holes.ccw_edge
    n1, n2 = count[e1], count[e2]
    pairs = n1 * n2
    hole = np.repeat(np.arange(len(e1)), pairs)
    k = _ragged_arange(pairs)
    f1 = by_edge[start[e1[hole]] + k // n2[hole]]
    f2 = by_edge[start[e2[hole]] + k % n2[hole]]
    one_thread = (group[f1] == group[f2]) & (angle[f1] != angle[f2])
    hole, f1, f2 = hole[~one_thread], f1[~one_thread], f2[~one_thread]
    u = holes.vertex[hole]
    s1 = (ev[edge[f1], 1] == u).astype(np.int64)
    s2 = (ev[edge[f2], 1] == u).astype(np.int64)
    c3 = np.stack([lit(f1, s1, False), lit(f2, s2, False)], axis=1)

    clauses = np.concatenate([c1, c2, c3]).astype(np.int64).reshape(-1, 2)
    kind = np.repeat(np.array([1, 2, 3], dtype=np.int8), [len(c1), len(c2), len(c3)])
    clause_hole = np.concatenate([np.full(len(c1) + len(c2), -1, dtype=np.int64), hole])
    return ThreadingFormula(group, edge, angle, clauses, kind, clause_hole, dropped)
