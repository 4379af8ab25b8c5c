"""The web app: REST API over the planner, the browser page, and the 3-D viewer (docs/design.md §5).

``create_app(data_dir, viewer=None)`` builds the FastAPI app (OpenAPI at ``/docs``); ``serve``
runs it under uvicorn together with the viser viewer in one process and stops both on Ctrl-C /
SIGTERM. The app adapts and never computes geometry: uploads are read and validated by
``planner.formats`` and ``planner.folded_state``, plans are run by ``planner.pipeline`` in the
worker pool of :mod:`app.jobs`, everything is persisted by :mod:`app.store`.

Every user error becomes a 4xx with ``{"detail": "what and where"}``: a
:class:`~planner.errors.SelffoldError` (400 for an unreadable file, 422 for a design or plan the
planner refuses), a request that fails validation (422, the field named), an unknown id (404),
an oversize upload (413). Nothing is stored from a refused upload.
"""

from __future__ import annotations

import json
import logging
import mimetypes
import re
import signal
import threading
from contextlib import asynccontextmanager
from importlib import metadata
from pathlib import Path
from typing import Callable

from fastapi import FastAPI, File, HTTPException, Request, UploadFile
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, RedirectResponse, Response
from fastapi.staticfiles import StaticFiles

from planner.errors import FormatError, SelffoldError

from . import models
from .jobs import DEFAULT_PLAN_FN, JobRunner, read_design
from .store import Store

log = logging.getLogger("selffold.server")

#: Largest accepted upload (bytes), the planner's own file limit (planner.formats.MAX_FILE_BYTES).
MAX_UPLOAD_BYTES = 5 * 1024 * 1024
#: Largest sheet side the web app plans on (the planner itself accepts up to MAX_SIDE).
MAX_WEB_SIDE = 128

STATIC_DIR = Path(__file__).resolve().parent.parent / "static"


def _version() -> str:
    try:
        return metadata.version("selffold")
    except metadata.PackageNotFoundError:
        return "0"


# ------------------------------------------------------------------ planner adapters
def _samples_module():
    try:
        from planner import samples
    except ImportError:
        return None
    return samples


def _design_json_bytes(design) -> bytes:
    from planner.formats.design_json import write_design_json

    out = write_design_json(design)
    return out.encode() if isinstance(out, str) else bytes(out)


def _validate(design) -> models.Validation:
    """Fold the design; a design whose vertices do not close is refused (DesignError)."""
    from planner.folded_state import validate_closure

    state = validate_closure(design)
    a = design.fold_angles
    return models.Validation(
        valid=True, creases=int((a != 0).sum()), mountains=int((a < 0).sum()), valleys=int((a > 0).sum()),
        max_closure=state.max_closure,
    )


def _read_design(data: bytes, filename: str):
    design = read_design(data, filename)
    s = design.sheet
    if max(s.nx, s.ny) > MAX_WEB_SIDE:
        raise SelffoldError(
            f"sheet {s.nx}×{s.ny} is larger than the web app's limit of {MAX_WEB_SIDE}×{MAX_WEB_SIDE}", filename
        )
    return design


def _safe_name(name: str) -> str:
    """A design name as a file-name part (letters, digits, ``-``, ``_``)."""
    out = re.sub(r"[^A-Za-z0-9_-]+", "-", name).strip("-")
    return out or "design"


def _design_out(rec, include_design: bool = False) -> dict:
    doc = json.loads(rec.design_json)
    out = models.DesignOut(
        id=rec.id, name=rec.name, filename=rec.filename, sheet=models.SheetSize(nx=rec.nx, ny=rec.ny),
        validation=models.Validation(**rec.validation), created=rec.created, description=doc.get("description", ""),
    ).model_dump()
    if include_design:
        out["design"] = doc  # the canonical selffold.design/1 document
    return out


# ------------------------------------------------------------------------ the app
def create_app(data_dir: str | Path, viewer=None, *, jobs_mode: str = "process", workers: int = 2,
               plan_fn: str | Callable = DEFAULT_PLAN_FN) -> FastAPI:
    """The FastAPI app on the database in ``data_dir`` (created if missing).

    ``viewer`` is an :class:`app.viewer.Viewer` (started and stopped with the app) or None.
    ``jobs_mode``/``workers``/``plan_fn`` configure the planning pool (:class:`app.jobs.JobRunner`).
    """
    data_dir = Path(data_dir)
    store = Store(data_dir / "selffold.db")
    runner = JobRunner(store, workers=workers, mode=jobs_mode, plan_fn=plan_fn)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        if viewer is not None:
            viewer.start(store)
            runner.on_done.append(viewer.plan_finished)
        resumed = runner.resume()
        if resumed:
            log.info("re-running %d unfinished plan(s)", len(resumed))
        try:
            yield
        finally:
            runner.shutdown()
            if viewer is not None:
                viewer.stop()
            store.close()

    app = FastAPI(
        title="selffold",
        version=_version(),
        description="Plan one self-folding sheet that folds into several origami designs "
        "(An, Benbernou, Demaine & Rus, Robotica 2011).",
        lifespan=lifespan,
    )
    app.state.store, app.state.jobs, app.state.viewer = store, runner, viewer

    # ------------------------------------------------------------- error handlers
    @app.exception_handler(SelffoldError)
    async def _selffold_error(request: Request, exc: SelffoldError):
        return JSONResponse({"detail": str(exc)}, status_code=400 if isinstance(exc, FormatError) else 422)

    @app.exception_handler(RequestValidationError)
    async def _validation_error(request: Request, exc: RequestValidationError):
        parts = []
        for err in exc.errors():
            loc = ".".join(str(x) for x in err.get("loc", ()) if x != "body") or "request"
            parts.append(f"{loc}: {err.get('msg', 'invalid')}")
        return JSONResponse({"detail": "; ".join(parts) or "invalid request"}, status_code=422)

    @app.middleware("http")
    async def _limit_upload(request: Request, call_next):
        # Refuse an oversize body before multipart parsing spools it to disk.
        if request.method == "POST" and request.url.path == "/api/designs":
            n = request.headers.get("content-length")
            if n is not None and n.isdigit() and int(n) > MAX_UPLOAD_BYTES + 64 * 1024:
                return JSONResponse(
                    {"detail": f"upload of {int(n)} bytes is larger than the limit of {MAX_UPLOAD_BYTES} bytes"},
                    status_code=413,
                )
        return await call_next(request)

    # --------------------------------------------------------------------- health
    @app.get("/api/health", response_model=models.Health, tags=["meta"])
    def health():
        try:
            import planner.pipeline  # noqa: F401

            ok = True
        except ImportError:
            ok = False
        return models.Health(status="ok", version=_version(), planner=ok,
                             viewer=viewer.url if viewer is not None and viewer.running else None)

    @app.get("/api/viewer", tags=["meta"])
    def viewer_info():
        """Where the 3-D viewer listens (the page builds its iframe URL from the port)."""
        if viewer is None or not viewer.running:
            return {"running": False, "port": None, "url": None}
        return {"running": True, "port": viewer.port, "url": viewer.url}

    # -------------------------------------------------------------------- samples
    @app.get("/api/samples", response_model=list[models.SampleOut], tags=["samples"])
    def list_samples():
        mod = _samples_module()
        if mod is None:
            return []
        out = []
        for name in mod.sample_names():
            d = mod.load_sample(name)
            out.append(models.SampleOut(name=name, description=d.description,
                                        sheet=models.SheetSize(nx=d.sheet.nx, ny=d.sheet.ny),
                                        creases=int((d.fold_angles != 0).sum())))
        return out

    @app.get("/api/samples/{name}", tags=["samples"])
    def get_sample(name: str):
        """A sample's canonical ``selffold.design/1`` JSON."""
        mod = _samples_module()
        if mod is None or name not in mod.sample_names():
            raise HTTPException(404, f"sample {name!r} not found")
        return json.loads(_design_json_bytes(mod.load_sample(name)))

    # -------------------------------------------------------------------- designs
    @app.post("/api/designs", status_code=201, tags=["designs"])
    async def upload_design(file: UploadFile = File(..., description="a design: JSON, FOLD or SVG")):
        name = Path(file.filename or "upload").name or "upload"
        data = await file.read(MAX_UPLOAD_BYTES + 1)
        if len(data) > MAX_UPLOAD_BYTES:
            raise HTTPException(413, f"{name}: upload is larger than the limit of {MAX_UPLOAD_BYTES} bytes")
        if not data.strip():
            raise HTTPException(400, f"{name}: the file is empty")
        design = _read_design(data, name)
        validation = _validate(design)
        canonical = _design_json_bytes(design)
        rec = store.add_design(design.name, name, design.sheet.nx, design.sheet.ny, data, canonical,
                               validation.model_dump())
        return _design_out(rec, include_design=True)

    @app.get("/api/designs", tags=["designs"])
    def list_designs():
        return [_design_out(r) for r in store.list_designs()]

    @app.get("/api/designs/{design_id}", tags=["designs"])
    def get_design(design_id: str):
        rec = store.get_design(design_id)
        if rec is None:
            raise HTTPException(404, f"design {design_id!r} not found")
        return _design_out(rec, include_design=True)

    @app.get("/api/designs/{design_id}/source", tags=["designs"])
    def get_design_source(design_id: str):
        """The uploaded file, byte for byte."""
        rec = store.get_design(design_id)
        if rec is None:
            raise HTTPException(404, f"design {design_id!r} not found")
        return Response(rec.source, media_type=mimetypes.guess_type(rec.filename)[0] or "application/octet-stream",
                        headers={"Content-Disposition": f'attachment; filename="{rec.filename}"'})

    @app.delete("/api/designs/{design_id}", status_code=204, tags=["designs"])
    def delete_design(design_id: str):
        if not store.delete_design(design_id):
            raise HTTPException(404, f"design {design_id!r} not found")
        return Response(status_code=204)

    # ---------------------------------------------------------------------- plans
    def _resolve_design(ref: str) -> dict:
        rec = store.get_design(ref)
        if rec is not None:
            return {"ref": ref, "name": rec.name, "json": rec.design_json.decode()}
        mod = _samples_module()
        if mod is not None and ref in mod.sample_names():
            d = mod.load_sample(ref)
            return {"ref": ref, "name": d.name, "json": _design_json_bytes(d).decode()}
        raise HTTPException(404, f"designs: {ref!r} is neither an uploaded design id nor a sample name")

    @app.post("/api/plans", status_code=202, response_model=models.PlanCreated, tags=["plans"])
    def create_plan(req: models.PlanRequest):
        resolved = [_resolve_design(ref) for ref in req.designs]
        request = req.model_dump()
        request["resolved"] = resolved
        rec = store.add_plan(request)
        runner.submit(rec.id)
        return models.PlanCreated(id=rec.id, status=rec.status)

    def _plan_or_404(plan_id: str):
        rec = store.get_plan(plan_id)
        if rec is None:
            raise HTTPException(404, f"plan {plan_id!r} not found")
        return rec

    def _plan_out(rec) -> models.PlanOut:
        request = {k: v for k, v in rec.request.items() if k != "resolved"}
        request["names"] = [d["name"] for d in rec.request.get("resolved", [])]
        return models.PlanOut(id=rec.id, status=rec.status, progress=rec.progress, stage=rec.stage,
                              metrics=rec.metrics, report=rec.report, error=rec.error, request=request,
                              created=rec.created, finished=rec.finished, files=rec.files)

    @app.get("/api/plans", response_model=list[models.PlanOut], tags=["plans"])
    def list_plans():
        return [_plan_out(r) for r in store.list_plans()]

    @app.get("/api/plans/{plan_id}", response_model=models.PlanOut, tags=["plans"])
    def get_plan(plan_id: str):
        return _plan_out(_plan_or_404(plan_id))

    @app.get("/api/plans/{plan_id}/files", response_model=list[models.FileOut], tags=["plans"])
    def list_plan_files(plan_id: str):
        _plan_or_404(plan_id)
        return [models.FileOut(name=n, size=s, url=f"/api/plans/{plan_id}/files/{n}")
                for n, s in store.plan_files(plan_id).items()]

    @app.get("/api/plans/{plan_id}/files/{name}", tags=["plans"])
    def get_plan_file(plan_id: str, name: str):
        rec = _plan_or_404(plan_id)
        data = store.plan_file(plan_id, name)
        if data is None:
            why = "" if rec.status == "done" else f" (the plan is {rec.status})"
            raise HTTPException(404, f"plan {plan_id}: no file {name!r}{why}")
        media = {".fold": "application/json", ".stl": "model/stl", ".glb": "model/gltf-binary",
                 ".csv": "text/csv", ".svg": "image/svg+xml", ".json": "application/json"}.get(
            Path(name).suffix.lower(), mimetypes.guess_type(name)[0] or "application/octet-stream")
        return Response(data, media_type=media, headers={"Content-Disposition": f'inline; filename="{name}"'})

    @app.get("/api/plans/{plan_id}/view", tags=["plans"])
    def get_plan_view(plan_id: str, samples: int = 200):
        """The plan as the viewer shows it: per design, each crease's fold angle over time and the
        phase boundaries (the paper's Fig. 8), decimated to about ``samples`` time samples."""
        from .viewer import ViewPlan

        rec = _plan_or_404(plan_id)
        blob = store.plan_view(plan_id)
        if blob is None:
            raise HTTPException(404, f"plan {plan_id}: no viewer data (the plan is {rec.status})")
        return ViewPlan.from_bytes(blob).summary(max(2, min(int(samples), 2000)))

    animations: dict[tuple[str, int], tuple[str, bytes]] = {}
    animations_lock = threading.Lock()

    @app.get("/api/plans/{plan_id}/animation/{design}", tags=["plans"],
             response_class=Response, responses={200: {"content": {"text/html": {}}}})
    def get_plan_animation(plan_id: str, design: str):
        """A self-contained HTML page that plays one design's motion (its own play button and
        scrubber; nothing fetched from elsewhere), ``design`` given by name or index in the plan.
        Downloaded as ``animation-<design>.html``."""
        from .viewer import ViewPlan, animation_html

        rec = _plan_or_404(plan_id)
        blob = store.plan_view(plan_id)
        if blob is None:
            raise HTTPException(404, f"plan {plan_id}: no motion to animate (the plan is {rec.status})")
        view = ViewPlan.from_bytes(blob)
        names = [d.name for d in view.designs]
        if design in names:
            k = names.index(design)
        elif design.isdigit() and int(design) < len(names):
            k = int(design)
        else:
            raise HTTPException(404, f"plan {plan_id}: no design {design!r} (it has {', '.join(names)})")
        with animations_lock:
            hit = animations.get((plan_id, k))
        if hit is None:
            html, _ = animation_html(view, k)
            hit = (f"animation-{_safe_name(names[k])}.html", html.encode())
            with animations_lock:
                while len(animations) >= 8:
                    animations.pop(next(iter(animations)))
                animations[(plan_id, k)] = hit
        filename, data = hit
        return Response(data, media_type="text/html",
                        headers={"Content-Disposition": f'attachment; filename="{filename}"'})

    # --------------------------------------------------------------------- static
    if STATIC_DIR.is_dir():
        app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")

        @app.get("/", include_in_schema=False)
        def index():
            return Response((STATIC_DIR / "index.html").read_bytes(), media_type="text/html")
    else:
        @app.get("/", include_in_schema=False)
        def index():
            return RedirectResponse("/docs")

    return app


def serve(host: str = "127.0.0.1", port: int = 8000, viewer_port: int = 8080, data_dir: str | Path | None = None,
          workers: int = 2) -> None:
    """Run the API and page (uvicorn) and the viser viewer in this process until Ctrl-C / SIGTERM.

    Binds 127.0.0.1 by default; prints the one URL to open. uvicorn handles both signals and runs
    the app's shutdown, which stops the planning workers and the viewer.
    """
    import uvicorn

    from .viewer import Viewer

    if data_dir is None:
        from platformdirs import user_data_dir

        data_dir = user_data_dir("selffold")
    shown = "127.0.0.1" if host in ("0.0.0.0", "::", "") else host
    viewer = Viewer(host=host, port=viewer_port)
    app = create_app(data_dir, viewer, workers=workers)

    class Server(uvicorn.Server):
        async def startup(self, sockets=None):
            await super().startup(sockets)
            if self.started:  # listening: now the URL works
                print(f"selffold: open http://{shown}:{port}/", flush=True)

    # uvicorn shuts down gracefully on SIGINT/SIGTERM, then re-raises the signal to the handler
    # that was installed before it; make that a quiet, successful exit.
    def _stop(signum, frame):
        raise _Stopped(signum)

    previous = {sig: signal.signal(sig, _stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        Server(uvicorn.Config(app, host=host, port=port, log_level="warning", lifespan="on")).run()
    except (_Stopped, KeyboardInterrupt):
        pass
    finally:
        for sig, h in previous.items():
            signal.signal(sig, h)
    print("selffold: stopped", flush=True)


class _Stopped(Exception):
    """A stop signal that arrived (again) after uvicorn's graceful shutdown."""
