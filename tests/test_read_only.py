"""``selffold serve --read-only`` (docs/design.md §5): designs and plans cannot be created, changed
or deleted (403 with a message saying why), samples and existing designs and plans stay readable,
and the read-only server runs beside the one that owns the data directory."""

from app.cli import build_parser
from app.deps import READ_ONLY_MESSAGE
from test_api import design_doc, make_client, upload, wait_plan


def test_read_only_server_refuses_writes_and_serves_reads(tmp_path):
    with make_client(tmp_path) as owner:  # the owning server holds the data directory's lock
        did = upload(owner, design_doc()).json()["id"]
        pid = owner.post("/api/plans", json={"designs": [did]}).json()["id"]
        assert wait_plan(owner, pid)[0]["status"] == "done"
        files = owner.get(f"/api/plans/{pid}/files").json()

        with make_client(tmp_path, read_only=True) as ro:
            # reads: samples, the existing design and plan, their files
            assert ro.get("/api/health").status_code == 200
            samples = ro.get("/api/samples").json()
            assert ro.get(f"/api/samples/{samples[0]['name']}").status_code == 200
            assert ro.get(f"/api/designs/{did}").status_code == 200
            assert ro.get(f"/api/designs/{did}/source").status_code == 200
            assert ro.get(f"/api/plans/{pid}").json()["status"] == "done"
            assert ro.get(f"/api/plans/{pid}/files").json() == files
            assert [d["id"] for d in ro.get("/api/designs").json()] == [did]

            # writes: 403 with the reason, nothing changed
            writes = [
                upload(ro, design_doc(name="new")),
                ro.delete(f"/api/designs/{did}"),
                ro.post(f"/api/designs/{did}/motion", files={"file": ("m.csv", b"time\n0\n", "text/csv")}),
                ro.delete(f"/api/designs/{did}/motion"),
                ro.post("/api/plans", json={"designs": [did]}),
                ro.post(f"/api/plans/{pid}/rerun"),
            ]
            for r in writes:
                assert r.status_code == 403, (r.request.method, r.request.url, r.text)
                assert r.json()["detail"] == READ_ONLY_MESSAGE
            assert "read-only" in READ_ONLY_MESSAGE and "can still be read" in READ_ONLY_MESSAGE
            assert [d["id"] for d in ro.get("/api/designs").json()] == [did]
            assert [p["id"] for p in ro.get("/api/plans").json()] == [pid]

        # the owner still writes
        assert upload(owner, design_doc(name="later")).status_code == 201


def test_serve_has_a_read_only_flag():
    assert build_parser().parse_args(["serve", "--read-only"]).read_only is True
    assert build_parser().parse_args(["serve"]).read_only is False
