"""SQLite persistence for the web app: designs, plans and plan files (docs/design.md §4).

One database file in the data directory, opened in WAL mode so the API threads and the planning
worker processes read while one of them writes. Every change is one transaction:

* an upload is stored (its original bytes and its canonical ``selffold.design/1`` JSON) only
  after the planner accepted it — a refused upload leaves nothing behind;
* a finished plan's files, metrics, viewer data and its ``done`` status are written together, so
  a crash mid-plan never leaves a half record: the plan is still ``queued``/``running`` and
  :meth:`Store.recover` re-queues it (once) or marks it failed.

Blobs are stored as given and returned byte for byte, which is what restart persistence means.
"""

from __future__ import annotations

import json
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
    finished REAL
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

#: A plan interrupted by a server stop is re-run this many times in all before it is failed.
MAX_ATTEMPTS = 2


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


def new_id() -> str:
    return secrets.token_hex(8)


class Store:
    """The app's database. Safe to share between threads; worker processes open their own."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._local = threading.local()
        self._conn().executescript(SCHEMA)  # executescript manages its own transaction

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
        names = [r[0] for r in db.execute("SELECT name FROM plan_files WHERE plan_id = ? ORDER BY name", (plan_id,))]
        return _plan(row, names)

    def list_plans(self, status: str | None = None) -> list[PlanRecord]:
        q, args = "SELECT * FROM plans", ()
        if status is not None:
            q, args = q + " WHERE status = ?", (status,)
        rows = self._conn().execute(q + " ORDER BY created, id", args).fetchall()
        return [_plan(r, []) for r in rows]

    def start_plan(self, plan_id: str) -> bool:
        """queued → running (counts an attempt); False if the plan is not queued any more."""
        with self._tx() as db:
            n = db.execute(
                "UPDATE plans SET status='running', stage='starting', progress=0, attempts=attempts+1 "
                "WHERE id=? AND status='queued'",
                (plan_id,),
            ).rowcount
        return n > 0

    def set_progress(self, plan_id: str, stage: str, progress: float) -> None:
        with self._tx() as db:
            db.execute(
                "UPDATE plans SET stage=?, progress=? WHERE id=? AND status='running'",
                (str(stage), float(min(max(progress, 0.0), 1.0)), plan_id),
            )

    def finish_plan(self, plan_id: str, metrics: dict, report: dict | None, files: dict[str, bytes],
                    view: bytes | None = None) -> None:
        """Files, viewer data, metrics and status ``done`` in one transaction."""
        with self._tx() as db:
            db.execute("DELETE FROM plan_files WHERE plan_id=?", (plan_id,))
            db.executemany(
                "INSERT INTO plan_files VALUES (?,?,?)",
                [(plan_id, name, bytes(content)) for name, content in files.items()],
            )
            db.execute("DELETE FROM plan_views WHERE plan_id=?", (plan_id,))
            if view is not None:
                db.execute("INSERT INTO plan_views VALUES (?,?)", (plan_id, bytes(view)))
            db.execute(
                "UPDATE plans SET status='done', progress=1, stage='done', metrics=?, report=?, error=NULL, "
                "finished=? WHERE id=?",
                (json.dumps(metrics), json.dumps(report) if report is not None else None, time.time(), plan_id),
            )

    def fail_plan(self, plan_id: str, error: str) -> None:
        with self._tx() as db:
            db.execute(
                "UPDATE plans SET status='failed', stage='failed', error=?, finished=? WHERE id=?",
                (str(error), time.time(), plan_id),
            )

    def requeue_plan(self, plan_id: str) -> None:
        with self._tx() as db:
            db.execute("UPDATE plans SET status='queued', stage='queued', progress=0 WHERE id=?", (plan_id,))

    def recover(self) -> list[str]:
        """After a restart: plans left ``running`` are re-queued, or failed after MAX_ATTEMPTS.

        Returns the ids of every plan that is queued afterwards, oldest first, for the worker pool.
        """
        with self._tx() as db:
            db.execute(
                "UPDATE plans SET status='failed', stage='failed', finished=?, "
                "error='interrupted: the server stopped while this plan was running' "
                "WHERE status='running' AND attempts >= ?",
                (time.time(), MAX_ATTEMPTS),
            )
            db.execute("UPDATE plans SET status='queued', stage='queued', progress=0 WHERE status='running'")
            ids = [r[0] for r in db.execute("SELECT id FROM plans WHERE status='queued' ORDER BY created, id")]
        return ids

    def plan_file(self, plan_id: str, name: str) -> bytes | None:
        row = self._conn().execute(
            "SELECT content FROM plan_files WHERE plan_id=? AND name=?", (plan_id, name)
        ).fetchone()
        return None if row is None else bytes(row[0])

    def plan_files(self, plan_id: str) -> dict[str, int]:
        """``{name: size in bytes}`` of a plan's files."""
        rows = self._conn().execute(
            "SELECT name, length(content) FROM plan_files WHERE plan_id=? ORDER BY name", (plan_id,)
        ).fetchall()
        return {r[0]: int(r[1]) for r in rows}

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


def _plan(row: sqlite3.Row, files: list[str]) -> PlanRecord:
    return PlanRecord(
        row["id"], json.loads(row["request"]), row["status"], row["progress"], row["stage"],
        json.loads(row["metrics"]) if row["metrics"] else None,
        json.loads(row["report"]) if row["report"] else None,
        row["error"], row["attempts"], row["created"], row["finished"], files,
    )
