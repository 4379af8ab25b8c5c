"""File formats, one module each (docs/design.md §4): design JSON, FOLD, SVG, ORIPA, meshes.

Beside them, the FOLD and SVG readers share :mod:`.grid_fit` (drawings onto a box-pleat grid),
FOLD's :mod:`.unfold` lays folded forms flat, :mod:`.names` makes file names from designs, and
:mod:`.bundled` reads the bundled samples (public as :mod:`planner.samples`).

``read_design_bytes`` reads any supported design file (by extension, else by content);
``load_design`` takes what a user types: a file path or a sample name.
"""

from __future__ import annotations

import os
from pathlib import PurePath

from .. import limits
from ..design import Design
from ..errors import FormatError
from . import bundled
from .design_json import read_design_json, write_design_json
from .fold import import_fold, read_fold, read_fold_frames, read_motion_fold, write_fold, write_motion_fold
from .oripa import read_cp, read_opx, write_cp
from .svg import read_svg, write_svg

#: Largest design file accepted (bytes): :data:`planner.limits.MAX_UPLOAD_BYTES`.
MAX_FILE_BYTES = limits.MAX_UPLOAD_BYTES

_READERS = {".json": read_design_json, ".fold": read_fold, ".svg": read_svg, ".cp": read_cp, ".opx": read_opx}

__all__ = [
    "MAX_FILE_BYTES",
    "import_fold",
    "load_design",
    "read_design_bytes",
    "read_design_json",
    "read_fold",
    "read_fold_frames",
    "read_motion_fold",
    "read_cp",
    "read_opx",
    "read_svg",
    "write_design_json",
    "write_fold",
    "write_motion_fold",
    "write_cp",
    "write_svg",
]


def _sniff(text: str, filename: str):
    head = text.lstrip("\ufeff \t\r\n")[:4096]
    if head.startswith("<"):
        return read_opx if "oripa." in head else read_svg
    if head.startswith("{"):
        if '"selffold.design/' in head or '"schema"' in head:
            return read_design_json
        return read_fold
    raise FormatError("unrecognised file: expected a design .json, a .fold or an .svg", filename)


def read_design_bytes(data: bytes, filename: str) -> Design:
    """Read a design file's bytes: ``.json`` (selffold.design/1), ``.fold`` or ``.svg``.

    Other names are recognised by content. Files over :data:`MAX_FILE_BYTES` and bytes that are
    not UTF-8 are refused with :class:`FormatError` naming the file.
    """
    name = PurePath(filename).name or filename
    if len(data) > MAX_FILE_BYTES:
        raise FormatError(f"file is {len(data) / 2**20:.1f} MB, larger than the {MAX_FILE_BYTES // 2**20} MB limit", name)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise FormatError(f"not UTF-8 text (byte {e.start}: {data[e.start:e.start + 1]!r})", name) from None
    suffix = PurePath(filename).suffix.lower()
    reader = _READERS.get(suffix) or _sniff(text, name)
    if reader is read_design_json and suffix == ".json" and _sniff(text, name) is read_fold:
        reader = read_fold  # a FOLD document saved as .json
    return reader(text, name)


def load_design(ref: str) -> Design:
    """A design from a path to a file, or from the name of a bundled sample.

    Raises :class:`FormatError` for a missing file, or an unknown name (listing the samples).
    """
    if os.path.isfile(ref):
        size = os.path.getsize(ref)
        if size > MAX_FILE_BYTES:
            raise FormatError(f"file is {size / 2**20:.1f} MB, larger than the {MAX_FILE_BYTES // 2**20} MB limit", ref)
        with open(ref, "rb") as f:
            return read_design_bytes(f.read(), ref)
    looks_like_path = os.sep in ref or "/" in ref or PurePath(ref).suffix.lower() in _READERS
    if not looks_like_path:
        names = bundled.sample_names()
        if ref in names:
            return bundled.load_sample(ref)
        raise FormatError(f"no such file or sample; the samples are: {', '.join(names)}", ref)
    if os.path.isdir(ref):
        raise FormatError("is a directory, not a design file", ref)
    raise FormatError("no such file", ref)
