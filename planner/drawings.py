"""SVG drawings of a plan (docs/design.md §4): crease patterns, groups, actuators.

* :func:`crease_pattern_svg` — one design on its sheet: mountain red, valley blue (the paper's
  colours), ±180° solid and ±90° dashed, the unused grid faint.
* :func:`groups_svg` — the sheet's angled edges coloured by group with a legend (group id, its
  folds and signature); a hinge in several groups (different angles) is drawn once per group,
  side by side; bidirectional hinges are marked with a ring.
* :func:`actuators_svg` — one bar per edge actuator, coloured by the direction it drives
  (valley only, mountain only, both), bidirectional ones ringed.

The sheet's y axis points up (lattice j), SVG's down, so y is flipped. Every element carries a
``class`` naming what it is (``crease mountain``, ``group g3``, ``actuator bidirectional``…) so
the drawings can be styled and tested.
"""

from __future__ import annotations

import colorsys
from html import escape
from typing import Sequence

import numpy as np

from .design import Design
from .sheet import Sheet

MOUNTAIN, VALLEY, BOTH = "#d62728", "#1f5fd6", "#8e24aa"
GRID, BOUNDARY = "#d0d0d0", "#000000"

#: Qualitative palette (Tableau 10, then Kelly's) for groups; beyond it, golden-ratio hues.
_PALETTE = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf", "#f3c300", "#875692", "#f38400", "#a1caf1", "#be0032", "#c2b280",
    "#848482", "#008856", "#e68fac", "#0067a5",
)


def group_colours(n: int) -> list[str]:
    """``n`` distinct colours: the palette, then hues spaced by the golden ratio."""
    out = list(_PALETTE[:n])
    k = 0
    while len(out) < n:
        h = (0.137 + 0.618033988749895 * k) % 1.0
        r, g, b = colorsys.hls_to_rgb(h, 0.45 + 0.15 * (k % 2), 0.75)
        c = f"#{int(r * 255):02x}{int(g * 255):02x}{int(b * 255):02x}"
        if c not in out:
            out.append(c)
        k += 1
    return out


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

    def grid(self):
        s = self.sheet
        c = s.vertices_coords
        for e in s.hinges:
            u, v = s.edges_vertices[e]
            self.line(c[u], c[v], "grid", GRID, 0.6)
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
            f'fill="none" stroke="{BOTH}" stroke-width="1.6"/>'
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
    for e in design.creases:
        a = float(design.fold_angles[e])
        p, q = c[s.edges_vertices[e]]
        kind = "mountain" if a < 0 else "valley"
        cv.line(p, q, f"crease {kind}", MOUNTAIN if a < 0 else VALLEY, 2.4,
                None if abs(a) > 135 else "5 3", title=f"{s.edge_label(e)} {a:g}°")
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
    for e, items in per_edge.items():
        p, q = c[s.edges_vertices[e]]
        d = (q - p).astype(float)
        normal = np.array([d[1], d[0]]) / np.hypot(*d)  # perpendicular in SVG coordinates (y flipped)
        for off, (k, a) in zip(_offsets(len(items), 3.2), items):
            cv.line(p, q, f"group g{gs[k].id}", colours[k], 2.6, None if abs(a) > 135 else "5 3",
                    offset=tuple(off * normal), title=f"group {gs[k].id}: {s.edge_label(e)} {a:g}°")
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
    cv.parts.append(f'<circle class="legend bidirectional" cx="{x + 7:.2f}" cy="{y - 5:.2f}" r="6" fill="none" stroke="{BOTH}" stroke-width="1.6"/>')
    cv.text(x + 20, y, f"bidirectional hinge ({len(group_plan.bidirectional_edges)})", cls="legend-label", size=11)
    return cv.svg("groups")


def actuators_svg(group_plan, unit: float | None = None) -> str:
    """One bar per edge actuator: blue drives valley only, red mountain only, purple both."""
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
    counts = {"valley": 0, "mountain": 0, "bidirectional": 0, "unfold": 0}
    for e in group_plan.edge_actuators:
        e = int(e)
        p, q = c[s.edges_vertices[e]]
        d = (q - p) / np.hypot(*(q - p))
        p2, q2 = p + 0.18 * d, q - 0.18 * d  # a bar inside the hinge, clear of the vertices
        sg = signs.get(e, set())
        kind = "bidirectional" if e in bi else ("valley" if sg == {True} else "mountain" if sg == {False} else "unfold")
        counts[kind] += 1
        colour = {"valley": VALLEY, "mountain": MOUNTAIN, "bidirectional": BOTH, "unfold": "#555555"}[kind]
        cv.line(p2, q2, f"actuator {kind}", colour, 0.16 * u, title=f"actuator {s.edge_label(e)} ({kind})")
        if kind == "bidirectional":
            cv.ring(p, q, "bidirectional", 0.22 * u)
    x = s.nx * u + 2 * 20.0 + 8
    cv.text(x, 24, f"{len(group_plan.edge_actuators)} edge actuators", weight="bold")
    for k, (kind, colour) in enumerate((("valley", VALLEY), ("mountain", MOUNTAIN), ("bidirectional", BOTH))):
        y = 24 + 18 * (k + 1)
        cv.parts.append(f'<rect class="legend {kind}" x="{x:.2f}" y="{y - 10:.2f}" width="14" height="10" fill="{colour}"/>')
        cv.text(x + 20, y, f"{kind} ({counts[kind]})", cls="legend-label", size=11)
    return cv.svg("edge actuators")


def plan_drawings(plan) -> dict[str, str]:
    """Every drawing of a :class:`planner.pipeline.Plan` by file name."""
    from .pipeline import file_stem

    out = {}
    for d in plan.designs:
        out[f"crease-{file_stem(d.name)}.svg"] = crease_pattern_svg(d)
    names = [d.name for d in plan.designs]
    out["groups.svg"] = groups_svg(plan.group_plan, names=names)
    out["actuators.svg"] = actuators_svg(plan.group_plan)
    if plan.threading is not None:
        out["threads.svg"] = plan.threading.svg()
    return out
