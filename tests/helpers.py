"""Small design builders shared by the tests (independent of the authoring helper)."""

import numpy as np

from planner.design import Crease, Design


def tray4(branch: str = "inside", wall: float = 90.0, corner: tuple[float, float, float] | None = None) -> Design:
    """DESIGN §2's 4 × 4 tray: base [1,3]², four walls, corner gadgets 4-fold symmetric.

    ``corner`` = (wall-side hinge, diagonal, other hinge); default the final state of ``branch``.
    """
    if corner is None:
        sign = 1.0 if branch == "inside" else -1.0
        corner = (90.0, -180.0 * sign, 180.0 * sign)
    side, diag, other = corner
    base = [((1, 1), (3, 1)), ((3, 1), (3, 3)), ((1, 3), (3, 3)), ((1, 1), (1, 3))]
    d = Design.from_creases("tray", 4, 4, [Crease(p, q, wall) for p, q in base])
    c = Design.from_creases(
        "corner", 4, 4, [Crease((0, 1), (1, 1), side), Crease((0, 0), (1, 1), diag), Crease((1, 0), (1, 1), other)]
    )
    a = d.fold_angles + c.fold_angles
    for r in ("r90", "r180", "r270"):
        a = a + c.oriented(r).fold_angles
    return d.with_angles(a)


def single_vertex(angles_by_neighbour: dict) -> Design:
    """A 2 × 2 sheet folded only at its centre vertex (1, 1): {neighbour (i, j): angle}."""
    return Design.from_creases("vertex", 2, 2, [Crease((1, 1), q, a) for q, a in angles_by_neighbour.items()])


def line_fold(nx: int, ny: int, p, q, angle: float) -> Design:
    return Design.from_creases("line", nx, ny, [Crease(p, q, angle)])


def random_valid_angles(rng, sheet) -> np.ndarray:
    return rng.uniform(-180, 180, sheet.num_edges)
