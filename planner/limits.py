"""Every limit of the product in one place (docs/design.md §5).

The planner, the command line and the web app read their bounds from here, so that a limit is
stated once and every refusal quotes the same number. Limits of the web app that an operator may
want to change are read from the environment at import time (``SELFFOLD_<NAME>``); the others are
properties of the method or of the file formats.
"""

from __future__ import annotations

import os


def _env_int(name: str, default: int) -> int:
    raw = os.environ.get(f"SELFFOLD_{name}")
    if raw is None or not raw.strip():
        return default
    try:
        value = int(raw)
    except ValueError:
        raise ValueError(f"SELFFOLD_{name}={raw!r} is not a whole number") from None
    if value <= 0:
        raise ValueError(f"SELFFOLD_{name}={raw!r} must be positive")
    return value


def _env_float(name: str, default: float) -> float:
    raw = os.environ.get(f"SELFFOLD_{name}")
    if raw is None or not raw.strip():
        return default
    try:
        value = float(raw)
    except ValueError:
        raise ValueError(f"SELFFOLD_{name}={raw!r} is not a number") from None
    if not value > 0 or value == float("inf"):
        raise ValueError(f"SELFFOLD_{name}={raw!r} must be a positive finite number")
    return value


# ------------------------------------------------------------------ the method
#: ε (degrees) must stay below half the 90° between actuator angles: a step function within ε of
#: its samples then never mistakes one actuator angle for the next. Exclusive bound.
MAX_EPSILON = 45.0

# ------------------------------------------------------------------ the formats
#: Largest design file read (bytes), by the command line and by uploads alike.
MAX_UPLOAD_BYTES = 5 * 1024 * 1024
#: Largest motion file read (bytes, ``SELFFOLD_MAX_MOTION_BYTES``): larger than a design file, since
#: a FOLD animation carries every frame's coordinates (``selffold motion`` writes about 10 MB for a
#: thousand frames of a 16 × 16 sheet, and a motion it writes must read back).
MAX_MOTION_BYTES = _env_int("MAX_MOTION_BYTES", 64 * 1024 * 1024)
#: Most fold angles a motion may hold: frames (with those inserted between frames far apart) ×
#: the sheet's edges (``SELFFOLD_MAX_MOTION_VALUES``; 25 M are 200 MB as float64). A few megabytes
#: of CSV can name a million frames of a long crease on a large sheet; this bounds what they
#: expand to. ``selffold motion`` writes about 0.9 M for a thousand frames of a 16 × 16 sheet.
MAX_MOTION_VALUES = _env_int("MAX_MOTION_VALUES", 25_000_000)
#: Longest design name (characters); file names of outputs are built from it.
MAX_NAME_CHARS = 200
#: Longest uploaded file name (characters).
MAX_FILENAME_CHARS = 255
#: Largest sheet side the planner accepts at all (the command line).
MAX_SHEET_SIDE = 256

# ------------------------------------------------------------------ the web app
#: Largest sheet side the web app plans on (``SELFFOLD_MAX_WEB_SIDE``).
MAX_WEB_SIDE = _env_int("MAX_WEB_SIDE", 64)
#: Most designs one plan may combine: the orientation search is exponential in their number.
MAX_PLAN_DESIGNS = 8
#: Wall-clock time one web plan may run before it fails with "time limit" (seconds,
#: ``SELFFOLD_PLAN_SECONDS``).
MAX_PLAN_SECONDS = _env_float("PLAN_SECONDS", 120.0)

#: Default seconds of the sampling fallback per design (CLI ``--time-limit``, API ``time_limit``).
SAMPLING_SECONDS = 30.0
#: Most seconds a user may give the sampling fallback per design.
MAX_SAMPLING_SECONDS = 3600.0
#: Largest total size of one plan's output files (bytes, ``SELFFOLD_MAX_PLAN_OUTPUT_BYTES``).
MAX_PLAN_OUTPUT_BYTES = _env_int("MAX_PLAN_OUTPUT_BYTES", 128 * 1024 * 1024)
#: Time one upload may take to be parsed and validated (seconds, ``SELFFOLD_UPLOAD_SECONDS``).
MAX_UPLOAD_SECONDS = _env_float("UPLOAD_SECONDS", 30.0)
#: Database size above which ``GET /api/health`` warns (bytes, ``SELFFOLD_STORE_WARN_BYTES``).
STORE_WARN_BYTES = _env_int("STORE_WARN_BYTES", 1024 * 1024 * 1024)


def as_dict() -> dict:
    """The web app's limits as shown by ``GET /api/health``."""
    return {
        "max_epsilon": MAX_EPSILON,
        "max_upload_bytes": MAX_UPLOAD_BYTES,
        "max_motion_bytes": MAX_MOTION_BYTES,
        "max_motion_values": MAX_MOTION_VALUES,
        "max_name_chars": MAX_NAME_CHARS,
        "max_filename_chars": MAX_FILENAME_CHARS,
        "max_sheet_side": MAX_WEB_SIDE,
        "max_plan_designs": MAX_PLAN_DESIGNS,
        "max_plan_seconds": MAX_PLAN_SECONDS,
        "max_plan_output_bytes": MAX_PLAN_OUTPUT_BYTES,
        "max_upload_seconds": MAX_UPLOAD_SECONDS,
        "store_warn_bytes": STORE_WARN_BYTES,
    }
