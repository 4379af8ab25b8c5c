"""Authoring: build a design from a list of simple operations on the folded stack.

A design is written the way one folds paper: a list of operations, each acting on the *current
stack* — the sheet as it lies after the previous operations, in the plane of the table. The
operations are the safe building blocks of the paper's designs (An et al. 2011, §3.2 and Figs. 13–16;
docs/design.md §3.2 (c), (d)):

* :class:`Fold` — a simple fold of the whole stack (or of the layers ``only`` picks) along a grid
  line or a 45° diagonal. Every layer the line crosses gets the crease; its sign alternates with the
  layer's facing (a valley of the stack is a mountain on a layer lying face down), which is how a
  folded stack gets alternating mountains and valleys.
* :class:`Pleat` — two parallel folds: the first folds a side over, the second folds the far part
  of the moved layers back (a Z-pleat), so the sheet gets a valley and a mountain.
* :class:`Box` — the tray's corner gadget (docs/design.md §2) at any size: walls up or down along the
  sides of a base rectangle, each corner square folded in half along its diagonal into a two-layer
  flap laid flat against a wall, inside or outside (or continuing a wall past the corner). Sheet
  left beyond a wall whose two flaps lie against it hangs on from that wall (a trunk, a leg).
* :class:`Legs` — a table's corner legs: the edge strips around a base rectangle fold under it and
  the sheet beyond each corner of the base hangs straight down below that corner as a leg — a
  three-dimensional corner gadget that no sequence of simple folds makes (a fold line with flat
  sheet on one side at a point must run straight on through it, so simple folds cannot split an
  edge into a leg and a gap).

While every fold so far is at ±180° the stack is flat and is tracked exactly: each tile carries a
lattice isometry from the sheet to the stack. The first operation with another angle (±90°) makes
the stack three-dimensional; from then on the stack coordinates are frozen, and every later
operation is a crease pattern in those coordinates, pulled back onto each layer the same way (with
the sign flipped on layers a box's ±180° flap folds turned over, :meth:`Stack.layer_facing`). After
every operation the design is folded with :func:`planner.folded_state.folded_state` and must close
(residual ≤ ``CLOSURE_TOL``); while the stack is flat the folded tiles must also sit exactly where
the stack says, which catches a fold that would tear the sheet.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .design import Design
from .errors import DesignError
from .folded_state import CLOSURE_TOL, folded_state
from .kinematics import spanning_tree
from .sheet import Sheet, sheet_for

_EPS = 1e-9


# ------------------------------------------------------------------ operations
@dataclass(frozen=True)
class Fold:
    """Fold the stack along the directed line ``start → end`` (stack coordinates).

    The tiles on the *left* of the line turn by ``angle`` degrees about it (right-hand rule), so a
    positive angle lifts them towards +z: a valley as seen from above the stack, a mountain on the
    layers lying face down. ``only`` restricts the fold to the layers whose tiles have their sheet
    centroid inside the rectangle ``(x0, y0, x1, y1)`` (sheet coordinates) — e.g. one wing of an
    airplane folded down, the other up, or a free flap: a corner folded under the stack, joined
    to the rest only along its fold line, whose tip then folds on its own (the elephant's
    forelegs). Layers the line does not cut off from the rest are refused (the fold would tear).
    """

    start: tuple[float, float]
    end: tuple[float, float]
    angle: float = 180.0
    only: tuple[float, float, float, float] | None = None


@dataclass(frozen=True)
class Pleat:
    """A Z-pleat: fold the left of ``start → end`` over by ``angle``, then fold the moved layers
    back along the parallel line ``width`` units to the right, by the same ``angle`` as seen from
    above, so the sheet gets one valley and one mountain (for ``angle`` > 0)."""

    start: tuple[float, float]
    end: tuple[float, float]
    width: float
    angle: float = 180.0


@dataclass(frozen=True)
class Box:
    """A box: walls of ``height`` along the four sides of ``base`` = ``(x0, y0, x1, y1)``.

    The tray's corner gadget of docs/design.md §2 at any size: the base edges fold by ±90° (``walls`` "up":
    valleys, "down": mountains — a box turned upside down, as a table), and at each corner the
    corner square folds in half along its diagonal into a two-layer flap that lies flat against
    one of the two walls: ``flaps`` "inside" (diagonal −180°, the hinge next to that wall +180°,
    for walls up) or "outside" (+180°, −180°). ``turn`` "ccw" lays each flap against the wall that
    follows the corner going counter-clockwise round the base, "cw" against the other one.
    docs/design.md §3.2 (d): a flap tucked inside sweeps through the walls on the way when it is as tall as
    the base is wide; fold tall boxes with their flaps outside.

    ``tuck``: a flap taller than the wall it lies against is wide reaches past that wall's far
    edge (a fin); with ``tuck`` its part beyond the edge folds back over the flap (±180°, both
    layers), so the flap lies within its wall. Only for flaps inside or outside.
    """

    base: tuple[int, int, int, int]
    height: int
    flaps: str = "inside"
    walls: str = "up"
    turn: str = "ccw"
    tuck: bool = False


@dataclass(frozen=True)
class Legs:
    """Four straight legs under the corners of ``base`` = ``(x0, y0, x1, y1)``.

    The base is the top; the stack beyond it must be four edge strips of one width ``h`` (the
    stack's bounding box is the base grown by ``h`` on every side). Each strip folds under the
    base along the base's edge (−180°). At each corner the sheet beyond the corner — the
    ``h × h`` corner square and the triangles of the two strips next to it, cut off by the 45°
    lines from the corner to the stack's edge — does not fold under: the corner square folds in
    half along its diagonal (−180°) and the two 45° lines fold +90° (on the layers as they lie,
    so a valley of the stack is a mountain on a face-down layer), which stands that piece
    straight down as a vertical panel in the plane of the base's diagonal. Its outer edge (the
    corner square's diagonal, ``h√2`` long) is vertical under the base's corner: a leg, with the
    panel as its brace along the diagonal under the top. The four feet stand on one floor
    ``h√2`` below the base, under its four corners. The corners must be lattice points with
    ``i + j`` even (the 45° lines are diagonals of the box-pleat grid there, docs/design.md §1).
    """

    base: tuple[int, int, int, int]


Operation = Fold | Pleat | Box | Legs


# ----------------------------------------------------------------------- stack
@dataclass(frozen=True, eq=False)
class Stack:
    """The sheet as it lies after some operations.

    ``tiles_matrix`` (F, 2, 2) and ``tiles_offset`` (F, 2) place each tile of the sheet in the
    stack plane (``x ↦ A x + b``, a lattice isometry, det A = +1 face up, −1 face down);
    ``fold_angles`` (E,) are the crease angles so far (degrees, valley > 0); ``flat`` is False
    once some fold is not ±180° (the stack coordinates are then frozen) and ``frozen_angles``
    holds the angles at that moment, so later ±180° creases (a box's flaps) can be told apart.
    """

    sheet: Sheet
    tiles_matrix: np.ndarray
    tiles_offset: np.ndarray
    fold_angles: np.ndarray
    flat: bool = True
    log: tuple = field(default=())
    frozen_angles: np.ndarray | None = None

    @classmethod
    def flat_sheet(cls, nx: int, ny: int) -> "Stack":
        s = sheet_for(nx, ny)
        F = s.num_faces
        return cls(s, np.broadcast_to(np.eye(2), (F, 2, 2)).copy(), np.zeros((F, 2)), np.zeros(s.num_edges))

    @property
    def facing(self) -> np.ndarray:
        """(F,) +1 for tiles lying face up in the stack, −1 face down."""
        return np.rint(np.linalg.det(self.tiles_matrix)).astype(int)

    def layer_facing(self) -> np.ndarray:
        """(F,) the facing a crease of the stack pattern meets on each tile: the stack facing,
        flipped on the tiles that ±180° creases made after the stack was frozen turned over
        (a box's corner flaps and what hangs from them). Parity along the dual spanning tree,
        composed by pointer jumping."""
        if self.frozen_angles is None:
            return self.facing
        s = self.sheet
        flipped = (np.abs(np.abs(self.fold_angles) - 180.0) < _EPS) & (np.abs(self.frozen_angles) < _EPS)
        root = self.design().root_tile
        tree = spanning_tree(s, root)
        par = np.where((tree.hinge >= 0) & flipped[np.maximum(tree.hinge, 0)], -1, 1)
        anc = tree.parent.copy()
        while (anc != root).any():
            par = par * par[anc]
            anc = anc[anc]
        return self.facing * par

    def frozen(self, fold_angles: np.ndarray, op) -> "Stack":
        """The stack after a non-flat operation: same placement, new angles."""
        frozen = self.fold_angles if self.frozen_angles is None else self.frozen_angles
        return Stack(self.sheet, self.tiles_matrix, self.tiles_offset, fold_angles, False, self.log + (op,), frozen)

    @property
    def faces_coords(self) -> np.ndarray:
        """(F, 3, 2) tile corners in stack coordinates."""
        c = self.sheet.vertices_coords[self.sheet.faces_vertices].astype(float)
        return np.einsum("fij,fkj->fki", self.tiles_matrix, c) + self.tiles_offset[:, None, :]

    def design(self, name: str = "design", description: str = "") -> Design:
        return Design(name, self.sheet, np.where(np.abs(self.fold_angles) < _EPS, 0.0, self.fold_angles), description)


def _left_distance(points: np.ndarray, start, end) -> np.ndarray:
    """Signed distance of points to the line start→end, positive on the left."""
    p, q = np.asarray(start, float), np.asarray(end, float)
    d = q - p
    n = np.array([-d[1], d[0]]) / np.linalg.norm(d)
    return (points - p) @ n


def _only_mask(sheet: Sheet, only) -> np.ndarray:
    if only is None:
        return np.ones(sheet.num_faces, dtype=bool)
    x0, y0, x1, y1 = only
    c = sheet.vertices_coords[sheet.faces_vertices].mean(axis=1)
    return (c[:, 0] > x0) & (c[:, 0] < x1) & (c[:, 1] > y0) & (c[:, 1] < y1)


def _check_line(start, end, where: str) -> None:
    d = np.asarray(end, float) - np.asarray(start, float)
    if not np.any(d):
        raise DesignError("fold line has zero length", where)
    if d[0] != 0 and d[1] != 0 and abs(d[0]) != abs(d[1]):
        raise DesignError("fold line is neither a grid line nor a 45° diagonal", where)


def _crease_line(stack: Stack, start, end, angle: float, selected: np.ndarray, where: str):
    """Crease the selected layers along a line of the stack: the pull-back of one fold.

    Returns (new fold angles, moving tiles). A hinge is creased when its image lies on the
    (infinite) line, it joins two selected tiles lying flat on either side of
    the line (angle 0 so far) — a hinge already folded at ±180° on the line is a fold edge of the
    stack with both tiles on one side and stays as it is. The crease angle on the layer is
    ``angle × facing`` (a valley of the stack is a mountain of a layer lying face down).
    """
    s = stack.sheet
    fc = stack.faces_coords  # (F, 3, 2)
    dist = _left_distance(fc.reshape(-1, 2), start, end).reshape(-1, 3)
    crossing = (dist.max(axis=1) > _EPS) & (dist.min(axis=1) < -_EPS) & selected
    if crossing.any():
        f = int(np.flatnonzero(crossing)[0])
        (a, b), (c, d), (e, g) = s.vertices_coords[s.faces_vertices[f]].tolist()
        raise DesignError(
            f"the fold line cuts through tile ({a},{b})-({c},{d})-({e},{g}) of the sheet; "
            "fold along a line of hinges in every layer",
            where,
        )
    moving = (dist.mean(axis=1) > _EPS) & selected
    ev = s.edges_vertices
    ef = s.edges_faces
    h = s.hinges
    f0, f1 = ef[h, 0], ef[h, 1]
    split = moving[f0] != moving[f1]
    # Image of each hinge in the stack (from its left tile) and whether it lies on the line.
    vc = s.vertices_coords.astype(float)
    A, b = stack.tiles_matrix[f0], stack.tiles_offset[f0]
    pu = np.einsum("nij,nj->ni", A, vc[ev[h, 0]]) + b
    pv = np.einsum("nij,nj->ni", A, vc[ev[h, 1]]) + b
    on = (np.abs(_left_distance(pu, start, end)) < _EPS) & (np.abs(_left_distance(pv, start, end)) < _EPS)
    both = selected[f0] & selected[f1]
    old = stack.fold_angles[h]
    flat_join = np.abs(old) < _EPS
    crease = on & both & flat_join & split
    tear = split & ~crease
    if tear.any():
        e = int(h[np.flatnonzero(tear)[0]])
        raise DesignError(
            f"the fold would tear the sheet at {s.edge_label(e)}: it joins a tile that folds to one "
            "that does not, off the fold line (choose the layers with `only` so they stay connected)",
            where,
        )
    angles = stack.fold_angles.copy()
    angles[h[crease]] = angle * stack.layer_facing()[f0[crease]]
    return angles, moving


def _chord(dist: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval (along the line) where the line crosses each triangle (F,), from signed distances."""
    lo = np.full(len(dist), np.inf)
    hi = np.full(len(dist), -np.inf)
    for i in range(3):
        j = (i + 1) % 3
        di, dj = dist[:, i], dist[:, j]
        cross = (di * dj < 0) | (np.abs(di) < _EPS)
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.where(np.abs(di - dj) > 0, di / (di - dj), 0.0)
        x = t[:, i] + w * (t[:, j] - t[:, i])
        lo = np.where(cross, np.minimum(lo, x), lo)
        hi = np.where(cross, np.maximum(hi, x), hi)
    return lo, hi


def _reflect(stack: Stack, moving: np.ndarray, start, end) -> tuple[np.ndarray, np.ndarray]:
    """Tile placements after the moving tiles are folded over the line by ±180° (a reflection)."""
    p = np.asarray(start, float)
    d = np.asarray(end, float) - p
    d /= np.linalg.norm(d)
    M = 2.0 * np.outer(d, d) - np.eye(2)
    A, b = stack.tiles_matrix.copy(), stack.tiles_offset.copy()
    A[moving] = np.rint(M @ A[moving])
    b[moving] = (b[moving] - p) @ M.T + p
    return A, b


def _is_half_turn(angle: float) -> bool:
    return abs(abs(angle) - 180.0) < _EPS


def apply_fold(stack: Stack, op: Fold, where: str = "fold") -> Stack:
    """One simple fold of the stack (see :class:`Fold`)."""
    _check_line(op.start, op.end, where)
    if not -180.0 <= op.angle <= 180.0 or op.angle == 0:
        raise DesignError(f"fold angle {op.angle:g} must be nonzero and within [-180, 180]", where)
    selected = _only_mask(stack.sheet, op.only)
    angles, moving = _crease_line(stack, op.start, op.end, op.angle, selected, where)
    if not moving.any() or moving.sum() == selected.sum():
        raise DesignError("the fold line does not cross the stack (nothing, or everything, lies on its left)", where)
    if stack.flat and _is_half_turn(op.angle):
        A, b = _reflect(stack, moving, op.start, op.end)
        return Stack(stack.sheet, A, b, angles, True, stack.log + (op,))
    return stack.frozen(angles, op)


def apply_pleat(stack: Stack, op: Pleat, where: str = "pleat") -> Stack:
    """A Z-pleat (see :class:`Pleat`); the stack must still be flat."""
    if not stack.flat or not _is_half_turn(op.angle):
        raise DesignError("a pleat folds a flat stack by ±180°", where)
    first = apply_fold(stack, Fold(op.start, op.end, op.angle), where + " (first fold)")
    p, q = np.asarray(op.start, float), np.asarray(op.end, float)
    d = (q - p) / np.linalg.norm(q - p)
    right = np.array([d[1], -d[0]])
    p2, q2 = p + op.width * right, q + op.width * right
    moved = np.any(first.tiles_matrix != stack.tiles_matrix, axis=(1, 2)) | np.any(
        first.tiles_offset != stack.tiles_offset, axis=1
    )
    selected = moved
    # Second fold: the far part of the moved layers (right of the first line, beyond the second)
    # goes back over, i.e. the left of the reversed second line.
    angles, moving = _crease_line(first, tuple(q2), tuple(p2), op.angle, selected, where + " (second fold)")
    if not moving.any():
        raise DesignError(f"the pleat's second line lies beyond the folded layers (width {op.width:g})", where)
    st = Stack(first.sheet, first.tiles_matrix, first.tiles_offset, angles, True, first.log)
    A, b = _reflect(st, moving, tuple(q2), tuple(p2))
    return Stack(st.sheet, A, b, angles, True, stack.log + (op,))


def _per_corner(value, allowed: tuple[str, ...], what: str, where: str) -> tuple[str, str, str, str]:
    values = (value,) * 4 if isinstance(value, str) else tuple(value)
    if len(values) != 4 or any(v not in allowed for v in values):
        raise DesignError(
            f"box {what} must be one of {', '.join(allowed)} or four of them (corners ccw from lower left), "
            f"got {value!r}",
            where,
        )
    return values  # type: ignore[return-value]


def box_creases(op: Box, where: str = "box") -> list[tuple[tuple[int, int], tuple[int, int], float]]:
    """The crease segments of a :class:`Box` in stack coordinates: (start, end, angle)."""
    x0, y0, x1, y1 = op.base
    h = op.height
    if op.walls not in ("up", "down"):
        raise DesignError(f"box walls must be 'up' or 'down', got {op.walls!r}", where)
    flaps = _per_corner(op.flaps, ("inside", "outside", "extend"), "flaps", where)
    turns = _per_corner(op.turn, ("ccw", "cw"), "turn", where)
    if not (x1 > x0 and y1 > y0 and h >= 1):
        raise DesignError(f"box base {op.base} must have positive size and height ≥ 1", where)
    if "inside" in flaps and h >= min(x1 - x0, y1 - y0):
        # docs/design.md §3.2 (d): a tucked flap this tall sweeps through the walls on the way up.
        raise DesignError(
            f"corner flaps {h} high tucked inside a base {min(x1 - x0, y1 - y0)} wide would sweep "
            "through the walls while folding; fold them outside",
            where,
        )
    w = 1.0 if op.walls == "up" else -1.0
    out = [
        ((x0, y0), (x1, y0), 90.0 * w),
        ((x1, y0), (x1, y1), 90.0 * w),
        ((x0, y1), (x1, y1), 90.0 * w),
        ((x0, y0), (x0, y1), 90.0 * w),
    ]
    # Corners counter-clockwise from the lower left. `a` and `b` run outward from the corner
    # along the two base-edge lines (the pattern turns with the corner, so the four gadgets are
    # images of one another under quarter turns); the hinge along `b` separates the corner square
    # from the wall that follows the corner counter-clockwise.
    corners = [
        ((x0, y0), (-1, 0), (0, -1)),
        ((x1, y0), (0, -1), (1, 0)),
        ((x1, y1), (1, 0), (0, 1)),
        ((x0, y1), (0, 1), (-1, 0)),
    ]
    for ((cx, cy), a, b), flap, turn in zip(corners, flaps, turns):
        far = (cx + h * (a[0] + b[0]), cy + h * (a[1] + b[1]))
        side_a = ((cx, cy), (cx + h * a[0], cy + h * a[1]))
        side_b = ((cx, cy), (cx + h * b[0], cy + h * b[1]))
        # docs/design.md §2 reference (tray, corner (1,1), "ccw"): hinge (0,1)-(1,1) +90 (side a),
        # (1,0)-(1,1) +180 (side b, the flap lies against the bottom wall), diagonal −180.
        quarter_side, flat_side = (side_a, side_b) if turn == "ccw" else (side_b, side_a)
        if flap == "extend":
            # The flap continues the wall next to `flat_side` beyond the corner (that hinge
            # stays flat), its other half folded under it along the diagonal.
            out.append((*quarter_side, -90.0 * w))
            out.append(((cx, cy), far, -180.0 * w))
            continue
        s = 1.0 if flap == "inside" else -1.0
        out.append((*quarter_side, 90.0 * w))
        out.append((*flat_side, 180.0 * w * s))
        out.append(((cx, cy), far, -180.0 * w * s))
        # The wall the flap lies against runs from the corner edge away from the corner square,
        # along -a (flat side b) or -b (flat side a); its width is the base's extent that way.
        width = (x1 - x0 if a[1] == 0 else y1 - y0) if flat_side is side_b else (x1 - x0 if b[1] == 0 else y1 - y0)
        if op.tuck and h > width:
            # Each half of the flap creased at distance `width` from the corner edge (the half on
            # side a measured along b and vice versa); the two creases meet on the diagonal.
            knee = (cx + width * (a[0] + b[0]), cy + width * (a[1] + b[1]))
            out.append((knee, (knee[0] + (h - width) * a[0], knee[1] + (h - width) * a[1]), 180.0 * w * s))
            out.append((knee, (knee[0] + (h - width) * b[0], knee[1] + (h - width) * b[1]), -180.0 * w * s))
    return out


def apply_box(stack: Stack, op: Box, where: str = "box") -> Stack:
    """A box with corner gadgets (see :class:`Box`), on every layer of the stack.

    The box's outline (the base grown by the wall height) must lie within the stack. Material
    beyond it is allowed only past the top of a wall whose two corner flaps lie against that
    wall: it continues the wall (a trunk, a flange) and the flaps' fold lines run on through it
    to the edge of the stack. Anything else would not close and is refused.
    """
    creases = box_creases(op, where)
    x0, y0, x1, y1 = op.base
    h = op.height
    fc = stack.faces_coords.reshape(-1, 2)
    lo, hi = fc.min(axis=0), fc.max(axis=0)
    if not (lo[0] <= x0 - h and lo[1] <= y0 - h and hi[0] >= x1 + h and hi[1] >= y1 + h):
        raise DesignError(
            f"the box (base {op.base}, height {h}) does not fit in the stack, which spans "
            f"({lo[0]:g},{lo[1]:g})-({hi[0]:g},{hi[1]:g})",
            where,
        )
    extended = []
    for p, q, a in creases:
        if abs(a) == 180.0 and (p[0] == q[0] or p[1] == q[1]):
            # A flap's fold line along a base-edge line: run it on to the stack's edge.
            d = np.sign(np.subtract(q, p))
            reach = [(hi[k] - q[k]) / d[k] if d[k] > 0 else (q[k] - lo[k]) / -d[k] for k in (0, 1) if d[k] != 0][0]
            if reach > 0:
                extended.append((q, tuple(np.add(q, d * reach).astype(int).tolist()), a))
    st = stack
    facing = stack.layer_facing()  # all the box's creases meet the layers as they lie now
    for k, (p, q, a) in enumerate(creases + extended):
        _check_line(p, q, where)
        selected = np.ones(stack.sheet.num_faces, dtype=bool)
        label = f"{where}, crease {k} ({p[0]},{p[1]})-({q[0]},{q[1]})"
        new, _ = _crease_segment(st, p, q, a, selected, label, facing, required=k < len(creases))
        st = Stack(st.sheet, st.tiles_matrix, st.tiles_offset, new, st.flat, st.log, st.frozen_angles)
    return stack.frozen(st.fold_angles, op)


def _crease_segment(stack: Stack, p, q, angle, selected, where, facing, required: bool = True):
    """Pull back one crease *segment* onto every layer: hinges whose image lies on it."""
    s = stack.sheet
    fc = stack.faces_coords
    dist = _left_distance(fc.reshape(-1, 2), p, q).reshape(-1, 3)
    pp, qq = np.asarray(p, float), np.asarray(q, float)
    length = np.linalg.norm(qq - pp)
    u = (qq - pp) / length
    t = (fc - pp) @ u
    crossing = (dist.max(axis=1) > _EPS) & (dist.min(axis=1) < -_EPS) & selected
    if crossing.any():
        lo, hi = _chord(dist, t)
        crossing &= (np.minimum(hi, length) - np.maximum(lo, 0.0)) > _EPS
    if crossing.any():
        f = int(np.flatnonzero(crossing)[0])
        (a, b), (c, d), (e, g) = s.vertices_coords[s.faces_vertices[f]].tolist()
        raise DesignError(f"the crease cuts through tile ({a},{b})-({c},{d})-({e},{g}) of the sheet", where)
    ev, ef, h = s.edges_vertices, s.edges_faces, s.hinges
    f0 = ef[h, 0]
    vc = s.vertices_coords.astype(float)
    A, b = stack.tiles_matrix[f0], stack.tiles_offset[f0]
    pu = np.einsum("nij,nj->ni", A, vc[ev[h, 0]]) + b
    pv = np.einsum("nij,nj->ni", A, vc[ev[h, 1]]) + b
    on = (np.abs(_left_distance(pu, p, q)) < _EPS) & (np.abs(_left_distance(pv, p, q)) < _EPS)
    tu, tv = (pu - pp) @ u, (pv - pp) @ u
    on &= (np.minimum(tu, tv) > -_EPS) & (np.maximum(tu, tv) < length + _EPS)
    on &= selected[f0] & selected[ef[h, 1]] & (np.abs(stack.fold_angles[h]) < _EPS)
    if not on.any() and required:
        raise DesignError("no hinge of the sheet lies on this crease", where)
    angles = stack.fold_angles.copy()
    angles[h[on]] = angle * facing[f0[on]]
    return angles, None


def legs_creases(op: Legs, h: int, where: str = "legs") -> list[tuple[tuple[int, int], tuple[int, int], float]]:
    """The crease segments of :class:`Legs` (strips ``h`` wide) in stack coordinates."""
    x0, y0, x1, y1 = op.base
    if not (x1 > x0 and y1 > y0 and h >= 1):
        raise DesignError(f"legs base {op.base} must have positive size with strips around it", where)
    bad = [(x, y) for x, y in [(x0, y0), (x1, y0), (x1, y1), (x0, y1)] if (x + y) % 2]
    if bad:
        raise DesignError(
            f"legs: the base corner ({bad[0][0]},{bad[0][1]}) has i + j odd, so no 45° line of the grid "
            "leaves it; choose a base whose corners have i + j even",
            where,
        )
    out = [
        ((x0, y0), (x1, y0), -180.0),
        ((x1, y0), (x1, y1), -180.0),
        ((x0, y1), (x1, y1), -180.0),
        ((x0, y0), (x0, y1), -180.0),
    ]
    # Each corner with its two outward normals u, v: the 45° lines along u - v and v - u cut the
    # leg off the two strips (+90°), the corner square's diagonal along u + v folds it in half.
    for (cx, cy), u, v in [
        ((x0, y0), (-1, 0), (0, -1)),
        ((x1, y0), (0, -1), (1, 0)),
        ((x1, y1), (1, 0), (0, 1)),
        ((x0, y1), (0, 1), (-1, 0)),
    ]:
        for d, angle in [((u[0] - v[0], u[1] - v[1]), 90.0), ((v[0] - u[0], v[1] - u[1]), 90.0),
                         ((u[0] + v[0], u[1] + v[1]), -180.0)]:
            out.append(((cx, cy), (cx + h * d[0], cy + h * d[1]), angle))
    return out


def apply_legs(stack: Stack, op: Legs, where: str = "legs") -> Stack:
    """Corner legs under a base (see :class:`Legs`), on every layer of a flat stack."""
    if not stack.flat:
        raise DesignError("legs fold a flat stack (before any ±90° fold)", where)
    x0, y0, x1, y1 = op.base
    fc = stack.faces_coords.reshape(-1, 2)
    lo, hi = fc.min(axis=0), fc.max(axis=0)
    margins = {x0 - lo[0], y0 - lo[1], hi[0] - x1, hi[1] - y1}
    if len(margins) != 1 or min(margins) < 1:
        raise DesignError(
            f"legs: the stack ({lo[0]:g},{lo[1]:g})-({hi[0]:g},{hi[1]:g}) must reach the same distance "
            f"beyond every side of the base {op.base} (equal strips, so the legs meet one floor)",
            where,
        )
    h = int(margins.pop())
    st = stack
    facing = stack.layer_facing()
    for k, (p, q, a) in enumerate(legs_creases(op, h, where)):
        label = f"{where}, crease {k} ({p[0]},{p[1]})-({q[0]},{q[1]})"
        selected = np.ones(stack.sheet.num_faces, dtype=bool)
        new, _ = _crease_segment(st, p, q, a, selected, label, facing)
        st = Stack(st.sheet, st.tiles_matrix, st.tiles_offset, new, st.flat, st.log, st.frozen_angles)
    return stack.frozen(st.fold_angles, op)


# -------------------------------------------------------------------- checking
def check_stack(stack: Stack, where: str) -> None:
    """The design so far must close; a flat stack must also fold to exactly its own placement."""
    d = stack.design()
    st = folded_state(d)
    if st.max_closure > CLOSURE_TOL:
        i, j = st.worst_vertex()
        raise DesignError(
            f"the fold angles do not close at vertex ({i},{j}) (residual {st.max_closure:.3g})", where
        )
    if stack.flat:
        # Expected 3-D placement: the stack placement, seen from the root tile's frame.
        fc = stack.faces_coords
        r = d.root_tile
        A, b = stack.tiles_matrix[r], stack.tiles_offset[r]
        flat = (fc - b) @ A  # A orthogonal: A^-1 = A^T, so (x - b) A = A^T (x - b)
        got = st.faces_coords
        err = np.abs(got[..., :2] - flat).max() + np.abs(got[..., 2]).max()
        if err > 1e-6:
            raise DesignError(f"the folded sheet does not lie where the stack says (off by {err:.3g})", where)


def author(
    name: str,
    nx: int,
    ny: int,
    operations: Sequence[Operation],
    description: str = "",
) -> Design:
    """Build a design on an ``nx × ny`` sheet from a list of operations (see the module doc).

    Each operation acts on the stack the previous ones left; after each, the design must close
    (DesignError naming the operation otherwise). Complexity: O(k (E + F)) numpy work for k
    operations, plus one folded state per operation.
    """
    stack = author_stack(nx, ny, operations)
    return stack.design(name, description)


def author_stack(nx: int, ny: int, operations: Sequence[Operation]) -> Stack:
    """The :class:`Stack` after ``operations`` (each checked as in :func:`author`)."""
    stack = Stack.flat_sheet(nx, ny)
    for k, op in enumerate(operations):
        where = f"operation {k} ({type(op).__name__.lower()})"
        if isinstance(op, Fold):
            stack = apply_fold(stack, op, where)
        elif isinstance(op, Pleat):
            stack = apply_pleat(stack, op, where)
        elif isinstance(op, Box):
            stack = apply_box(stack, op, where)
        elif isinstance(op, Legs):
            stack = apply_legs(stack, op, where)
        else:
            raise DesignError(f"unknown operation {op!r}", where)
        check_stack(stack, where)
    return stack
