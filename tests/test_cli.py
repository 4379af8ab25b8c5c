"""The command line: success paths write what they say; bad input is one line and exit code 2."""

import json
import subprocess
import sys

import numpy as np
import pytest

from app.cli import main
from planner.design import Crease, Design
from planner.formats.design_json import write_design_json


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def tray_file(tmp_path):
    from helpers import tray4

    p = tmp_path / "tray.json"
    p.write_text(write_design_json(tray4("inside")))
    return p


def test_fold_writes_a_folded_form_matching_the_design(capsys, tmp_path, tray_file):
    out = tmp_path / "tray.fold"
    code, stdout, err = run(capsys, "fold", str(tray_file), "-o", str(out))
    assert code == 0, err
    fold = json.loads(out.read_text())
    frames = fold.get("file_frames", [])
    folded = [f for f in frames if "foldedForm" in f.get("frame_classes", [])]
    assert folded, "a foldedForm frame"
    coords = np.array(folded[0].get("vertices_coords", fold["vertices_coords"]), float)
    assert coords.shape[1] == 3
    # the sheet corner (0,0) sits on a wall-top midpoint (DESIGN §2), up to the file's vertex order
    assert np.isclose(np.linalg.norm(coords - [2, 1, 1], axis=1), 0, atol=1e-9).any()
    angles = sorted(a for a in fold["edges_foldAngle"] if a)
    assert angles.count(-180) == 4 and angles.count(180) == 4 and angles.count(90) == 8 + 4


def test_validate_accepts_a_valid_design(capsys, tray_file):
    code, out, err = run(capsys, "validate", str(tray_file))
    assert code == 0, err
    assert "closure: ok" in out


def test_validate_rejects_a_design_that_does_not_close(capsys, tmp_path):
    bad = Design.from_creases("bad", 4, 4, [Crease((0, 2), (2, 2), 90)])
    p = tmp_path / "bad.json"
    p.write_text(write_design_json(bad))
    code, out, err = run(capsys, "validate", str(p))
    assert code == 2
    assert "vertex (2,2)" in out
    assert err.count("\n") == 1 and "bad" in err


@pytest.mark.parametrize(
    "content,needle",
    [
        ('{"schema": "selffold.design/1", "name": "x", "sheet": {"nx": 4, "ny": 4}, "creases": [{"from": [0, 1], "to": [4, 2], "angle": 90}]}', "creases[0]"),
        ('{"schema": "selffold.design/1", "name": "x", "sheet": {"nx": 4, "ny": 4}, "creases": [', "x.json:1:"),
        ("not json at all", "x.json"),
    ],
)
def test_bad_files_exit_2_with_one_line(capsys, tmp_path, content, needle):
    p = tmp_path / "x.json"
    p.write_text(content)
    code, out, err = run(capsys, "validate", str(p))
    assert code == 2
    assert err.strip().count("\n") == 0
    assert needle in err
    assert "Traceback" not in err


def test_missing_file_and_unknown_sample(capsys):
    code, _, err = run(capsys, "validate", "no-such-design")
    assert code == 2 and "no-such-design" in err


def test_unwritable_output(capsys, tmp_path, tray_file):
    blocker = tmp_path / "file"
    blocker.write_text("")
    code, _, err = run(capsys, "fold", str(tray_file), "-o", str(blocker / "x.fold"))
    assert code == 2 and "cannot write" in err


def test_convert_round_trips_through_every_format(capsys, tmp_path, tray_file):
    from planner.formats import load_design

    original = load_design(str(tray_file))
    for ext in ("fold", "svg", "json"):
        out = tmp_path / f"t.{ext}"
        code, _, err = run(capsys, "convert", str(tray_file), "-o", str(out))
        assert code == 0, err
        again = load_design(str(out))
        assert (again.sheet.nx, again.sheet.ny) == (4, 4)
        assert np.allclose(again.fold_angles, original.fold_angles)


def test_samples_lists_every_sample_and_each_validates(capsys):
    from planner.samples import sample_names

    code, out, _ = run(capsys, "samples")
    assert code == 0
    names = sample_names()
    assert {"tray", "table", "airplane", "boat", "bench", "cup", "elephant"} <= set(names)
    for name in names:
        assert name in out
        code, vout, err = run(capsys, "validate", name)
        assert code == 0, (name, vout, err)


def test_console_script_usage_error_is_exit_2():
    r = subprocess.run([sys.executable, "-m", "app.cli", "fold"], capture_output=True, text=True)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
