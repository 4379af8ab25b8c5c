"""Planning jobs: run ``planner.pipeline.plan`` outside the request, several at once.

A plan is submitted by id; a worker (a separate process by default, so planning neither blocks
the API nor the viewer on the GIL, and a crash cannot take the server down) opens the database
itself, marks the plan ``running``, reports ``(stage, fraction)`` progress into its row, and
writes the files, metrics, viewer data and ``done`` in one transaction at the end. A user error
(:class:`~planner.errors.SelffoldError`) fails the plan with its message; anything else fails it
with the exception named (a bug, logged with its traceback). A worker process that dies fails
its plan and the pool is rebuilt. Plans interrupted by a server stop are re-queued at startup
(:meth:`Store.recover`).
"""

from __future__ import annotations

import importlib
import logging
import multiprocessing
import threading
import time
import traceback
from concurrent.futures import Executor, Future, ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Callable

from planner.formats import read_design_bytes

from .store import Store

log = logging.getLogger("selffold.jobs")

#: The pipeline function (``module:function``) the workers call.
DEFAULT_PLAN_FN = "planner.pipeline:plan"


def _resolve(plan_fn: str | Callable) -> Callable:
    if callable(plan_fn):
        return plan_fn
    module, _, name = plan_fn.partition(":")
    return getattr(importlib.import_module(module), name)


def read_design(data: bytes, filename: str):
    """A design from file bytes via ``planner.formats`` (JSON, FOLD or SVG by file name)."""
    return read_design_bytes(data, filename)


def load_request_designs(request: dict) -> list:
    """The request's designs as planner Designs (resolved to canonical JSON at submission)."""
    return [read_design(d["json"].encode(), f"{d['name']}.json") for d in request["resolved"]]


def run_plan_job(db_path: str, plan_id: str, plan_fn: str | Callable = DEFAULT_PLAN_FN) -> str:
    """Run one queued plan to ``done`` or ``failed``; returns the final status.

    Runs in a worker process (or thread). Progress is written on every new stage and at most ~10 times a second within one.
    """
    from planner.errors import SelffoldError

    from .viewer import view_plan_bytes

    store = Store(db_path)
    try:
        if not store.start_plan(plan_id):
            return "skipped"
        rec = store.get_plan(plan_id)
        req = rec.request
        last = [0.0, None, 0.0]

        def progress(stage: str, fraction: float) -> None:
            # Shown progress never goes back (stages may report their own sub-fractions);
            # a new stage is always written; within a stage at most ~10 updates a second.
            fraction = max(float(fraction), last[2])
            now = time.monotonic()
            if stage != last[1] or now - last[0] >= 0.1 or fraction >= 1.0:
                last[0], last[1], last[2] = now, stage, fraction
                store.set_progress(plan_id, stage, fraction)

        try:
            designs = load_request_designs(req)
            progress("loading designs", 0.0)
            plan = _resolve(plan_fn)(
                designs, model=req["model"], objective=req["objective"], epsilon=float(req["epsilon"]),
                progress=progress,
            )
            progress("writing files", 0.98)
            files = plan.files()
            view = view_plan_bytes(plan)
            report = getattr(plan, "report", None)
            if report is not None and not isinstance(report, dict):
                report = {"text": str(report)}
            store.finish_plan(plan_id, dict(plan.metrics), report, files, view)
            return "done"
        except SelffoldError as e:
            store.fail_plan(plan_id, str(e))
            return "failed"
        except Exception as e:  # a bug in a planner stage: fail the plan, keep the traceback in the log
            log.error("plan %s failed:\n%s", plan_id, traceback.format_exc())
            store.fail_plan(plan_id, f"internal error in the planner: {type(e).__name__}: {e}")
            return "failed"
    finally:
        store.close()


class JobRunner:
    """A pool of plan workers fed by plan id.

    ``mode="process"`` (default) uses spawned processes; ``"thread"`` runs in threads of this
    process (tests, or a callable ``plan_fn`` that cannot be imported by name). ``on_done`` is
    called with the plan id whenever a plan leaves the pool (done, failed or crashed).
    """

    def __init__(self, store: Store, workers: int = 2, mode: str = "process",
                 plan_fn: str | Callable = DEFAULT_PLAN_FN):
        if mode not in ("process", "thread"):
            raise ValueError(f"unknown job mode {mode!r}")
        if mode == "process" and not isinstance(plan_fn, str):
            raise ValueError("process workers need plan_fn as 'module:function'")
        self.store, self.workers, self.mode, self.plan_fn = store, workers, mode, plan_fn
        self._lock = threading.Lock()
        self._executor: Executor | None = None
        self._futures: dict[str, Future] = {}
        self._closed = False
        self.on_done: list[Callable[[str], None]] = []

    def _pool(self) -> Executor:
        if self._executor is None:
            if self.mode == "process":
                self._executor = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"))
            else:
                self._executor = ThreadPoolExecutor(self.workers, thread_name_prefix="selffold-plan")
        return self._executor

    def submit(self, plan_id: str) -> None:
        with self._lock:
            if self._closed:
                return
            fut = self._pool().submit(run_plan_job, str(self.store.path), plan_id, self.plan_fn)
            self._futures[plan_id] = fut
        fut.add_done_callback(lambda f, pid=plan_id: self._finished(pid, f))

    def resume(self) -> list[str]:
        """Re-queue plans a previous server left unfinished and run them."""
        ids = self.store.recover()
        for pid in ids:
            self.submit(pid)
        return ids

    def _finished(self, plan_id: str, fut: Future) -> None:
        with self._lock:
            self._futures.pop(plan_id, None)
        if fut.cancelled():
            return  # shutting down: the plan stays queued/running and is recovered next start
        exc = fut.exception()
        if exc is not None:
            rec = self.store.get_plan(plan_id)
            if rec is not None and rec.status in ("queued", "running") and not self._closed:
                why = "the worker process died" if isinstance(exc, BrokenProcessPool) else f"{type(exc).__name__}: {exc}"
                self.store.fail_plan(plan_id, f"internal error: {why}")
            if isinstance(exc, BrokenProcessPool):
                self._rebuild()
        for cb in list(self.on_done):
            try:
                cb(plan_id)
            except Exception:
                log.exception("on_done callback failed")

    def _rebuild(self) -> None:
        """A dead worker breaks the whole process pool: start a new one and resubmit the rest."""
        with self._lock:
            if self._closed or self._executor is None:
                return
            old, self._executor = self._executor, None
            pending = list(self._futures)
            self._futures.clear()
        old.shutdown(wait=False, cancel_futures=True)
        for pid in pending:
            rec = self.store.get_plan(pid)
            if rec is not None and rec.status == "running":
                self.store.fail_plan(pid, "internal error: the worker process died")
            elif rec is not None and rec.status == "queued":
                self.submit(pid)

    def active(self) -> list[str]:
        with self._lock:
            return list(self._futures)

    def wait(self, plan_id: str, timeout: float | None = None) -> None:
        """Block until the plan has left the pool (tests)."""
        with self._lock:
            fut = self._futures.get(plan_id)
        if fut is not None:
            try:
                fut.result(timeout)
            except Exception:
                pass

    def shutdown(self) -> None:
        """Stop at once: running plans are abandoned (still ``running``, re-run on next start)."""
        with self._lock:
            self._closed = True
            ex, self._executor = self._executor, None
        if ex is None:
            return
        procs = list(getattr(ex, "_processes", {}).values()) if isinstance(ex, ProcessPoolExecutor) else []
        ex.shutdown(wait=False, cancel_futures=True)
        for p in procs:  # ProcessPoolExecutor has no public kill; a half-done plan is recovered later
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=5)
