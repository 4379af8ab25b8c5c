"""User-supplied folding motions: read, validate, and use in place of the computed plan (docs/design.md §3.2).

Two formats are accepted.

**FOLD** (``*.fold``): ``file_frames`` after the crease pattern, each with its own
``edges_foldAngle`` or 3-D ``vertices_coords`` (read by
:func:`planner.formats.fold.read_fold_frames`; at ±180° the sign comes from
``edges_assignment``). Frame times come from ``selffold:time`` / ``frame_time`` when every frame
has one, else they are spread evenly. The file's grid may be the design's or a coarser one that
the design refines by an integer factor.

**CSV** (``*.csv``), one row per frame::

    # comments and blank lines are ignored
    time,(1,1)-(3,1),(3,1)-(3,3),1 3 3 3
    0,0,0,0
    0.5,45,45,45
    1,90,90,90

The header is ``time`` then one column per crease, named by its lattice endpoints as
``(i0,j0)-(i1,j1)`` (the commas inside the parentheses do not split columns; quoting is allowed)
or ``i0 j0 i1 j1``. A long straight crease stands for all the unit hinges on it. Cells are fold
angles in degrees (valley > 0, docs/design.md §2); hinges not listed stay at 0. Times must increase.

Validation (:func:`validate_motion`), in this order, each failure a one-line error naming the
frame (file frame index, or CSV line) and the vertex, hinge or tiles:

1. every angle lies in [−180°, 180°];
2. every frame is on the constraint manifold: its largest vertex closure ``‖Π Rot − I‖_F`` is at
   most ``closure_tol`` (default :data:`USER_CLOSURE_TOL` = 1e-4: what angles written with three
   decimals reach, and coordinates rounded to 1e-6). Each frame is then *polished* by Newton
   steps on its folded hinges to ≤ 1e-10 (moving no angle by more than 1e-3°), so the resulting
   :class:`Motion` closes as tightly as a computed one; angles within :data:`SNAP_DEG` of 0 or
   ±180° are first taken as exactly there (rounding noise on a flat or folded-flat hinge would
   otherwise leave stacked layers a hair apart, in either order);
3. it starts flat (every angle within ``end_tol`` = 0.01° of 0) and ends at the design (every
   angle within 0.01°); both end frames are then set exactly;
4. consecutive frames further apart than ``max_gap`` degrees on some hinge are joined by
   interpolated frames, each projected back onto the manifold (refused when that fails);
5. the accepted motion itself, closure recomputed from its angles (never taken from the input):
   every sample within ±180°, closing to at most :data:`MOTION_CLOSURE_TOL` = 1e-9 at every
   vertex, and consecutive samples at most :data:`MAX_STEP` degrees apart on every hinge (the
   step limit of a computed motion, ``planner.continuous.MAX_FRAME_DEG``);
6. no tiles pass through each other anywhere
   (:func:`planner.collision.motion_penetration`, including the layer order of flat stacks).

The same :func:`validate_motion` checks a motion file (:func:`read_motion`, :func:`load_motion`:
the command line and the web app) and a :class:`Motion` handed to
:func:`planner.pipeline.plan` (docs/design.md §3.2, §5). A motion file is bounded in bytes
(``planner.limits.MAX_MOTION_BYTES``, above a design file's: a FOLD animation carries every
frame's coordinates) and in fold angles (``MAX_MOTION_VALUES``,
:func:`planner.formats.fold.check_motion_size`). :func:`motion_bytes` / :func:`motion_arrays`
store an accepted motion's samples compactly (the web app keeps them with the design).
"""

from __future__ import annotations

import io
import math
import os
import re
import stat
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from . import limits
from .collision import motion_penetration, tile_label
from .continuous import CORRECTOR_TOL, MAX_FRAME_DEG, _Flow, closure_error, sheet_linkage
from .design import Design, unit_hinges
from .errors import DesignError, FormatError, PlanningError
from .formats.fold import check_motion_size, read_fold_frames
from .motion import Motion
from .sheet import Sheet


#: Default largest closure residual accepted in a user frame before polishing: angles rounded to
#: 1e-3° (three decimals, 1.7e-5 rad) leave a vertex of up to 8 hinges off by about 1e-4 at most;
#: a 5° error is off by about 1e-1. Polishing then moves no angle by more than 1e-3°.
USER_CLOSURE_TOL = 1e-4
#: Tiles of a user motion count as touching, not crossing, within this distance (sheet units): angles
#: written with three decimals tilt layers folded together by different hinges ~1e-5 against each other
#: (a stacked hull wall reads as two layers crossing at TOL = 1e-7); a crossing that shallow is far
#: below any sheet's thickness. Computed motions keep planner.collision.TOL.
USER_CONTACT_TOL = 1e-5
#: How close (degrees) the first frame must be to flat and the last to the design.
END_TOL = 0.01
#: Largest per-hinge change (degrees) between consecutive frames before frames are inserted.
MAX_GAP = 2.0
#: Largest per-hinge change (degrees) between consecutive frames that is joined at all. Keyframes
#: may be far apart (flat, then 180°), but a jump beyond 180° changes sign between two folded
#: states — a sign typo or a ±180° wrap (178° then −180°) — and joining it would invent a swing
#: through flat that the file never describes.
MAX_JOIN = 180.0
#: Largest vertex closure residual of the accepted motion, recomputed (docs/design.md §2).
MOTION_CLOSURE_TOL = 1e-9
#: Step limit: largest per-hinge change (degrees) between consecutive samples of the accepted motion.
MAX_STEP = MAX_FRAME_DEG
#: Largest closure residual accepted before polishing in a FOLD frame whose angles are measured
#: from its 3-D coordinates. ``selffold motion`` writes coordinates rounded to 1e-6 lattice units
#: (``planner.formats.fold.COORD_DECIMALS``), which fixes each angle to about 1e-4° (2e-6 rad), so
#: a vertex of up to 8 hinges is off by at most about 3e-5; coordinates other tools round to 1e-4
#: leave it off by up to ~3e-4; a 5° error is off by about 1e-1.
COORD_CLOSURE_TOL = 1e-3
#: Angles within this many degrees of 0 or ±180 are taken as exactly there before polishing (the
#: rounding of three decimals; ten times the 1e-4° rounded coordinates fix an angle to): polishing
#: the rounding noise of a flat hinge at a near-flat vertex is ill-conditioned and would move the
#: folded hinges by far more than the input is off, and left unsnapped it leaves stacked layers a
#: hair apart in either order. Refused snaps fall back to the raw angles.
SNAP_DEG = 1e-3
#: The same two limits (snap, and the most polishing may move a hinge, degrees) for a frame read
#: from coordinates alone: coordinates rounded to 1e-4 (four decimals) fix an angle only to ~0.01°.
COORD_SNAP_DEG = 0.02
COORD_POLISH_DEG = 0.05


def _deg(v: float) -> str:
    """An angle for a message: ``:g``, unless that rounds a value beyond ±180° to ±180 (then every digit)."""
    s = f"{v:g}"
    if abs(v) > 180.0 and abs(float(s)) <= 180.0:
        s = repr(float(v))
    return s


def _unit_times(t: np.ndarray) -> np.ndarray:
    """Increasing finite times mapped onto [0, 1] (first exactly 0, last exactly 1) without
    overflow: times beyond ±8e307 are halved first (exact), so no difference exceeds the
    largest float."""
    h = t * 0.5 if max(abs(t[0]), abs(t[-1])) > 8e307 else t
    return (h - h[0]) / (h[-1] - h[0])


def _split(line: str) -> list[str]:
    """Split a CSV line on commas outside parentheses and quotes."""
    out, cur, depth, quote = [], [], 0, None
    for ch in line:
        if quote:
            if ch == quote:
                quote = None
            else:
                cur.append(ch)
        elif ch in "\"'":
            quote = ch
        elif ch == "(":
            depth += 1
            cur.append(ch)
        elif ch == ")":
            depth -= 1
            cur.append(ch)
        elif ch == "," and depth == 0:
            out.append("".join(cur).strip())
            cur = []
        else:
            cur.append(ch)
    out.append("".join(cur).strip())
    return out


_PAREN = re.compile(r"^\(\s*(-?\d+)\s*,\s*(-?\d+)\s*\)\s*-\s*\(\s*(-?\d+)\s*,\s*(-?\d+)\s*\)$")
_SPACED = re.compile(r"^(-?\d+)\s+(-?\d+)\s+(-?\d+)\s+(-?\d+)$")


def _hinge_column(design: Design, name: str, where: str) -> list[int]:
    m = _PAREN.match(name) or _SPACED.match(name)
    if not m:
        raise FormatError(f"column {name!r} is not a hinge name like (1,1)-(3,1) or '1 1 3 1'", where)
    i0, j0, i1, j1 = (int(x) for x in m.groups())
    try:
        return unit_hinges(design.sheet, (i0, j0), (i1, j1), f"column {name}")
    except DesignError as e:
        raise FormatError(e.message, f"{where}: {e.where}") from None


def motion_from_csv(design: Design, text: str, filename: str = "<csv>", **options) -> Motion:
    """A validated :class:`Motion` from a CSV time × hinge table (format in the module doc)."""
    rows, header, header_line = [], None, 0
    for n, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        cells = _split(line)
        if header is None:
            header, header_line = cells, n
            continue
        rows.append((n, cells))
    if header is None:
        raise FormatError("empty CSV: expected a header 'time,<hinge>,…'", filename)
    if header[0].lower() != "time":
        sep = next((c for c in ";\t" if c in header[0]), None)
        hint = f" (columns must be separated by commas, not {'semicolons' if sep == ';' else 'tabs'})" if sep else ""
        raise FormatError(f"the first column must be 'time', got {header[0][:40]!r}{hint}",
                          f"{filename}: line {header_line}")
    cols = [_hinge_column(design, h, f"{filename}: line {header_line}") for h in header[1:]]
    seen: dict[int, str] = {}
    for name, hs in zip(header[1:], cols):
        for e in hs:
            if e in seen:
                raise FormatError(
                    f"{design.sheet.edge_label(e)} is in columns {seen[e]!r} and {name!r}",
                    f"{filename}: line {header_line}",
                )
            seen[e] = name
    if not rows:
        raise FormatError("the CSV has a header but no frames", filename)
    E = design.sheet.num_edges
    check_motion_size(len(rows), E, filename)
    times = np.zeros(len(rows))
    angles = np.zeros((len(rows), E))
    for r, (n, cells) in enumerate(rows):
        if len(cells) != len(header):
            raise FormatError(f"expected {len(header)} cells, got {len(cells)}", f"{filename}: line {n}")
        j = next((i for i, c in enumerate(cells) if not _is_float(c)), None)
        if j is not None:
            raise FormatError(f"column {header[j]!r}: cell {cells[j]!r} is not a number", f"{filename}: line {n}")
        vals = [float(c) for c in cells]
        if not all(math.isfinite(v) for v in vals):
            j = next(i for i, v in enumerate(vals) if not math.isfinite(v))
            raise FormatError(f"cells must be finite numbers: column {header[j]!r} is {cells[j]!r}",
                              f"{filename}: line {n}")
        times[r] = vals[0]
        for hs, v in zip(cols, vals[1:]):
            angles[r, hs] = v
    names = [f"{filename}: line {n}" for n, _ in rows]
    return validate_motion(design, times, angles, names=names, where=filename, **options)


def write_motion_csv(motion: Motion) -> str:
    """A motion as the CSV :func:`motion_from_csv` reads: ``time`` and one column of degrees per
    creased hinge (``(i0,j0)-(i1,j1)``), one row per sample, full precision (``repr``)."""
    sheet = motion.design.sheet
    hinges = np.union1d(motion.design.creases, np.flatnonzero((np.asarray(motion.fold_angles) != 0).any(axis=0)))
    head = ",".join(["time"] + [sheet.edge_label(int(e), prefix="") for e in hinges])
    rows = (",".join([repr(float(t))] + [repr(float(a)) for a in row])
            for t, row in zip(motion.times, np.asarray(motion.fold_angles)[:, hinges]))
    return head + "\n" + "\n".join(rows) + "\n"


def _is_float(s: str) -> bool:
    """A decimal number as CSV files write them (Python's float() also takes '1_0' for 10)."""
    if "_" in s:
        return False
    try:
        float(s)
        return True
    except ValueError:
        return False


def _coarsened(angles: np.ndarray, coarse: Sheet, s: int, where: str) -> np.ndarray:
    """Fold angles (T, E_fine) of ``coarse.refine(s)`` as angles of ``coarse``: each coarse hinge's
    ``s`` fine hinges must move together and every other fine hinge stay flat (a plan's motion is
    the design's refined onto the plan's common sheet)."""
    fine = coarse.refinement_edges(s)  # (E_coarse, s)
    A = np.nan_to_num(np.asarray(angles, float), nan=0.0)
    spread = np.abs(A[:, fine] - A[:, fine[:, :1]]).max(initial=0.0)
    inside = np.ones(A.shape[1], bool)
    inside[fine.ravel()] = False
    bent = np.abs(A[:, inside]).max(initial=0.0)
    if spread > 1e-6 or bent > 1e-6:
        raise FormatError(
            f"the motion is on the {coarse.nx * s}×{coarse.ny * s} grid, the design on {coarse.nx}×{coarse.ny}, and it "
            "bends hinges of that grid that the design's hinges do not cover (a plan's motion of a rotated or "
            "mirrored orientation? supply the design's own motion: selffold motion DESIGN -o FILE)",
            where,
        )
    out = A[:, fine[:, 0]]
    out[np.isnan(np.asarray(angles, float)[:, fine[:, 0]])] = np.nan
    return out


def motion_from_fold(design: Design, text: str, filename: str = "<fold>", **options) -> Motion:
    """A validated :class:`Motion` from a FOLD file's ``file_frames`` (module doc)."""
    ff = read_fold_frames(text, filename)
    frames = [f for f in ff.frames if f.fold_angles is not None]
    if not frames:
        raise FormatError("no frame after the crease pattern carries fold angles or 3-D coordinates", filename)
    times, angles = ff.motion_angles()
    src, dst = ff.design.sheet, design.sheet
    if src != dst:
        s = dst.nx // src.nx if src.nx else 0
        c = src.nx // dst.nx if dst.nx else 0
        if s >= 1 and src.refine(s) == dst:  # a coarser motion: every fine hinge of a coarse one follows it
            check_motion_size(len(angles), dst.num_edges, filename)
            fine = np.zeros((len(angles), dst.num_edges))
            fine[:, src.refinement_edges(s)] = angles[:, :, None]
            angles = fine
        elif c >= 2 and dst.refine(c) == src:  # a finer one (a plan's motion on its common sheet)
            angles = _coarsened(angles, dst, c, filename)
        else:
            raise FormatError(
                f"the motion is on a {src.nx}×{src.ny} sheet, the design on {dst.nx}×{dst.ny}", filename
            )
    names = [f"{filename}: frame {f.index}" for f in frames]
    bad = np.argwhere(np.isnan(angles))
    if len(bad):
        k, e = bad[0]
        raise FormatError(f"the fold angle of {dst.edge_label(e)} cannot be told from the coordinates", names[k])
    coords = [f.angles_from == "coordinates" for f in frames]
    return validate_motion(design, times, angles, names=names, where=filename, from_coordinates=coords, **options)


def validate_motion(
    design: Design,
    times,
    fold_angles,
    *,
    names: list[str] | None = None,
    where: str = "motion",
    closure_tol: float = USER_CLOSURE_TOL,
    end_tol: float = END_TOL,
    max_gap: float = MAX_GAP,
    check_penetration: bool = True,
    from_coordinates=None,
) -> Motion:
    """Check a motion ``fold_angles`` (T, E) degrees at ``times`` (T,) and return it as a Motion.

    See the module docstring for the checks and the tolerances. ``from_coordinates`` (T,) bools
    marks frames whose angles were measured from rounded 3-D coordinates (a FOLD frame without
    ``edges_foldAngle``): they are allowed :data:`COORD_CLOSURE_TOL` before polishing, and their
    angles within :data:`SNAP_DEG` of 0 or ±180 are snapped there first. Raises
    :class:`FormatError` for malformed data and :class:`PlanningError` for a motion that is
    not a valid rigid folding motion to ``design``.
    """
    kw = dict(names=names, where=where, closure_tol=closure_tol, end_tol=end_tol, max_gap=max_gap,
              check_penetration=check_penetration, from_coordinates=from_coordinates)
    # multithreaded BLAS on the polishing's small systems is 10× slower on a busy machine
    with threadpool_limits(limits=1, user_api="blas"):
        return _validate_motion(design, times, fold_angles, **kw)


def _validate_motion(design: Design, times, fold_angles, *, names, where, closure_tol, end_tol, max_gap,
                     check_penetration, from_coordinates) -> Motion:
    sheet = design.sheet
    A = np.array(fold_angles, dtype=float)
    t = np.array(times, dtype=float)
    T = len(A)
    names = names or [f"{where}: frame {k}" for k in range(T)]
    if A.ndim != 2 or A.shape[1] != sheet.num_edges or len(t) != T:
        raise FormatError(f"expected (T, {sheet.num_edges}) angles and T times", where)
    if T < 2:
        raise FormatError("a motion needs at least two frames (flat and the design)", where)
    if not np.isfinite(t).all():
        k = int(np.argmax(~np.isfinite(t)))
        raise FormatError(f"time {float(t[k])} is not a finite number", names[k])
    if not np.isfinite(A).all():
        k, e = np.argwhere(~np.isfinite(A))[0]
        raise FormatError(f"the angle of {sheet.edge_label(e)} is {float(A[k, e])}, not a finite number", names[k])
    stuck = t[1:] <= t[:-1]  # compared, not subtracted: huge finite times must not overflow
    if stuck.any():
        k = int(np.argmax(stuck)) + 1
        raise FormatError(f"time {t[k]:g} does not increase", names[k])
    t = _unit_times(t)
    if not np.isfinite(t).all() or (t[1:] <= t[:-1]).any():
        raise FormatError("the frame times cannot be scaled onto [0, 1]: two become equal (times too close "
                          "together for their span)", where)
    over = np.abs(A) > 180.0 + SNAP_DEG  # beyond by rounding noise is at ±180° (as is short of it)
    if over.any():
        k, e = np.argwhere(over)[0]
        raise PlanningError(f"{sheet.edge_label(e)} is at {_deg(A[k, e])}°, beyond ±180°", names[k])
    A = np.clip(A, -180.0, 180.0)
    coord = np.zeros(T, bool) if from_coordinates is None else np.asarray(from_coordinates, bool).reshape(T)
    tols = np.where(coord, max(closure_tol, COORD_CLOSURE_TOL), closure_tol)
    A[:, ~sheet.edges_is_hinge] = 0.0
    link = sheet_linkage(sheet)
    moving = np.flatnonzero(np.abs(A).max(axis=0) > 0)
    flow = _Flow(link, np.union1d(moving, design.creases), np.ones(sheet.num_edges), math.radians(max_gap))
    for k in range(T):
        rad = np.deg2rad(A[k])
        err = closure_error(link, rad)
        if len(err) and err.max() > tols[k]:
            v = int(np.argmax(err))
            raise PlanningError(
                f"frame is off the constraint manifold: vertex {link.vertex_names[v]} does not close "
                f"(residual {err.max():.3g} > {tols[k]:g})",
                names[k],
            )
        if len(err) and err.max() > CORRECTOR_TOL:
            # rounding noise on flat and folded-flat hinges: snapped first, else as read
            snap, limit = (COORD_SNAP_DEG, COORD_POLISH_DEG) if coord[k] else (SNAP_DEG, 1e-3)
            a = np.where(np.abs(A[k]) < snap, 0.0, A[k])
            a = np.where(np.abs(np.abs(a) - 180.0) < snap, np.copysign(180.0, a), a)
            starts = [a, A[k]]
            for a in starts:
                free = np.flatnonzero((np.abs(a) > 0) & (np.abs(a) < 180.0))
                fixed = flow.correct(np.deg2rad(a), free)
                if fixed is not None and np.degrees(np.abs(fixed - rad)).max() <= limit:
                    A[k] = np.degrees(fixed)
                    break
            else:
                v = int(np.argmax(err))
                raise PlanningError(
                    f"vertex {link.vertex_names[v]} is off by {err.max():.3g}, and no frame on the constraint manifold "
                    f"is within {limit:g}° of this one on every hinge (the precision its "
                    f"{'coordinates' if coord[k] else 'angles'} are read to)",
                    names[k],
                )
    if np.abs(A[0]).max() > end_tol:
        e = int(np.argmax(np.abs(A[0])))
        raise PlanningError(f"the motion does not start flat: {sheet.edge_label(e)} is at {A[0, e]:g}°", names[0])
    gap = np.abs(A[-1] - design.fold_angles)
    if gap.max() > end_tol:
        e = int(np.argmax(gap))
        raise PlanningError(
            f"the motion does not end at the design: {sheet.edge_label(e)} is at {A[-1, e]:g}°, "
            f"the design has {design.fold_angles[e]:g}°",
            names[-1],
        )
    A[0] = 0.0
    A[-1] = design.fold_angles
    # Join frames that are far apart with interpolated frames projected onto the manifold.
    jump = np.abs(np.diff(A, axis=0))
    if len(jump) and jump.max() > MAX_JOIN:
        k = int(np.flatnonzero(jump.max(axis=1) > MAX_JOIN)[0])  # the first such jump in the file
        e = int(np.argmax(jump[k]))
        raise PlanningError(
            f"{sheet.edge_label(e)} jumps {jump[k, e]:g}° from the frame before ({A[k, e]:g}° to {A[k + 1, e]:g}°); "
            f"frames more than {MAX_JOIN:g}° apart on a hinge are not joined (a sign typo, or a wrap past ±180°?)",
            names[k + 1],
        )
    steps = np.ceil(jump.max(axis=1, initial=0.0) / max_gap).astype(np.int64)
    check_motion_size(T, sheet.num_edges, where, inserted=int(np.maximum(steps - 1, 0).sum()))
    out_A, out_t, out_src = [A[0]], [t[0]], [0]
    for k in range(1, T):
        n = int(steps[k - 1])
        for s in range(1, n):
            a = A[k - 1] + (A[k] - A[k - 1]) * (s / n)
            free = np.flatnonzero((np.abs(a) > 0) & (np.abs(a) < 180.0))
            fixed = flow.correct(np.deg2rad(a), free)
            if fixed is None or np.degrees(np.abs(fixed - np.deg2rad(a))).max() > max_gap:
                e = int(np.argmax(np.abs(A[k] - A[k - 1])))
                raise PlanningError(
                    f"frames {names[k - 1]!r} and {names[k]!r} are too far apart to join on the constraint manifold "
                    f"({sheet.edge_label(e)} moves {abs(A[k, e] - A[k - 1, e]):g}° between them)",
                    where,
                )
            out_A.append(np.degrees(fixed))
            out_t.append(t[k - 1] + (t[k] - t[k - 1]) * (s / n))
            out_src.append(k)
        out_A.append(A[k])
        out_t.append(t[k])
        out_src.append(k)
    A2, t2 = np.array(out_A), np.array(out_t)  # times on [0, 1] already (_unit_times)
    # The accepted motion itself: its own angles, its closure recomputed, its steps bounded.
    over = np.abs(A2) > 180.0 + 1e-9
    if over.any():
        k, e = np.argwhere(over)[0]
        raise PlanningError(f"{sheet.edge_label(e)} reaches {_deg(A2[k, e])}° on the manifold, beyond ±180°",
                            names[out_src[k]])
    errs = [closure_error(link, np.deg2rad(a)) for a in A2]
    closure = np.array([e.max(initial=0.0) for e in errs])
    if len(closure) and closure.max() > MOTION_CLOSURE_TOL:
        k = int(np.argmax(closure))
        v = int(np.argmax(errs[k]))
        raise PlanningError(
            f"vertex {link.vertex_names[v]} does not close (residual {closure[k]:.3g} > {MOTION_CLOSURE_TOL:g})",
            names[out_src[k]],
        )
    step = np.abs(np.diff(A2, axis=0))
    if step.size and step.max() > MAX_STEP + 1e-9:
        k, e = np.unravel_index(int(np.argmax(step)), step.shape)
        raise PlanningError(
            f"{sheet.edge_label(e)} moves {step[k, e]:.3g}° in one step, more than the step limit of {MAX_STEP:g}°",
            names[out_src[k + 1]],
        )
    info = {"strategy": "user-supplied", "user_motion": True, "source": where, "frames": T, "samples": len(A2),
            "max_closure": float(closure.max(initial=0.0)), "max_step_deg": float(step.max(initial=0.0))}
    motion = Motion(design, t2, A2, closure, info)
    if check_penetration:
        pen = motion_penetration(motion, tol=USER_CONTACT_TOL)
        if pen is not None:
            a, b = pen.pair
            raise PlanningError(
                f"{tile_label(sheet, a)} and {tile_label(sheet, b)} pass through each other", names[out_src[pen.sample]]
            )
    return motion


# ------------------------------------------------------------------ motion files
MOTION_SUFFIXES = (".fold", ".csv")


def read_motion(design: Design, data: bytes | str, filename: str = "motion", **options) -> Motion:
    """A validated :class:`Motion` from a motion file's contents: FOLD (``.fold``, also
    ``.json``) or CSV (``.csv``, also ``.txt``) by the file's extension, else by its first
    character (``{`` is FOLD). At most ``planner.limits.MAX_MOTION_BYTES``.
    ``options`` go to :func:`validate_motion`."""
    cap = limits.MAX_MOTION_BYTES
    if len(data) > cap:
        raise FormatError(f"the motion file is {len(data)} bytes, larger than the limit of {cap} bytes", filename)
    if isinstance(data, (bytes, bytearray, memoryview)):
        try:
            text = bytes(data).decode("utf-8-sig")
        except UnicodeDecodeError as e:
            raise FormatError(f"not UTF-8 text (byte {e.start}): a motion is a FOLD (.fold) or CSV (.csv) file",
                              filename) from None
    else:
        text = data
    if not text.strip():
        raise FormatError("the motion file is empty", filename)
    if re.match(r'\s*\{\s*"schema"\s*:\s*"selffold\.design/', text):
        raise FormatError("this is a design file (selffold.design/1), not a motion: a motion is a FOLD animation "
                          "(as 'selffold motion' writes it) or a CSV of time and angles", filename)
    ext = os.path.splitext(filename)[1].lower()
    if ext in (".fold", ".json") or (ext not in (".csv", ".txt") and text.lstrip().startswith("{")):
        return motion_from_fold(design, text, filename, **options)
    if ext in (".csv", ".txt") or ext == "":
        return motion_from_csv(design, text, filename, **options)
    raise FormatError(f"unknown motion format {ext}: use a FOLD animation (.fold) or a CSV of time and angles (.csv)",
                      filename)


def load_motion(design: Design, path: str | os.PathLike, **options) -> Motion:
    """:func:`read_motion` of a file on disk: a regular file's size is checked before it is read,
    and at most ``MAX_MOTION_BYTES + 1`` bytes are ever read, so a device or pipe (``/dev/zero``,
    whose size reads as 0) is refused as oversized, not read without bound."""
    p = Path(path)
    cap = limits.MAX_MOTION_BYTES
    try:
        st = p.stat()
        if stat.S_ISREG(st.st_mode) and st.st_size > cap:
            raise FormatError(f"the motion file is {st.st_size} bytes, larger than the limit of {cap} bytes", str(p))
        with p.open("rb") as fh:
            data = fh.read(cap + 1)
    except OSError as e:
        raise FormatError(f"cannot read: {e.strerror or e}", str(p)) from None
    if len(data) > cap:
        raise FormatError(f"the motion file is more than {cap} bytes, larger than the limit of {cap} bytes", str(p))
    return read_motion(design, data, p.name, **options)


def motion_bytes(motion: Motion) -> bytes:
    """An accepted motion's samples, compact and exact (compressed ``.npz``: sheet, times, and
    the angles of the hinges that move). Read back with :func:`motion_arrays`."""
    edges = motion.creases
    buf = io.BytesIO()
    np.savez_compressed(buf, sheet=np.array([motion.design.sheet.nx, motion.design.sheet.ny]),
                        times=np.asarray(motion.times, dtype=float), edges=edges.astype(np.int64),
                        angles=np.asarray(motion.fold_angles[:, edges], dtype=float))
    return buf.getvalue()


def motion_arrays(design: Design, data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """``(times (T,), fold_angles (T, E))`` stored by :func:`motion_bytes`, on ``design``'s sheet.

    Not validated: a :class:`Motion` built from them is checked by :func:`validate_motion`
    (``planner.pipeline.plan`` does so for every motion it is given)."""
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            nx, ny = (int(x) for x in z["sheet"])
            times, edges, angles = z["times"], z["edges"], z["angles"]
    except Exception as e:  # noqa: BLE001 - any damage to the stored blob is one format error
        raise FormatError(f"the stored motion cannot be read ({type(e).__name__})", design.name) from None
    sheet = design.sheet
    if (nx, ny) != (sheet.nx, sheet.ny):
        raise FormatError(f"the stored motion is on a {nx}×{ny} sheet, the design on {sheet.nx}×{sheet.ny}",
                          design.name)
    A = np.zeros((len(times), sheet.num_edges))
    A[:, edges] = angles
    return np.asarray(times, dtype=float), A
