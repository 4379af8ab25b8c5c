"""File names made from design names (docs/design.md §4).

One rule for every file written for a design (``motion-<stem>.fold``, ``<stem>.stl``,
``crease-<stem>.svg`` …), so whoever lists or links those files builds the same names.
"""

from __future__ import annotations

import re


def file_stem(name: str) -> str:
    """A design name made safe as a file name: runs of characters other than ASCII letters,
    digits, ``_``, ``.`` and ``-`` become ``_``; leading and trailing ``.``/``_`` go; empty
    gives ``"design"``."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "design"


def design_files(name: str) -> dict[str, str]:
    """The files a plan writes for the design called ``name``, by kind: its rigid folding
    ``motion`` and simulated ``execution`` (FOLD animations), its folded shape as ``stl`` and
    ``glb``, and its ``crease`` pattern drawing."""
    stem = file_stem(name)
    return {
        "motion": f"motion-{stem}.fold",
        "execution": f"execution-{stem}.fold",
        "stl": f"{stem}.stl",
        "glb": f"{stem}.glb",
        "crease": f"crease-{stem}.svg",
    }
