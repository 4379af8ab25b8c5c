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

import math

import numpy as np

from .design import Design
from .errors import DesignError
from .kinematics import (  # noqa: F401  (re-exported: the kernel used to live here)
    FacetWalk,
    SpanningTree,
    facet_walk,
    flat_to_world,
    rotations,
    spanning_tree,
    tile_transforms,
    vertex_closure,
    vertex_closure_matrix,
)

#: Closure tolerance for a design to be valid (the samples close to ~1e-15).
CLOSURE_TOL = 1e-9


class FoldedState:
    """A placement of every tile in 3-D, and how well it closes.

    ``tile_rotations`` (F, 3, 3) and ``tile_translations`` (F, 3) map each tile's flat coordinates
    into space; ``faces_coords`` (F, 3, 3) are the tiles' corners; ``vertices_coords`` (V, 3)
    takes each vertex from one incident tile; ``closure`` (Vi,) is the per-interior-vertex
    residual and ``vertex_spread`` (V,) the largest disagreement among a vertex's tiles.

    Built from the facet placements (``walk``, ``facet_rotations`` (n, 3, 3),
    ``facet_translations`` (n, 3)): the per-tile arrays are formed on first use, so a caller
    that needs only vertices and closure (``selffold fold``) never pays for them.
    """

    __slots__ = ("design", "vertices_coords", "closure", "vertex_spread", "walk", "facet_rotations",
                 "facet_translations", "_tile_rotations", "_tile_translations", "_faces_coords")

    def __init__(self, design: Design, vertices_coords, closure, vertex_spread, walk=None, facet_rotations=None,
                 facet_translations=None, tile_rotations=None, tile_translations=None, faces_coords=None):
        set_ = object.__setattr__
        set_(self, "design", design)
        set_(self, "vertices_coords", vertices_coords)
        set_(self, "closure", closure)
        set_(self, "vertex_spread", vertex_spread)
        set_(self, "walk", walk)
        set_(self, "facet_rotations", facet_rotations)
        set_(self, "facet_translations", facet_translations)
        set_(self, "_tile_rotations", tile_rotations)
        set_(self, "_tile_translations", tile_translations)
        set_(self, "_faces_coords", faces_coords)

    def __setattr__(self, name, value):
        raise AttributeError(f"FoldedState is immutable ({name})")

    @property
    def tile_rotations(self) -> np.ndarray:
        if self._tile_rotations is None:
            object.__setattr__(self, "_tile_rotations", self.facet_rotations[self.walk.label])
        return self._tile_rotations

    @property
    def tile_translations(self) -> np.ndarray:
        if self._tile_translations is None:
            object.__setattr__(self, "_tile_translations", self.facet_translations[self.walk.label])
        return self._tile_translations

    @property
    def faces_coords(self) -> np.ndarray:
        if self._faces_coords is None:
            object.__setattr__(self, "_faces_coords", self.walk.corners(self.facet_rotations, self.facet_translations))
        return self._faces_coords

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
    """Fold ``design`` (or the same sheet at other ``fold_angles``, degrees) — paper §3.1.

    Degrees here, radians inside the kernel (:mod:`planner.kinematics`): the walk runs on the
    facets of the creased hinges (cached per crease pattern and root), one rotation per crease
    of its tree, and the closure residual is taken at every interior vertex.
    """
    sheet = design.sheet
    angles = design.fold_angles if fold_angles is None else np.asarray(fold_angles, float)
    rad = np.deg2rad(angles)
    root = design.root_tile if root is None else root
    walk = facet_walk(sheet, rad != 0, root)
    Rf, tf = walk.place(rad[None])
    Rf, tf = Rf[0], tf[0]
    # Each vertex from its first tile corner, placed by that tile's facet; only corners on
    # another facet than that can disagree with it (the spread), and only those are placed.
    first = sheet.vertices_corners[:, 0]
    xy = walk.tile_flat.reshape(-1, 2)
    G = np.concatenate([Rf[:, :, 0], Rf[:, :, 1], tf], axis=1)
    verts = _place(xy[first], G, walk.label[first // 3])
    corner, vertex, starts = walk.spread_plan
    spread = np.zeros(sheet.num_vertices)
    if len(corner):
        D = _place(xy[corner], G, walk.label[corner // 3]) - verts[vertex]
        spread[vertex[starts]] = np.sqrt(np.maximum.reduceat(np.einsum("ij,ij->i", D, D), starts))
    closure = vertex_closure(sheet, rad)
    return FoldedState(design, verts, closure, spread, walk, Rf, tf)


def _place(xy: np.ndarray, G: np.ndarray, facet: np.ndarray) -> np.ndarray:
    """Flat points ``xy`` (K, 2) through their facets' ``x ↦ R x + t``, ``G`` (n, 9) holding
    columns 0 and 1 of R and t (the arithmetic of :meth:`FacetWalk.corners`, so a vertex gets
    exactly its tile corner's coordinates)."""
    G = G[facet]
    out = np.empty((len(xy), 3))
    for k in range(3):
        out[:, k] = xy[:, 0] * G[:, k] + xy[:, 1] * G[:, 3 + k] + G[:, 6 + k]
    return out


def folded_state_reference(design: Design, fold_angles: np.ndarray | None = None, root: int | None = None) -> FoldedState:
    """:func:`folded_state` as first written — per-tile transforms through :func:`flat_to_world`,
    the spread over every corner, the closure by matrix products — kept as the reference the
    fast path is tested against."""
    sheet = design.sheet
    angles = design.fold_angles if fold_angles is None else np.asarray(fold_angles, float)
    rad = np.deg2rad(angles)
    root = design.root_tile if root is None else root
    walk = facet_walk(sheet, rad != 0, root)
    R, t = walk.tile_transforms(rad)
    fv = sheet.faces_vertices
    faces_coords = flat_to_world(walk.tile_flat, R, t)
    corners = faces_coords.reshape(-1, 3)
    verts = corners[sheet.vertices_corners[:, 0]]
    dist = np.append(np.linalg.norm(corners - verts[fv.ravel()], axis=1), 0.0)
    spread = dist[sheet.vertices_corners].max(axis=1)
    closure = vertex_closure_matrix(sheet, rad)
    return FoldedState(design, verts, closure, spread, walk, tile_rotations=R, tile_translations=t, faces_coords=faces_coords)


def validate_closure(design: Design, tol: float = CLOSURE_TOL) -> FoldedState:
    """The folded state, or DesignError saying in words which vertex does not close, its creases
    and angles, how far off it is, and what to change (docs/design.md §2)."""
    state = folded_state(design)
    if state.max_closure > tol:
        raise DesignError(closure_failure_message(state, tol), design.name)
    return state


def closure_failure_message(state: FoldedState, tol: float = CLOSURE_TOL) -> str:
    """The refusal of a folded state that does not close: the worst vertex, its folded creases
    with their angles, the turn by which the tiles around it miss each other (a rotation by θ
    has residual ``‖R − I‖_F = 2√2 sin θ/2``), how many vertices fail, and what to do."""
    sheet = state.design.sheet
    angles = state.design.fold_angles
    i, j = state.worst_vertex()
    v = int(sheet.vertex_index(i, j))
    at_v = np.flatnonzero((sheet.edges_vertices == v).any(axis=1) & (angles != 0))
    creases = ", ".join(f"{sheet.edge_label(int(e), prefix='')} at {angles[e]:g}°" for e in at_v)
    miss = math.degrees(2.0 * math.asin(min(1.0, state.max_closure / (2.0 * math.sqrt(2.0)))))
    bad = int((state.closure > tol).sum())
    others = f"; {bad - 1} other {'vertices do' if bad > 2 else 'vertex does'} not close either" if bad > 1 else ""
    return (
        f"the fold angles do not close at vertex ({i},{j}): with its creases {creases or '(none folded)'}, "
        f"the tiles around it would not meet again (going once around the vertex, the last tile comes "
        f"back turned by {miss:.3g}° against the first; the tolerance is a residual of {tol:g}){others}. "
        "A rigid sheet cannot reach these angles: change the creases around this vertex to angles that "
        "fold flat tiles rigidly (patterns drawn for a compliant simulator, such as Origami Simulator's, "
        "often fold only by bending their tiles)"
    )
