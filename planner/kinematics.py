"""The geometry kernel: rotations, vertex closure, the facet walk and tile corners in 3-D
(paper §3.1, docs/design.md §2).

Everything here is in **radians**; the public boundaries (:func:`planner.folded_state.folded_state`,
:func:`planner.collision.faces_coords`) take degrees and convert once.

* :func:`rotations` — Rodrigues, vectorised over any leading axes.
* :func:`closure_product` / :func:`closure_residual` / :func:`vertex_closure` — the product
  ``Π_k Rot(d_k, ρ_k)`` over a vertex's hinges in counter-clockwise order and its full
  Frobenius residual ``‖Π − I‖_F`` (the skew part alone vanishes for a rotation by π).
* :class:`FacetWalk` — tiles joined by hinges that stay flat form rigid facets; one BFS tree
  over facets, then one rotation per tree crease composed one BFS level at a time, for many
  states at once. :func:`facet_walk` is its cached constructor per (sheet, moving hinges, root).
* :func:`tile_transforms`, :func:`faces_coords` — each tile's rigid transform and its corners
  in 3-D; :func:`flat_to_world` is the one formula mapping flat points through ``x ↦ R x + t``.
* :func:`orient_angles` — the D4 action on fold angles and the root tile (from :mod:`.sheet`).

Indices that can pass 2³¹ on a 256 × 256 sheet (F = 131,072 tiles, so F² ≈ 1.7·10¹⁰) are int64:
scipy's graph routines return int32 labels and predecessors, which are widened before any
product of two indices is formed.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order, connected_components, shortest_path

from .sheet import Sheet, orient_angles

__all__ = [
    "rotations",
    "closure_product",
    "closure_residual",
    "vertex_closure",
    "vertex_closure_matrix",
    "SpanningTree",
    "spanning_tree",
    "FacetWalk",
    "facet_walk",
    "creased",
    "tile_flat",
    "flat_to_world",
    "tile_transforms",
    "faces_coords",
    "orient_angles",
]


# ------------------------------------------------------------------------------- rotations
def rotations(axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rodrigues: (..., 3, 3) rotations by ``angles`` (radians) about unit ``axes`` (..., 3)."""
    axes = np.asarray(axes, float)
    angles = np.asarray(angles, float)
    x, y, z = axes[..., 0], axes[..., 1], axes[..., 2]
    c, s = np.cos(angles), np.sin(angles)
    C = 1.0 - c
    shape = np.broadcast_shapes(axes.shape[:-1], angles.shape)
    R = np.empty(shape + (3, 3))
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


# -------------------------------------------------------------------------------- closure
def closure_product(directions: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """``Π_k Rot(d_k, ρ_k)`` (..., 3, 3), k over the last axis of ``angles`` (..., D) in order,
    about the unit ``directions`` (..., D, 3) — a vertex closes iff this is the identity."""
    R = rotations(directions, angles)
    P = R[..., 0, :, :]
    for k in range(1, R.shape[-3]):
        P = P @ R[..., k, :, :]
    return P


def closure_residual(P: np.ndarray) -> np.ndarray:
    """Full Frobenius residual ``‖P − I‖_F`` over the last two axes."""
    return np.linalg.norm(P - np.eye(3), axis=(-2, -1))


def vertex_closure(sheet: Sheet, fold_angles_rad: np.ndarray) -> np.ndarray:
    """Closure residual ``‖Π_k Rot(d_k, ρ_k) − I‖_F`` of every interior vertex (Vi,).

    ``fold_angles_rad`` is (E,) radians; the product runs over each vertex's hinges in
    counter-clockwise order from +x, d_k the flat outgoing directions (docs/design.md §2).

    Computed with unit quaternions: the flat axis ``(dx, dy, 0)`` turned by ρ is
    ``(cos ρ/2, sin ρ/2 · dx, sin ρ/2 · dy, 0)``, the product of a vertex's D quaternions is
    16 multiplications per step on (Vi,) columns, and a rotation by θ has
    ``‖R − I‖_F = 2√2 |sin θ/2| = 2√2 ‖(x, y, z)‖`` — the same full residual as the matrix
    product (:func:`vertex_closure_matrix`, kept as the reference), a rotation by π included.
    """
    rad = np.asarray(fold_angles_rad, float)
    nvi = len(sheet.interior_vertices)
    out = np.zeros(nvi)
    if nvi == 0:
        return out
    rad_ext = np.append(rad, 0.0)  # index E: the padding slot's angle 0
    for rows, E_, dx, dy in _closure_plan(sheet, np.packbits(rad != 0).tobytes()):
        half = 0.5 * rad_ext[E_]  # (D, A)
        c, s_ = np.cos(half), np.sin(half)
        qx, qy = s_ * dx, s_ * dy
        w, x, y, z = c[0], qx[0], qy[0], np.zeros(len(rows))
        for k in range(1, len(E_)):
            # (w, x, y, z) ⊗ (b0, b1, b2, 0)
            b0, b1, b2 = c[k], qx[k], qy[k]
            w, x, y, z = (
                w * b0 - x * b1 - y * b2,
                w * b1 + x * b0 - z * b2,
                w * b2 + y * b0 + z * b1,
                x * b2 - y * b1 + z * b0,
            )
        out[rows] = 2.0 * np.sqrt(2.0) * np.sqrt(x * x + y * y + z * z)
    return out


@lru_cache(maxsize=8)
def _closure_plan(sheet: Sheet, moving: bytes):
    """Per vertex degree, the interior vertices with a folded hinge (a vertex with none closes
    exactly), their stars' edge indices transposed to (D, A) (padding → index E, angle 0) and
    the flat directions' x and y, for :func:`vertex_closure` — one plan per crease pattern."""
    edges, d2, _ = sheet.interior_star
    E = sheet.num_edges
    m = np.append(np.unpackbits(np.frombuffer(moving, np.uint8), count=E).astype(bool), False)
    idx = np.where(edges >= 0, edges, E)
    active = m[idx].any(axis=1)
    deg = (edges >= 0).sum(axis=1)
    plan = []
    for D in np.unique(deg[active]).tolist():
        rows = np.flatnonzero(active & (deg == D))
        plan.append((rows, np.ascontiguousarray(idx[rows, :D].T), np.ascontiguousarray(d2[rows, :D, 0].T),
                     np.ascontiguousarray(d2[rows, :D, 1].T)))
    return tuple(plan)


def vertex_closure_matrix(sheet: Sheet, fold_angles_rad: np.ndarray) -> np.ndarray:
    """:func:`vertex_closure` by 3 × 3 matrix products (the reference it is tested against)."""
    edges, d2, _ = sheet.interior_star
    if len(edges) == 0:
        return np.zeros(0)
    rad = np.asarray(fold_angles_rad, float)
    rho = np.where(edges >= 0, rad[np.maximum(edges, 0)], 0.0)
    active = np.flatnonzero((rho != 0).any(axis=1))
    out = np.zeros(len(edges))
    if len(active) == 0:
        return out
    d = np.concatenate([d2[active], np.zeros((len(active), d2.shape[1], 1))], axis=-1)
    out[active] = closure_residual(closure_product(d, rho[active]))
    return out


# ------------------------------------------------------------------------------ the walk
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
    pred = pred.astype(np.int64)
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


@lru_cache(maxsize=64)
def tile_flat(sheet: Sheet) -> np.ndarray:
    """(F, 3, 2) flat corners of every tile (read-only, one array per sheet)."""
    xy = sheet.vertices_coords[sheet.faces_vertices].astype(float)
    xy.setflags(write=False)
    return xy


def flat_to_world(xy: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Flat points ``xy`` (..., K, 2) (z = 0) through ``x ↦ R x + t``, R (..., 3, 3), t (..., 3):
    (..., K, 3). The flat z is 0, so R's third column drops out."""
    return xy[..., 0, None] * R[..., None, :, 0] + xy[..., 1, None] * R[..., None, :, 1] + t[..., None, :]


def creased(sheet: Sheet, fold_angles_rad: np.ndarray) -> np.ndarray:
    """(E,) bool: hinges folded in this state (or, for (T, E) angles, in any of the states)."""
    rad = np.asarray(fold_angles_rad)
    moving = np.zeros(sheet.num_edges, bool)
    h = sheet.hinges
    moving[h] = (rad[..., h] != 0).reshape(-1, len(h)).any(axis=0)
    return moving


class FacetWalk:
    """The folded-state walk (paper §3.1) on rigid facets, for states where only ``moving``
    hinges (bool over edges) may be folded: tiles joined by the other hinges form one flat
    facet (``label`` (F,) facet of each tile, ``num`` facets), the walk's BFS tree over facets
    is built once, and :meth:`place` composes one rotation per tree crease, one BFS level at a
    time, for many states at once. Use :func:`facet_walk` for a cached instance.
    """

    def __init__(self, sheet: Sheet, moving: np.ndarray, root: int):
        F = sheet.num_faces
        h = sheet.hinges
        ef = sheet.edges_faces
        moving = np.asarray(moving, bool)[h]
        flat_h, fold_h = h[~moving], h[moving]
        g = sp.coo_matrix((np.ones(len(flat_h)), (ef[flat_h, 0], ef[flat_h, 1])), shape=(F, F))
        n, label = connected_components(g, directed=False)
        label = label.astype(np.int64)  # scipy's int32: products below pass 2³¹ past ~46k facets
        la, lb = label[ef[fold_h, 0]], label[ef[fold_h, 1]]
        across = la != lb  # a crease inside one facet cannot be crossed (its closure fails instead)
        self.fold_h, self.la, self.lb = fold_h[across], la[across], lb[across]
        self.sheet, self.num, self.label, self.root = sheet, int(n), label, int(root)
        self.levels = []
        self.tree_e = np.zeros(0, np.int64)
        if len(self.fold_h):
            fold_h, la, lb = self.fold_h, self.la, self.lb
            fg = sp.coo_matrix((np.ones(len(fold_h)), (la, lb)), shape=(n, n)).tocsr()
            dist, pred = shortest_path(fg, directed=False, unweighted=True, indices=label[root], return_predecessors=True)
            pred = pred.astype(np.int64)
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
            slot = np.full(n, -1, dtype=np.int64)
            slot[child] = np.arange(len(child))
            depth = dist[child].astype(np.int64)
            by_depth = child[np.argsort(depth, kind="stable")]
            cuts = np.flatnonzero(np.diff(np.sort(depth))) + 1
            self.levels = [(lv, pred[lv], slot[lv]) for lv in np.split(by_depth, cuts)]
        self.tile_flat = tile_flat(sheet)  # (F, 3, 2)

    def place(self, rad: np.ndarray):
        """Facet rotations (T, n, 3, 3) and translations (T, n, 3) for fold angles (T, E) rad."""
        rad = np.asarray(rad, float)
        T, n = len(rad), self.num
        R = np.broadcast_to(np.eye(3), (T, n, 3, 3)).copy()
        t = np.zeros((T, n, 3))
        if len(self.tree_e):
            phi = self.sign[None, :] * rad[:, self.tree_e]  # (T, children)
            Rl = rotations(self.d, phi)
            tl = self.p[None] - np.einsum("tcij,cj->tci", Rl, self.p)
            for level, par, k in self.levels:
                Rp = R[:, par]
                R[:, level] = Rp @ Rl[:, k]
                t[:, level] = np.einsum("tcij,tcj->tci", Rp, tl[:, k]) + t[:, par]
        return R, t

    def tile_transforms(self, rad: np.ndarray):
        """Per-tile ``R`` (..., F, 3, 3), ``t`` (..., F, 3) for fold angles (E,) or (T, E) rad."""
        rad = np.asarray(rad, float)
        R, t = self.place(rad.reshape(-1, rad.shape[-1]))
        R, t = R[:, self.label], t[:, self.label]
        return (R[0], t[0]) if rad.ndim == 1 else (R, t)

    def faces_coords(self, rad: np.ndarray) -> np.ndarray:
        """Tile corners (F, 3, 3) — or (T, F, 3, 3) — for fold angles (E,) or (T, E) radians."""
        return faces_coords(self, rad)

    def corners(self, R: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Tile corners (F, 3, 3) from one state's *facet* placements ``R`` (n, 3, 3), ``t``
        (n, 3): the same numbers as :func:`flat_to_world` of the per-tile transforms, computed
        from one (F, 9) gather (columns 0 and 1 of R, and t) instead of (F, 3, 3) strided ones."""
        G = np.concatenate([R[:, :, 0], R[:, :, 1], t], axis=1)[self.label]
        x, y = self.tile_flat[..., 0], self.tile_flat[..., 1]
        out = np.empty((len(self.label), 3, 3))
        for k in range(3):
            out[:, :, k] = x * G[:, None, k] + y * G[:, None, 3 + k] + G[:, None, 6 + k]
        return out

    @property
    def spread_plan(self):
        """``(corner, vertex, starts)``: the tile corners (flat indices ``3 f + k``) lying on a
        facet other than the facet of their vertex's first corner, sorted by vertex, and where
        each vertex's run starts. Corners of one facet are placed by the same transform from
        the same flat point, so only these can disagree with the vertex's position."""
        plan = getattr(self, "_spread_plan", None)
        if plan is None:
            vc = self.sheet.vertices_corners  # (V, 8), padding 3F
            F3 = 3 * self.sheet.num_faces
            facet = np.append(np.repeat(self.label, 3), -1)
            other = (facet[vc] != facet[vc[:, :1]]) & (vc < F3)
            vertex, slot = np.nonzero(other)
            corner = vc[vertex, slot]
            starts = np.flatnonzero(np.r_[True, vertex[1:] != vertex[:-1]]) if len(vertex) else np.zeros(0, np.int64)
            plan = (corner, vertex, starts)
            self._spread_plan = plan
        return plan


@lru_cache(maxsize=8)  # a fully creased 256 × 256 walk holds ~17 MB
def _facet_walk(sheet: Sheet, moving: bytes, root: int) -> FacetWalk:
    m = np.unpackbits(np.frombuffer(moving, np.uint8), count=sheet.num_edges).astype(bool)
    return FacetWalk(sheet, m, root)


def facet_walk(sheet: Sheet, moving: np.ndarray, root: int) -> FacetWalk:
    """:class:`FacetWalk` of ``sheet`` with ``moving`` (E,) bool hinges and ``root`` tile, built
    once per (sheet, moving hinges, root) and shared: treat it as read-only."""
    return _facet_walk(sheet, np.packbits(np.asarray(moving, bool)).tobytes(), int(root))


def _walk_for(walk_or_sheet, rad: np.ndarray, root: int | None) -> FacetWalk:
    if isinstance(walk_or_sheet, FacetWalk):
        return walk_or_sheet
    if root is None:
        raise TypeError("a root tile is needed to fold a sheet")
    return facet_walk(walk_or_sheet, creased(walk_or_sheet, rad), root)


def tile_transforms(walk_or_sheet, fold_angles_rad: np.ndarray, root: int | None = None):
    """World transform ``x ↦ R x + t`` of every tile (flat coordinates, z = 0) → 3-D.

    ``walk_or_sheet`` is a :class:`FacetWalk`, or a sheet with its ``root`` tile (then the walk
    runs on the facets of the hinges creased in ``fold_angles_rad``). Angles (E,) or (T, E)
    radians; returns ``R`` (F, 3, 3) and ``t`` (F, 3) (with a leading T for (T, E)). For a
    valid state any walk gives the same placement; for an invalid one the closure residual
    says so.
    """
    return _walk_for(walk_or_sheet, fold_angles_rad, root).tile_transforms(fold_angles_rad)


def faces_coords(walk_or_sheet, fold_angles_rad: np.ndarray, root: int | None = None) -> np.ndarray:
    """Tile corners in 3-D: (F, 3, 3), or (T, F, 3, 3) for (T, E) fold angles (radians).

    ``walk_or_sheet`` as in :func:`tile_transforms`.
    """
    walk = _walk_for(walk_or_sheet, fold_angles_rad, root)
    R, t = walk.tile_transforms(fold_angles_rad)
    return flat_to_world(walk.tile_flat, R, t)
