"""Tile–tile penetration in folded states and along motions (docs/design.md §2, §3.2, §3.10).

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

Along a motion (:func:`motion_penetration`) the work is done on rigid *facets* (tiles joined by
hinges that never fold, :class:`FacetWalk`), for many samples at once: only pairs of facets
whose relative placement changed since the previous sample are tested, facets must reach each
other's planes before their tiles are looked at, and one sweep serves a whole chunk of
samples. :func:`motion_penetration_stepwise` is the plain sample-by-sample reference (same
answers, tested on random motions; 10–30× slower).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from . import kinematics
from .kinematics import FacetWalk, flat_to_world, rotations  # noqa: F401  (FacetWalk, rotations re-exported)
from .sheet import Sheet

#: Geometric tolerance (sheet units) for "on the plane" and for overlap lengths.
TOL = 1e-7
#: The layer order judges which side of a stacked tile another one lies on only beyond this
#: distance: two tiles drifting a hair apart (rounding noise in a motion's angles, 1e-7 from
#: angles written with five decimals) have no side yet, so they cannot be caught "passing" each
#: other by noise; a real pass is 2° of rotation between samples, far above it.
SIDE_TOL = 1e-6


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
    i, j = _sweep(lo, hi)
    return np.stack([np.minimum(i, j), np.maximum(i, j)], axis=1)


def _sweep(lo: np.ndarray, hi: np.ndarray, group: np.ndarray | None = None):
    """Index pairs (i, j) of boxes ``[lo, hi]`` (N, 3) that overlap, within one ``group`` (N,).

    Sweep and prune along the axis of largest spread; groups (e.g. samples of a motion) are
    laid side by side on that axis, so one sort serves them all.
    """
    parts = list(_sweep_batches(lo, hi, group, max_pairs=2**62))  # one batch: every candidate
    if not parts:
        return (np.zeros(0, dtype=np.int64),) * 2
    return parts[0] if len(parts) == 1 else tuple(np.concatenate(x) for x in zip(*parts))


def _shared_vertices(sheet: Sheet, pairs: np.ndarray) -> np.ndarray:
    fv = sheet.faces_vertices
    A, B = fv[pairs[:, 0]], fv[pairs[:, 1]]
    return (A[:, :, None] == B[:, None, :]).any(axis=2).sum(axis=1)


def _normals(T: np.ndarray) -> np.ndarray:
    n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    return n / np.sqrt(np.einsum("ki,ki->k", n, n))[:, None]


def _plane_distances(A, B, nB):
    """Signed distances of A's corners to B's plane (K, 3)."""
    D = A - B[:, :1]
    return D[..., 0] * nB[:, None, 0] + D[..., 1] * nB[:, None, 1] + D[..., 2] * nB[:, None, 2]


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


class _Pairs:
    """Narrow-phase geometry of K tile pairs: corners ``A``, ``B`` (K, 3, 3), unit normals
    ``nA``, ``nB`` (K, 3), shared lattice vertices (K,), mutual plane distances."""

    def __init__(self, A, B, nA, nB, shared, tol):
        self.A, self.B, self.nA, self.nB, self.shared, self.tol = A, B, nA, nB, shared, tol
        self.dA = _plane_distances(A, B, nB)  # A's corners vs B's plane
        self.dB = _plane_distances(B, A, nA)
        self.coplanar = _all3(np.abs(self.dA) <= tol) & _all3(np.abs(self.dB) <= tol)

    def crossing(self) -> np.ndarray:
        """(K,) bool: non-coplanar interiors that cross (Möller 1997)."""
        tol = self.tol
        dA, dB = self.dA, self.dB
        out = np.zeros(len(dA), bool)
        straddle = (
            (self.shared < 2)
            & _any3(dA > tol) & _any3(dA < -tol)
            & _any3(dB > tol) & _any3(dB < -tol)
        )
        k = np.flatnonzero(straddle)
        if len(k) == 0:
            return out
        D = np.cross(self.nA[k], self.nB[k])
        D /= np.linalg.norm(D, axis=1, keepdims=True)
        pA = np.einsum("kij,kj->ki", self.A[k], D)
        pB = np.einsum("kij,kj->ki", self.B[k], D)
        with np.errstate(all="ignore"):
            a0, a1 = _interval(pA, dA[k], tol)
            b0, b1 = _interval(pB, dB[k], tol)
        out[k] = (np.minimum(a1, b1) - np.maximum(a0, b0)) > tol
        return out

    def overlapping(self) -> np.ndarray:
        """(K,) bool: coplanar with interiors overlapping in positive area (SAT)."""
        out = np.zeros(len(self.dA), bool)
        cand = self.coplanar.copy()
        if cand.any():
            # A planar patch of positive area inside the boxes' intersection needs two thick sides.
            A, B = self.A[cand], self.B[cand]
            lo = np.maximum(_min3(A), _min3(B))
            hi = np.minimum(_max3(A), _max3(B))
            thick = (hi - lo) > self.tol
            cand[cand] = (thick[:, 0] & thick[:, 1]) | (thick[:, 1] & thick[:, 2]) | (thick[:, 0] & thick[:, 2])
        k = np.flatnonzero(cand)
        if len(k) == 0:
            return out
        A, B = self.A[k], self.B[k]
        n = self.nA[k]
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
        """Layer side of b relative to a's oriented plane for the masked pairs (see layer_side),
        decided beyond :data:`SIDE_TOL`."""
        s = _side(self.dB[mask], SIDE_TOL)
        t = -_side(self.dA[mask], SIDE_TOL) * np.sign(np.einsum("ki,ki->k", self.nA[mask], self.nB[mask])).astype(np.int64)
        return np.where(s != 0, s, t)


class _State(_Pairs):
    """Per-state geometry computed once: tile normals, box-overlap pairs with their mutual
    plane distances."""

    def __init__(self, sheet: Sheet, faces_coords: np.ndarray, tol: float, pairs: np.ndarray | None = None):
        self.fc = faces_coords
        self.n = _normals(faces_coords)
        if pairs is None:
            pairs = candidate_pairs(faces_coords, tol)
        self.pairs = pairs
        shared = _shared_vertices(sheet, pairs) if len(pairs) else np.zeros(0, int)
        a, b = pairs[:, 0], pairs[:, 1]
        super().__init__(faces_coords[a], faces_coords[b], self.n[a], self.n[b], shared, tol)


def _pairs_between_facets(faces_coords, tol, facets):
    pairs = candidate_pairs(faces_coords, tol)
    return pairs if facets is None else pairs[facets[pairs[:, 0]] != facets[pairs[:, 1]]]


def bodies_state(sheet: Sheet, faces_coords: np.ndarray, body: np.ndarray, tol: float = TOL) -> _State:
    """The geometry of a state in which only whole rigid bodies moved: the box-overlapping
    pairs of tiles of different ``body`` labels (F,), for :meth:`LayerOrder.update` with the same
    ``body`` and for the crossing test (``state.pairs[state.crossing()]``). Pairs inside one body
    kept their placement, so they neither start to cross nor change their layer status."""
    pairs = candidate_pairs(faces_coords, tol)
    return _State(sheet, faces_coords, tol, pairs[body[pairs[:, 0]] != body[pairs[:, 1]]])


def penetrating_pairs(sheet: Sheet, faces_coords: np.ndarray, tol: float = TOL, facets: np.ndarray | None = None) -> np.ndarray:
    """(K, 2) tile pairs whose interiors cross in this state (non-coplanar crossing).

    Edge-sharing tiles are skipped (a hinge within ±180° cannot make them cross); coplanar
    stacked tiles only touch. ``facets`` (F,) optional facet labels (:attr:`FacetWalk.label`):
    tiles of one flat facet are never tested. O(F log F + K) for K box-overlapping pairs.
    """
    st = _State(sheet, faces_coords, tol, _pairs_between_facets(faces_coords, tol, facets))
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

    def __init__(self, sheet: Sheet, tol: float = TOL, facets: np.ndarray | None = None):
        self.sheet = sheet
        self.tol = tol
        self.facets = facets  # (F,) flat-facet labels: tiles of one facet never overlap
        self.prev: np.ndarray | None = None
        self.pairs = np.zeros((0, 2), dtype=np.int64)  # coplanar-overlapping at prev
        self.required = np.zeros(0, dtype=np.int64)  # remembered side (0: none known)

    def copy(self) -> "LayerOrder":
        c = LayerOrder(self.sheet, self.tol, self.facets)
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
            state = _State(self.sheet, faces_coords, self.tol, _pairs_between_facets(faces_coords, self.tol, self.facets))
        now = state.pairs[state.overlapping()]
        if body is not None and len(self.pairs):
            same = body[self.pairs[:, 0]] == body[self.pairs[:, 1]]
            now = np.concatenate([self.pairs[same], now])
        n = self.sheet.num_faces
        now = now.astype(np.int64, copy=False)  # pair keys pass 2³¹ on large sheets
        key_now = now[:, 0] * n + now[:, 1]
        key_old = self.pairs[:, 0] * n + self.pairs[:, 1]
        stay = np.isin(key_old, key_now)
        bad = None
        left = ~stay & (self.required != 0)
        if left.any():
            s = layer_side(faces_coords, self.pairs[left], max(self.tol, SIDE_TOL))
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
            req[new] = layer_side(self.prev, now[new], max(self.tol, SIDE_TOL))
        self.prev, self.pairs, self.required = faces_coords, now, req
        return bad


#: Largest number of candidate pairs one sweep batch expands (bounds the memory of a sweep:
#: a few hundred bytes a candidate over all the arrays of a batch, so ~0.1–0.2 GB at most;
#: docs/design.md §3.10).
MAX_BATCH_PAIRS = 250_000


def _sweep_batches(lo: np.ndarray, hi: np.ndarray, group: np.ndarray | None = None, max_pairs: int = MAX_BATCH_PAIRS):
    """:func:`_sweep` in batches of at most about ``max_pairs`` candidates along the sweep axis
    (a box whose own run exceeds it is one batch): yields ``(i, j)`` index arrays whose union is
    :func:`_sweep`'s answer, so a dense stack never holds all its pairs at once."""
    if len(lo) < 2:
        return
    ax = int(np.argmax(hi.max(axis=0) - lo.min(axis=0)))
    r0, r1 = [k for k in range(3) if k != ax]
    x0, x1 = lo[:, ax], hi[:, ax]
    if group is not None:
        shift = group * (float(x1.max() - x0.min()) + 1.0)
        x0, x1 = x0 + shift, x1 + shift
    order = np.argsort(x0, kind="stable")
    xs = x0[order]
    end = np.searchsorted(xs, x1[order], side="right")
    start = np.arange(len(order)) + 1
    count = np.maximum(end - start, 0)
    cum = np.cumsum(count)
    if not len(cum) or cum[-1] == 0:
        return
    cuts = np.searchsorted(cum, np.arange(max_pairs, int(cum[-1]) + max_pairs, max_pairs), side="left")
    prev = 0
    for c in np.unique(np.minimum(cuts + 1, len(order))).tolist():
        if c <= prev:
            continue
        rows = np.arange(prev, c)
        cnt = count[prev:c]
        prev = c
        total = int(cnt.sum())
        if total == 0:
            continue
        a = np.repeat(rows, cnt)
        b = np.arange(total) - np.repeat(np.cumsum(cnt) - cnt - start[rows], cnt)
        i, j = order[a], order[b]
        keep = (lo[i, r0] <= hi[j, r0]) & (lo[j, r0] <= hi[i, r0]) & (lo[i, r1] <= hi[j, r1]) & (lo[j, r1] <= hi[i, r1])
        yield i[keep], j[keep]


def _facet_boxes(faces_coords: np.ndarray, label: np.ndarray, n: int, tol: float):
    """Boxes (n, 3) of the facets (tiles grouped by ``label``), and the tiles facet by facet."""
    members = np.argsort(label, kind="stable")
    count = np.bincount(label, minlength=n)
    start = np.cumsum(count) - count
    T = faces_coords[members]
    lo = np.minimum.reduceat(_min3(T), start, axis=0) - tol
    hi = np.maximum.reduceat(_max3(T), start, axis=0) + tol
    return lo, hi, members, count, start


def state_penetration(sheet: Sheet, faces_coords: np.ndarray, facets: np.ndarray, tol: float = TOL,
                      max_pairs: int = MAX_BATCH_PAIRS, limit: int | None = None) -> np.ndarray:
    """(K, 2) tile pairs whose interiors cross in one state — :func:`penetrating_pairs`'s answer
    (sorted), found facet by facet: ``facets`` (F,) labels of flat rigid facets (tiles of one
    facet lie in one plane, e.g. :attr:`FacetWalk.label`).

    Broad phase on the facets' boxes (batched, so memory stays bounded however deep the
    stacks), then a plane test — each facet of a pair must have box corners strictly on both
    sides of the other's plane, which drops the coplanar layers of flat folds at once — then the
    tiles of each remaining facet pair that straddle the other facet's plane, their boxes (one
    grouped sweep), and the exact narrow phase of :func:`penetrating_pairs`. The filters use
    half the tolerance of the narrow phase, so they never drop a pair it would report.

    ``limit``: stop once that many crossing pairs are found and return those (a state crumpled
    into a ball crosses itself in O(F²) pairs; a check needs only to know that it does).
    """
    facets = np.asarray(facets, np.int64)
    n = int(facets.max()) + 1 if len(facets) else 0
    empty = np.zeros((0, 2), np.int64)
    if n < 2:
        return empty
    flo, fhi, members, count, start = _facet_boxes(faces_coords, facets, n, tol)
    first = faces_coords[members[start]]  # one tile per facet: its plane
    fn = _normals(first)
    fo = first[:, 0]
    # the 8 corners of each facet's own box (not widened by tol: a flat facet's box is flat)
    corners = np.stack([np.where(np.array([(k >> a) & 1 for a in range(3)], bool), fhi - tol, flo + tol) for k in range(8)], axis=1)
    half = 0.5 * tol
    fv = sheet.faces_vertices
    out = []

    def straddles(X, Y):
        d = np.einsum("kci,ki->kc", corners[X] - fo[Y][:, None, :], fn[Y])
        return (d.min(axis=1) < -half) & (d.max(axis=1) > half)

    tlo, thi = _min3(faces_coords) - tol, _max3(faces_coords) + tol
    for i, j in _sweep_batches(flo, fhi, None, max_pairs):
        fa, fb = np.minimum(i, j), np.maximum(i, j)
        m = straddles(fa, fb) & straddles(fb, fa)
        fa, fb = fa[m], fb[m]
        if not len(fa):
            continue
        # tiles of each facet pair that straddle the other facet's plane, in batches of items
        cnt = count[fa] + count[fb]
        bounds = np.searchsorted(np.cumsum(cnt), np.arange(max_pairs // 4, int(cnt.sum()) + max_pairs // 4, max_pairs // 4))
        p0 = 0
        for p1 in np.unique(np.minimum(bounds + 1, len(fa))).tolist():
            if p1 <= p0:
                continue
            A_, B_ = fa[p0:p1], fb[p0:p1]
            p0 = p1
            q = np.arange(len(A_))
            own = np.concatenate([A_, B_])
            other = np.concatenate([B_, A_])
            side = np.repeat(np.r_[np.zeros(len(A_), np.int64), np.ones(len(B_), np.int64)], count[own])
            qi = np.repeat(np.concatenate([q, q]), count[own])
            oth = np.repeat(other, count[own])
            c = count[own]
            tiles = members[np.repeat(start[own] - np.cumsum(c) + c, c) + np.arange(int(c.sum()))]
            d = np.einsum("kci,ki->kc", faces_coords[tiles] - fo[oth][:, None, :], fn[oth])
            reach = _any3(d > half) & _any3(d < -half)
            qi, side, tiles = qi[reach], side[reach], tiles[reach]
            for ii, jj in _sweep_batches(tlo[tiles], thi[tiles], qi, max_pairs):
                sel = side[ii] != side[jj]
                a, b = tiles[ii[sel]], tiles[jj[sel]]
                if not len(a):
                    continue
                pairs = np.stack([np.minimum(a, b), np.maximum(a, b)], axis=1)
                shared = _shared_vertices(sheet, pairs)
                A, B = faces_coords[pairs[:, 0]], faces_coords[pairs[:, 1]]
                hit = _Pairs(A, B, _normals(A), _normals(B), shared, tol).crossing()
                if hit.any():
                    out.append(pairs[hit])
                    if limit is not None and sum(len(o) for o in out) >= limit:
                        return np.unique(np.concatenate(out), axis=0)
    if not out:
        return empty
    return np.unique(np.concatenate(out), axis=0)


def folded_state_penetration(state, tol: float = TOL, limit: int | None = None) -> np.ndarray:
    """:func:`state_penetration` of a :class:`~planner.folded_state.FoldedState` on the facets of
    its creased hinges (what ``selffold validate`` checks, with a ``limit``)."""
    d = state.design
    walk = kinematics.facet_walk(d.sheet, d.fold_angles != 0, d.root_tile)
    return state_penetration(d.sheet, state.faces_coords, walk.label, tol, limit=limit)


def faces_coords(design, fold_angles_deg: np.ndarray) -> np.ndarray:
    """(F, 3, 3) tile corners of ``design``'s sheet folded at ``fold_angles_deg`` (degrees, root
    fixed): :func:`planner.kinematics.faces_coords` at the degree boundary."""
    return kinematics.faces_coords(design.sheet, np.deg2rad(fold_angles_deg), design.root_tile)


def rigid_bodies(sheet: Sheet, before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """(F,) labels: tiles joined by hinges whose angle did not change move as one rigid body."""
    h = sheet.hinges
    keep = h[before[h] == after[h]]
    ef = sheet.edges_faces
    g = coo_matrix((np.ones(len(keep)), (ef[keep, 0], ef[keep, 1])), shape=(sheet.num_faces,) * 2)
    return connected_components(g, directed=False)[1]


class Penetration(NamedTuple):
    """First penetration found along a motion: sample index and the two tiles."""

    sample: int
    pair: tuple[int, int]


def motion_penetration_stepwise(motion, tol: float = TOL, substeps: int = 1) -> Penetration | None:
    """Reference for :func:`motion_penetration`: one sample at a time, tile by tile.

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


def _frames(motion, substeps: int):
    """Fold angles (T', E) of the states to test and the sample index each one reports."""
    A = np.asarray(motion.fold_angles, float)
    if substeps <= 1 or len(A) < 2:
        return A, np.arange(len(A))
    s = np.arange(1, substeps + 1) / substeps
    mid = A[:-1, None, :] + (A[1:] - A[:-1])[:, None, :] * s[None, :, None]
    mid[:, -1] = A[1:]  # the sample itself, exactly
    frames = np.concatenate([A[:1], mid.reshape(-1, A.shape[1])])
    return frames, np.concatenate([[0], np.repeat(np.arange(1, len(A)), substeps)])


class _FacetMotion(FacetWalk):
    """The sheet's rigid facets along a motion and their placements at every state.

    Tiles joined by hinges that stay at 0 in every state form one *facet*: a flat, rigid piece
    for the whole motion whose tiles never cross or overlap each other (:class:`FacetWalk`,
    placed for all states at once).
    """

    def __init__(self, sheet: Sheet, rad: np.ndarray, root: int):
        super().__init__(sheet, kinematics.creased(sheet, rad), root)
        n, label, T = self.num, self.label, len(rad)
        fold_h, la, lb = self.fold_h, self.la, self.lb
        self.R, self.t = self.place(rad)
        # Rigid bodies from state to state: facets joined by creases whose angle did not change.
        self.body = np.broadcast_to(np.arange(n), (T, n)).copy()
        if T > 1 and len(fold_h):
            ch = rad[1:, fold_h] != rad[:-1, fold_h]
            # distinct rows of changed creases (as bytes: np.unique(axis=0) on rows of 10⁵
            # booleans builds a structured dtype with a field per column)
            packed = np.packbits(ch, axis=1)
            seen: dict = {}
            inv = np.array([seen.setdefault(r.tobytes(), len(seen)) for r in packed], np.int64)
            pats = ch[np.unique(inv, return_index=True)[1]]  # first row of each pattern, in pattern order
            for p_, row in enumerate(pats):
                keep = ~row
                g = coo_matrix((np.ones(int(keep.sum())), (la[keep], lb[keep])), shape=(n, n))
                self.body[1:][inv.ravel() == p_] = connected_components(g, directed=False)[1]
        self.members = np.argsort(label, kind="stable")  # tiles facet by facet
        self.count = np.bincount(label, minlength=n)
        self.start = np.cumsum(self.count) - self.count
        flat = self.tile_flat
        # Convex hull of each facet in the flat sheet (its image's box and plane extent); a
        # one-tile facet is its own hull, so only larger facets take the Python hull.
        one = self.count == 1
        big = np.flatnonzero(~one)
        hulls = [_hull2(np.unique(flat[self.members[self.start[f] : self.start[f] + self.count[f]]].reshape(-1, 2), axis=0)) for f in big]
        H = max([3] + [len(x) for x in hulls])
        self.hull = np.empty((n, H, 2))
        single = np.flatnonzero(one)
        self.hull[single, :3] = flat[self.members[self.start[single]]]
        self.hull[single, 3:] = self.hull[single, 2:3]
        for f, x in zip(big, hulls):
            self.hull[f, : len(x)] = x
            self.hull[f, len(x) :] = x[-1]

    def hull_points(self, states: np.ndarray) -> np.ndarray:
        """(S, n, H, 3) world hull corners of every facet at the given states."""
        return flat_to_world(self.hull[None], self.R[states], self.t[states])

    def tiles(self, states: np.ndarray, tiles: np.ndarray) -> np.ndarray:
        """(K, 3, 3) world corners of ``tiles[k]`` at ``states[k]``."""
        f = self.label[tiles]
        return flat_to_world(self.tile_flat[tiles], self.R[states, f], self.t[states, f])

    def tiles_at(self, sc: np.ndarray, sp: np.ndarray, tiles: np.ndarray):
        """``(Tc, Tp, Nc, Np)``: world corners (K, 3, 3) and unit normals (K, 3) of ``tiles[k]``
        at the states ``sc[k]`` and ``sp[k]`` — the numbers of :meth:`tiles` and
        :func:`_normals`. When the items repeat tiles (many facet pairs share a facet, and
        ``sp`` is mostly ``sc − 1``), every tile is placed once per state involved and the
        items are gathered from that table."""
        F = len(self.label)
        S = np.unique(np.concatenate([sc, sp]))
        if len(S) * F > len(tiles):
            Tc, Tp = self.tiles(sc, tiles), self.tiles(sp, tiles)
            return Tc, Tp, _normals(Tc), _normals(Tp)
        f = self.label
        X = flat_to_world(self.tile_flat[None], self.R[S][:, f], self.t[S][:, f]).reshape(-1, 3, 3)
        N = _normals(X)
        ic = np.searchsorted(S, sc) * F + tiles
        ip = np.searchsorted(S, sp) * F + tiles
        return X[ic], X[ip], N[ic], N[ip]


def _hull2(pts: np.ndarray) -> np.ndarray:
    """Convex hull (Andrew's monotone chain) of distinct 2-D points sorted by (x, y)."""
    if len(pts) <= 2:
        return pts

    def half(P):
        out = []
        for q in P:
            while len(out) >= 2 and (out[-1][0] - out[-2][0]) * (q[1] - out[-2][1]) - (out[-1][1] - out[-2][1]) * (q[0] - out[-2][0]) <= 0:
                out.pop()
            out.append(q)
        return out[:-1]

    P = [tuple(p) for p in pts.tolist()]
    return np.array(half(P) + half(P[::-1]), float)


def _reach(P: np.ndarray, n: np.ndarray, o: np.ndarray, tol: float, ctol: float):
    """Points P (K, H, 3) against planes (n, o) (K, 3): (on both sides beyond ``tol``, all
    within ``ctol``) — a facet can cross a plane only in the first case, lie in it only in the
    second (``ctol`` is generous: a tile may lie in the plane within tol while its facet,
    many tiles wide, tilts a little more)."""
    d = np.einsum("khi,ki->kh", P - o[:, None, :], n)
    lo, hi = d.min(axis=1), d.max(axis=1)
    return (lo < -tol) & (hi > tol), np.maximum(-lo, hi) <= ctol


#: Relative placements of two facets closer than this count as unchanged between states.
RIGID_TOL = 1e-9


def motion_penetration(motion, tol: float = TOL, substeps: int = 1, chunk: int | None = None,
                       max_pairs: int = MAX_BATCH_PAIRS) -> Penetration | None:
    """First ``(sample index, (tile a, tile b))`` where tiles cross along ``motion``, or None.

    The same test as :func:`motion_penetration_stepwise` — crossing interiors at every state
    and the layer order of coplanar stacked tiles from state to state (:class:`LayerOrder`'s
    rule) — computed for many states at once on rigid facets (:class:`_FacetMotion`):

    * tiles of one facet never meet, so only pairs of different facets are tested;
    * a facet pair is re-tested at a state only when its relative placement changed since the
      previous state (otherwise crossing and stacking status stay as they were);
    * a state with every hinge at 0 (the flat sheet) has nothing crossing or stacked: it is
      only the "before" of the next state;
    * broad phase on facets (boxes of their hulls, one sweep over all states of a chunk), then
      a plane test (one facet must reach the other's plane), then boxes of the tiles of the
      facets that remain, then the vectorised narrow phase of :func:`penetrating_pairs`;
    * layer order: every coplanar-overlapping pair that appears at a state records the side it
      had just before; when it disappears its side must be the same.

    Every sweep and every expansion of facet pairs into tiles runs in batches of about
    ``max_pairs`` candidates, so the memory is bounded whatever the sheet size and the depth of
    its stacks; a chunk's layer-order leaves are matched once all its batches are done.

    ``substeps > 1`` also tests that many linear interpolations between consecutive samples
    (reported with the index of the later sample). O(T · (n log n + K)) for n facets and K
    tile pairs near each other in changed facet pairs.
    """
    design = motion.design
    sheet = design.sheet
    frames, index = _frames(motion, substeps)
    T = len(frames)
    if T == 0:
        return None
    fm = _FacetMotion(sheet, np.deg2rad(frames), design.root_tile)
    n, F = fm.num, sheet.num_faces
    if n < 2:
        return None
    fv = sheet.faces_vertices
    flat_state = ~(frames != 0).any(axis=1)  # (T,) the flat sheet: no crossing, no stack
    if chunk is None:
        chunk = max(1, 60_000 // max(F, n * fm.hull.shape[1]))
    enters = [np.zeros(0, np.int64)] * 3  # state, pair key, side
    ttol = 4 * tol
    ctol = ttol * 4 * (1 + max(sheet.nx, sheet.ny))
    for c0 in range(0, T, chunk):
        ts = np.arange(c0, min(T, c0 + chunk))
        if flat_state[ts].all():
            continue  # nothing to test (the flat sheet is only the next state's "before")
        ps = np.maximum(ts - 1, 0)
        Kc = len(ts)
        Hc, Hp = fm.hull_points(ts), fm.hull_points(ps)  # (Kc, n, H, 3)
        lo_c, hi_c = Hc.min(axis=2) - tol, Hc.max(axis=2) + tol
        lo_p, hi_p = Hp.min(axis=2) - tol, Hp.max(axis=2) + tol
        grp = np.repeat(np.arange(Kc), n)
        live = ~flat_state[ts]
        hits: list = []  # (state, a, b)
        leaves: list = []  # (state, key, side)
        new_enters: list = []

        def near(H, lo, hi, s, now, k, fa, fb):
            box = _all3(lo[k, fa] <= hi[k, fb]) & _all3(lo[k, fb] <= hi[k, fa])
            q = np.flatnonzero(box)
            st = s[k[q]]
            xa, fa_ = _reach(H[k[q], fa[q]], fm.R[st, fb[q], :, 2], fm.t[st, fb[q]], tol, ctol)
            xb, fb_ = _reach(H[k[q], fb[q]], fm.R[st, fa[q], :, 2], fm.t[st, fa[q]], tol, ctol)
            box[q] = ((xa | fa_) & (xb | fb_)) if now else (fa_ & fb_)
            return box

        for i, j in _sweep_batches(np.minimum(lo_c, lo_p).reshape(-1, 3), np.maximum(hi_c, hi_p).reshape(-1, 3), grp, max_pairs):
            k, fa, fb = grp[i], i % n, j % n
            fa, fb = np.minimum(fa, fb), np.maximum(fa, fb)
            # Only facet pairs whose relative placement changed are tested (the first state: all):
            # not joined by unchanged creases, and moved by more than RIGID_TOL (the closure
            # residual alone makes placements through a long facet path drift by ~1e-10).
            m = ((fm.body[ts[k], fa] != fm.body[ts[k], fb]) | (ts[k] == 0)) & live[k]
            k, fa, fb = k[m], fa[m], fb[m]
            st, sp_ = ts[k], ps[k]
            Ra, Ra0 = fm.R[st, fa], fm.R[sp_, fa]
            rel = np.matmul(Ra.transpose(0, 2, 1), fm.R[st, fb]) - np.matmul(Ra0.transpose(0, 2, 1), fm.R[sp_, fb])
            dt, dt0 = fm.t[st, fb] - fm.t[st, fa], fm.t[sp_, fb] - fm.t[sp_, fa]
            trel = np.matmul(Ra.transpose(0, 2, 1), dt[:, :, None]) - np.matmul(Ra0.transpose(0, 2, 1), dt0[:, :, None])
            changed = (np.abs(rel).reshape(-1, 9).max(axis=1, initial=0.0) > RIGID_TOL) | (np.abs(trel).reshape(-1, 3).max(axis=1, initial=0.0) > RIGID_TOL)
            changed |= st == 0
            k, fa, fb = k[changed], fa[changed], fb[changed]
            if not len(k):
                continue
            # each facet must reach the other's plane (at this state or the previous one)
            keep = near(Hc, lo_c, hi_c, ts, True, k, fa, fb) | (near(Hp, lo_p, hi_p, ps, False, k, fa, fb) & (ts[k] > 0))
            k, fa, fb = k[keep], fa[keep], fb[keep]
            if not len(k):
                continue
            # facet pairs in batches of at most about max_pairs // 4 tiles
            cnt = fm.count[fa] + fm.count[fb]
            cum = np.cumsum(cnt)
            step = max(1, max_pairs // 4)
            cuts = np.unique(np.minimum(np.searchsorted(cum, np.arange(step, int(cum[-1]) + step, step)) + 1, len(k)))
            p0 = 0
            for p1 in cuts.tolist():
                if p1 <= p0:
                    continue
                _motion_tiles(fm, k[p0:p1], fa[p0:p1], fb[p0:p1], ts, ps, tol, ttol, fv, F, max_pairs, hits, new_enters, leaves)
                p0 = p1
                if hits:
                    break
            if hits:
                # Batches come in state order (a chunk's states are laid side by side along the
                # sweep axis), so nothing left can cross, or break the layer order, earlier.
                break
        # resolve the chunk: the first crossing, then layer-order leaves against every enter so far
        t_hit, pair_hit = T, None
        for s_, a_, b_ in hits:
            m_ = int(s_.min())
            if m_ < t_hit:
                h = int(np.flatnonzero(s_ == m_)[0])
                t_hit, pair_hit = m_, (int(a_[h]), int(b_[h]))
        if new_enters:
            enters = [np.concatenate([enters[c]] + [e[c] for e in new_enters]) for c in range(3)]
        best = None
        if leaves and len(enters[0]):
            lt = np.concatenate([x[0] for x in leaves])
            lk = np.concatenate([x[1] for x in leaves])
            side = np.concatenate([x[2] for x in leaves])
            comp = enters[1] * T + enters[0]
            order = np.argsort(comp)
            pos = np.searchsorted(comp[order], lk * T + lt) - 1
            ok = pos >= 0
            e = order[np.maximum(pos, 0)]
            ok &= enters[1][e] == lk
            req = np.where(ok, enters[2][e], 0)
            wrong = (req != 0) & (side != 0) & (side != req)
            if wrong.any():
                w = np.flatnonzero(wrong)
                w = w[np.argmin(lt[w])]
                best = (int(lt[w]), (int(lk[w] // F), int(lk[w] % F)))
        if t_hit < T and (best is None or t_hit <= best[0]):
            return Penetration(int(index[t_hit]), pair_hit)
        if best is not None:
            return Penetration(int(index[best[0]]), best[1])
    return None


def _motion_tiles(fm, k, fa, fb, ts, ps, tol, ttol, fv, F, max_pairs, hits, enters, leaves):
    """Tile stage of :func:`motion_penetration` for facet pairs ``(fa, fb)`` at chunk states
    ``k``: the tiles of each facet that reach the other's plane, their boxes over both states
    (batched sweeps), the narrow phase; appends to ``hits``, ``enters`` and ``leaves``."""
    q = np.arange(len(k))
    cnt_a, cnt_b = fm.count[fa], fm.count[fb]
    qi = np.concatenate([np.repeat(q, cnt_a), np.repeat(q, cnt_b)])
    side = np.concatenate([np.zeros(cnt_a.sum(), np.int64), np.ones(cnt_b.sum(), np.int64)])
    own = np.concatenate([fa, fb])
    cnt = np.concatenate([cnt_a, cnt_b])
    first = np.repeat(fm.start[own] - np.cumsum(cnt) + cnt, cnt)
    tiles = fm.members[first + np.arange(len(qi))]

    # corner distances as linear functions of the flat coordinates, per facet pair
    def plane_fn(s, X, Y):
        nY = fm.R[s, Y, :, 2]
        alpha = np.einsum("kji,kj->ki", fm.R[s, X][:, :, :2], nY)
        beta = np.einsum("ki,ki->k", fm.t[s, X] - fm.t[s, Y], nY)
        return alpha, beta

    xy = fm.tile_flat[tiles]  # (items, 3, 2)
    al_c, be_c = plane_fn(np.concatenate([ts[k], ts[k]]), np.concatenate([fa, fb]), np.concatenate([fb, fa]))
    al_p, be_p = plane_fn(np.concatenate([ps[k], ps[k]]), np.concatenate([fa, fb]), np.concatenate([fb, fa]))
    r = qi + side * len(k)
    dc = xy[..., 0] * al_c[r, None, 0] + xy[..., 1] * al_c[r, None, 1] + be_c[r, None]
    dp = xy[..., 0] * al_p[r, None, 0] + xy[..., 1] * al_p[r, None, 1] + be_p[r, None]
    sc = ts[k[qi]]
    reach = (_any3(dc > tol) & _any3(dc < -tol)) | _all3(np.abs(dc) <= ttol)
    reach |= _all3(np.abs(dp) <= ttol) & (sc > 0)
    qi, side, tiles = qi[reach], side[reach], tiles[reach]
    if not len(qi):
        return
    Tc, Tp, Nc, Np = fm.tiles_at(ts[k[qi]], ps[k[qi]], tiles)
    lo = np.minimum(_min3(Tc), _min3(Tp)) - tol
    hi = np.maximum(_max3(Tc), _max3(Tp)) + tol
    for i, j in _sweep_batches(lo, hi, qi, max_pairs):
        sel = side[i] != side[j]
        i, j = i[sel], j[sel]
        swap = tiles[i] > tiles[j]
        i, j = np.where(swap, j, i), np.where(swap, i, j)
        kk, a, b = k[qi[i]], tiles[i], tiles[j]
        if len(kk) == 0:
            continue
        shared = (fv[a][:, :, None] == fv[b][:, None, :]).any(axis=2).sum(axis=1)
        cur = _Pairs(Tc[i], Tc[j], Nc[i], Nc[j], shared, tol)
        hit = cur.crossing()
        if hit.any():
            hits.append((ts[kk[hit]], a[hit], b[hit]))
        # layer order of coplanar stacked tiles between consecutive states
        later = ts[kk] > 0
        if later.any():
            kl, al, bl = kk[later], a[later], b[later]
            il, jl = i[later], j[later]
            prev = _Pairs(Tp[il], Tp[jl], Np[il], Np[jl], shared[later], tol)
            ov_p = prev.overlapping()
            ov_c = cur.overlapping()[later]
            enter = ~ov_p & ov_c
            leave = ov_p & ~ov_c
            key = al * F + bl
            if enter.any():
                enters.append((ts[kl[enter]], key[enter], prev.sides(enter)))
            if leave.any():
                leaves.append((ts[kl[leave]], key[leave], cur.sides(np.flatnonzero(later)[leave])))
        if hit.any():
            return  # later batches are at the same or later states (see motion_penetration)


def describe_penetration(sheet: Sheet, pen: Penetration) -> str:
    a, b = pen.pair
    return f"{tile_label(sheet, a)} and {tile_label(sheet, b)} pass through each other at sample {pen.sample}"
