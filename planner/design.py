"""A target design: fold angles on the hinges of one box-pleat sheet (docs/design.md §1, §2, §4).

A design is plain data: a sheet and ``fold_angles`` in degrees, one per edge (boundary edges 0),
valley > 0, mountain < 0. Files list creases by lattice endpoints; a long straight crease is split
into unit hinges here, and every problem is reported with the crease (by its endpoints and its
place in the file) or the vertex it concerns.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np

from .errors import DesignError
from .sheet import Sheet, orient_angles, sheet_for

#: Actuator angles of the paper's sheets (degrees).
ACTUATOR_ANGLES = (-180.0, -90.0, 0.0, 90.0, 180.0)


@dataclass(frozen=True)
class Crease:
    """One crease as written in a file: lattice endpoints and a fold angle in degrees."""

    start: tuple[int, int]
    end: tuple[int, int]
    angle: float


@dataclass(frozen=True, eq=False)
class Design:
    name: str
    sheet: Sheet
    fold_angles: np.ndarray  # (E,) degrees, read-only
    description: str = ""
    root: int | None = field(default=None)  # tile held fixed when folding (None: centre tile)

    def __post_init__(self):
        a = np.array(self.fold_angles, dtype=float)
        if a.shape != (self.sheet.num_edges,):
            raise DesignError(f"expected {self.sheet.num_edges} fold angles, got {a.shape}")
        a.setflags(write=False)
        object.__setattr__(self, "fold_angles", a)

    # ------------------------------------------------------------ construction
    @classmethod
    def from_creases(
        cls,
        name: str,
        nx: int,
        ny: int,
        creases: Iterable[Crease | tuple],
        description: str = "",
        where: str = "",
    ) -> "Design":
        """Build a design from long creases, splitting each into unit hinges.

        ``where`` prefixes error locations (e.g. the file name). A crease must run along a grid
        line or a box-pleat diagonal, stay on the sheet, avoid the boundary, and each unit piece
        must be a hinge of the alternating-diagonal grid. Two creases that cover the same hinge
        must agree on its angle.
        """
        sheet = sheet_for(nx, ny)
        angles = np.zeros(sheet.num_edges)
        owner = np.full(sheet.num_edges, -1)
        prefix = f"{where}: " if where else ""
        for k, c in enumerate(creases):
            if not isinstance(c, Crease):
                c = Crease(*c)
            loc = f"{prefix}crease {k} ({_pt(c.start)}-{_pt(c.end)})"
            p, q = _lattice_point(c.start, loc), _lattice_point(c.end, loc)
            angle = _angle(c.angle, loc)
            for e in unit_hinges(sheet, p, q, loc):
                if owner[e] >= 0 and angles[e] != angle:
                    raise DesignError(
                        f"{sheet.edge_label(e)} is given angle {angles[e]:g} by crease {owner[e]} "
                        f"and {angle:g} by crease {k}: inconsistent angles",
                        loc,
                    )
                angles[e], owner[e] = angle, k
        return cls(name=name, sheet=sheet, fold_angles=angles, description=description)

    # -------------------------------------------------------------- queries
    @property
    def creases(self) -> np.ndarray:
        """Edge indices of the hinges this design folds (nonzero angle)."""
        return np.flatnonzero(self.fold_angles != 0)

    def crease_list(self) -> list[Crease]:
        s = self.sheet
        out = []
        for e in self.creases:
            (a, b), (c, d) = s.edge_name(e)
            out.append(Crease((a, b), (c, d), float(self.fold_angles[e])))
        return out

    @property
    def root_tile(self) -> int:
        if self.root is not None:
            return int(self.root)
        s = self.sheet
        i, j = min(s.nx // 2, s.nx - 1), min(s.ny // 2, s.ny - 1)
        return 2 * (i * s.ny + j)

    # ------------------------------------------------------------ transforms
    def oriented(self, orientation: str) -> "Design":
        """This design with a D4 element applied to the sheet (paper §6).

        Mirrors keep every crease's sign (docs/design.md §1), so angles move with their hinges unchanged.
        """
        a, root = orient_angles(self.sheet, orientation, self.fold_angles, self.root)
        return Design(self.name, self.sheet, a, self.description, root)

    def refined(self, s: int) -> "Design":
        """The same design on the ``s``-times finer grid (each hinge becomes s hinges)."""
        if s == 1:
            return self
        fine = self.sheet.refine(s)
        a = np.zeros(fine.num_edges)
        a[self.sheet.refinement_edges(s)] = self.fold_angles[:, None]
        return Design(self.name, fine, a, self.description)

    def with_angles(self, fold_angles: np.ndarray) -> "Design":
        return Design(self.name, self.sheet, fold_angles, self.description, self.root)


def _pt(p) -> str:
    try:
        return "(" + ",".join(f"{float(x):g}" for x in p) + ")"
    except (TypeError, ValueError):
        return repr(p)


def _lattice_point(p, loc: str) -> tuple[int, int]:
    try:
        x, y = p
        x, y = float(x), float(y)
    except (TypeError, ValueError):
        raise DesignError(f"endpoint {p!r} is not a pair of numbers", loc) from None
    if not (x.is_integer() and y.is_integer()):
        raise DesignError(f"endpoint {_pt(p)} is not a lattice point of the grid", loc)
    return int(x), int(y)


def _angle(a, loc: str) -> float:
    try:
        a = float(a)
    except (TypeError, ValueError):
        raise DesignError(f"fold angle {a!r} is not a number", loc) from None
    if not math.isfinite(a) or not -180.0 <= a <= 180.0:
        raise DesignError(f"fold angle {a:g} is outside [-180, 180]", loc)
    return a


def unit_hinges(sheet: Sheet, p: tuple[int, int], q: tuple[int, int], loc: str) -> list[int]:
    """Split the straight crease p→q into the sheet's unit hinges, or raise saying why not."""
    (i0, j0), (i1, j1) = p, q
    for i, j in (p, q):
        if not (0 <= i <= sheet.nx and 0 <= j <= sheet.ny):
            raise DesignError(f"endpoint ({i},{j}) is off the {sheet.nx}×{sheet.ny} sheet", loc)
    di, dj = i1 - i0, j1 - j0
    if di == 0 and dj == 0:
        raise DesignError("crease has zero length", loc)
    if di != 0 and dj != 0 and abs(di) != abs(dj):
        raise DesignError("crease is neither along a grid line nor a 45° diagonal", loc)
    n = max(abs(di), abs(dj))
    si, sj = np.sign(di), np.sign(dj)
    out = []
    for k in range(n):
        a, b = (i0 + k * si, j0 + k * sj), (i0 + (k + 1) * si, j0 + (k + 1) * sj)
        e = sheet.edge_at(a, b)
        if e < 0:
            sq = (min(a[0], b[0]), min(a[1], b[1]))
            raise DesignError(
                f"segment ({a[0]},{a[1]})-({b[0]},{b[1]}) is not a hinge of the box-pleat grid "
                f"(square ({sq[0]},{sq[1]}) carries the other diagonal)",
                loc,
            )
        if not sheet.edges_is_hinge[e]:
            raise DesignError(f"segment ({a[0]},{a[1]})-({b[0]},{b[1]}) lies on the sheet boundary", loc)
        out.append(int(e))
    return out


def design_from_angles(name: str, sheet: Sheet, hinge_angles: dict, description: str = "") -> Design:
    """Build a design from ``{((i0, j0), (i1, j1)): angle}`` unit hinges."""
    return Design.from_creases(
        name, sheet.nx, sheet.ny, [Crease(p, q, a) for (p, q), a in hinge_angles.items()], description
    )


def snap_to_actuator_angle(angles: Sequence[float] | np.ndarray) -> np.ndarray:
    """Nearest actuator angle (0, ±90, ±180); ties go away from zero (135° → 180°)."""
    a = np.asarray(angles, dtype=float)
    return np.sign(a) * np.floor(np.abs(a) / 90.0 + 0.5) * 90.0
