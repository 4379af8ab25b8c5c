"""SVG crease patterns with Origami Simulator's conventions (docs/design.md §4).

Colours (Origami Simulator's ``typeForStroke``): red mountain, blue valley, black border, yellow
triangulation / facet lines (flat), magenta "hinge", an undriven crease (flat on a self-folding
sheet: a hinge without an actuator stays at 0), green cut (refused: the sheet is one uncut
rectangle). Origami Simulator matches the pure colours exactly; shades near them are accepted
here too, and any other stroke colour is refused with the element's line. The fold
angle's magnitude is the stroke opacity × 180° (``opacity`` on the element and its ancestors,
times ``stroke-opacity``, from attributes, ``style="…"`` or ``<style>`` class rules).

Geometry: ``<line>``, ``<path>`` (M/L/H/V/Z, absolute and relative, several subpaths),
``<polyline>``, ``<polygon>``, ``<rect>``, with ``transform`` on any element or group
(matrix/translate/scale/rotate/skewX/skewY). A root ``viewBox`` only changes the picture by a
uniform scale and offset, which the grid fit ignores (with ``preserveAspectRatio="none"`` the
non-uniform stretch is applied); nested ``<svg>`` viewports are treated as groups (their x, y
and viewBox are not applied), ``<use>`` and text draw nothing, and curved path commands are refused. Lines that cross or meet mid-segment need no explicit
splitting: each crease is mapped to every unit hinge it covers, so a crossing is simply a lattice
vertex shared by both (docs/design.md §1: on the grid, crossings of grid lines and diagonals of matching
parity are lattice points).

Axis convention: SVG's y axis points down; the design's points up. Lattice point (i, j) is drawn
at ``(i·u, (ny − j)·u)``: the picture looks like the design plotted with y up (not mirrored),
and the reader undoes exactly this, so design → SVG → design is the identity.
"""

from __future__ import annotations

import decimal
import math
import re
from xml.parsers import expat

import numpy as np

from ..design import Design
from ..errors import FormatError
from .design_json import long_runs
from .grid_fit import design_from_fit, fit_box_pleat_grid

#: Grid unit of exported drawings (px).
EXPORT_UNIT = 20.0

_SKIP = {"defs", "clipPath", "mask", "symbol", "pattern", "marker", "metadata", "title", "desc", "style",
         "linearGradient", "radialGradient", "filter", "text", "namedview"}
_NAMED = {
    "red": (255, 0, 0), "blue": (0, 0, 255), "black": (0, 0, 0), "yellow": (255, 255, 0),
    "magenta": (255, 0, 255), "fuchsia": (255, 0, 255), "lime": (0, 255, 0), "green": (0, 128, 0),
    "white": (255, 255, 255), "cyan": (0, 255, 255), "aqua": (0, 255, 255), "gray": (128, 128, 128),
    "grey": (128, 128, 128), "orange": (255, 165, 0), "purple": (128, 0, 128),
}


# --------------------------------------------------------------------------------------------
# XML with line numbers
# --------------------------------------------------------------------------------------------
class _Node:
    __slots__ = ("tag", "attrs", "line", "children", "text")

    def __init__(self, tag, attrs, line):
        self.tag, self.attrs, self.line, self.children, self.text = tag, attrs, line, [], ""


def _parse_xml(text: str, filename: str) -> _Node:
    parser = expat.ParserCreate()
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    root: list[_Node] = []
    stack: list[_Node] = []

    def start(tag, attrs):
        node = _Node(tag.split(":")[-1], {k.split(":")[-1] if k.startswith("svg:") else k: v for k, v in attrs.items()},
                     parser.CurrentLineNumber)
        (stack[-1].children if stack else root).append(node)
        stack.append(node)

    def end(tag):
        stack.pop()

    def chars(data):
        if stack:
            stack[-1].text += data

    def entity(*args):
        raise FormatError("SVG files with entity declarations are not accepted", f"{filename}:{parser.CurrentLineNumber}")

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = chars
    parser.EntityDeclHandler = entity
    try:
        parser.Parse(text, True)
    except expat.ExpatError as e:
        raise FormatError(f"invalid XML: {expat.ErrorString(e.code)}", f"{filename}:{e.lineno}:{e.offset + 1}") from None
    if not root or root[0].tag != "svg":
        raise FormatError("not an SVG document (the root element is not <svg>)", filename)
    return root[0]


# --------------------------------------------------------------------------------------------
# Styles, colours, transforms
# --------------------------------------------------------------------------------------------
def _css_rules(root: _Node) -> dict[str, dict[str, str]]:
    rules: dict[str, dict[str, str]] = {}

    def walk(n):
        if n.tag == "style":
            css = re.sub(r"/\*.*?\*/", "", n.text, flags=re.S)
            for selectors, body in re.findall(r"([^{}]+)\{([^}]*)\}", css):
                decl = _declarations(body)
                for sel in selectors.split(","):
                    sel = sel.strip()
                    if sel.startswith(".") and re.fullmatch(r"\.[\w-]+", sel):
                        rules.setdefault(sel[1:], {}).update(decl)
        for c in n.children:
            walk(c)

    walk(root)
    return rules


def _declarations(body: str) -> dict[str, str]:
    out = {}
    for part in body.split(";"):
        if ":" in part:
            k, v = part.split(":", 1)
            out[k.strip().lower()] = v.strip()
    return out


def _style(node: _Node, rules) -> dict[str, str]:
    """Presentation attributes, then class rules, then ``style="…"`` (CSS precedence)."""
    out = {k: v for k, v in node.attrs.items() if k in ("stroke", "stroke-opacity", "opacity", "display", "visibility")}
    for cls in node.attrs.get("class", "").split():
        out.update({k: v for k, v in rules.get(cls, {}).items()})
    out.update(_declarations(node.attrs.get("style", "")))
    return out


def _color(value: str):
    """(r, g, b) in 0..255, None for ``none``; raises ValueError for what it cannot read."""
    v = value.strip().lower()
    if v in ("none", "transparent", ""):
        return None
    if v in _NAMED:
        return _NAMED[v]
    m = re.fullmatch(r"#([0-9a-f]{3}|[0-9a-f]{6})", v)
    if m:
        h = m.group(1)
        if len(h) == 3:
            h = "".join(c * 2 for c in h)
        return tuple(int(h[k : k + 2], 16) for k in (0, 2, 4))
    m = re.fullmatch(r"rgba?\(([^)]*)\)", v)
    if m:
        parts = [p.strip() for p in m.group(1).replace("/", ",").split(",") if p.strip()]
        if len(parts) >= 3:
            rgb = [float(p[:-1]) * 2.55 if p.endswith("%") else float(p) for p in parts[:3]]
            return tuple(int(round(min(255, max(0, c)))) for c in rgb)
    raise ValueError(value)


def _kind(rgb) -> str | None:
    """Origami Simulator's meaning of a stroke colour."""
    r, g, b = (c / 255 for c in rgb)
    hi, lo = 0.7, 0.3
    if r >= hi and g <= lo and b <= lo:
        return "mountain"
    if b >= hi and r <= lo and g <= lo:
        return "valley"
    if r <= lo and g <= lo and b <= lo:
        return "boundary"
    if r >= hi and g >= hi and b <= lo:
        return "flat"  # yellow: facet / triangulation
    if r >= hi and b >= hi and g <= lo:
        return "undriven"  # magenta
    if g >= 0.4 and r <= lo and b <= lo:
        return "cut"
    return None


_DEC = decimal.Context(prec=60)


def _opacity(value: str | None, where: str) -> decimal.Decimal:
    """An opacity as an exact decimal in [0, 1].

    Opacities are multiplied (element, ancestors, stroke-opacity) and by 180 in decimal
    arithmetic and rounded to a float once, so an exported angle reads back bit for bit.
    """
    if value is None:
        return decimal.Decimal(1)
    v = value.strip()
    try:
        x = decimal.Decimal(v[:-1]) / 100 if v.endswith("%") else decimal.Decimal(v)
    except decimal.InvalidOperation:
        raise FormatError(f"opacity {value!r} is not a number", where) from None
    if not x.is_finite():
        raise FormatError(f"opacity {value!r} is not a number", where)
    return min(decimal.Decimal(1), max(decimal.Decimal(0), x))


_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def _numbers(s: str, where: str) -> list[float]:
    rest = re.sub(_NUM, " ", s)
    if rest.replace(",", " ").strip():
        raise FormatError(f"cannot read numbers in {s.strip()[:40]!r}", where)
    return [float(x) for x in re.findall(_NUM, s)]


def _transform(value: str | None, where: str) -> np.ndarray:
    """3×3 affine matrix of an SVG ``transform`` list."""
    M = np.eye(3)
    if not value:
        return M
    pos = 0
    for m in re.finditer(r"\s*,?\s*(matrix|translate|scale|rotate|skewX|skewY)\s*\(([^)]*)\)", value):
        if m.start() != pos:
            break
        pos = m.end()
        name, args = m.group(1), _numbers(m.group(2), where)
        T = np.eye(3)
        try:
            if name == "matrix":
                a, b, c, d, e, f = args
                T[:2] = [[a, c, e], [b, d, f]]
            elif name == "translate":
                T[0, 2], T[1, 2] = args[0], (args[1] if len(args) > 1 else 0.0)
            elif name == "scale":
                T[0, 0], T[1, 1] = args[0], (args[1] if len(args) > 1 else args[0])
            elif name == "rotate":
                t = math.radians(args[0])
                R = np.array([[math.cos(t), -math.sin(t), 0], [math.sin(t), math.cos(t), 0], [0, 0, 1]])
                if len(args) == 3:
                    C, Ci = np.eye(3), np.eye(3)
                    C[:2, 2], Ci[:2, 2] = args[1:], [-args[1], -args[2]]
                    R = C @ R @ Ci
                T = R
            elif name == "skewX":
                T[0, 1] = math.tan(math.radians(args[0]))
            else:
                T[1, 0] = math.tan(math.radians(args[0]))
        except (ValueError, IndexError):
            raise FormatError(f"transform {name}({m.group(2).strip()}) has the wrong number of arguments", where) from None
        M = M @ T
    if value[pos:].strip():
        raise FormatError(f"cannot read transform {value.strip()[:60]!r}", where)
    return M


# --------------------------------------------------------------------------------------------
# Geometry
# --------------------------------------------------------------------------------------------
def _path_polylines(d: str, where: str) -> list[list[tuple[float, float]]]:
    tokens = re.findall(rf"[A-Za-z]|{_NUM}", d)
    if re.sub(rf"[A-Za-z]|{_NUM}|[\s,]", "", d):
        raise FormatError(f"cannot read path data near {d.strip()[:40]!r}", where)
    out: list[list[tuple[float, float]]] = []
    cur = (0.0, 0.0)
    start = cur
    k, cmd = 0, None
    poly: list | None = None

    def num():
        nonlocal k
        if k >= len(tokens) or re.fullmatch("[A-Za-z]", tokens[k]):
            raise FormatError(f"path command {cmd} is missing a number", where)
        k += 1
        return float(tokens[k - 1])

    while k < len(tokens):
        t = tokens[k]
        if re.fullmatch("[A-Za-z]", t):
            cmd = t
            k += 1
            if cmd in "Zz":
                if poly is not None:
                    poly.append(start)
                    cur = start
                poly = None
                continue
            if cmd not in "MmLlHhVv":
                raise FormatError(
                    f"path command {cmd!r} (a curve or arc) cannot be a crease: creases are straight lines", where
                )
        elif cmd is None:
            raise FormatError("path data must start with a command", where)
        if cmd in "Mm":
            x, y = num(), num()
            # A relative first moveto is absolute (cur is still the origin), as the spec says.
            cur = (x, y) if cmd == "M" else (cur[0] + x, cur[1] + y)
            start = cur
            poly = [cur]
            out.append(poly)
            cmd = "l" if cmd == "m" else "L"  # implicit lineto after moveto
            continue
        if poly is None:  # drawing after Z continues from the subpath start
            poly = [cur]
            out.append(poly)
        if cmd == "L":
            cur = (num(), num())
        elif cmd == "l":
            dx, dy = num(), num()
            cur = (cur[0] + dx, cur[1] + dy)
        elif cmd == "H":
            cur = (num(), cur[1])
        elif cmd == "h":
            cur = (cur[0] + num(), cur[1])
        elif cmd == "V":
            cur = (cur[0], num())
        elif cmd == "v":
            cur = (cur[0], cur[1] + num())
        poly.append(cur)
    return out


def _attr_float(node: _Node, key: str, where: str, default=None) -> float:
    v = node.attrs.get(key)
    if v is None:
        if default is None:
            raise FormatError(f"<{node.tag}> is missing {key}", where)
        return default
    try:
        x = float(v)
    except ValueError:
        v = re.sub(r"(px)?\s*$", "", v.strip())
    try:
        x = float(v)
    except ValueError:
        raise FormatError(f"{key}={node.attrs[key]!r} is not a number (units other than px are not supported)", where) from None
    if not math.isfinite(x):
        raise FormatError(f"{key} is not a finite number", where)
    return x


def _shape_polylines(node: _Node, where: str) -> list[list[tuple[float, float]]]:
    tag = node.tag
    if tag == "line":
        x1, y1, x2, y2 = (_attr_float(node, k, where, 0.0) for k in ("x1", "y1", "x2", "y2"))
        return [[(x1, y1), (x2, y2)]]
    if tag in ("polyline", "polygon"):
        nums = _numbers(node.attrs.get("points", ""), where)
        if len(nums) % 2:
            raise FormatError("points has an odd number of coordinates", where)
        pts = list(zip(nums[::2], nums[1::2]))
        if tag == "polygon" and pts:
            pts.append(pts[0])
        return [pts]
    if tag == "rect":
        x, y = _attr_float(node, "x", where, 0.0), _attr_float(node, "y", where, 0.0)
        w, h = _attr_float(node, "width", where), _attr_float(node, "height", where)
        return [[(x, y), (x + w, y), (x + w, y + h), (x, y + h), (x, y)]]
    if tag == "path":
        return _path_polylines(node.attrs.get("d", ""), where)
    return []


def svg_segments(text: str, filename: str = "<svg>"):
    """Every stroked straight segment of an SVG: ``(P, Q, kind, opacity, labels)``.

    ``P``, ``Q`` (N, 2) in the root's user space, y down; ``kind[k]`` is the Origami Simulator
    meaning of the stroke colour; ``labels[k]`` names the element and its line.
    """
    return _segments(_parse_xml(text, filename), filename)


def _segments(root: _Node, filename: str):
    rules = _css_rules(root)
    P, Q, kinds, opac, labels = [], [], [], [], []
    M0 = np.eye(3)
    vb = root.attrs.get("viewBox")
    if vb and root.attrs.get("preserveAspectRatio", "").strip() == "none":
        nums = _numbers(vb, f"{filename}:{root.line}")
        if len(nums) == 4 and nums[2] > 0 and nums[3] > 0:
            w = _attr_float(root, "width", filename, nums[2])
            h = _attr_float(root, "height", filename, nums[3])
            M0 = np.diag([w / nums[2], h / nums[3], 1.0])

    def walk(node: _Node, M: np.ndarray, inherited: dict, group_opacity: decimal.Decimal, depth: int):
        where = f"{filename}:{node.line}"
        if node.tag in _SKIP or depth > 100:
            return
        st = _style(node, rules)
        if st.get("display", "").strip() == "none" or st.get("visibility", "").strip() in ("hidden", "collapse"):
            return
        if node.attrs.get("transform"):
            M = M @ _transform(node.attrs["transform"], where)
        style = dict(inherited)
        for key in ("stroke", "stroke-opacity"):
            if key in st:
                style[key] = st[key]
        opacity = _DEC.multiply(group_opacity, _opacity(st.get("opacity"), where))
        if node.tag in ("g", "svg", "a", "switch") or node is root:
            for c in node.children:
                walk(c, M if node is not root else M0 @ M, style, opacity, depth + 1)
            return
        polys = _shape_polylines(node, where)
        if not polys:
            return
        stroke = style.get("stroke")
        if stroke is None:
            return  # unstroked shapes (fills, backgrounds) draw no lines
        if stroke not in kinds_of:
            try:
                rgb = _color(stroke)
            except ValueError:
                raise FormatError(f"cannot read stroke colour {stroke!r}", where) from None
            kinds_of[stroke] = "none" if rgb is None else (_kind(rgb) or "unknown")
        kind = kinds_of[stroke]
        if kind == "none":
            return
        label = f"<{node.tag}> at line {node.line}"
        if kind == "unknown":
            raise FormatError(
                f"{label}: stroke colour {stroke} has no meaning in Origami Simulator's convention "
                f"(red mountain, blue valley, black boundary, yellow facet, magenta undriven)",
                filename,
            )
        if kind == "cut":
            raise FormatError(f"{label} is a cut (green): a self-folding sheet is one uncut rectangle", filename)
        alpha = _DEC.multiply(opacity, _opacity(style.get("stroke-opacity"), where))
        for poly in polys:
            pts = np.array(poly, float).reshape(-1, 2)
            if len(pts) < 2:
                continue
            h = pts @ M[:2, :2].T + M[:2, 2]
            P.append(h[:-1])
            Q.append(h[1:])
            n = len(h) - 1
            kinds.extend([kind] * n)
            opac.extend([alpha] * n)
            labels.extend([label] * n)

    kinds_of: dict = {}
    walk(root, np.eye(3), {}, decimal.Decimal(1), 0)
    if not P:
        return np.zeros((0, 2)), np.zeros((0, 2)), kinds, opac, labels
    return np.concatenate(P), np.concatenate(Q), kinds, opac, labels


def read_svg(text: str, filename: str = "<svg>") -> Design:
    """Import an Origami Simulator style SVG crease pattern onto its coarsest box-pleat grid.

    Mountain (red) angles are ``−180 · opacity``, valley (blue) ``+180 · opacity``; the
    boundary (black) must be the sheet's rectangle (or, when absent, the bounding box is used).
    Raises :class:`FormatError` naming the file and the element's line.
    """
    root = _parse_xml(text, filename)
    P, Q, kinds, alpha, labels = _segments(root, filename)
    if not len(P):
        raise FormatError("no stroked lines found (expected red, blue and black lines)", filename)
    sign = np.array([{"mountain": -1.0, "valley": 1.0}.get(k, 0.0) for k in kinds])
    angles = sign * np.array([float(_DEC.multiply(x, 180)) for x in alpha])
    angles = np.where(sign == 0, 0.0, angles) + 0.0  # no -0.0 from a transparent mountain
    boundary = np.array([k == "boundary" for k in kinds])
    # SVG y points down: flip so the design is the picture seen with y up (module docstring).
    P, Q = P * [1.0, -1.0], Q * [1.0, -1.0]
    lab = lambda k: labels[k]  # noqa: E731
    fit = fit_box_pleat_grid(P, Q, angles, boundary, lab, filename, show=lambda p: p * [1.0, -1.0])
    found = {c.tag: c.text.strip() for c in root.children if c.tag in ("title", "desc")}
    title, desc = found.get("title", ""), found.get("desc", "")
    stem = re.sub(r"\.svg$", "", filename.rsplit("/", 1)[-1], flags=re.I)
    name = title or (stem if stem and not stem.startswith("<") else "imported")
    return design_from_fit(fit, angles, lab, name, desc, filename)



# --------------------------------------------------------------------------------------------
# Export
# --------------------------------------------------------------------------------------------
def _opacity_text(angle: float) -> str:
    """Shortest decimal opacity o with ``float(o × 180) == |angle|`` (exact decimal product)."""
    a = abs(float(angle))
    exact = _DEC.divide(decimal.Decimal(a), 180)
    for digits in range(1, 41):
        s = format(exact, f".{digits}g") if exact else "0"
        if float(_DEC.multiply(decimal.Decimal(s), 180)) == a:
            return s
    raise AssertionError("a 40-digit quotient always rounds back")


def _runs(design: Design, mask: np.ndarray):
    """Maximal straight runs of edges in ``mask`` with equal angle (as long creases)."""
    return long_runs(design.sheet, design.fold_angles, np.flatnonzero(mask))


def write_svg(design: Design, unit: float = EXPORT_UNIT) -> str:
    """An Origami Simulator crease pattern of ``design``: black boundary, red mountains, blue
    valleys with opacity ``|angle| / 180``, and the flat hinges of the grid in thin yellow (facet
    lines), which also records the sheet's resolution."""
    s = design.sheet
    nx, ny = s.nx, s.ny
    W, H = nx * unit, ny * unit
    xy = lambda p: (f"{p[0] * unit:.12g}", f"{(ny - p[1]) * unit:.12g}")  # noqa: E731
    lines = [
        '<?xml version="1.0" encoding="utf-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" version="1.1" width="{W:g}" height="{H:g}" '
        f'viewBox="0 0 {W:g} {H:g}">',
        f"  <title>{_escape(design.name)}</title>",
    ]
    if design.description:
        lines.append(f"  <desc>{_escape(design.description)}</desc>")
    a = design.fold_angles
    flat = s.edges_is_hinge & (a == 0)
    if flat.any():
        lines.append('  <g id="flat-hinges" fill="none" stroke="#FFFF00" stroke-width="0.5">')
        for p, q, _ in _runs(design, flat):
            (x1, y1), (x2, y2) = xy(p), xy(q)
            lines.append(f'    <line x1="{x1}" y1="{y1}" x2="{x2}" y2="{y2}"/>')
        lines.append("  </g>")
    for group, colour, mask in (("mountains", "#FF0000", a < 0), ("valleys", "#0000FF", a > 0)):
        if not mask.any():
            continue
        lines.append(f'  <g id="{group}" fill="none" stroke="{colour}" stroke-width="1">')
        for p, q, ang in _runs(design, mask):
            (x1, y1), (x2, y2) = xy(p), xy(q)
            lines.append(f'    <line x1="{x1}" y1="{y1}" x2="{x2}" y2="{y2}" opacity="{_opacity_text(ang)}"/>')
        lines.append("  </g>")
    lines.append(f'  <rect x="0" y="0" width="{W:g}" height="{H:g}" fill="none" stroke="#000000" stroke-width="1"/>')
    lines.append("</svg>")
    return "\n".join(lines) + "\n"


def _escape(t: str) -> str:
    return t.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
