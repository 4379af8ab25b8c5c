"""The project's colours, in one place: SVG drawings, PNG pictures and the 3-D viewer share them.

Hex strings ``"#rrggbb"``; :func:`rgb` turns one into an ``(r, g, b)`` tuple of 0–255 for the
viewer. Creases keep the paper's convention, mountain red and valley blue (docs/design.md §2);
the web page (``static/app.js``) holds a copy of the same values.
"""

from __future__ import annotations

import colorsys

#: A mountain fold (angle < 0).
MOUNTAIN = "#d62728"
#: A valley fold (angle > 0).
VALLEY = "#1f5adc"
#: A bidirectional hinge (folded both ways by different groups, paper §4).
BIDIRECTIONAL = "#e67800"
#: A hinge that does not fold in the design shown.
NEUTRAL = "#969696"
#: The sheet's top side (the +z side of the flat sheet) and its bottom side.
TOP_SIDE = "#eee4cd"
BOTTOM_SIDE = "#a8c4b2"
#: The unused lattice and the sheet's boundary in drawings.
GRID = "#d0d0d0"
BOUNDARY = "#000000"

#: Groups: Tableau's qualitative colours, then Kelly's; beyond them :func:`group_colours` spaces
#: hues by the golden ratio. The first twelve are the web page's palette.
GROUP_PALETTE = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#009688",
    "#bcbd22", "#17becf", "#000080", "#808000", "#f3c300", "#875692", "#f38400", "#a1caf1",
    "#be0032", "#c2b280", "#848482", "#008856", "#e68fac", "#0067a5",
)


def rgb(colour: str) -> tuple[int, int, int]:
    """``"#rrggbb"`` as ``(r, g, b)``, each 0–255."""
    return int(colour[1:3], 16), int(colour[3:5], 16), int(colour[5:7], 16)


def group_colours(n: int) -> list[str]:
    """``n`` distinct colours for groups 0 … n-1: the palette, then hues spaced by the golden ratio."""
    out = list(GROUP_PALETTE[:n])
    k = 0
    while len(out) < n:
        h = (0.137 + 0.618033988749895 * k) % 1.0
        r, g, b = colorsys.hls_to_rgb(h, 0.45 + 0.15 * (k % 2), 0.75)
        c = f"#{int(r * 255):02x}{int(g * 255):02x}{int(b * 255):02x}"
        if c not in out:
            out.append(c)
        k += 1
    return out
