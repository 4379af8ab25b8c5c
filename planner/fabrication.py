"""Fabrication outputs of a wired plan: DXF and SVG drawings in named layers, and a bill of
materials (docs/design.md §3.11).

Both drawings hold the same geometry in millimetres (one lattice unit is ``unit_mm``), y up in the
DXF and flipped in the SVG, in the layers of :data:`LAYERS`:

* ``TILES`` — each tile's outline as a cut line, its hinge sides pulled back by half the hinge
  gap (``hinge_gap``, lattice units) so neighbouring tiles leave a flexure gap; boundary sides stay
  on the sheet's outline;
* ``HINGES`` — the fold lines; ``HOLES`` — the thread holes (thread model, docs/design.md §3.6);
* ``ACTUATORS`` — footprints: a bar across the middle of each actuated hinge (edge model) or along
  its tile edge inside the tile (thread actuators, docs/design.md §3.7);
* ``PADS`` — the actuator pads and connector pins the nets end on; ``WIRES-1`` … ``WIRES-L`` —
  the traces of each layer; ``VIAS``; ``LABELS`` — group of each pin, title.

``bom.csv`` has the header ``section,item,group,kind,quantity,length_units,length_mm,detail``:
actuators per group and kind, every thread with its length (hole to hole through the holes it
passes), every pin with its group, every net's trace length, and totals that equal the plan's
metrics (``actuators``, ``threads``, ``pins``, ``wire_length``).
"""

from __future__ import annotations

import csv
import io
import threading
from contextlib import contextmanager
from html import escape

import numpy as np

from .colours import group_colours
from .errors import PlanningError
from .wiring import HOLE_RADIUS, hole_centres

__all__ = ["LAYERS", "bom_csv", "fabrication_dxf", "fabrication_files", "fabrication_svg", "geometry"]

#: Default hinge gap (lattice units) and lattice unit (mm).
HINGE_GAP = 0.04
UNIT_MM = 10.0
TRACE_WIDTH = 0.02  # lattice units
PAD_RADIUS = 0.025
VIA_RADIUS = 0.02


def layer_names(layers: int) -> list[str]:
    """Every drawing layer for a wiring of ``layers`` layers, in drawing order."""
    return ["TILES", "HINGES", "HOLES", "ACTUATORS", "PADS"] + [f"WIRES-{k}" for k in range(1, layers + 1)] + [
        "VIAS", "LABELS"]


LAYERS = layer_names(2)
_ACI = {"TILES": 7, "HINGES": 8, "HOLES": 6, "ACTUATORS": 30, "PADS": 2, "VIAS": 4, "LABELS": 7}
_WIRE_ACI = (1, 5, 3, 6, 4, 2, 30, 9)


def _inset_triangle(P: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Triangle ``P`` (3, 2, ccw) with side k (P[k]→P[k+1]) moved inward by ``offsets[k]``."""
    Q = np.roll(P, -1, axis=0)
    d = Q - P
    n = np.stack([-d[:, 1], d[:, 0]], 1) / np.linalg.norm(d, axis=1)[:, None]
    base = P + offsets[:, None] * n
    out = []
    for k in range(3):  # corner k is where side k-1 meets side k
        a, da = base[k - 1], d[k - 1]
        b, db = base[k], d[k]
        M = np.array([da, -db]).T
        t = np.linalg.solve(M, b - a)
        out.append(a + t[0] * da)
    return np.array(out)


def geometry(p, hinge_gap: float = HINGE_GAP) -> dict:
    """Every drawn element in lattice units, by layer: lists of ``("polyline", points, closed)``,
    ``("line", a, b)``, ``("circle", centre, r)``, ``("text", at, string, height)``."""
    w = p.wiring
    if w is None:
        raise PlanningError("the plan has no wiring", "fabrication")
    if not 0 <= hinge_gap < 2 * w.clearance:
        raise PlanningError(f"hinge gap {hinge_gap:g} must be below twice the clearance ({2 * w.clearance:g}), "
                            "or traces would cross the gap at an angle", "hinge_gap")
    s = p.sheet
    X = s.vertices_coords.astype(float)
    fv, fe = s.faces_vertices, s.faces_edges
    out: dict[str, list] = {name: [] for name in layer_names(w.layers)}
    hinge = s.edges_is_hinge
    for f in range(s.num_faces):
        off = np.where(hinge[fe[f]], hinge_gap / 2, 0.0)
        out["TILES"].append(("polyline", _inset_triangle(X[fv[f]], off), True))
    for e in s.hinges:
        a, b = X[s.edges_vertices[e]]
        out["HINGES"].append(("line", a, b))
    if p.threading is not None:
        for c in hole_centres(s).reshape(-1, 2):
            out["HOLES"].append(("circle", c, HOLE_RADIUS))
        th = p.threading
        cen = X[fv].mean(axis=1)
        ev = s.edges_vertices
        for a in th.actuators:
            u = int(th.threads_vertex[a.thread])
            v = int(ev[a.edge, 1] if ev[a.edge, 0] == u else ev[a.edge, 0])
            pu, pv = X[u], X[v]
            c = cen[a.tile]
            inset = 0.12
            p2, q2 = pu + inset * (c - pu), pv + inset * (c - pv)
            out["ACTUATORS"].append(("polyline", _bar(p2 + 0.12 * (q2 - p2), p2 + 0.5 * (q2 - p2), 0.05), True))
    else:
        for e in p.group_plan.edge_actuators:
            a, b = X[s.edges_vertices[int(e)]]
            out["ACTUATORS"].append(("polyline", _bar(a + 0.18 * (b - a), b - 0.18 * (b - a), 0.16), True))
    for n in w.nets:
        for pad in n["pads"]:
            out["PADS"].append(("circle", np.array(pad["at"]), PAD_RADIUS))
        for at in n["pins"]:
            out["PADS"].append(("polyline", _square(np.array(at), 0.06), True))
            label = "return" if n["group"] is None else f"g{n['group']}"
            out["LABELS"].append(("text", np.array(at) + [0.04, 0.04], label, 0.08))
        for seg in n["segments"]:
            out[f"WIRES-{seg['layer']}"].append(("line", np.array(seg["from"]), np.array(seg["to"])))
        for v in n["vias"]:
            out["VIAS"].append(("circle", np.array(v), VIA_RADIUS))
    title = f"selffold sheet {s.nx}x{s.ny}, {p.model} model, {w.layers} layers, {len(w.nets)} nets"
    out["LABELS"].append(("text", np.array([0.0, s.ny + 0.15]), title, 0.15))
    return out


def _bar(a, b, width):
    d = (b - a) / np.linalg.norm(b - a)
    n = np.array([-d[1], d[0]]) * width / 2
    return np.array([a + n, b + n, b - n, a - n])


def _square(c, h):
    return c + np.array([[-h, -h], [h, -h], [h, h], [-h, h]]) / 2


def fabrication_dxf(p, unit_mm: float = UNIT_MM, hinge_gap: float = HINGE_GAP) -> str:
    """The drawing as DXF text (R2010, millimetres), one DXF layer per drawing layer."""
    import ezdxf

    geo = geometry(p, hinge_gap)
    with _fixed_dxf_metadata():  # the same plan gives the same bytes (no clock, no random GUIDs)
        return _fabrication_dxf(ezdxf, geo, unit_mm)


_DXF_LOCK = threading.Lock()


@contextmanager
def _fixed_dxf_metadata():
    """ezdxf stamps every document with the time and random GUIDs unless its option
    ``write_fixed_meta_data_for_testing`` is set; set it while one drawing is written."""
    import ezdxf

    with _DXF_LOCK:
        before = ezdxf.options.write_fixed_meta_data_for_testing
        ezdxf.options.write_fixed_meta_data_for_testing = True
        try:
            yield
        finally:
            ezdxf.options.write_fixed_meta_data_for_testing = before


def _fabrication_dxf(ezdxf, geo: dict, unit_mm: float) -> str:
    doc = ezdxf.new("R2010", setup=False)
    doc.units = ezdxf.units.MM
    msp = doc.modelspace()
    for k, name in enumerate(geo):
        colour = _ACI.get(name, _WIRE_ACI[(int(name.split("-")[1]) - 1) % len(_WIRE_ACI)] if name.startswith("WIRES") else 7)
        doc.layers.add(name, color=colour)
    u = float(unit_mm)
    for name, items in geo.items():
        attribs = {"layer": name}
        for it in items:
            if it[0] == "line":
                msp.add_line(tuple(it[1] * u), tuple(it[2] * u), dxfattribs=attribs)
            elif it[0] == "polyline":
                msp.add_lwpolyline([tuple(q) for q in it[1] * u], close=it[2], dxfattribs=attribs)
            elif it[0] == "circle":
                msp.add_circle(tuple(it[1] * u), it[2] * u, dxfattribs=attribs)
            else:
                msp.add_text(it[2], height=it[3] * u, dxfattribs=attribs).set_placement(tuple(it[1] * u))
    buf = io.StringIO()
    doc.write(buf)
    return buf.getvalue()


def fabrication_svg(p, unit_mm: float = UNIT_MM, hinge_gap: float = HINGE_GAP) -> str:
    """The drawing as SVG in millimetres, one ``<g>`` layer per drawing layer (Inkscape layers)."""
    geo = geometry(p, hinge_gap)
    s = p.sheet
    u = float(unit_mm)
    m = 0.5  # margin, lattice units
    W, H = (s.nx + 2 * m) * u, (s.ny + 2 * m + 0.3) * u

    def xy(q):
        return (q[0] + m) * u, (s.ny + m + 0.3 - q[1]) * u

    wires = group_colours(len(p.wiring.nets))
    net_of_seg = {}
    for k, n in enumerate(p.wiring.nets):
        for seg in n["segments"]:
            net_of_seg[(tuple(seg["from"]), tuple(seg["to"]), seg["layer"])] = k
    style = {"TILES": ("#000000", 0.1), "HINGES": ("#999999", 0.1), "HOLES": ("#000000", 0.1),
             "ACTUATORS": ("#e67800", 0.15), "PADS": ("#b8860b", 0.15), "VIAS": ("#444444", 0.15),
             "LABELS": ("#000000", 0.1)}
    dashes = ["", ' stroke-dasharray="1.2,0.6"', ' stroke-dasharray="0.4,0.4"', ' stroke-dasharray="1.6,0.4,0.4,0.4"']
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape" '
        f'width="{W:.3f}mm" height="{H:.3f}mm" viewBox="0 0 {W:.3f} {H:.3f}">',
        f"<title>fabrication drawing, {s.nx}x{s.ny} sheet</title>",
    ]
    for name, items in geo.items():
        colour, width = style.get(name, ("#000000", TRACE_WIDTH * u))
        parts.append(f'<g id="{name}" class="layer" inkscape:groupmode="layer" inkscape:label="{name}" fill="none">')
        for it in items:
            if it[0] == "line":
                (x0, y0), (x1, y1) = xy(it[1]), xy(it[2])
                c, extra = colour, ""
                if name.startswith("WIRES"):
                    layer = int(name.split("-")[1])
                    k = net_of_seg.get((tuple(it[1].tolist()), tuple(it[2].tolist()), layer), 0)
                    c, extra = wires[k], dashes[(layer - 1) % len(dashes)]
                parts.append(f'<line x1="{x0:.3f}" y1="{y0:.3f}" x2="{x1:.3f}" y2="{y1:.3f}" stroke="{c}" '
                             f'stroke-width="{width:.3f}" stroke-linecap="round"{extra}/>')
            elif it[0] == "polyline":
                pts = " ".join(f"{a:.3f},{b:.3f}" for a, b in (xy(q) for q in it[1]))
                tag = "polygon" if it[2] else "polyline"
                parts.append(f'<{tag} points="{pts}" stroke="{colour}" stroke-width="{width:.3f}"/>')
            elif it[0] == "circle":
                cx, cy = xy(it[1])
                parts.append(f'<circle cx="{cx:.3f}" cy="{cy:.3f}" r="{it[2] * u:.3f}" stroke="{colour}" '
                             f'stroke-width="{width:.3f}"/>')
            else:
                x, y = xy(it[1])
                parts.append(f'<text x="{x:.3f}" y="{y:.3f}" font-family="sans-serif" font-size="{it[3] * u:.3f}" '
                             f'fill="{colour}">{escape(it[2])}</text>')
        parts.append("</g>")
    parts.append("</svg>")
    return "\n".join(parts) + "\n"


def _thread_length(th, t) -> float:
    hc = hole_centres(th.sheet).reshape(-1, 2)
    pts = hc[list(t.holes)]
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


def bom_csv(p, unit_mm: float = UNIT_MM) -> str:
    """The bill of materials (module docstring)."""
    w = p.wiring
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    out.writerow(["section", "item", "group", "kind", "quantity", "length_units", "length_mm", "detail"])

    def num(x):
        return f"{x:.3f}"

    per: dict[tuple, int] = {}
    th = p.threading
    if th is not None:
        for a in th.actuators:
            key = (th.group_ids[int(th.threads_group[a.thread])], "thread")
            per[key] = per.get(key, 0) + 1
        n_act = th.num_threads
    else:
        bi = set(int(e) for e in p.group_plan.bidirectional_edges)
        by_edge: dict[int, set] = {}
        for g in p.groups:
            for e, _ in g.folds:
                by_edge.setdefault(int(e), set()).add(g.id)
        for e in p.group_plan.edge_actuators:
            kind = "edge bidirectional" if int(e) in bi else "edge"
            for gid in sorted(by_edge.get(int(e), ())):
                per[(gid, kind)] = per.get((gid, kind), 0) + 1
        n_act = len(p.group_plan.edge_actuators)
    for (gid, kind), count in sorted(per.items(), key=lambda kv: (kv[0][0], kv[0][1])):
        out.writerow(["actuators", f"{kind} actuators", gid, kind, count, "", "", "driven by this group"])
    threads_total = 0.0
    if th is not None:
        for t in th.threads:
            L = _thread_length(th, t)
            threads_total += L
            out.writerow(["threads", f"thread {t.id}", th.group_ids[t.group], "closed" if t.closed else "open", 1,
                          num(L), num(L * unit_mm), f"{len(t.holes)} holes around vertex {th.sheet.vertices_coords[t.vertex].tolist()}"])
    for k, pin in enumerate(w.pins):
        out.writerow(["pins", f"pin {k + 1}", "return" if pin["group"] is None else pin["group"], "connector", 1, "", "",
                      f"net {pin['net']} at {pin['at'][0]:g} {pin['at'][1]:g} ({w.connector} side)"])
    n_vias = 0
    for n in w.nets:
        n_vias += len(n["vias"])
        out.writerow(["traces", f"net {n['id']}", "return" if n["group"] is None else n["group"], "trace", len(n["segments"]),
                      num(n["length"]), num(n["length"] * unit_mm), f"{len(n['vias'])} vias, {len(n['pads'])} pads"])
    out.writerow(["total", "actuators", "", p.model, n_act, "", "", ""])
    out.writerow(["total", "threads", "", "thread", th.num_threads if th is not None else 0, num(threads_total),
                  num(threads_total * unit_mm), ""])
    out.writerow(["total", "pins", "", "connector", len(w.pins), "", "", f"{w.connector} side"])
    out.writerow(["total", "vias", "", "via", n_vias, "", "", ""])
    out.writerow(["total", "trace length", "", "trace", "", num(w.total_length), num(w.total_length * unit_mm),
                  f"{w.layers} layers" + ("" if w.routed else ", NOT ROUTED")])
    return buf.getvalue()


def fabrication_builders(p) -> dict:
    """``fabrication.dxf``, ``fabrication.svg`` and ``bom.csv`` of a wired plan, each as a
    function that writes it (bytes)."""
    return {
        "fabrication.dxf": lambda: fabrication_dxf(p).encode(),
        "fabrication.svg": lambda: fabrication_svg(p).encode(),
        "bom.csv": lambda: bom_csv(p).encode(),
    }


def fabrication_files(p) -> dict[str, bytes]:
    """``fabrication.dxf``, ``fabrication.svg`` and ``bom.csv`` of a wired plan."""
    return {name: write() for name, write in fabrication_builders(p).items()}
