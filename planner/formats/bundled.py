"""The bundled sample designs, ``samples/<name>.json``: their names, root tiles and loader.

Public as :mod:`planner.samples`; it lives in the formats package because loading a sample is
reading a ``selffold.design/1`` file, and :func:`planner.formats.load_design` resolves sample
names through it (the formats package never imports :mod:`planner.samples`, which depends on it
one-way). Each sample is folded from one root tile that stays flat and face up;
:data:`SAMPLE_ROOTS` names it by sheet square and tile (0 or 1 within the square, as
``Sheet.faces_vertices`` numbers them) for a file that does not carry its ``"root"``
(docs/design.md §4).
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache
from pathlib import Path

from ..design import Design
from ..errors import FormatError
from .design_json import read_design_json

#: The repository's ``samples/`` folder.
SAMPLES_DIR = Path(__file__).resolve().parents[2] / "samples"

#: Root tile of each sample as (square i, square j, tile k): tile 2 (i ny + j) + k stays flat.
SAMPLE_ROOTS: dict[str, tuple[int, int, int]] = {
    "tray": (1, 1, 0),
    "tray8": (3, 3, 0),
    "cup": (3, 3, 0),
    "table": (3, 3, 0),
    "boat": (3, 3, 0),
    "bench": (2, 4, 0),
    "airplane": (1, 7, 0),
    "elephant": (2, 3, 0),
}


def sample_names() -> list[str]:
    """Names of the bundled samples (the ``samples/*.json`` files), sorted."""
    return sorted(p.stem for p in SAMPLES_DIR.glob("*.json"))


def load_sample(name: str) -> Design:
    """The sample design ``name``, with its root tile set (see :data:`SAMPLE_ROOTS`).

    Raises :class:`FormatError` naming the samples when there is no such sample.
    """
    names = sample_names()
    if name not in names:
        raise FormatError(f"no sample named {name!r}; the samples are: {', '.join(names)}", "samples")
    return _load(name, (SAMPLES_DIR / f"{name}.json").stat().st_mtime_ns)


@lru_cache(maxsize=32)
def _load(name: str, _mtime: int) -> Design:
    path = SAMPLES_DIR / f"{name}.json"
    design = read_design_json(path.read_text(encoding="utf-8"), str(path))
    root = SAMPLE_ROOTS.get(name)
    if design.root is not None or root is None:
        return design
    return dataclasses.replace(design, root=root_tile(design.sheet, root))


def root_tile(sheet, root: tuple[int, int, int]) -> int:
    """Tile index of ``(square i, square j, tile k)`` on ``sheet``."""
    i, j, k = root
    return 2 * (i * sheet.ny + j) + k
