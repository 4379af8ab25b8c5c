"""Design JSON (selffold.design/1), read_design_bytes and load_design."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.design import Crease, Design
from planner.errors import DesignError, FormatError, SelffoldError
from planner.formats import load_design, read_design_bytes, read_design_json, write_design_json
from planner.folded_state import folded_state
from planner.formats.design_json import design_to_dict, long_creases
from planner.sheet import sheet_for
from helpers import random_designs

TRAY = {
    "schema": "selffold.design/1",
    "name": "tray",
    "sheet": {"nx": 4, "ny": 4},
    "creases": [{"from": [1, 1], "to": [3, 1], "angle": 90}, {"from": [0, 0], "to": [1, 1], "angle": -180}],
}




@settings(max_examples=60, deadline=None)
@given(random_designs(description=st.text(max_size=20)))
def test_round_trip_is_exact(design):
    back = read_design_json(write_design_json(design), "r.json")
    assert back.sheet == design.sheet
    assert np.array_equal(back.fold_angles, design.fold_angles)
    assert back.description == design.description


@settings(max_examples=60, deadline=None)
@given(random_designs(), st.data())
def test_root_round_trip_folds_identically(design, data):
    """A design with any root tile reads back with that root and folds to identical placements."""
    root = data.draw(st.integers(0, design.sheet.num_faces - 1))
    design = dataclasses.replace(design, root=root)
    back = read_design_json(write_design_json(design), "r.json")
    assert back.root == root
    a, b = folded_state(design), folded_state(back)
    assert np.array_equal(a.tile_rotations, b.tile_rotations) and np.array_equal(a.tile_translations, b.tile_translations)


def test_root_is_written_as_its_sorted_corners_and_optional():
    airplane = load_design("airplane")
    assert airplane.root == 30
    doc = design_to_dict(airplane)
    assert doc["root"] == [[1, 7], [2, 7], [2, 8]]
    assert read_design_json(json.dumps(doc), "a.json").root == 30
    doc["root"] = [[2, 8], [1, 7], [2, 7]]  # any order
    assert read_design_json(json.dumps(doc), "a.json").root == 30
    assert read_design_json(write_design_json(airplane), "a.json").root == 30
    assert "root" not in design_to_dict(Design.from_creases("t", 2, 2, []))
    assert read_design_json(json.dumps(TRAY), "t.json").root is None  # absent: the centre tile


def test_long_creases_are_merged_and_split_back():
    d = Design.from_creases("t", 4, 4, [Crease((0, 2), (4, 2), -90), Crease((1, 0), (1, 4), 90)])
    runs = long_creases(d)
    # The vertical is one run; the horizontal meets it at (1, 2) but keeps one angle: one run.
    assert sorted(runs) == [((0, 2), (4, 2), -90.0), ((1, 0), (1, 4), 90.0)]
    doc = json.loads(write_design_json(d))
    assert len(doc["creases"]) == 2
    assert np.array_equal(read_design_json(write_design_json(d)).fold_angles, d.fold_angles)


def test_reads_the_documented_example():
    d = read_design_json(json.dumps(TRAY), "tray.json")
    s = d.sheet
    assert (s.nx, s.ny) == (4, 4) and d.name == "tray"
    assert d.fold_angles[s.edge_at((1, 1), (2, 1))] == 90 and d.fold_angles[s.edge_at((2, 1), (3, 1))] == 90
    assert d.fold_angles[s.edge_at((0, 0), (1, 1))] == -180
    assert len(d.creases) == 3


def _bad(**changes):
    doc = json.loads(json.dumps(TRAY))
    for path, value in changes.items():
        node = doc
        keys = path.split("__")
        for k in keys[:-1]:
            node = node[int(k)] if k.isdigit() else node[k]
        last = keys[-1]
        if value is KeyError:
            del node[last]
        else:
            node[int(last) if last.isdigit() else last] = value
    return json.dumps(doc)


@pytest.mark.parametrize(
    "text, error, fragments",
    [
        ('{"schema": "selffold.design/1",\n "name": "x", "sheet": {"nx": 4', FormatError, ["f.json:2:", "invalid JSON"]),
        ("[1, 2]", FormatError, ["f.json", "top level"]),
        (_bad(schema="selffold.design/9"), FormatError, ["unsupported schema version", "selffold.design/1"]),
        (_bad(schema=KeyError), FormatError, ['missing "schema"']),
        (_bad(creases=KeyError), FormatError, ["missing required key 'creases'"]),
        (_bad(sheet__nx="4"), FormatError, ["f.json: sheet.nx", "integer"]),
        (_bad(sheet__ny=2.5), FormatError, ["sheet.ny", "integer"]),
        (_bad(sheet__nx=0), DesignError, ["f.json: sheet", "at least 1"]),
        (_bad(sheet__nx=10_000), DesignError, ["f.json: sheet", "larger than"]),
        (_bad(name=7), FormatError, ["f.json: name"]),
        (_bad(creases={"a": 1}), FormatError, ["f.json: creases", "list"]),
        (_bad(creases__1="crease"), FormatError, ["f.json: creases[1]"]),
        (_bad(creases__1__angle="90"), FormatError, ["creases[1].angle", "number"]),
        (_bad(creases__1__angle=True), FormatError, ["creases[1].angle"]),
        (_bad(creases__1__angle=270), DesignError, ["creases[1].angle", "outside [-180, 180]"]),
        (_bad(creases__1__from=[0]), FormatError, ["creases[1].from", "[i, j]"]),
        (_bad(creases__1__to=[0.5, 1]), FormatError, ["creases[1].to", "integer"]),
        (_bad(creases__1__to=KeyError), FormatError, ["creases[1]", "missing required key 'to'"]),
        (_bad(creases__1__to=[5, 5]), DesignError, ["creases[1] (0,0)-(5,5)", "off the 4×4 sheet"]),
        (_bad(creases__1__to=[2, 1]), DesignError, ["creases[1]", "neither along a grid line"]),
        (_bad(creases__1__from=[1, 0], creases__1__to=[0, 1]), DesignError, ["creases[1]", "other diagonal"]),
        (_bad(creases__1__from=[0, 0], creases__1__to=[4, 0]), DesignError, ["creases[1]", "boundary"]),
        (_bad(creases__1__from=[2, 1], creases__1__to=[3, 1]), DesignError, ["creases[1]", "inconsistent", "creases[0]"]),
        (_bad(colour="red"), FormatError, ["unknown key 'colour'"]),
        (_bad(root=5), FormatError, ["f.json: root", "three corners"]),
        (_bad(root=[[0, 0], [1, 0]]), FormatError, ["f.json: root", "three corners"]),
        (_bad(root=[[0, 0], [1, 0], [1, "1"]]), FormatError, ["f.json: root[2]", "integer"]),
        (_bad(root=[[0, 0], [1, 0], [0, 1]]), DesignError, ["f.json: root", "(0,0), (0,1), (1,0) is not a tile", "other diagonal"]),
        (_bad(root=[[0, 0], [2, 0], [2, 2]]), DesignError, ["f.json: root", "not a tile of the box-pleat grid"]),
        (_bad(root=[[3, 3], [4, 3], [4, 5]]), DesignError, ["f.json: root", "corner (4,5) is off the 4×4 sheet"]),
        (_bad(root=[[0, 0], [0, 0], [1, 1]]), DesignError, ["f.json: root", "three distinct corners"]),
    ],
)
def test_malformed_input_gives_one_located_error(text, error, fragments):
    with pytest.raises(error) as info:
        read_design_json(text, "f.json")
    message = str(info.value)
    for f in fragments:
        assert f in message, message
    assert "\n" not in message


def test_nan_and_duplicate_keys_are_refused():
    with pytest.raises(FormatError, match="NaN"):
        read_design_json(_bad().replace('"angle": 90', '"angle": NaN'), "f.json")
    with pytest.raises(FormatError, match="duplicate key 'name'"):
        read_design_json('{"name": "a", "name": "b"}', "f.json")


def test_read_design_bytes_dispatch_and_limits(tmp_path):
    data = json.dumps(TRAY).encode()
    assert read_design_bytes(data, "tray.json").name == "tray"
    assert read_design_bytes(data, "no-extension").name == "tray"  # sniffed
    with pytest.raises(FormatError, match="not UTF-8"):
        read_design_bytes(b'{"name": "\xff"}', "x.json")
    with pytest.raises(FormatError, match="MB limit"):
        read_design_bytes(b" " * (5 * 2**20 + 1), "big.json")
    fold = b'{"file_spec": 1.1, "vertices_coords": [[0, 0], [1, 0], [1, 1], [0, 1]], "edges_vertices": [[0, 1], [1, 2], [2, 3], [3, 0]], "edges_assignment": ["B", "B", "B", "B"]}'
    assert read_design_bytes(fold, "square.json").sheet == sheet_for(1, 1)  # FOLD saved as .json
    with pytest.raises(FormatError, match="this is a FOLD file"):
        read_design_json(fold.decode(), "square.json")
    with pytest.raises(FormatError, match="unrecognised"):
        read_design_bytes(b"hello", "notes.txt")
    path = tmp_path / "tray.json"
    path.write_bytes(data)
    assert load_design(str(path)).name == "tray"
    with pytest.raises(FormatError, match="no such file"):
        load_design(str(tmp_path / "missing.json"))
    with pytest.raises(SelffoldError):
        load_design("surely-not-a-sample-name")
