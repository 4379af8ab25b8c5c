"""Folded states: rigid placement of every tile from the fold angles (paper §3.1, docs/design.md §2).

Fix a root tile, walk the dual graph, compose one rotation per hinge crossed: crossing hinge u→v
into the tile on its left rotates that tile by +ρ about the directed line u→v (valley > 0 lifts
the neighbour towards +z, FOLD's ``edges_foldAngle`` rule). The state is valid iff every interior
vertex closes: ``Π_k Rot(d_k, ρ_k) = I`` over its hinges in counter-clockwise order, d_k the flat
outgoing directions (equivalent to the paper's ``Π Rx(ρ_k) Rz(θ_k) = I``). The residual is the
full Frobenius norm ``‖F − I‖``: the skew part alone vanishes for a rotation by π.

Everything is vectorised over tiles: tiles joined by flat hinges form rigid facets, the walk runs
on the facet graph (scipy's BFS), and transforms are composed one facet level at a time (O(F)
work in O(depth) numpy calls, no Python loop over tiles).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order, connected_components, shortest_path

from .design import Design
from .errors import DesignError
from .sheet import Sheet

#: Closure tolerance for a design to be valid (the samples close to ~1e-15).
CLOSURE_TOL = 1e-9


def rotations(axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rodrigues: (..., 3, 3) rotations by ``angles`` (radians) about unit ``axes`` (..., 3)."""
    x, y, z = axes[..., 0], axes[..., 1], axes[..., 2]
    c, s = np.cos(angles), np.sin(angles)
    C = 1.0 - c
    R = np.empty(axes.shape[:-1] + (3, 3))
    R[..., 0, 0] = c + x * x * C
    R[..., 0, 1] = x * y * C - z * s
    R[..., 0, 2] = x * z * C + y * s
    R[..., 1, 0] = y * x * C + z * s
    R[..., 1, 1] = c + y * y * C
    R[..., 1, 2] = y * z * C - x * s
    R[..., 2, 0] = z * x * C - y * s
    R[..., 2, 1] = z * y * C + x * s
    R[..., 2, 2] = c + z * z * C
    return R


@dataclass(frozen=True)
class SpanningTree:
    """BFS tree of the dual graph: each tile's parent tile, the hinge crossed, and BFS levels.

    ``levels`` lists the tiles at depth 1, 2, … so transforms can be composed one level at a
    time (each tile touched once).
    """

    root: int
    parent: np.ndarray  # (F,), root's parent is itself
    hinge: np.ndarray  # (F,), -1 for the root
    left: np.ndarray  # (F,) bool: the tile is on the left of its hinge's u→v
    levels: tuple[np.ndarray, ...]


@lru_cache(maxsize=32)
def spanning_tree(sheet: Sheet, root: int) -> SpanningTree:
    ef = sheet.edges_faces
    h = sheet.hinges
    a, b = ef[h, 0], ef[h, 1]
    F = sheet.num_faces
    # Edge weights carry hinge index + 1 so the tree edge can be recovered from the matrix.
    g = sp.coo_matrix(
        (np.concatenate([h + 1, h + 1]), (np.concatenate([a, b]), np.concatenate([b, a]))), shape=(F, F)
    ).tocsr()
    order, pred = breadth_first_order(g, root, directed=False, return_predecessors=True)
    parent = np.where(pred < 0, np.arange(F), pred)
    hinge = np.full(F, -1, dtype=np.int64)
    nonroot = pred >= 0
    hinge[nonroot] = np.asarray(g[np.flatnonzero(nonroot), pred[nonroot]]).ravel() - 1
    left = np.zeros(F, dtype=bool)
    left[nonroot] = ef[hinge[nonroot], 0] == np.flatnonzero(nonroot)
    depth = np.zeros(F, dtype=np.int64)
    for f in order[1:]:  # BFS order: a parent's depth is known before its children's
        depth[f] = depth[parent[f]] + 1
    by_depth = np.argsort(depth, kind="stable")
    cuts = np.searchsorted(depth[by_depth], np.arange(1, depth.max() + 2))
    levels = tuple(by_depth[cuts[k] : cuts[k + 1]] for k in range(len(cuts) - 1))
    return SpanningTree(root, parent, hinge, left, levels)


class FacetWalk:
    """The folded-state walk (paper §3.1) on rigid facets, for states where only ``moving``
    hinges (bool over edges) may be folded: tiles joined by the other hinges form one flat
    facet, the walk's BFS tree over facets is built once, and :meth:`place` composes one
    rotation per tree crease, one BFS level at a time, for many states at once.
    :func:`tile_transforms` is the one-state case with ``moving`` = the creased hinges.
    """

    def __init__(self, sheet: Sheet, moving: np.ndarray, root: int):
        F = sheet.num_faces
        h = sheet.hinges
        ef = sheet.edges_faces
        moving = np.asarray(moving, bool)[h]
        flat_h, fold_h = h[~moving], h[moving]
        g = sp.coo_matrix((np.ones(len(flat_h)), (ef[flat_h, 0], ef[flat_h, 1])), shape=(F, F))
        n, label = connected_components(g, directed=False)
        la, lb = label[ef[fold_h, 0]], label[ef[fold_h, 1]]
        across = la != lb  # a crease inside one facet cannot be crossed (its closure fails instead)
        self.fold_h, self.la, self.lb = fold_h[across], la[across], lb[across]
        self.sheet, self.num, self.label = sheet, n, label
        self.levels = []
        self.tree_e = np.zeros(0, np.int64)
        if len(self.fold_h):
            fold_h, la, lb = self.fold_h, self.la, self.lb
            fg = sp.coo_matrix((np.ones(len(fold_h)), (la, lb)), shape=(n, n)).tocsr()
            dist, pred = shortest_path(fg, directed=False, unweighted=True, indices=label[root], return_predecessors=True)
            child = np.flatnonzero(np.isfinite(dist) & (pred >= 0))
            keys = np.minimum(la, lb) * n + np.maximum(la, lb)
            order = np.argsort(keys)
            want = np.minimum(child, pred[child]) * n + np.maximum(child, pred[child])
            e = fold_h[order[np.searchsorted(keys[order], want)]]
            ev = sheet.edges_vertices[e]
            c = sheet.vertices_coords
            p = np.zeros((len(e), 3))
            p[:, :2] = c[ev[:, 0]]
            d = np.zeros((len(e), 3))
            d[:, :2] = c[ev[:, 1]] - c[ev[:, 0]]
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            self.tree_e, self.p, self.d = e, p, d
            # crossing u→v into the tile on its left turns that tile by +ρ about u→v (docs/design.md §2)
            self.sign = np.where(label[ef[e, 0]] == child, 1.0, -1.0)
            slot = np.full(n, -1)
            slot[child] = np.arange(len(child))
            depth = dist[child].astype(np.int64)
            by_depth = child[np.argsort(depth, kind="stable")]
            cuts = np.flatnonzero(np.diff(np.sort(depth))) + 1
            self.levels = [(lv, pred[lv], slot[lv]) for lv in np.split(by_depth, cuts)]
        self.tile_flat = sheet.vertices_coords[sheet.faces_vertices].astype(float)  # (F, 3, 2)

    def place(self, rad: np.ndarray):
        """Facet rotations (T, n, 3, 3) and translations (T, n, 3) for fold angles (T, E) rad."""
        T, n = len(rad), self.num
        R = np.broadcast_to(np.eye(3), (T, n, 3, 3)).copy()
        t = np.zeros((T, n, 3))
        if len(self.tree_e):
            phi = self.sign[None, :] * rad[:, self.tree_e]  # (T, children)
            Rl = rotations(np.broadcast_to(self.d, (T,) + self.d.shape), phi)
            tl = self.p[None] - np.einsum("tcij,cj->tci", Rl, self.p)
            for level, par, k in self.levels:
                Rp = R[:, par]
                R[:, level] = Rp @ Rl[:, k]
                t[:, level] = np.einsum("tcij,tcj->tci", Rp, tl[:, k]) + t[:, par]
        return R, t

    def faces_coords(self, rad: np.ndarray) -> np.ndarray:
        """(F, 3, 3) tile corners for one state's fold angles (E,) radians."""
        R, t = self.place(rad[None])
        R, t = R[0, self.label], t[0, self.label]
        xy = self.tile_flat
        return xy[..., 0, None] * R[:, None, :, 0] + xy[..., 1, None] * R[:, None, :, 1] + t[:, None, :]


def tile_transforms(sheet: Sheet, fold_angles_rad: np.ndarray, root: int) -> tuple[np.ndarray, np.ndarray]:
    """World transform ``x ↦ R x + t`` of every tile (flat coordinates, z = 0) → 3-D.

    ``fold_angles_rad`` is (E,) radians. Returns ``R`` (F, 3, 3) and ``t`` (F, 3).

    Tiles joined by unfolded hinges move as one rigid *facet*, so the walk of paper §3.1 runs on
    the facet graph (:class:`FacetWalk`). For a valid state any walk gives the same placement;
    for an invalid one the closure residual says so.
    """
    moving = np.zeros(sheet.num_edges, bool)
    moving[sheet.hinges] = fold_angles_rad[sheet.hinges] != 0
    walk = FacetWalk(sheet, moving, root)
    R, t = walk.place(np.asarray(fold_angles_rad, float)[None])
    return R[0, walk.label], t[0, walk.label]


def vertex_closure(sheet: Sheet, fold_angles_rad: np.ndarray) -> np.ndarray:
    """Full closure residual ``‖Π_k Rot(d_k, ρ_k) − I‖_F`` for each interior vertex."""
    edges, d2, _ = sheet.interior_star
    if len(edges) == 0:
        return np.zeros(0)
    rho = np.where(edges >= 0, fold_angles_rad[np.maximum(edges, 0)], 0.0)
    # A vertex with no folded hinge closes exactly; only the others need the product.
    active = np.flatnonzero((rho != 0).any(axis=1))
    out = np.zeros(len(edges))
    if len(active) == 0:
        return out
    d = np.concatenate([d2[active], np.zeros((len(active), d2.shape[1], 1))], axis=-1)
    Rk = rotations(d, rho[active])
    F = Rk[:, 0]
    for k in range(1, Rk.shape[1]):
        F = F @ Rk[:, k]
    out[active] = np.linalg.norm(F - np.eye(3), axis=(1, 2))
    return out


@dataclass(frozen=True, eq=False)
class FoldedState:
    """A placement of every tile in 3-D, and how well it closes.

    ``tile_rotations`` (F, 3, 3) and ``tile_translations`` (F, 3) map each tile's flat coordinates
    into space; ``faces_coords`` (F, 3, 3) are the tiles' corners; ``vertices_coords`` (V, 3)
    takes each vertex from one incident tile; ``closure`` (Vi,) is the per-interior-vertex
    residual and ``vertex_spread`` (V,) the largest disagreement among a vertex's tiles.
    """

    design: Design
    tile_rotations: np.ndarray
    tile_translations: np.ndarray
    faces_coords: np.ndarray
    vertices_coords: np.ndarray
    closure: np.ndarray
    vertex_spread: np.ndarray

    @property
    def max_closure(self) -> float:
        return float(self.closure.max(initial=0.0))

    @property
    def is_valid(self) -> bool:
        return self.max_closure <= CLOSURE_TOL

    def worst_vertex(self) -> tuple[int, int]:
        s = self.design.sheet
        v = s.interior_vertices[int(np.argmax(self.closure))]
        i, j = s.vertices_coords[v]
        return int(i), int(j)


def folded_state(design: Design, fold_angles: np.ndarray | None = None, root: int | None = None) -> FoldedState:
    """Fold ``design`` (or the same sheet at other ``fold_angles``, degrees) — paper §3.1."""
    sheet = design.sheet
    angles = design.fold_angles if fold_angles is None else np.asarray(fold_angles, float)
    rad = np.deg2rad(angles)
    root = design.root_tile if root is None else root
    R, t = tile_transforms(sheet, rad, root)
    fv = sheet.faces_vertices
    xy = sheet.vertices_coords[fv].astype(float)  # (F, 3, 2); flat z = 0, so R's third column drops out
    faces_coords = xy[..., 0, None] * R[:, None, :, 0] + xy[..., 1, None] * R[:, None, :, 1] + t[:, None, :]
    corners = faces_coords.reshape(-1, 3)
    verts = corners[sheet.vertices_corners[:, 0]]
    dist = np.append(np.linalg.norm(corners - verts[fv.ravel()], axis=1), 0.0)
    spread = dist[sheet.vertices_corners].max(axis=1)
    closure = vertex_closure(sheet, rad)
    return FoldedState(design, R, t, faces_coords, verts, closure, spread)


def validate_closure(design: Design, tol: float = CLOSURE_TOL) -> FoldedState:
    """The folded state, or DesignError naming the vertex that does not close."""
    state = folded_state(design)
    if state.max_closure > tol:
        i, j = state.worst_vertex()
        bad = int((state.closure > tol).sum())
        raise DesignError(
            f"fold angles do not close at vertex ({i},{j}) (residual {state.max_closure:.3g} > {tol:g}; "
            f"{bad} {'vertices fail' if bad > 1 else 'vertex fails'})",
            design.name,
        )
    return state
