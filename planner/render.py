"""PNG pictures of a folded state (matplotlib's mplot3d, Agg backend, imported lazily).

Tiles are drawn with the sheet's two sides in two colours (top side, the +z side of the flat
sheet, in paper white; bottom side in grey-green, as in the viewer; :mod:`planner.colours`), so
layers folded over show which way they face.
Creases are drawn along their folded position in the paper's colours: mountain red, valley blue
(docs/design.md §2). mplot3d sorts polygons by depth one by one, so stacked coincident layers can show
either colour; it is a picture, not a proof — the tests check the geometry.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .colours import BOTTOM_SIDE, MOUNTAIN, TOP_SIDE, VALLEY
from .folded_state import FoldedState

TOP_COLOUR = TOP_SIDE
BOTTOM_COLOUR = BOTTOM_SIDE
MOUNTAIN_COLOUR = MOUNTAIN
VALLEY_COLOUR = VALLEY


def _view_direction(elev: float, azim: float) -> np.ndarray:
    e, a = np.deg2rad(elev), np.deg2rad(azim)
    return np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])


def render_png(
    state: FoldedState,
    path: str | Path,
    title: str | None = None,
    view: tuple[float, float] = (25.0, -60.0),
    size: tuple[float, float] = (5.0, 4.2),
    dpi: int = 110,
) -> Path:
    """Draw ``state`` to the PNG file ``path`` and return the path.

    ``view`` = (elevation, azimuth) in degrees, as matplotlib's ``view_init``. A tile whose top
    side faces the camera is drawn in ``TOP_COLOUR``, otherwise ``BOTTOM_COLOUR``.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    sheet = state.design.sheet
    faces = state.faces_coords  # (F, 3, 3)
    normals = state.tile_rotations[:, :, 2]  # image of the flat sheet's +z (the top side)
    towards_camera = normals @ _view_direction(*view) > 0
    colours = np.where(towards_camera, TOP_COLOUR, BOTTOM_COLOUR)

    # Layers folded flat onto each other occupy the same triangle; draw one of each so mplot3d's
    # per-polygon depth sort does not flicker between them — one showing its top side to the
    # camera if there is one (a sheet folded over shows the same side on both outer faces).
    r = np.round(faces, 6) + 0.0  # + 0.0 turns -0.0 into 0.0
    order = np.lexsort((r[..., 2], r[..., 1], r[..., 0]), axis=-1)
    key = np.take_along_axis(r, order[..., None], axis=1).reshape(len(faces), -1)
    prefer = np.argsort(~towards_camera, kind="stable")
    _, first = np.unique(key[prefer], axis=0, return_index=True)
    keep = np.sort(prefer[first])
    polys, fills, edges = list(faces[keep]), list(colours[keep]), ["#6b5a3a"] * len(keep)
    angles = state.design.fold_angles
    creases = np.flatnonzero(angles != 0)
    if len(creases):
        # Creases as thin ribbons on both tiles, lifted towards the camera, in the same
        # collection as the tiles so mplot3d depth-sorts them with the tiles (lines would not be).
        cam = _view_direction(*view)
        col = np.where(angles[creases] < 0, MOUNTAIN_COLOUR, VALLEY_COLOUR)
        for side in (0, 1):
            f = sheet.edges_faces[creases, side]
            ev = sheet.edges_vertices[creases]
            fv = sheet.faces_vertices[f]
            P = faces[f, np.argmax(fv == ev[:, :1], axis=1)]
            Q = faces[f, np.argmax(fv == ev[:, 1:], axis=1)]
            n = normals[f] * np.sign(normals[f] @ cam)[:, None]
            centre = faces[f].mean(axis=1)
            inward = centre - (P + Q) / 2
            inward /= np.linalg.norm(inward, axis=1, keepdims=True)
            lift = 0.012 * n
            w = 0.045 * inward
            ribbons = np.stack([P + lift, Q + lift, Q + w + lift, P + w + lift], axis=1)
            polys += list(ribbons)
            fills += list(col)
            edges += list(col)

    fig = plt.figure(figsize=size, dpi=dpi)
    ax = fig.add_subplot(projection="3d")
    poly = Poly3DCollection(polys, facecolors=fills, edgecolors=edges, linewidths=0.25, alpha=1.0)
    ax.add_collection3d(poly)

    lo, hi = faces.reshape(-1, 3).min(axis=0), faces.reshape(-1, 3).max(axis=0)
    span = np.maximum(hi - lo, 0.25)  # equal scale on the three axes, box fitted to the object
    centre = (lo + hi) / 2
    for axis, c, h in zip("xyz", centre, span / 2):
        getattr(ax, f"set_{axis}lim")(c - h, c + h)
    ax.set_box_aspect(tuple(span), zoom=0.9)
    ax.view_init(*view)
    ax.set_axis_off()
    if title:
        ax.set_title(title)
    fig.subplots_adjust(0, 0, 1, 0.93 if title else 1)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
