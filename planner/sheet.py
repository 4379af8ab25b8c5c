"""The box-pleat sheet: lattice vertices, hinges and triangular tiles as arrays (docs/design.md §1).

A sheet of ``nx × ny`` unit squares has vertex ``(i, j)`` for ``0 ≤ i ≤ nx, 0 ≤ j ≤ ny``; square
``(i, j)`` carries the diagonal ``(i, j)–(i+1, j+1)`` ("/") when ``i + j`` is even, else
``(i+1, j)–(i, j+1)`` ("\\"). The data is FOLD-shaped (struct of arrays named for what they map):
``vertices_coords``, ``edges_vertices``, ``faces_vertices``, ``faces_edges``, ``edges_faces`` …,
derived lazily and cached, all vectorised.

Indexing: vertex ``(i, j)`` is ``i * (ny + 1) + j``, so sorting vertex indices sorts lattice points
lexicographically and every edge's endpoints are stored sorted, as hinge names are in files.
Edges include the boundary; a *hinge* is an interior edge (two tiles). Fold angles live on edges
(boundary edges always 0), which keeps FOLD import/export a thin layer.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from . import limits
from .errors import DesignError

#: Largest sheet side accepted from users: :data:`planner.limits.MAX_SHEET_SIDE`.
MAX_SIDE = limits.MAX_SHEET_SIDE

def hinge_text(name) -> str:
    """``"(i0,j0)-(i1,j1)"`` for a hinge named by its lattice endpoints ``[[i0, j0], [i1, j1]]``
    (:meth:`Sheet.edge_name`): the one spelling of a hinge in text (docs/design.md §1)."""
    (a, b), (c, d) = name
    return f"({a},{b})-({c},{d})"


#: The eight elements of D4, in the order the paper lists them (§6).
ORIENTATIONS = ("id", "r90", "r180", "r270", "mx", "my", "md", "ma")


def _vertex_maps(nx: int, ny: int) -> dict[str, tuple[callable, tuple[int, int]]]:
    """Each D4 element as a map of lattice points and the sheet shape it produces."""
    return {
        "id": (lambda i, j: (i, j), (nx, ny)),
        "r90": (lambda i, j: (ny - j, i), (ny, nx)),  # counter-clockwise quarter turn
        "r180": (lambda i, j: (nx - i, ny - j), (nx, ny)),
        "r270": (lambda i, j: (j, nx - i), (ny, nx)),
        "mx": (lambda i, j: (nx - i, j), (nx, ny)),  # x -> -x
        "my": (lambda i, j: (i, ny - j), (nx, ny)),  # y -> -y
        "md": (lambda i, j: (j, i), (ny, nx)),  # main diagonal y = x
        "ma": (lambda i, j: (ny - j, nx - i), (ny, nx)),  # anti-diagonal
    }


def compose_orientations(a: str, b: str) -> str:
    """The D4 element ``a ∘ b`` (apply ``b`` first), by its action on a generic point."""
    maps = _vertex_maps(2, 2)
    probe = [(0, 1), (1, 0), (2, 1)]
    target = [maps[a][0](*maps[b][0](*p)) for p in probe]
    for name in ORIENTATIONS:
        if [maps[name][0](*p) for p in probe] == target:
            return name
    raise AssertionError("D4 is closed under composition")


def inverse_orientation(a: str) -> str:
    return next(b for b in ORIENTATIONS if compose_orientations(a, b) == "id")


def orient_angles(sheet: "Sheet", orientation: str, angles, root: int | None = None):
    """``(angles', root')``: fold angles (..., E) and root tile carried by the D4 element
    ``orientation`` of ``sheet`` (paper §6). Mirrors keep every crease's sign (docs/design.md §1),
    so angles move with their hinges unchanged; ``root`` None stays None (the centre tile)."""
    o = sheet.orientation(orientation)
    angles = np.asarray(angles)
    a = np.zeros_like(angles)
    a[..., o.edges] = angles
    return a, (None if root is None else int(o.faces[root]))


@dataclass(frozen=True)
class Orientation:
    """A D4 element acting on one sheet: where each vertex, edge and tile goes.

    ``edges[e]`` is the index of the image of edge ``e`` (same for ``vertices`` and ``faces``).
    Fold angles are direction-free (docs/design.md §2), so an edge permutation carries them exactly.
    """

    name: str
    vertices: np.ndarray
    edges: np.ndarray
    faces: np.ndarray


@dataclass(frozen=True, eq=False)
class Sheet:
    """An ``nx × ny`` box-pleat sheet; all topology is derived on first use and cached."""

    nx: int
    ny: int

    def __post_init__(self):
        for name, n in (("nx", self.nx), ("ny", self.ny)):
            if not isinstance(n, (int, np.integer)) or isinstance(n, bool):
                raise DesignError(f"sheet {name} must be an integer, got {n!r}", "sheet")
            if n < 1:
                raise DesignError(f"sheet {name} must be at least 1, got {n}", "sheet")
            if n > MAX_SIDE:
                raise DesignError(
                    f"sheet {name} = {n} is larger than the supported {MAX_SIDE}", "sheet"
                )
        object.__setattr__(self, "nx", int(self.nx))
        object.__setattr__(self, "ny", int(self.ny))

    def __eq__(self, other):
        return isinstance(other, Sheet) and (self.nx, self.ny) == (other.nx, other.ny)

    def __hash__(self):
        return hash((self.nx, self.ny))

    def __repr__(self):
        return f"Sheet({self.nx}, {self.ny})"

    # ----------------------------------------------------------------- vertices
    def vertex_index(self, i, j):
        """Index of lattice vertex ``(i, j)`` (vectorised)."""
        return np.asarray(i) * (self.ny + 1) + np.asarray(j)

    @cached_property
    def vertices_coords(self) -> np.ndarray:
        """(V, 2) integer lattice coordinates."""
        i, j = np.meshgrid(np.arange(self.nx + 1), np.arange(self.ny + 1), indexing="ij")
        return np.stack([i.ravel(), j.ravel()], axis=1)

    @property
    def num_vertices(self) -> int:
        return (self.nx + 1) * (self.ny + 1)

    @cached_property
    def vertices_is_boundary(self) -> np.ndarray:
        c = self.vertices_coords
        return (c[:, 0] == 0) | (c[:, 0] == self.nx) | (c[:, 1] == 0) | (c[:, 1] == self.ny)

    # -------------------------------------------------------------------- edges
    @cached_property
    def edges_vertices(self) -> np.ndarray:
        """(E, 2) vertex indices, sorted within each edge: horizontals, verticals, diagonals."""
        nx, ny = self.nx, self.ny
        v = self.vertex_index
        i, j = np.meshgrid(np.arange(nx), np.arange(ny + 1), indexing="ij")
        horizontal = np.stack([v(i, j), v(i + 1, j)], axis=-1).reshape(-1, 2)
        i, j = np.meshgrid(np.arange(nx + 1), np.arange(ny), indexing="ij")
        vertical = np.stack([v(i, j), v(i, j + 1)], axis=-1).reshape(-1, 2)
        i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        i, j = i.ravel(), j.ravel()
        slash = (i + j) % 2 == 0
        a = np.where(slash, v(i, j), v(i, j + 1))
        b = np.where(slash, v(i + 1, j + 1), v(i + 1, j))
        diagonal = np.stack([a, b], axis=-1)
        return np.concatenate([horizontal, vertical, diagonal]).astype(np.int64)

    @property
    def num_edges(self) -> int:
        return len(self.edges_vertices)

    @cached_property
    def _edge_keys(self) -> tuple[np.ndarray, np.ndarray]:
        ev = self.edges_vertices
        keys = ev[:, 0] * self.num_vertices + ev[:, 1]
        order = np.argsort(keys)
        return keys[order], order

    def edge_indices(self, u, v) -> np.ndarray:
        """Edge index for vertex-index pairs (either order); -1 where no such edge exists."""
        u, v = np.asarray(u, np.int64), np.asarray(v, np.int64)  # keys pass 2³¹ beyond 215 × 215
        lo, hi = np.minimum(u, v), np.maximum(u, v)
        keys = lo * self.num_vertices + hi
        sorted_keys, order = self._edge_keys
        pos = np.clip(np.searchsorted(sorted_keys, keys), 0, len(sorted_keys) - 1)
        return np.where(sorted_keys[pos] == keys, order[pos], -1)

    def edge_at(self, p, q) -> int:
        """Edge index of the unit hinge between lattice points ``p`` and ``q``, or -1."""
        (i0, j0), (i1, j1) = p, q
        if not (self._on_sheet(i0, j0) and self._on_sheet(i1, j1)):
            return -1
        return int(self.edge_indices(self.vertex_index(i0, j0), self.vertex_index(i1, j1)))

    def _on_sheet(self, i, j) -> bool:
        return 0 <= i <= self.nx and 0 <= j <= self.ny

    @cached_property
    def edges_vector(self) -> np.ndarray:
        """(E, 2) flat direction u→v (not normalised; length 1 or √2)."""
        c = self.vertices_coords
        return c[self.edges_vertices[:, 1]] - c[self.edges_vertices[:, 0]]

    @cached_property
    def edges_is_diagonal(self) -> np.ndarray:
        d = self.edges_vector
        return (d[:, 0] != 0) & (d[:, 1] != 0)

    def edge_name(self, e: int) -> list[list[int]]:
        """The file name of an edge: its sorted lattice endpoints ``[[i0, j0], [i1, j1]]``."""
        u, v = self.edges_vertices[e]
        return [self.vertices_coords[u].tolist(), self.vertices_coords[v].tolist()]

    def edge_label(self, e: int, prefix: str = "hinge ") -> str:
        """The text naming an edge in messages and drawings, ``"hinge (i0,j0)-(i1,j1)"``; with
        ``prefix=""`` the bare ``"(i0,j0)-(i1,j1)"`` that phases.csv and motion CSV columns use."""
        return prefix + hinge_text(self.edge_name(e))

    # -------------------------------------------------------------------- faces
    @cached_property
    def faces_vertices(self) -> np.ndarray:
        """(F, 3) counter-clockwise tiles, two per square, square (i, j) -> tiles 2s, 2s+1."""
        nx, ny = self.nx, self.ny
        v = self.vertex_index
        i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        i, j = i.ravel(), j.ravel()
        slash = ((i + j) % 2 == 0)[:, None]
        p00, p10, p11, p01 = v(i, j), v(i + 1, j), v(i + 1, j + 1), v(i, j + 1)
        first = np.where(slash, np.stack([p00, p10, p11], 1), np.stack([p00, p10, p01], 1))
        second = np.where(slash, np.stack([p00, p11, p01], 1), np.stack([p10, p11, p01], 1))
        return np.stack([first, second], axis=1).reshape(-1, 3).astype(np.int64)

    @property
    def num_faces(self) -> int:
        return 2 * self.nx * self.ny

    @cached_property
    def faces_edges(self) -> np.ndarray:
        """(F, 3): ``faces_edges[f, k]`` joins corners k and k+1 of tile f."""
        fv = self.faces_vertices
        return self.edge_indices(fv, np.roll(fv, -1, axis=1))

    @cached_property
    def edges_faces(self) -> np.ndarray:
        """(E, 2): [face on the left of u→v, face on the right], -1 where none (boundary)."""
        fv, fe = self.faces_vertices, self.faces_edges
        forward = fv < np.roll(fv, -1, axis=1)  # this tile traverses its edge as u→v
        out = np.full((self.num_edges, 2), -1, dtype=np.int64)
        faces = np.broadcast_to(np.arange(len(fv))[:, None], fe.shape)
        out[fe[forward], 0] = faces[forward]
        out[fe[~forward], 1] = faces[~forward]
        return out

    @cached_property
    def edges_is_hinge(self) -> np.ndarray:
        """True for interior edges (two tiles), the ones that can fold."""
        return (self.edges_faces >= 0).all(axis=1)

    @cached_property
    def hinges(self) -> np.ndarray:
        """Edge indices of all interior hinges."""
        return np.flatnonzero(self.edges_is_hinge)

    # ------------------------------------------------------- around a vertex
    @cached_property
    def vertices_edges(self) -> list[np.ndarray]:
        """For each vertex, its incident edges in counter-clockwise order from the +x direction."""
        ev = self.edges_vertices
        both = np.concatenate([ev, ev[:, ::-1]])  # (2E, 2) outgoing half-edges
        edge = np.concatenate([np.arange(len(ev))] * 2)
        c = self.vertices_coords
        d = c[both[:, 1]] - c[both[:, 0]]
        angle = np.mod(np.arctan2(d[:, 1], d[:, 0]), 2 * np.pi)
        order = np.lexsort((angle, both[:, 0]))
        starts = np.searchsorted(both[order, 0], np.arange(self.num_vertices + 1))
        e = edge[order]
        return [e[starts[k] : starts[k + 1]] for k in range(self.num_vertices)]

    @cached_property
    def vertices_corners(self) -> np.ndarray:
        """(V, 8) tile corners at each vertex, as flat indices ``3 f + k`` into faces_vertices.

        Padding is ``3 F`` (one past the end), so an array of per-corner values with one extra
        element appended can be gathered and reduced per vertex without a Python loop.
        """
        fv = self.faces_vertices.ravel()
        order = np.argsort(fv, kind="stable")
        counts = np.bincount(fv, minlength=self.num_vertices)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        slot = np.arange(len(fv)) - np.repeat(starts, counts)
        out = np.full((self.num_vertices, 8), len(fv), dtype=np.int64)
        out[fv[order], slot] = order
        return out

    @cached_property
    def interior_vertices(self) -> np.ndarray:
        return np.flatnonzero(~self.vertices_is_boundary)

    @cached_property
    def interior_star(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Stars of the interior vertices, padded to degree 8.

        Returns ``(edges, directions, sectors)``: ``edges`` (Vi, 8) edge indices in ccw order
        (-1 padding), ``directions`` (Vi, 8, 2) outgoing unit vectors, ``sectors`` (Vi, 8) the flat
        sector angle from each edge to the next (radians; 0 for padding).
        """
        vi = self.interior_vertices
        edges = np.full((len(vi), 8), -1, dtype=np.int64)
        if len(vi):
            degree = np.array([len(self.vertices_edges[v]) for v in vi])
            for deg in np.unique(degree):
                rows = np.flatnonzero(degree == deg)
                edges[rows, :deg] = np.stack([self.vertices_edges[vi[r]] for r in rows])
        c = self.vertices_coords
        ev = self.edges_vertices
        e = np.where(edges >= 0, edges, 0)
        other = np.where(ev[e, 0] == vi[:, None], ev[e, 1], ev[e, 0])
        d = (c[other] - c[vi][:, None, :]).astype(float)
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        d[edges < 0] = (1.0, 0.0)
        angle = np.arctan2(d[..., 1], d[..., 0])
        deg = (edges >= 0).sum(axis=1)
        nxt = np.take_along_axis(angle, (np.arange(8)[None, :] + 1) % deg[:, None], axis=1)
        sectors = np.mod(nxt - angle, 2 * np.pi)
        sectors[:, :][(edges < 0)] = 0.0
        return edges, d, sectors

    # -------------------------------------------------------------- symmetry
    @cached_property
    def _orientations(self) -> dict[str, Orientation]:
        return {}

    def orientation(self, name: str) -> Orientation:
        """The D4 element ``name`` as permutations of this sheet's vertices, edges and tiles.

        Refused (DesignError) when the element does not map the sheet onto itself: on a
        rectangular sheet the quarter turns and diagonal mirrors, and any element that does
        not preserve the alternating-diagonal parity (an odd side flips the diagonals).
        Computed once per sheet and element.
        """
        cache = self._orientations
        if name not in cache:
            cache[name] = self._make_orientation(name)
        return cache[name]

    def _make_orientation(self, name: str) -> Orientation:
        if name not in ORIENTATIONS:
            raise DesignError(f"unknown orientation {name!r}; use one of {', '.join(ORIENTATIONS)}")
        fn, shape = _vertex_maps(self.nx, self.ny)[name]
        if shape != (self.nx, self.ny):
            raise DesignError(f"orientation {name} does not map a {self.nx}×{self.ny} sheet onto itself")
        c = self.vertices_coords
        i, j = fn(c[:, 0], c[:, 1])
        vmap = self.vertex_index(i, j)
        ev = vmap[self.edges_vertices]
        emap = self.edge_indices(ev[:, 0], ev[:, 1])
        if (emap < 0).any():
            raise DesignError(
                f"orientation {name} does not preserve the diagonals of a {self.nx}×{self.ny} sheet"
            )
        fv = np.sort(vmap[self.faces_vertices], axis=1)
        fkeys = (fv[:, 0] * self.num_vertices + fv[:, 1]) * self.num_vertices + fv[:, 2]
        own = np.sort(self.faces_vertices, axis=1)
        okeys = (own[:, 0] * self.num_vertices + own[:, 1]) * self.num_vertices + own[:, 2]
        order = np.argsort(okeys)
        fmap = order[np.searchsorted(okeys[order], fkeys)]
        for a in (vmap, emap, fmap):
            a.setflags(write=False)
        return Orientation(name, vmap, emap, fmap)

    @cached_property
    def allowed_orientations(self) -> tuple[str, ...]:
        out = []
        for name in ORIENTATIONS:
            try:
                self.orientation(name)
            except DesignError:
                continue
            out.append(name)
        return tuple(out)

    # ------------------------------------------------------------ refinement
    def refine(self, s: int) -> "Sheet":
        return Sheet(self.nx * s, self.ny * s)

    def refinement_edges(self, s: int) -> np.ndarray:
        """(E, s): the fine edges of ``refine(s)`` that make up each edge of this sheet.

        Exact for every integer s: the alternating diagonals of square (i, j) scaled by s run
        through fine squares of the same parity (docs/design.md §1).
        """
        fine = self.refine(s)
        c = self.vertices_coords[self.edges_vertices]  # (E, 2, 2)
        a, b = c[:, 0] * s, c[:, 1] * s
        d = (b - a) // s
        k = np.arange(s)
        p = a[:, None, :] + k[None, :, None] * d[:, None, :]
        q = p + d[:, None, :]
        out = fine.edge_indices(fine.vertex_index(p[..., 0], p[..., 1]), fine.vertex_index(q[..., 0], q[..., 1]))
        assert (out >= 0).all()
        return out


def sheet_for(nx: int, ny: int) -> Sheet:
    """A cached sheet, so repeated designs on one grid share their derived topology."""
    return _sheet_cache(int(nx), int(ny))



@lru_cache(maxsize=64)
def _sheet_cache(nx: int, ny: int) -> Sheet:
    return Sheet(nx, ny)
