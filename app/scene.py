"""One scene builder for the live viewer and the offline animation (docs/design.md §5).

:class:`SheetScene` draws one design of a :class:`app.view_model.ViewPlan` into a viser scene —
a browser's ``client.scene`` in the live viewer, or a temporary server's scene recorded by
:func:`animation_html` — and moves it to any fold angles. Rendering: the tiles are two meshes
sharing one vertex array — the top side with counter-clockwise faces, the bottom side with the
faces reversed, both single-sided, so each side shows its own colour; animation assigns
``.vertices`` (only that array is sent). Creases are line segments drawn just above and below
the surface, coloured by mountain/valley, by group, or with bidirectional hinges highlighted; the
hinges of the phase being run can be drawn over them, thick, in amber (or red for a phase that
fails). The camera frames the bounding box of the whole motion, flat and folded
(:func:`camera_pose` of :func:`motion_bounds`), so the sheet stays in view while it plays.
"""

from __future__ import annotations

import contextlib
import io
import logging

import numpy as np

from planner import colours
from planner.folded_state import folded_state

from .view_model import ViewDesign, ViewPlan

log = logging.getLogger("selffold.viewer")

# Colours (RGB 0-255, sRGB) as a person should see them: the project's colour table
# (planner/colours.py: the paper's red mountains and blue valleys, the groups' palette, the two
# sides of the sheet), plus the viewer's own overlays. What is sent to viser is computed from them
# by :func:`line_rgb` / :func:`vertex_rgb` / :func:`surface_rgb` (below).
MOUNTAIN = colours.rgb(colours.MOUNTAIN)
VALLEY = colours.rgb(colours.VALLEY)
NEUTRAL = colours.rgb(colours.NEUTRAL)
BIDIRECTIONAL = colours.rgb(colours.BIDIRECTIONAL)
FIRING = (255, 196, 0)
FAILED = (220, 0, 0)
GRID = (90, 90, 90)
ACTUATOR = (40, 40, 40)
TOP_SIDE = colours.rgb(colours.TOP_SIDE)
BOTTOM_SIDE = colours.rgb(colours.BOTTOM_SIDE)
GROUP_PALETTE = tuple(colours.rgb(c) for c in colours.GROUP_PALETTE)
COLOR_MODES = ("mountain/valley", "group", "bidirectional")

#: Seconds one full motion takes at speed 1.
PLAY_SECONDS = 8.0
#: viser's default vertical field of view (radians).
DEFAULT_FOV = 75.0 * np.pi / 180.0


# ============================================================================= colour
# How viser 1.1.1's browser client turns the colours it is sent into pixels (read from its
# source, checked in headless Chromium):
#
# * it renders with react-three-fiber's default tone mapping, ACES filmic, on every lit or line
#   material (not configurable from Python): a colour that reaches the shader as linear ``c``
#   shows as ``srgb(aces(c))`` — darker mid-tones, paler saturated colours;
# * a single colour (``add_mesh_simple(color=)``, a spline's ``color``, a uniform line colour) is
#   read as sRGB and linearised first, but per-vertex colours of line segments are divided by
#   255 and used as *linear* values — so sRGB (214, 39, 40) went through the tone mapping as if
#   it were much lighter and showed as (233, 128, 124);
# * point clouds are drawn unlit and untouched: their colours show as sent;
# * meshes are lit (MeshStandardMaterial): by default a key light of intensity 3, a fill light
#   and an environment map at once, which, tone-mapped, washed the sheet's warm top side out to
#   near-neutral grey.
#
# So the viewer lights the scene itself (:func:`configure_lighting`: no environment map, a known
# ambient and two directional lights) and sends every colour pre-compensated: the inverse of the
# tone mapping (:func:`aces_inverse`, closed form), linear for per-vertex line colours, sRGB for
# single colours, divided by the light the flat sheet's sides receive for the meshes.

#: three.js's ACES filmic fit (``ACESFilmicToneMapping``, exposure 1): input and output matrices.
_ACES_IN = np.array([[0.59719, 0.35458, 0.04823], [0.07600, 0.90834, 0.01566], [0.02840, 0.13383, 0.83777]])
_ACES_OUT = np.array([[1.60475, -0.53108, -0.07367], [-0.10208, 1.10813, -0.00605], [-0.00327, -0.07276, 1.07602]])
_ACES_IN_INV, _ACES_OUT_INV = np.linalg.inv(_ACES_IN), np.linalg.inv(_ACES_OUT)


def srgb_to_linear(rgb) -> np.ndarray:
    """sRGB 0-255 → linear 0-1 (the sRGB transfer function)."""
    c = np.asarray(rgb, float) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(lin) -> np.ndarray:
    """Linear 0-1 → sRGB 0-255 (floats; clipped to the range)."""
    c = np.clip(np.asarray(lin, float), 0.0, 1.0)
    return 255.0 * np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)


def aces(lin) -> np.ndarray:
    """three.js's ACES filmic tone mapping of linear colours ``(..., 3)``."""
    v = (np.asarray(lin, float) / 0.6) @ _ACES_IN.T
    fit = (v * (v + 0.0245786) - 0.000090537) / (v * (0.983729 * v + 0.4329510) + 0.238081)
    return np.clip(fit @ _ACES_OUT.T, 0.0, 1.0)


def aces_inverse(lin) -> np.ndarray:
    """The linear colour ``x`` (≥ 0) with ``aces(x) = lin``: the fit's quadratic solved per
    channel between the two matrices. Colours beyond what the tone mapping can reach come back
    clipped (then the nearest reachable colour shows)."""
    u = np.clip(np.asarray(lin, float) @ _ACES_OUT_INV.T, 0.0, 0.999 / 0.983729)
    a, b, c = 1.0 - 0.983729 * u, 0.0245786 - 0.4329510 * u, -(0.000090537 + 0.238081 * u)
    w = (-b + np.sqrt(b * b - 4 * a * c)) / (2 * a)
    return np.clip(0.6 * (w @ _ACES_IN_INV.T), 0.0, None)


def vertex_rgb(rgb) -> np.ndarray:
    """uint8 per-vertex colours to send to viser's line segments so that they show as ``rgb``
    (sRGB 0-255, ``(..., 3)``): tone mapping undone, linear (viser reads them as linear)."""
    x = np.clip(aces_inverse(srgb_to_linear(rgb)), 0.0, 1.0)
    return np.round(255.0 * x).astype(np.uint8)


def line_rgb(rgb) -> tuple[int, int, int]:
    """The single colour to send for an unlit line (a spline, a uniform line colour) so that it
    shows as ``rgb``: tone mapping undone, sRGB (viser linearises single colours)."""
    return tuple(int(round(float(x))) for x in linear_to_srgb(aces_inverse(srgb_to_linear(rgb))))


#: The lights of :func:`configure_lighting` (intensities in three.js units, directions in the
#: scene's +z-up coordinates, each light shining from that direction towards the sheet's centre):
#: ambient, a key light from the front-right above and an equal one from the back-left below,
#: so the flat sheet's top side (normal +z) and bottom side (normal -z) are equally lit.
AMBIENT = 0.9 * np.pi
KEY, KEY_FROM = 0.8 * np.pi, (0.3, -0.5, 1.0)
FILL, FILL_FROM = 0.8 * np.pi, (-0.3, 0.5, -1.0)


def surface_light(normal=(0.0, 0.0, 1.0)) -> float:
    """Light a diffuse (Lambertian) face of unit albedo with ``normal`` receives from
    :func:`configure_lighting`, as a factor of its albedo (three.js: irradiance / π)."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    total = AMBIENT
    for intensity, frm in ((KEY, KEY_FROM), (FILL, FILL_FROM)):
        d = np.asarray(frm, float) / np.linalg.norm(frm)
        total += intensity * max(float(n @ d), 0.0)
    return total / np.pi


def surface_rgb(rgb, normal=(0.0, 0.0, 1.0)) -> tuple[int, int, int]:
    """The mesh colour (sRGB, ``add_mesh_simple(color=)``) that makes a face with ``normal``
    show as ``rgb`` under :func:`configure_lighting`: tone mapping undone, divided by the light
    the face receives. Faces turned away from the lights as the sheet folds show darker."""
    albedo = aces_inverse(srgb_to_linear(rgb)) / surface_light(normal)
    return tuple(int(round(float(x))) for x in linear_to_srgb(albedo))


def shown_rgb(sent, kind: str, normal=(0.0, 0.0, 1.0)) -> np.ndarray:
    """What viser 1.1.1 shows (sRGB 0-255, floats) for a colour ``sent`` as ``kind``:
    ``"vertex"`` (per-vertex line colours), ``"line"`` (single line colour) or ``"surface"``
    (a mesh colour, on a face with ``normal``) — the model the functions above invert."""
    if kind == "vertex":
        lin = np.asarray(sent, float) / 255.0
    elif kind == "line":
        lin = srgb_to_linear(sent)
    elif kind == "surface":
        lin = srgb_to_linear(sent) * surface_light(normal)
    else:
        raise ValueError(f"unknown colour kind {kind!r}")
    return linear_to_srgb(aces(lin))


def configure_lighting(scene) -> None:
    """Light ``scene`` (a viser server's scene) as the colours above assume: no environment map
    (it also loads asynchronously: a first frame without it would differ from the next), viser's
    default lights off, and :data:`AMBIENT`, :data:`KEY` and :data:`FILL` instead (no shadows)."""
    scene.configure_environment_map(hdri=None)
    scene.configure_default_lights(enabled=False, cast_shadow=False)
    scene.add_light_ambient("/lights/ambient", intensity=float(AMBIENT))
    for name, intensity, frm in (("key", KEY, KEY_FROM), ("fill", FILL, FILL_FROM)):
        d = np.asarray(frm, float) / np.linalg.norm(frm)
        scene.add_light_directional(f"/lights/{name}", intensity=float(intensity), cast_shadow=False,
                                    position=tuple(float(x) for x in 100.0 * d))


# ============================================================================ geometry
class SheetGeometry:
    """Index arrays that turn a folded state into mesh and line arrays (vectorised, cached)."""

    def __init__(self, sheet, shrink: float = 0.015):
        self.sheet = sheet
        self.shrink = shrink
        F = sheet.num_faces
        self.top_faces = np.arange(3 * F, dtype=np.uint32).reshape(F, 3)
        self.bottom_faces = self.top_faces[:, ::-1].copy()
        fv, ef, ev = sheet.faces_vertices, sheet.edges_faces, sheet.edges_vertices
        # Each edge is drawn from the tile on its left (or the only tile, on the boundary).
        f = np.where(ef[:, 0] >= 0, ef[:, 0], ef[:, 1])
        self.edge_face = f
        self.edge_corners = np.stack([(fv[f] == ev[:, k : k + 1]).argmax(axis=1) for k in (0, 1)], axis=1)
        self.hinges = sheet.hinges
        self.boundary = np.flatnonzero(~sheet.edges_is_hinge)

    def tiles(self, faces_coords: np.ndarray) -> np.ndarray:
        """(3F, 3) float32 mesh vertices, each tile shrunk a little towards its centre."""
        c = faces_coords.mean(axis=1, keepdims=True)
        return (faces_coords + self.shrink * (c - faces_coords)).reshape(-1, 3).astype(np.float32)

    def segments(self, faces_coords: np.ndarray, edges: np.ndarray, lift: float = 0.004) -> np.ndarray:
        """(2N, 2, 3) float32: each edge just above and just below its tile's surface."""
        f = self.edge_face[edges]
        fc = faces_coords[f]  # (N, 3, 3)
        k = self.edge_corners[edges]
        p = np.take_along_axis(fc, k[:, :, None].repeat(3, axis=2), axis=1)  # (N, 2, 3)
        n = np.cross(fc[:, 1] - fc[:, 0], fc[:, 2] - fc[:, 0])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        off = lift * n[:, None, :]
        return np.concatenate([p + off, p - off]).astype(np.float32)

    def thread_route(self, faces_coords, holes, crosses, vertex=None, inset=0.22, lift=0.05) -> np.ndarray:
        """(2H − 1, 3) points: hole, crossing, hole, … for one thread around its vertex (paper §5)."""
        fc = faces_coords
        pts = []
        ev = self.sheet.edges_vertices
        for k, (f, c) in enumerate(holes):
            corner = fc[f, c]
            pts.append(corner + inset * (fc[f].mean(axis=0) - corner))
            if k < len(crosses):
                e, side = crosses[k]
                g = self.edge_face[e]
                n = np.cross(fc[g, 1] - fc[g, 0], fc[g, 2] - fc[g, 0])
                n /= max(np.linalg.norm(n), 1e-12)
                ku, kv = self.edge_corners[e]
                pu, pv = fc[g, ku], fc[g, kv]
                if vertex is not None and ev[e, 1] == vertex:
                    pu, pv = pv, pu
                pts.append(pu + inset * (pv - pu) + side * lift * n)
        return np.asarray(pts, float)

    def points(self, faces_coords: np.ndarray, vertices: np.ndarray) -> np.ndarray:
        """World position of lattice vertices (from the first tile found at each)."""
        fv = self.sheet.faces_vertices
        V = self.sheet.num_vertices
        where = np.full((V, 2), -1)
        f_idx, k_idx = np.nonzero(fv >= 0)
        where[fv[f_idx, k_idx]] = np.stack([f_idx, k_idx], axis=1)
        w = where[vertices]
        return faces_coords[w[:, 0], w[:, 1]]


def motion_bounds(design, tracks, samples: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)`` of every tile corner over ``samples`` times of each track (and the flat sheet),
    in sheet coordinates: the box the camera must keep in view while the motion plays."""
    nx, ny = design.sheet.nx, design.sheet.ny
    lo, hi = np.array([0.0, 0.0, 0.0]), np.array([float(nx), float(ny), 0.0])
    for track in tracks:
        if track is None:
            continue
        for t in np.linspace(0.0, 1.0, samples):
            fc = folded_state(design, track.angles_at(float(t))).faces_coords.reshape(-1, 3)
            lo, hi = np.minimum(lo, fc.min(axis=0)), np.maximum(hi, fc.max(axis=0))
    return lo, hi


def camera_pose(lo, hi, fov: float = DEFAULT_FOV, aspect: float = 1.0, offset=(0.0, 0.0, 0.0),
                direction=(0.45, -1.0, 0.85), margin: float = 1.06) -> tuple[tuple, tuple]:
    """Camera ``(position, look_at)`` that shows the whole box ``lo``–``hi`` (shifted by ``offset``,
    the scene position of the sheet's origin) seen from ``direction`` (front-right, above; +z up),
    for a perspective camera of vertical field of view ``fov`` (radians) and width/height
    ``aspect``: the camera looks at the box's centre from the nearest distance at which all eight
    corners lie inside the view (times ``margin``)."""
    lo, hi = np.asarray(lo, float) + offset, np.asarray(hi, float) + offset
    centre = (lo + hi) / 2
    d = np.asarray(direction, float)
    d /= np.linalg.norm(d)
    ahead = -d  # view axis
    right = np.cross(ahead, (0.0, 0.0, 1.0))
    right /= max(np.linalg.norm(right), 1e-12)
    up = np.cross(right, ahead)
    tan_v = np.tan(fov / 2)
    tan_h = tan_v * max(float(aspect), 1e-3)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]) - centre
    # corner c seen from centre + s·d: depth s + c·ahead, offsets c·right, c·up
    depth = corners @ ahead
    need = np.maximum(np.abs(corners @ right) / tan_h, np.abs(corners @ up) / tan_v) - depth
    dist = margin * max(float(need.max()), float(np.linalg.norm(hi - lo)) * 0.1, 1e-3)
    position = centre + dist * d
    return tuple(float(x) for x in position), tuple(float(x) for x in centre)


# ============================================================================== scene
class SheetScene:
    """Design ``k`` of ``view`` drawn under ``root`` in a viser scene (``client.scene`` or a
    server's scene); :meth:`update` folds it to new angles and sends only the moving arrays.

    ``firing`` edges (the hinges the current phase commands) are drawn over the creases, thick,
    in amber, or in red when ``failed``.
    """

    def __init__(self, scene, view: ViewPlan, k: int, geom: SheetGeometry, angles: np.ndarray, *,
                 color_mode: str = COLOR_MODES[0], threads: bool = True, actuators: bool = True,
                 root: str = "/plan"):
        self.scene, self.view, self.k, self.geom, self.root = scene, view, k, geom, root
        self.d: ViewDesign = view.designs[k]
        self.design = self.d.design(view.sheet)
        self.color_mode = color_mode
        self.handles: dict = {}
        self.crease_edges = view.crease_edges()
        self.grid_edges = np.setdiff1d(np.union1d(geom.hinges, geom.boundary), self.crease_edges)
        acts = [a for a in view.actuators if a.get("edge") is not None]
        self.act_edges = np.array([a["edge"] for a in acts], int)
        self.firing = np.zeros(0, int)
        self.failed = False
        self.fc = folded_state(self.design, angles).faces_coords
        g, fc = geom, self.fc
        self.offset = (-view.nx / 2, -view.ny / 2, 0.0)
        scene.add_frame(root, show_axes=False, position=self.offset)
        v = g.tiles(fc)
        h = self.handles
        h["top"] = scene.add_mesh_simple(f"{root}/top", v, g.top_faces, color=surface_rgb(TOP_SIDE, (0, 0, 1)),
                                         side="front", flat_shading=True, cast_shadow=False, receive_shadow=False)
        h["bottom"] = scene.add_mesh_simple(f"{root}/bottom", v, g.bottom_faces,
                                            color=surface_rgb(BOTTOM_SIDE, (0, 0, -1)), side="front",
                                            flat_shading=True, cast_shadow=False, receive_shadow=False)
        h["grid"] = scene.add_line_segments(f"{root}/grid", g.segments(fc, self.grid_edges), colors=line_rgb(GRID),
                                            thickness=1.0, thickness_units="screen")
        h["creases"] = scene.add_line_segments(f"{root}/creases", g.segments(fc, self.crease_edges),
                                               colors=vertex_rgb(self.crease_colors()), thickness=4.0,
                                               thickness_units="screen")
        if len(self.act_edges):
            col = np.tile(np.array(ACTUATOR, np.uint8), (len(self.act_edges), 1))  # point clouds show as sent
            col[np.isin(self.act_edges, np.asarray(view.bidirectional, int))] = BIDIRECTIONAL
            h["actuators"] = scene.add_point_cloud(f"{root}/actuators", self._actuator_points(fc), colors=col,
                                                   point_size=0.05, point_shape="diamond")
            h["actuators"].visible = bool(actuators)
        pal = np.array(GROUP_PALETTE, np.uint8)
        gid = {gr["id"]: i for i, gr in enumerate(view.groups)}
        self.threads: list = []
        for i, th in enumerate(view.threads):
            pts = g.thread_route(fc, th["holes"], th["crosses"], th.get("vertex"))
            if len(pts) < 2:
                continue
            c = tuple(int(x) for x in pal[gid.get(th.get("group"), i) % len(pal)])
            hd = scene.add_spline_catmull_rom(f"{root}/thread{i}", pts, color=line_rgb(c), thickness=4.0,
                                              thickness_units="screen")
            hd.visible = bool(threads)
            self.threads.append((hd, th))

    # ---------------------------------------------------------------------- drawing
    def _actuator_points(self, fc) -> np.ndarray:
        return self.geom.segments(fc, self.act_edges, lift=0.03)[: len(self.act_edges)].mean(axis=1)

    def update(self, angles: np.ndarray) -> None:
        """Fold to ``angles`` (degrees, per edge) and send the moved arrays."""
        g = self.geom
        fc = self.fc = folded_state(self.design, angles).faces_coords
        h = self.handles
        v = g.tiles(fc)
        h["top"].vertices = v
        h["bottom"].vertices = v
        h["grid"].points = g.segments(fc, self.grid_edges)
        h["creases"].points = g.segments(fc, self.crease_edges)
        if "actuators" in h:
            h["actuators"].points = self._actuator_points(fc)
        if "firing" in h:
            h["firing"].points = g.segments(fc, self.firing, lift=0.008)
        for hd, th in self.threads:
            hd.points = g.thread_route(fc, th["holes"], th["crosses"], th.get("vertex"))

    def set_firing(self, edges, failed: bool = False) -> None:
        """Draw ``edges`` (the hinges the running phase commands) over the creases: amber, or red
        when the phase fails; no edges removes the overlay."""
        edges = np.unique(np.asarray(edges, int)) if len(edges) else np.zeros(0, int)
        if np.array_equal(edges, self.firing) and failed == self.failed and ("firing" in self.handles) == bool(len(edges)):
            return
        self.firing, self.failed = edges, failed
        old = self.handles.pop("firing", None)
        if old is not None:
            old.remove()
        if len(edges):
            self.handles["firing"] = self.scene.add_line_segments(
                f"{self.root}/firing", self.geom.segments(self.fc, edges, lift=0.008),
                colors=line_rgb(FAILED if failed else FIRING), thickness=8.0, thickness_units="screen")

    def crease_colors(self, mode: str | None = None) -> np.ndarray:
        """(2N, 2, 3) uint8 colours of the crease segments in colour ``mode``, as they should show
        (sent to viser through :func:`vertex_rgb`)."""
        mode = mode or self.color_mode
        ce = self.crease_edges
        final = self.d.fold_angles[ce]
        col = np.tile(np.array(NEUTRAL, np.uint8), (len(ce), 1))
        if mode == "mountain/valley":
            col[final < 0] = MOUNTAIN
            col[final > 0] = VALLEY
        elif mode == "group":
            eg = self.view.edge_groups(self.k)[ce]
            pal = np.array(GROUP_PALETTE, np.uint8)
            col[eg >= 0] = pal[eg[eg >= 0] % len(pal)]
        else:
            col[np.isin(ce, np.asarray(self.view.bidirectional, int))] = BIDIRECTIONAL
        col2 = np.concatenate([col, col])  # top and bottom copies
        return np.repeat(col2[:, None, :], 2, axis=1)

    def set_color_mode(self, mode: str) -> None:
        self.color_mode = mode
        self.handles["creases"].colors = vertex_rgb(self.crease_colors(mode))

    def legend(self, mode: str | None = None) -> list[tuple[tuple, str]]:
        """What the crease colours mean: ``[(rgb, text)…]`` (text made of numbers and fixed words)."""
        mode = mode or self.color_mode
        if mode == "mountain/valley":
            return [(MOUNTAIN, "mountain"), (VALLEY, "valley"), (NEUTRAL, "flat in this design")]
        if mode == "group":
            eg = self.view.edge_groups(self.k)
            used = sorted({int(g) for g in eg[self.crease_edges] if g >= 0}) if len(self.crease_edges) else []
            parts = [(GROUP_PALETTE[g % len(GROUP_PALETTE)], f"group {self.view.groups[g]['id']}") for g in used]
            return parts + [(NEUTRAL, "not in this design")]
        return [(BIDIRECTIONAL, f"bidirectional ({len(self.view.bidirectional)} hinges)"), (NEUTRAL, "one direction")]

    def set_visible(self, threads: bool | None = None, actuators: bool | None = None) -> None:
        if threads is not None:
            for hd, _ in self.threads:
                hd.visible = bool(threads)
        if actuators is not None and "actuators" in self.handles:
            self.handles["actuators"].visible = bool(actuators)

    def remove(self) -> None:
        """Remove every node this scene added (errors are logged, and the rest still removed)."""
        nodes = list(self.handles.values()) + [hd for hd, _ in self.threads]
        self.handles, self.threads = {}, []
        for x in nodes:
            try:
                x.remove()
            except Exception:
                log.exception("viewer: removing a scene node")

    def camera(self, fov: float = DEFAULT_FOV, aspect: float = 1.0, samples: int = 24) -> tuple[tuple, tuple]:
        """Camera pose framing the whole motion of this design, flat and folded, planned and executed."""
        lo, hi = motion_bounds(self.design, [self.d, self.d.execution], samples)
        return camera_pose(lo, hi, fov, aspect, self.offset)


# ========================================================================= animation
#: Most frames one downloadable animation records (the motion is resampled evenly in time).
MAX_ANIMATION_FRAMES = 120
#: Budget of raw frame data (bytes) one animation records; large sheets get fewer frames.
ANIMATION_BYTES = 40_000_000


def animation_frame_times(design: ViewDesign, frames: int = MAX_ANIMATION_FRAMES) -> np.ndarray:
    """Times (0 → 1) of an animation's frames: one per motion sample when there are at most
    ``frames`` samples, else ``frames`` evenly spaced times; phase boundaries are always frames
    (the recording pauses on them)."""
    ts = np.asarray(design.times, float)
    if len(ts) > frames:
        ts = np.linspace(float(ts[0]), float(ts[-1]), max(int(frames), 2))
    ts = np.union1d(ts, [t for t in design.phase_times if ts[0] < t < ts[-1]])
    return ts


def animation_html(view: ViewPlan, k: int = 0, frames: int = MAX_ANIMATION_FRAMES,
                   seconds: float = PLAY_SECONDS, pause: float = 0.6) -> tuple[str, int]:
    """A self-contained HTML page (viser's scene serializer; its own play button and scrubber)
    that plays design ``k``'s motion — the scene of :class:`SheetScene`, with a caption — ``seconds``
    long plus ``pause`` seconds held at the start, on every phase boundary and at the end.
    Returns ``(html, number of frames)``; large sheets record fewer frames (at most
    :data:`ANIMATION_BYTES` of frame data, at least 10 frames).

    The page shows its first frame as it is from the start: lights and camera are set before any
    node is added, and the first recorded state is the flat sheet at t = 0. Recording needs a
    viser server of its own (the app's one draws per browser): a temporary one on a free
    loopback port, stopped before returning.
    """
    import viser

    d = view.designs[k]
    sheet = view.sheet
    geom = SheetGeometry(sheet)
    per_frame = 36 * sheet.num_faces + 48 * sheet.num_edges  # tile vertices + two copies of every segment
    frames = max(10, min(int(frames), ANIMATION_BYTES // per_frame))
    ts = animation_frame_times(d, frames)
    boundaries = set(float(x) for x in d.phase_times)

    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        scene = server.scene
        scene.set_up_direction("+z")
        configure_lighting(scene)  # the lights the colours are computed for, set before any node
        ser = server.get_scene_serializer()
        sc = SheetScene(scene, view, k, geom, d.angles_at(float(ts[0])), actuators=False)
        position, look_at = sc.camera(aspect=1.0)
        server.initial_camera.up_direction = (0.0, 0.0, 1.0)
        server.initial_camera.position = position
        server.initial_camera.look_at = look_at
        n = max(view.nx, view.ny)

        def caption(t: float) -> str:
            p = d.phase_at(t)
            return f"{d.name} · phase {p + 1} of {len(d.boundaries) - 1} · t = {t:.2f}"

        label = scene.add_label(f"{sc.root}/title", caption(float(ts[0])), position=(view.nx / 2, -0.1 * n, 0.0))
        step = seconds / max(len(ts) - 1, 1)
        ser.insert_sleep(pause)
        for i, t in enumerate(ts[1:], start=1):
            sc.update(d.angles_at(float(t)))
            label.text = caption(float(t))
            ser.insert_sleep(step + (pause if float(t) in boundaries or i == len(ts) - 1 else 0.0))
        html = ser.as_html()
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
    return html, len(ts)
