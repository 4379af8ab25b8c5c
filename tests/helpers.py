"""Small design builders shared by the tests (independent of the authoring helper)."""

import numpy as np
from hypothesis import strategies as st

from planner.design import Crease, Design
from planner.sheet import sheet_for


def tray4(branch: str = "inside", wall: float = 90.0, corner: tuple[float, float, float] | None = None) -> Design:
    """docs/design.md §2's 4 × 4 tray: base [1,3]², four walls, corner gadgets 4-fold symmetric.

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


@st.composite
def random_designs(draw, max_side: int = 6, description=st.just("")):
    """Hypothesis: a sheet up to ``max_side`` with random hinges at random angles in [-180, 180].

    Not necessarily a valid folded state: for format round trips, which must be exact anyway.
    """
    nx, ny = draw(st.integers(1, max_side)), draw(st.integers(1, max_side))
    s = sheet_for(nx, ny)
    a = np.zeros(s.num_edges)
    if len(s.hinges):
        chosen = draw(st.lists(st.sampled_from(list(s.hinges)), max_size=len(s.hinges), unique=True))
        a[chosen] = draw(st.lists(st.floats(-180, 180, allow_nan=False), min_size=len(chosen), max_size=len(chosen)))
    a[a == 0] = 0.0  # -0.0 is not a crease
    return Design("random", s, a, draw(description))


def spy_time_limits(monkeypatch, module) -> list:
    """Replace ``module.continuous_plan`` by a pass-through that records each call's
    ``time_limit`` (the sampling fallback's budget); returns the list it appends to."""
    seen = []
    real = module.continuous_plan

    def spy(design, **kw):
        seen.append(kw.get("time_limit"))
        return real(design, **kw)

    monkeypatch.setattr(module, "continuous_plan", spy)
    return seen
