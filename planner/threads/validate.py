"""An independent validator of threadings (paper §5; docs/design.md §3.6–3.7).

It reads only the lattice-named ``to_json()`` form of a threading and checks it against the
definitions, sharing no code with the construction.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..sheet import Sheet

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
