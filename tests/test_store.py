"""app/store.py: atomic records, byte-for-byte blobs, interrupted plans, owners, the data-directory lock."""

import os
import sqlite3
import threading
from pathlib import Path

import pytest

from app.store import INTERRUPTED, DataDirInUse, DataDirLock, Store


@pytest.fixture
def store(tmp_path):
    s = Store(tmp_path / "db.sqlite")
    yield s
    s.close()


def test_design_round_trip_bytes_survive_reopen(tmp_path):
    src = bytes(range(256)) * 3  # every byte value, including NUL
    s = Store(tmp_path / "db.sqlite")
    rec = s.add_design("tray", "tray.json", 4, 4, src, b'{"x": 1}\n', {"valid": True})
    s.close()
    s2 = Store(tmp_path / "db.sqlite")
    got = s2.get_design(rec.id)
    assert got.source == src and got.design_json == b'{"x": 1}\n'
    assert (got.name, got.filename, got.nx, got.ny, got.validation) == ("tray", "tray.json", 4, 4, {"valid": True})
    assert [d.id for d in s2.list_designs()] == [rec.id]
    assert s2.delete_design(rec.id) and not s2.delete_design(rec.id)
    assert s2.get_design(rec.id) is None


def test_plan_lifecycle_and_files(store):
    rec = store.add_plan({"designs": ["tray"]})
    assert rec.status == "queued" and rec.files == []
    assert store.start_plan(rec.id) and not store.start_plan(rec.id)  # only a queued plan starts
    store.set_progress(rec.id, "phases", 0.5)
    r = store.get_plan(rec.id)
    assert (r.status, r.stage, r.progress, r.attempts) == ("running", "phases", 0.5, 1)
    files = {"plan.json": b"{}", "a.stl": os.urandom(1000)}
    store.finish_plan(rec.id, {"groups": 3}, None, files, b"view")
    r = store.get_plan(rec.id)
    assert (r.status, r.progress, r.metrics, r.files) == ("done", 1.0, {"groups": 3}, ["a.stl", "plan.json"])
    assert store.plan_file(rec.id, "a.stl") == files["a.stl"]
    assert store.plan_files(rec.id) == {"a.stl": 1000, "plan.json": 2}
    assert store.plan_view(rec.id) == b"view"
    assert store.latest_done_plan() == rec.id
    store.set_progress(rec.id, "late", 0.1)  # progress after done is ignored
    assert store.get_plan(rec.id).status == "done"


def test_finish_is_atomic(store):
    """A failure while writing a plan's files leaves no file and the plan unfinished."""
    rec = store.add_plan({})
    store.start_plan(rec.id)


    bad = {"plan.json": b"{}", "x": None}  # bytes(None) raises inside the transaction
    with pytest.raises(TypeError):
        store.finish_plan(rec.id, {}, None, bad)
    r = store.get_plan(rec.id)
    assert r.status == "running" and r.files == [] and store.plan_view(rec.id) is None


def test_add_plan_files_to_a_failed_plan(store):
    """A failed plan keeps files added after it failed (the threading conflict's drawing), a
    second add replaces a file of the same name, an unknown plan gets none, and a bad file
    writes none of the batch."""
    rec = store.add_plan({"designs": ["tray", "boat"]})
    store.start_plan(rec.id)
    assert store.fail_plan(rec.id, "no threading exists")
    svg = b"<svg xmlns='http://www.w3.org/2000/svg'/>"
    assert store.add_plan_files(rec.id, {"threading-conflict.svg": svg})
    r = store.get_plan(rec.id)
    assert (r.status, r.error, r.files) == ("failed", "no threading exists", ["threading-conflict.svg"])
    assert store.plan_file(rec.id, "threading-conflict.svg") == svg
    assert store.add_plan_files(rec.id, {"threading-conflict.svg": b"<svg/>"})
    assert store.plan_files(rec.id) == {"threading-conflict.svg": 6}
    assert not store.add_plan_files("nope", {"x.svg": b"<svg/>"})
    assert store.plan_files("nope") == {}
    with pytest.raises(TypeError):
        store.add_plan_files(rec.id, {"a.svg": b"<svg/>", "b.svg": None})
    assert store.plan_files(rec.id) == {"threading-conflict.svg": 6}


def test_recover_fails_interrupted_plans_and_keeps_queued_ones(tmp_path):
    """A plan left running by a dead server is failed with "re-run it", never re-queued; a plan
    that never started stays queued."""
    path = tmp_path / "db.sqlite"
    s = Store(path)
    rec = s.add_plan({})
    queued = s.add_plan({})
    assert s.start_plan(rec.id, owner="old")
    s.close()
    s = Store(path)  # "restart" while running
    ids = s.recover()
    r = s.get_plan(rec.id)
    assert ids == [queued.id]
    assert (r.status, r.error) == ("failed", INTERRUPTED) and "re-run it" in r.error and r.error_detail
    assert s.recover() == [queued.id] and s.get_plan(rec.id).status == "failed"  # and stays so


def test_only_the_owner_writes_a_running_plan(store):
    """A worker that outlived its server cannot overwrite what a later one decided."""
    rec = store.add_plan({})
    assert store.start_plan(rec.id, owner="A")
    assert not store.set_progress(rec.id, "x", 0.5, owner="B")
    assert not store.finish_plan(rec.id, {}, None, {"f": b"1"}, owner="B")
    assert store.set_progress(rec.id, "x", 0.5, owner="A") and store.still_mine(rec.id, "A")
    store.recover()  # the next server: interrupted
    assert not store.finish_plan(rec.id, {"late": 1}, None, {"f": b"1"}, owner="A")
    assert not store.fail_plan(rec.id, "late", owner="A")
    r = store.get_plan(rec.id)
    assert r.status == "failed" and r.metrics is None and r.files == [] and r.error == INTERRUPTED


def test_old_database_gains_new_columns(tmp_path):
    path = tmp_path / "db.sqlite"
    db = sqlite3.connect(path)
    db.executescript("CREATE TABLE plans (id TEXT PRIMARY KEY, request TEXT NOT NULL, status TEXT NOT NULL, "
                     "progress REAL NOT NULL DEFAULT 0, stage TEXT NOT NULL DEFAULT '', metrics TEXT, report TEXT, "
                     "error TEXT, attempts INTEGER NOT NULL DEFAULT 0, created REAL NOT NULL, finished REAL);"
                     "INSERT INTO plans (id, request, status, created) VALUES ('p', '{}', 'queued', 0);")
    db.close()
    s = Store(path)
    assert s.start_plan("p", owner="me") and s.get_plan("p").owner == "me"
    s.close()


def test_data_dir_lock_is_exclusive_between_processes(tmp_path):
    import subprocess
    import sys

    with DataDirLock(tmp_path):
        with pytest.raises(DataDirInUse):  # exclusive within one process too
            DataDirLock(tmp_path).acquire()
        code = ("import sys; from app.store import DataDirLock, DataDirInUse\n"
                f"try:\n    DataDirLock({str(tmp_path)!r}).acquire()\n"
                "except DataDirInUse as e:\n    print(e); sys.exit(2)\n")
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                           cwd=str(Path(__file__).resolve().parent.parent))
        assert r.returncode == 2, r.stderr
        assert f"in use by process {os.getpid()}" in r.stdout
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                       cwd=str(Path(__file__).resolve().parent.parent))
    assert r.returncode == 0, r.stdout + r.stderr  # released
    assert DataDirInUse  # the error type is public


def test_concurrent_writers(tmp_path):
    """Several threads (as the API and workers do) write without losing or mixing records."""
    path = tmp_path / "db.sqlite"
    s = Store(path)
    plans = [s.add_plan({"k": k}) for k in range(6)]

    def work(rec):
        st = Store(path)
        st.start_plan(rec.id)
        for i in range(20):
            st.set_progress(rec.id, f"s{i}", i / 20)
        st.finish_plan(rec.id, {"k": rec.request["k"]}, None, {f"f{rec.request['k']}": bytes([rec.request["k"]]) * 50})
        st.close()

    ts = [threading.Thread(target=work, args=(p,)) for p in plans]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    for p in plans:
        r = s.get_plan(p.id)
        k = p.request["k"]
        assert r.status == "done" and r.metrics == {"k": k}
        assert s.plan_file(p.id, f"f{k}") == bytes([k]) * 50 and r.files == [f"f{k}"]


def test_schema_rejects_bad_status(store):
    with pytest.raises(sqlite3.IntegrityError):
        with store._tx() as db:
            db.execute("INSERT INTO plans (id, request, status, created) VALUES ('x', '{}', 'weird', 0)")


def test_files_built_on_first_download_are_listed_then_kept_within_a_limit(store):
    rec = store.add_plan({})
    store.start_plan(rec.id)
    assert store.finish_plan(rec.id, {}, None, {"plan.json": b"{}"}, b"view", inputs=b"i" * 100,
                             buildable=["a.stl", "b.fold", "plan.json"])
    assert store.plan_files(rec.id) == {"a.stl": None, "b.fold": None, "plan.json": 2}
    assert store.get_plan(rec.id).files == ["a.stl", "b.fold", "plan.json"]
    assert store.buildable(rec.id, "a.stl") and not store.buildable(rec.id, "plan.json")
    assert store.plan_inputs(rec.id) == b"i" * 100
    assert store.plan_stored_bytes(rec.id) == 2 + 100 + 4
    assert not store.cache_plan_file(rec.id, "a.stl", b"x" * 50, limit=120)  # 102 + 50 > 120
    assert store.cache_plan_file(rec.id, "a.stl", b"x" * 10, limit=120)
    assert not store.cache_plan_file(rec.id, "a.stl", b"y" * 10)  # kept once
    assert not store.cache_plan_file(rec.id, "other.stl", b"y")  # not one of the plan's files
    assert store.plan_file(rec.id, "a.stl") == b"x" * 10
    assert store.plan_files(rec.id) == {"a.stl": 10, "b.fold": None, "plan.json": 2}
