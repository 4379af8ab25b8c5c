"""Planning jobs: run ``planner.pipeline.plan`` outside the request, several at once (docs/design.md §5).

A plan is submitted by id; a worker (a separate process by default, so planning neither blocks
the API nor the viewer on the GIL, and a crash cannot take the server down) opens the database
itself, marks the plan ``running`` under its server's owner token, plans the designs (with the
user-supplied motions stored with them, :func:`load_request_motions`), reports ``(stage, fraction)``
progress into its row, and writes the files, metrics, viewer data and ``done`` in one
transaction at the end — only if the plan is still running under that owner.

Failures say what happened in one line (``error``), the rest kept in ``error_detail``: a user
error (:class:`~planner.errors.SelffoldError`) with its message; a bug with the exception named
(its traceback in the detail and the log); the time limit, or an output larger than the limit
(:mod:`planner.limits`). A worker process that dies fails its plan and the pool is rebuilt.

A plan's heavy files are not stored when it finishes: what is stored is the plan itself in compact
form (:func:`plan_inputs_bytes`, a few hundred kB where its files take megabytes) and its light
files (:data:`STORED_FILES`); every other file is built on its first download from those inputs
with the writers :meth:`planner.pipeline.Plan.files` uses (:func:`plan_file_builders`,
:func:`build_plan_file`) — the same bytes — and kept while the plan's stored bytes stay within the
output limit.

Workers die with their server: each one watches its parent process and exits when it is gone
(``kill -9`` of the server included). A plan interrupted by a server stop is failed, "interrupted
— re-run it", never silently re-run (:meth:`Store.recover`).
"""

from __future__ import annotations

import base64
import importlib
import io
import logging
import lzma
import multiprocessing
import os
import pickle
import secrets
import threading
import time
import traceback
from concurrent.futures import Executor, Future, ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Callable

import numpy as np

from planner import limits
from planner.errors import SelffoldError
from planner.formats import read_design_bytes
from planner.motion import Motion
from planner.pipeline import Plan
from planner.user_motion import motion_arrays

from .store import INTERRUPTED, Store
from .view_model import ViewPlan, view_plan_bytes

log = logging.getLogger("selffold.jobs")

#: The pipeline function (``module:function``) the workers call.
DEFAULT_PLAN_FN = "planner.pipeline:plan"
#: Share of the progress bar the pipeline's own stages take; the rest is files and storing.
PIPELINE_SHARE = 0.9
#: Longest ``error`` line of a failed plan (the full text is in ``error_detail``).
MAX_ERROR_CHARS = 200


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


def load_request_motions(request: dict, designs: list) -> list | None:
    """The user-supplied motions stored with the request's designs, one per design (None where
    the planner plans one), or None when no design has one. Their closure is not taken from
    anywhere: ``planner.pipeline.plan`` validates every motion it is given (docs/design.md §3.2)."""
    out = []
    for entry, design in zip(request["resolved"], designs):
        stored = entry.get("motion")
        if stored is None:
            out.append(None)
            continue
        times, angles = motion_arrays(design, base64.b64decode(stored["npz"]))
        out.append(Motion(design, times, angles, np.full(len(times), np.nan), {"source": stored["filename"]}))
    return out if any(m is not None for m in out) else None


def view_bytes(plan, model: str) -> bytes:
    """The viewer data stored beside a plan: from a pipeline ``Plan``, or from the motions alone
    for a ``plan_fn`` whose result has no group plan (a stand-in pipeline)."""
    if hasattr(plan, "group_plan"):
        return view_plan_bytes(plan)
    return ViewPlan.from_motions(list(plan.motions), model=model).to_bytes()


def _size_text(n: int) -> str:
    """Bytes as a person reads them: "850 bytes", "48.8 kB", "128 MB"."""
    if n < 1024:
        return f"{n} bytes"
    if n < 2**20:
        return f"{n / 1024:.1f} kB"
    return f"{n / 2**20:.1f} MB".replace(".0 MB", " MB")


def short_error(text: str, limit: int = MAX_ERROR_CHARS) -> tuple[str, str | None]:
    """``(one line of at most limit characters, the full text if that line is not all of it)``."""
    text = str(text).strip()
    line = text.splitlines()[0].strip() if text else "unknown error"
    if len(line) > limit:
        line = line[: limit - 1].rstrip() + "…"
    return line, (None if line == text else text)


# ------------------------------------------------------- files built on first download
#: The files of a pipeline plan stored when it finishes (small, and read by the page at once);
#: the others are built on first download from the plan's stored inputs.
STORED_FILES = ("plan.json", "phases.csv", "bom.csv")
#: First line of a plan's stored inputs: the format, so that a later version knows what it reads.
INPUTS_FORMAT = b"selffold.plan-inputs/1 pickle+lzma\n"


def is_pipeline_plan(plan) -> bool:
    """A :class:`planner.pipeline.Plan` (whose heavy files can be built later from it), not a stand-in."""
    return isinstance(plan, Plan)


def plan_file_builders(plan) -> dict:
    """Every file of :meth:`planner.pipeline.Plan.files`, by name in the same order, as a function
    that builds that one file with the same writer (``tests/test_service.py`` checks the bytes)."""
    return plan.file_builders()


def plan_inputs_bytes(plan) -> bytes:
    """A pipeline plan in compact form: :data:`INPUTS_FORMAT`, then the plan pickled and
    compressed (its motions and executions as float arrays, its designs, groups and wiring)."""
    return INPUTS_FORMAT + lzma.compress(pickle.dumps(plan, protocol=5), preset=1)


class _PlanUnpickler(pickle.Unpickler):
    """Reads only what :func:`plan_inputs_bytes` writes: the planner's classes, numpy arrays and
    a few builtins — never an arbitrary callable, whatever the database holds."""

    NUMPY = {"numpy": {"dtype", "ndarray"},
             "numpy.core.multiarray": {"_reconstruct", "scalar"}, "numpy._core.multiarray": {"_reconstruct", "scalar"},
             "numpy.core.numeric": {"_frombuffer"}, "numpy._core.numeric": {"_frombuffer"}}
    BUILTINS = {"set", "frozenset", "complex", "slice", "range", "bytearray"}

    def find_class(self, module, name):
        if module == "planner" or module.startswith("planner."):
            obj = super().find_class(module, name)
            if isinstance(obj, type):
                return obj
        elif name in self.NUMPY.get(module, ()) or (module == "builtins" and name in self.BUILTINS) or \
                (module == "copyreg" and name == "_reconstructor"):
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"plan inputs: {module}.{name} is not allowed")


def plan_from_inputs(blob: bytes):
    """The :class:`planner.pipeline.Plan` of :func:`plan_inputs_bytes`."""
    if not blob.startswith(INPUTS_FORMAT):
        raise ValueError(f"plan inputs: not {INPUTS_FORMAT.decode().strip()!r}")
    return _PlanUnpickler(io.BytesIO(lzma.decompress(blob[len(INPUTS_FORMAT):]))).load()


def build_plan_file(db_path: str, plan_id: str, name: str, keep: bool = True,
                    limit: int | None = None) -> bytes | None:
    """One of a plan's files built on first download from its stored inputs (None if ``name`` is
    not one of them); with ``keep``, stored for the next download if the plan's stored bytes stay
    within ``limit`` (default: the output limit). Runs in a worker process of the server."""
    limit = limits.MAX_PLAN_OUTPUT_BYTES if limit is None else limit
    store = Store(db_path)
    try:
        data = store.plan_file(plan_id, name)
        if data is not None:  # built meanwhile by another download
            return data
        blob = store.plan_inputs(plan_id)
        if blob is None or not store.buildable(plan_id, name):
            return None
        builder = plan_file_builders(plan_from_inputs(blob)).get(name)
        if builder is None:
            return None
        data = builder()
        if keep:
            store.cache_plan_file(plan_id, name, data, limit)
        return data
    finally:
        store.close()


#: The file a plan failed for want of a threading keeps: the conflict drawn on the crease pattern.
CONFLICT_DRAWING = "threading-conflict.svg"


def _keep_conflict_drawing(store: Store, plan_id: str, error: SelffoldError) -> None:
    """When no threading exists (:class:`planner.threads.NoThreadingError`), store the conflict's
    drawing (the conflicting hinges and holes highlighted, docs/design.md §3.6) as the failed
    plan's one file, served by ``GET /api/plans/{id}/files/threading-conflict.svg``."""
    conflict = getattr(error, "conflict", None)
    if conflict is None or getattr(conflict, "sheet", None) is None:
        return
    try:
        svg = conflict.svg().encode()
    except Exception:  # the drawing is a help, never a second failure
        log.exception("plan %s: drawing the threading conflict failed", plan_id)
        return
    store.add_plan_files(plan_id, {CONFLICT_DRAWING: svg})


class _Stop(BaseException):
    """Raised inside a worker's progress callback to end a plan at once.

    A BaseException, so that no ``except Exception`` inside a planner stage swallows it.
    """

    def __init__(self, reason: str, detail: str | None = None):
        super().__init__(reason)
        self.reason, self.detail = reason, detail


def _watch_parent(ppid: int, interval: float = 0.5) -> None:
    """Exit this worker process as soon as its server (``ppid``) is gone, however it died."""

    def loop():
        while True:
            if os.getppid() != ppid:
                os._exit(1)
            time.sleep(interval)

    threading.Thread(target=loop, name="selffold-parent-watch", daemon=True).start()


def _worker_init(ppid: int) -> None:
    _watch_parent(ppid)


def run_plan_job(db_path: str, plan_id: str, plan_fn: str | Callable = DEFAULT_PLAN_FN,
                 owner: str | None = None, time_limit: float | None = None,
                 output_limit: int | None = None) -> str:
    """Run one queued plan to ``done`` or ``failed``; returns the final status.

    Runs in a worker process (or thread). Progress is written on every new stage and at most ~10
    times a second within one; the pipeline's stages fill the bar to 90 %, files and storing the
    rest. Every write is conditional on the plan still running under ``owner``: a plan failed
    meanwhile (time limit, a restarted server) is left alone and the worker stops at its next
    progress report.
    """
    time_limit = limits.MAX_PLAN_SECONDS if time_limit is None else time_limit
    output_limit = limits.MAX_PLAN_OUTPUT_BYTES if output_limit is None else output_limit
    store = Store(db_path)
    try:
        if not store.start_plan(plan_id, owner):
            return "skipped"
        t0 = time.monotonic()
        req = store.get_plan(plan_id).request
        last = [0.0, None, 0.0]

        def report(stage: str, fraction: float) -> None:
            # Shown progress never goes back (stages may report their own sub-fractions);
            # a new stage is always written; within a stage at most ~10 updates a second.
            fraction = max(float(fraction), last[2])
            now = time.monotonic()
            if now - t0 > time_limit:
                raise _Stop(f"time limit: the plan ran longer than {time_limit:g} s (during {stage})")
            if stage != last[1] or now - last[0] >= 0.1:
                last[0], last[1], last[2] = now, stage, fraction
                if not store.set_progress(plan_id, stage, fraction, owner):
                    raise _Stop("")  # no longer ours: failed meanwhile, or another server took over

        def progress(stage: str, fraction: float) -> None:
            fraction = min(max(float(fraction), 0.0), 1.0)
            report("planned" if stage == "done" else stage, PIPELINE_SHARE * fraction)

        try:
            designs = load_request_designs(req)
            motions = load_request_motions(req, designs)
            report("loading designs", 0.0)
            plan = _resolve(plan_fn)(
                designs, model=req["model"], objective=req["objective"], epsilon=float(req["epsilon"]),
                progress=progress, **({"motions": motions} if motions is not None else {}),
                # the real pipeline also measures each design's execution margin for the page, and
                # gives the sampling fallback the request's budget (requests stored before the
                # option existed get the default)
                **({"margins": True, "sampling_time_limit": float(req.get("time_limit", limits.SAMPLING_SECONDS))}
                   if plan_fn == DEFAULT_PLAN_FN else {}),
            )
            report("writing files", PIPELINE_SHARE)
            inputs, buildable = None, []
            if is_pipeline_plan(plan):  # heavy files: built on first download from the inputs
                builders = plan_file_builders(plan)
                files = {n: builders[n]() for n in STORED_FILES if n in builders}
                buildable = [n for n in builders if n not in files]
                inputs = plan_inputs_bytes(plan)
            else:
                files = plan.files()
            size = sum(len(b) for b in files.values()) + len(inputs or b"")
            if size > output_limit:
                raise _Stop(f"output limit: the plan's stored files and inputs take {_size_text(size)}, more than "
                            f"the limit of {_size_text(output_limit)} per plan")
            report("viewer data", 0.96)
            view = view_bytes(plan, req["model"])
            report("storing", 0.98)
            result = getattr(plan, "report", None)
            if result is not None and not isinstance(result, dict):
                result = {"text": str(result)}
            if not store.finish_plan(plan_id, dict(plan.metrics), result, files, view, owner=owner,
                                     inputs=inputs, buildable=buildable):
                return "abandoned"
            return "done"
        except _Stop as e:
            if not e.reason:
                return "abandoned"
            store.fail_plan(plan_id, *short_error(e.reason), owner=owner)
            return "failed"
        except SelffoldError as e:
            if store.fail_plan(plan_id, *short_error(str(e)), owner=owner):
                _keep_conflict_drawing(store, plan_id, e)
            return "failed"
        except Exception as e:  # a bug in a planner stage: fail the plan, keep the traceback
            tb = traceback.format_exc()
            log.error("plan %s failed:\n%s", plan_id, tb)
            line, _ = short_error(f"internal error in the planner: {type(e).__name__}: {e}")
            store.fail_plan(plan_id, line, tb, owner=owner)
            return "failed"
    finally:
        store.close()


class JobRunner:
    """A pool of plan workers fed by plan id.

    ``mode="process"`` (default) uses spawned processes; ``"thread"`` runs in threads of this
    process (tests, or a callable ``plan_fn`` that cannot be imported by name). ``on_done`` is
    called with the plan id whenever a plan leaves the pool (done, failed or crashed).
    ``owner`` is this runner's token: plans it started are written only by its workers.
    """

    def __init__(self, store: Store, workers: int = 2, mode: str = "process",
                 plan_fn: str | Callable = DEFAULT_PLAN_FN, time_limit: float | None = None,
                 output_limit: int | None = None):
        if mode not in ("process", "thread"):
            raise ValueError(f"unknown job mode {mode!r}")
        if mode == "process" and not isinstance(plan_fn, str):
            raise ValueError("process workers need plan_fn as 'module:function'")
        self.store, self.workers, self.mode, self.plan_fn = store, workers, mode, plan_fn
        self.time_limit = limits.MAX_PLAN_SECONDS if time_limit is None else float(time_limit)
        self.output_limit = limits.MAX_PLAN_OUTPUT_BYTES if output_limit is None else int(output_limit)
        self.owner = f"{os.getpid()}-{secrets.token_hex(6)}"
        self._lock = threading.Lock()
        self._executor: Executor | None = None
        self._futures: dict[str, Future] = {}
        self._closed = False
        self._watchdog: threading.Thread | None = None
        self.on_done: list[Callable[[str], None]] = []

    def _pool(self) -> Executor:
        if self._executor is None:
            if self.mode == "process":
                self._executor = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                                     initializer=_worker_init, initargs=(os.getpid(),))
            else:
                self._executor = ThreadPoolExecutor(self.workers, thread_name_prefix="selffold-plan")
        if self._watchdog is None:
            self._watchdog = threading.Thread(target=self._watch, name="selffold-plan-watchdog", daemon=True)
            self._watchdog.start()
        return self._executor

    def submit(self, plan_id: str) -> None:
        with self._lock:
            if self._closed:
                return
            fut = self._pool().submit(run_plan_job, str(self.store.path), plan_id, self.plan_fn,
                                      self.owner, self.time_limit, self.output_limit)
            self._futures[plan_id] = fut
        fut.add_done_callback(lambda f, pid=plan_id: self._finished(pid, f))

    def resume(self) -> list[str]:
        """After a restart: fail the plans a previous server left running ("interrupted — re-run
        it") and run the ones it left queued. Returns the queued ids."""
        ids = self.store.recover()
        for pid in ids:
            self.submit(pid)
        return ids

    def _watch(self, interval: float = 1.0) -> None:
        """Fail a plan that overran its time limit even if its stage never reports progress
        (its worker stops at its next report; its result would be refused)."""
        while not self._closed:
            time.sleep(interval)
            for pid in self.active():
                rec = self.store.get_plan(pid)
                if (rec is not None and rec.status == "running" and rec.owner == self.owner and rec.started
                        and time.time() - rec.started > self.time_limit + 5):
                    self.store.fail_plan(pid, f"time limit: the plan ran longer than {self.time_limit:g} s "
                                              f"(during {rec.stage})", owner=self.owner)

    def _finished(self, plan_id: str, fut: Future) -> None:
        with self._lock:
            self._futures.pop(plan_id, None)
        if fut.cancelled():
            return  # shutting down: see shutdown()
        exc = fut.exception()
        if exc is not None:
            if not self._closed:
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
                self.store.fail_plan(pid, "internal error: the worker process died", owner=rec.owner)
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
        """Stop at once: running plans are failed as interrupted, queued ones run on next start."""
        with self._lock:
            self._closed = True
            ex, self._executor = self._executor, None
            running = list(self._futures)
        for pid in running:
            self.store.fail_plan(pid, INTERRUPTED, owner=self.owner)  # only those already running
        if ex is None:
            return
        procs = list(getattr(ex, "_processes", {}).values()) if isinstance(ex, ProcessPoolExecutor) else []
        ex.shutdown(wait=False, cancel_futures=True)
        for p in procs:  # ProcessPoolExecutor has no public kill
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=5)
