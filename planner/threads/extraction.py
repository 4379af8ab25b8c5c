"""Threads from a satisfying assignment, and one thread actuator per thread (paper §5,
Theorems 2–4; docs/design.md §3.6–3.7).

:func:`threading_plan` solves the formula of :mod:`planner.threads.formula` in linear time
(:mod:`planner.twosat`), picks one closing end per fold, reads the threads off those ends — a run
of closed creases of one group consecutive around a vertex is one thread (Theorem 2) — and places
one thread actuator per thread (Theorem 4, docs/design.md §3.7). When the formula has no model it
raises the explanation of :mod:`planner.threads.explanation`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Sequence

import numpy as np

from ..errors import PlanningError
from ..sheet import Sheet
from ..twosat import solve_2sat
from .explanation import no_threading_error
from .formula import CLOSE_AT_AN_END, Fold, ThreadingFormula, hole_topology, threading_formula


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
    output. ``.threads``, ``.actuators`` and ``.dropped`` give the same data as small records;
    :func:`planner.drawings.threads_svg` draws it.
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


def threading_plan(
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
    edge (u, v) (Theorem 4, docs/design.md §3.7); since a hole is the clockwise end of at most one thread and holes
    map one-to-one onto tile edges this way, no tile edge carries two actuators. Theorem 3: a
    single crease pattern whose folds are all ±180° is always threadable, whatever its division
    into groups, as long as each hinge is in one group.

    ``group_ids`` name the groups in output and messages (default: their indices).
    Raises :class:`NoThreadingError` (a :class:`PlanningError`) "no threading exists" naming the creases and holes of an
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
        raise no_threading_error(sheet, formula, solution.cycle, group_ids)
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
    holes = hole_topology(sheet.nx, sheet.ny)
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
    holes = hole_topology(sheet.nx, sheet.ny)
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
