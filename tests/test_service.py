"""The service under bad input, load and faults (docs/design.md §5): no blocked event loop, no
5xx, crash-safe jobs, one server per data directory, bounded work, messages a person reads.

Most tests run the app in-process on the stand-in pipeline of ``test_api``; the crash and
second-server tests start real server processes and ``kill -9`` them.
"""

import json
import math
import os
import random
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import pytest

from app.store import DataDirInUse
from planner import limits
from planner.errors import PlanningError
from test_api import design_doc, line_plan, make_client, upload, wait_plan

ROOT = Path(__file__).resolve().parent.parent
TESTS = Path(__file__).resolve().parent


# ----------------------------------------------------------------- stand-in pipelines
class SlowFiles:
    """A plan whose files take a while to write (to watch the progress bar meanwhile)."""

    def __init__(self, plan, seconds):
        self._plan, self._seconds = plan, seconds

    def __getattr__(self, name):
        return getattr(self._plan, name)

    def files(self):
        time.sleep(self._seconds)
        return self._plan.files()


def service_plan(designs, **kw):
    """line_plan, plus: "wall" fails with a long multi-line message, "slow-files" writes slowly,
    "crawl" reports progress for a long time (a plan to interrupt)."""
    name = designs[0].name
    if name == "wall":
        raise PlanningError("no threading exists: group 3 conflicts with group 5\n" + "conflict: hinge (1,2)-(1,3) "
                            "must be crossed from the top and from the bottom\n" * 60, "threading")
    if name == "crawl":
        marker = Path(os.environ["SELFFOLD_TEST_MARKER"])
        for k in range(600):
            marker.write_text(f"{os.getpid()} {k}\n")
            kw["progress"]("continuous plan", k / 600)
            time.sleep(0.1)
    plan = line_plan(designs, **kw)
    if name == "slow-files":
        return SlowFiles(plan, 0.6)
    return plan


@pytest.fixture
def client(tmp_path):
    with make_client(tmp_path, plan_fn=service_plan) as c:
        yield c


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# ------------------------------------------------------------ no blocked event loop
def big_svg(n=45000, seed=1) -> bytes:
    """A ~2.9 MB SVG of unit crease paths that takes seconds to read: <path> elements go through the
    reader's element-by-element path (runs of plain <line> elements are read as arrays, too fast
    to keep a worker busy)."""
    rnd = random.Random(seed)
    lines = ['<svg xmlns="http://www.w3.org/2000/svg">']
    for _ in range(n):
        x, y = rnd.randint(1, 63), rnd.randint(0, 63)
        lines.append(f'<path d="M {x} {y} L {x} {y + 1}" stroke="#ff0000" stroke-opacity="1"/>')
    lines.append("</svg>")
    return "\n".join(lines).encode()


@pytest.fixture
def process_client(tmp_path):
    """The app as ``selffold serve`` runs it: uploads and plans in worker processes."""
    with make_client(tmp_path, jobs_mode="process", workers=1, plan_fn="test_service:service_plan") as c:
        yield c


def health_during_upload(client, data, name="big.svg"):
    """(upload response, its seconds, sorted health latencies in seconds while it ran)."""
    done = threading.Event()
    result = {}

    def post():
        t0 = time.perf_counter()
        result["r"] = upload(client, data, name)
        result["seconds"] = time.perf_counter() - t0
        done.set()

    th = threading.Thread(target=post)
    th.start()
    time.sleep(0.3)  # the upload is being parsed now
    latencies = []
    while not done.is_set():
        t0 = time.perf_counter()
        assert client.get("/api/health").status_code == 200
        latencies.append(time.perf_counter() - t0)
        time.sleep(0.02)
    th.join()
    return result["r"], result["seconds"], sorted(latencies)


def test_health_answers_while_a_big_upload_is_parsed(process_client):
    data = big_svg()
    assert len(data) < limits.MAX_UPLOAD_BYTES
    process_client.get("/api/health")
    time.sleep(1.0)  # the upload workers have started
    r, seconds, latencies = health_during_upload(process_client, data)
    assert r.status_code in (201, 400, 422), r.text
    assert seconds > 0.8, "the upload was too quick to test anything"
    assert len(latencies) >= 5
    p95 = latencies[min(len(latencies) - 1, int(0.95 * len(latencies)))]
    assert p95 <= 0.1 and latencies[-1] < 0.5, (p95, latencies[-1], seconds)


def test_upload_time_limit_kills_the_parse(tmp_path, monkeypatch):
    monkeypatch.setattr(limits, "MAX_UPLOAD_SECONDS", 0.3)
    with make_client(tmp_path, jobs_mode="process", workers=1, plan_fn="test_service:service_plan") as c:
        time.sleep(1.5)  # the upload workers have started
        r = upload(c, big_svg(), "big.svg")
        assert r.status_code == 422 and "longer than the limit of 0.3 s" in r.json()["detail"]
        assert c.get("/api/designs").json() == []
        ok = upload(c, design_doc(), "fold.json")  # a fresh worker replaced the killed one
        assert ok.status_code == 201, ok.text


# ------------------------------------------------------------------------ no 500s
def test_non_latin1_file_name_downloads(client):
    name = "船-ü x.json"
    r = upload(client, design_doc(), name)
    assert r.status_code == 201, r.text
    did = r.json()["id"]
    assert r.json()["filename"] == name
    src = client.get(f"/api/designs/{did}/source")
    assert src.status_code == 200 and src.content == design_doc()
    cd = src.headers["content-disposition"]
    assert cd.startswith('attachment; filename="') and cd.isascii()
    assert "filename*=UTF-8''%E8%88%B9-%C3%BC%20x.json" in cd
    assert client.get("/api/health").status_code == 200  # the connection still serves


def test_content_disposition_escapes():
    from app.routers.common import content_disposition

    assert content_disposition("inline", "a.svg") == 'inline; filename="a.svg"'
    assert content_disposition("inline", 'a"b\\c.svg') == 'inline; filename="a\\"b\\\\c.svg"; filename*=UTF-8\'\'a%22b%5Cc.svg'
    cd = content_disposition("attachment", "ü\r\nX-Evil: 1.json")
    assert "\r" not in cd and "\n" not in cd and cd.encode("latin-1")


def test_ascii_file_name_header_unchanged(client):
    did = upload(client, design_doc(), "fold.json").json()["id"]
    assert client.get(f"/api/designs/{did}/source").headers["content-disposition"] == 'attachment; filename="fold.json"'


def test_bad_path_parameters_are_404_not_500(client):
    did = upload(client, design_doc(name="wall2")).json()["id"]
    pid = client.post("/api/plans", json={"designs": [did]}).json()["id"]
    assert wait_plan(client, pid)[0]["status"] == "done"
    for bad in ("²", "٣", "00000000000000000000000001", "-1", "1e3", "%00", "%2E%2E", "%F0%9F%98%80"):
        r = client.get(f"/api/plans/{pid}/animation/{bad}")
        assert r.status_code == 404, (bad, r.status_code, r.text)
        assert "wall2" in r.json()["detail"]
    for url in ("/api/designs/%C2%B2", "/api/designs/%00/source", "/api/plans/%FF", "/api/samples/%C2%B2",
                f"/api/plans/{pid}/files/%00", f"/api/plans/{pid}/files/..%2F..%2Fetc", f"/api/plans/{pid}/view?samples=-5",
                f"/api/plans/{pid}/view?samples=99999999999999999999"):
        r = client.get(url)
        assert r.status_code in (200, 404, 422), (url, r.status_code, r.text)
        if r.status_code != 200:
            assert isinstance(r.json()["detail"], str)


def test_random_path_parameters_never_500(client):
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    did = upload(client, design_doc(name="wall3")).json()["id"]
    pid = client.post("/api/plans", json={"designs": [did]}).json()["id"]
    wait_plan(client, pid)
    routes = ["/api/designs/{}", "/api/designs/{}/source", "/api/plans/{}", "/api/plans/{}/files",
              "/api/plans/{}/view", "/api/samples/{}", f"/api/plans/{pid}/files/{{}}", f"/api/plans/{pid}/animation/{{}}"]
    from urllib.parse import quote

    @settings(max_examples=80, deadline=None, suppress_health_check=list(HealthCheck))
    @given(route=st.sampled_from(routes), part=st.text(min_size=1, max_size=30))
    def check(route, part):
        r = client.get(route.format(quote(part, safe="")))
        assert r.status_code < 500, (route, part, r.status_code, r.text)

    check()


# ------------------------------------------------------------------ bounded work
def test_limits_are_shown_in_health(client):
    h = client.get("/api/health").json()
    assert h["limits"] == limits.as_dict()
    assert h["limits"]["max_name_chars"] == 200 and h["limits"]["max_epsilon"] == 45
    assert h["store_bytes"] > 0 and h["warnings"] == []


def test_sheet_larger_than_the_web_limit_refused(client):
    side = limits.MAX_WEB_SIDE
    r = upload(client, design_doc(nx=side + 1, ny=side + 1, creases=()), "big.json")
    assert r.status_code == 422 and f"limit of {side}×{side}" in r.json()["detail"]
    assert upload(client, design_doc(nx=side, ny=4, creases=()), "ok.json").status_code == 201


def test_name_longer_than_the_limit_refused(client):
    n = limits.MAX_NAME_CHARS
    r = upload(client, design_doc(name="x" * 100_000), "long.json")
    assert r.status_code == 422
    d = r.json()["detail"]
    assert "100000 characters" in d and f"limit of {n}" in d and len(d) < 300
    assert upload(client, design_doc(name="x" * n), "ok.json").status_code == 201
    r = upload(client, design_doc(), "f" * 300 + ".json")
    assert r.status_code == 422 and "file name" in r.json()["detail"]


def test_designs_per_plan_limit(client):
    n = limits.MAX_PLAN_DESIGNS
    did = upload(client, design_doc()).json()["id"]
    r = client.post("/api/plans", json={"designs": [did] * (n + 1)})
    assert r.status_code == 422
    assert r.json()["detail"] == f"designs: a plan combines at most {n} designs, got {n + 1}"


def test_plan_time_limit(tmp_path, monkeypatch):
    monkeypatch.setattr(limits, "MAX_PLAN_SECONDS", 0.2)
    with make_client(tmp_path, plan_fn=service_plan) as c:
        did = upload(c, design_doc(name="slow")).json()["id"]
        final, _ = wait_plan(c, c.post("/api/plans", json={"designs": [did]}).json()["id"])
        assert final["status"] == "failed" and final["error"].startswith("time limit")
        assert "0.2 s" in final["error"] and final["files"] == []


def test_plan_output_limit(tmp_path, monkeypatch):
    monkeypatch.setattr(limits, "MAX_PLAN_OUTPUT_BYTES", 10)
    with make_client(tmp_path, plan_fn=service_plan) as c:
        did = upload(c, design_doc()).json()["id"]
        final, _ = wait_plan(c, c.post("/api/plans", json={"designs": [did]}).json()["id"])
        assert final["status"] == "failed" and final["error"].startswith("output limit")
        assert c.get(f"/api/plans/{final['id']}/files").json() == []


# ---------------------------------------------------------------------- messages
@pytest.mark.parametrize("value", ["NaN", "Infinity", "-Infinity"])
def test_epsilon_not_finite(client, value):
    r = client.post("/api/plans", content=f'{{"designs": ["tray"], "epsilon": {value}}}'.encode(),
                    headers={"content-type": "application/json"})
    assert r.status_code == 422 and r.json()["detail"] == "epsilon must be a finite number of degrees"


def test_epsilon_out_of_range_says_the_range(client):
    r = client.post("/api/plans", json={"designs": ["tray"], "epsilon": 45})
    assert r.status_code == 422 and r.json()["detail"] == "epsilon must be above 0 and below 45 degrees, got 45"


def test_malformed_json_body_says_line_and_column(client):
    r = client.post("/api/plans", content=b'{"designs": ["tray"],\n  "epsilon": }',
                    headers={"content-type": "application/json"})
    assert r.status_code == 422
    assert r.json()["detail"].startswith("request body: not valid JSON at line 2 column 14")


def test_empty_file_name_is_a_clear_message(client):
    r = client.post("/api/designs", files={"file": ("", design_doc(), "application/json")})
    assert r.status_code == 422
    d = r.json()["detail"]
    assert "no file name" in d and "UploadFile" not in d


def test_upload_warns_about_a_45_degree_crease(client):
    r = upload(client, design_doc(name="half", creases=(((2, 0), (2, 4), 45),)), "half.json")
    assert r.status_code == 201, r.text
    (msg,) = r.json()["validation"]["messages"]
    assert "4 creases not at 0/±90/±180°" in msg and "at 45°" in msg and "hinge (2," in msg
    ok = upload(client, design_doc(name="right"), "right.json").json()
    assert ok["validation"]["messages"] == []


def test_failed_plan_error_is_one_line_with_details(client):
    did = upload(client, design_doc(name="wall")).json()["id"]
    final, _ = wait_plan(client, client.post("/api/plans", json={"designs": [did]}).json()["id"])
    assert final["status"] == "failed"
    assert "\n" not in final["error"] and len(final["error"]) <= 200
    assert final["error"].startswith("threading: no threading exists")
    assert len(final["error_detail"]) > 2000 and final["error_detail"].count("\n") >= 60


def test_bug_keeps_its_traceback_in_details(client):
    did = upload(client, design_doc(name="bug")).json()["id"]
    final, _ = wait_plan(client, client.post("/api/plans", json={"designs": [did]}).json()["id"])
    assert final["error"] == "internal error in the planner: RuntimeError: a planner bug"
    assert "Traceback" in final["error_detail"] and "line_plan" in final["error_detail"]


def test_progress_is_below_full_while_files_are_written(client):
    did = upload(client, design_doc(name="slow-files")).json()["id"]
    final, seen = wait_plan(client, client.post("/api/plans", json={"designs": [did]}).json()["id"])
    assert final["status"] == "done" and final["progress"] == 1.0
    writing = [p for s, p, stage in seen if s == "running" and stage == "writing files"]
    assert writing, seen
    assert max(writing) <= 0.9
    assert all(p < 1.0 for s, p, _ in seen if s == "running")
    assert "done" not in {stage for s, _, stage in seen if s == "running"}  # the pipeline's "done" is not shown


# ------------------------------------------------- crash-safe jobs, one server per --data
def _start_server(data: Path, port: int, marker: Path) -> subprocess.Popen:
    code = (
        "import sys, uvicorn\n"
        f"sys.path[:0] = [{str(ROOT)!r}, {str(TESTS)!r}]\n"
        "from app.server import create_app\n"
        f"app = create_app({str(data)!r}, workers=1, plan_fn='test_service:service_plan')\n"
        f"uvicorn.run(app, host='127.0.0.1', port={port}, log_level='warning')\n"
    )
    env = dict(os.environ, SELFFOLD_TEST_MARKER=str(marker))
    return subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)


def _get(port, path, timeout=60):
    t0 = time.time()
    while True:
        try:
            return json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=5).read())
        except OSError:
            if time.time() - t0 > timeout:
                raise
            time.sleep(0.2)


def _post(port, path, body: dict):
    req = urllib.request.Request(f"http://127.0.0.1:{port}{path}", data=json.dumps(body).encode(),
                                 headers={"content-type": "application/json"})
    return json.loads(urllib.request.urlopen(req, timeout=30).read())


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is dead too
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def test_kill_9_server_kills_workers_and_fails_the_plan(tmp_path):
    data, marker = tmp_path / "data", tmp_path / "marker"
    port = free_port()
    proc = _start_server(data, port, marker)
    try:
        _get(port, "/api/health")
        from app.store import Store

        s = Store(data / "selffold.db")  # a design named "crawl", stored directly
        doc = design_doc(name="crawl")
        rec = s.add_design("crawl", "crawl.json", 4, 4, doc, doc, {"valid": True, "creases": 4, "mountains": 0,
                                                                     "valleys": 4, "max_closure": 0.0})
        s.close()
        pid = _post(port, "/api/plans", {"designs": [rec.id]})["id"]
        t0 = time.time()
        while not marker.exists() and time.time() - t0 < 60:
            time.sleep(0.1)
        worker = int(marker.read_text().split()[0])
        assert worker != proc.pid and _alive(worker)
        assert _get(port, f"/api/plans/{pid}")["status"] == "running"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        t0 = time.time()
        while _alive(worker) and time.time() - t0 < 10:
            time.sleep(0.1)
        assert not _alive(worker), "the worker outlived its server"
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
    proc2 = _start_server(data, port, marker)  # the lock died with the first server
    try:
        plan = _get(port, f"/api/plans/{pid}")
        assert plan["status"] == "failed" and "interrupted" in plan["error"] and "re-run it" in plan["error"]
        before = marker.read_text()
        time.sleep(1.0)
        assert marker.read_text() == before  # nobody runs it again
        assert _get(port, f"/api/plans/{pid}")["status"] == "failed"
    finally:
        proc2.kill()
        proc2.wait()


def test_second_server_on_one_data_directory_exits_2(tmp_path):
    ports = free_port(), free_port()
    cli = [sys.executable, "-m", "app.cli", "serve", "--data", str(tmp_path), "--viewer-port", "0"]
    first = subprocess.Popen(cli + ["--port", str(ports[0])], cwd=ROOT, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        assert first.stdout.readline().startswith("selffold: open http://")
        second = subprocess.run(cli + ["--port", str(ports[1])], cwd=ROOT, capture_output=True, text=True, timeout=60)
        assert second.returncode == 2, second.stderr
        assert f"is in use by process {first.pid}" in second.stderr
        assert second.stderr.startswith("selffold: error: data directory") and "Traceback" not in second.stderr
        assert _get(ports[0], "/api/health")["status"] == "ok"  # the first one is untouched
    finally:
        first.send_signal(signal.SIGTERM)
        first.communicate(timeout=20)


def test_second_app_in_one_process_is_refused(tmp_path):
    with make_client(tmp_path):
        with pytest.raises(DataDirInUse):
            with make_client(tmp_path / "." ) as c2:  # the same directory, spelled differently
                c2.get("/api/health")


def test_finite_limits():
    for k, v in limits.as_dict().items():
        assert v > 0 and math.isfinite(v), k


# ------------------------------------------------- heavy files built on first download
PLANNED: list = []


def capturing_plan(designs, **kw):
    """The real pipeline, keeping each Plan it returns (to compare downloads with Plan.files())."""
    from planner.pipeline import plan

    p = plan(designs, **kw)
    PLANNED.append(p)
    return p


def _real_plan(c, designs, model="edge"):
    PLANNED.clear()
    final, _ = wait_plan(c, c.post("/api/plans", json={"designs": designs, "model": model}).json()["id"], timeout=300)
    assert final["status"] == "done", final
    return final["id"], PLANNED[-1]


def test_heavy_files_are_built_on_first_download_with_the_same_bytes(tmp_path):
    with make_client(tmp_path, plan_fn=capturing_plan) as c:
        pid, plan = _real_plan(c, ["bench", "table", "tray8"])
        store = c.app.state.store
        expected = plan.files()
        stored_before = store.plan_stored_bytes(pid)
        listed = {f["name"]: f["size"] for f in c.get(f"/api/plans/{pid}/files").json()}
        assert set(listed) == set(expected)  # every file listed, built or not
        assert {n for n, s in listed.items() if s is not None} == {"plan.json", "phases.csv", "bom.csv"}
        for heavy in ("motion-bench.fold", "execution-table.fold", "tray8.stl", "tray8.glb", "fabrication.dxf",
                      "fabrication.svg", "groups.svg", "crease-table.svg"):
            assert listed[heavy] is None, heavy
        # the store keeps under half of what the files take
        full = sum(len(b) for b in expected.values()) + len(store.plan_view(pid))
        assert stored_before <= full / 2, (stored_before, full)
        for name, data in expected.items():  # byte for byte what Plan.files() gives, first and second time
            r = c.get(f"/api/plans/{pid}/files/{name}")
            assert r.status_code == 200 and r.content == data, name
        assert {f["name"]: f["size"] for f in c.get(f"/api/plans/{pid}/files").json()} == \
            {n: len(b) for n, b in expected.items()}  # now kept, sizes known
        for name in ("motion-bench.fold", "fabrication.dxf"):
            assert c.get(f"/api/plans/{pid}/files/{name}").content == expected[name]
        assert c.get(f"/api/plans/{pid}/files/nope.stl").status_code == 404


def test_files_rebuilt_from_stored_inputs_match_plan_files_thread_model():
    from app.jobs import plan_file_builders, plan_from_inputs, plan_inputs_bytes
    from planner.pipeline import plan
    from planner.samples import load_sample

    p = plan([load_sample("tray"), load_sample("tray")], model="thread")
    expected = p.files()
    assert "threads.svg" in expected and "fabrication.dxf" in expected
    again = plan_from_inputs(plan_inputs_bytes(p))
    builders = plan_file_builders(again)
    assert list(builders) == list(expected)
    assert {n: b() for n, b in builders.items()} == expected


def test_stored_inputs_refuse_anything_but_the_plan():
    import lzma
    import pickle

    from app.jobs import INPUTS_FORMAT, plan_from_inputs

    evil = INPUTS_FORMAT + lzma.compress(pickle.dumps(os.system))  # a callable, not a planner class
    with pytest.raises(pickle.UnpicklingError, match="posix.system is not allowed"):
        plan_from_inputs(evil)
    with pytest.raises(ValueError):
        plan_from_inputs(b"not inputs")


def test_built_files_are_kept_only_within_the_output_limit(tmp_path, monkeypatch):
    with make_client(tmp_path, plan_fn=capturing_plan) as c:
        pid, plan = _real_plan(c, ["tray"])
        store = c.app.state.store
        expected = plan.files()
        # an output limit that the stored inputs fit in, but not the inputs and the motion
        monkeypatch.setattr(c.app.state.jobs, "output_limit", store.plan_stored_bytes(pid) + 10)
        r = c.get(f"/api/plans/{pid}/files/motion-tray.fold")
        assert r.status_code == 200 and r.content == expected["motion-tray.fold"]  # served, not kept
        assert {f["name"]: f["size"] for f in c.get(f"/api/plans/{pid}/files").json()}["motion-tray.fold"] is None
        monkeypatch.setattr(c.app.state.jobs, "output_limit", limits.MAX_PLAN_OUTPUT_BYTES)
        assert c.get(f"/api/plans/{pid}/files/motion-tray.fold").content == expected["motion-tray.fold"]
        assert store.plan_files(pid)["motion-tray.fold"] == len(expected["motion-tray.fold"])


def test_read_only_server_builds_but_does_not_keep(tmp_path):
    with make_client(tmp_path, plan_fn=capturing_plan) as c:
        pid, plan = _real_plan(c, ["tray"])
        expected = plan.files()
    with make_client(tmp_path, plan_fn=capturing_plan, read_only=True) as c:
        r = c.get(f"/api/plans/{pid}/files/tray.glb")
        assert r.status_code == 200 and r.content == expected["tray.glb"]
        assert c.app.state.store.plan_files(pid)["tray.glb"] is None


def test_plan_output_limit_counts_stored_inputs(tmp_path, monkeypatch):
    monkeypatch.setattr(limits, "MAX_PLAN_OUTPUT_BYTES", 50_000)  # plan.json and the inputs of a tray exceed it
    with make_client(tmp_path, plan_fn=capturing_plan) as c:
        final, _ = wait_plan(c, c.post("/api/plans", json={"designs": ["tray"]}).json()["id"], timeout=300)
        assert final["status"] == "failed" and final["error"].startswith("output limit"), final
        assert "limit of 0 MB" not in final["error"]
        assert c.get(f"/api/plans/{final['id']}/files").json() == []


def test_heavy_file_built_in_a_worker_process(tmp_path):
    """As ``selffold serve`` runs: the file is built in an upload worker process, off the server's GIL."""
    from app.jobs import plan_from_inputs

    with make_client(tmp_path, jobs_mode="process", workers=1, plan_fn="planner.pipeline:plan") as c:
        final, _ = wait_plan(c, c.post("/api/plans", json={"designs": ["tray"]}).json()["id"], timeout=300)
        assert final["status"] == "done", final
        store = c.app.state.store
        expected = plan_from_inputs(store.plan_inputs(final["id"])).files()
        for name in ("execution-tray.fold", "tray.stl", "fabrication.svg"):
            r = c.get(f"/api/plans/{final['id']}/files/{name}")
            assert r.status_code == 200 and r.content == expected[name], name
            assert store.plan_files(final["id"])[name] == len(expected[name])
