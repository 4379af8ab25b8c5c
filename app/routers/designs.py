"""``/api/designs``: upload a design (JSON, FOLD or SVG), list, read, download and delete it.

An upload is read by ``planner.formats`` and folded by ``planner.folded_state``; a design the
planner refuses is a 4xx and nothing is stored (docs/design.md §5).
"""

from __future__ import annotations

import json
import mimetypes
from pathlib import Path

from fastapi import APIRouter, File, HTTPException, Response, UploadFile

from planner.errors import SelffoldError
from planner.folded_state import validate_closure

from .. import models
from ..deps import DesignDep, StoreDep
from ..jobs import read_design
from .common import ERRORS, design_json_bytes

#: Largest accepted upload (bytes), the planner's own file limit (planner.formats.MAX_FILE_BYTES).
MAX_UPLOAD_BYTES = 5 * 1024 * 1024
#: Largest sheet side the web app plans on (the planner itself accepts up to MAX_SIDE).
MAX_WEB_SIDE = 128

router = APIRouter(prefix="/api/designs", tags=["designs"], responses={422: ERRORS[422]})


def validate(design) -> models.Validation:
    """Fold the design; a design whose vertices do not close is refused (DesignError)."""
    state = validate_closure(design)
    a = design.fold_angles
    return models.Validation(
        valid=True, creases=int((a != 0).sum()), mountains=int((a < 0).sum()), valleys=int((a > 0).sum()),
        max_closure=state.max_closure,
    )


def read_upload(data: bytes, filename: str):
    design = read_design(data, filename)
    s = design.sheet
    if max(s.nx, s.ny) > MAX_WEB_SIDE:
        raise SelffoldError(
            f"sheet {s.nx}×{s.ny} is larger than the web app's limit of {MAX_WEB_SIDE}×{MAX_WEB_SIDE}", filename
        )
    return design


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
    name = Path(file.filename or "upload").name or "upload"
    data = await file.read(MAX_UPLOAD_BYTES + 1)
    if len(data) > MAX_UPLOAD_BYTES:
        raise HTTPException(413, f"{name}: upload is larger than the limit of {MAX_UPLOAD_BYTES} bytes")
    if not data.strip():
        raise HTTPException(400, f"{name}: the file is empty")
    design = read_upload(data, name)
    validation = validate(design)
    canonical = design_json_bytes(design)
    rec = store.add_design(design.name, name, design.sheet.nx, design.sheet.ny, data, canonical,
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
                    headers={"Content-Disposition": f'attachment; filename="{rec.filename}"'})


@router.delete("/{design_id}", status_code=204, response_class=Response, response_model=None,
               responses={404: ERRORS[404]})
def delete_design(design_id: str, store: StoreDep):
    if not store.delete_design(design_id):
        raise HTTPException(404, f"design {design_id!r} not found")
    return Response(status_code=204)
