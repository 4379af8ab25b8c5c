"""User-supplied motions (planner/user_motion.py): CSV and FOLD, accepted or refused correctly."""

import numpy as np
import pytest

from helpers import tray4
from planner.continuous import continuous_plan, simple_fold_design
from planner.design import Crease, Design
from planner.errors import FormatError, PlanningError
from planner.user_motion import motion_from_csv, motion_from_fold, validate_motion


def _csv(design, motion, hinges=None, every=1, decimals=9):
    s = design.sheet
    hinges = design.creases if hinges is None else hinges
    head = ["time"] + ["({},{})-({},{})".format(*s.edge_name(e)[0], *s.edge_name(e)[1]) for e in hinges]
    lines = [",".join(head)]
    idx = list(range(0, motion.num_samples, every))
    if idx[-1] != motion.num_samples - 1:
        idx.append(motion.num_samples - 1)
    for k in idx:
        lines.append(",".join([f"{motion.times[k]:.9f}"] + [f"{motion.fold_angles[k, e]:.{decimals}f}" for e in hinges]))
    return "\n".join(lines) + "\n"


def test_planned_tray_motion_round_trips_through_csv():
    d = tray4()
    m = continuous_plan(d, check_penetration=False)
    got = motion_from_csv(d, "# tray, planned\n" + _csv(d, m, every=3), "tray.csv")
    assert np.array_equal(got.fold_angles[-1], d.fold_angles) and np.all(got.fold_angles[0] == 0)
    assert got.closure.max() <= 1e-10  # polished onto the manifold
    assert np.abs(np.diff(got.fold_angles, axis=0)).max() <= 2.0 + 1e-9  # joined where frames are sparse
    assert got.info["strategy"] == "user-supplied"


def test_csv_long_crease_names_and_spaced_names():
    d = simple_fold_design("half", 4, 4, [("x", 2, 90)])
    text = "time,\"(2,0)-(2,4)\"\n0,0\n0.5,45\n1,90\n"
    m = motion_from_csv(d, text, "half.csv")
    assert m.fold_angles.shape[1] == d.sheet.num_edges
    text2 = "time,2 0 2 4\n0,0\n1,90\n"  # one big step: frames are inserted every ≤ 2°
    m2 = motion_from_csv(d, text2, "half.csv")
    assert m2.num_samples >= 46


def test_off_manifold_frame_is_refused_with_its_line_and_vertex():
    d = tray4()
    m = continuous_plan(d, check_penetration=False)
    text = _csv(d, m, every=10).splitlines()
    # bend one crease of the frame on line 5 by 3°: that frame no longer closes
    cells = text[4].split(",")
    cells[1] = f"{float(cells[1]) + 3:.6f}"
    text[4] = ",".join(cells)
    with pytest.raises(PlanningError, match=r"line 5: frame is off the constraint manifold: vertex \(\d,\d\)"):
        motion_from_csv(d, "\n".join(text), "tray.csv")


def test_motion_must_start_flat_and_end_at_the_design():
    d = simple_fold_design("half", 4, 4, [("x", 2, 90)])
    with pytest.raises(PlanningError, match="does not end at the design"):
        motion_from_csv(d, "time,(2,0)-(2,4)\n0,0\n1,80\n", "m.csv")
    with pytest.raises(PlanningError, match="does not start flat"):
        motion_from_csv(d, "time,(2,0)-(2,4)\n0,10\n1,90\n", "m.csv")
    with pytest.raises(PlanningError, match="beyond ±180"):
        motion_from_csv(d, "time,(2,0)-(2,4)\n0,0\n0.5,190\n1,90\n", "m.csv")


def test_malformed_csv_is_a_format_error_with_its_line():
    d = simple_fold_design("half", 4, 4, [("x", 2, 90)])
    with pytest.raises(FormatError, match="line 1"):
        motion_from_csv(d, "t,(2,0)-(2,4)\n0,0\n", "m.csv")
    with pytest.raises(FormatError, match="line 3.*not a number"):
        motion_from_csv(d, "time,(2,0)-(2,4)\n0,0\n1,abc\n", "m.csv")
    with pytest.raises(FormatError, match="not a hinge name"):
        motion_from_csv(d, "time,hinge\n0,0\n", "m.csv")
    with pytest.raises(FormatError, match="not a hinge of the box-pleat grid"):
        motion_from_csv(d, "time,(0,1)-(1,0)\n0,0\n", "m.csv")  # square (0,0) carries "/"
    with pytest.raises(FormatError, match="does not increase"):
        motion_from_csv(d, "time,(2,0)-(2,4)\n0,0\n0,90\n", "m.csv")


def test_layers_passing_through_each_other_are_refused():
    """3 × 1 strip, both flaps valley +180: folding L then R then unfolding L sweeps L through R."""
    d = Design.from_creases("strip", 3, 1, [Crease((1, 0), (1, 1), 180), Crease((2, 0), (2, 1), 180)])
    good = "time,(1,0)-(1,1),(2,0)-(2,1)\n0,0,0\n1,180,0\n2,180,180\n"
    m = motion_from_csv(d, good, "strip.csv")
    assert np.array_equal(m.fold_angles[-1], d.fold_angles)
    # same end state, but L goes down again and comes back after R is on top of it
    bad = "time,(1,0)-(1,1),(2,0)-(2,1)\n0,0,0\n1,180,0\n2,180,180\n3,90,180\n4,180,180\n"
    with pytest.raises(PlanningError, match=r"strip.csv: line \d: tile \(.*pass through each other"):
        motion_from_csv(d, bad, "strip.csv")


def test_fold_file_frames_with_angles_and_with_coordinates():
    from planner.formats.fold import write_motion_fold

    d = simple_fold_design("stack", 4, 4, [("x", 2, 180), ("y", 2, -180), ("x", 1, 90)])
    m = continuous_plan(d, check_penetration=False)
    text = write_motion_fold(m)
    got = motion_from_fold(d, text, "stack.fold")
    assert np.array_equal(got.fold_angles[-1], d.fold_angles)
    assert got.closure.max() <= 1e-10
    # the same frames with coordinates only (angles derived from the 3-D positions)
    import json

    doc = json.loads(text)
    for f in doc["file_frames"]:
        if "foldedForm" in f.get("frame_classes", []):
            f.pop("edges_foldAngle", None)
    got2 = motion_from_fold(d, json.dumps(doc), "stack.fold")
    assert np.abs(got2.fold_angles - got.fold_angles).max() < 1e-4


def test_validate_motion_refuses_wrong_shapes():
    d = simple_fold_design("half", 4, 4, [("x", 2, 90)])
    with pytest.raises(FormatError):
        validate_motion(d, [0.0], np.zeros((1, d.sheet.num_edges)))
