"""Tile–tile penetration in folded states and along motions (DESIGN §2, §3.2; issue 3).

Tiles are rigid zero-thickness triangles. Two tiles *penetrate* in one state when their
interiors cross: their planes differ and the segments they cut from the planes' common line
overlap in their relative interiors (Möller's interval test, vectorised). Tiles that share an
edge cannot cross while their hinge stays within ±180°, so those pairs are skipped; tiles that
share one vertex are tested like any others (the shared vertex lies on both planes). Coplanar
tiles never penetrate in one state: stacked layers of a flat fold merely touch.

Along a motion, coplanar stacked layers can still pass through each other *between* samples
— a layer leaves a flat stack on the wrong side of a layer it was under. That is caught with
the layer order: for every pair of coplanar tiles whose interiors overlap, the side one lies on
relative to the other's oriented plane just before they became coplanar must equal the side
just after they separate (:class:`LayerOrder`). The rule is symmetric in time, so the planner
uses the same bookkeeping while it unfolds.

Broad phase: axis-aligned boxes, sweep and prune on x (one sort, ``searchsorted``, ``repeat``),
then y/z box overlap — all vectorised, so 16 × 16 and 32 × 32 sheets are fast.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .sheet import Sheet

#: Geometric tolerance (sheet units) for "on the plane" and for overlap lengths.
TOL = 1e-7


def _any3(m: np.ndarray) -> np.ndarray:
    """Row-wise any over three columns (a reduction over a short axis is slow in numpy)."""
    return m[:, 0] | m[:, 1] | m[:, 2]


def _all3(m: np.ndarray) -> np.ndarray:
    return m[:, 0] & m[:, 1] & m[:, 2]


def _min3(a: np.ndarray) -> np.ndarray:
    return np.minimum(np.minimum(a[:, 0], a[:, 1]), a[:, 2])


def _max3(a: np.ndarray) -> np.ndarray:
    return np.maximum(np.maximum(a[:, 0], a[:, 1]), a[:, 2])


def tile_label(sheet: Sheet, f: int) -> str:
    """A tile named by its three lattice corners, e.g. ``tile (0,0)-(1,0)-(1,1)``."""
    c = sheet.vertices_coords[sheet.faces_vertices[f]]
    return "tile " + "-".join(f"({i},{j})" for i, j in c.tolist())


def candidate_pairs(faces_coords: np.ndarray, tol: float = TOL) -> np.ndarray:
    """(K, 2) pairs ``i < j`` of tiles whose bounding boxes overlap (sweep and prune).

    The sweep runs along the axis on which the tiles spread most; the other two axes filter.
    """
    lo = _min3(faces_coords) - tol
    hi = _max3(faces_coords) + tol
    ax = int(np.argmax(hi.max(axis=0) - lo.min(axis=0)))
    rest = [k for k in range(3) if k != ax]
    order = np.argsort(lo[:, ax], kind="stable")
    xs = lo[order, ax]
    end = np.searchsorted(xs, hi[order, ax], side="right")
    start = np.arange(len(order)) + 1
    count = np.maximum(end - start, 0)
    total = int(count.sum())
    if total == 0:
        return np.zeros((0, 2), dtype=np.int64)
    a = np.repeat(np.arange(len(order)), count)
    b = np.arange(total) - np.repeat(np.cumsum(count) - count - start, count)
    i, j = order[a], order[b]
    r0, r1 = rest
    keep = (lo[i, r0] <= hi[j, r0]) & (lo[j, r0] <= hi[i, r0]) & (lo[i, r1] <= hi[j, r1]) & (lo[j, r1] <= hi[i, r1])
    i, j = i[keep], j[keep]
    return np.stack([np.minimum(i, j), np.maximum(i, j)], axis=1)


def _shared_vertices(sheet: Sheet, pairs: np.ndarray) -> np.ndarray:
    fv = sheet.faces_vertices
    A, B = fv[pairs[:, 0]], fv[pairs[:, 1]]
    return (A[:, :, None] == B[:, None, :]).any(axis=2).sum(axis=1)


def _normals(T: np.ndarray) -> np.ndarray:
    n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    return n / np.sqrt(np.einsum("ki,ki->k", n, n))[:, None]


def _plane_distances(A, B, nB):
    """Signed distances of A's corners to B's plane (K, 3)."""
    return np.einsum("kij,kj->ki", A - B[:, :1], nB)


def _side(d: np.ndarray, tol: float) -> np.ndarray:
    """+1 / −1 when all corners off the plane are on that side, 0 otherwise (K,)."""
    pos = _any3(d > tol)
    neg = _any3(d < -tol)
    return pos.astype(np.int64) * ~neg - neg.astype(np.int64) * ~pos


def _interval(P: np.ndarray, d: np.ndarray, tol: float):
    """Interval on the planes' line cut by a triangle with corner parameters P and distances d."""
    s = np.where(np.abs(d) <= tol, 0.0, np.sign(d))
    vals = np.full((len(P), 6), np.nan)
    for k in range(3):
        i, j = k, (k + 1) % 3
        cross = s[:, i] * s[:, j] < 0
        t = d[:, i] / np.where(cross, d[:, i] - d[:, j], 1.0)
        vals[:, k] = np.where(cross, P[:, i] + (P[:, j] - P[:, i]) * t, np.nan)
        vals[:, 3 + k] = np.where(s[:, k] == 0, P[:, k], np.nan)
    return np.nanmin(vals, axis=1), np.nanmax(vals, axis=1)


class _State:
    """Per-state geometry computed once: tile normals, in-plane edge axes, box-overlap pairs
    with their mutual plane distances."""

    def __init__(self, sheet: Sheet, faces_coords: np.ndarray, tol: float, pairs: np.ndarray | None = None):
        self.fc = faces_coords
        self.tol = tol
        self.n = _normals(faces_coords)
        if pairs is None:
            pairs = candidate_pairs(faces_coords, tol)
        self.pairs = pairs
        self.shared = _shared_vertices(sheet, pairs) if len(pairs) else np.zeros(0, int)
        a, b = pairs[:, 0], pairs[:, 1]
        A, B = faces_coords[a], faces_coords[b]
        self.dA = _plane_distances(A, B, self.n[b])  # A's corners vs B's plane
        self.dB = _plane_distances(B, A, self.n[a])
        self.coplanar = _all3(np.abs(self.dA) <= tol) & _all3(np.abs(self.dB) <= tol)

    def crossing(self) -> np.ndarray:
        """(K,) bool over ``pairs``: non-coplanar interiors that cross (Möller 1997)."""
        tol = self.tol
        dA, dB = self.dA, self.dB
        out = np.zeros(len(self.pairs), bool)
        straddle = (
            (self.shared < 2)
            & _any3(dA > tol) & _any3(dA < -tol)
            & _any3(dB > tol) & _any3(dB < -tol)
        )
        k = np.flatnonzero(straddle)
        if len(k) == 0:
            return out
        a, b = self.pairs[k, 0], self.pairs[k, 1]
        D = np.cross(self.n[a], self.n[b])
        D /= np.linalg.norm(D, axis=1, keepdims=True)
        pA = np.einsum("kij,kj->ki", self.fc[a], D)
        pB = np.einsum("kij,kj->ki", self.fc[b], D)
        with np.errstate(all="ignore"):
            a0, a1 = _interval(pA, dA[k], tol)
            b0, b1 = _interval(pB, dB[k], tol)
        out[k] = (np.minimum(a1, b1) - np.maximum(a0, b0)) > tol
        return out

    def overlapping(self) -> np.ndarray:
        """(K,) bool over ``pairs``: coplanar with interiors overlapping in positive area (SAT)."""
        out = np.zeros(len(self.pairs), bool)
        cand = self.coplanar.copy()
        if cand.any():
            # A planar patch of positive area inside the boxes' intersection needs two thick sides.
            a, b = self.pairs[cand, 0], self.pairs[cand, 1]
            lo = np.maximum(_min3(self.fc[a]), _min3(self.fc[b]))
            hi = np.minimum(_max3(self.fc[a]), _max3(self.fc[b]))
            thick = (hi - lo) > self.tol
            cand[cand] = (thick[:, 0] & thick[:, 1]) | (thick[:, 1] & thick[:, 2]) | (thick[:, 0] & thick[:, 2])
        k = np.flatnonzero(cand)
        if len(k) == 0:
            return out
        a, b = self.pairs[k, 0], self.pairs[k, 1]
        A, B = self.fc[a], self.fc[b]
        n = self.n[a]
        edges = np.concatenate([np.roll(A, -1, axis=1) - A, np.roll(B, -1, axis=1) - B], axis=1)  # (K,6,3)
        axes = np.cross(n[:, None, :], edges)
        axes /= np.sqrt((axes * axes).sum(axis=2))[:, :, None]
        pa = axes @ A.transpose(0, 2, 1)  # (K, 6 axes, 3 corners)
        pb = axes @ B.transpose(0, 2, 1)
        mx = lambda p: np.maximum(np.maximum(p[..., 0], p[..., 1]), p[..., 2])
        mn = lambda p: np.minimum(np.minimum(p[..., 0], p[..., 1]), p[..., 2])
        overlap = np.minimum(mx(pa), mx(pb)) - np.maximum(mn(pa), mn(pb))
        out[k] = (overlap > self.tol).all(axis=1)
        return out

    def sides(self, mask: np.ndarray) -> np.ndarray:
        """Layer side of b relative to a's oriented plane for the masked pairs (see layer_side)."""
        a, b = self.pairs[mask, 0], self.pairs[mask, 1]
        s = _side(self.dB[mask], self.tol)
        t = -_side(self.dA[mask], self.tol) * np.sign(np.einsum("ki,ki->k", self.n[a], self.n[b])).astype(np.int64)
        return np.where(s != 0, s, t)


def penetrating_pairs(sheet: Sheet, faces_coords: np.ndarray, tol: float = TOL) -> np.ndarray:
    """(K, 2) tile pairs whose interiors cross in this state (non-coplanar crossing).

    Edge-sharing tiles are skipped (a hinge within ±180° cannot make them cross); coplanar
    stacked tiles only touch. O(F log F + K) for K box-overlapping pairs.
    """
    st = _State(sheet, faces_coords, tol)
    return st.pairs[st.crossing()]


def coplanar_overlaps(sheet: Sheet, faces_coords: np.ndarray, tol: float = TOL) -> np.ndarray:
    """(K, 2) pairs of tiles stacked in one plane with overlapping interiors (flat-fold layers)."""
    st = _State(sheet, faces_coords, tol)
    return st.pairs[st.overlapping()]


def layer_side(faces_coords: np.ndarray, pairs: np.ndarray, tol: float = TOL) -> np.ndarray:
    """(K,) in {−1, 0, +1}: the side of tile b's corners relative to tile a's oriented plane.

    0 when b is in a's plane or straddles it; then a's side of b's plane is used (turned into
    a's frame by the relative orientation of the normals) when that is definite.
    """
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    A, B = faces_coords[pairs[:, 0]], faces_coords[pairs[:, 1]]
    nA, nB = _normals(A), _normals(B)
    s = _side(_plane_distances(B, A, nA), tol)
    t = -_side(_plane_distances(A, B, nB), tol) * np.sign(np.einsum("ki,ki->k", nA, nB)).astype(np.int64)
    return np.where(s != 0, s, t)


class LayerOrder:
    """Layer-order bookkeeping of coplanar overlapping tiles along a sampled motion.

    Feed the states in order with :meth:`update`. When a pair becomes coplanar-overlapping,
    the side it had at the previous state is remembered; when it leaves, the side it takes must
    be the same, otherwise one layer passed through the other (returned as the pair). The rule
    is the same forwards and backwards in time.
    """

    def __init__(self, sheet: Sheet, tol: float = TOL):
        self.sheet = sheet
        self.tol = tol
        self.prev: np.ndarray | None = None
        self.pairs = np.zeros((0, 2), dtype=np.int64)  # coplanar-overlapping at prev
        self.required = np.zeros(0, dtype=np.int64)  # remembered side (0: none known)

    def copy(self) -> "LayerOrder":
        c = LayerOrder(self.sheet, self.tol)
        c.prev, c.pairs, c.required = self.prev, self.pairs.copy(), self.required.copy()
        return c

    def update(self, faces_coords: np.ndarray, state: "_State | None" = None, body: np.ndarray | None = None):
        """Advance to a new state; returns a violating tile pair (a, b) or None.

        ``state`` is the state's precomputed geometry; with ``body`` (F,) rigid-body labels
        (tiles whose relative placement did not change since the previous state share a
        label) ``state`` need only hold pairs of different bodies: pairs inside one body keep
        their previous status.
        """
        if state is None:
            state = _State(self.sheet, faces_coords, self.tol)
        now = state.pairs[state.overlapping()]
        if body is not None and len(self.pairs):
            same = body[self.pairs[:, 0]] == body[self.pairs[:, 1]]
            now = np.concatenate([self.pairs[same], now])
        n = self.sheet.num_faces
        key_now = now[:, 0] * n + now[:, 1]
        key_old = self.pairs[:, 0] * n + self.pairs[:, 1]
        stay = np.isin(key_old, key_now)
        bad = None
        left = ~stay & (self.required != 0)
        if left.any():
            s = layer_side(faces_coords, self.pairs[left], self.tol)
            wrong = (s != 0) & (s != self.required[left])
            if wrong.any():
                a, b = self.pairs[left][np.argmax(wrong)]
                bad = (int(a), int(b))
        new = ~np.isin(key_now, key_old)
        req = np.zeros(len(now), dtype=np.int64)
        order = np.argsort(key_old)
        pos = np.searchsorted(key_old[order], key_now[~new])
        req[~new] = self.required[order[pos]]
        if new.any() and self.prev is not None:
            req[new] = layer_side(self.prev, now[new], self.tol)
        self.prev, self.pairs, self.required = faces_coords, now, req
        return bad


def faces_coords(design, fold_angles_deg: np.ndarray) -> np.ndarray:
    """(F, 3, 3) tile corners of ``design``'s sheet folded at ``fold_angles_deg`` (root fixed)."""
    from .folded_state import tile_transforms

    sheet = design.sheet
    R, t = tile_transforms(sheet, np.deg2rad(fold_angles_deg), design.root_tile)
    flat = np.zeros((sheet.num_vertices, 3))
    flat[:, :2] = sheet.vertices_coords
    return (R @ flat[sheet.faces_vertices].transpose(0, 2, 1) + t[:, :, None]).transpose(0, 2, 1)


def rigid_bodies(sheet: Sheet, before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """(F,) labels: tiles joined by hinges whose angle did not change move as one rigid body."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    h = sheet.hinges
    keep = h[before[h] == after[h]]
    ef = sheet.edges_faces
    g = coo_matrix((np.ones(len(keep)), (ef[keep, 0], ef[keep, 1])), shape=(sheet.num_faces,) * 2)
    return connected_components(g, directed=False)[1]


class Penetration(NamedTuple):
    """First penetration found along a motion: sample index and the two tiles."""

    sample: int
    pair: tuple[int, int]


def motion_penetration(motion, tol: float = TOL, substeps: int = 1) -> Penetration | None:
    """First ``(sample index, (tile a, tile b))`` where tiles cross along ``motion``, or None.

    Each sample is tested for crossing interiors (:func:`penetrating_pairs`), and the layer
    order of coplanar stacked tiles is followed from sample to sample (:class:`LayerOrder`),
    which catches layers sweeping through each other out of or into a flat-folded state.
    ``substeps > 1`` also tests that many linear interpolations between consecutive samples
    (reported with the index of the later sample). O(T · (F log F + K)).
    """
    design = motion.design
    sheet = design.sheet
    order = LayerOrder(sheet, tol)
    A = motion.fold_angles
    prev = None
    bodies_cache: dict = {}
    for k in range(len(A)):
        frames = [A[k]]
        if substeps > 1 and k > 0:
            frames = [A[k - 1] + (A[k] - A[k - 1]) * (s / substeps) for s in range(1, substeps + 1)]
        for a in frames:
            fc = faces_coords(design, a)
            pairs = candidate_pairs(fc, tol)
            body = None
            if prev is not None:
                # Pairs inside one rigid body keep the status they had at the previous state.
                changed = (prev != a).tobytes()
                if changed not in bodies_cache:
                    bodies_cache.clear()
                    bodies_cache[changed] = rigid_bodies(sheet, prev, a)
                body = bodies_cache[changed]
                pairs = pairs[body[pairs[:, 0]] != body[pairs[:, 1]]]
            st = _State(sheet, fc, tol, pairs)
            hit = st.pairs[st.crossing()]
            if len(hit):
                return Penetration(k, (int(hit[0, 0]), int(hit[0, 1])))
            bad = order.update(fc, st, body)
            if bad is not None:
                return Penetration(k, bad)
            prev = a
    return None


def describe_penetration(sheet: Sheet, pen: Penetration) -> str:
    a, b = pen.pair
    return f"{tile_label(sheet, a)} and {tile_label(sheet, b)} pass through each other at sample {pen.sample}"
