"""SVG drawings of a plan (docs/design.md §4): crease patterns, groups, actuators.

* :func:`crease_pattern_svg` — one design on its sheet: mountain red, valley blue (the paper's
  colours), ±180° solid and ±90° dashed, the unused grid faint.
* :func:`groups_svg` — the sheet's angled edges coloured by group with a legend (group id, its
  folds and signature); a hinge in several groups (different angles) is drawn once per group,
  side by side; bidirectional hinges are marked with a ring.
* :func:`actuators_svg` — one bar per edge actuator, coloured by the direction it drives
  (valley only, mountain only, both), bidirectional ones ringed.
* :func:`threads_svg` — a threading of the thread model: holes, thread routes, thread actuators.
* :func:`threading_conflict_svg` — why no threading exists: the conflicting hinges and holes
  highlighted on the crease pattern, the implication cycle in words below.

Colours come from :mod:`planner.colours`.

The sheet's y axis points up (lattice j), SVG's down, so y is flipped. Every element carries a
``class`` naming what it is (``crease mountain``, ``group g3``, ``actuator bidirectional``…) so
the drawings can be styled and tested.

Size: the unused grid is one ``<path class="grid">`` whose subpaths are the grid's maximal
straight lines (rows, columns and diagonals), not one element per hinge, so a drawing grows with
the sheet's side, not its area. On sheets of more than 16 × 16 squares (:data:`PER_HINGE_SQUARES`)
the creases (and the folds of each group) are drawn as maximal straight runs of equal angle, one
``<line>`` with its ``<title>`` per run; smaller sheets keep one line per hinge. Actuator bars stay
one per actuator (physical parts), grouped by kind under a ``<g>`` that carries their stroke.
"""

from __future__ import annotations

import textwrap
from html import escape
from typing import Callable, Sequence

import numpy as np

from .colours import BIDIRECTIONAL, BOUNDARY, GRID, MOUNTAIN, VALLEY, group_colours
from .design import Design
from .segments import lattice_runs
from .sheet import Sheet, hinge_text

__all__ = [
    "actuators_svg",
    "crease_pattern_svg",
    "group_colours",
    "groups_svg",
    "plan_drawings",
    "threading_conflict_svg",
    "threads_svg",
]


#: Sheets of more than this many squares draw creases and group folds as maximal straight runs
#: (one line per run) instead of one line per hinge.
PER_HINGE_SQUARES = 16 * 16


def _per_hinge(sheet: Sheet) -> bool:
    return sheet.nx * sheet.ny <= PER_HINGE_SQUARES


def _num(v: float) -> str:
    """A coordinate with at most 2 decimals, trailing zeros dropped."""
    s = f"{v:.2f}".rstrip("0").rstrip(".")
    return "0" if s == "-0" else s


def _path_d(x0, y0, x1, y1) -> str:
    """Path data of straight segments (x0, y0)–(x1, y1), one ``M…L…`` subpath each."""
    return "".join(f"M{_num(a)} {_num(b)}L{_num(c)} {_num(d)}" for a, b, c, d in
                   zip(np.asarray(x0).tolist(), np.asarray(y0).tolist(), np.asarray(x1).tolist(), np.asarray(y1).tolist()))


def _grid_runs(sheet: Sheet):
    """The sheet's hinges merged into maximal straight lines: (P, Q) lattice endpoints."""
    c = sheet.vertices_coords
    ev = sheet.edges_vertices[sheet.hinges]
    P, Q, _ = lattice_runs(c[ev[:, 0]], c[ev[:, 1]])
    return P, Q


def _run_text(p, q) -> str:
    return hinge_text(((int(round(p[0])), int(round(p[1]))), (int(round(q[0])), int(round(q[1])))))


class _Canvas:
    def __init__(self, sheet: Sheet, unit: float, margin: float, legend_width: float = 0.0, legend_rows: int = 0):
        self.sheet, self.unit, self.margin = sheet, unit, margin
        self.w = sheet.nx * unit + 2 * margin + legend_width
        self.h = max(sheet.ny * unit + 2 * margin, margin + 24 + 18 * legend_rows)
        self.parts: list[str] = []

    def xy(self, p) -> tuple[float, float]:
        i, j = p
        return self.margin + i * self.unit, self.margin + (self.sheet.ny - j) * self.unit

    def line(self, p, q, cls: str, stroke: str, width: float, dash: str | None = None, offset=(0.0, 0.0), title=None):
        (x0, y0), (x1, y1) = self.xy(p), self.xy(q)
        dx, dy = offset
        d = f' stroke-dasharray="{dash}"' if dash else ""
        t = f"<title>{escape(title)}</title>" if title else ""
        self.parts.append(
            f'<line class="{cls}" x1="{x0 + dx:.2f}" y1="{y0 + dy:.2f}" x2="{x1 + dx:.2f}" y2="{y1 + dy:.2f}" '
            f'stroke="{stroke}" stroke-width="{width:.2f}" stroke-linecap="round"{d}>{t}</line>'
        )

    def xy_arrays(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        P = np.asarray(P, float).reshape(-1, 2)
        return self.margin + P[:, 0] * self.unit, self.margin + (self.sheet.ny - P[:, 1]) * self.unit

    def grid(self):
        """The unused grid as one path of maximal straight lines (the same picture as a line
        per hinge, round caps and all), then the boundary."""
        s = self.sheet
        P, Q = _grid_runs(s)
        (x0, y0), (x1, y1) = self.xy_arrays(P), self.xy_arrays(Q)
        self.parts.append(
            f'<path class="grid" d="{_path_d(x0, y0, x1, y1)}" fill="none" stroke="{GRID}" stroke-width="0.60" '
            f'stroke-linecap="round"/>'
        )
        x0, y0 = self.xy((0, s.ny))
        self.parts.append(
            f'<rect class="boundary" x="{x0:.2f}" y="{y0:.2f}" width="{s.nx * self.unit:.2f}" '
            f'height="{s.ny * self.unit:.2f}" fill="none" stroke="{BOUNDARY}" stroke-width="1.5"/>'
        )

    def text(self, x, y, s, cls="label", size=12, weight="normal"):
        self.parts.append(
            f'<text class="{cls}" x="{x:.2f}" y="{y:.2f}" font-family="sans-serif" font-size="{size}" '
            f'font-weight="{weight}">{escape(s)}</text>'
        )

    def ring(self, p, q, cls: str, r: float):
        (x0, y0), (x1, y1) = self.xy(p), self.xy(q)
        self.parts.append(
            f'<circle class="{cls}" cx="{(x0 + x1) / 2:.2f}" cy="{(y0 + y1) / 2:.2f}" r="{r:.2f}" '
            f'fill="none" stroke="{BIDIRECTIONAL}" stroke-width="1.6"/>'
        )

    def svg(self, title: str) -> str:
        head = (
            f'<svg xmlns="http://www.w3.org/2000/svg" width="{self.w:.0f}" height="{self.h:.0f}" '
            f'viewBox="0 0 {self.w:.2f} {self.h:.2f}">'
            f"<title>{escape(title)}</title>"
            f'<rect class="background" width="100%" height="100%" fill="#ffffff"/>'
        )
        return head + "".join(self.parts) + "</svg>\n"


def _unit(sheet: Sheet, unit: float | None) -> float:
    return unit if unit is not None else max(8.0, min(48.0, 480.0 / max(sheet.nx, sheet.ny)))


def crease_pattern_svg(design: Design, unit: float | None = None, title: str | None = None) -> str:
    """The crease pattern of one design: mountain red, valley blue, ±90° dashed."""
    s = design.sheet
    u = _unit(s, unit)
    cv = _Canvas(s, u, 20.0)
    cv.grid()
    c = s.vertices_coords
    creases = np.asarray(design.creases)
    angles = np.asarray(design.fold_angles, float)[creases]
    if _per_hinge(s):
        runs = [(c[s.edges_vertices[e, 0]], c[s.edges_vertices[e, 1]], float(a), s.edge_label(int(e)))
                for e, a in zip(creases.tolist(), angles.tolist())]
    else:  # maximal straight runs of equal angle, one line each
        ev = s.edges_vertices[creases]
        P, Q, src = lattice_runs(c[ev[:, 0]], c[ev[:, 1]], angles)
        runs = [(p, q, float(angles[k]), f"crease {_run_text(p, q)}") for p, q, k in zip(P, Q, src.tolist())]
    for p, q, a, label in runs:
        kind = "mountain" if a < 0 else "valley"
        cv.line(p, q, f"crease {kind}", MOUNTAIN if a < 0 else VALLEY, 2.4,
                None if abs(a) > 135 else "5 3", title=f"{label} {a:g}°")
    cv.text(20, 14, title or f"{design.name} — mountain red, valley blue, ±90° dashed", size=11)
    return cv.svg(title or design.name)


def _offsets(n: int, spread: float) -> np.ndarray:
    return (np.arange(n) - (n - 1) / 2) * spread


def groups_svg(group_plan, unit: float | None = None, names: Sequence[str] | None = None) -> str:
    """The sheet's groups in distinct colours with a legend; bidirectional hinges ringed."""
    s = group_plan.sheet
    u = _unit(s, unit)
    gs = group_plan.groups
    cv = _Canvas(s, u, 20.0, legend_width=300.0, legend_rows=len(gs) + 3)
    cv.grid()
    colours = group_colours(len(gs))
    c = s.vertices_coords
    per_edge: dict[int, list[tuple[int, float]]] = {}
    for k, g in enumerate(gs):
        for e, a in g.folds:
            per_edge.setdefault(e, []).append((k, a))
    # (edge, group index, angle, offset) of every fold drawn, a hinge in n groups n times side by side
    folds = [(e, k, a, off) for e, items in per_edge.items() for off, (k, a) in zip(_offsets(len(items), 3.2), items)]
    if _per_hinge(s):
        runs = [(c[s.edges_vertices[e, 0]], c[s.edges_vertices[e, 1]], k, a, off, s.edge_label(e))
                for e, k, a, off in folds]
    elif folds:  # maximal straight runs of one group, angle and offset, one line each
        keys: dict[tuple, int] = {}
        label = np.array([keys.setdefault((k, a, off), len(keys)) for _, k, a, off in folds], float)
        ev = s.edges_vertices[np.array([f[0] for f in folds])]
        P, Q, src = lattice_runs(c[ev[:, 0]], c[ev[:, 1]], label)
        runs = [(p, q, folds[i][1], folds[i][2], folds[i][3], f"crease {_run_text(p, q)}")
                for p, q, i in zip(P, Q, src.tolist())]
    else:
        runs = []
    for p, q, k, a, off, name in runs:
        d = (q - p).astype(float)
        normal = np.array([d[1], d[0]]) / np.hypot(*d)  # perpendicular in SVG coordinates (y flipped)
        cv.line(p, q, f"group g{gs[k].id}", colours[k], 2.6, None if abs(a) > 135 else "5 3",
                offset=tuple(off * normal), title=f"group {gs[k].id}: {name} {a:g}°")
    for e in group_plan.bidirectional_edges:
        p, q = c[s.edges_vertices[int(e)]]
        cv.ring(p, q, "bidirectional", 0.22 * u)
    x = s.nx * u + 2 * 20.0 + 8
    cv.text(x, 24, f"{len(gs)} groups (±90° dashed)", weight="bold")
    for k, g in enumerate(gs):
        y = 24 + 18 * (k + 1)
        cv.parts.append(f'<rect class="legend g{g.id}" x="{x:.2f}" y="{y - 10:.2f}" width="14" height="10" fill="{colours[k]}"/>')
        sig = ", ".join(f"{names[d] if names else d}:{p}" for d, p in g.signature)
        cv.text(x + 20, y, f"G{g.id}: {len(g.folds)} folds — {sig}", cls="legend-label", size=11)
    y = 24 + 18 * (len(gs) + 1)
    cv.parts.append(f'<circle class="legend bidirectional" cx="{x + 7:.2f}" cy="{y - 5:.2f}" r="6" fill="none" stroke="{BIDIRECTIONAL}" stroke-width="1.6"/>')
    cv.text(x + 20, y, f"bidirectional hinge ({len(group_plan.bidirectional_edges)})", cls="legend-label", size=11)
    return cv.svg("groups")


def actuators_svg(group_plan, unit: float | None = None) -> str:
    """One bar per edge actuator: blue drives valley only, red mountain only, orange both."""
    s = group_plan.sheet
    u = _unit(s, unit)
    cv = _Canvas(s, u, 20.0, legend_width=240.0, legend_rows=5)
    cv.grid()
    c = s.vertices_coords
    signs: dict[int, set] = {}
    for g in group_plan.groups:
        for e, a in g.folds:
            if a != 0:
                signs.setdefault(e, set()).add(a > 0)
    bi = set(int(e) for e in group_plan.bidirectional_edges)
    kinds = ("valley", "mountain", "bidirectional", "unfold")
    colours = {"valley": VALLEY, "mountain": MOUNTAIN, "bidirectional": BIDIRECTIONAL, "unfold": "#555555"}
    bars: dict[str, list[str]] = {kind: [] for kind in kinds}
    rings = []
    for e in group_plan.edge_actuators:
        e = int(e)
        p, q = c[s.edges_vertices[e]]
        d = (q - p) / np.hypot(*(q - p))
        p2, q2 = p + 0.18 * d, q - 0.18 * d  # a bar inside the hinge, clear of the vertices
        sg = signs.get(e, set())
        kind = "bidirectional" if e in bi else ("valley" if sg == {True} else "mountain" if sg == {False} else "unfold")
        (x0, y0), (x1, y1) = cv.xy(p2), cv.xy(q2)
        bars[kind].append(f'<line class="actuator {kind}" x1="{_num(x0)}" y1="{_num(y0)}" x2="{_num(x1)}" '
                          f'y2="{_num(y1)}"><title>actuator {s.edge_label(e)} ({kind})</title></line>')
        if kind == "bidirectional":
            rings.append((p, q))
    counts = {kind: len(bars[kind]) for kind in kinds}
    for kind in kinds:  # the bars of one kind share their stroke (one per actuator, physical parts)
        if bars[kind]:
            cv.parts.append(f'<g class="actuator-bars" data-kind="{kind}" stroke="{colours[kind]}" '
                            f'stroke-width="{0.16 * u:.2f}" stroke-linecap="round">' + "".join(bars[kind]) + "</g>")
    for p, q in rings:
        cv.ring(p, q, "bidirectional", 0.22 * u)
    x = s.nx * u + 2 * 20.0 + 8
    cv.text(x, 24, f"{len(group_plan.edge_actuators)} edge actuators", weight="bold")
    for k, (kind, colour) in enumerate((("valley", VALLEY), ("mountain", MOUNTAIN), ("bidirectional", BIDIRECTIONAL))):
        y = 24 + 18 * (k + 1)
        cv.parts.append(f'<rect class="legend {kind}" x="{x:.2f}" y="{y - 10:.2f}" width="14" height="10" fill="{colour}"/>')
        cv.text(x + 20, y, f"{kind} ({counts[kind]})", cls="legend-label", size=11)
    return cv.svg("edge actuators")


def drawing_builders(plan, file_stem: Callable[[str], str]) -> dict[str, Callable[[], str]]:
    """Every drawing of a :class:`planner.pipeline.Plan` by file name, as a function that draws
    it; ``file_stem`` makes a design name safe as a file name (the plan's own naming, passed in so
    that this module does not import the pipeline)."""
    out: dict[str, Callable[[], str]] = {}
    for d in plan.designs:
        out[f"crease-{file_stem(d.name)}.svg"] = lambda d=d: crease_pattern_svg(d)
    names = [d.name for d in plan.designs]
    out["groups.svg"] = lambda: groups_svg(plan.group_plan, names=names)
    out["actuators.svg"] = lambda: actuators_svg(plan.group_plan)
    if plan.threading is not None:
        out["threads.svg"] = lambda: threads_svg(plan.threading)
    return out


def plan_drawings(plan, file_stem: Callable[[str], str]) -> dict[str, str]:
    """Every drawing of a plan by file name (:func:`drawing_builders`, drawn)."""
    return {name: draw() for name, draw in drawing_builders(plan, file_stem).items()}


def threads_svg(th, scale: float | None = None) -> str:
    """A threading (:class:`planner.threads.Threading`) drawn on its sheet (paper §5,
    docs/design.md §3.6–3.7): grid, creases, holes, thread routes (on top solid, underneath
    dashed) and thread actuators as bars, each thread in its group's colour (as in
    :func:`groups_svg`)."""
    s = th.sheet
    if scale is None:
        scale = max(10.0, min(140.0, 900.0 / max(s.nx, s.ny)))
    m = scale * 0.6
    width, height = s.nx * scale + 2 * m, s.ny * scale + 2 * m + 3.2 * max(6.0, min(0.22 * scale, (s.nx * scale + 2 * m) / 60.0))
    c = s.vertices_coords.astype(float)

    def xy(p):
        return m + p[..., 0] * scale, m + (s.ny - p[..., 1]) * scale

    fv = s.faces_vertices
    centroid = c[fv].mean(axis=1)
    hole_pos = c[fv] + 0.3 * (centroid[:, None, :] - c[fv])  # (F, 3, 2)
    hole_pos = hole_pos.reshape(-1, 2)
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0f}" height="{height:.0f}" '
        f'viewBox="0 0 {width:.2f} {height:.2f}">',
        f'<rect width="{width:.2f}" height="{height:.2f}" fill="white"/>',
        f"<title>threading: {th.num_threads} threads, {th.num_threads} thread actuators</title>",
    ]
    ev = s.edges_vertices
    x0, y0 = xy(c[ev[:, 0]])
    x1, y1 = xy(c[ev[:, 1]])
    hinge = s.edges_is_hinge
    grid = []  # the hinges, then the boundary, each as one path of maximal straight lines
    for sel, stroke, w in ((hinge, GRID, 0.01 * scale), (~hinge, BOUNDARY, 0.03 * scale)):
        P, Q, _ = lattice_runs(c[ev[sel, 0]], c[ev[sel, 1]])
        (gx0, gy0), (gx1, gy1) = xy(P), xy(Q)
        grid.append(f'<path d="{_path_d(gx0, gy0, gx1, gy1)}" fill="none" stroke="{stroke}" stroke-width="{w:.2f}"/>')
    out.append('<g id="grid">' + "".join(grid) + "</g>")
    creases = []
    for e, a in zip(th.folds_edge.tolist(), th.folds_angle.tolist()):
        colour = VALLEY if a > 0 else MOUNTAIN
        creases.append(
            f'<line x1="{x0[e]:.2f}" y1="{y0[e]:.2f}" x2="{x1[e]:.2f}" y2="{y1[e]:.2f}" stroke="{colour}" '
            f'stroke-opacity="0.5" stroke-width="{0.03 * scale:.2f}"/>'
        )
    for d in th.dropped:  # folds the thread model leaves to edge actuators: dotted
        e, colour = d.edge, VALLEY if d.angle > 0 else MOUNTAIN
        creases.append(
            f'<line x1="{x0[e]:.2f}" y1="{y0[e]:.2f}" x2="{x1[e]:.2f}" y2="{y1[e]:.2f}" stroke="{colour}" '
            f'stroke-opacity="0.35" stroke-width="{0.02 * scale:.2f}" '
            f'stroke-dasharray="{0.05 * scale:.2f},{0.05 * scale:.2f}"><title>{d.angle:g}° not threaded</title></line>'
        )
    out.append('<g id="creases">' + "".join(creases) + "</g>")
    hx, hy = xy(hole_pos)
    used = np.zeros(len(hole_pos), dtype=bool)
    used[th.holes] = True
    r = 0.045 * scale
    circles = [
        f'<circle cx="{hx[h]:.2f}" cy="{hy[h]:.2f}" r="{r:.2f}" fill="{"#333333" if used[h] else "none"}" '
        f'stroke="#888888" stroke-width="{0.01 * scale:.2f}"/>'
        for h in range(len(hole_pos))
    ]
    out.append('<g id="holes">' + "".join(circles) + "</g>")
    palette = group_colours(len(th.group_ids))
    routes = []
    for t in th.threads:
        colour = palette[t.group]
        segs = []
        for k, side in enumerate(t.sides):
            a, b = t.holes[k], t.holes[k + 1]
            dash = "" if side == "top" else f' stroke-dasharray="{0.03 * scale:.2f},{0.025 * scale:.2f}"'
            segs.append(
                f'<line x1="{hx[a]:.2f}" y1="{hy[a]:.2f}" x2="{hx[b]:.2f}" y2="{hy[b]:.2f}" stroke="{colour}" '
                f'stroke-width="{0.03 * scale:.2f}" stroke-linecap="butt"{dash}/>'
            )
        routes.append(f'<g class="thread" data-thread="{t.id}" data-group="{th.group_ids[t.group]}">' + "".join(segs) + "</g>")
    out.append('<g id="threads">' + "".join(routes) + "</g>")
    acts = []
    for a in th.actuators:
        u = int(th.threads_vertex[a.thread])  # the bar starts at the thread's end hole
        v = int(ev[a.edge, 1] if ev[a.edge, 0] == u else ev[a.edge, 0])
        p, q = c[u], c[v]
        cen = centroid[a.tile]
        inset = 0.12
        p2, q2 = p + inset * (cen - p), q + inset * (cen - q)
        start, stop = p2 + 0.12 * (q2 - p2), p2 + 0.5 * (q2 - p2)
        (ax, ay), (bx, by) = xy(start), xy(stop)
        colour = palette[th.threads_group[a.thread]]
        acts.append(
            f'<line x1="{ax:.2f}" y1="{ay:.2f}" x2="{bx:.2f}" y2="{by:.2f}" stroke="{colour}" stroke-opacity="0.85" '
            f'stroke-width="{0.06 * scale:.2f}" stroke-linecap="butt"><title>actuator of thread {a.thread}</title></line>'
        )
    out.append('<g id="actuators">' + "".join(acts) + "</g>")
    fs = max(6.0, min(0.22 * scale, width / 60.0))
    lines = (
        "thread on top (valley): solid · underneath (mountain): dashed · thread actuators: bars",
        "dotted creases: not ±180°, left to edge actuators",
    )
    for k, text in enumerate(lines):
        y = s.ny * scale + m + (k + 1.2) * 1.3 * fs
        out.append(f'<text x="{m:.2f}" y="{y:.2f}" font-family="sans-serif" font-size="{fs:.1f}">{text}</text>')
    out.append("</svg>")
    return "\n".join(out)


#: Highlights of a threading conflict: the hinges (a halo under the fold) and the holes.
CONFLICT_HINGE = "#ffb300"
CONFLICT_HOLE = "#c2008a"


def threading_conflict_svg(conflict, unit: float | None = None) -> str:
    """Why no threading exists (:class:`planner.threads.ThreadingConflict`, docs/design.md §3.6),
    drawn on the crease pattern: every ±180° fold the threading had to close (valley blue,
    mountain red; a hinge in two groups drawn once per group, side by side), every tile's corner
    holes faint, the hinges of the implication cycle under a halo (``class="conflict-hinge"``,
    one per hinge, ``data-hinge="(i0,j0)-(i1,j1)"``, ``data-groups``) and its holes filled
    (``class="conflict-hole"``, ``data-tile``, ``data-corner``); the cycle's steps are listed
    below the sheet."""
    s = conflict.sheet
    u = unit if unit is not None else max(8.0, min(120.0, 480.0 / max(s.nx, s.ny)))
    cv = _Canvas(s, u, 20.0)
    cv.w = max(cv.w, 560.0)  # room for the words below a small sheet
    width_chars = int((cv.w - 40) / 5.0)
    steps = [textwrap.wrap(f"{k + 1}. {t}", width_chars) for k, t in enumerate(conflict.steps)]
    n_lines = 2 + sum(len(w) for w in steps)
    cv.h = s.ny * u + 40 + 16 * n_lines + 8
    cv.grid()

    conflict_groups: dict[tuple, list] = {}
    for (a, b), g in conflict.creases:
        conflict_groups.setdefault((tuple(a), tuple(b)), []).append(g)
    for h in conflict.hinges:
        gs = conflict_groups[h]
        cv.line(h[0], h[1], "conflict-hinge", CONFLICT_HINGE, min(0.34 * u, 14.0),
                title=f"in conflict: hinge {hinge_text(h)}, group{'s' if len(gs) > 1 else ''} {', '.join(map(str, gs))}")
        cv.parts[-1] = cv.parts[-1].replace("<line ", f'<line data-hinge="{hinge_text(h)}" '
                                            f'data-groups="{escape(" ".join(map(str, gs)))}" stroke-opacity="0.7" ', 1)
    per_hinge: dict[tuple, list] = {}
    for (a, b), angle, g in conflict.folds:
        per_hinge.setdefault((tuple(a), tuple(b)), []).append((angle, g))
    for h, items in per_hinge.items():
        p, q = np.asarray(h[0], float), np.asarray(h[1], float)
        d = q - p
        normal = np.array([d[1], d[0]]) / np.hypot(*d)  # perpendicular in SVG coordinates (y flipped)
        for off, (angle, g) in zip(_offsets(len(items), 3.0), items):
            kind = "mountain" if angle < 0 else "valley"
            cv.line(p, q, f"crease {kind}", MOUNTAIN if angle < 0 else VALLEY, 2.2, offset=tuple(off * normal),
                    title=f"{kind} {hinge_text(h)} {angle:g}° of group {g}")
    # every tile's three corner holes (as in threads_svg), the conflicting ones filled
    fv = s.faces_vertices
    c = s.vertices_coords.astype(float)
    holes = c[fv] + 0.3 * (c[fv].mean(axis=1)[:, None, :] - c[fv])
    for t in range(len(fv)):
        for k in range(3):
            x, y = cv.xy(holes[t, k])
            cv.parts.append(f'<circle class="hole" cx="{x:.2f}" cy="{y:.2f}" r="{min(0.05 * u, 4.0):.2f}" fill="none" '
                            f'stroke="#9a9a9a" stroke-width="0.6"/>')
    for corners, vertex in conflict.holes:
        corners = np.asarray(corners, float)
        pos = np.asarray(vertex, float) + 0.3 * (corners.mean(axis=0) - np.asarray(vertex, float))
        x, y = cv.xy(pos)
        tile = "".join(f"({int(a)},{int(b)})" for a, b in corners)
        corner = f"({int(vertex[0])},{int(vertex[1])})"
        cv.parts.append(
            f'<circle class="conflict-hole" data-tile="{tile}" data-corner="{corner}" cx="{x:.2f}" cy="{y:.2f}" '
            f'r="{min(max(3.0, 0.09 * u), 7.0):.2f}" fill="{CONFLICT_HOLE}" stroke="#ffffff" stroke-width="1">'
            f"<title>in conflict: the hole of tile {tile} at {corner}</title></circle>"
        )
    nh, nc = len(conflict.hinges), len(conflict.holes)
    cv.text(20, 14, f"no threading exists: {nh} hinge{'s' if nh != 1 else ''} and {nc} hole{'s' if nc != 1 else ''} "
                    "in conflict (highlighted)", cls="title", size=11, weight="bold")
    y = s.ny * u + 40 + 4
    cv.parts.append(f'<rect class="legend conflict-hinge" x="20" y="{y:.2f}" width="16" height="8" fill="{CONFLICT_HINGE}"/>')
    cv.parts.append(f'<circle class="legend conflict-hole" cx="{48 + 4:.2f}" cy="{y + 4:.2f}" r="4" fill="{CONFLICT_HOLE}"/>')
    cv.text(62, y + 8, "hinges and holes of the conflict · valley blue, mountain red", cls="legend-label", size=11)
    y += 22
    for lines in steps:
        for line in lines:
            cv.text(20, y, line, cls="step", size=10.5)
            y += 16
    return cv.svg("threading conflict: " + ", ".join(hinge_text(h) for h in conflict.hinges))
