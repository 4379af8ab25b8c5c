"""What the routers share: planner adapters, error responses, download headers (docs/design.md §5)."""

from __future__ import annotations

import re
from importlib import metadata
from urllib.parse import quote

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


def content_disposition(kind: str, filename: str) -> str:
    """A ``Content-Disposition`` header value for any file name (RFC 6266 / RFC 5987).

    An ASCII name is sent as ``filename="…"`` (quotes and backslashes escaped), exactly as
    before; any other name adds ``filename*=UTF-8''…`` (percent-encoded) beside an ASCII
    fallback, so a header is always Latin-1 encodable and never a 500.
    """
    clean = "".join(c for c in filename if c >= " " and c != "\x7f")
    ascii_name = clean.encode("ascii", "replace").decode("ascii").replace("?", "_")
    ascii_name = ascii_name.replace("\\", "\\\\").replace('"', '\\"')
    out = f'{kind}; filename="{ascii_name}"'
    if clean != ascii_name or not clean.isascii():
        out += f"; filename*=UTF-8''{quote(clean, safe='')}"
    return out
