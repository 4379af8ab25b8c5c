"""Unfolding a folded form: the crease pattern a FOLD file's 3-D faces were folded from (docs/design.md §4).

A file that carries only folded forms (e.g. a 3-D export of a box-pleated model) is laid flat
across its faces' shared edges (:func:`unfold_folded_form`), turned so its boundary runs along
the axes (:func:`align_boundary`), and, when it has no ``edges_foldAngle``, its fold angles are
measured from the faces' normals (:func:`geometric_fold_angles`; M/V decide the sign at ±180°).
The FOLD reader then fits the flat pattern onto a box-pleat grid like any crease pattern.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import FormatError
from .grid_fit import DECIMAL_NOISE, RELATIVE_NOISE


def _newell(p: np.ndarray) -> np.ndarray:
    """Unit normal of a (planar) polygon by Newell's method, right-handed in vertex order."""
    n = np.cross(p, np.roll(p, -1, axis=0)).sum(0)
    norm = np.linalg.norm(n)
    return n / norm if norm > 0 else n


def unfold_folded_form(coords: np.ndarray, faces: list, where: str) -> np.ndarray:
    """Lay a folded form's faces flat: the crease pattern it was folded from (2-D, ccw faces).

    Faces are rigid polygons; starting from face 0 (its normal → +z), each face reached across a
    shared edge is placed by the proper 2-D isometry that puts the shared edge where its
    neighbour already has it (faces are counter-clockwise, so it lands on the other side).
    O(total face size). Raises :class:`FormatError` when a vertex would land at two places
    (the folded surface is not a developable disc) or a face is not planar.
    """
    X = np.asarray(coords, float)
    if X.shape[1] == 2:
        X = np.c_[X, np.zeros(len(X))]
    L = float(np.ptp(X, axis=0).max()) or 1.0
    tol = max(RELATIVE_NOISE * L, min(DECIMAL_NOISE, 2e-3 * L)) * 10
    local = []  # per face: its vertices in its own isometric 2-D frame (ccw)
    for k, f in enumerate(faces):
        p = X[f]
        n = _newell(p)
        if not np.linalg.norm(n):
            raise FormatError(f"faces_vertices[{k}] is degenerate (zero area)", where)
        if np.abs((p - p[0]) @ n).max() > tol:
            raise FormatError(f"faces_vertices[{k}] is not planar", where)
        e1 = p[1] - p[0]
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(n, e1)
        local.append(np.stack([(p - p[0]) @ e1, (p - p[0]) @ e2], axis=1))
    edge_faces: dict[tuple[int, int], list[tuple[int, int]]] = {}
    for k, f in enumerate(faces):
        for m in range(len(f)):
            u, v = f[m], f[(m + 1) % len(f)]
            edge_faces.setdefault((min(u, v), max(u, v)), []).append((k, m))
    flat = np.full((len(X), 2), np.nan)
    placed = [None] * len(faces)
    placed[0] = local[0]
    queue = [0]
    while queue:
        k = queue.pop()
        f = faces[k]
        for m, pos in enumerate(placed[k]):
            v = f[m]
            if np.isnan(flat[v, 0]):
                flat[v] = pos
            elif np.abs(flat[v] - pos).max() > tol:
                raise FormatError(
                    f"the folded form does not unfold to a flat sheet: vertex {v} lands at two places "
                    f"(a cut, or more or less than 360° of paper around a vertex)",
                    where,
                )
        for m in range(len(f)):
            u, v = f[m], f[(m + 1) % len(f)]
            for g, gm in edge_faces[(min(u, v), max(u, v))]:
                if placed[g] is not None:
                    continue
                # Rigid 2-D map taking g's local copy of the edge onto where face k put it.
                A, B = placed[k][m], placed[k][(m + 1) % len(f)]
                gi = {w: j for j, w in enumerate(faces[g])}
                a, b = local[g][gi[u]], local[g][gi[v]]
                t_src, t_dst = b - a, B - A
                ang = math.atan2(t_dst[1], t_dst[0]) - math.atan2(t_src[1], t_src[0])
                R = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
                placed[g] = (local[g] - a) @ R.T + A
                queue.append(g)
    if any(p is None for p in placed):
        raise FormatError("the folded form is not connected: some faces share no edge with the rest", where)
    return flat


def geometric_fold_angles(X3: np.ndarray, faces: list, ev: np.ndarray, assign) -> np.ndarray:
    """Fold angle of each file edge from the folded form's face normals (FOLD sign rule)."""
    normals = [_newell(np.asarray(X3, float)[f]) for f in faces]
    left: dict[tuple[int, int], int] = {}
    for k, f in enumerate(faces):
        for m in range(len(f)):
            left[(f[m], f[(m + 1) % len(f)])] = k
    out = np.zeros(len(ev))
    for k, (u, v) in enumerate(ev):
        fl, fr = left.get((u, v)), left.get((v, u))
        if fl is None or fr is None:
            continue
        nl, nr = normals[fl], normals[fr]
        d = X3[v] - X3[u]
        d = d / (np.linalg.norm(d) or 1.0)
        rho = math.degrees(math.atan2(float(np.cross(nr, nl) @ d), float(nr @ nl)))
        letter = assign[k] if assign is not None else "U"
        if abs(abs(rho) - 180.0) < 1e-6 and letter in ("M", "V"):
            rho = -180.0 if letter == "M" else 180.0
        out[k] = rho
    return out


def align_boundary(xy: np.ndarray, faces: list) -> np.ndarray:
    """Rotate an unfolded pattern so its boundary runs along the axes where it can.

    The boundary edges (those of one face) vote with their lengths for a direction modulo 90°
    (circular mean of 4θ); the pattern is turned by minus that angle, so a rectangular sheet
    unfolded at any angle becomes axis-aligned. Faces stay counter-clockwise.
    """
    count: dict[tuple[int, int], int] = {}
    for f in faces:
        for m in range(len(f)):
            key = tuple(sorted((f[m], f[(m + 1) % len(f)])))
            count[key] = count.get(key, 0) + 1
    edges = np.array([k for k, c in count.items() if c == 1]).reshape(-1, 2)
    if not len(edges):
        return xy
    d = xy[edges[:, 1]] - xy[edges[:, 0]]
    w = np.hypot(d[:, 0], d[:, 1])
    z = (w * np.exp(4j * np.arctan2(d[:, 1], d[:, 0]))).sum()
    phi = np.angle(z) / 4 if abs(z) > 1e-12 * w.sum() else 0.0
    c, s_ = math.cos(-phi), math.sin(-phi)
    return xy @ np.array([[c, -s_], [s_, c]]).T
