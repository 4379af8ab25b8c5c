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
  than ``clearance`` (crossing segments are at distance 0); a sparse symmetric matrix over all
  elements holds them. Elements of different tiles never conflict (they are at least
  ``2 · clearance`` apart), so the matrix is built tile by tile, vectorised over tiles.
* **Terminals.** An edge actuator's pad is one of the ports next to its hinge on either tile, a
  thread actuator's one of the ports of its tile next to its edge, both on the top layer; a net's
  pin is one of the top-layer ports next to a boundary edge of the connector side, joined to the
  boundary by a short stub. Each terminal is a virtual sink reached from its candidate ports, so a
  route picks its pad and never passes through a terminal.
* **Steiner trees.** Each net is routed by iterated shortest paths (Takahashi–Matsuyama): start
  from the pin candidates, repeatedly join the terminal nearest to the tree by a shortest path
  (scipy's Dijkstra); the first join fixes the pin. Distances to the tree are updated
  incrementally from each new path (Dijkstra from the path, limited by the nearest remaining
  terminal's bound, which keeps every pick exact), so a net of T terminals costs two complete
  searches and T small ones. Terminals are taken in an order of the sheet and the re-routing
  order is shuffled with a fixed seed: the same wiring in every run and process.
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
from functools import lru_cache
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


@dataclass(frozen=True, eq=False)
class RoutingGraph:
    """The channels of one sheet on one layer (module docstring), struct-of-arrays.

    Nodes ``f · NL + k`` are tile f's ports (``node_edge`` the tile edge they sit by, -1 for the
    centroid, ``node_lane`` the lane index counted from the edge's lower vertex). Segments join
    two nodes (``seg_kind`` 0 inside a tile, 1 straight across a hinge ``seg_edge``). Elements are
    nodes then segments; ``conflicts`` (elements × elements, with the diagonal) marks elements of
    one layer closer than the clearance.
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
    conflicts: sparse.csr_matrix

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


def routing_graph(sheet: Sheet, clearance: float = DEFAULT_CLEARANCE, holes: bool = False) -> RoutingGraph:
    """The routing graph of ``sheet`` (cached per sheet size, clearance and holes)."""
    return _routing_graph(sheet.nx, sheet.ny, float(clearance), bool(holes))


@lru_cache(maxsize=8)
def _routing_graph(nx: int, ny: int, c: float, holes: bool) -> RoutingGraph:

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
    pa, pb = xy[:, i], xy[:, j]  # (F, P, 2)
    seg_ok = valid[:, i] & valid[:, j]
    if holes:
        dseg = _point_segment_distance(hc[:, None, :, :], pa[:, :, None, :], pb[:, :, None, :]).min(axis=2)
        seg_ok &= dseg >= HOLE_RADIUS + c - 1e-9
    # Straight across hinges: port (edge, lane) of the left tile to the same on the right tile.
    ef = s.edges_faces
    hinge = np.flatnonzero(s.edges_is_hinge)
    local_of = np.full((F, s.num_edges), -1, dtype=np.int64)  # local slot base of edge e in tile f
    for k in range(3):
        local_of[np.arange(F), fe[:, k]] = k * nl
    cu, cv, ce = [], [], []
    for m in range(nl):
        fl, fr = ef[hinge, 0], ef[hinge, 1]
        # Slot m of either tile is lane m counted from the hinge's lower vertex (see ``t``).
        cu.append(fl * _NL + local_of[fl, hinge] + m)
        cv.append(fr * _NL + local_of[fr, hinge] + m)
        ce.append(hinge)
    cu, cv, ce = np.concatenate(cu), np.concatenate(cv), np.concatenate(ce)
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
    intra_u = (np.arange(F)[:, None] * _NL + i[None, :])
    intra_v = (np.arange(F)[:, None] * _NL + j[None, :])
    keep = seg_ok.ravel()
    seg_u = np.concatenate([intra_u.ravel()[keep], cu[c_ok]])
    seg_v = np.concatenate([intra_v.ravel()[keep], cv[c_ok]])
    seg_kind = np.concatenate([np.zeros(int(keep.sum()), np.int8), np.ones(int(c_ok.sum()), np.int8)])
    seg_edge = np.concatenate([np.full(int(keep.sum()), -1), ce[c_ok]])
    seg_len = np.linalg.norm(flat_xy[seg_u] - flat_xy[seg_v], axis=1)
    N = F * _NL
    S = len(seg_u)
    # Conflicts, tile by tile: local elements = nodes, intra segments, crossing segments at its ports.
    P = len(_PAIRS)
    intra_id = np.full(F * P, -1, dtype=np.int64)
    intra_id[keep] = N + np.arange(int(keep.sum()))
    intra_id = intra_id.reshape(F, P)
    cross_id = N + int(keep.sum()) + np.arange(int(c_ok.sum()))
    cross_local = np.full((F, 3 * nl), -1, dtype=np.int64)  # crossing element at local port slot
    # The port across each edge (also where there is none, so that every tile has the same local geometry).
    cross_other = (ports - 2 * c * inward[:, :, None, :]).reshape(F, 3 * nl, 2)
    for uu, vv, cid in zip((cu[c_ok], cv[c_ok]), (cv[c_ok], cu[c_ok]), (cross_id, cross_id)):
        cross_local[uu // _NL, uu % _NL] = cid
        cross_other[uu // _NL, uu % _NL] = flat_xy[vv]
    E = _NL + P + 3 * nl
    ids = np.concatenate([np.arange(F)[:, None] * _NL + np.arange(_NL)[None, :], intra_id, cross_local], axis=1)
    ids[:, :_NL] = np.where(valid, ids[:, :_NL], -1)
    ea = np.concatenate([xy, pa, xy[:, : 3 * nl]], axis=1)  # (F, E, 2) element start
    eb = np.concatenate([xy, pb, cross_other], axis=1)  # element end
    li, lj = np.triu_indices(E)
    # Tiles are congruent: those with the right angle at the same corner and the same lane
    # direction on each edge have the same local pattern, computed once per class.
    right = np.argmax(np.abs(np.einsum("fki,fki->fk", np.roll(A, -1, 1) - A, np.roll(A, 1, 1) - A)) < 1e-9, axis=1)
    cls_key = right * 8 + (lo_first * [1, 2, 4]).sum(axis=1)
    keys, rep, cls = np.unique(cls_key, return_index=True, return_inverse=True)
    dist = segment_distance(ea[rep][:, li], eb[rep][:, li], ea[rep][:, lj], eb[rep][:, lj])  # (classes, pairs)
    gi, gj = ids[:, li], ids[:, lj]
    hit = (dist < c - 1e-9)[cls.ravel()] & (gi >= 0) & (gj >= 0)
    rows, cols = gi[hit], gj[hit]
    M = sparse.coo_matrix((np.ones(len(rows), np.int8), (rows, cols)), shape=(N + S, N + S)).tocsr()
    M = ((M + M.T) > 0).astype(np.int8).tocsr()
    M.setdiag(1)
    M = M.tocsr()
    M.eliminate_zeros()
    for a in (flat_xy, node_edge, node_lane, node_valid, seg_u, seg_v, seg_kind, seg_edge, seg_len):
        a.setflags(write=False)
    return RoutingGraph(
        s, c, holes, flat_xy, np.repeat(np.arange(F), _NL), node_edge.ravel(), node_lane.ravel(), node_valid,
        seg_u, seg_v, seg_kind, seg_edge, seg_len, M,
    )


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


class _Layered:
    """The routing graph on L layers with vias, as arrays for cost evaluation."""

    def __init__(self, g: RoutingGraph, L: int):
        N, S = g.num_nodes, len(g.seg_u)
        NE = N + S
        self.N, self.NE, self.L = N, NE, L
        valid_nodes = np.flatnonzero(g.node_valid)
        us, vs, elem, length, kind = [], [], [], [], []
        for l in range(L):
            us.append(g.seg_u + l * N)
            vs.append(g.seg_v + l * N)
            elem.append(N + np.arange(S) + l * NE)
            length.append(g.seg_len)
            kind.append(np.zeros(S, np.int8))
        for l in range(L - 1):
            us.append(valid_nodes + l * N)
            vs.append(valid_nodes + (l + 1) * N)
            elem.append(np.full(len(valid_nodes), -1))
            length.append(np.full(len(valid_nodes), VIA_COST))
            kind.append(np.ones(len(valid_nodes), np.int8))
        self.u = np.concatenate(us)
        self.v = np.concatenate(vs)
        self.elem = np.concatenate(elem)
        self.length = np.concatenate(length)
        self.is_via = np.concatenate(kind).astype(bool)
        # Node element of a layered node n is l·NE + (n mod N).
        self.u_elem = (self.u // N) * NE + self.u % N
        self.v_elem = (self.v // N) * NE + self.v % N
        self.conflicts = sparse.kron(sparse.identity(L, dtype=np.int8, format="csr"), g.conflicts, format="csr")
        self.num_nodes = L * N
        # Edge lookup for paths: (a, b) -> edge index.
        key = np.concatenate([self.u * self.num_nodes + self.v, self.v * self.num_nodes + self.u])
        order = np.argsort(key)
        self._keys = key[order]
        self._eids = np.concatenate([np.arange(len(self.u))] * 2)[order]
        # CSR structure of the directed search graph (each edge both ways) and one more row, the
        # virtual source of the pins: built once, so a search graph only permutes its costs.
        n = self.num_nodes
        E2 = 2 * len(self.u)
        probe = sparse.csr_matrix((np.arange(1, E2 + 1, dtype=np.float64),
                                   (np.concatenate([self.u, self.v]), np.concatenate([self.v, self.u]))),
                                  shape=(n, n))
        assert probe.nnz == E2, "parallel edges in the routing graph"
        probe.sort_indices()
        self._perm = probe.data.astype(np.int64) - 1  # csr slot -> directed edge (u→v first, then v→u)
        self._indices = probe.indices.astype(np.int32)
        self._indptr = probe.indptr.astype(np.int32)

    def search_graph(self, cost: np.ndarray, pins: np.ndarray, pin_cost: np.ndarray) -> sparse.csr_matrix:
        """The layers with edge costs ``cost`` (both ways) and a virtual source (node
        ``num_nodes``) joined to ``pins`` at ``pin_cost``."""
        n = self.num_nodes
        data = np.concatenate([np.concatenate([cost, cost])[self._perm], pin_cost])
        indices = np.concatenate([self._indices, np.asarray(pins, np.int32)])
        indptr = np.concatenate([self._indptr, [len(self._indices) + len(pins)]]).astype(np.int32)
        return sparse.csr_matrix((data, indices, indptr), shape=(n + 1, n + 1))

    def node_elem(self, n):
        n = np.asarray(n)
        return (n // self.N) * self.NE + n % self.N

    def edge_ids(self, a, b) -> np.ndarray:
        k = np.asarray(a) * self.num_nodes + np.asarray(b)
        return self._eids[np.searchsorted(self._keys, k)]


def _steiner(lay: _Layered, cost: np.ndarray, node_cost: np.ndarray, pins: np.ndarray, terminals, multi_pin: bool):
    """Iterated shortest paths from the pin candidates to every terminal (module docstring).

    A virtual source joins the pin candidates, and a terminal is reached at a candidate port
    ``c`` at the distance of ``c`` plus the cost of ``c`` (the port it uses as its pad): the
    terminal is a sink, no route passes through it. Returns (tree nodes, tree edges, pad node per
    terminal, pin nodes used) or None when some terminal cannot be reached at all.

    Distances to the tree are kept as upper bounds. The first search (from the pins) and the one
    after the pin is fixed are complete; afterwards each new path is searched from only as far
    as the nearest remaining terminal's bound: whatever the path brings closer than that is
    found, so the next pick is exact (the same trees as complete searches, far fewer nodes
    visited). Ties go to the first terminal and the first candidate port: deterministic.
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
    dist, pred = dijkstra(G, directed=True, indices=src, return_predecessors=True)
    horizon = np.inf
    tree_edges: list[np.ndarray] = []
    pads = np.full(T, -1, dtype=np.int64)
    remaining = np.ones(T, dtype=bool)
    pins_used: list[int] = []
    for _ in range(T):
        via = dist[cand] + cand_cost
        via[~remaining[owner]] = np.inf
        dv = np.minimum.reduceat(via, starts)
        t = int(np.argmin(dv))  # the nearest terminal, the first of equals
        if not np.isfinite(dv[t]) or dv[t] > horizon:
            if not np.isfinite(horizon):
                return None  # complete distances, and still out of reach
            horizon = np.inf  # (not reached: the horizon is the nearest bound) search completely
            new = np.flatnonzero(in_tree)
            d2, p2, _ = dijkstra(G, directed=True, indices=new, min_only=True, return_predecessors=True)
            better = d2 < dist
            dist[better] = d2[better]
            pred[better] = p2[better]
            dist[new] = 0.0
            via = dist[cand] + cand_cost
            via[~remaining[owner]] = np.inf
            dv = np.minimum.reduceat(via, starts)
            t = int(np.argmin(dv))
            if not np.isfinite(dv[t]):
                return None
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
            in_tree[src] = False  # the pin is fixed: grow from the tree only
            new = np.flatnonzero(in_tree)
            dist = np.full(n0 + 1, np.inf)
            pred = np.full(n0 + 1, -9999, dtype=np.int32)
            horizon = np.inf
        else:
            # Search the new path as far as the nearest remaining bound (docstring).
            via = dist[cand] + cand_cost
            via[~remaining[owner]] = np.inf
            horizon = float(via.min()) * (1.0 + 1e-9)
            new = path_arr
        d2, p2, _ = dijkstra(G, directed=True, indices=new, min_only=True, return_predecessors=True, limit=horizon)
        better = d2 < dist
        dist[better] = d2[better]
        pred[better] = p2[better]
        dist[new] = 0.0
    nodes = np.flatnonzero(in_tree[:n0])
    edges = np.concatenate(tree_edges) if tree_edges else np.zeros(0, np.int64)
    return nodes, np.unique(edges), pads, pins_used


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
    use = np.zeros((NEL, n_nets), dtype=np.int16)
    hist = np.zeros(NEL)
    routes: dict[int, tuple] = {}
    pres = PRESSURE[0]
    order = sorted(range(n_nets), key=lambda i: -len(nets[i]["terminals"]))
    todo = list(order)
    rng = np.random.default_rng(SEED)
    conflicted: set = set()
    rounds = 0
    first_conflicts = 0  # nets in conflict after the first round (before negotiation)
    occ = np.zeros(NEL)  # per element: other nets' elements in conflict with it, kept incrementally
    els: dict[int, np.ndarray] = {}
    C = lay.conflicts
    for rounds in range(1, max_rounds + 1):
        for i in todo:
            if i in els:
                use[els[i], i] = 0
                occ -= np.asarray(C[els[i]].sum(axis=0)).ravel()
            occ_e = np.where(lay.elem >= 0, occ[np.maximum(lay.elem, 0)], 0) + occ[lay.u_elem] + occ[lay.v_elem]
            h_e = np.where(lay.elem >= 0, hist[np.maximum(lay.elem, 0)], 0) + hist[lay.u_elem] + hist[lay.v_elem]
            cost = (lay.length + _DELTA) * (1.0 + h_e) * (1.0 + pres * occ_e)
            ne = lay.node_elem(np.arange(lay.num_nodes))
            node_cost = _DELTA * (1.0 + hist[ne]) * (1.0 + pres * occ[ne]) + 10.0 * _DELTA * pres * occ[ne]
            r = _steiner(lay, cost, node_cost, pin_nodes, nets[i]["terminals"], nets[i]["id"] in extra_pins)
            if r is None:
                problems.append({"nets": [nets[i]["id"]], "group": nets[i]["group"],
                                 "reason": f"net {nets[i]['id']} cannot reach all its actuators", "fix": None})
                return _result(g, lay, nets, routes, pin_nodes, pin_at, L, connector, False, tuple(problems), rounds)
            routes[i] = r
            nodes, edges, _, _ = r
            el = np.unique(np.concatenate([lay.node_elem(nodes), lay.elem[edges][lay.elem[edges] >= 0]]))
            use[el, i] = 1
            els[i] = el
            occ += np.asarray(C[el].sum(axis=0)).ravel()
        # Conflicts: elements used by one net and conflicting with another's.
        total = use.sum(axis=1)
        occ = lay.conflicts @ total
        own = lay.conflicts @ use  # (NEL, nets)
        bad = (use > 0) & ((occ[:, None] - own) > 0)
        conflicted = set(np.flatnonzero(bad.any(axis=0)).tolist())
        if rounds == 1:
            first_conflicts = len(conflicted)
        if not conflicted:
            return _result(g, lay, nets, routes, pin_nodes, pin_at, L, connector, True, (), rounds,
                           first_conflicts=first_conflicts)
        hist[bad.any(axis=1)] += HISTORY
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
            for e in edges.tolist():
                a, b = int(lay.u[e]), int(lay.v[e])
                if lay.is_via[e]:
                    entry["vias"].append(_xy(g.node_xy[a % lay.N]))
                    continue
                entry["segments"].append({"layer": a // lay.N + 1, "from": _xy(g.node_xy[a % lay.N]),
                                          "to": _xy(g.node_xy[b % lay.N])})
                length += float(lay.length[e])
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
