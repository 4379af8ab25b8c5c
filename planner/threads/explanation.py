"""Why no threading exists: the conflict explanation (paper §5; docs/design.md §3.6).

When the formula of :mod:`planner.threads.formula` is unsatisfiable, :func:`planner.twosat.solve_2sat`
returns an implication cycle ``x → … → ¬x → … → x``; :func:`no_threading_error` names its creases
and holes and tells each step in words, as a :class:`NoThreadingError` (a user error).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..drawings import threading_conflict_svg
from ..errors import PlanningError
from ..sheet import hinge_text
from ..twosat import Implication
from .formula import CLOSE_AT_AN_END, ONE_GROUP_PER_HOLE_PAIR


@dataclass(frozen=True)
class ThreadingConflict:
    """Why no threading exists: the creases (hinge name, group id) and holes (tile corners,
    corner) on an implication cycle, and the cycle's steps in words.

    ``sheet`` and ``folds`` (every ±180° fold the threading had to close, as ``(hinge name,
    angle, group id)``) are the context the conflict is drawn on
    (:func:`planner.drawings.threading_conflict_svg`)."""

    creases: tuple
    holes: tuple
    steps: tuple[str, ...]
    sheet: object = field(default=None, compare=False, repr=False)
    folds: tuple = field(default=(), compare=False, repr=False)

    @property
    def hinges(self) -> tuple:
        """The distinct hinges in conflict, each as ``((i0, j0), (i1, j1))``, in cycle order."""
        out = []
        for (a, b), _ in self.creases:
            h = (tuple(a), tuple(b))
            if h not in out:
                out.append(h)
        return tuple(out)

    def svg(self) -> str:
        """The conflict drawn on the crease pattern (``threading-conflict.svg``)."""
        return threading_conflict_svg(self)


class NoThreadingError(PlanningError):
    """No threading exists; ``.conflict`` is the :class:`ThreadingConflict` evidence."""

    def __init__(self, message: str, where: str | None, conflict: ThreadingConflict):
        super().__init__(message, where)
        self.conflict = conflict


def no_threading_error(sheet, formula, cycle: tuple[Implication, ...], group_ids) -> NoThreadingError:
    """The :class:`NoThreadingError` explaining the implication ``cycle`` of ``formula``."""
    c = sheet.vertices_coords
    ev = sheet.edges_vertices

    def pt(v):
        return f"({c[v][0]},{c[v][1]})"

    def crease(f):
        a, b = ev[formula.folds_edge[f]]
        kind = "valley" if formula.folds_angle[f] > 0 else "mountain"
        return f"{kind} {pt(a)}-{pt(b)} of group {group_ids[formula.folds_group[f]]}"

    def tile_name(t):
        return "tile " + "".join(pt(v) for v in sorted(sheet.faces_vertices[t].tolist()))

    def decode(lit):
        var = lit >> 1
        f, s = var >> 1, var & 1
        return int(f), int(s), not (lit & 1)

    creases, holes_named, steps = [], [], []
    for step in cycle:
        fa, sa, pa = decode(step.source)
        fb, sb, pb = decode(step.target)
        ua, ub = ev[formula.folds_edge[fa], sa], ev[formula.folds_edge[fb], sb]
        kind = formula.clauses_kind[step.clause]
        for f in (fa, fb):
            name = (sheet.edge_name(formula.folds_edge[f]), group_ids[formula.folds_group[f]])
            if name not in creases:
                creases.append(name)
        if kind == CLOSE_AT_AN_END:
            steps.append(f"if the {crease(fa)} is not closed at {pt(ua)} it must be closed at {pt(ub)}")
        elif kind == ONE_GROUP_PER_HOLE_PAIR:
            for t in sheet.edges_faces[formula.folds_edge[fa]].tolist():
                named = ([[int(x) for x in c[v]] for v in sorted(sheet.faces_vertices[t].tolist())], c[ua].tolist())
                if named not in holes_named:
                    holes_named.append(named)
            steps.append(
                f"closing the {crease(fa)} at {pt(ua)} takes both holes at {pt(ua)} beside it, "
                f"so group {group_ids[formula.folds_group[fb]]} cannot close that hinge there"
            )
        else:
            h = int(formula.clauses_hole[step.clause])
            hole = (tile_name(h // 3), pt(ua))
            named = ([[int(x) for x in c[v]] for v in sorted(sheet.faces_vertices[h // 3].tolist())], c[ua].tolist())
            if named not in holes_named:
                holes_named.append(named)
            why = " (one thread cannot pass a hole between two folds of one direction)"
            why = why if formula.folds_group[fa] == formula.folds_group[fb] else ""
            steps.append(
                f"closing the {crease(fa)} at {pt(ua)} uses the hole of {hole[0]} at {hole[1]}, "
                f"so the {crease(fb)} cannot be closed at {pt(ub)}{why}"
            )
    f0, s0, _ = decode(cycle[0].source)
    u0, v0 = ev[formula.folds_edge[f0], s0], ev[formula.folds_edge[f0], 1 - s0]
    where = f"{sheet.edge_label(formula.folds_edge[f0])} of group {group_ids[formula.folds_group[f0]]}"
    crease_text = ", ".join(f"{hinge_text(h)} [group {g}]" for h, g in creases)
    hole_text = ", ".join(
        "tile " + "".join(f"({p[0]},{p[1]})" for p in t) + f" at ({v[0]},{v[1]})" for t, v in holes_named
    )
    half = next(k for k, step in enumerate(cycle) if step.target == cycle[0].source ^ 1) + 1
    message = (
        f"no threading exists: creases in conflict: {crease_text}"
        + (f"; holes in conflict: {hole_text}" if hole_text else "")
        + f". The {crease(f0)} can be closed neither at {pt(u0)} ("
        + ", then ".join(steps[:half])
        + f") nor at {pt(v0)} ("
        + ", then ".join(steps[half:])
        + ")"
    )
    folds = tuple((sheet.edge_name(int(e)), float(a), group_ids[int(g)])
                  for e, a, g in zip(formula.folds_edge.tolist(), formula.folds_angle.tolist(), formula.folds_group.tolist()))
    conflict = ThreadingConflict(tuple(creases), tuple(holes_named), tuple(steps), sheet=sheet, folds=folds)
    return NoThreadingError(message, where, conflict)
