"""Wiring (docs/design.md §3.11), checked from its plan.json document by an independent checker:
nets connected and reaching their pins and pads, no two nets closer than the clearance on one
layer, hinges crossed only straight across, no trace near a hole; minimality against an exact
Steiner tree; an instance that needs two layers."""

import itertools

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, shortest_path

from planner import wiring
from planner.formats import load_design
from planner.sheet import sheet_for
from planner.threads import threading_plan
from planner.wiring import Actuator, route_wiring

EPS = 1e-6


# ----------------------------------------------------------------- independent geometry
def seg_dist(a, b, c, d):
    """Distance between segments a-b and c-d (arrays (..., 2)), by sampling-free formulas."""

    def pt_seg(p, s, t):
        v = t - s
        L = (v * v).sum(-1)
        u = np.clip(((p - s) * v).sum(-1) / np.where(L > 0, L, 1), 0, 1)
        return np.linalg.norm(p - (s + u[..., None] * v), axis=-1)

    def orient(p, q, r):
        return np.sign((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))

    cross = (orient(a, b, c) * orient(a, b, d) < 0) & (orient(c, d, a) * orient(c, d, b) < 0)
    m = np.minimum(np.minimum(pt_seg(a, c, d), pt_seg(b, c, d)), np.minimum(pt_seg(c, a, b), pt_seg(d, a, b)))
    return np.where(cross, 0.0, m)


def tile_of(sheet, p):
    """Tiles (indices) whose closed triangle contains point p."""
    X = sheet.vertices_coords.astype(float)[sheet.faces_vertices]
    a, b, c = X[:, 0], X[:, 1], X[:, 2]

    def side(u, v):
        return (v[:, 0] - u[:, 0]) * (p[1] - u[:, 1]) - (v[:, 1] - u[:, 1]) * (p[0] - u[:, 0])

    return np.flatnonzero((side(a, b) >= -EPS) & (side(b, c) >= -EPS) & (side(c, a) >= -EPS))


def in_tile(sheet, P):
    """(N, F): point n lies in the closed tile f."""
    X = sheet.vertices_coords.astype(float)[sheet.faces_vertices]
    ok = np.ones((len(P), len(X)), bool)
    for k in range(3):
        u, v = X[:, k], X[:, (k + 1) % 3]
        side = (v[:, 0] - u[:, 0]) * (P[:, None, 1] - u[:, 1]) - (v[:, 1] - u[:, 1]) * (P[:, None, 0] - u[:, 0])
        ok &= side >= -EPS
    return ok


def dist_to_tile_edges(sheet, f, p):
    X = sheet.vertices_coords.astype(float)[sheet.faces_vertices[f]]
    return min(seg_dist(p, p, X[k], X[(k + 1) % 3]) for k in range(3))


def check_wiring(doc, sheet, expected, holes=None, boundary_value=None):
    """Every property of docs/design.md §3.11 from the JSON alone; ``expected`` maps net id to
    the actuator indices it must reach. Returns the number of segments checked."""
    c = doc["clearance"]
    assert doc["routed"], doc.get("problems")
    nets = doc["nets"]
    assert {n["id"] for n in nets} == set(expected)
    pins = {}
    for p in doc["pins"]:
        pins.setdefault(p["net"], []).append(np.array(p["at"]))
    X = sheet.vertices_coords.astype(float)
    ev = sheet.edges_vertices
    all_segs = []
    for n in nets:
        # 1. connectivity: the net's segments (vias join layers) form one component holding pin and pads.
        pts, idx = {}, []

        def key(p, layer):
            k = (round(p[0], 5), round(p[1], 5), layer)
            return pts.setdefault(k, len(pts))

        for s in n["segments"]:
            idx.append((key(s["from"], s["layer"]), key(s["to"], s["layer"])))
        targets = [key(p["at"], 1) for p in n["pads"]] + [key(list(a), 1) for a in pins[n["id"]]]
        for v in n["vias"]:
            layers_at = sorted({k[2] for k in pts if abs(k[0] - v[0]) < 1e-5 and abs(k[1] - v[1]) < 1e-5})
            assert len(layers_at) >= 2, f"via at {v} joins nothing"
            for l0, l1 in zip(layers_at, layers_at[1:]):
                idx.append((key(v, l0), key(v, l1)))
        assert n["pads"], n
        assert sorted(p["actuator"] for p in n["pads"]) == sorted(expected[n["id"]])
        m = len(pts)
        if idx:
            a, b = np.array(idx).T
            G = csr_matrix((np.ones(len(a)), (a, b)), shape=(m, m))
            _, lab = connected_components(G, directed=False)
        else:
            lab = np.zeros(m, int)
        assert len({lab[t] for t in targets}) == 1, f"net {n['id']} is not connected"
        for k in range(len(n["segments"])):
            all_segs.append((n["id"], n["segments"][k]))
        # pins on the sheet boundary
        for at in pins[n["id"]]:
            on = at[0] in (0, sheet.nx) or at[1] in (0, sheet.ny)
            assert on, at
            if boundary_value is not None:
                axis, value = boundary_value
                assert abs(at[axis] - value) < EPS
    # 2. each segment: inside one tile at the clearance, or straight across one hinge, or a pin stub.
    net_ids = [net for net, _ in all_segs]
    A = np.array([s["from"] for _, s in all_segs], float).reshape(-1, 2)
    B = np.array([s["to"] for _, s in all_segs], float).reshape(-1, 2)
    stub = np.array([any(np.allclose(a, p) for p in pins[net]) for net, a in zip(net_ids, A)], bool)
    inside = in_tile(sheet, A) & in_tile(sheet, B) & in_tile(sheet, (A + B) / 2)  # (S, F)
    T = X[sheet.faces_vertices]  # (F, 3, 2)
    hinges = sheet.hinges
    H0, H1 = X[ev[hinges, 0]], X[ev[hinges, 1]]
    touches = seg_dist(A[:, None], B[:, None], H0[None], H1[None]) < 1e-9  # (S, hinges)
    for k in np.flatnonzero(~stub):
        tiles = np.flatnonzero(inside[k])
        if len(tiles) and not touches[k].any():
            f = tiles[0]
            for r in (A[k], B[k]):
                assert min(seg_dist(r, r, T[f, m], T[f, (m + 1) % 3]) for m in range(3)) >= c - 1e-6, all_segs[k]
            continue
        crossed = np.flatnonzero(touches[k])
        assert len(crossed) == 1, (all_segs[k], crossed)
        h = H1[crossed[0]] - H0[crossed[0]]
        d = B[k] - A[k]
        assert abs(np.dot(d, h)) < 1e-6 * np.linalg.norm(h), f"not straight across a hinge: {all_segs[k]}"
        assert abs(np.linalg.norm(d) - 2 * c) < 1e-5
    # 3. no two nets closer than the clearance on one layer (brute force over all pairs).
    for layer in range(1, doc["layers"] + 1):
        segs = [(net, s) for net, s in all_segs if s["layer"] == layer]
        if not segs:
            continue
        ids = np.array([net for net, _ in segs])
        A = np.array([s["from"] for _, s in segs])
        B = np.array([s["to"] for _, s in segs])
        D = seg_dist(A[:, None], B[:, None], A[None, :], B[None, :])
        other = ids[:, None] != ids[None, :]
        bad = np.argwhere(other & (D < c - 1e-6))
        assert not len(bad), f"layer {layer}: nets {ids[bad[0][0]]} and {ids[bad[0][1]]} closer than {c}"
    # 4. holes
    if holes is not None:
        A = np.array([s["from"] for _, s in all_segs])
        B = np.array([s["to"] for _, s in all_segs])
        H = holes.reshape(-1, 2)
        D = seg_dist(H[None, :], H[None, :], A[:, None], B[:, None])
        assert D.min() >= wiring.HOLE_RADIUS + c - 1e-6
    # 5. vias on tiles
    for n in nets:
        for v in n["vias"]:
            f = tile_of(sheet, np.array(v))
            assert len(f) and max(dist_to_tile_edges(sheet, t, np.array(v)) for t in f) >= c - 1e-6
    return len(all_segs)


def expected_nets(actuators):
    out = {wiring.GROUND: list(range(len(actuators)))}
    for k, a in enumerate(actuators):
        for g in a.groups:
            out.setdefault(g, []).append(k)
    return out


# ---------------------------------------------------------------------------------- cases
def sample_actuators(names, n=8):
    """Edge actuators for the creases of some samples on one n × n sheet, a group per design and
    fold direction (a stand-in for the planner's groups, with the same shape of problem)."""
    designs = [load_design(x) for x in names]
    designs = [d.refined(n // d.sheet.nx) for d in designs]
    sheet = designs[0].sheet
    groups = {}
    for k, d in enumerate(designs):
        for e in d.creases:
            groups.setdefault(int(e), set()).add(2 * k + 1 + int(d.fold_angles[e] > 0))
    return sheet, [Actuator("edge", e, tuple(sorted(g))) for e, g in sorted(groups.items())]


@pytest.mark.parametrize("names", [("airplane", "boat", "table"), ("tray", "boat"), ("cup", "bench", "elephant")])
def test_edge_model_wiring_of_sample_combinations_is_valid(names):
    sheet, acts = sample_actuators(names)
    w = route_wiring(sheet, acts)
    doc = w.to_json()
    assert doc["layers"] == 2 and doc["total_length"] == pytest.approx(sum(n["length"] for n in doc["nets"]), abs=1e-4)
    check_wiring(doc, sheet, expected_nets(acts), boundary_value=(0, 0))
    assert len(doc["pins"]) == len(expected_nets(acts))


def test_thread_model_wiring_avoids_holes():
    boat, tray = load_design("boat"), load_design("tray").refined(2)
    sheet = boat.sheet
    groups = []
    for d in (tray, boat):
        for sign in (1, -1):
            groups.append([(int(e), float(d.fold_angles[e])) for e in d.creases if d.fold_angles[e] * sign == 180])
    th = threading_plan(sheet, groups, group_ids=[1, 2, 3, 4])
    acts = [Actuator("thread", int(a.edge), (th.group_ids[int(th.threads_group[a.thread])],), int(a.tile))
            for a in th.actuators]
    w = route_wiring(sheet, acts, holes=True, connector="bottom")
    check_wiring(w.to_json(), sheet, expected_nets(acts), holes=wiring.hole_centres(sheet), boundary_value=(1, 0))


@pytest.mark.parametrize("connector,axis,value", [("left", 0, 0), ("right", 0, 4), ("top", 1, 4)])
def test_connector_sides_and_more_layers(connector, axis, value):
    sheet = sheet_for(4, 4)
    acts = [Actuator("edge", int(e), (1 + k % 3,)) for k, e in enumerate(sheet.hinges[::5])]
    for layers in (2, 3):
        w = route_wiring(sheet, acts, connector=connector, layers=layers)
        check_wiring(w.to_json(), sheet, expected_nets(acts), boundary_value=(axis, value))


def corner_instance():
    """Five nets must enter the corner tile (4,0)-(4,1)-(3,1) of a 4 × 1 sheet through its one
    hinge, four lanes a layer: one layer cannot, two can."""
    sheet = sheet_for(4, 1)
    X = sheet.vertices_coords
    t = next(f for f in range(sheet.num_faces) if sorted(map(tuple, X[sheet.faces_vertices[f]].tolist())) == [(3, 1), (4, 0), (4, 1)])
    e_right = sheet.edge_at((4, 0), (4, 1))
    e_top = sheet.edge_at((3, 1), (4, 1))
    e_diag = sheet.edge_at((3, 1), (4, 0))
    acts = [Actuator("thread", e_right, (1,), t), Actuator("thread", e_top, (2,), t), Actuator("thread", e_diag, (3, 4), t)]
    return sheet, acts


def test_an_instance_that_needs_two_layers_fails_with_one_and_says_so():
    sheet, acts = corner_instance()
    one = route_wiring(sheet, acts, layers=1, connector="bottom", max_rounds=25)
    assert not one.routed
    (problem,) = one.problems
    assert "1 layer" in problem["reason"] and problem["fix"].startswith("another layer: 2 layers")
    assert one.to_json()["problems"] == [problem]
    with pytest.raises(wiring.WiringError, match="another layer"):
        route_wiring(sheet, acts, layers=1, connector="bottom", max_rounds=25, strict=True)
    two = route_wiring(sheet, acts, layers=2, connector="bottom")
    check_wiring(two.to_json(), sheet, expected_nets(acts), boundary_value=(1, 0))
    assert any(n["vias"] for n in two.to_json()["nets"])


def test_too_short_a_connector_side_names_the_fix():
    sheet = sheet_for(1, 1)
    e = int(sheet.hinges[0])
    acts = [Actuator("edge", e, (1, 2, 3, 4))]
    w = route_wiring(sheet, acts, connector="left")
    assert not w.routed and "5 nets need 5 pins" in w.problems[0]["reason"]
    assert "connector" in w.problems[0]["fix"]


def test_bad_parameters_are_refused():
    sheet = sheet_for(2, 2)
    for kw, match in (({"layers": 0}, "layers"), ({"connector": "north"}, "connector"), ({"clearance": 0.5}, "clearance")):
        with pytest.raises(wiring.WiringError, match=match):
            route_wiring(sheet, [], **kw)


# ----------------------------------------------------------------------------- minimality
def exact_steiner(W, terminals):
    """Dreyfus–Wagner: the cost of a minimum Steiner tree of ``terminals`` in the graph ``W``."""
    D = shortest_path(W, directed=False)
    k = len(terminals)
    n = D.shape[0]
    full = 1 << (k - 1)  # subsets of all terminals but the last
    S = np.full((1 << k, n), np.inf)
    for i, t in enumerate(terminals):
        S[1 << i] = D[t]
    for mask in range(1, 1 << k):
        if mask & (mask - 1) == 0:
            continue
        best = np.full(n, np.inf)
        sub = (mask - 1) & mask
        while sub:
            if sub < (mask ^ sub):
                best = np.minimum(best, S[sub] + S[mask ^ sub])
            sub = (sub - 1) & mask
        S[mask] = (best[:, None] + D).min(axis=0)
    del full
    return float(S[(1 << k) - 1].min())


def test_steiner_heuristic_against_exact_trees_on_a_2x2_sheet():
    sheet = sheet_for(2, 2)
    g = wiring.routing_graph(sheet)
    lay = wiring._Layered(g, 1)
    cost = lay.length + wiring._DELTA
    node_cost = np.full(lay.num_nodes, wiring._DELTA)
    pins, _ = wiring._connector_ports(g, "left")
    rng = np.random.default_rng(3)
    hinges = sheet.hinges
    ratios = []
    for trial in range(8):
        chosen = rng.choice(hinges, size=3, replace=False)
        terms = [(k, wiring._candidates(g, Actuator("edge", int(e), (1,)))) for k, e in enumerate(chosen)]
        nodes, edges, pads, used = wiring._steiner(lay, cost, node_cost, pins, terms, False)
        heuristic = float(cost[edges].sum()) + wiring._DELTA * (len(terms) + 1)
        # Exact: every terminal and the pin as a virtual vertex joined to its candidates at cost M
        # (a tree touches each once, so the optimum is DW - M·(k+1) plus the port costs).
        M = 100.0
        n0 = lay.num_nodes
        groups = [pins] + [c for _, c in terms]
        rows = list(lay.u) + [c for i, cs in enumerate(groups) for c in cs]
        cols = list(lay.v) + [n0 + i for i, cs in enumerate(groups) for c in cs]
        vals = list(cost) + [M + wiring._DELTA] * sum(len(cs) for cs in groups)
        W = csr_matrix((vals, (rows, cols)), shape=(n0 + len(groups),) * 2)
        exact = exact_steiner(W, list(range(n0, n0 + len(groups)))) - M * len(groups)
        assert heuristic >= exact - 1e-6
        ratios.append(heuristic / exact)
    # Takahashi–Matsuyama is within 2(1 - 1/k) of the optimum; on these instances far closer.
    assert max(ratios) <= 2 * (1 - 1 / 4), ratios
    assert np.mean(ratios) <= 1.15, ratios
    print("heuristic / exact:", np.round(ratios, 3))


def test_routing_graph_invariants():
    sheet = sheet_for(3, 2)
    for holes in (False, True):
        g = wiring.routing_graph(sheet, holes=holes)
        cross = g.seg_kind == 1
        # crossings: 2·clearance long, one per lane of each hinge (unless a hole is in the way)
        assert np.allclose(g.seg_len[cross], 2 * g.clearance)
        assert cross.sum() <= len(wiring.LANES) * len(sheet.hinges)
        if not holes:
            assert cross.sum() == len(wiring.LANES) * len(sheet.hinges)
        C = g.conflicts
        assert (C != C.T).nnz == 0 and (C.diagonal() == 1).all()
        # two segments of one tile that cross are in conflict
        for a, b in itertools.combinations(np.flatnonzero(~cross)[:60], 2):
            d = seg_dist(g.node_xy[g.seg_u[a]], g.node_xy[g.seg_v[a]], g.node_xy[g.seg_u[b]], g.node_xy[g.seg_v[b]])
            assert bool(C[g.num_nodes + a, g.num_nodes + b]) == bool(d < g.clearance - 1e-9)


# ------------------------------------------------------------- planner instances, determinism
DATA = __import__("pathlib").Path(__file__).parent / "data" / "wiring"


def plan_instance(name):
    """Sheet and actuators of a plan written by ``selffold plan`` (tests/data/wiring), as the
    pipeline hands them to the router (hinges and tiles by their lattice corners)."""
    import json

    doc = json.loads((DATA / f"{name}.json").read_text())
    sheet = sheet_for(doc["sheet"]["nx"], doc["sheet"]["ny"])
    X = sheet.vertices_coords
    acts = []
    for a in doc["actuators"]:
        if doc["model"] == "thread":
            e = sheet.edge_at(tuple(a["edge"][0]), tuple(a["edge"][1]))
            tile = next(f for f in range(sheet.num_faces)
                        if sorted(X[sheet.faces_vertices[f]].tolist()) == sorted(a["tile"]))
            acts.append(Actuator("thread", e, tuple(a["groups"]), tile))
        else:
            e = sheet.edge_at(tuple(a["hinge"][0]), tuple(a["hinge"][1]))
            acts.append(Actuator("edge", e, tuple(a["groups"])))
    return sheet, acts, doc["model"] == "thread"


@pytest.mark.parametrize("name,connector,axis", [("airplane-boat-table", "left", (0, 0)),
                                                 ("tray-boat-thread", "left", (0, 0)),
                                                 ("tray-boat-thread", "bottom", (1, 0))])
def test_planner_instances_route_every_net_on_two_layers(name, connector, axis):
    """The planner's own groups (18 for airplane + boat + table) route with no conflict."""
    sheet, acts, holes = plan_instance(name)
    w = route_wiring(sheet, acts, holes=holes, connector=connector, find_fix=False)
    assert w.routed and not w.problems and w.iterations < 20, (w.iterations, w.problems)
    check_wiring(w.to_json(), sheet, expected_nets(acts), holes=wiring.hole_centres(sheet) if holes else None,
                 boundary_value=axis)


def _wiring_json(name):
    import json

    sheet, acts, holes = plan_instance(name)
    return json.dumps(route_wiring(sheet, acts, holes=holes).to_json(), sort_keys=True)


def test_wiring_is_deterministic_across_runs_and_processes():
    import subprocess
    import sys

    first = _wiring_json("airplane-boat-table")
    wiring._routing_graph.cache_clear()
    wiring._layered.cache_clear()
    assert _wiring_json("airplane-boat-table") == first
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import test_wiring as t; "
            "sys.stdout.write(t._wiring_json('airplane-boat-table'))")
    import os
    from pathlib import Path

    here = Path(__file__).parent
    env = dict(os.environ, PYTHONHASHSEED="12345", PYTHONPATH=os.pathsep.join([str(here.parent), os.environ.get("PYTHONPATH", "")]))
    out = subprocess.run([sys.executable, "-c", code, str(here)], capture_output=True, text=True, env=env, check=True)
    assert out.stdout == first


def test_routes_do_not_depend_on_the_order_of_the_actuators():
    sheet, acts, _ = plan_instance("tray-boat-thread")
    perm = np.random.default_rng(5).permutation(len(acts))
    a = route_wiring(sheet, acts, holes=True).to_json()
    b = route_wiring(sheet, [acts[k] for k in perm], holes=True).to_json()
    assert a["total_length"] == b["total_length"] and a["pins"] == b["pins"]
    for na, nb in zip(a["nets"], b["nets"]):
        assert na["segments"] == nb["segments"] and na["vias"] == nb["vias"]
        assert sorted((p["at"], p["actuator"]) for p in na["pads"]) == sorted((p["at"], int(perm[p["actuator"]])) for p in nb["pads"])


# ------------------------------------------------------------------------------ large sheets
def test_routing_graph_of_a_64x64_sheet_takes_memory_linear_in_its_tiles():
    """The graph of 8192 tiles: its arrays, the peak while it is built and while its two-layer
    search graph is built, each within a constant per tile (tracemalloc, which sees numpy's
    buffers). Tables of tiles × edges or tiles × local pairs² would take gigabytes here."""
    import tracemalloc

    sheet = sheet_for(64, 64)
    F = sheet.num_faces
    tracemalloc.start()
    try:
        g = wiring._routing_graph.__wrapped__(64, 64, wiring.DEFAULT_CLEARANCE, False)  # (not the cached one)
        built, build_peak = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        lay = wiring._Layered(g, 2)
        layered_peak = tracemalloc.get_traced_memory()[1] - built
    finally:
        tracemalloc.stop()
    kept = sum(a.nbytes for a in vars(g).values() if isinstance(a, np.ndarray))
    assert kept <= 5_000 * F, kept / F
    assert build_peak <= 16_000 * F, build_peak / F
    assert layered_peak <= 2 * 8_000 * F, layered_peak / F
    assert lay.num_nodes == 2 * g.num_nodes


def test_bounded_searches_on_sub_graphs_match_the_whole_graph():
    """A search limited to a bound, run on the squares within the bound of its sources, gives
    the distances and predecessors of scipy's search on the whole graph (ties included)."""
    from scipy.sparse.csgraph import dijkstra

    sheet = sheet_for(24, 24)
    g = wiring.routing_graph(sheet)
    lay = wiring._Layered(g, 2)
    rng = np.random.default_rng(4)
    cost = lay.length + wiring._DELTA
    cost *= rng.choice([1.0, 1.0, 2.0, 3.0], size=len(cost))  # repeated values: ties
    pins, _ = wiring._connector_ports(g, "left")
    G = lay.search_graph(cost, pins, np.full(len(pins), wiring._DELTA))
    used = 0
    for trial in range(12):
        start = int(rng.choice(np.flatnonzero(np.tile(g.node_valid, 2))))
        sources = np.array([start])
        if trial % 3:  # a path: a few steps along the graph
            for _ in range(int(rng.integers(1, 6))):
                nb = G.indices[G.indptr[sources[-1]]:G.indptr[sources[-1] + 1]]
                sources = np.append(sources, rng.choice(nb))
            sources = np.unique(sources)
        if trial == 11:
            sources = np.array([lay.num_nodes])  # the virtual source of the pins
        limit = float(rng.uniform(0.5, 2.5))
        region, d, p = lay.bounded_search(G, sources, limit)
        full_d, full_p, _ = dijkstra(G, directed=True, indices=sources, min_only=True, return_predecessors=True,
                                     limit=limit)
        if region is None:
            continue
        used += 1
        reached = np.isfinite(full_d)
        assert reached[region].sum() == reached.sum()  # everything reached lies in the region
        assert np.array_equal(d, full_d[region]) and np.array_equal(p, full_p[region])
    assert used >= 11


def test_conflicts_per_tile_class_match_the_conflict_matrix():
    sheet = sheet_for(3, 2)
    for holes in (False, True):
        g = wiring.routing_graph(sheet, holes=holes)
        C = g.conflicts
        NE = g.num_elements
        rng = np.random.default_rng(1)
        usable = np.flatnonzero(np.concatenate([g.node_valid, np.ones(len(g.seg_u), bool)]))  # what routes use
        els = np.unique(rng.choice(usable, size=80) + NE * rng.integers(0, 2, size=80))  # layer · NE + element
        got = g.conflict_counts(els, NE, 2 * NE)
        want = np.concatenate([np.asarray(C[els[els < NE]].sum(axis=0)).ravel(),
                               np.asarray(C[els[els >= NE] - NE].sum(axis=0)).ravel()])
        assert np.array_equal(got, want)


def test_a_tray_refined_to_32x32_routes_every_net():
    """An edge actuator on every crease of the tray refined by 8 (160), all in one group."""
    tray = load_design("tray").refined(8)
    sheet = tray.sheet
    acts = [Actuator("edge", int(e), (1,)) for e in sorted(tray.creases)]
    w = route_wiring(sheet, acts, find_fix=False)
    assert w.routed and not w.problems, w.problems
    check_wiring(w.to_json(), sheet, expected_nets(acts), boundary_value=(0, 0))


def test_every_pick_of_the_steiner_heuristic_is_the_terminal_nearest_to_the_tree():
    """Against Takahashi–Matsuyama done plainly (a complete search from the whole tree before each
    pick), on costs without ties: the same tree, on a sheet large enough for sub-graph searches
    and with terminals far apart (whole-tree searches) and close together."""
    from scipy.sparse.csgraph import dijkstra

    sheet = sheet_for(24, 24)
    g = wiring.routing_graph(sheet)
    lay = wiring._Layered(g, 2)
    rng = np.random.default_rng(7)
    pins, _ = wiring._connector_ports(g, "left")
    for trial in range(3):
        cost = (lay.length + wiring._DELTA) * rng.uniform(1.0, 1.5, size=len(lay.length))
        node_cost = wiring._DELTA * rng.uniform(1.0, 1.5, size=lay.num_nodes)
        hinges = rng.choice(sheet.hinges, size=12, replace=False) if trial else sheet.hinges[100:112]
        terms = [(k, wiring._candidates(g, Actuator("edge", int(e), (1,)))) for k, e in enumerate(hinges)]
        nodes, edges, pads, used = wiring._steiner(lay, cost, node_cost, pins, terms, False)
        # plainly
        G = lay.search_graph(cost, pins, node_cost[pins] + wiring._TINY)
        src = lay.num_nodes
        tree, left, ref_edges, ref_pads = {src}, set(range(len(terms))), [], {}
        while left:
            dist, pred, _ = dijkstra(G, indices=sorted(tree), min_only=True, return_predecessors=True)
            best = min((dist[c] + node_cost[c] + wiring._TINY, k, int(c)) for k in left for c in terms[k][1])
            _, k, c = best
            path = [c]
            while path[-1] not in tree:
                path.append(int(pred[path[-1]]))
            if path[-1] == src:
                path.pop()
                tree.discard(src)
            ref_edges += lay.edge_ids(np.array(path[1:]), np.array(path[:-1])).tolist()
            ref_pads[k] = c
            tree |= set(path)
            left.discard(k)
        assert sorted(set(ref_edges)) == edges.tolist()
        assert [ref_pads[k] for k in range(len(terms))] == pads.tolist()
