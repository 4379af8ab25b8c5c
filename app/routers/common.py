"""What the routers share: planner adapters, error responses, download headers (docs/design.md §5)."""

from __future__ import annotations

import re
from importlib import metadata

from planner import samples as _samples
from planner.formats.design_json import write_design_json

from .. import models

#: The error answers every route may give, for the OpenAPI document.
ERRORS = {status: {"model": models.ErrorOut} for status in (400, 404, 413, 422)}


def version() -> str:
    try:
        return metadata.version("selffold")
    except metadata.PackageNotFoundError:
        return "0"


def sample_names() -> list[str]:
    return list(_samples.sample_names())


def load_sample(name: str):
    return _samples.load_sample(name)


def design_json_bytes(design) -> bytes:
    out = write_design_json(design)
    return out.encode() if isinstance(out, str) else bytes(out)


def safe_name(name: str) -> str:
    """A design name as a file-name part (letters, digits, ``-``, ``_``)."""
    out = re.sub(r"[^A-Za-z0-9_-]+", "-", name).strip("-")
    return out or "design"
