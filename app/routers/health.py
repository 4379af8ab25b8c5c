"""``/api/health`` and ``/api/viewer``: is the service up, and where is the 3-D viewer."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends

from .. import models
from ..deps import get_viewer
from .common import version

router = APIRouter(prefix="/api", tags=["meta"])


@router.get("/health", response_model=models.Health)
def health(viewer: Annotated[object, Depends(get_viewer)]):
    import importlib.util

    ok = importlib.util.find_spec("planner.pipeline") is not None
    return models.Health(status="ok", version=version(), planner=ok,
                         viewer=viewer.url if viewer is not None and viewer.running else None)


@router.get("/viewer", response_model=models.ViewerInfo)
def viewer_info(viewer: Annotated[object, Depends(get_viewer)]):
    """Where the 3-D viewer listens (the page builds its iframe URL from the port)."""
    if viewer is None or not viewer.running:
        return models.ViewerInfo(running=False)
    return models.ViewerInfo(running=True, port=viewer.port, url=viewer.url)
