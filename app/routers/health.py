"""``/api/health`` and ``/api/viewer``: is the service up, and where is the 3-D viewer."""

from __future__ import annotations

import importlib.util
from typing import Annotated

from fastapi import APIRouter, Depends

from planner import limits

from .. import models
from ..deps import StoreDep, get_viewer
from .common import version

router = APIRouter(prefix="/api", tags=["meta"])


@router.get("/health", response_model=models.Health)
async def health(viewer: Annotated[object, Depends(get_viewer)], store: StoreDep):
    """Is the service up; its limits (planner.limits) and how large its database has grown."""
    ok = importlib.util.find_spec("planner.pipeline") is not None
    size = store.size_bytes()
    warnings = []
    if size > limits.STORE_WARN_BYTES:
        warnings.append(f"the database takes {size / 2**20:.0f} MB, more than {limits.STORE_WARN_BYTES / 2**20:.0f} MB: "
                        "delete old designs or start with a fresh --data directory")
    return models.Health(status="ok", version=version(), planner=ok,
                         viewer=viewer.url if viewer is not None and viewer.running else None,
                         limits=models.Limits(**limits.as_dict()), store_bytes=size, warnings=warnings)


@router.get("/viewer", response_model=models.ViewerInfo)
def viewer_info(viewer: Annotated[object, Depends(get_viewer)]):
    """Where the 3-D viewer listens (the page builds its iframe URL from the port)."""
    if viewer is None or not viewer.running:
        return models.ViewerInfo(running=False)
    return models.ViewerInfo(running=True, port=viewer.port, url=viewer.url)
