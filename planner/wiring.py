"""Wiring of the electrical groups: one net per group and a shared return (docs/design.md §3.11).

The paper's planner ends with "establish electrical connectivity of actuators within a given
group … a standard wire-routing problem" (paper §4, step 5). This module routes it on the sheet:

* **Routing graph** (:func:`routing_graph`, cached per sheet and parameters). Every tile carries
  *ports*: for each of its three edges, points at the fractions ``LANES`` along the edge, moved
  ``clearance`` into the tile, plus its centroid. Inside a tile every pair of ports is joined by
  a straight segment (the tile is convex and the ports lie on the triangle inset by the
  clearance, so each segment keeps the clearance from the tile's edges). Across a hinge, port
  ``k`` on one side is joined to port ``k`` on the other: a segment of length ``2 · clearance``
  perpendicular to the hinge, the only way a trace crosses a fold. In the thread model ports and
  segments closer than ``clearance`` to a thread hole (radius :data:`HOLE_RADIUS`) are left out.
  The graph is copied on each of the ``layers`` layers; a via joins a port to itself on the next
  layer (vias lie on tiles only).
* **Conflicts.** Two elements (ports and segments) of one layer *conflict* when they come closer
  than ``clearance`` (crossing segments are at distance 0). Elements of different tiles never
  conflict (they are at least ``2 · clearance`` apart), and tiles are congruent, so conflicts are
  kept as one pattern of local slots per class of tiles plus each tile's elements at its slots:
  memory linear in the tiles, and the elements conflicting with a route's are read off its tiles
  (:meth:`RoutingGraph.conflict_targets`; :attr:`RoutingGraph.conflicts` is the sparse matrix).
* **Terminals.** An edge actuator's pad is one of the ports next to its hinge on either tile, a
  thread actuator's one of the ports of its tile next to its edge, both on the top layer; a net's
  pin is one of the top-layer ports next to a boundary edge of the connector side, joined to the
  boundary by a short stub. Each terminal is a virtual sink reached from its candidate ports, so a
  route picks its pad and never passes through a terminal.
* **Steiner trees.** Each net is routed by iterated shortest paths (Takahashi–Matsuyama): start
  from the pin candidates, repeatedly join the terminal nearest to the tree by a shortest path
  (scipy's Dijkstra); the first join fixes the pin. Distances to the tree are updated
  incrementally: each new path is searched from as far as :data:`REACH`, which keeps them exact
  up to REACH, and a pick farther than that first searches the whole tree as far as it needs,
  so every pick is the terminal nearest to the tree, and a net of T terminals costs T small
  searches and a few larger ones. A search runs on the sub-graph of the lattice squares within
  its limit of its sources (an edge costs at least its length), which gives the distances and
  predecessors of a search on the whole graph at the cost of the region searched. Terminals are
  taken in an order of the sheet and the re-routing order is shuffled with a fixed seed: the
  same wiring in every run and process.
* **Negotiated congestion** (PathFinder, McMurchie & Ebeling 1995). Nets are routed one after the
  other with element costs ``(length + δ) · (1 + history) · (1 + pressure · conflicts)`` where
  *conflicts* counts other nets' elements conflicting with the element; after each round the
  history of every element still in conflict grows and the pressure rises geometrically, and only
  nets in conflict are ripped up and re-routed. When rounds run out the wiring is reported
  unrouted with the nets still in conflict and a fix that was tried and works (another layer, a
  second pin for a net) when one is found.

Coordinates are lattice units of the plan's sheet (docs/design.md §1), layers are numbered from 1
(the top, where actuators and pins sit).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from typing import Sequence

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import dijkstra

from .errors import PlanningError
from .sheet import Sheet, sheet_for

__all__ = [
    "CONNECTORS",
    "DEFAULT_CLEARANCE",
    "DEFAULT_LAYERS",
    "HOLE_INSET",
    "HOLE_RADIUS",
    "LANES",
    "Actuator",
    "RoutingGraph",
    "Wiring",
    "WiringError",
    "check_wiring_parameters",
    "plan_actuators",
    "route_wiring",
    "routing_graph",
    "wiring_for_plan",
]

DEFAULT_LAYERS = 2
#: Clearance of traces from tile edges, holes and other nets (lattice units).
DEFAULT_CLEARANCE = 0.05
#: Largest clearance the port layout leaves room for.
MAX_CLEARANCE = 0.09
#: Fractions along a tile edge where traces may cross it (the lanes of a hinge).
LANES = (0.26, 0.42, 0.58, 0.74)
#: Thread holes (docs/design.md §3.6): at ``corner + HOLE_INSET · (centroid − corner)``.
HOLE_INSET = 0.3
HOLE_RADIUS = 0.045
#: Cost of a via, in lattice units of trace.
VIA_COST = 0.3
CONNECTORS = ("left", "right", "bottom", "top")
MAX_LAYERS = 8
#: Net id of the shared return; group nets have their group's id.
GROUND = 0

#: PathFinder: initial pressure and its growth per round; history added per round in conflict.
PRESSURE = (2.0, 2.0)
HISTORY = 1.0
#: Seed of the re-routing order's shuffles: the same wiring in every run and process.
SEED = 0
#: With BATCH > 0 a search joins 1 + remaining // BATCH terminals (faster, longer trees: +16 %
#: length for −30 % time at 8 on the samples); 0 joins one, the plain heuristic.
BATCH = 0
#: A bounded search runs on the nodes near its sources (rather than on the whole graph, which is
#: as cheap on small sheets) when the sheet has _SUBGRAPH times as many nodes as its smallest region.
_SUBGRAPH = 8
#: How far (in cost, ≥ lattice units) the distances to a Steiner tree are searched from each new
#: path: picks nearer than this need no other search (``_steiner``).
REACH = 2.0
_DELTA = 0.02  # per-element cost on top of length: fewer bends at equal length
_TINY = 1e-9


class WiringError(PlanningError):
    """A wiring request that cannot be met (bad parameters, or unroutable with ``strict``)."""


# ------------------------------------------------------------------------ geometry kernels
def _point_segment_distance(p, a, b):
    """Distance from points ``p`` to segments ``a→b`` (broadcast, last axis 2)."""
    d = b - a
    L2 = np.einsum("...i,...i->...", d, d)
    t = np.where(L2 > 0, np.einsum("...i,...i->...", p - a, d) / np.where(L2 > 0, L2, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    q = a + t[..., None] * d
    return np.linalg.norm(p - q, axis=-1)


def _cross(o, a, b):
    return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (b[..., 0] - o[..., 0])


def segment_distance(a, b, c, d):
    """Smallest distance between segments ``a→b`` and ``c→d`` (broadcast; 0 when they cross)."""
    a, b, c, d = (np.asarray(x, float) for x in (a, b, c, d))
    d1, d2 = _cross(a, b, c), _cross(a, b, d)
    d3, d4 = _cross(c, d, a), _cross(c, d, b)
    crossing = (((d1 > 0) & (d2 < 0)) | ((d1 < 0) & (d2 > 0))) & (((d3 > 0) & (d4 < 0)) | ((d3 < 0) & (d4 > 0)))
    m = np.minimum(
        np.minimum(_point_segment_distance(a, c, d), _point_segment_distance(b, c, d)),
        np.minimum(_point_segment_distance(c, a, b), _point_segment_distance(d, a, b)),
    )
    return np.where(crossing, 0.0, m)


def hole_centres(sheet: Sheet) -> np.ndarray:
    """(F, 3, 2) centre of the hole at each tile corner (docs/design.md §3.6)."""
    c = sheet.vertices_coords.astype(float)[sheet.faces_vertices]
    return c + HOLE_INSET * (c.mean(axis=1, keepdims=True) - c)


# ---------------------------------------------------------------------------- routing graph
_NL = 3 * len(LANES) + 1  # local nodes per tile: ports of edge k lane m at 3·... + centroid last
_PAIRS = np.array([(i, j) for i in range(_NL) for j in range(i + 1, _NL)], dtype=np.int64)
#: Local elements per tile: its nodes, its intra segments, the crossings at its port slots.
_NE_LOCAL = _NL + len(_PAIRS) + 3 * len(LANES)
_CHUNK = 2048  # tiles a block, where per-tile temporaries are large


@dataclass(frozen=True, eq=False)
class RoutingGraph:
    """The channels of one sheet on one layer (module docstring), struct-of-arrays.

    Nodes ``f · NL + k`` are tile f's ports (``node_edge`` the tile edge they sit by, -1 for the
    centroid, ``node_lane`` the lane index counted from the edge's lower vertex). Segments join
    two nodes (``seg_kind`` 0 inside a tile, 1 straight across a hinge ``seg_edge``). Elements are
    nodes then segments. Conflicts are kept tile by tile: ``local_ids`` (tiles × local slots) names
    the element at each slot of a tile (-1 for none: its nodes, its intra segments, the crossings at
    its ports), and ``patterns[local_class[f]]`` (slots × slots) marks the pairs of slots closer than
    the clearance, with a hinge's crossing pairs kept in one of its two tiles only, so that every
    conflicting pair is listed once. ``conflicts`` is the same relation as a sparse matrix
    (elements × elements, with the diagonal), built on first use.
    """

    sheet: Sheet
    clearance: float
    holes: bool
    node_xy: np.ndarray
    node_tile: np.ndarray
    node_edge: np.ndarray
    node_lane: np.ndarray
    node_valid: np.ndarray
    seg_u: np.ndarray
    seg_v: np.ndarray
    seg_kind: np.ndarray
    seg_edge: np.ndarray
    seg_len: np.ndarray
    local_ids: np.ndarray
    local_class: np.ndarray
    patterns: np.ndarray
    elem_slots: np.ndarray  # (elements, 2): flat slots f · E + s holding the element, -1 for none

    @property
    def num_nodes(self) -> int:
        return len(self.node_xy)

    @property
    def num_elements(self) -> int:
        return len(self.node_xy) + len(self.seg_u)

    def ports(self, tile: int, edge: int) -> np.ndarray:
        """Valid nodes of ``tile`` next to its edge ``edge``."""
        base = tile * _NL
        k = np.arange(base, base + _NL)
        return k[(self.node_edge[k] == edge) & self.node_valid[k]]

    def conflict_targets(self, elements: np.ndarray, layer_size: int | None = None) -> np.ndarray:
        """The elements in conflict with each of ``elements`` (distinct), with repeats: element x
        appears once for each of ``elements`` it conflicts with (itself included). With
        ``layer_size`` elements are numbered ``layer · layer_size + element`` (layers do not
        conflict)."""
        el = np.asarray(elements, dtype=np.int64)
        step = self.num_elements if layer_size is None else int(layer_size)
        layer, e = np.divmod(el, step)
        slots = self.elem_slots[e]  # (k, 2)
        has = slots >= 0
        pos = slots[has]
        off = np.broadcast_to((layer * step)[:, None], slots.shape)[has]
        E = self.local_ids.shape[1]
        tile, slot = np.divmod(pos, E)
        rows = self.patterns[self.local_class[tile], slot]  # (k', E)
        ids = self.local_ids[tile]
        hit = rows & (ids >= 0)
        return ids[hit].astype(np.int64) + np.broadcast_to(off[:, None], ids.shape)[hit]

    def conflict_counts(self, elements: np.ndarray, layer_size: int | None = None,
                        size: int | None = None) -> np.ndarray:
        """For every element, how many of ``elements`` (distinct) conflict with it, as
        ``conflicts[elements].sum(axis=0)`` (numbering as :meth:`conflict_targets`, ``size``
        numbers in all)."""
        size = self.num_elements if size is None else int(size)
        return np.bincount(self.conflict_targets(elements, layer_size), minlength=size)

    @cached_property
    def conflicts(self) -> sparse.csr_matrix:
        """Elements × elements, 1 where two elements of one layer come closer than the clearance."""
        NE = self.num_elements
        rows, cols = [], []
        for c in range(len(self.patterns)):
            tiles = np.flatnonzero(self.local_class == c)
            li, lj = np.nonzero(self.patterns[c])
            gi, gj = self.local_ids[tiles][:, li], self.local_ids[tiles][:, lj]
            ok = (gi >= 0) & (gj >= 0)
            rows.append(gi[ok])
            cols.append(gj[ok])
        r, q = np.concatenate(rows), np.concatenate(cols)
        M = sparse.coo_matrix((np.ones(len(r), np.int8), (r, q)), shape=(NE, NE)).tocsr()
        M = ((M + M.T) > 0).astype(np.int8).tocsr()
        M.setdiag(1)
        M = M.tocsr()
        M.eliminate_zeros()
        return M


def routing_graph(sheet: Sheet, clearance: float = DEFAULT_CLEARANCE, holes: bool = False) -> RoutingGraph:
    """The routing graph of ``sheet`` (cached per sheet size, clearance and holes)."""
    return _routing_graph(sheet.nx, sheet.ny, float(clearance), bool(holes))


@lru_cache(maxsize=8)
def _routing_graph(nx: int, ny: int, c: float, holes: bool) -> RoutingGraph:
    """Every array here is linear in the tiles (no tiles × edges or tiles × pairs² tables)."""
    s = sheet_for(nx, ny)
    F = s.num_faces
    X = s.vertices_coords.astype(float)
    fv, fe = s.faces_vertices, s.faces_edges
    A = X[fv]  # (F, 3, 2) corners
    B = X[np.roll(fv, -1, axis=1)]
    lanes = np.array(LANES)
    nl = len(lanes)
    # Lanes are counted from an edge's lower vertex, so both sides of a hinge agree.
    lo_first = fv < np.roll(fv, -1, axis=1)  # (F, 3)
    t = np.where(lo_first[..., None], lanes[None, None, :], 1.0 - lanes[None, None, :])  # (F, 3, nl)
    d = B - A
    length = np.linalg.norm(d, axis=-1)
    inward = np.stack([-d[..., 1], d[..., 0]], axis=-1) / length[..., None]  # left of a ccw edge
    ports = A[:, :, None, :] + t[..., None] * d[:, :, None, :] + c * inward[:, :, None, :]  # (F, 3, nl, 2)
    xy = np.concatenate([ports.reshape(F, 3 * nl, 2), A.mean(axis=1)[:, None, :]], axis=1)  # (F, NL, 2)
    node_edge = np.concatenate([np.repeat(fe, nl, axis=1), np.full((F, 1), -1)], axis=1)
    node_lane = np.concatenate([np.tile(np.arange(nl), (F, 3)), np.full((F, 1), -1)], axis=1)
    # A node keeps the clearance from every edge of its tile (ports sit exactly at it).
    dist_edges = _point_segment_distance(xy[:, :, None, :], A[:, None, :, :], B[:, None, :, :])  # (F, NL, 3)
    valid = (dist_edges >= c - 1e-9).all(axis=2)
    hc = hole_centres(s) if holes else None
    if holes:
        # Holes of the tile and of the tile across each edge (all others are farther).
        nb = np.where(s.edges_faces[fe][..., 0] == np.arange(F)[:, None], s.edges_faces[fe][..., 1], s.edges_faces[fe][..., 0])
        near = np.concatenate([hc, np.where(nb[..., None, None] >= 0, hc[np.maximum(nb, 0)], np.inf).reshape(F, 9, 2)], axis=1)
        dh = np.linalg.norm(xy[:, :, None, :] - near[:, None, :, :], axis=-1).min(axis=2)
        valid &= dh >= HOLE_RADIUS + c - 1e-9
    # Segments inside tiles: every pair of local nodes.
    i, j = _PAIRS[:, 0], _PAIRS[:, 1]
    seg_ok = valid[:, i] & valid[:, j]
    if holes:
        for f0 in range(0, F, _CHUNK):  # (in blocks of tiles: (tiles, pairs, holes, 2) temporaries)
            f1 = min(f0 + _CHUNK, F)
            pa, pb = xy[f0:f1, i], xy[f0:f1, j]  # (tiles, P, 2)
            dseg = _point_segment_distance(hc[f0:f1, None, :, :], pa[:, :, None, :], pb[:, :, None, :]).min(axis=2)
            seg_ok[f0:f1] &= dseg >= HOLE_RADIUS + c - 1e-9
        del pa, pb, dseg
    # Straight across hinges: port (edge, lane) of the left tile to the same on the right tile.
    ef = s.edges_faces
    hinge = np.flatnonzero(s.edges_is_hinge)
    fl, fr = ef[hinge, 0], ef[hinge, 1]
    # The local slot base of the hinge in either tile (which of the tile's three edges it is).
    base_l = np.argmax(fe[fl] == hinge[:, None], axis=1) * nl
    base_r = np.argmax(fe[fr] == hinge[:, None], axis=1) * nl
    # Slot m of either tile is lane m counted from the hinge's lower vertex (see ``t``).
    cu = np.concatenate([fl * _NL + base_l + m for m in range(nl)])
    cv = np.concatenate([fr * _NL + base_r + m for m in range(nl)])
    ce = np.tile(hinge, nl)
    node_valid = valid.ravel()
    flat_xy = xy.reshape(-1, 2)
    c_ok = node_valid[cu] & node_valid[cv]
    if holes:
        hh = hc.reshape(-1, 2)
        # Only holes at the hinge's ends can come near a crossing: test the tiles' holes.
        tiles = np.stack([cu // _NL, cv // _NL], 1)
        cand = hh.reshape(F, 3, 2)[tiles].reshape(len(cu), 6, 2)
        dd = _point_segment_distance(cand, flat_xy[cu][:, None, :], flat_xy[cv][:, None, :]).min(axis=1)
        c_ok &= dd >= HOLE_RADIUS + c - 1e-9
    # Global segment arrays: intra segments (F · P slots, invalid ones dropped) then crossings.
    keep = seg_ok.ravel()
    tile_base = np.arange(F, dtype=np.int32)[:, None] * _NL
    intra_u = (tile_base + i[None, :].astype(np.int32)).ravel()[keep]
    intra_v = (tile_base + j[None, :].astype(np.int32)).ravel()[keep]
    del tile_base
    seg_u = np.concatenate([intra_u, cu[c_ok]])
    seg_v = np.concatenate([intra_v, cv[c_ok]])
    del intra_u, intra_v
    n_intra, n_cross = int(keep.sum()), int(c_ok.sum())
    seg_kind = np.concatenate([np.zeros(n_intra, np.int8), np.ones(n_cross, np.int8)])
    seg_edge = np.concatenate([np.full(n_intra, -1), ce[c_ok]])
    # |xy[u] - xy[v]| by components (the same sums as a norm over the last axis, half the memory)
    dx = flat_xy[seg_u, 0] - flat_xy[seg_v, 0]
    dy = flat_xy[seg_u, 1] - flat_xy[seg_v, 1]
    dx *= dx
    dy *= dy
    dx += dy
    seg_len = np.sqrt(dx, out=dx)
    del dy
    N = F * _NL
    S = len(seg_u)
    # Conflicts, tile by tile: local elements = nodes, intra segments, crossing segments at its ports.
    P = len(_PAIRS)
    E = _NE_LOCAL
    intra_id = np.full(F * P, -1, dtype=np.int32)
    intra_id[keep] = N + np.arange(n_intra)
    cross_id = N + n_intra + np.arange(n_cross)
    cross_local = np.full((F, 3 * nl), -1, dtype=np.int64)  # crossing element at local port slot
    # The port across each edge (also where there is none, so that every tile has the same local geometry).
    cross_other = (ports - 2 * c * inward[:, :, None, :]).reshape(F, 3 * nl, 2)
    for uu, vv in ((cu[c_ok], cv[c_ok]), (cv[c_ok], cu[c_ok])):
        cross_local[uu // _NL, uu % _NL] = cross_id
        cross_other[uu // _NL, uu % _NL] = flat_xy[vv]
    node_id = np.where(valid, np.arange(F)[:, None] * _NL + np.arange(_NL)[None, :], -1)
    ids = np.concatenate([node_id, intra_id.reshape(F, P), cross_local], axis=1).astype(np.int32)  # (F, E)
    del intra_id, node_id
    # Tiles are congruent: those with the right angle at the same corner and the same lane
    # direction on each edge have the same local pattern, computed once per class. A hinge's
    # crossings sit in both its tiles: their pairs count in the hinge's first tile only.
    right = np.argmax(np.abs(np.einsum("fki,fki->fk", np.roll(A, -1, 1) - A, np.roll(A, 1, 1) - A)) < 1e-9, axis=1)
    first = (ef[fe, 0] == np.arange(F)[:, None]) | (ef[fe].min(axis=2) < 0)  # (F, 3)
    cls_key = right * 64 + (lo_first * [1, 2, 4]).sum(axis=1) * 8 + (first * [1, 2, 4]).sum(axis=1)
    keys, rep, cls = np.unique(cls_key, return_index=True, return_inverse=True)
    ea = np.concatenate([xy[rep], xy[rep][:, i], xy[rep][:, : 3 * nl]], axis=1)  # (classes, E, 2) element start
    eb = np.concatenate([xy[rep], xy[rep][:, j], cross_other[rep]], axis=1)  # element end
    li, lj = np.triu_indices(E)
    dist = segment_distance(ea[:, li], eb[:, li], ea[:, lj], eb[:, lj])  # (classes, pairs)
    patterns = np.zeros((len(keys), E, E), dtype=bool)
    patterns[:, li, lj] = dist < c - 1e-9
    patterns |= patterns.transpose(0, 2, 1)
    for k in range(3):
        block = slice(_NL + P + k * nl, _NL + P + (k + 1) * nl)
        patterns[~first[rep, k], block, block] = False
    # Where each element sits (flat slot f · E + s): one slot (nodes, intra segments) or two (crossings).
    elem_slots = np.full((N + S, 2), -1, dtype=np.int32)
    tile_e = np.arange(F, dtype=np.int32)[:, None] * E
    elem_slots[:N, 0] = np.where(valid, tile_e + np.arange(_NL, dtype=np.int32), -1).ravel()
    f_p = np.flatnonzero(keep)
    elem_slots[N:N + n_intra, 0] = (f_p // P) * E + _NL + f_p % P
    del f_p, tile_e
    for col, end in enumerate((cu[c_ok], cv[c_ok])):
        elem_slots[N + n_intra:, col] = (end // _NL) * E + _NL + P + end % _NL
    i32 = np.int32  # (indices of a sheet's nodes and segments)
    arrays = (flat_xy, np.repeat(np.arange(F, dtype=i32), _NL), node_edge.ravel().astype(i32),
              node_lane.ravel().astype(i32), node_valid, seg_u.astype(i32), seg_v.astype(i32), seg_kind,
              seg_edge.astype(i32), seg_len, ids, cls.ravel().astype(i32), patterns, elem_slots)
    for a in arrays:
        a.setflags(write=False)
    return RoutingGraph(s, c, holes, *arrays)


# ------------------------------------------------------------------------------- terminals
@dataclass(frozen=True)
class Actuator:
    """What the wiring connects: ``kind`` ``"edge"`` (on hinge ``edge``) or ``"thread"`` (on
    ``tile`` along its edge ``edge``), driven by the groups ``groups`` (ids)."""

    kind: str
    edge: int
    groups: tuple
    tile: int = -1
    label: str = ""


def plan_actuators(p) -> list[Actuator]:
    """The actuators of a :class:`planner.pipeline.Plan`, in plan.json's ``actuators`` order."""
    s = p.sheet
    if p.threading is not None:
        th = p.threading
        return [
            Actuator("thread", int(a.edge), (th.group_ids[int(th.threads_group[a.thread])],), int(a.tile),
                     f"thread {a.thread}")
            for a in th.actuators
        ]
    by_edge: dict[int, list] = {}
    for g in p.groups:
        for e, _ in g.folds:
            by_edge.setdefault(int(e), []).append(g.id)
    return [
        Actuator("edge", int(e), tuple(sorted(set(by_edge.get(int(e), ())))), -1, s.edge_label(int(e)))
        for e in p.group_plan.edge_actuators
    ]


def _candidates(g: RoutingGraph, a: Actuator) -> np.ndarray:
    s = g.sheet
    if a.kind == "edge":
        return np.concatenate([g.ports(int(f), a.edge) for f in s.edges_faces[a.edge] if f >= 0])
    return g.ports(a.tile, a.edge)


def _connector_ports(g: RoutingGraph, side: str) -> tuple[np.ndarray, np.ndarray]:
    """Top-layer ports next to the connector side's boundary edges, and their boundary points."""
    s = g.sheet
    X = s.vertices_coords
    ev = s.edges_vertices
    boundary = np.flatnonzero(~s.edges_is_hinge)
    p, q = X[ev[boundary, 0]], X[ev[boundary, 1]]
    axis, value = {"left": (0, 0), "right": (0, s.nx), "bottom": (1, 0), "top": (1, s.ny)}[side]
    on = boundary[(p[:, axis] == value) & (q[:, axis] == value)]
    out, at = [], []
    for e in on:
        f = int(s.edges_faces[e].max())
        for n in g.ports(f, int(e)):
            out.append(n)
            xy = g.node_xy[n].copy()
            xy[axis] = value
            at.append(xy)
    order = np.lexsort((np.array([a[1 - axis] for a in at]),)) if at else np.zeros(0, int)
    return np.asarray(out, dtype=np.int64)[order], np.asarray(at, float).reshape(-1, 2)[order]


# ----------------------------------------------------------------------------------- result
@dataclass(frozen=True, eq=False)
class Wiring:
    """A routed (or partly routed) wiring (docs/design.md §3.11); :meth:`to_json` is plan.json's
    ``wiring``."""

    sheet: Sheet
    layers: int
    connector: str
    clearance: float
    nets: tuple  # of dicts: id, group, pin, segments, vias, pads, length
    routed: bool
    problems: tuple = ()
    iterations: int = 0
    info: dict = field(default_factory=dict)

    @property
    def total_length(self) -> float:
        return float(sum(n["length"] for n in self.nets))

    @property
    def pins(self) -> list[dict]:
        return [{"net": n["id"], "group": n["group"], "at": at} for n in self.nets for at in n["pins"]]

    def to_json(self) -> dict:
        doc = {
            "layers": self.layers,
            "connector": self.connector,
            "clearance": self.clearance,
            "routed": self.routed,
            "pins": self.pins,
            "nets": [
                {
                    "id": n["id"],
                    "group": n["group"],
                    "segments": n["segments"],
                    "vias": n["vias"],
                    "pads": n["pads"],
                    "length": round(n["length"], 6),
                }
                for n in self.nets
            ],
            "total_length": round(self.total_length, 6),
        }
        if self.problems:
            doc["problems"] = list(self.problems)
        return doc


# ------------------------------------------------------------------------------------ router
def check_wiring_parameters(layers, connector, clearance=DEFAULT_CLEARANCE):
    """``(layers, connector, clearance)`` validated; :class:`WiringError` names the bad one."""
    return _check_params(layers, connector, clearance)


def _check_params(layers, connector, clearance):
    try:
        layers = int(layers)
    except (TypeError, ValueError):
        raise WiringError(f"layers must be a whole number, got {layers!r}", "layers") from None
    if not 1 <= layers <= MAX_LAYERS:
        raise WiringError(f"layers = {layers} is outside 1…{MAX_LAYERS}", "layers")
    if connector not in CONNECTORS:
        raise WiringError(f"unknown connector side {connector!r}; use {', '.join(CONNECTORS)}", "connector")
    clearance = float(clearance)
    if not 0 < clearance <= MAX_CLEARANCE:
        raise WiringError(
            f"clearance = {clearance:g} lattice units is outside (0, {MAX_CLEARANCE:g}]: the lanes of a hinge "
            "are 0.16 apart", "clearance")
    return layers, connector, clearance


def route_wiring(
    sheet: Sheet,
    actuators: Sequence[Actuator],
    *,
    layers: int = DEFAULT_LAYERS,
    connector: str = "left",
    clearance: float = DEFAULT_CLEARANCE,
    holes: bool = False,
    max_rounds: int = 40,
    strict: bool = False,
    find_fix: bool = True,
    extra_pins: Sequence[int] = (),
) -> Wiring:
    """Route one net per group and the return net (``GROUND``) for ``actuators`` (module docstring).

    Returns a :class:`Wiring`; when some nets still conflict after ``max_rounds`` it is marked
    unrouted with ``problems`` (nets, reason and, with ``find_fix``, a fix that was tried and
    works). ``strict`` raises :class:`WiringError` instead. ``extra_pins`` lists nets allowed to
    reach the connector more than once (one pin per branch).
    """
    layers, connector, clearance = _check_params(layers, connector, clearance)
    g = routing_graph(sheet, clearance, holes)
    nets = _nets(g, actuators)
    pin_nodes, pin_at = _connector_ports(g, connector)
    w = _negotiate(g, nets, pin_nodes, pin_at, layers, connector, max_rounds, set(extra_pins))
    if not w.routed and find_fix:
        w = _with_fix(w, sheet, actuators, layers, connector, clearance, holes, max_rounds)
    if not w.routed and strict:
        raise WiringError("; ".join(p["reason"] + (f" — fix: {p['fix']}" if p.get("fix") else "") for p in w.problems),
                          "wiring")
    return w


def _nets(g: RoutingGraph, actuators: Sequence[Actuator]) -> list[dict]:
    """Nets with their terminals: ground first (every actuator), then each group (by id)."""
    ground = {"id": GROUND, "group": None, "terminals": []}
    groups: dict = {}
    for k, a in enumerate(actuators):
        cand = _candidates(g, a)
        ground["terminals"].append((k, cand))
        for gid in a.groups:
            groups.setdefault(gid, {"id": int(gid), "group": int(gid), "terminals": []})["terminals"].append((k, cand))
    out = [ground] if actuators else []
    out += [groups[k] for k in sorted(groups)]
    # Terminals in an order of the sheet, not of the list: the same routes for any actuator order.
    for n in out:
        n["terminals"].sort(key=lambda t: (t[1].tolist(), t[0]))
    return out


@lru_cache(maxsize=8)
def _layered(g: RoutingGraph, L: int) -> "_Layered":
    return _Layered(g, L)


def _dilate(mask: np.ndarray, r: int) -> np.ndarray:
    """``mask`` (2-D) grown by ``r`` cells in each direction (square neighbourhoods)."""
    out = mask.astype(np.int32)
    for axis in (0, 1):
        n = out.shape[axis]
        pad = [(0, 0), (0, 0)]
        pad[axis] = (r + 1, r)
        c = np.cumsum(np.pad(out, pad), axis=axis)
        out = np.take(c, np.arange(2 * r + 1, 2 * r + 1 + n), axis=axis) - np.take(c, np.arange(n), axis=axis)
    return out > 0


class _Layered:
    """The routing graph on L layers with vias, for cost evaluation and searches.

    Nodes ``l · N + n`` (N nodes a layer); edges ``l · S + k`` are segment k on layer l, then
    ``L · S + l · V + j`` the via from valid node j (of V) on layer l to layer l + 1. The element
    of an edge is :meth:`edge_elem` (-1 for a via), of a node :meth:`node_elem`; edges' ends and
    lengths are computed from the one-layer graph (:meth:`edge_ends`, :meth:`edge_length`), so
    only the search structure is stored: one CSR of the directed graph (each edge both ways,
    built once: a search graph only permutes its costs, into a buffer reused by every search)
    plus one row for the virtual source of the pins.
    """

    def __init__(self, g: RoutingGraph, L: int):
        N, S = g.num_nodes, len(g.seg_u)
        NE = N + S
        self.g = g
        self.N, self.NE, self.L, self.S = N, NE, L, S
        self.valid_nodes = np.flatnonzero(g.node_valid)
        V = len(self.valid_nodes)
        self.V = V
        self.num_edges = E = L * S + (L - 1) * V
        self.num_nodes = n = L * N
        self.node_elems = self.node_elem(np.arange(n)).astype(np.int32 if L * NE < 2**31 - 1 else np.int64)
        # One layer's CSR (u→v is slot data k + 1, v→u is S + k + 1), then the layers stacked with
        # the vias: a node's row on layer l is [via down] + its one-layer row + [via up], which
        # keeps every row's columns sorted.
        one = sparse.coo_matrix((np.arange(1, 2 * S + 1, dtype=np.int32),
                                 (np.concatenate([g.seg_u, g.seg_v]), np.concatenate([g.seg_v, g.seg_u]))),
                                shape=(N, N)).tocsr()
        assert one.nnz == 2 * S, "parallel edges in the routing graph"
        one.sort_indices()
        seg_of = one.data - 1
        seg_of[seg_of >= S] -= S
        deg1 = np.diff(one.indptr)
        has_via = g.node_valid.astype(np.int64)
        deg = np.concatenate([deg1 + has_via * ((l > 0) + (l < L - 1)) for l in range(L)])
        indptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(deg, out=indptr[1:])
        nnz = int(indptr[-1])
        idx = np.int32 if max(n, E, nnz) < 2**31 - 1 else np.int64
        indptr = indptr.astype(idx)
        # Room for the virtual source's row (the pins: ports along one side) after the graph's.
        room = len(LANES) * max(g.sheet.nx, g.sheet.ny)
        indices = np.empty(nnz + room, dtype=idx)
        slot_edge = np.empty(nnz, dtype=idx)
        row_of = np.repeat(np.arange(N, dtype=idx), deg1)  # one-layer row of each one-layer slot
        within = np.arange(2 * S, dtype=idx)
        within -= one.indptr.astype(idx)[row_of]
        for l in range(L):
            start = indptr[l * N:(l + 1) * N]
            if l > 0:
                at = start[self.valid_nodes]
                indices[at] = self.valid_nodes + (l - 1) * N
                slot_edge[at] = L * S + (l - 1) * V + np.arange(V)
                at += 1  # past the via down
                start = start.copy()
                start[self.valid_nodes] = at
            at = start[row_of]
            at += within
            indices[at] = one.indices
            indices[at] += l * N
            slot_edge[at] = seg_of
            slot_edge[at] += l * S
            del at
            if l < L - 1:
                at = start[self.valid_nodes] + deg1[self.valid_nodes]
                indices[at] = self.valid_nodes + (l + 1) * N
                slot_edge[at] = L * S + l * V + np.arange(V)
        del one, seg_of, row_of, within
        self._slot_edge = slot_edge  # csr slot -> undirected edge
        self._indptr = indptr
        self._indices = indices  # then the pins of the virtual source, see search_graph
        self._data = np.empty(nnz + room)  # the costs of a search graph, reused by every search
        self._deg = int(deg.max()) if n else 0
        # Bounded searches run on the tiles near their sources: tiles by lattice square.
        s = g.sheet
        self._nx, self._ny = s.nx, s.ny
        F = s.num_faces
        cen = g.node_xy.reshape(F, _NL, 2)[:, -1]
        col, row = (np.clip(np.floor(cen[:, k]), 0, m - 1).astype(np.int64) for k, m in ((0, s.nx), (1, s.ny)))
        sq = col * s.ny + row
        self._tile_sq = sq
        self._sq_tiles = np.argsort(sq, kind="stable")
        self._sq_ptr = np.concatenate([[0], np.cumsum(np.bincount(sq, minlength=s.nx * s.ny))])
        self._g2l = np.full(n + 1, -1, dtype=np.int32)  # global -> local node of a sub-graph (reset after use)
        self._cost = None

    # Per-edge attributes, computed for the edges asked (whole arrays for small sheets and tests).
    def edge_ends(self, edges) -> tuple[np.ndarray, np.ndarray]:
        """The two nodes of each edge (a via's lower end first)."""
        k = np.asarray(edges, dtype=np.int64).reshape(-1)
        a, b = np.empty(len(k), np.int64), np.empty(len(k), np.int64)
        seg = k < self.L * self.S
        if seg.any():
            layer, j = np.divmod(k[seg], self.S)
            a[seg] = self.g.seg_u[j] + layer * self.N
            b[seg] = self.g.seg_v[j] + layer * self.N
        if not seg.all():
            layer, j = np.divmod(k[~seg] - self.L * self.S, self.V)
            a[~seg] = self.valid_nodes[j] + layer * self.N
            b[~seg] = self.valid_nodes[j] + (layer + 1) * self.N
        return a, b

    def edge_elem(self, edges) -> np.ndarray:
        """The element of each edge, -1 for a via (vias have only their nodes' elements)."""
        k = np.asarray(edges, dtype=np.int64).reshape(-1)
        layer, j = np.divmod(k, max(self.S, 1))
        return np.where(k < self.L * self.S, layer * self.NE + self.N + j, -1)

    def edge_length(self, edges) -> np.ndarray:
        k = np.asarray(edges, dtype=np.int64).reshape(-1)
        out = np.full(len(k), VIA_COST)
        seg = k < self.L * self.S
        out[seg] = self.g.seg_len[k[seg] % self.S]
        return out

    def is_via(self, edges) -> np.ndarray:
        return np.asarray(edges).reshape(-1) >= self.L * self.S

    def base_cost(self) -> np.ndarray:
        """``length + δ`` of every edge, into a buffer reused by every call (one net's costs at a time)."""
        if self._cost is None:
            self._cost = np.empty(self.num_edges)
        cost = self._cost
        seg = self.g.seg_len + _DELTA
        for l in range(self.L):
            cost[l * self.S:(l + 1) * self.S] = seg
        cost[self.L * self.S:] = VIA_COST + _DELTA
        return cost

    @property
    def u(self) -> np.ndarray:
        return self.edge_ends(np.arange(self.num_edges))[0]

    @property
    def v(self) -> np.ndarray:
        return self.edge_ends(np.arange(self.num_edges))[1]

    @property
    def length(self) -> np.ndarray:
        return self.edge_length(np.arange(self.num_edges))

    def search_graph(self, cost: np.ndarray, pins: np.ndarray, pin_cost: np.ndarray) -> sparse.csr_matrix:
        """The layers with edge costs ``cost`` (both ways) and a virtual source (node
        ``num_nodes``) joined to ``pins`` at ``pin_cost``."""
        n = self.num_nodes
        E2 = len(self._slot_edge)
        P = len(pins)
        if E2 + P > len(self._indices):  # (more pins than a side has ports: make room)
            self._indices = np.concatenate([self._indices[:E2], np.empty(P, self._indices.dtype)])
            self._data = np.empty(E2 + P)
        self._indices[E2:E2 + P] = pins
        data = self._data[:E2 + P]  # reused: a search graph lives for one Steiner tree
        step = 1 << 20  # (in pieces: np.take copies its indices)
        for k in range(0, E2, step):
            np.take(cost, self._slot_edge[k:k + step], out=data[k:min(k + step, E2)])
        data[E2:] = pin_cost
        indptr = np.append(self._indptr, E2 + P).astype(self._indptr.dtype)
        return sparse.csr_matrix((data, self._indices[:E2 + P], indptr), shape=(n + 1, n + 1))

    def node_elem(self, m):
        m = np.asarray(m)
        return (m // self.N) * self.NE + m % self.N

    def edge_ids(self, a, b) -> np.ndarray:
        """The (undirected) edges joining nodes ``a[k]`` and ``b[k]``."""
        a, b = np.asarray(a, np.int64), np.asarray(b, np.int64)
        lo, hi = self._indptr[a].astype(np.int64), self._indptr[a + 1].astype(np.int64)
        k = np.minimum(lo[:, None] + np.arange(self._deg), hi[:, None] - 1)
        at = np.argmax(self._indices[k] == b[:, None], axis=1)
        return self._slot_edge[k[np.arange(len(a)), at]].astype(np.int64)

    def near(self, sources: np.ndarray, radius: float) -> np.ndarray | None:
        """Sorted nodes of the lattice squares within ``radius`` (lattice units) of a source, or
        None when that is much of the sheet. Every node a path of cost ≤ radius reaches from the
        sources is among them: an edge costs at least its length (module docstring), so such a
        node is within ``radius`` of a source, and so is its tile's square."""
        nx, ny = self._nx, self._ny
        per_square = 2 * _NL * self.L  # (two tiles a square, on every layer)
        if not radius < max(nx, ny) or _SUBGRAPH * 9 * per_square > self.num_nodes:
            return None  # far, or a small sheet (a few times 3 × 3 squares): the whole graph is as cheap
        r = int(np.floor(radius)) + 1
        if _SUBGRAPH * min(2 * r + 1, nx) * min(2 * r + 1, ny) * per_square > self.num_nodes:
            return None
        m = sources % self.N
        px, py = self.g.node_xy[m, 0], self.g.node_xy[m, 1]
        sx, sy = np.divmod(self._tile_sq[m // _NL], ny)
        span = np.arange(-r, r + 1)
        qx = np.clip(sx[:, None] + span, 0, nx - 1)  # (clipped: repeats, harmless)
        qy = np.clip(sy[:, None] + span, 0, ny - 1)
        gx = np.maximum(np.maximum(qx - px[:, None], px[:, None] - (qx + 1)), 0.0)
        gy = np.maximum(np.maximum(qy - py[:, None], py[:, None] - (qy + 1)), 0.0)
        reach = radius * radius * (1 + 1e-9) + 1e-12
        ok = gx[:, :, None] ** 2 + gy[:, None, :] ** 2 <= reach
        squares = np.unique((qx[:, :, None] * ny + qy[:, None, :])[ok])
        lo, hi = self._sq_ptr[squares], self._sq_ptr[squares + 1]
        cnt = hi - lo
        total = int(cnt.sum())
        if _SUBGRAPH * total * _NL * self.L > self.num_nodes:
            return None
        at = np.repeat(lo - np.cumsum(cnt) + cnt, cnt) + np.arange(total)
        tiles = np.sort(self._sq_tiles[at])
        local = (tiles[:, None] * _NL + np.arange(_NL)).ravel()
        return (np.arange(self.L)[:, None] * self.N + local[None, :]).ravel()

    def bounded_search(self, G: sparse.csr_matrix, sources: np.ndarray, limit: float):
        """Multi-source Dijkstra on ``G`` up to ``limit`` (scipy's, min_only), run on the sub-graph
        of the nodes near the sources (:meth:`near`): the same distances and predecessors as on all
        of ``G`` (the sub-graph keeps the nodes' order, and scipy's queue orders by distance, then
        node), at the cost of the nodes searched. ``sources`` may be the virtual source alone, whose
        row in ``G`` lists the pins. Returns (nodes, distances, predecessors), ``nodes`` None when
        the search ran on all of G."""
        sources = np.atleast_1d(np.asarray(sources, np.int64))
        virtual = sources == self.num_nodes
        around = sources[~virtual]
        if virtual.any():
            around = np.concatenate([around, G.indices[G.indptr[-2]:G.indptr[-1]]])  # and the pins
        region = self.near(around, limit)
        if region is not None and virtual.any():
            region = np.append(region, self.num_nodes)
        if region is None:
            d, p, _ = dijkstra(G, directed=True, indices=sources, min_only=True, return_predecessors=True,
                               limit=limit)
            return None, d, p
        g2l = self._g2l
        g2l[region] = np.arange(len(region), dtype=np.int32)
        try:
            lo = G.indptr[region].astype(np.int64)
            cnt = G.indptr[region + 1] - lo
            slots = np.repeat(lo - np.cumsum(cnt) + cnt, cnt) + np.arange(int(cnt.sum()))
            cols = g2l[G.indices[slots]]
            keep = cols >= 0
            row = np.repeat(np.arange(len(region)), cnt)[keep]
            indptr = np.concatenate([[0], np.cumsum(np.bincount(row, minlength=len(region)))]).astype(np.int32)
            sub = sparse.csr_matrix((G.data[slots[keep]], cols[keep], indptr), shape=(len(region), len(region)))
            src = g2l[sources]
        finally:
            g2l[region] = -1
        d, p, _ = dijkstra(sub, directed=True, indices=src, min_only=True, return_predecessors=True, limit=limit)
        p = np.where(p >= 0, region[np.maximum(p, 0)], p).astype(np.int32)
        return region, d, p


def _steiner(lay: _Layered, cost: np.ndarray, node_cost: np.ndarray, pins: np.ndarray, terminals, multi_pin: bool):
    """Iterated shortest paths from the pin candidates to every terminal (module docstring).

    A virtual source joins the pin candidates, and a terminal is reached at a candidate port
    ``c`` at the distance of ``c`` plus the cost of ``c`` (the port it uses as its pad): the
    terminal is a sink, no route passes through it. Returns (tree nodes, tree edges, pad node per
    terminal, pin nodes used) or None when some terminal cannot be reached at all.

    ``dist`` holds upper bounds of the distances to the tree, exact at every node whose distance
    is at most ``exact``. Each new path is searched from as far as :data:`REACH`, which keeps
    ``exact`` at least REACH: a node whose distance to the grown tree is at most REACH is within
    REACH of the new path or was as near the older tree. A pick whose bound is at most ``exact``
    is the nearest terminal; otherwise the tree is searched from anew as far as that bound (at
    least twice as far as before), after which it is. So every pick is the terminal nearest to
    the tree, with searches of REACH around each path and a whole-tree search only where the
    nearest terminal is farther (the first pick from the pins, jumps between clusters). A search
    runs on the lattice squares within its limit of its sources only
    (:meth:`_Layered.bounded_search`). Ties go to the first terminal and the first candidate
    port: deterministic.
    """
    T = len(terminals)
    n0 = lay.num_nodes
    src = n0
    G = lay.search_graph(cost, pins, node_cost[pins] + _TINY)
    cand = np.concatenate([np.asarray(c, np.int64) for _, c in terminals]) if T else np.zeros(0, np.int64)
    sizes = np.array([len(c) for _, c in terminals], dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    owner = np.repeat(np.arange(T), sizes)
    cand_cost = node_cost[cand] + _TINY
    in_tree = np.zeros(n0 + 1, dtype=bool)
    in_tree[src] = True
    far = max(lay._nx, lay._ny)  # a limit beyond this searches the whole sheet

    def search(sources, limit):  # distances from ``sources`` as far as ``limit``, merged into dist
        region, d2, p2 = lay.bounded_search(G, sources, limit)
        if region is None:
            better = d2 < dist
            dist[better] = d2[better]
            pred[better] = p2[better]
        else:
            better = d2 < dist[region]
            at = region[better]
            dist[at] = d2[better]
            pred[at] = p2[better]
        dist[sources] = 0.0

    if multi_pin:
        dist, pred = dijkstra(G, directed=True, indices=src, return_predecessors=True)
        exact = np.inf
    else:  # (the first pick searches from the pins as far as it needs)
        dist = np.full(n0 + 1, np.inf)
        pred = np.full(n0 + 1, -9999, dtype=np.int32)
        exact = 0.0
    tree_edges: list[np.ndarray] = []
    pads = np.full(T, -1, dtype=np.int64)
    remaining = np.ones(T, dtype=bool)
    pins_used: list[int] = []
    for _ in range(T):
        while True:
            via = dist[cand] + cand_cost
            via[~remaining[owner]] = np.inf
            dv = np.minimum.reduceat(via, starts)
            t = int(np.argmin(dv))  # the nearest terminal, the first of equals
            if dv[t] <= exact:
                break
            if not np.isfinite(exact):
                return None  # complete distances, and still out of reach
            limit = max(2.0 * exact, 2.0 * REACH, float(dv[t]) * (1.0 + 1e-9) if np.isfinite(dv[t]) else 0.0)
            limit = limit if limit < far else np.inf
            search(np.flatnonzero(in_tree), limit)  # the whole tree (the pins' source before a pin is fixed)
            exact = limit
        k = starts[t] + int(np.argmin(via[starts[t]:starts[t] + sizes[t]]))
        path = [int(cand[k])]  # back from the terminal's pad to the tree
        while not in_tree[path[-1]]:
            path.append(int(pred[path[-1]]))
        first = path[-1] == src
        if first:
            path.pop()
            pins_used.append(path[-1])
        path_arr = np.array(path, dtype=np.int64)
        pads[t] = path[0]
        remaining[t] = False
        if len(path) > 1:
            tree_edges.append(lay.edge_ids(path_arr[1:], path_arr[:-1]))
        in_tree[path_arr] = True
        if not remaining.any():
            break
        if first and not multi_pin:
            in_tree[src] = False  # the pin is fixed: distances to the tree replace those to the pins
            dist = np.full(n0 + 1, np.inf)
            pred = np.full(n0 + 1, -9999, dtype=np.int32)
            search(path_arr, REACH)  # (the tree is this path)
            exact = REACH
            continue
        search(path_arr, REACH)
        exact = min(exact, REACH)
    nodes = np.flatnonzero(in_tree[:n0])
    edges = np.concatenate(tree_edges) if tree_edges else np.zeros(0, np.int64)
    return nodes, np.unique(edges), pads, pins_used


def _costs(lay: _Layered, occ: np.ndarray, hist: np.ndarray, pres: float):
    """Edge and node costs of the negotiation (module docstring) from the elements' conflict
    counts ``occ`` and history ``hist``. An edge none of whose elements has either costs
    ``length + δ``; only the edges at elements that have are evaluated."""
    cost = lay.base_cost()
    hot = np.flatnonzero((occ != 0) | (hist != 0))
    if len(hot):
        layer, e = np.divmod(hot, lay.NE)
        seg = e >= lay.N
        nodes = layer[~seg] * lay.N + e[~seg]
        lo = lay._indptr[nodes].astype(np.int64)
        cnt = lay._indptr[nodes + 1] - lo
        slots = np.repeat(lo - np.cumsum(cnt) + cnt, cnt) + np.arange(int(cnt.sum()))
        at = np.unique(np.concatenate([layer[seg] * lay.S + (e[seg] - lay.N), lay._slot_edge[slots]]))
        el = lay.edge_elem(at)
        ue, ve = (lay.node_elem(x) for x in lay.edge_ends(at))
        seg_el = el >= 0
        occ_e = np.where(seg_el, occ[np.maximum(el, 0)], 0.0) + occ[ue] + occ[ve]
        h_e = np.where(seg_el, hist[np.maximum(el, 0)], 0.0) + hist[ue] + hist[ve]
        cost[at] = cost[at] * (1.0 + h_e) * (1.0 + pres * occ_e)
    ne = lay.node_elems
    o = occ[ne]
    node_cost = _DELTA * (1.0 + hist[ne]) * (1.0 + pres * o) + 10.0 * _DELTA * pres * o
    return cost, node_cost


def _negotiate(g, nets, pin_nodes, pin_at, L, connector, max_rounds, extra_pins) -> Wiring:
    lay = _layered(g, L)
    NEL = L * lay.NE
    n_nets = len(nets)
    problems: list[dict] = []
    if n_nets > len(pin_nodes):
        problems.append({
            "nets": [n["id"] for n in nets], "group": None,
            "reason": f"{n_nets} nets need {n_nets} pins but the {connector} side has room for {len(pin_nodes)}",
            "fix": "a connector on a longer side (--connector), or fewer groups",
        })
    for n in nets:
        for k, cand in n["terminals"]:
            if not len(cand):
                problems.append({"nets": [n["id"]], "group": n["group"],
                                 "reason": f"actuator {k} has no room for a pad at clearance {g.clearance:g}",
                                 "fix": "a smaller clearance"})
    if problems:
        return _result(g, lay, nets, {}, pin_nodes, pin_at, L, connector, False, tuple(problems), 0)

    def targets(el):  # the elements in conflict with the elements el, once per conflict
        return g.conflict_targets(el, lay.NE)

    hist = np.zeros(NEL)
    routes: dict[int, tuple] = {}
    pres = PRESSURE[0]
    order = sorted(range(n_nets), key=lambda i: -len(nets[i]["terminals"]))
    todo = list(order)
    rng = np.random.default_rng(SEED)
    conflicted: set = set()
    rounds = 0
    first_conflicts = 0  # nets in conflict after the first round (before negotiation)
    occ = np.zeros(NEL)  # per element: routed nets' elements in conflict with it, kept incrementally
    els: dict[int, np.ndarray] = {}
    for rounds in range(1, max_rounds + 1):
        for i in todo:
            if i in els:
                np.subtract.at(occ, targets(els[i]), 1.0)
            cost, node_cost = _costs(lay, occ, hist, pres)
            r = _steiner(lay, cost, node_cost, pin_nodes, nets[i]["terminals"], nets[i]["id"] in extra_pins)
            del cost
            if r is None:
                problems.append({"nets": [nets[i]["id"]], "group": nets[i]["group"],
                                 "reason": f"net {nets[i]['id']} cannot reach all its actuators", "fix": None})
                return _result(g, lay, nets, routes, pin_nodes, pin_at, L, connector, False, tuple(problems), rounds)
            routes[i] = r
            nodes, edges, _, _ = r
            ee = lay.edge_elem(edges)
            el = np.unique(np.concatenate([lay.node_elem(nodes), ee[ee >= 0]]))
            els[i] = el
            np.add.at(occ, targets(el), 1.0)
        # Conflicts: elements used by one net and conflicting with another's.
        bad = np.zeros(NEL, dtype=bool)
        conflicted = set()
        for i, el in els.items():
            if not len(el):
                continue
            t = targets(el)
            k = np.minimum(np.searchsorted(el, t), len(el) - 1)
            own = np.bincount(k[el[k] == t], minlength=len(el))  # the net's own conflicts at el
            hit = el[(occ[el] - own) > 0]
            if len(hit):
                conflicted.add(i)
                bad[hit] = True
        if rounds == 1:
            first_conflicts = len(conflicted)
        if not conflicted:
            return _result(g, lay, nets, routes, pin_nodes, pin_at, L, connector, True, (), rounds,
                           first_conflicts=first_conflicts)
        hist[bad] += HISTORY
        pres *= PRESSURE[1]
        # Re-route the nets in conflict, in a new order each round (breaks oscillations).
        todo = [i for i in order if i in conflicted]
        rng.shuffle(todo)
    names = sorted(nets[i]["id"] for i in conflicted)
    problems.append({
        "nets": names, "group": None,
        "reason": f"nets {', '.join(map(str, names))} still cross or come closer than the clearance "
                  f"after {max_rounds} rounds on {L} layer{'s' if L > 1 else ''}",
        "fix": None,
    })
    return _result(g, lay, nets, routes, pin_nodes, pin_at, L, connector, False, tuple(problems), rounds,
                   conflicted={nets[i]["id"] for i in conflicted}, first_conflicts=first_conflicts)


def _with_fix(w: Wiring, sheet, actuators, layers, connector, clearance, holes, max_rounds) -> Wiring:
    """Try another layer, then a second pin for the nets in conflict; name what works."""
    if any(p.get("fix") for p in w.problems):
        return w
    fix = None
    if layers < MAX_LAYERS:
        trial = route_wiring(sheet, actuators, layers=layers + 1, connector=connector, clearance=clearance,
                             holes=holes, max_rounds=max_rounds, find_fix=False)
        if trial.routed:
            fix = f"another layer: {layers + 1} layers route every net"
    if fix is None:
        nets = w.info.get("conflicted", set())
        trial = route_wiring(sheet, actuators, layers=layers, connector=connector, clearance=clearance, holes=holes,
                             max_rounds=max_rounds, find_fix=False, extra_pins=tuple(nets))
        if trial.routed and nets:
            fix = f"a second pin for net{'s' if len(nets) > 1 else ''} {', '.join(map(str, sorted(nets)))}"
    probs = tuple(dict(p, fix=fix if p.get("fix") is None else p["fix"]) for p in w.problems)
    return Wiring(w.sheet, w.layers, w.connector, w.clearance, w.nets, False, probs, w.iterations, w.info)


def _xy(p) -> list:
    return [round(float(p[0]), 6), round(float(p[1]), 6)]


def _result(g, lay, nets, routes, pin_nodes, pin_at, L, connector, routed, problems, rounds, conflicted=(),
            first_conflicts=0) -> Wiring:
    out = []
    at_of = {int(n): a for n, a in zip(pin_nodes.tolist(), pin_at)}
    for i, net in enumerate(nets):
        entry = {"id": net["id"], "group": net["group"], "pin": None, "pins": [], "segments": [], "vias": [],
                 "pads": [], "length": 0.0}
        r = routes.get(i)
        if r is not None:
            nodes, edges, pads, pins_used = r
            length = 0.0
            for n in pins_used:  # stub from the boundary to the pin's port
                at = at_of[int(n)]
                entry["pins"].append(_xy(at))
                entry["segments"].append({"layer": 1, "from": _xy(at), "to": _xy(g.node_xy[n % lay.N])})
                length += float(np.linalg.norm(g.node_xy[n % lay.N] - at))
            entry["pin"] = entry["pins"][0] if entry["pins"] else None
            ua, va = lay.edge_ends(edges)
            for a, b, via, el in zip(ua.tolist(), va.tolist(), lay.is_via(edges).tolist(),
                                     lay.edge_length(edges).tolist()):
                if via:
                    entry["vias"].append(_xy(g.node_xy[a % lay.N]))
                    continue
                entry["segments"].append({"layer": a // lay.N + 1, "from": _xy(g.node_xy[a % lay.N]),
                                          "to": _xy(g.node_xy[b % lay.N])})
                length += float(el)
            entry["pads"] = sorted(({"actuator": k, "at": _xy(g.node_xy[int(p) % lay.N]), "layer": 1}
                                    for (k, _), p in zip(net["terminals"], pads.tolist())),
                                   key=lambda d: d["actuator"])
            entry["length"] = length
        out.append(entry)
    return Wiring(g.sheet, L, connector, g.clearance, tuple(out), routed, tuple(problems), rounds,
                  {"conflicted": set(conflicted), "first_conflicts": int(first_conflicts)})


def wiring_for_plan(p, *, layers: int = DEFAULT_LAYERS, connector: str = "left",
                    clearance: float = DEFAULT_CLEARANCE, strict: bool = False) -> Wiring:
    """The wiring of a :class:`planner.pipeline.Plan`: its actuators, holes in the thread model."""
    return route_wiring(p.sheet, plan_actuators(p), layers=layers, connector=connector, clearance=clearance,
                        holes=p.threading is not None, strict=strict)
