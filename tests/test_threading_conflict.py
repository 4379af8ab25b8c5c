"""When no threading exists, the conflict is drawn on the crease pattern (docs/design.md §3.6):
``threading-conflict.svg`` highlights exactly the hinges and holes of the implication cycle, and a
failed web plan keeps it as its file (docs/design.md §5)."""

import json
import time
import xml.etree.ElementTree as ET

import pytest

from planner.drawings import threading_conflict_svg
from planner.sheet import Sheet
from planner.threads import NoThreadingError, threading_plan

SVG = "{http://www.w3.org/2000/svg}"

#: Two designs on a 2 × 1 sheet folding the same two hinges, one all valley, the other all
#: mountain: the holes at (0,0), (1,0) and (1,1) cannot serve the four folds (no threading).
VALLEYS = {"schema": "selffold.design/1", "name": "valleys", "sheet": {"nx": 2, "ny": 1},
           "creases": [{"from": [1, 0], "to": [1, 1], "angle": 180}, {"from": [0, 0], "to": [1, 1], "angle": 180}]}
MOUNTAINS = dict(VALLEYS, name="mountains", creases=[dict(c, angle=-180) for c in VALLEYS["creases"]])
HINGES = {"(1,0)-(1,1)", "(0,0)-(1,1)"}


def _highlighted(svg: str):
    root = ET.fromstring(svg)
    hinges = [e.get("data-hinge") for e in root.iter(f"{SVG}line") if e.get("class") == "conflict-hinge"]
    holes = [(e.get("data-tile"), e.get("data-corner")) for e in root.iter(f"{SVG}circle") if e.get("class") == "conflict-hole"]
    creases = [e for e in root.iter(f"{SVG}line") if (e.get("class") or "").startswith("crease ")]
    return hinges, holes, creases


def _name(h):
    (a, b), (c, d) = h
    return f"({a},{b})-({c},{d})"


def _conflict(sheet, groups, ids):
    with pytest.raises(NoThreadingError) as info:
        threading_plan(sheet, groups, group_ids=ids)
    return info.value.conflict


def test_the_drawing_highlights_exactly_the_conflicting_hinges_and_holes():
    sheet = Sheet(2, 1)
    a, b = sheet.edge_at((1, 0), (1, 1)), sheet.edge_at((0, 0), (1, 1))
    groups = [[(a, 180.0), (b, 180.0)], [(a, -180.0), (b, -180.0)]]
    conflict = _conflict(sheet, groups, ["valleys", "mountains"])
    svg = threading_conflict_svg(conflict)
    assert svg == conflict.svg()
    hinges, holes, creases = _highlighted(svg)
    # one halo per hinge of the cycle, no other hinge
    assert sorted(hinges) == sorted({_name(h) for h, _ in conflict.creases}) == sorted(HINGES)
    assert len(hinges) == len(set(hinges))
    # each hinge of the conflict is needed: without either one's folds the rest is threadable
    for e in (a, b):
        threading_plan(sheet, [[f for f in g if f[0] != e] for g in groups], group_ids=["valleys", "mountains"])
    # the holes of the cycle, each once, on the tiles beside the conflicting hinges
    named = {("".join(f"({x},{y})" for x, y in t), f"({v[0]},{v[1]})") for t, v in conflict.holes}
    assert sorted(holes) == sorted(named) and len(holes) == len(conflict.holes) > 0
    # every fold the threading had to close is drawn (the hinge in two groups twice), in the paper's colours
    assert len(creases) == 4
    assert sorted(e.get("class") for e in creases) == ["crease mountain"] * 2 + ["crease valley"] * 2
    # and the cycle's steps are written under the sheet
    root = ET.fromstring(svg)
    text = " ".join("".join(t.itertext()) for t in root.iter(f"{SVG}text") if t.get("class") == "step")
    assert "closing the" in text and text.count("closed at") >= len(conflict.steps) // 2


def test_a_hinge_in_three_groups_is_the_one_hinge_highlighted():
    sheet = Sheet(3, 3)
    e = sheet.edge_at((1, 1), (2, 2))
    other = sheet.edge_at((1, 0), (1, 1))  # folded by one group only: drawn, not in the conflict
    groups = [[(e, 180.0), (other, 180.0)], [(e, -180.0)], [(e, 180.0)]]
    conflict = _conflict(sheet, groups, [1, 2, 3])
    hinges, holes, creases = _highlighted(conflict.svg())
    assert hinges == ["(1,1)-(2,2)"]
    assert len(creases) == 4  # the unrelated fold is drawn, not highlighted


def test_a_failed_web_plan_keeps_the_conflict_drawing(tmp_path):
    """Through the API and the real pipeline: the thread plan of the two designs fails, its
    one-line error says no threading exists, and its one file is the drawing."""
    pytest.importorskip("planner.pipeline")
    from fastapi.testclient import TestClient

    from app.server import create_app

    with TestClient(create_app(tmp_path / "data", jobs_mode="thread", workers=1)) as client:
        ids = []
        for doc in (VALLEYS, MOUNTAINS):
            r = client.post("/api/designs", files={"file": (f"{doc['name']}.json", json.dumps(doc).encode())})
            assert r.status_code == 201, r.text
            ids.append(r.json()["id"])
        r = client.post("/api/plans", json={"designs": ids, "model": "thread", "objective": "none"})
        assert r.status_code == 202, r.text
        pid = r.json()["id"]
        t0 = time.time()
        while (p := client.get(f"/api/plans/{pid}").json())["status"] not in ("done", "failed"):
            assert time.time() - t0 < 120
            time.sleep(0.2)
        assert p["status"] == "failed" and "no threading exists" in p["error"], p
        assert p["files"] == ["threading-conflict.svg"]
        r = client.get(f"/api/plans/{pid}/files/threading-conflict.svg")
        assert r.status_code == 200 and r.headers["content-type"].startswith("image/svg+xml")
        hinges, holes, _ = _highlighted(r.text)
        # the hinges the error names, exactly
        named = {h for h in HINGES if h in p["error_detail"] or h in p["error"]}
        assert sorted(hinges) == sorted(named) == sorted(HINGES) and holes
