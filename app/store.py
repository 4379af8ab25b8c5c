"""SQLite persistence for the web app: designs, their motions, plans and plan files (docs/design.md §4).

One database file in the data directory, opened in WAL mode so the API threads and the planning
worker processes read while one of them writes. Every change is one transaction:

* an upload is stored (its original bytes and its canonical ``selffold.design/1`` JSON) only
  after the planner accepted it — a refused upload leaves nothing behind;
* a design's user-supplied motion (the uploaded file and its validated samples) is stored only
  after it was validated against that design, and is deleted with the design;
* a finished plan's files, metrics, viewer data and its ``done`` status are written together, so
  a crash mid-plan never leaves a half record: the plan is still ``running`` and the next start
  (:meth:`Store.recover`) marks it failed, "interrupted — re-run it"; it is never re-run silently;
* a running plan belongs to the server that started it (its ``owner`` token): progress, results
  and failures are written only while the plan is still ``running`` under that owner, so a worker
  that outlived its server can never overwrite what a later server decided.

One server per data directory: :class:`DataDirLock` holds an exclusive lock file beside the
database for the server's lifetime.

A plan's heavy files (motions and executions as FOLD, folded shapes as STL and GLB, drawings,
fabrication DXF and SVG) are not stored when it finishes: its compact inputs are
(:meth:`Store.plan_inputs`), with the names of the files they build (:meth:`Store.buildable`); a
file built on its first download is kept (:meth:`Store.cache_plan_file`) while the plan's stored
bytes stay within its output limit (:mod:`app.jobs`).

Blobs are stored as given and returned byte for byte, which is what restart persistence means.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import secrets
import sqlite3
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

SCHEMA = """
CREATE TABLE IF NOT EXISTS designs (
    id TEXT PRIMARY KEY,
    name TEXT NOT NULL,
    filename TEXT NOT NULL,
    nx INTEGER NOT NULL,
    ny INTEGER NOT NULL,
    source BLOB NOT NULL,
    design_json BLOB NOT NULL,
    validation TEXT NOT NULL,
    created REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS plans (
    id TEXT PRIMARY KEY,
    request TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('queued', 'running', 'done', 'failed')),
    progress REAL NOT NULL DEFAULT 0,
    stage TEXT NOT NULL DEFAULT '',
    metrics TEXT,
    report TEXT,
    error TEXT,
    attempts INTEGER NOT NULL DEFAULT 0,
    created REAL NOT NULL,
    finished REAL,
    error_detail TEXT,
    owner TEXT,
    started REAL
);
CREATE TABLE IF NOT EXISTS plan_files (
    plan_id TEXT NOT NULL REFERENCES plans(id) ON DELETE CASCADE,
    name TEXT NOT NULL,
    content BLOB NOT NULL,
    PRIMARY KEY (plan_id, name)
);
CREATE TABLE IF NOT EXISTS plan_views (
    plan_id TEXT PRIMARY KEY REFERENCES plans(id) ON DELETE CASCADE,
    content BLOB NOT NULL
);
"""

#: Tables added since the first schema, created in older databases on open (schema version 2:
#: a user-supplied motion per design — the uploaded file and its validated samples,
#: ``planner.user_motion.motion_bytes``; deleted with its design).
_ADDED_TABLES = """
CREATE TABLE IF NOT EXISTS design_motions (
    design_id TEXT PRIMARY KEY REFERENCES designs(id) ON DELETE CASCADE,
    filename TEXT NOT NULL,
    source BLOB NOT NULL,
    motion BLOB NOT NULL,
    info TEXT NOT NULL,
    created REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS plan_inputs (
    plan_id TEXT PRIMARY KEY REFERENCES plans(id) ON DELETE CASCADE,
    content BLOB NOT NULL
);
CREATE TABLE IF NOT EXISTS plan_built_files (
    plan_id TEXT NOT NULL REFERENCES plans(id) ON DELETE CASCADE,
    name TEXT NOT NULL,
    PRIMARY KEY (plan_id, name)
);
"""
#: ``PRAGMA user_version`` of a database this code has migrated (3: a plan's heavy files are
#: built on first download from its stored inputs — ``plan_inputs``, the names in
#: ``plan_built_files`` — and then kept in ``plan_files``).
SCHEMA_VERSION = 3

#: Columns added since the first schema: (name, declaration), added to older databases on open.
_ADDED_COLUMNS = (("plans", "error_detail", "TEXT"), ("plans", "owner", "TEXT"), ("plans", "started", "REAL"))

#: What a plan interrupted by a server stop says (it is failed, not re-run).
INTERRUPTED = "interrupted: the server stopped while this plan was running — re-run it"


class DataDirInUse(RuntimeError):
    """Another process holds the data directory's lock."""

    def __init__(self, path: Path, pid: int | None):
        self.path, self.pid = path, pid
        who = f"process {pid}" if pid else "another process"
        super().__init__(f"data directory {path.parent} is in use by {who} (lock file {path.name}); "
                         "stop that server or give this one another --data")


class DataDirLock:
    """An exclusive ``flock`` on ``<data>/selffold.lock``, holding the owner's pid.

    Exclusive between processes and within one (a second app on the same directory in the same
    process is refused too); released on :meth:`release` or when the process dies, however.
    """

    _held: set[Path] = set()  # paths locked by this process
    _guard = threading.Lock()

    def __init__(self, data_dir: str | Path):
        self.path = Path(data_dir).resolve() / "selffold.lock"
        self._fd: int | None = None

    def acquire(self) -> "DataDirLock":
        if self._fd is not None:
            return self
        with self._guard:
            if self.path in self._held:
                raise DataDirInUse(self.path, os.getpid())
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as e:
                try:
                    pid = int(os.pread(fd, 32, 0).decode().strip() or 0) or None
                except (OSError, ValueError):
                    pid = None
                os.close(fd)
                if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise DataDirInUse(self.path, pid) from None
                raise
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            self._held.add(self.path)
            self._fd = fd
        return self

    def release(self) -> None:
        with self._guard:
            fd, self._fd = self._fd, None
            if fd is None:
                return
            self._held.discard(self.path)
            try:
                os.ftruncate(fd, 0)
            finally:
                os.close(fd)  # closing the descriptor drops the flock

    def __enter__(self) -> "DataDirLock":
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


@dataclass(frozen=True)
class DesignRecord:
    id: str
    name: str
    filename: str
    nx: int
    ny: int
    source: bytes
    design_json: bytes
    validation: dict
    created: float


@dataclass(frozen=True)
class MotionRecord:
    """A design's user-supplied motion: the uploaded file, its validated samples, a summary."""

    design_id: str
    filename: str
    source: bytes
    motion: bytes
    info: dict
    created: float


@dataclass(frozen=True)
class PlanRecord:
    id: str
    request: dict
    status: str
    progress: float
    stage: str
    metrics: dict | None
    report: dict | None
    error: str | None
    attempts: int
    created: float
    finished: float | None
    files: list[str] = field(default_factory=list)
    error_detail: str | None = None
    owner: str | None = None
    started: float | None = None


def new_id() -> str:
    return secrets.token_hex(8)


class Store:
    """The app's database. Safe to share between threads; worker processes open their own."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._local = threading.local()
        db = self._conn()
        db.executescript(SCHEMA)  # executescript manages its own transaction
        db.executescript(_ADDED_TABLES)  # migration of databases made before them (idempotent)
        for table, column, decl in _ADDED_COLUMNS:
            have = {r[1] for r in db.execute(f"PRAGMA table_info({table})")}
            if column not in have:
                try:
                    db.execute(f"ALTER TABLE {table} ADD COLUMN {column} {decl}")
                except sqlite3.OperationalError as e:  # another process added it first
                    if "duplicate column" not in str(e):
                        raise
        if db.execute("PRAGMA user_version").fetchone()[0] < SCHEMA_VERSION:
            db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")

    # ------------------------------------------------------------ connection
    def _conn(self) -> sqlite3.Connection:
        db = getattr(self._local, "db", None)
        if db is None:
            db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None, check_same_thread=False)
            db.execute("PRAGMA journal_mode=WAL")
            db.execute("PRAGMA synchronous=NORMAL")
            db.execute("PRAGMA foreign_keys=ON")
            db.row_factory = sqlite3.Row
            self._local.db = db
        return db

    @contextmanager
    def _tx(self) -> Iterator[sqlite3.Connection]:
        """One atomic transaction (BEGIN IMMEDIATE takes the write lock up front)."""
        db = self._conn()
        db.execute("BEGIN IMMEDIATE")
        try:
            yield db
        except BaseException:
            db.execute("ROLLBACK")
            raise
        else:
            db.execute("COMMIT")

    def close(self) -> None:
        db = getattr(self._local, "db", None)
        if db is not None:
            db.close()
            self._local.db = None

    # --------------------------------------------------------------- designs
    def add_design(self, name: str, filename: str, nx: int, ny: int, source: bytes, design_json: bytes,
                   validation: dict) -> DesignRecord:
        rec = DesignRecord(new_id(), name, filename, int(nx), int(ny), bytes(source), bytes(design_json),
                           validation, time.time())
        with self._tx() as db:
            db.execute(
                "INSERT INTO designs VALUES (?,?,?,?,?,?,?,?,?)",
                (rec.id, rec.name, rec.filename, rec.nx, rec.ny, rec.source, rec.design_json,
                 json.dumps(validation), rec.created),
            )
        return rec

    def get_design(self, design_id: str) -> DesignRecord | None:
        row = self._conn().execute("SELECT * FROM designs WHERE id = ?", (design_id,)).fetchone()
        return None if row is None else _design(row)

    def list_designs(self) -> list[DesignRecord]:
        rows = self._conn().execute("SELECT * FROM designs ORDER BY created, id").fetchall()
        return [_design(r) for r in rows]

    def delete_design(self, design_id: str) -> bool:
        with self._tx() as db:
            return db.execute("DELETE FROM designs WHERE id = ?", (design_id,)).rowcount > 0

    # ---------------------------------------------------- a design's motion
    def set_motion(self, design_id: str, filename: str, source: bytes, motion: bytes,
                   info: dict) -> MotionRecord | None:
        """Store (or replace) the user-supplied motion of a design; None if the design is gone."""
        rec = MotionRecord(design_id, filename, bytes(source), bytes(motion), dict(info), time.time())
        with self._tx() as db:
            if db.execute("SELECT 1 FROM designs WHERE id = ?", (design_id,)).fetchone() is None:
                return None
            db.execute("INSERT OR REPLACE INTO design_motions VALUES (?,?,?,?,?,?)",
                       (rec.design_id, rec.filename, rec.source, rec.motion, json.dumps(rec.info), rec.created))
        return rec

    def get_motion(self, design_id: str) -> MotionRecord | None:
        row = self._conn().execute("SELECT * FROM design_motions WHERE design_id = ?", (design_id,)).fetchone()
        return None if row is None else _motion(row)

    def motion_summaries(self) -> dict[str, MotionRecord]:
        """Every stored motion by design id, without its blobs (for listings)."""
        rows = self._conn().execute(
            "SELECT design_id, filename, x'' AS source, x'' AS motion, info, created FROM design_motions"
        ).fetchall()
        return {r["design_id"]: _motion(r) for r in rows}

    def delete_motion(self, design_id: str) -> bool:
        with self._tx() as db:
            return db.execute("DELETE FROM design_motions WHERE design_id = ?", (design_id,)).rowcount > 0

    # ----------------------------------------------------------------- plans
    def add_plan(self, request: dict) -> PlanRecord:
        pid = new_id()
        with self._tx() as db:
            db.execute(
                "INSERT INTO plans (id, request, status, stage, created) VALUES (?,?,?,?,?)",
                (pid, json.dumps(request), "queued", "queued", time.time()),
            )
        return self.get_plan(pid)

    def get_plan(self, plan_id: str) -> PlanRecord | None:
        db = self._conn()
        row = db.execute("SELECT * FROM plans WHERE id = ?", (plan_id,)).fetchone()
        if row is None:
            return None
        return _plan(row, list(self.plan_files(plan_id)))

    def list_plans(self, status: str | None = None) -> list[PlanRecord]:
        q, args = "SELECT * FROM plans", ()
        if status is not None:
            q, args = q + " WHERE status = ?", (status,)
        rows = self._conn().execute(q + " ORDER BY created, id", args).fetchall()
        return [_plan(r, []) for r in rows]

    def start_plan(self, plan_id: str, owner: str | None = None) -> bool:
        """queued → running under ``owner`` (counts an attempt); False if the plan is not queued any more."""
        with self._tx() as db:
            n = db.execute(
                "UPDATE plans SET status='running', stage='starting', progress=0, attempts=attempts+1, "
                "owner=?, started=? WHERE id=? AND status='queued'",
                (owner, time.time(), plan_id),
            ).rowcount
        return n > 0

    @staticmethod
    def _mine(owner: str | None) -> tuple[str, tuple]:
        """The condition "still running under this owner" (no owner: any running plan)."""
        return ("status='running' AND owner=?", (owner,)) if owner is not None else ("status='running'", ())

    def set_progress(self, plan_id: str, stage: str, progress: float, owner: str | None = None) -> bool:
        cond, args = self._mine(owner)
        with self._tx() as db:
            return db.execute(
                f"UPDATE plans SET stage=?, progress=? WHERE id=? AND {cond}",
                (str(stage), float(min(max(progress, 0.0), 1.0)), plan_id, *args),
            ).rowcount > 0

    def still_mine(self, plan_id: str, owner: str | None) -> bool:
        cond, args = self._mine(owner)
        row = self._conn().execute(f"SELECT 1 FROM plans WHERE id=? AND {cond}", (plan_id, *args)).fetchone()
        return row is not None

    def finish_plan(self, plan_id: str, metrics: dict, report: dict | None, files: dict[str, bytes],
                    view: bytes | None = None, owner: str | None = None, inputs: bytes | None = None,
                    buildable: "list[str] | tuple[str, ...]" = ()) -> bool:
        """Files, viewer data, metrics and status ``done`` in one transaction; with ``inputs``, the
        plan's compact inputs and the names of the files built from them on first download
        (``buildable``, not in ``files``).

        Written only while the plan is still ``running`` (under ``owner`` if given); returns
        whether it was — a plan failed meanwhile (time limit, server restart) stays failed.
        """
        cond, args = self._mine(owner)
        with self._tx() as db:
            if db.execute(f"SELECT 1 FROM plans WHERE id=? AND {cond}", (plan_id, *args)).fetchone() is None:
                return False
            db.execute("DELETE FROM plan_files WHERE plan_id=?", (plan_id,))
            db.executemany(
                "INSERT INTO plan_files VALUES (?,?,?)",
                [(plan_id, name, bytes(content)) for name, content in files.items()],
            )
            db.execute("DELETE FROM plan_inputs WHERE plan_id=?", (plan_id,))
            db.execute("DELETE FROM plan_built_files WHERE plan_id=?", (plan_id,))
            if inputs is not None:
                db.execute("INSERT INTO plan_inputs VALUES (?,?)", (plan_id, bytes(inputs)))
                db.executemany("INSERT INTO plan_built_files VALUES (?,?)",
                               [(plan_id, str(n)) for n in buildable if n not in files])
            db.execute("DELETE FROM plan_views WHERE plan_id=?", (plan_id,))
            if view is not None:
                db.execute("INSERT INTO plan_views VALUES (?,?)", (plan_id, bytes(view)))
            db.execute(
                "UPDATE plans SET status='done', progress=1, stage='done', metrics=?, report=?, error=NULL, "
                "error_detail=NULL, finished=? WHERE id=?",
                (json.dumps(metrics), json.dumps(report) if report is not None else None, time.time(), plan_id),
            )
        return True

    def fail_plan(self, plan_id: str, error: str, detail: str | None = None, owner: str | None = None) -> bool:
        """Mark a queued or running plan failed with a one-line ``error`` (and the long ``detail``).

        With ``owner``, only a plan still running under that owner; a finished plan is never changed.
        """
        cond, args = self._mine(owner) if owner is not None else ("status IN ('queued', 'running')", ())
        with self._tx() as db:
            return db.execute(
                f"UPDATE plans SET status='failed', stage='failed', error=?, error_detail=?, finished=? "
                f"WHERE id=? AND {cond}",
                (str(error), detail, time.time(), plan_id, *args),
            ).rowcount > 0

    def add_plan_files(self, plan_id: str, files: dict[str, bytes]) -> bool:
        """Add ``files`` (``{name: content}``) to a plan whatever its status — e.g. the threading
        conflict's drawing of a failed plan — replacing files of the same name, in one transaction.
        Returns whether the plan exists (no files are written for an unknown plan)."""
        with self._tx() as db:
            if db.execute("SELECT 1 FROM plans WHERE id=?", (plan_id,)).fetchone() is None:
                return False
            db.executemany(
                "INSERT OR REPLACE INTO plan_files VALUES (?,?,?)",
                [(plan_id, str(name), bytes(content)) for name, content in files.items()],
            )
        return True

    def requeue_plan(self, plan_id: str) -> None:
        with self._tx() as db:
            db.execute("UPDATE plans SET status='queued', stage='queued', progress=0, owner=NULL WHERE id=?",
                       (plan_id,))

    def recover(self) -> list[str]:
        """After a restart: plans left ``running`` are failed as interrupted (never silently re-run).

        Returns the ids of the plans still ``queued`` (never started), oldest first, for the pool.
        """
        with self._tx() as db:
            db.execute(
                "UPDATE plans SET status='failed', stage='failed', finished=?, error=?, "
                "error_detail=? || id || ?  WHERE status='running'",
                (time.time(), INTERRUPTED,
                 "The server stopped (or crashed) while this plan was running, so no result was kept. "
                 "Re-run it: POST /api/plans/", "/rerun, or submit the same designs again."),
            )
            ids = [r[0] for r in db.execute("SELECT id FROM plans WHERE status='queued' ORDER BY created, id")]
        return ids

    def size_bytes(self) -> int:
        """The database and its write-ahead log on disk."""
        total = 0
        for suffix in ("", "-wal"):
            try:
                total += os.path.getsize(f"{self.path}{suffix}")
            except OSError:
                pass
        return total

    def plan_file(self, plan_id: str, name: str) -> bytes | None:
        row = self._conn().execute(
            "SELECT content FROM plan_files WHERE plan_id=? AND name=?", (plan_id, name)
        ).fetchone()
        return None if row is None else bytes(row[0])

    def plan_files(self, plan_id: str) -> dict[str, int | None]:
        """``{name: size in bytes}`` of a plan's files, by name; a file built on first download
        that has not been built yet has size None."""
        rows = self._conn().execute(
            "SELECT name, length(content) FROM plan_files WHERE plan_id=? UNION "
            "SELECT name, NULL FROM plan_built_files WHERE plan_id=? AND name NOT IN "
            "(SELECT name FROM plan_files WHERE plan_id=?) ORDER BY name", (plan_id, plan_id, plan_id)
        ).fetchall()
        return {r[0]: None if r[1] is None else int(r[1]) for r in rows}

    def plan_inputs(self, plan_id: str) -> bytes | None:
        """The compact inputs a plan's heavy files are built from (:func:`app.jobs.plan_inputs_bytes`)."""
        row = self._conn().execute("SELECT content FROM plan_inputs WHERE plan_id=?", (plan_id,)).fetchone()
        return None if row is None else bytes(row[0])

    def buildable(self, plan_id: str, name: str) -> bool:
        """Whether ``name`` is one of the plan's files built from its inputs on first download."""
        return self._conn().execute("SELECT 1 FROM plan_built_files WHERE plan_id=? AND name=?",
                                    (plan_id, name)).fetchone() is not None

    def plan_stored_bytes(self, plan_id: str) -> int:
        """What a plan keeps in the database: its files (those built so far included), its inputs
        and its viewer data."""
        row = self._conn().execute(
            "SELECT (SELECT coalesce(sum(length(content)), 0) FROM plan_files WHERE plan_id=:p) + "
            "(SELECT coalesce(sum(length(content)), 0) FROM plan_inputs WHERE plan_id=:p) + "
            "(SELECT coalesce(sum(length(content)), 0) FROM plan_views WHERE plan_id=:p)", {"p": plan_id}
        ).fetchone()
        return int(row[0])

    def cache_plan_file(self, plan_id: str, name: str, content: bytes, limit: int | None = None) -> bool:
        """Keep a file built on first download, if it is one of the plan's buildable files, not
        kept yet, and (with ``limit``) the plan's files and inputs stay within ``limit`` bytes with
        it. Returns whether it was kept."""
        with self._tx() as db:
            if db.execute("SELECT 1 FROM plan_built_files WHERE plan_id=? AND name=?", (plan_id, name)).fetchone() is None:
                return False
            if db.execute("SELECT 1 FROM plan_files WHERE plan_id=? AND name=?", (plan_id, name)).fetchone() is not None:
                return False
            if limit is not None:
                used = db.execute(
                    "SELECT (SELECT coalesce(sum(length(content)), 0) FROM plan_files WHERE plan_id=:p) + "
                    "(SELECT coalesce(sum(length(content)), 0) FROM plan_inputs WHERE plan_id=:p)", {"p": plan_id}
                ).fetchone()[0]
                if used + len(content) > limit:
                    return False
            db.execute("INSERT INTO plan_files VALUES (?,?,?)", (plan_id, str(name), bytes(content)))
        return True

    def plan_view(self, plan_id: str) -> bytes | None:
        row = self._conn().execute("SELECT content FROM plan_views WHERE plan_id=?", (plan_id,)).fetchone()
        return None if row is None else bytes(row[0])

    def latest_done_plan(self) -> str | None:
        row = self._conn().execute(
            "SELECT id FROM plans WHERE status='done' ORDER BY finished DESC, id LIMIT 1"
        ).fetchone()
        return None if row is None else row[0]


def _design(row: sqlite3.Row) -> DesignRecord:
    return DesignRecord(
        row["id"], row["name"], row["filename"], row["nx"], row["ny"], bytes(row["source"]),
        bytes(row["design_json"]), json.loads(row["validation"]), row["created"],
    )


def _motion(row: sqlite3.Row) -> MotionRecord:
    return MotionRecord(row["design_id"], row["filename"], bytes(row["source"]), bytes(row["motion"]),
                        json.loads(row["info"]), row["created"])


def _plan(row: sqlite3.Row, files: list[str]) -> PlanRecord:
    return PlanRecord(
        row["id"], json.loads(row["request"]), row["status"], row["progress"], row["stage"],
        json.loads(row["metrics"]) if row["metrics"] else None,
        json.loads(row["report"]) if row["report"] else None,
        row["error"], row["attempts"], row["created"], row["finished"], files,
        row["error_detail"], row["owner"], row["started"],
    )
