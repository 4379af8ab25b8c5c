"""app/store.py: atomic records, byte-for-byte blobs, recovery of interrupted plans."""

import os
import sqlite3
import threading

import pytest

from app.store import MAX_ATTEMPTS, Store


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


def test_recover_requeues_then_fails(tmp_path):
    path = tmp_path / "db.sqlite"
    s = Store(path)
    rec = s.add_plan({})
    queued = s.add_plan({})
    for attempt in range(1, MAX_ATTEMPTS + 1):
        assert s.start_plan(rec.id)
        s.close()
        s = Store(path)  # "restart" while running
        ids = s.recover()
        if attempt < MAX_ATTEMPTS:
            assert ids == [rec.id, queued.id] and s.get_plan(rec.id).status == "queued"
        else:
            r = s.get_plan(rec.id)
            assert r.status == "failed" and "interrupted" in r.error and ids == [queued.id]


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
