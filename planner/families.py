"""Generated design families: simple-fold stacks (test and benchmark material, docs/design.md §3.2).

A *simple fold* folds the whole current stack along one line of its folded image: a grid line
``x = c`` or ``y = c``, or a diagonal ``x − y = c`` or ``x + y = c``; every layer on one side turns
by the same angle about the line. While every fold is ±180° the stack stays flat and its image is
a set of lattice triangles; only the last fold may be ±90°. Such a design is always foldable: its
last fold is one rigid rotation of everything on one side of the line in the folded image, and
undoing the folds one by one, in reverse order, is a collision-free motion from the design to
flat (docs/design.md §3.2 (c)).

:func:`simple_fold_design` builds the design of a given fold list; :func:`random_simple_fold_design`
draws a random fold list (the family the planner is tested and benchmarked on);
:func:`simple_fold_motion` replays a fold list as a motion (the reference motion that shows the
design folds).
"""

from __future__ import annotations

import numpy as np

from .design import Design
from .sheet import sheet_for

_LINES = {"x": (1.0, 0.0), "y": (0.0, 1.0), "d": (1.0, -1.0), "a": (1.0, 1.0)}


class _Stack:
    """The flat stack while every fold so far is ±180°: per-tile isometry ``p ↦ M p + b``."""

    def __init__(self, nx: int, ny: int):
        self.sheet = sheet = sheet_for(nx, ny)
        F = sheet.num_faces
        self.M = np.broadcast_to(np.eye(2), (F, 2, 2)).copy()
        self.b = np.zeros((F, 2))
        self.xy = sheet.vertices_coords.astype(float)
        self.angles = np.zeros(sheet.num_edges)

    def image(self) -> np.ndarray:
        """(F, 3, 2) tile corners in the plane of the stack."""
        fv = self.sheet.faces_vertices
        return np.einsum("fij,fkj->fki", self.M, self.xy[fv]) + self.b[:, None, :]

    def side(self, kind: str, c: float):
        """Tiles on the moving side of the line (``a · p > c``), or a reason it is no fold."""
        s = self.image() @ np.array(_LINES[kind]) - c
        pos, neg = (s > 1e-9).any(axis=1), (s < -1e-9).any(axis=1)
        if (pos & neg).any():
            return None, "cuts a tile"
        if not pos.any() or pos.all():
            return None, "folds nothing"
        return pos, ""

    def lines(self, kind: str) -> list[int]:
        """Every ``c`` for which the line of ``kind`` folds part of the stack without cutting a tile."""
        s = self.image() @ np.array(_LINES[kind])
        tmin, tmax = s.min(axis=1), s.max(axis=1)
        lo, hi = int(np.ceil(s.min() - 1e-9)), int(np.floor(s.max() + 1e-9))
        c = np.arange(lo + 1, hi, dtype=float)[:, None]
        cut = ((tmin[None] < c - 1e-9) & (tmax[None] > c + 1e-9)).any(axis=1)
        moves = tmax[None] > c + 1e-9
        ok = ~cut & moves.any(axis=1) & ~moves.all(axis=1)
        return [int(x) for x in c[ok, 0]]

    def fold(self, kind: str, c: float, angle: float) -> np.ndarray:
        side, why = self.side(kind, c)
        if side is None:
            raise ValueError(f"the line {kind} = {c} {why}")
        sheet = self.sheet
        ef = sheet.edges_faces
        e = np.flatnonzero(sheet.edges_is_hinge & (side[np.maximum(ef[:, 0], 0)] != side[np.maximum(ef[:, 1], 0)]))
        stay = np.where(side[ef[e, 0]], ef[e, 1], ef[e, 0])
        orient = np.sign(np.linalg.det(self.M[stay]))
        self.angles[e] = angle * orient
        if abs(angle) == 180:
            a = np.array(_LINES[kind])
            u = a / np.linalg.norm(a)
            Rf = np.eye(2) - 2 * np.outer(u, u)
            shift = 2 * c * u / np.linalg.norm(a)
            self.M[side] = Rf @ self.M[side]
            self.b[side] = self.b[side] @ Rf.T + shift
        return e


def simple_fold_design(name: str, nx: int, ny: int, folds, description: str = "") -> Design:
    """The design made by folding the whole stack along lines of its folded image in turn.

    ``folds`` is a list of ``(kind, c, angle)``: the line ``x = c`` ("x"), ``y = c`` ("y"),
    ``x − y = c`` ("d") or ``x + y = c`` ("a") in the current folded image; every layer on the
    side where the line's left-hand expression exceeds c turns by ``angle`` (+ towards the
    top of the stack, i.e. a valley seen from a face-up layer). Only the last fold may be
    other than ±180°. Raises ValueError when a line cuts a tile or folds nothing.
    """
    stack = _Stack(nx, ny)
    for n, (kind, c, angle) in enumerate(folds):
        if n < len(folds) - 1 and abs(angle) != 180:
            raise ValueError("only the last simple fold may be other than ±180°")
        try:
            stack.fold(kind, c, angle)
        except ValueError as e:
            raise ValueError(f"fold {n} ({kind} = {c}): {e}") from None
    sheet, angles = stack.sheet, stack.angles
    return Design.from_creases(
        name, nx, ny, [(tuple(p), tuple(q), angles[e]) for e in np.flatnonzero(angles) for p, q in [sheet.edge_name(e)]],
        description,
    )


def random_simple_folds(rng: np.random.Generator, nx: int, ny: int | None = None, max_folds: int = 6) -> list:
    """A random fold list for an ``nx × ny`` sheet: 1 … ``max_folds`` simple folds, each along a
    uniformly drawn kind of line (x, y, d, a) and position among the lines that fold part of the
    current stack without cutting a tile, ±180° each; the last one ±90° or ±180° (even odds).
    Fewer folds when the stack cannot be folded further."""
    ny = nx if ny is None else ny
    stack = _Stack(nx, ny)
    k = int(rng.integers(1, max_folds + 1))
    folds = []
    for i in range(k):
        options = [(kind, c) for kind in "xyda" for c in stack.lines(kind)]
        if not options:
            break
        kinds = sorted({kind for kind, _ in options})
        kind = str(rng.choice(kinds))
        cs = [c for kd, c in options if kd == kind]
        c = int(rng.choice(cs))
        angle = 180 * int(rng.choice([-1, 1]))
        stack.fold(kind, c, angle)
        folds.append([kind, c, angle])
    if folds:
        folds[-1][2] = int(rng.choice([90, 180])) * int(rng.choice([-1, 1]))
    # the last fold is the only one that may be 90°; the stack before it is flat
    return [tuple(f) for f in folds]


def random_simple_fold_design(rng: np.random.Generator, n: int, max_folds: int = 6, name: str = "random") -> tuple[Design, list]:
    """A random design of the simple-fold family on an ``n × n`` sheet and its fold list."""
    folds = random_simple_folds(rng, n, n, max_folds)
    return simple_fold_design(name, n, n, folds, description=f"simple folds {folds}"), folds


def simple_fold_steps(nx: int, ny: int, folds) -> list[tuple[np.ndarray, np.ndarray]]:
    """For each fold of ``folds`` (as in :func:`simple_fold_design`): its creases and their
    angles (degrees)."""
    stack = _Stack(nx, ny)
    out = []
    for kind, c, angle in folds:
        before = stack.angles.copy()
        e = stack.fold(kind, c, angle)
        out.append((e, stack.angles[e] - before[e]))
    return out


def simple_fold_motion(design: Design, folds, step_deg: float = 2.0):
    """The reference motion of a simple-fold design: its folds replayed one at a time, in order,
    each a rigid rotation sampled every ``step_deg`` degrees, validated by
    :func:`planner.user_motion.validate_motion` (closure recomputed, no crossing tiles)."""
    from .user_motion import validate_motion

    sheet = design.sheet
    A = [np.zeros(sheet.num_edges)]
    for e, ang in simple_fold_steps(sheet.nx, sheet.ny, folds):
        n = int(np.ceil(np.abs(ang).max() / step_deg))
        for s in range(1, n + 1):
            a = A[-1].copy()
            a[e] = ang * (s / n)
            A.append(a)
    A = np.array(A)
    return validate_motion(design, np.linspace(0.0, 1.0, len(A)), A, where="simple-fold replay")


#: Sheet sizes of the simple-fold sweep (tests and ``bench/bench_families.py``).
SWEEP_SIZES = (4, 6, 8, 12, 16, 24, 32)


def simple_fold_sweep(sizes=SWEEP_SIZES, count: int = 72, start: int = 0):
    """The seeded sweep over the simple-fold family: ``(n, seed, design, folds)`` for every size
    in ``sizes`` and seed ``start … start + count − 1``; the design of ``(n, seed)`` is always the
    same (``numpy.random.default_rng([n, seed])``)."""
    for n in sizes:
        for seed in range(start, start + count):
            d, folds = random_simple_fold_design(np.random.default_rng([n, seed]), n, name=f"simple-{n}-{seed}")
            yield n, seed, d, folds
