"""User-supplied motions in the web app: ``/api/designs/{id}/motion`` (upload, read, download,
delete), refusals with their frame / vertex / tiles / line, the store's migration, and plans that
follow the uploaded motion instead of planning one (docs/design.md §5)."""

import json
import sqlite3
import time

import pytest
from fastapi.testclient import TestClient

from app.server import create_app
from app.store import SCHEMA_VERSION, Store
from planner import limits
from planner.design import Crease, Design
from planner.formats.design_json import write_design_json
from planner.formats.fold import write_motion_fold
from planner.user_motion import motion_from_csv

# Two independent walls on a 4 × 4 sheet (x = 1 and x = 3 fold +90°): the planner folds them
# together (one phase); a motion may fold them one after the other.
WALLS = Design.from_creases("walls", 4, 4, [Crease((1, 0), (1, 4), 90), Crease((3, 0), (3, 4), 90)])
LEFT_FIRST = "time,(1,0)-(1,4),(3,0)-(3,4)\n0,0,0\n1,90,0\n2,90,90\n"
RIGHT_FIRST = "time,(1,0)-(1,4),(3,0)-(3,4)\n0,0,0\n1,0,90\n2,90,90\n"
# 3 × 1 strip, both flaps valley +180 (tests/test_user_motion.py): L folds, R folds on top,
# then L goes down and comes back through R.
STRIP = Design.from_creases("strip", 3, 1, [Crease((1, 0), (1, 1), 180), Crease((2, 0), (2, 1), 180)])
STRIP_CROSSING = "time,(1,0)-(1,1),(2,0)-(2,1)\n0,0,0\n1,180,0\n2,180,180\n3,90,180\n4,180,180\n"


def make_client(tmp_path, **kw):
    kw.setdefault("jobs_mode", "thread")
    return TestClient(create_app(tmp_path, **kw), raise_server_exceptions=False)


@pytest.fixture
def client(tmp_path):
    with make_client(tmp_path) as c:
        yield c


def add_design(client, design=WALLS):
    r = client.post("/api/designs", files={"file": (f"{design.name}.json", write_design_json(design).encode(),
                                                    "application/json")})
    assert r.status_code == 201, r.text
    return r.json()["id"]


def post_motion(client, did, data, filename="motion.csv"):
    if isinstance(data, str):
        data = data.encode()
    return client.post(f"/api/designs/{did}/motion", files={"file": (filename, data, "application/octet-stream")})


def wait_plan(client, pid, timeout=120):
    t0 = time.time()
    while time.time() - t0 < timeout:
        r = client.get(f"/api/plans/{pid}").json()
        if r["status"] in ("done", "failed"):
            return r
        time.sleep(0.05)
    raise AssertionError(f"plan {pid} did not finish")


# ------------------------------------------------------------------------- the routes
def test_motion_upload_read_download_delete(client):
    did = add_design(client)
    r = post_motion(client, did, LEFT_FIRST, "left-first.csv")
    assert r.status_code == 201, r.text
    m = r.json()
    assert m["design_id"] == did and m["filename"] == "left-first.csv" and m["frames"] == 3
    assert m["samples"] > 3 and m["max_closure"] <= 1e-9 and 0 < m["max_step_deg"] <= 3.0
    assert client.get(f"/api/designs/{did}/motion").json() == m
    assert client.get(f"/api/designs/{did}").json()["motion"] == m
    assert [d["motion"] for d in client.get("/api/designs").json()] == [m]
    src = client.get(m["source"])
    assert src.status_code == 200 and src.content == LEFT_FIRST.encode()
    assert "left-first.csv" in src.headers["content-disposition"]
    # a second upload replaces the first
    r2 = post_motion(client, did, RIGHT_FIRST, "right-first.csv")
    assert r2.status_code == 201 and client.get(f"/api/designs/{did}/motion").json()["filename"] == "right-first.csv"
    assert client.delete(f"/api/designs/{did}/motion").status_code == 204
    r = client.get(f"/api/designs/{did}/motion")
    assert r.status_code == 404 and "has no motion" in r.json()["detail"]
    assert client.get(f"/api/designs/{did}").json()["motion"] is None
    assert client.delete(f"/api/designs/{did}/motion").status_code == 404
    assert post_motion(client, "no-such-id", LEFT_FIRST).status_code == 404


def test_fold_motion_as_selffold_motion_writes_it(client):
    from planner.continuous import continuous_plan

    did = add_design(client)
    text = write_motion_fold(continuous_plan(WALLS))
    r = post_motion(client, did, text, "motion-walls.fold")
    assert r.status_code == 201, r.text
    assert r.json()["frames"] >= 2


def test_deleting_the_design_deletes_its_motion(client, tmp_path):
    did = add_design(client)
    assert post_motion(client, did, LEFT_FIRST).status_code == 201
    assert client.delete(f"/api/designs/{did}").status_code == 204
    assert client.get(f"/api/designs/{did}/motion").status_code == 404
    db = sqlite3.connect(tmp_path / "selffold.db") if (tmp_path / "selffold.db").exists() else None
    if db is not None:
        assert db.execute("SELECT count(*) FROM design_motions").fetchone()[0] == 0


def _off_manifold():
    """LEFT_FIRST with the frame on line 3 broken: one unit hinge of the left wall at 45°."""
    return "time,(1,0)-(1,1),(1,1)-(1,4),(3,0)-(3,4)\n0,0,0,0\n1,45,90,0\n2,90,90,90\n"


@pytest.mark.parametrize("what, filename, data, status, words", [
    ("non-closing frame", "m.csv", _off_manifold(), 422,
     [r"m.csv: line 3", "off the constraint manifold", "vertex (1,1) does not close"]),
    ("not starting flat", "m.csv", "time,(1,0)-(1,4),(3,0)-(3,4)\n0,10,0\n1,90,90\n", 422,
     ["m.csv: line 2", "does not start flat", "(1,0)-(1,1)"]),
    ("not ending at the design", "m.csv", "time,(1,0)-(1,4),(3,0)-(3,4)\n0,0,0\n1,90,45\n", 422,
     ["m.csv: line 3", "does not end at the design"]),
    ("beyond 180", "m.csv", "time,(1,0)-(1,4),(3,0)-(3,4)\n0,0,0\n1,190,0\n2,90,90\n", 422, ["beyond ±180°"]),
    ("malformed line", "m.csv", "time,(1,0)-(1,4),(3,0)-(3,4)\n0,0,0\n0.5,45,x\n1,90,90\n", 400,
     ["m.csv: line 3", "'x' is not a number"]),
    ("short line", "m.csv", "time,(1,0)-(1,4),(3,0)-(3,4)\n0,0,0\n0.5,45\n1,90,90\n", 400,
     ["m.csv: line 3", "expected 3 cells, got 2"]),
    ("hinge off the sheet", "m.csv", "time,(1,0)-(1,8)\n0,0\n1,90\n", 400, ["m.csv: line 1"]),
    ("not a motion", "m.bin", b"\x00\xff\xfe", 400, ["not UTF-8"]),
    ("unknown format", "m.xyz", "whatever", 400, ["unknown motion format"]),
    ("empty", "m.csv", "  \n", 400, ["empty"]),
])
def test_bad_motions_are_refused_with_where_and_store_nothing(client, what, filename, data, status, words):
    did = add_design(client)
    r = post_motion(client, did, data, filename)
    assert r.status_code == status, (what, r.text)
    detail = r.json()["detail"]
    for w in words:
        assert w in detail, (what, detail)
    assert client.get(f"/api/designs/{did}/motion").status_code == 404


def test_crossing_tiles_are_refused_with_the_tile_pair(client):
    did = add_design(client, STRIP)
    r = post_motion(client, did, STRIP_CROSSING, "strip.csv")
    assert r.status_code == 422, r.text
    detail = r.json()["detail"]
    assert detail.startswith("strip.csv: line ") and "pass through each other" in detail
    assert detail.count("tile (") == 2  # the pair, each by its corners


def test_motion_of_another_sheet_is_refused(client):
    """A FOLD motion of the 4 × 4 walls attached to a 4 × 2 design: the sheet sizes are named."""
    other = Design.from_creases("narrow", 4, 2, [Crease((1, 0), (1, 2), 90), Crease((3, 0), (3, 2), 90)])
    did = add_design(client, other)
    text = write_motion_fold(motion_from_csv(WALLS, LEFT_FIRST, "walls.csv"))
    r = post_motion(client, did, text, "walls.fold")
    assert r.status_code == 400, r.text
    assert "4×4 sheet" in r.json()["detail"] and "4×2" in r.json()["detail"]


def test_motion_upload_size_limit_and_file_name(client, monkeypatch):
    did = add_design(client)
    # a motion may be larger than a design file (every frame's coordinates): 5 MB + 1 is stored
    text = write_motion_fold(motion_from_csv(WALLS, LEFT_FIRST, "walls.csv"))
    padded = (text[:-1] + " " * limits.MAX_UPLOAD_BYTES + text[-1]).encode()
    r = post_motion(client, did, padded, "walls.fold")
    assert r.status_code == 201, r.text[:300]
    assert client.get("/api/health").json()["limits"]["max_motion_bytes"] == limits.MAX_MOTION_BYTES
    monkeypatch.setattr(limits, "MAX_MOTION_BYTES", 100_000)
    big = b"time,(1,0)-(1,4)\n" + b"0,0\n" * (100_000 // 4 + 1)
    r = post_motion(client, did, big, "big.csv")
    assert r.status_code == 413 and "100000" in r.json()["detail"]
    r = client.post(f"/api/designs/{did}/motion", files={"file": ("", LEFT_FIRST.encode(), "text/csv")})
    assert r.status_code == 422 and "motion" in r.json()["detail"]


def test_openapi_lists_the_motion_routes(client):
    paths = client.get("/openapi.json").json()["paths"]
    assert set(paths["/api/designs/{design_id}/motion"]) == {"get", "post", "delete"}
    assert "get" in paths["/api/designs/{design_id}/motion/source"]


# ------------------------------------------------------------------------ the store
OLD_SCHEMA = """
CREATE TABLE designs (id TEXT PRIMARY KEY, name TEXT NOT NULL, filename TEXT NOT NULL, nx INTEGER NOT NULL,
    ny INTEGER NOT NULL, source BLOB NOT NULL, design_json BLOB NOT NULL, validation TEXT NOT NULL,
    created REAL NOT NULL);
CREATE TABLE plans (id TEXT PRIMARY KEY, request TEXT NOT NULL, status TEXT NOT NULL, progress REAL NOT NULL
    DEFAULT 0, stage TEXT NOT NULL DEFAULT '', metrics TEXT, report TEXT, error TEXT, attempts INTEGER NOT NULL
    DEFAULT 0, created REAL NOT NULL, finished REAL);
"""


def test_a_database_from_before_motions_is_migrated(tmp_path):
    path = tmp_path / "old.db"
    db = sqlite3.connect(path)
    db.executescript(OLD_SCHEMA)
    db.execute("INSERT INTO designs VALUES (?,?,?,?,?,?,?,?,?)",
               ("d1", "walls", "walls.json", 4, 4, b"{}", write_design_json(WALLS).encode(), "{}", 1.0))
    db.commit()
    db.close()
    store = Store(path)
    try:
        assert store.get_design("d1").name == "walls"  # kept
        assert store.set_motion("d1", "m.csv", b"src", b"npz", {"frames": 3}).filename == "m.csv"
        assert store.get_motion("d1").source == b"src"
        assert store.set_motion("gone", "m.csv", b"", b"", {}) is None
        assert store.delete_design("d1") and store.get_motion("d1") is None  # cascades
        version = store._conn().execute("PRAGMA user_version").fetchone()[0]
        assert version == SCHEMA_VERSION
    finally:
        store.close()
    Store(path).close()  # opening a migrated database again changes nothing


# ------------------------------------------------------------------------ plans
def _phase_hinges(plan_json):
    return [sorted(f["hinge"][0][0] for f in ph["folds"]) for ph in plan_json["designs"][0]["phases"]]


def test_plans_follow_the_uploaded_motion(tmp_path):
    """The real pipeline in the worker: planned, the walls fold together (one phase); with a
    motion folding the left wall first, the phases are left wall then right wall; with the right
    first, the other way round. The plan says which designs used a user motion."""
    pytest.importorskip("planner.pipeline")
    with make_client(tmp_path, plan_fn="planner.pipeline:plan") as client:
        did = add_design(client)

        def run(expect_user):
            r = client.post("/api/plans", json={"designs": [did], "objective": "none"})
            assert r.status_code == 202, r.text
            rec = wait_plan(client, r.json()["id"])
            assert rec["status"] == "done", rec["error"]
            assert rec["report"]["user_motions"] == (["walls"] if expect_user else [])
            assert rec["request"]["user_motions"] == (["walls"] if expect_user else [])
            doc = json.loads(client.get(f"/api/plans/{rec['id']}/files/plan.json").content)
            assert doc["designs"][0]["user_motion"] is expect_user
            # which method made the motion, in the plan's report and in plan.json
            method = "user" if expect_user else "unfolding"
            assert rec["report"]["motion_methods"] == {"walls": method}
            assert doc["designs"][0]["motion_method"] == method
            return _phase_hinges(doc)

        planned = run(False)
        assert len(planned) == 1 and set(planned[0]) == {1, 3}
        assert post_motion(client, did, LEFT_FIRST, "left.csv").status_code == 201
        left = run(True)
        assert post_motion(client, did, RIGHT_FIRST, "right.csv").status_code == 201
        right = run(True)
        assert [set(p) for p in left] == [{1}, {3}] and [set(p) for p in right] == [{3}, {1}]
        # detached: planned again
        assert client.delete(f"/api/designs/{did}/motion").status_code == 204
        assert run(False) == planned


def test_plan_time_limit_is_checked_and_reaches_the_sampling_fallback(tmp_path, monkeypatch):
    """``time_limit`` of POST /api/plans: refused outside (0, MAX_SAMPLING_SECONDS] with a 422
    naming it; a good one is stored with the request and handed to the continuous planner as the
    sampling fallback's budget (the default when it is not given)."""
    import planner.pipeline as pipeline
    from helpers import spy_time_limits

    seen = spy_time_limits(monkeypatch, pipeline)
    with make_client(tmp_path, plan_fn="planner.pipeline:plan") as client:
        for bad in (0, -1, limits.MAX_SAMPLING_SECONDS + 1, "soon", True):
            r = client.post("/api/plans", json={"designs": ["tray"], "time_limit": bad})
            assert r.status_code == 422, (bad, r.text)
            assert "time_limit" in r.text
        for given, expected in ((7.5, 7.5), (None, limits.SAMPLING_SECONDS)):
            body = {"designs": ["tray"], "objective": "none"}
            if given is not None:
                body["time_limit"] = given
            r = client.post("/api/plans", json=body)
            assert r.status_code == 202, r.text
            rec = wait_plan(client, r.json()["id"])
            assert rec["status"] == "done", rec["error"]
            assert rec["request"]["time_limit"] == expected
            assert seen[-1] == expected
