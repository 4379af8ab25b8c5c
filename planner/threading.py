"""Threading planner and thread-actuator placement (paper §5, Theorems 2–4; docs/design.md §3.6–3.7).

In the thread model every tile has a hole at each of its three corners. A thread of group ``i``
closes a ±180° crease ``(u, v)`` by passing through the two holes next to ``u`` (or next to ``v``)
of the tiles on either side of it, over the sheet's top for a valley and under it for a mountain;
pulling the thread folds the crease flat. Two creases of one group that are consecutive around
``u`` share the hole of the tile between them, so one thread can close both — provided it can
alternate sides there, i.e. one is a valley and the other a mountain.

The planner keeps the ±180° folds of each group, writes the 2-CNF of §3.6 — variables
``x(u, v, i)`` "group ``i`` closes crease ``(u, v)`` at ``u``", clauses (1) every fold is closed at
an end, (2) two groups never use the same hole pair, (3) consecutive creases around ``u`` never
share the hole between them unless one thread of one group can pass it — solves it in linear time
(:mod:`planner.twosat`), reads the threads off the true literals and places one thread actuator per
thread (Theorem 4). Holes are numbered ``3 * tile + k`` for corner ``k`` of ``faces_vertices``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import Sequence

import numpy as np

from .errors import PlanningError
from .sheet import Sheet
from .twosat import Implication, solve_2sat

#: Fold angles the thread model can actuate (degrees, up to this tolerance).
FLAT_FOLD = 180.0
ANGLE_TOL = 1e-6

#: Clause kinds, numbered as in docs/design.md §3.6.
CLOSE_AT_AN_END, ONE_GROUP_PER_HOLE_PAIR, SHARED_HOLE = 1, 2, 3


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class Fold:
    """An angled edge of one group: ``group`` (index into the groups given), hinge ``edge``."""

    group: int
    edge: int
    angle: float


@dataclass(frozen=True)
class Thread:
    """One thread: a run of creases of one group consecutive (ccw) around ``vertex``.

    ``holes`` (hole indices ``3 * tile + corner``) are in counter-clockwise order around the
    vertex; ``crosses[k]`` is the hinge between ``holes[k]`` and ``holes[k + 1]`` and ``sides[k]``
    is ``"top"`` (valley) or ``"bottom"`` (mountain). A ``closed`` thread loops all the way round
    the vertex; its first hole is repeated at the end.
    """

    id: int
    group: int
    vertex: int
    holes: tuple[int, ...]
    crosses: tuple[int, ...]
    sides: tuple[str, ...]
    closed: bool = False


@dataclass(frozen=True)
class ThreadActuator:
    """The actuator pulling ``thread``: on ``tile``, along its tile edge ``edge`` (Theorem 4)."""

    thread: int
    tile: int
    edge: int


@dataclass(frozen=True, eq=False)
class Threading:
    """A threading of a sheet for some groups (paper §5), struct-of-arrays.

    ``folds_*`` (F,) are the ±180° angled edges kept, ``folds_end`` (F,) the end (0 or 1 of
    ``edges_vertices``) at which each is closed. Threads are stored flat: thread ``t`` crosses
    ``crosses_edge[crosses_start[t]:crosses_start[t+1]]`` and passes
    ``holes[crosses_start[t] + t : crosses_start[t+1] + t + 1]``. ``group_ids`` name the groups in
    output. ``.threads``, ``.actuators`` and ``.dropped`` give the same data as small records.
    """

    sheet: Sheet
    group_ids: tuple
    folds_group: np.ndarray
    folds_edge: np.ndarray
    folds_angle: np.ndarray
    folds_end: np.ndarray
    threads_group: np.ndarray
    threads_vertex: np.ndarray
    threads_closed: np.ndarray
    crosses_start: np.ndarray
    crosses_edge: np.ndarray
    crosses_fold: np.ndarray
    holes: np.ndarray
    actuators_tile: np.ndarray
    actuators_edge: np.ndarray
    dropped: tuple[Fold, ...]

    @property
    def num_threads(self) -> int:
        return len(self.threads_group)

    @cached_property
    def threads(self) -> tuple[Thread, ...]:
        start = self.crosses_start.tolist()
        edges = self.crosses_edge.tolist()
        sides = np.where(self.folds_angle[self.crosses_fold] > 0, "top", "bottom").tolist()
        holes = self.holes.tolist()
        out = []
        for t, (g, v, closed) in enumerate(
            zip(self.threads_group.tolist(), self.threads_vertex.tolist(), self.threads_closed.tolist())
        ):
            a, b = start[t], start[t + 1]
            out.append(Thread(t, g, v, tuple(holes[a + t : b + t + 1]), tuple(edges[a:b]), tuple(sides[a:b]), closed))
        return tuple(out)

    @cached_property
    def actuators(self) -> tuple[ThreadActuator, ...]:
        return tuple(
            ThreadActuator(t, tile, edge)
            for t, (tile, edge) in enumerate(zip(self.actuators_tile.tolist(), self.actuators_edge.tolist()))
        )

    # ------------------------------------------------------------------ output
    def to_json(self) -> dict:
        """``{"threads": [...], "actuators": [...], "dropped": [...]}`` (plan.json, docs/design.md §4)."""
        s = self.sheet
        c = s.vertices_coords.tolist()
        tiles = np.sort(s.faces_vertices, axis=1)  # vertex order = lexicographic lattice order
        tile_names = [[c[a], c[b], c[d]] for a, b, d in tiles.tolist()]
        corner = s.faces_vertices.ravel().tolist()
        names = s.vertices_coords[s.edges_vertices].tolist()  # (E, 2, 2) hinge names
        threads = []
        for t in self.threads:
            threads.append(
                {
                    "id": t.id,
                    "group": self.group_ids[t.group],
                    "vertex": c[t.vertex],
                    "holes": [{"tile": tile_names[h // 3], "corner": c[corner[h]]} for h in t.holes],
                    "crosses": [{"hinge": names[e], "side": side} for e, side in zip(t.crosses, t.sides)],
                    "closed": t.closed,
                }
            )
        actuators = [
            {"thread": a.thread, "tile": tile_names[a.tile], "edge": names[a.edge]} for a in self.actuators
        ]
        dropped = [{"group": self.group_ids[d.group], "hinge": s.edge_name(d.edge), "angle": d.angle} for d in self.dropped]
        return {"threads": threads, "actuators": actuators, "dropped": dropped}

    def svg(self, scale: float | None = None) -> str:
        """An SVG drawing: grid, creases, holes, thread routes (top solid, bottom dashed), actuators."""
        return _svg(self, scale)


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
class _Holes:
    """Hole ``h = 3 t + k`` sits at corner ``k`` of tile ``t``; arrays cached per sheet size."""

    vertex: np.ndarray  # (3F,) the corner vertex
    cw_edge: np.ndarray  # (3F,) the tile's edge at that corner on the clockwise side
    ccw_edge: np.ndarray  # (3F,) ... on the counter-clockwise side
    edges_ccw_hole: np.ndarray  # (E, 2) hole of the tile ccw of edge e at its end s, -1 if none
    edges_cw_hole: np.ndarray  # (E, 2) hole of the tile cw of edge e at its end s, -1 if none


@lru_cache(maxsize=16)
def _holes(nx: int, ny: int) -> _Holes:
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
    return _Holes(vertex, cw_edge, ccw_edge, ccw_hole, cw_hole)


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
    holes = _holes(sheet.nx, sheet.ny)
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


# ------------------------------------------------------------------ the planner
def threading(
    sheet: Sheet,
    groups: Sequence[Sequence[tuple[int, float]]],
    *,
    group_ids: Sequence | None = None,
) -> Threading:
    """Thread the ±180° folds of ``groups`` and place the thread actuators (paper §5, Thms 2–4).

    ``groups[i]`` lists ``(edge index, fold angle in degrees)``; a hinge may be in several groups.
    ±90° (and any other non-flat) folds cannot be made by a thread; they are returned in
    ``.dropped``. The formula of :func:`threading_formula` is solved in linear time
    (Aspvall–Plass–Tarjan); a fold whose literals are both true is closed at the end where it
    joins more creases of its thread, and a fold closed alone is moved to its other end when it
    may and joins a run there (fewer threads, fewer actuators). A run of closed creases of one
    group consecutive around a vertex is one thread (Theorem 2). Each thread gets one actuator
    at its clockwise end hole, at corner u of tile (u, v, w), along that tile's clockwise-next
    edge (u, v) (Theorem 4); since a hole is the clockwise end of at most one thread and holes
    map one-to-one onto tile edges this way, no tile edge carries two actuators. Theorem 3: a
    single crease pattern whose folds are all ±180° is always threadable, whatever its division
    into groups, as long as each hinge is in one group.

    ``group_ids`` name the groups in output and messages (default: their indices).
    Raises :class:`PlanningError` "no threading exists" naming the creases and holes of an
    implication cycle ``x → … → ¬x → … → x`` when the formula is unsatisfiable. O(folds).
    """
    group_ids = tuple(range(len(groups))) if group_ids is None else tuple(
        g.item() if isinstance(g, np.generic) else g for g in group_ids  # plain values for JSON
    )
    if len(group_ids) != len(groups):
        raise PlanningError(f"{len(group_ids)} group ids for {len(groups)} groups")
    formula = threading_formula(sheet, groups)
    nf = len(formula.folds_edge)
    solution = solve_2sat(formula.num_vars, formula.clauses)
    if not solution.satisfiable:
        raise _no_threading(sheet, formula, solution.cycle, group_ids)
    closed_at = solution.assignment.reshape(nf, 2)
    end = _choose_ends(sheet, formula, closed_at)
    end = _merge_threads(sheet, formula, end)
    return _threads(sheet, formula, end, group_ids)


def _fold_lookup(sheet: Sheet, group: np.ndarray, edge: np.ndarray):
    """Vectorised map (group, edge) -> fold index, -1 where the group does not fold the edge."""
    keys = group * sheet.num_edges + edge
    order = np.argsort(keys)
    sorted_keys = keys[order]

    def find(g, e):
        q = np.asarray(g) * sheet.num_edges + np.asarray(e)
        if len(sorted_keys) == 0:
            return np.full(q.shape, -1, dtype=np.int64)
        p = np.clip(np.searchsorted(sorted_keys, q), 0, len(sorted_keys) - 1)
        return np.where(sorted_keys[p] == q, order[p], -1)

    return find


def _neighbours(sheet, formula, find, closed_at, end):
    """For each fold closed at ``end``: the fold of its group linked through its ccw / cw hole.

    Linked = the next crease around the vertex on that side, of the same group, of the opposite
    direction, and closed at this vertex too; -1 where there is none.
    """
    holes = _holes(sheet.nx, sheet.ny)
    ev = sheet.edges_vertices
    g, e, ang = formula.folds_group, formula.folds_edge, formula.folds_angle
    out = []
    for hole_of, other_edge in ((holes.edges_ccw_hole, holes.ccw_edge), (holes.edges_cw_hole, holes.cw_edge)):
        h = hole_of[e, end]
        e2 = other_edge[h]
        f2 = find(g, e2)
        u = ev[e, end]
        ok = f2 >= 0
        f2c = np.where(ok, f2, 0)
        end2 = (ev[e[f2c], 1] == u).astype(np.int64)
        ok &= (ang[f2c] != ang) & closed_at[f2c, end2] & (e[f2c] != e)
        out.append(np.where(ok, f2, -1))
    return out


def _choose_ends(sheet, formula, closed_at: np.ndarray) -> np.ndarray:
    """One end per fold. Where the model closes a fold at both ends, keep the better-linked end.

    Dropping a true literal keeps every clause (only clause (1) has positive literals, and the
    other end still satisfies it), so any choice is a threading; keeping the end with more linked
    neighbours avoids splitting threads.
    """
    nf = len(formula.folds_edge)
    find = _fold_lookup(sheet, formula.folds_group, formula.folds_edge)
    links = []
    for s in (0, 1):
        ccw, cw = _neighbours(sheet, formula, find, closed_at, np.full(nf, s))
        links.append((ccw >= 0).astype(int) + (cw >= 0))
    end = np.where(closed_at[:, 0], 0, 1)
    both = closed_at[:, 0] & closed_at[:, 1]
    end[both & (links[1] > links[0])] = 1
    return end


def _merge_threads(sheet, formula, end: np.ndarray, max_passes: int = 8) -> np.ndarray:
    """Move folds to their other end where that stays a threading and leaves fewer threads.

    Beyond the paper (which counts whatever threads the 2-SAT model gives): every thread costs an
    actuator (Theorem 4), so a fold closed alone at one end is moved to the other end when no
    clause (2)/(3) forbids it there and it joins a run of its group (or a move merges two runs).
    Each accepted move lowers the thread count, so this terminates; a pass is O(folds).
    """
    nf = len(formula.folds_edge)
    if nf == 0:
        return end
    # conflicts between closing choices (variable 2 f + s), from the negative clauses (2) and (3)
    neg = formula.clauses[formula.clauses_kind != CLOSE_AT_AN_END] >> 1
    a, b = np.concatenate([neg[:, 0], neg[:, 1]]), np.concatenate([neg[:, 1], neg[:, 0]])
    order = np.argsort(a, kind="stable")
    ptr = np.zeros(2 * nf + 1, dtype=np.int64)
    np.cumsum(np.bincount(a, minlength=2 * nf), out=ptr[1:])
    conflicts, ptr = b[order].tolist(), ptr.tolist()
    # the fold a thread of this group could pass on to, through each hole beside (f, s)
    find = _fold_lookup(sheet, formula.folds_group, formula.folds_edge)
    everywhere = np.ones((nf, 2), dtype=bool)
    partners = []
    for s in (0, 1):
        at = np.full(nf, s)
        ccw, cw = _neighbours(sheet, formula, find, everywhere, at)
        ev = sheet.edges_vertices
        u = ev[formula.folds_edge, s]
        for nb in (ccw, cw):
            nbc = np.where(nb >= 0, nb, 0)
            var = 2 * nbc + (ev[formula.folds_edge[nbc], 1] == u)
            partners.append(np.where(nb >= 0, var, -1))
    # partner[v] = (ccw partner var, cw partner var) of variable v = 2 f + s
    pccw = np.stack([partners[0], partners[2]], axis=1).ravel().tolist()
    pcw = np.stack([partners[1], partners[3]], axis=1).ravel().tolist()
    on = [False] * (2 * nf)
    end = end.copy()
    for f, s_ in enumerate(end.tolist()):
        on[2 * f + s_] = True

    def links(v):
        x, y = pccw[v], pcw[v]
        return (x >= 0 and on[x]) + (y >= 0 and on[y])

    cost_out = (-1, 0, 1)  # threads gained by removing a fold with 0, 1, 2 links
    for _ in range(max_passes):
        moved = False
        for f in range(nf):
            old = 2 * f + int(end[f])
            new = old ^ 1
            gain = cost_out[links(old)] + 1 - links(new)
            if gain >= 0:
                continue
            if any(on[w] for w in conflicts[ptr[new] : ptr[new + 1]]):
                continue
            on[old], on[new] = False, True
            end[f] ^= 1
            moved = True
        if not moved:
            break
    return end


def _threads(sheet: Sheet, formula: ThreadingFormula, end: np.ndarray, group_ids: tuple) -> Threading:
    """Read threads off the chosen ends and place one actuator per thread (Theorems 2 and 4)."""
    holes = _holes(sheet.nx, sheet.ny)
    ev = sheet.edges_vertices
    g, e = formula.folds_group, formula.folds_edge
    nf = len(e)
    closed_at = np.zeros((nf, 2), dtype=bool)
    closed_at[np.arange(nf), end] = True
    find = _fold_lookup(sheet, g, e)
    succ, pred = _neighbours(sheet, formula, find, closed_at, end)
    vertex = ev[e, end]
    first_hole = holes.edges_cw_hole[e, end]
    last_hole = holes.edges_ccw_hole[e, end]

    # open threads: walk successors from every fold without a predecessor (runs are ≤ 8 long)
    starts = np.flatnonzero(pred < 0)
    starts = starts[np.lexsort((first_hole[starts], vertex[starts], g[starts]))]
    run_thread, run_pos, run_fold = [], [], []
    cur, alive, step = starts, np.arange(len(starts)), 0
    while len(cur):
        run_thread.append(alive)
        run_pos.append(np.full(len(cur), step))
        run_fold.append(cur)
        nxt = succ[cur]
        keep = nxt >= 0
        cur, alive, step = nxt[keep], alive[keep], step + 1
    n_open = len(starts)
    thread_of = np.concatenate(run_thread) if run_thread else np.zeros(0, dtype=np.int64)
    pos_of = np.concatenate(run_pos) if run_pos else np.zeros(0, dtype=np.int64)
    fold_of = np.concatenate(run_fold) if run_fold else np.zeros(0, dtype=np.int64)

    # closed threads: cycles of successors all the way round a vertex (no fold without predecessor)
    seen = np.zeros(nf, dtype=bool)
    seen[fold_of] = True
    cycles = []
    for f in np.flatnonzero(~seen).tolist():
        if seen[f]:
            continue
        cycle = [f]
        seen[f] = True
        nxt = int(succ[f])
        while nxt != f:
            cycle.append(nxt)
            seen[nxt] = True
            nxt = int(succ[nxt])
        cycles.append(cycle)
    if cycles:
        thread_of = np.concatenate([thread_of] + [np.full(len(c), n_open + k) for k, c in enumerate(cycles)])
        pos_of = np.concatenate([pos_of] + [np.arange(len(c)) for c in cycles])
        fold_of = np.concatenate([fold_of] + [np.asarray(c, dtype=np.int64) for c in cycles])

    order = np.lexsort((pos_of, thread_of))
    thread_of, fold_of = thread_of[order], fold_of[order]
    nt = n_open + len(cycles)
    length = np.bincount(thread_of, minlength=nt)
    crosses_start = np.concatenate([[0], np.cumsum(length)]).astype(np.int64)
    firsts = fold_of[crosses_start[:-1]]
    # holes of thread t: the cw hole of its first crease, then the ccw hole of every crease
    hole_list = np.empty(len(fold_of) + nt, dtype=np.int64)
    slot = np.arange(len(fold_of)) + thread_of + 1
    hole_list[slot] = last_hole[fold_of]
    hole_list[crosses_start[:-1] + np.arange(nt)] = first_hole[firsts]

    # Theorem 4: actuator at the first hole (corner u of tile (u, v, w)) along tile edge (u, v)
    h0 = first_hole[firsts]
    actuators_tile = h0 // 3
    actuators_edge = holes.cw_edge[h0]
    closed = np.zeros(nt, dtype=bool)
    closed[n_open:] = True
    return Threading(
        sheet=sheet,
        group_ids=group_ids,
        folds_group=formula.folds_group,
        folds_edge=formula.folds_edge,
        folds_angle=formula.folds_angle,
        folds_end=end,
        threads_group=g[firsts],
        threads_vertex=vertex[firsts],
        threads_closed=closed,
        crosses_start=crosses_start,
        crosses_edge=e[fold_of],
        crosses_fold=fold_of,
        holes=hole_list,
        actuators_tile=actuators_tile,
        actuators_edge=actuators_edge,
        dropped=formula.dropped,
    )


# ------------------------------------------------------------- unsatisfiable case
@dataclass(frozen=True)
class ThreadingConflict:
    """Why no threading exists: the creases (hinge name, group id) and holes (tile corners,
    corner) on an implication cycle, and the cycle's steps in words."""

    creases: tuple
    holes: tuple
    steps: tuple[str, ...]


class NoThreadingError(PlanningError):
    """No threading exists; ``.conflict`` is the :class:`ThreadingConflict` evidence."""

    def __init__(self, message: str, where: str | None, conflict: ThreadingConflict):
        super().__init__(message, where)
        self.conflict = conflict


def _no_threading(sheet, formula, cycle: tuple[Implication, ...], group_ids) -> NoThreadingError:
    c = sheet.vertices_coords
    ev = sheet.edges_vertices

    def pt(v):
        return f"({c[v][0]},{c[v][1]})"

    def crease(f):
        a, b = ev[formula.folds_edge[f]]
        kind = "valley" if formula.folds_angle[f] > 0 else "mountain"
        return f"{kind} {pt(a)}-{pt(b)} of group {group_ids[formula.folds_group[f]]}"

    def tile_name(t):
        return "tile " + "".join(pt(v) for v in sorted(sheet.faces_vertices[t].tolist()))

    def decode(lit):
        var = lit >> 1
        f, s = var >> 1, var & 1
        return int(f), int(s), not (lit & 1)

    creases, holes_named, steps = [], [], []
    for step in cycle:
        fa, sa, pa = decode(step.source)
        fb, sb, pb = decode(step.target)
        ua, ub = ev[formula.folds_edge[fa], sa], ev[formula.folds_edge[fb], sb]
        kind = formula.clauses_kind[step.clause]
        for f in (fa, fb):
            name = (sheet.edge_name(formula.folds_edge[f]), group_ids[formula.folds_group[f]])
            if name not in creases:
                creases.append(name)
        if kind == CLOSE_AT_AN_END:
            steps.append(f"if the {crease(fa)} is not closed at {pt(ua)} it must be closed at {pt(ub)}")
        elif kind == ONE_GROUP_PER_HOLE_PAIR:
            for t in sheet.edges_faces[formula.folds_edge[fa]].tolist():
                named = ([[int(x) for x in c[v]] for v in sorted(sheet.faces_vertices[t].tolist())], c[ua].tolist())
                if named not in holes_named:
                    holes_named.append(named)
            steps.append(
                f"closing the {crease(fa)} at {pt(ua)} takes both holes at {pt(ua)} beside it, "
                f"so group {group_ids[formula.folds_group[fb]]} cannot close that hinge there"
            )
        else:
            h = int(formula.clauses_hole[step.clause])
            hole = (tile_name(h // 3), pt(ua))
            named = ([[int(x) for x in c[v]] for v in sorted(sheet.faces_vertices[h // 3].tolist())], c[ua].tolist())
            if named not in holes_named:
                holes_named.append(named)
            why = " (one thread cannot pass a hole between two folds of one direction)"
            why = why if formula.folds_group[fa] == formula.folds_group[fb] else ""
            steps.append(
                f"closing the {crease(fa)} at {pt(ua)} uses the hole of {hole[0]} at {hole[1]}, "
                f"so the {crease(fb)} cannot be closed at {pt(ub)}{why}"
            )
    f0, s0, _ = decode(cycle[0].source)
    u0, v0 = ev[formula.folds_edge[f0], s0], ev[formula.folds_edge[f0], 1 - s0]
    where = f"{sheet.edge_label(formula.folds_edge[f0])} of group {group_ids[formula.folds_group[f0]]}"
    crease_text = ", ".join(f"({a[0]},{a[1]})-({b[0]},{b[1]}) [group {g}]" for (a, b), g in creases)
    hole_text = ", ".join(
        "tile " + "".join(f"({p[0]},{p[1]})" for p in t) + f" at ({v[0]},{v[1]})" for t, v in holes_named
    )
    half = next(k for k, step in enumerate(cycle) if step.target == cycle[0].source ^ 1) + 1
    message = (
        f"no threading exists: creases in conflict: {crease_text}"
        + (f"; holes in conflict: {hole_text}" if hole_text else "")
        + f". The {crease(f0)} can be closed neither at {pt(u0)} ("
        + ", then ".join(steps[:half])
        + f") nor at {pt(v0)} ("
        + ", then ".join(steps[half:])
        + ")"
    )
    conflict = ThreadingConflict(tuple(creases), tuple(holes_named), tuple(steps))
    return NoThreadingError(message, where, conflict)


# ---------------------------------------------------------------- validation
def validate_threading(sheet: Sheet, groups, threading_result, *, group_ids: Sequence | None = None) -> list[str]:
    """Check a threading from the definitions alone (paper §5); returns the problems found.

    Independent of the construction: it reads the lattice-named ``to_json()`` output and checks
    that every hole is a real tile corner at the thread's vertex and is used by at most one thread;
    consecutive holes of a thread are the two tiles of the hinge it crosses there; every ±180° fold
    of every group is crossed exactly once, by a thread of its group, on top for a valley and
    underneath for a mountain, and by no thread of another group; crossings alternate sides along a
    thread; each thread has exactly one actuator, at an end hole along the tile's clockwise-next
    edge from that corner; no tile edge carries two actuators; the non-flat folds are reported.
    """
    data = threading_result.to_json() if hasattr(threading_result, "to_json") else threading_result
    ids = list(range(len(groups))) if group_ids is None else list(group_ids)
    problems: list[str] = []

    def key(p):
        return tuple(int(x) for x in p)

    coords = sheet.vertices_coords.tolist()
    tiles = {tuple(sorted(key(coords[v]) for v in f)) for f in sheet.faces_vertices.tolist()}
    edge_names = [(tuple(a), tuple(b)) for a, b in sheet.vertices_coords[sheet.edges_vertices].tolist()]
    interior = {edge_names[e] for e in np.flatnonzero(sheet.edges_is_hinge).tolist()}

    flat, other = {}, set()
    for gi, group in zip(ids, groups):
        for e, a in group:
            a = float(a)
            hinge = edge_names[int(e)]
            if abs(abs(a) - 180.0) <= 1e-6:
                flat[(gi, hinge)] = "top" if a > 0 else "bottom"
            elif a != 0:
                other.add((gi, hinge, a))

    owner: dict = {}
    crossed: dict = {}
    thread_ends: dict = {}
    for t in data["threads"]:
        tid, gi, vertex = t["id"], t["group"], key(t["vertex"])
        holes = [(tuple(sorted(key(p) for p in h["tile"])), key(h["corner"])) for h in t["holes"]]
        crosses = t["crosses"]
        closed = bool(t.get("closed", False))
        label = f"thread {tid}"
        if len(crosses) < 1 or len(holes) != len(crosses) + 1:
            problems.append(f"{label}: {len(holes)} holes for {len(crosses)} crossings")
            continue
        for tile, corner in holes:
            if tile not in tiles:
                problems.append(f"{label}: {tile} is not a tile")
            elif corner not in tile:
                problems.append(f"{label}: {corner} is not a corner of {tile}")
            if corner != vertex:
                problems.append(f"{label}: hole at {corner} but the thread is around {vertex}")
        distinct = holes[:-1] if closed else holes
        if closed and holes[0] != holes[-1]:
            problems.append(f"{label}: closed thread does not return to its first hole")
        if len(set(distinct)) != len(distinct):
            problems.append(f"{label}: passes a hole twice")
        for h in set(distinct):
            if h in owner:
                problems.append(f"hole {h} used by threads {owner[h]} and {tid}")
            owner[h] = tid
        sides = []
        for k, c in enumerate(crosses):
            (a, b) = (key(c["hinge"][0]), key(c["hinge"][1]))
            hinge = (a, b)
            sides.append(c["side"])
            if a > b:
                problems.append(f"{label}: hinge {hinge} not named with sorted endpoints")
                hinge = (b, a)
            if hinge not in interior:
                problems.append(f"{label}: {hinge} is not a hinge")
            if vertex not in hinge:
                problems.append(f"{label}: crosses {hinge} away from its vertex {vertex}")
            t0, t1 = holes[k][0], holes[k + 1][0]
            if t0 == t1 or not (set(hinge) <= set(t0) and set(hinge) <= set(t1)):
                problems.append(f"{label}: {hinge} is not the hinge between holes {k} and {k + 1}")
            want = flat.get((gi, hinge))
            if want is None:
                problems.append(f"{label}: group {gi} does not fold {hinge} to ±180°")
            elif c["side"] != want:
                problems.append(f"{label}: crosses {hinge} on the {c['side']}, its fold needs the {want}")
            crossed[(gi, hinge)] = crossed.get((gi, hinge), 0) + 1
        pairs = list(zip(sides, sides[1:])) + ([(sides[-1], sides[0])] if closed else [])
        if any(p == q for p, q in pairs):
            problems.append(f"{label}: crossings do not alternate top and bottom")
        thread_ends[tid] = (holes[0], holes[-1])

    for (gi, hinge), side in flat.items():
        n = crossed.get((gi, hinge), 0)
        if n != 1:
            problems.append(f"group {gi} fold of {hinge} is closed by {n} threads")

    per_thread: dict = {}
    used_edges = set()
    for a in data["actuators"]:
        tid = a["thread"]
        per_thread[tid] = per_thread.get(tid, 0) + 1
        tile = tuple(sorted(key(p) for p in a["tile"]))
        edge = tuple(sorted(key(p) for p in a["edge"]))
        if tid not in thread_ends:
            problems.append(f"actuator for unknown thread {tid}")
            continue
        at_end = [h for h in thread_ends[tid] if h[0] == tile]
        if not at_end:
            problems.append(f"actuator of thread {tid} is not on an end tile of the thread")
        elif not any(edge == _clockwise_next_edge(tile, corner) for tile, corner in at_end):
            problems.append(f"actuator of thread {tid} is not along the clockwise-next edge of its end hole")
        if (tile, edge) in used_edges:
            problems.append(f"two actuators on edge {edge} of tile {tile}")
        used_edges.add((tile, edge))
    for tid in thread_ends:
        if per_thread.get(tid, 0) != 1:
            problems.append(f"thread {tid} has {per_thread.get(tid, 0)} actuators")

    reported = {
        (d["group"], (key(d["hinge"][0]), key(d["hinge"][1])), float(d["angle"])) for d in data.get("dropped", [])
    }
    if "dropped" in data and reported != other:
        problems.append(f"dropped folds reported {sorted(reported)} but the groups have {sorted(other)}")
    return problems


def _clockwise_next_edge(tile, corner):
    """Edge (u, v) of tile (u, v, w) listed counter-clockwise from corner u, as a sorted pair."""
    u = corner
    p, q = [c for c in tile if c != u]
    cross = (p[0] - u[0]) * (q[1] - u[1]) - (p[1] - u[1]) * (q[0] - u[0])
    v = p if cross > 0 else q
    return tuple(sorted((u, v)))


# ---------------------------------------------------------------------- drawing
_PALETTE = ("#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#17becf", "#8c564b")


def _svg(th: Threading, scale: float | None) -> str:
    s = th.sheet
    if scale is None:
        scale = max(10.0, min(140.0, 900.0 / max(s.nx, s.ny)))
    m = scale * 0.6
    width, height = s.nx * scale + 2 * m, s.ny * scale + 2 * m + 3.2 * max(6.0, min(0.22 * scale, (s.nx * scale + 2 * m) / 60.0))
    c = s.vertices_coords.astype(float)

    def xy(p):
        return m + p[..., 0] * scale, m + (s.ny - p[..., 1]) * scale

    fv = s.faces_vertices
    centroid = c[fv].mean(axis=1)
    hole_pos = c[fv] + 0.3 * (centroid[:, None, :] - c[fv])  # (F, 3, 2)
    hole_pos = hole_pos.reshape(-1, 2)
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0f}" height="{height:.0f}" '
        f'viewBox="0 0 {width:.2f} {height:.2f}">',
        f'<rect width="{width:.2f}" height="{height:.2f}" fill="white"/>',
        f"<title>threading: {th.num_threads} threads, {th.num_threads} thread actuators</title>",
    ]
    ev = s.edges_vertices
    x0, y0 = xy(c[ev[:, 0]])
    x1, y1 = xy(c[ev[:, 1]])
    hinge = s.edges_is_hinge
    lines = []
    for k in range(s.num_edges):
        stroke = "#cccccc" if hinge[k] else "#000000"
        w = 0.01 * scale if hinge[k] else 0.03 * scale
        lines.append(f'<line x1="{x0[k]:.2f}" y1="{y0[k]:.2f}" x2="{x1[k]:.2f}" y2="{y1[k]:.2f}" stroke="{stroke}" stroke-width="{w:.2f}"/>')
    out.append('<g id="grid">' + "".join(lines) + "</g>")
    creases = []
    for e, a in zip(th.folds_edge.tolist(), th.folds_angle.tolist()):
        colour = "#1f4fff" if a > 0 else "#e41a1c"  # valley blue, mountain red (the paper's)
        creases.append(
            f'<line x1="{x0[e]:.2f}" y1="{y0[e]:.2f}" x2="{x1[e]:.2f}" y2="{y1[e]:.2f}" stroke="{colour}" '
            f'stroke-opacity="0.5" stroke-width="{0.03 * scale:.2f}"/>'
        )
    for d in th.dropped:  # folds the thread model leaves to edge actuators: dotted
        e, colour = d.edge, "#1f4fff" if d.angle > 0 else "#e41a1c"
        creases.append(
            f'<line x1="{x0[e]:.2f}" y1="{y0[e]:.2f}" x2="{x1[e]:.2f}" y2="{y1[e]:.2f}" stroke="{colour}" '
            f'stroke-opacity="0.35" stroke-width="{0.02 * scale:.2f}" '
            f'stroke-dasharray="{0.05 * scale:.2f},{0.05 * scale:.2f}"><title>{d.angle:g}° not threaded</title></line>'
        )
    out.append('<g id="creases">' + "".join(creases) + "</g>")
    hx, hy = xy(hole_pos)
    used = np.zeros(len(hole_pos), dtype=bool)
    used[th.holes] = True
    r = 0.045 * scale
    circles = [
        f'<circle cx="{hx[h]:.2f}" cy="{hy[h]:.2f}" r="{r:.2f}" fill="{"#333333" if used[h] else "none"}" '
        f'stroke="#888888" stroke-width="{0.01 * scale:.2f}"/>'
        for h in range(len(hole_pos))
    ]
    out.append('<g id="holes">' + "".join(circles) + "</g>")
    routes = []
    for t in th.threads:
        colour = _PALETTE[t.group % len(_PALETTE)]
        segs = []
        for k, side in enumerate(t.sides):
            a, b = t.holes[k], t.holes[k + 1]
            dash = "" if side == "top" else f' stroke-dasharray="{0.03 * scale:.2f},{0.025 * scale:.2f}"'
            segs.append(
                f'<line x1="{hx[a]:.2f}" y1="{hy[a]:.2f}" x2="{hx[b]:.2f}" y2="{hy[b]:.2f}" stroke="{colour}" '
                f'stroke-width="{0.03 * scale:.2f}" stroke-linecap="butt"{dash}/>'
            )
        routes.append(f'<g class="thread" data-thread="{t.id}" data-group="{th.group_ids[t.group]}">' + "".join(segs) + "</g>")
    out.append('<g id="threads">' + "".join(routes) + "</g>")
    acts = []
    for a in th.actuators:
        u = int(th.threads_vertex[a.thread])  # the bar starts at the thread's end hole
        v = int(ev[a.edge, 1] if ev[a.edge, 0] == u else ev[a.edge, 0])
        p, q = c[u], c[v]
        cen = centroid[a.tile]
        inset = 0.12
        p2, q2 = p + inset * (cen - p), q + inset * (cen - q)
        start, stop = p2 + 0.12 * (q2 - p2), p2 + 0.5 * (q2 - p2)
        (ax, ay), (bx, by) = xy(start), xy(stop)
        colour = _PALETTE[th.threads_group[a.thread] % len(_PALETTE)]
        acts.append(
            f'<line x1="{ax:.2f}" y1="{ay:.2f}" x2="{bx:.2f}" y2="{by:.2f}" stroke="{colour}" stroke-opacity="0.85" '
            f'stroke-width="{0.06 * scale:.2f}" stroke-linecap="butt"><title>actuator of thread {a.thread}</title></line>'
        )
    out.append('<g id="actuators">' + "".join(acts) + "</g>")
    fs = max(6.0, min(0.22 * scale, width / 60.0))
    lines = (
        "thread on top (valley): solid · underneath (mountain): dashed · thread actuators: bars",
        "dotted creases: not ±180°, left to edge actuators",
    )
    for k, text in enumerate(lines):
        y = s.ny * scale + m + (k + 1.2) * 1.3 * fs
        out.append(f'<text x="{m:.2f}" y="{y:.2f}" font-family="sans-serif" font-size="{fs:.1f}">{text}</text>')
    out.append("</svg>")
    return "\n".join(out)
