"""User-supplied motions (planner/user_motion.py): CSV and FOLD, accepted or refused correctly; the
same validation in plan(motions=...) and on the command line (validate --motion, plan --motion)."""

import numpy as np
import pytest

from helpers import tray4
from planner.continuous import continuous_plan, simple_fold_design
from planner.design import Crease, Design, unit_hinges
from planner.errors import DesignError, FormatError, PlanningError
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


ROUNDED = [(n, 4) for n in ("airplane", "bench", "boat", "cup", "elephant", "table", "tray", "tray8")] + [
    ("boat", 5), ("boat", 3), ("cup", 3), ("table", 3), ("airplane", 3)]


@pytest.mark.parametrize("name,decimals", ROUNDED, ids=[f"{n}-{k}" for n, k in ROUNDED])
def test_a_planned_motion_written_with_few_decimals_reads_back(name, decimals):
    """Angles rounded to 1e-3° … 1e-5° (what other tools write): every frame closes within
    USER_CLOSURE_TOL, flat and folded-flat hinges snap back exactly, the stacked layers of the
    folded strips do not read as passing through each other, and the accepted motion is the
    planned one to within the rounding."""
    from planner.samples import load_sample

    d = load_sample(name)  # the boat's 5- and 3-decimal copies were refused before
    m = continuous_plan(d)
    got = motion_from_csv(d, _csv(d, m, decimals=decimals), "rounded.csv")
    assert got.closure.max() <= 1e-9 and got.num_samples == m.num_samples
    assert np.abs(got.fold_angles - m.fold_angles).max() <= 10 ** -decimals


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


def test_fold_frame_whose_angles_and_coordinates_disagree_is_refused():
    """A frame carrying both edges_foldAngle and 3-D vertices_coords must describe one shape: the
    coordinates of another frame (here the last) under a middle frame's angles are refused with the
    frame (file_frames[k] is FOLD frame k + 1) and a hinge; coordinates rounded to three decimals
    still agree."""
    import json

    from planner.formats.fold import write_motion_fold

    d = simple_fold_design("stack", 4, 4, [("x", 2, 180), ("y", 2, -180), ("x", 1, 90)])
    doc = json.loads(write_motion_fold(continuous_plan(d, check_penetration=False)))
    folded = [i for i, f in enumerate(doc["file_frames"]) if "foldedForm" in f.get("frame_classes", [])]
    mid = folded[len(folded) // 2]
    rounded = json.loads(json.dumps(doc))
    for f in rounded["file_frames"]:
        if "vertices_coords" in f and "foldedForm" in f.get("frame_classes", []):
            f["vertices_coords"] = [[round(c, 3) for c in p] for p in f["vertices_coords"]]
    assert motion_from_fold(d, json.dumps(rounded), "stack.fold").closure.max() <= 1e-9
    doc["file_frames"][mid]["vertices_coords"] = doc["file_frames"][folded[-1]]["vertices_coords"]
    with pytest.raises(FormatError, match=rf"stack.fold: frame {mid + 1}.*disagree: hinge \(\d+,\d+\)-\(\d+,\d+\) is at"):
        motion_from_fold(d, json.dumps(doc), "stack.fold")


def test_validate_motion_refuses_wrong_shapes():
    d = simple_fold_design("half", 4, 4, [("x", 2, 90)])
    with pytest.raises(FormatError):
        validate_motion(d, [0.0], np.zeros((1, d.sheet.num_edges)))


# ------------------------------------------------------------------ the accepted motion itself
WALLS = Design.from_creases("walls", 4, 4, [Crease((1, 0), (1, 4), 90), Crease((3, 0), (3, 4), 90)])
LEFT_FIRST = "time,(1,0)-(1,4),(3,0)-(3,4)\n0,0,0\n1,90,0\n2,90,90\n"
RIGHT_FIRST = "time,(1,0)-(1,4),(3,0)-(3,4)\n0,0,0\n1,0,90\n2,90,90\n"


def test_accepted_motion_is_rechecked_closure_and_step_limit():
    from planner.user_motion import MAX_STEP, MOTION_CLOSURE_TOL

    m = motion_from_csv(WALLS, LEFT_FIRST, "walls.csv")
    assert m.closure.max() <= MOTION_CLOSURE_TOL and m.info["max_closure"] == m.closure.max()
    assert np.abs(np.diff(m.fold_angles, axis=0)).max() <= MAX_STEP
    # frames joined every 5° are beyond the 3° step limit: refused with the frame and the hinge
    with pytest.raises(PlanningError, match=r"walls.csv: line 3: hinge \(1,\d\)-\(1,\d\) moves 5° in one step, more "
                                            r"than the step limit of 3°"):
        motion_from_csv(WALLS, LEFT_FIRST, "walls.csv", max_gap=5.0)


def test_read_motion_by_extension_and_size_limit(monkeypatch, tmp_path):
    from planner import limits
    from planner.formats.fold import write_motion_fold
    from planner.user_motion import load_motion, read_motion

    m = read_motion(WALLS, LEFT_FIRST.encode(), "walls.csv")
    fold = write_motion_fold(m)
    assert np.allclose(read_motion(WALLS, fold.encode(), "walls.fold").fold_angles[-1], WALLS.fold_angles)
    assert read_motion(WALLS, fold, "motion").num_samples >= 2  # no extension: '{' is FOLD
    with pytest.raises(FormatError, match="unknown motion format .svg"):
        read_motion(WALLS, b"<svg/>", "m.svg")
    with pytest.raises(FormatError, match="not UTF-8"):
        read_motion(WALLS, b"\xff\xfe", "m.csv")
    with pytest.raises(FormatError, match="m.csv: cannot read"):
        load_motion(WALLS, tmp_path / "m.csv")
    p = tmp_path / "big.csv"
    p.write_text(LEFT_FIRST)
    monkeypatch.setattr(limits, "MAX_MOTION_BYTES", 10)
    with pytest.raises(FormatError, match=r"big.csv: the motion file is \d+ bytes, larger than the limit of 10 bytes"):
        load_motion(WALLS, p)


def test_motion_bytes_round_trip_exactly():
    from planner.user_motion import motion_arrays, motion_bytes

    m = motion_from_csv(WALLS, LEFT_FIRST, "walls.csv")
    t, a = motion_arrays(WALLS, motion_bytes(m))
    assert np.array_equal(t, m.times) and np.array_equal(a, m.fold_angles)
    with pytest.raises(FormatError, match="4×4 sheet, the design on 2×2"):
        motion_arrays(Design.from_creases("small", 2, 2, []), motion_bytes(m))
    with pytest.raises(FormatError, match="cannot be read"):
        motion_arrays(WALLS, b"not a motion")


# ------------------------------------------------------------------------ in plans
def _phase_walls(p):
    """Per phase of the plan's first design, the x of the walls it folds."""
    s = p.sheet
    return [{s.edge_name(int(e))[0][0] for e in ph.edges} for ph in p.phases[0].phases]


def test_plan_phases_follow_the_user_motion():
    """Planned, the two walls fold together; a user motion that folds them one after the other
    (in either order) gives that order as phases; the plan says which designs used a user motion."""
    from planner.pipeline import plan

    planned = plan([WALLS], objective="none")
    assert _phase_walls(planned) == [{1, 3}] and planned.report["user_motions"] == []
    assert planned.plan_json["designs"][0]["user_motion"] is False
    left = plan([WALLS], objective="none", motions=[motion_from_csv(WALLS, LEFT_FIRST, "left.csv")])
    right = plan([WALLS], objective="none", motions=[motion_from_csv(WALLS, RIGHT_FIRST, "right.csv")])
    assert _phase_walls(left) == [{1}, {3}] and _phase_walls(right) == [{3}, {1}]
    assert left.report["user_motions"] == ["walls"] and left.plan_json["designs"][0]["user_motion"] is True
    assert left.motions[0].info["source"] == "left.csv"


def test_plan_recomputes_closure_of_a_motion_it_is_given():
    """A Motion whose closure array claims 0 everywhere but whose frames do not close is refused
    with the frame and the vertex (the array is never trusted)."""
    from planner.motion import Motion
    from planner.pipeline import plan

    s = WALLS.sheet
    t = np.linspace(0, 1, 11)
    a = np.zeros((11, s.num_edges))
    half = unit_hinges(s, (1, 0), (1, 2), "x")  # half of the left wall only
    a[:, half] = 90 * t[:, None]
    a[-1] = WALLS.fold_angles
    with pytest.raises(PlanningError, match=r"motion 0 \(walls\): frame 1: frame is off the constraint manifold: "
                                            r"vertex \(1,2\) does not close"):
        plan([WALLS], motions=[Motion(WALLS, t, a, np.zeros(11))])
    good = motion_from_csv(WALLS, LEFT_FIRST, "left.csv")
    with pytest.raises(PlanningError, match="does not start flat"):
        b = good.fold_angles.copy()
        b[0, unit_hinges(s, (1, 0), (1, 4), "x")] = 5.0  # closes, but is not flat
        plan([WALLS], motions=[Motion(WALLS, good.times, b, np.zeros(len(b)))])
    other = Design.from_creases("narrow", 4, 2, [Crease((1, 0), (1, 2), 90)])
    with pytest.raises(DesignError, match=r"motion 0 \(walls\): the motion is on a 4×2 sheet but the design is 4×4"):
        t2 = np.array([0.0, 1.0])
        plan([WALLS], motions=[Motion(other, t2, np.vstack([0 * other.fold_angles, other.fold_angles]), np.zeros(2))])


# -------------------------------------------------------------------- the command line
def _cli(capsys, *argv):
    from app.cli import main

    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def walls_files(tmp_path):
    from planner.formats.design_json import write_design_json

    (tmp_path / "walls.json").write_text(write_design_json(WALLS))
    (tmp_path / "left.csv").write_text(LEFT_FIRST)
    (tmp_path / "right.csv").write_text(RIGHT_FIRST)
    return tmp_path


def test_cli_validate_motion_good_and_bad(capsys, walls_files, tmp_path):
    from planner.formats.design_json import write_design_json

    w = walls_files / "walls.json"
    code, out, err = _cli(capsys, "validate", w, "--motion", walls_files / "left.csv")
    assert code == 0, err
    assert "motion: ok (left.csv: 3 frames" in out and "no crossing tiles" in out
    bad = {
        "open.csv": ("time,(1,0)-(1,2),(1,2)-(1,4),(3,0)-(3,4)\n0,0,0,0\n1,45,90,0\n2,90,90,90\n",
                     r"open.csv: line 3: frame is off the constraint manifold: vertex \(1,2\) does not close"),
        "lifted.csv": ("time,(1,0)-(1,4),(3,0)-(3,4)\n0,10,0\n1,90,90\n",
                       r"lifted.csv: line 2: the motion does not start flat"),
        "typo.csv": ("time,(1,0)-(1,4),(3,0)-(3,4)\n0,0,0\n\n1,90;90\n", r"typo.csv: line 4: expected 3 cells, got 2"),
        "big.csv": ("time,(1,0)-(1,6)\n0,0\n1,90\n", r"big.csv: line 1: .*\(1,6\)"),
    }
    for name, (text, message) in bad.items():
        (tmp_path / name).write_text(text)
        code, out, err = _cli(capsys, "validate", w, "--motion", tmp_path / name)
        assert code == 2, (name, out)
        line = err.strip()
        assert "\n" not in line and "Traceback" not in line
        assert __import__("re").search(message, line), (name, line)
    # crossing tiles: the tile pair
    strip = Design.from_creases("strip", 3, 1, [Crease((1, 0), (1, 1), 180), Crease((2, 0), (2, 1), 180)])
    (tmp_path / "strip.json").write_text(write_design_json(strip))
    (tmp_path / "strip.csv").write_text("time,(1,0)-(1,1),(2,0)-(2,1)\n0,0,0\n1,180,0\n2,180,180\n3,90,180\n4,180,180\n")
    code, out, err = _cli(capsys, "validate", tmp_path / "strip.json", "--motion", tmp_path / "strip.csv")
    assert code == 2 and err.count("tile (") == 2 and "pass through each other" in err
    # a FOLD motion of another sheet size
    from planner.formats.fold import write_motion_fold

    narrow = Design.from_creases("narrow", 4, 2, [Crease((1, 0), (1, 2), 90)])
    (tmp_path / "narrow.fold").write_text(write_motion_fold(motion_from_csv(narrow, "time,(1,0)-(1,2)\n0,0\n1,90\n")))
    code, out, err = _cli(capsys, "validate", w, "--motion", tmp_path / "narrow.fold")
    assert code == 2 and "the motion is on a 4×2 sheet, the design on 4×4" in err


def test_cli_plan_with_motions(capsys, walls_files, tmp_path):
    import json

    w = walls_files / "walls.json"
    # by the design as given, and by its name; another design planned as usual
    for key in (w, "walls"):
        out_dir = tmp_path / f"out-{'name' if key == 'walls' else 'path'}"
        code, out, err = _cli(capsys, "plan", w, "tray", "--objective", "none", "-q", "-o", out_dir,
                              "--motion", f"{key}={walls_files / 'right.csv'}")
        assert code == 0, err
        assert "walls: user-supplied motion (right.csv: 3 frames" in out
        doc = json.loads((out_dir / "plan.json").read_text())
        assert doc["report"]["user_motions"] == ["walls"]
        assert [d["user_motion"] for d in doc["designs"]] == [True, False]
        walls = [{f["hinge"][0][0] for f in ph["folds"]} for ph in doc["designs"][0]["phases"]]
        assert walls == [{3}, {1}]
    # several --motion flags: a FOLD animation as `selffold motion` writes it for the tray
    code, _, err = _cli(capsys, "motion", "tray", "-q", "-o", tmp_path / "tray.fold")
    assert code == 0, err
    code, out, err = _cli(capsys, "plan", w, "tray", "--objective", "none", "-q", "-o", tmp_path / "both",
                          "--motion", f"walls={walls_files / 'left.csv'}", "--motion", f"tray={tmp_path / 'tray.fold'}")
    assert code == 0, err
    assert json.loads((tmp_path / "both" / "plan.json").read_text())["report"]["user_motions"] == ["walls", "tray"]
    # refusals: exit 2 with one line
    for flags, words in [
        (["--motion", "nope=x.csv"], "'nope' is none of the designs given"),
        (["--motion", "walls"], "expected DESIGN=FILE"),
        (["--motion", f"walls={walls_files / 'left.csv'}", "--motion", f"walls={walls_files / 'right.csv'}"],
         "walls already has a motion"),
        (["--motion", f"walls={tmp_path / 'missing.csv'}"], "missing.csv: cannot read"),
        (["--motion", f"tray={walls_files / 'left.csv'}"], "left.csv: line 4: the motion does not end at the design"),
    ]:
        code, out, err = _cli(capsys, "plan", w, "tray", "-q", "-o", tmp_path / "refused", *flags)
        assert code == 2 and words in err and err.count("\n") == 1, (flags, err)


def test_cli_motion_writes_csv_by_its_suffix_and_it_reads_back(capsys, tmp_path):
    """`selffold motion -o x.csv` writes the CSV the motion reader takes (not FOLD JSON under a
    .csv name); another suffix is refused before any planning; an empty --motion is an error."""
    code, out, err = _cli(capsys, "motion", "tray", "-o", tmp_path / "t.csv", "-q")
    assert code == 0 and (tmp_path / "t.csv").read_text().startswith("time,(")
    code, out, err = _cli(capsys, "validate", "tray", "--motion", tmp_path / "t.csv")
    assert code == 0 and "motion: ok" in out
    from planner.samples import load_sample

    got = motion_from_csv(load_sample("tray"), (tmp_path / "t.csv").read_text(), "t.csv")
    planned = continuous_plan(load_sample("tray"))
    assert got.num_samples == planned.num_samples and np.abs(got.fold_angles - planned.fold_angles).max() <= 1e-12
    code, out, err = _cli(capsys, "motion", "tray", "-o", tmp_path / "t.txt")
    assert code == 2 and "(.fold) or a CSV" in err and not (tmp_path / "t.txt").exists()
    code, out, err = _cli(capsys, "validate", "tray", "--motion", "")
    assert code == 2 and "--motion: no motion file given" in err


def test_a_motion_on_a_refined_grid_is_read_back_onto_the_design():
    """A plan's motion-*.fold is the design's motion refined onto the plan's common sheet: read for
    the design itself it is coarsened (every fine hinge of a coarse one moves with it); a motion that
    bends a hinge no coarse hinge covers is refused saying so."""
    import json

    from planner.formats.fold import write_motion_fold
    from planner.samples import load_sample

    d = load_sample("tray")
    m = continuous_plan(d)
    text = write_motion_fold(m.refined(2), budget=None)
    got = motion_from_fold(d, text, "motion-tray.fold")
    same = motion_from_fold(d, write_motion_fold(m, budget=None), "coarse.fold")  # the same frames, unrefined
    assert got.num_samples == same.num_samples and np.abs(got.fold_angles - same.fold_angles).max() <= 1e-9
    assert np.array_equal(got.fold_angles[-1], d.fold_angles)
    doc = json.loads(text)
    fine = m.refined(2).design.sheet
    inside = np.setdiff1d(np.flatnonzero(fine.edges_is_hinge), d.sheet.refinement_edges(2).ravel())
    assert len(inside)
    # the file's full grid names every fine hinge; bend one inside a coarse cell in the middle frame
    A = m.refined(2).fold_angles.copy()
    A[len(A) // 2 - 3 : len(A) // 2 + 3, inside[0]] = 10.0  # kept by the animation (more than 2° from its neighbours)
    from planner.motion import Motion

    bent = write_motion_fold(Motion(m.refined(2).design, m.times, A, m.closure), full_grid=True, budget=None)
    with pytest.raises(FormatError, match=r"on the 8×8 grid, the design on 4×4, and it bends hinges"):
        motion_from_fold(d, bent, "bent.fold")
    assert doc["file_frames"]
