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


def tile_label(sheet: Sheet, f: int) -> str:
    """A tile named by its three lattice corners, e.g. ``tile (0,0)-(1,0)-(1,1)``."""
    c = sheet.vertices_coords[sheet.faces_vertices[f]]
    return "tile " + "-".join(f"({i},{j})" for i, j in c.tolist())


def candidate_pairs(faces_coords: np.ndarray, tol: float = TOL) -> np.ndarray:
    """(K, 2) pairs ``i < j`` of tiles whose bounding boxes overlap (sweep and prune on x)."""
    lo = faces_coords.min(axis=1) - tol
    hi = faces_coords.max(axis=1) + tol
    order = np.argsort(lo[:, 0], kind="stable")
    xs = lo[order, 0]
    end = np.searchsorted(xs, hi[order, 0], side="right")
    start = np.arange(len(order)) + 1
    count = np.maximum(end - start, 0)
    if count.sum() == 0:
        return np.zeros((0, 2), dtype=np.int64)
    a = np.repeat(np.arange(len(order)), count)
    offs = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    b = start[a] + offs
    i, j = order[a], order[b]
    keep = ((lo[i, 1:] <= hi[j, 1:]) & (lo[j, 1:] <= hi[i, 1:])).all(axis=1)
    p = np.stack([np.minimum(i, j), np.maximum(i, j)], axis=1)[keep]
    return p


def _shared_vertices(sheet: Sheet, pairs: np.ndarray) -> np.ndarray:
    fv = sheet.faces_vertices
    A, B = fv[pairs[:, 0]], fv[pairs[:, 1]]
    return (A[:, :, None] == B[:, None, :]).any(axis=2).sum(axis=1)


def _normals(T: np.ndarray) -> np.ndarray:
    n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def _plane_distances(A, B, nB):
    """Signed distances of A's corners to B's plane (K, 3)."""
    return np.einsum("kij,kj->ki", A - B[:, :1], nB)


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


def _crossing(A: np.ndarray, B: np.ndarray, tol: float) -> np.ndarray:
    """(K,) bool: non-coplanar triangles A[k], B[k] whose interiors cross (Möller 1997)."""
    if len(A) == 0:
        return np.zeros(0, bool)
    nA, nB = _normals(A), _normals(B)
    dA = _plane_distances(A, B, nB)
    dB = _plane_distances(B, A, nA)
    straddle = (
        (dA > tol).any(axis=1) & (dA < -tol).any(axis=1) & (dB > tol).any(axis=1) & (dB < -tol).any(axis=1)
    )
    out = np.zeros(len(A), bool)
    k = np.flatnonzero(straddle)
    if len(k) == 0:
        return out
    D = np.cross(nA[k], nB[k])
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    pA = np.einsum("kij,kj->ki", A[k], D)
    pB = np.einsum("kij,kj->ki", B[k], D)
    with np.errstate(all="ignore"):
        a0, a1 = _interval(pA, dA[k], tol)
        b0, b1 = _interval(pB, dB[k], tol)
    out[k] = (np.minimum(a1, b1) - np.maximum(a0, b0)) > tol
    return out


def penetrating_pairs(sheet: Sheet, faces_coords: np.ndarray, tol: float = TOL) -> np.ndarray:
    """(K, 2) tile pairs whose interiors cross in this state (non-coplanar crossing).

    Edge-sharing tiles are skipped (a hinge within ±180° cannot make them cross); coplanar
    stacked tiles only touch. O(F log F + K) for K box-overlapping pairs.
    """
    pairs = candidate_pairs(faces_coords, tol)
    if len(pairs):
        pairs = pairs[_shared_vertices(sheet, pairs) < 2]
    if len(pairs) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    hit = _crossing(faces_coords[pairs[:, 0]], faces_coords[pairs[:, 1]], tol)
    return pairs[hit]


def _coplanar_overlapping(faces_coords: np.ndarray, pairs: np.ndarray, tol: float) -> np.ndarray:
    """(K,) bool: pairs lying in one plane with interiors that overlap in positive area."""
    A, B = faces_coords[pairs[:, 0]], faces_coords[pairs[:, 1]]
    nA, nB = _normals(A), _normals(B)
    cop = (np.abs(_plane_distances(A, B, nB)) <= tol).all(axis=1) & (
        np.abs(_plane_distances(B, A, nA)) <= tol
    ).all(axis=1)
    out = np.zeros(len(pairs), bool)
    k = np.flatnonzero(cop)
    if len(k) == 0:
        return out
    A, B, n = A[k], B[k], nA[k]
    # Separating axis theorem in the common plane: the six in-plane edge normals.
    ok = np.ones(len(k), bool)
    for T in (A, B):
        for e in range(3):
            edge = T[:, (e + 1) % 3] - T[:, e]
            axis = np.cross(n, edge)
            axis /= np.linalg.norm(axis, axis=1, keepdims=True)
            pa = np.einsum("kij,kj->ki", A, axis)
            pb = np.einsum("kij,kj->ki", B, axis)
            overlap = np.minimum(pa.max(1), pb.max(1)) - np.maximum(pa.min(1), pb.min(1))
            ok &= overlap > tol
    out[k] = ok
    return out


def coplanar_overlaps(sheet: Sheet, faces_coords: np.ndarray, tol: float = TOL) -> np.ndarray:
    """(K, 2) pairs of tiles stacked in one plane with overlapping interiors (flat-fold layers)."""
    pairs = candidate_pairs(faces_coords, tol)
    if len(pairs) == 0:
        return pairs
    return pairs[_coplanar_overlapping(faces_coords, pairs, tol)]


def layer_side(faces_coords: np.ndarray, pairs: np.ndarray, tol: float = TOL) -> np.ndarray:
    """(K,) in {−1, 0, +1}: the side of tile b's corners relative to tile a's oriented plane.

    0 when b is in a's plane or straddles it; then a's side of b's plane is used (turned into
    a's frame by the relative orientation of the normals) when that is definite.
    """
    A, B = faces_coords[pairs[:, 0]], faces_coords[pairs[:, 1]]
    nA, nB = _normals(A), _normals(B)

    def side(d):
        pos, neg = (d > tol).any(axis=1), (d < -tol).any(axis=1)
        return np.where(pos & ~neg, 1, np.where(neg & ~pos, -1, 0))

    s = side(_plane_distances(B, A, nA))
    t = -side(_plane_distances(A, B, nB)) * np.sign(np.einsum("ki,ki->k", nA, nB)).astype(int)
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

    def update(self, faces_coords: np.ndarray):
        """Advance to a new state; returns a violating tile pair (a, b) or None."""
        now = coplanar_overlaps(self.sheet, faces_coords, self.tol)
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
    from .folded_state import folded_state

    design = motion.design
    sheet = design.sheet
    order = LayerOrder(sheet, tol)
    A = motion.fold_angles
    for k in range(len(A)):
        frames = [A[k]]
        if substeps > 1 and k > 0:
            frames = [A[k - 1] + (A[k] - A[k - 1]) * (s / substeps) for s in range(1, substeps + 1)]
        for a in frames:
            fc = folded_state(design, a).faces_coords
            hit = penetrating_pairs(sheet, fc, tol)
            if len(hit):
                return Penetration(k, (int(hit[0, 0]), int(hit[0, 1])))
            bad = order.update(fc)
            if bad is not None:
                return Penetration(k, bad)
    return None


def describe_penetration(sheet: Sheet, pen: Penetration) -> str:
    a, b = pen.pair
    return f"{tile_label(sheet, a)} and {tile_label(sheet, b)} pass through each other at sample {pen.sample}"
