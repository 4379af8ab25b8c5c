"""``/api/designs``: upload a design (JSON, FOLD or SVG), list, read, download and delete it.

An upload is read by ``planner.formats`` and folded by ``planner.folded_state`` in a worker
thread, never on the event loop, and within a time limit; a design the planner refuses is a 4xx
and nothing is stored. Warnings (creases off the actuator angles, tiles that cross) come back
with the accepted design. Every bound is in :mod:`planner.limits` (docs/design.md §5).
"""

from __future__ import annotations

import json
import mimetypes
import unicodedata
from pathlib import PurePosixPath, PureWindowsPath

import anyio
import numpy as np
from fastapi import APIRouter, File, HTTPException, Response, UploadFile

from planner import limits
from planner.collision import penetrating_pairs
from planner.design import ACTUATOR_ANGLES
from planner.errors import SelffoldError
from planner.folded_state import validate_closure

from .. import models
from ..deps import DesignDep, StoreDep
from ..jobs import read_design
from .common import ERRORS, content_disposition, design_json_bytes

router = APIRouter(prefix="/api/designs", tags=["designs"], responses={422: ERRORS[422]})

#: Uploads parsed at once; the others wait (each one holds a thread and a share of the GIL).
UPLOAD_PARALLELISM = 2
_limiter: anyio.CapacityLimiter | None = None


def _upload_limiter() -> anyio.CapacityLimiter:
    global _limiter
    if _limiter is None:
        _limiter = anyio.CapacityLimiter(UPLOAD_PARALLELISM)
    return _limiter


def warnings_of(design, state) -> list[str]:
    """What ``selffold validate`` warns about an accepted design, one line each."""
    out = []
    creases = np.asarray(design.creases)
    angles = design.fold_angles[creases]
    off = [int(e) for e, a in zip(creases, angles) if not np.isclose(a, ACTUATOR_ANGLES).any()]
    if off:
        e = off[0]
        out.append(f"{len(off)} crease{'s' if len(off) > 1 else ''} not at 0/±90/±180°, e.g. "
                   f"{design.sheet.edge_label(e)} at {design.fold_angles[e]:g}°: the discrete plan rounds "
                   f"{'them' if len(off) > 1 else 'it'} to the nearest actuator angle")
    if getattr(state, "is_valid", True):
        pairs = penetrating_pairs(design.sheet, state.faces_coords)
        if len(pairs):
            f, g = (int(x) for x in pairs[0])
            out.append(f"the folded state is not physical: {len(pairs)} pair{'s' if len(pairs) > 1 else ''} of "
                       f"tiles cross, e.g. tiles {f} and {g}")
    return out


def validate(design) -> models.Validation:
    """Fold the design; a design whose vertices do not close is refused (DesignError)."""
    state = validate_closure(design)
    a = design.fold_angles
    return models.Validation(
        valid=True, creases=int((a != 0).sum()), mountains=int((a < 0).sum()), valleys=int((a > 0).sum()),
        max_closure=state.max_closure, messages=warnings_of(design, state),
    )


def read_upload(data: bytes, filename: str):
    """The design in an upload, within the web app's limits (sheet side, name length)."""
    design = read_design(data, filename)
    s = design.sheet
    side = limits.MAX_WEB_SIDE
    if max(s.nx, s.ny) > side:
        raise SelffoldError(f"sheet {s.nx}×{s.ny} is larger than the web app's limit of {side}×{side}", filename)
    if len(design.name) > limits.MAX_NAME_CHARS:
        raise SelffoldError(f"the design's name is {len(design.name)} characters long, longer than the limit of "
                            f"{limits.MAX_NAME_CHARS}", filename)
    return design


def check_upload(data: bytes, filename: str):
    """Parse, bound and fold an upload: ``(design, validation, canonical JSON)``. CPU-bound."""
    design = read_upload(data, filename)
    validation = validate(design)
    return design, validation, design_json_bytes(design)


def upload_name(raw: str | None) -> str:
    """The base name of an uploaded file (no directories, no control characters), checked."""
    name = PureWindowsPath(PurePosixPath(raw or "").name).name
    name = "".join(c for c in name if unicodedata.category(c)[0] != "C").strip()
    if not name:
        raise HTTPException(422, "file: the upload has no file name; send the design as a file named "
                                 "like design.json, design.fold or design.svg")
    if len(name) > limits.MAX_FILENAME_CHARS:
        raise HTTPException(422, f"file: the file name is {len(name)} characters long, longer than the limit "
                                 f"of {limits.MAX_FILENAME_CHARS}")
    return name


def design_out(rec, include_design: bool = False) -> dict:
    doc = json.loads(rec.design_json)
    out = models.DesignOut(
        id=rec.id, name=rec.name, filename=rec.filename, sheet=models.SheetSize(nx=rec.nx, ny=rec.ny),
        validation=models.Validation(**rec.validation), created=rec.created, description=doc.get("description", ""),
    ).model_dump()
    if include_design:
        out["design"] = doc  # the canonical selffold.design/1 document
    return out


@router.post("", status_code=201, response_model=models.DesignDetail,
             responses={400: ERRORS[400], 413: ERRORS[413]})
async def upload_design(store: StoreDep,
                        file: UploadFile = File(..., description="a design: JSON, FOLD or SVG")):
    name = upload_name(file.filename)
    cap = limits.MAX_UPLOAD_BYTES
    data = await file.read(cap + 1)
    if len(data) > cap:
        raise HTTPException(413, f"{name}: upload is larger than the limit of {cap} bytes")
    if not data.strip():
        raise HTTPException(400, f"{name}: the file is empty")
    seconds = limits.MAX_UPLOAD_SECONDS
    try:
        with anyio.fail_after(seconds):
            design, validation, canonical = await anyio.to_thread.run_sync(
                check_upload, data, name, limiter=_upload_limiter(), abandon_on_cancel=True)
    except TimeoutError:
        raise HTTPException(422, f"{name}: reading and checking the design took longer than the limit of "
                                 f"{seconds:g} s") from None
    rec = await anyio.to_thread.run_sync(
        store.add_design, design.name, name, design.sheet.nx, design.sheet.ny, data, canonical,
        validation.model_dump())
    return design_out(rec, include_design=True)


@router.get("", response_model=list[models.DesignOut])
def list_designs(store: StoreDep):
    return [design_out(r) for r in store.list_designs()]


@router.get("/{design_id}", response_model=models.DesignDetail, responses={404: ERRORS[404]})
def get_design(rec: DesignDep):
    return design_out(rec, include_design=True)


@router.get("/{design_id}/source", response_class=Response, response_model=None,
            responses={404: ERRORS[404], 200: {"description": "the uploaded file, byte for byte",
                                               "content": {"application/json": {}, "image/svg+xml": {},
                                                           "application/octet-stream": {}}}})
def get_design_source(rec: DesignDep):
    """The uploaded file, byte for byte."""
    return Response(rec.source, media_type=mimetypes.guess_type(rec.filename)[0] or "application/octet-stream",
                    headers={"Content-Disposition": content_disposition("attachment", rec.filename)})


@router.delete("/{design_id}", status_code=204, response_class=Response, response_model=None,
               responses={404: ERRORS[404]})
def delete_design(design_id: str, store: StoreDep):
    if not store.delete_design(design_id):
        raise HTTPException(404, f"design {design_id!r} not found")
    return Response(status_code=204)
