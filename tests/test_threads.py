"""Threading planner (paper §5, Theorems 2–4; planner/threads/)."""

import itertools
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.errors import PlanningError
from planner.sheet import Sheet
from planner.drawings import threads_svg
from planner.threads import (
    NoThreadingError,
    threading_formula,
    threading_plan,
    validate_threading,
)
from planner.threads.extraction import _threads
from planner.twosat import clause_satisfied


def physical_threadings(sheet, groups):
    """Brute force from the definitions: every way to close each ±180° fold at one end.

    Closing fold (hinge e, group g) at its end u uses the hole at u of both tiles beside e. A
    choice is a threading iff every hole is used by one fold, or by two folds of one group in
    opposite directions (one thread passes the hole, going from top to bottom). Returns the set
    of valid choices, each a tuple of ends in the order of ``folds``.
    """
    folds = sorted({(g, int(e), float(a)) for g, grp in enumerate(groups) for e, a in grp if abs(a) == 180})
    ev, ef = sheet.edges_vertices, sheet.edges_faces
    valid = set()
    for ends in itertools.product((0, 1), repeat=len(folds)):
        claims = {}
        for (g, e, a), s in zip(folds, ends):
            u = int(ev[e, s])
            for tile in ef[e]:
                claims.setdefault((int(tile), u), []).append((g, a))
        if all(len(c) == 1 or (len(c) == 2 and c[0][0] == c[1][0] and c[0][1] != c[1][1]) for c in claims.values()):
            valid.add(ends)
    return folds, valid


def formula_threadings(sheet, groups):
    """Models of the 2-CNF that close each fold at exactly one end, as tuples of ends."""
    formula = threading_formula(sheet, groups)
    folds = list(zip(formula.folds_group.tolist(), formula.folds_edge.tolist(), formula.folds_angle.tolist()))
    out = set()
    for ends in itertools.product((0, 1), repeat=len(folds)):
        x = np.zeros(formula.num_vars, dtype=bool)
        x[2 * np.arange(len(folds)) + np.asarray(ends, dtype=int)] = True
        if clause_satisfied(formula.clauses, x).all():
            out.add(tuple(ends))
    return folds, out


def random_groups(rng, sheet, num_groups, num_folds, both_groups=0.3):
    """Random ±180° folds on random hinges; some hinges in two groups with opposite angles."""
    hinges = rng.choice(sheet.hinges, size=min(num_folds, len(sheet.hinges)), replace=False)
    groups = [[] for _ in range(num_groups)]
    for e in hinges.tolist():
        a = float(rng.choice([-180.0, 180.0]))
        g = int(rng.integers(num_groups))
        groups[g].append((e, a))
        if num_groups > 1 and rng.random() < both_groups:
            h = int((g + 1 + rng.integers(num_groups - 1)) % num_groups)
            groups[h].append((e, -a))
    return groups


def assert_valid(sheet, groups, th):
    problems = validate_threading(sheet, groups, th)
    assert problems == [], problems[:5]


# ------------------------------------------------------------ formula vs brute force
@pytest.mark.parametrize("shape", [(1, 1), (2, 1), (1, 2), (2, 2), (3, 2)])
def test_formula_models_are_exactly_the_threadings(shape):
    rng = np.random.default_rng(10 * shape[0] + shape[1])
    sheet = Sheet(*shape)
    outcomes = set()
    for trial in range(40):
        groups = random_groups(rng, sheet, int(rng.integers(1, 4)), int(rng.integers(1, 10)))
        folds_bf, physical = physical_threadings(sheet, groups)
        folds_f, formal = formula_threadings(sheet, groups)
        if len(folds_f) > 12:
            continue
        # same folds (as (group, edge, angle)), same models, reindexed to the brute-force order
        assert sorted(folds_f) == folds_bf
        perm = [folds_f.index(f) for f in folds_bf]
        formal = {tuple(m[k] for k in perm) for m in formal}
        assert formal == physical
        try:
            th = threading_plan(sheet, groups)
        except NoThreadingError as err:
            assert not physical, "the planner missed a threading"
            assert "no threading exists" in str(err)
        else:
            assert physical, "the planner threaded an unthreadable input"
            assert_valid(sheet, groups, th)
            chosen = dict(zip(zip(th.folds_group.tolist(), th.folds_edge.tolist()), th.folds_end.tolist()))
            assert tuple(chosen[(g, e)] for g, e, _ in folds_bf) in physical
        outcomes.add(bool(physical))
    if len(sheet.hinges) > 1:
        assert outcomes == {True, False}  # both threadable and unthreadable inputs were tried


def test_one_by_one_sheet_exactly():
    # one hinge, the diagonal (0,0)-(1,1): a valley closed at either corner, two threadings
    sheet = Sheet(1, 1)
    (e,) = sheet.hinges.tolist()
    folds, valid = physical_threadings(sheet, [[(e, 180.0)]])
    assert valid == {(0,), (1,)}
    th = threading_plan(sheet, [[(e, 180.0)]])
    out = th.to_json()
    assert len(out["threads"]) == 1 and len(out["actuators"]) == 1
    (t,) = out["threads"]
    assert t["crosses"] == [{"hinge": [[0, 0], [1, 1]], "side": "top"}]
    assert {tuple(map(tuple, h["tile"])) for h in t["holes"]} == {((0, 0), (1, 0), (1, 1)), ((0, 0), (0, 1), (1, 1))}
    # two groups folding the one hinge take one corner each
    g2 = [[(e, 180.0)], [(e, -180.0)]]
    th = threading_plan(sheet, g2)
    assert sorted(th.folds_end.tolist()) == [0, 1]
    assert_valid(sheet, g2, th)


# ----------------------------------------------------------------------- Theorem 3
@st.composite
def single_patterns(draw):
    nx, ny = draw(st.integers(1, 7)), draw(st.integers(1, 7))
    sheet = Sheet(nx, ny)
    n = len(sheet.hinges)
    chosen = draw(st.lists(st.booleans(), min_size=n, max_size=n))
    signs = draw(st.lists(st.sampled_from([-180.0, 180.0]), min_size=n, max_size=n))
    grouping = draw(st.sampled_from(["one", "direction", "phases"]))
    phases = draw(st.lists(st.integers(0, 3), min_size=n, max_size=n))
    folds = [(int(e), a, p) for e, c, a, p in zip(sheet.hinges, chosen, signs, phases) if c]
    if grouping == "one":
        groups = [[(e, a) for e, a, _ in folds]]
    elif grouping == "direction":
        groups = [[(e, a) for e, a, _ in folds if a > 0], [(e, a) for e, a, _ in folds if a < 0]]
    else:  # each phase of the one design moves its own creases: one group per phase
        groups = [[(e, a) for e, a, p in folds if p == k] for k in range(4)]
    return sheet, groups


@settings(max_examples=150, deadline=None)
@given(single_patterns())
def test_theorem3_single_pattern_is_threadable(case):
    """Theorem 3: a single crease pattern of ±180° folds always has a threading.

    A single design's groups are its phases' angled edges, so every hinge is in at most one
    group; the hardest such input makes every pair of consecutive creases conflict (the
    all-valley sheet below), and the formula's clauses here are a subset of that one's.
    """
    sheet, groups = case
    th = threading_plan(sheet, groups)
    assert_valid(sheet, groups, th)
    assert len(th.actuators) == th.num_threads


@pytest.mark.parametrize("n", [4, 8])
def test_fig22_every_hinge_valley(n):
    """Paper Fig. 22, the worst case: every hinge a valley in one group."""
    sheet = Sheet(n, n)
    groups = [[(int(e), 180.0) for e in sheet.hinges]]
    th = threading_plan(sheet, groups)
    assert_valid(sheet, groups, th)
    # no two creases of one direction can share a thread, so one thread per crease
    assert th.num_threads == len(sheet.hinges) == {4: 40, 8: 176}[n]
    # each crease takes two holes; 8 × 8: 352 of the 384 holes
    assert len(set(th.holes.tolist())) == 2 * len(sheet.hinges)
    # Theorem 4: distinct tile edges
    assert len({(a.tile, a.edge) for a in th.actuators}) == th.num_threads


def test_alternating_run_is_one_thread():
    # around the degree-8 centre of a 2 × 2 sheet, valley/mountain alternating in one group:
    # the threads are runs of consecutive creases, crossings alternate top/bottom
    sheet = Sheet(2, 2)
    centre = int(sheet.vertex_index(1, 1))
    star = sheet.vertices_edges[centre].tolist()
    groups = [[(e, 180.0 if k % 2 == 0 else -180.0) for k, e in enumerate(star)]]
    th = threading_plan(sheet, groups)
    assert_valid(sheet, groups, th)
    assert any(len(t.crosses) > 1 for t in th.threads)
    for t in th.threads:
        assert all(a != b for a, b in zip(t.sides, t.sides[1:]))


def test_closed_thread_round_a_vertex():
    # degree-4 vertex (1,2) of a 2 × 3 sheet, creases M V M V all closed there: one closed loop
    sheet = Sheet(2, 3)
    v = int(sheet.vertex_index(1, 2))
    star = sheet.vertices_edges[v].tolist()
    assert len(star) == 4
    groups = [[(e, 180.0 if k % 2 == 0 else -180.0) for k, e in enumerate(star)]]
    formula = threading_formula(sheet, groups)
    end = (sheet.edges_vertices[formula.folds_edge, 1] == v).astype(np.int64)
    th = _threads(sheet, formula, end, (0,))
    (t,) = th.threads
    assert t.closed and len(t.crosses) == 4 and t.holes[0] == t.holes[-1]
    assert_valid(sheet, groups, th)
    # and the planner itself finds some valid threading of the same folds
    assert_valid(sheet, groups, threading_plan(sheet, groups))


# -------------------------------------------------------- unthreadable combinations
def test_unthreadable_combination_reports_conflict():
    # two designs fold the same two hinges of a 2 × 1 sheet, one all valley, the other all
    # mountain: 4 folds, but the holes at (1,1), (1,0) and (0,0) cannot serve them all
    sheet = Sheet(2, 1)
    a, b = sheet.edge_at((1, 0), (1, 1)), sheet.edge_at((0, 0), (1, 1))
    groups = [[(a, 180.0), (b, 180.0)], [(a, -180.0), (b, -180.0)]]
    folds, valid = physical_threadings(sheet, groups)
    assert valid == set()
    with pytest.raises(PlanningError, match="no threading exists") as info:
        threading_plan(sheet, groups, group_ids=["valleys", "mountains"])
    err = info.value
    assert isinstance(err, NoThreadingError)
    names = {(tuple(map(tuple, h)), g) for h, g in err.conflict.creases}
    assert names <= {(((1, 0), (1, 1)), "valleys"), (((1, 0), (1, 1)), "mountains"),
                     (((0, 0), (1, 1)), "valleys"), (((0, 0), (1, 1)), "mountains")}
    assert len(names) >= 3
    assert "(1,0)-(1,1)" in str(err) and "group mountains" in str(err)
    assert err.conflict.holes and err.conflict.steps
    assert err.where and "group" in err.where


def test_hinge_in_three_groups_is_unthreadable():
    # pigeonhole: three groups, two ends
    sheet = Sheet(1, 1)
    (e,) = sheet.hinges.tolist()
    groups = [[(e, 180.0)], [(e, -180.0)], [(e, 180.0)]]
    with pytest.raises(NoThreadingError) as info:
        threading_plan(sheet, groups)
    assert "(0,0)-(1,1)" in str(info.value)


# ----------------------------------------------------------------- inputs, outputs
def test_non_flat_folds_are_dropped_and_reported():
    sheet = Sheet(4, 4)
    e90, e180 = sheet.edge_at((1, 1), (2, 1)), sheet.edge_at((1, 1), (2, 2))
    groups = [[(e90, 90.0), (e180, -180.0)], [(e90, -90.0)], []]
    th = threading_plan(sheet, groups, group_ids=[1, 2, 3])
    assert {(d.group, d.edge, d.angle) for d in th.dropped} == {(0, e90, 90.0), (1, e90, -90.0)}
    out = th.to_json()
    assert {(d["group"], d["angle"]) for d in out["dropped"]} == {(1, 90.0), (2, -90.0)}
    assert [t["group"] for t in out["threads"]] == [1]
    assert out["threads"][0]["crosses"][0]["side"] == "bottom"
    assert validate_threading(sheet, groups, th, group_ids=[1, 2, 3]) == []


def test_bad_groups_are_user_errors():
    sheet = Sheet(2, 2)
    boundary = sheet.edge_at((0, 0), (1, 0))
    with pytest.raises(PlanningError, match="boundary"):
        threading_plan(sheet, [[(boundary, 180.0)]])
    with pytest.raises(PlanningError, match="not an edge"):
        threading_plan(sheet, [[(10_000, 180.0)]])
    e = sheet.edge_at((1, 1), (2, 2))
    with pytest.raises(PlanningError, match="twice"):
        threading_plan(sheet, [[(e, 180.0), (e, -180.0)]])
    # the same angled edge listed twice is one fold
    assert threading_plan(sheet, [[(e, 180.0), (e, 180.0)]]).num_threads == 1
    assert threading_plan(sheet, []).num_threads == 0


def test_json_shape_and_actuator_rule():
    sheet = Sheet(4, 4)
    rng = np.random.default_rng(7)
    groups = [[(int(e), float(rng.choice([-180, 180]))) for e in sheet.hinges if rng.random() < 0.6]]
    th = threading_plan(sheet, groups)
    out = th.to_json()
    assert len(out["actuators"]) == len(out["threads"]) == th.num_threads
    for t, a in zip(out["threads"], out["actuators"]):
        assert len(t["crosses"]) == len(t["holes"]) - 1
        for h in t["holes"]:
            assert h["tile"] == sorted(h["tile"]) and h["corner"] == t["vertex"]
        # actuator: first hole's tile, along that tile's edge from the corner to the next ccw corner
        first = t["holes"][0]
        assert a["thread"] == t["id"] and a["tile"] == first["tile"]
        assert t["vertex"] in a["edge"]
        (u, v) = (first["corner"], [p for p in a["edge"] if p != first["corner"]][0])
        w = [p for p in first["tile"] if p not in (u, v)][0]
        assert (v[0] - u[0]) * (w[1] - u[1]) - (v[1] - u[1]) * (w[0] - u[0]) > 0


def test_validator_catches_broken_threadings():
    sheet = Sheet(2, 2)
    centre = int(sheet.vertex_index(1, 1))
    star = sheet.vertices_edges[centre].tolist()
    groups = [[(e, 180.0 if k % 2 == 0 else -180.0) for k, e in enumerate(star)]]
    good = threading_plan(sheet, groups).to_json()
    assert validate_threading(sheet, groups, good) == []

    def broken(mutate):
        data = {k: [dict(x) for x in v] for k, v in good.items()}
        mutate(data)
        return validate_threading(sheet, groups, data)

    def flip_side(d):
        t = d["threads"][0]
        t["crosses"] = [dict(t["crosses"][0], side="bottom" if t["crosses"][0]["side"] == "top" else "top")] + t["crosses"][1:]

    assert any("needs the" in p for p in broken(flip_side))
    assert any("closed by 0 threads" in p for p in broken(lambda d: d["threads"].pop()))
    assert any("actuators" in p for p in broken(lambda d: d["actuators"].pop()))
    assert any("closed by 2 threads" in p or "used by threads" in p for p in broken(lambda d: d["threads"].append(dict(d["threads"][0], id=99))))

    def wrong_edge(d):
        a = d["actuators"][0]
        t = d["threads"][a["thread"]]
        a["edge"] = t["crosses"][0]["hinge"] if t["crosses"][0]["hinge"] != a["edge"] else t["crosses"][-1]["hinge"]

    assert broken(wrong_edge)
    other = [[(e, 180.0) for e in star]]  # same hinges, all valley: sides and alternation break
    assert validate_threading(sheet, other, good)


def test_svg_drawing():
    sheet = Sheet(3, 2)
    rng = np.random.default_rng(3)
    signs = rng.choice([-180.0, 180.0], size=len(sheet.hinges))
    groups = [[(int(e), float(a)) for e, a in zip(sheet.hinges, signs) if a > 0],
              [(int(e), float(a)) for e, a in zip(sheet.hinges, signs) if a < 0]]
    th = threading_plan(sheet, groups)
    root = ET.fromstring(threads_svg(th))
    ns = "{http://www.w3.org/2000/svg}"
    assert len(root.find(f"{ns}g[@id='holes']")) == 3 * sheet.num_faces
    routes = root.find(f"{ns}g[@id='threads']")
    assert len(routes) == th.num_threads
    dashed = sum(1 for g in routes for line in g if line.get("stroke-dasharray"))
    assert dashed == sum(t.sides.count("bottom") for t in th.threads)
    assert len(root.find(f"{ns}g[@id='actuators']")) == th.num_threads


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 6), st.integers(1, 6), st.integers(1, 4), st.floats(0, 1), st.integers(0, 2**32 - 1))
def test_every_output_passes_the_validator(nx, ny, num_groups, density, seed):
    sheet = Sheet(nx, ny)
    rng = np.random.default_rng(seed)
    groups = random_groups(rng, sheet, num_groups, int(density * len(sheet.hinges)) + 1, both_groups=0.15)
    try:
        th = threading_plan(sheet, groups)
    except NoThreadingError as err:
        assert err.conflict.creases and err.conflict.steps
        assert all(g > 0 for g in map(len, (err.conflict.creases, err.conflict.steps)))
        # a conflict needs a hinge in two groups: without one Theorem 3 applies
        folded = [e for grp in groups for e, _ in grp]
        assert len(folded) > len(set(folded))
    else:
        assert_valid(sheet, groups, th)


def test_merging_never_adds_threads():
    from planner.threads.extraction import _choose_ends, _merge_threads
    from planner.twosat import solve_2sat

    rng = np.random.default_rng(11)
    fewer = 0
    for trial in range(20):
        sheet = Sheet(int(rng.integers(2, 7)), int(rng.integers(2, 7)))
        groups = random_groups(rng, sheet, int(rng.integers(1, 3)), len(sheet.hinges), both_groups=0.0)
        formula = threading_formula(sheet, groups)
        model = solve_2sat(formula.num_vars, formula.clauses).assignment.reshape(-1, 2)
        end = _choose_ends(sheet, formula, model)
        plain = _threads(sheet, formula, end, tuple(range(len(groups))))
        merged = _threads(sheet, formula, _merge_threads(sheet, formula, end), tuple(range(len(groups))))
        assert_valid(sheet, groups, plain)
        assert_valid(sheet, groups, merged)
        assert merged.num_threads <= plain.num_threads
        fewer += merged.num_threads < plain.num_threads
    assert fewer > 0


def theorem3_ends(sheet, edges):
    """An explicit threading of any single ±180° pattern (a constructive proof of Theorem 3).

    Even vertices (i + j even) split into A (i, j even) and B (i, j odd); every diagonal joins
    an A and a B vertex, every axis hinge an even and an odd vertex. Close each diagonal at its A
    end, each axis hinge at its B end or, if its even end is an A, at its odd end. Then an A vertex
    closes only diagonals, a B vertex only axis hinges, an odd vertex two opposite axis hinges:
    never two creases consecutive around a vertex, so no hole is ever shared.
    """
    c = sheet.vertices_coords[sheet.edges_vertices[edges]]  # (n, 2, 2)
    even = c.sum(axis=2) % 2 == 0
    a_type = even & (c[..., 0] % 2 == 0)
    diagonal = even.all(axis=1)
    end = np.where(diagonal, np.argmax(a_type, axis=1), 0)
    axis = ~diagonal
    even_end = np.argmax(even, axis=1)
    end[axis] = np.where(a_type[axis, even_end[axis]], 1 - even_end[axis], even_end[axis])
    return end


@pytest.mark.parametrize("shape", [(4, 4), (8, 8), (1, 1), (1, 6), (3, 5), (7, 2), (16, 16)])
def test_theorem3_constructive_worst_case(shape):
    """Every hinge valley in one group (each pair of consecutive creases conflicts): the explicit
    construction threads it, and so does the planner, on square and rectangular sheets."""
    sheet = Sheet(*shape)
    groups = [[(int(e), 180.0) for e in sheet.hinges]]
    formula = threading_formula(sheet, groups)
    end = theorem3_ends(sheet, formula.folds_edge)
    assert_valid(sheet, groups, _threads(sheet, formula, end, (0,)))
    x = np.zeros(formula.num_vars, dtype=bool)
    x[2 * np.arange(len(end)) + end] = True
    assert clause_satisfied(formula.clauses, x).all()
    assert_valid(sheet, groups, threading_plan(sheet, groups))


def test_tray_threads_one_per_corner():
    """docs/design.md §2's checked 4 × 4 tray, as one group: its eight ±180° corner folds pair up around
    the four base corners (valley corner hinge, mountain diagonal, consecutive), so four threads
    of two crossings each suffice — the fewest possible, as no thread leaves its vertex — and
    its twelve 90° folds are left out."""
    from planner.design import Crease, Design

    creases = [Crease(a, b, 90) for a, b in [((1, 1), (3, 1)), ((3, 1), (3, 3)), ((3, 3), (1, 3)), ((1, 3), (1, 1))]]
    for corner, base, wall, other in [((0, 0), (1, 1), (1, 0), (0, 1)), ((4, 0), (3, 1), (4, 1), (3, 0)),
                                      ((4, 4), (3, 3), (3, 4), (4, 3)), ((0, 4), (1, 3), (0, 3), (1, 4))]:
        creases += [Crease(corner, base, -180), Crease(wall, base, 90), Crease(other, base, 180)]
    tray = Design.from_creases("tray", 4, 4, creases)
    groups = [[(int(e), float(tray.fold_angles[e])) for e in tray.creases]]
    th = threading_plan(tray.sheet, groups)
    assert_valid(tray.sheet, groups, th)
    assert len(th.dropped) == 12 and all(d.angle == 90 for d in th.dropped)
    assert th.num_threads == 4
    vertices = {tuple(tray.sheet.vertices_coords[t.vertex]) for t in th.threads}
    assert vertices == {(1, 1), (3, 1), (3, 3), (1, 3)}
    for t in th.threads:
        assert sorted(t.sides) == ["bottom", "top"]
