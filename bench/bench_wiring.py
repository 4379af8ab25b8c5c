"""Wiring time and length (docs/design.md §3.11), run by hand: ``python bench/bench_wiring.py [PLAN.json …]``.

Without arguments: the README's sample combinations on one 8 × 8 sheet, with edge actuators on
every crease and a group per design and fold direction (the shape of the planner's groups without
running the continuous planner), the thread model of tray + boat, and the tray refined to
128 × 128 with an actuator on every crease in one group (then the process's peak RSS, that
instance's). With arguments: the actuators and groups of plan.json files written by
``selffold plan``. Prints one row per instance and layer count: nets, actuators, rounds of
negotiation, total trace length, pins, vias, the routing graph's build time (once per sheet,
cached after), the routing time, and the nets in conflict after the first round (before
negotiation) and at the end. ``--data`` adds the planner instances kept for the tests
(tests/data/wiring: the actuators and groups of real plans).
"""

from __future__ import annotations

import json
import resource
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from planner import wiring  # noqa: E402
from planner.formats import load_design  # noqa: E402
from planner.sheet import sheet_for  # noqa: E402
from planner.threads import threading_plan  # noqa: E402
from planner.wiring import Actuator, route_wiring  # noqa: E402

sys.path.insert(0, str(ROOT / "bench"))
from measure import Row, peak_mib  # noqa: E402

#: The README's target for routing the sample combinations (8 × 8, every net routed).
TARGET_S = 1.0


def samples(names, n=8):
    designs = [load_design(x) for x in names]
    designs = [d.refined(n // d.sheet.nx) for d in designs]
    groups: dict[int, set] = {}
    for k, d in enumerate(designs):
        for e in d.creases:
            groups.setdefault(int(e), set()).add(2 * k + 1 + int(d.fold_angles[e] > 0))
    return designs[0].sheet, [Actuator("edge", e, tuple(sorted(g))) for e, g in sorted(groups.items())], False


def threaded(names, n=8):
    designs = [load_design(x) for x in names]
    designs = [d.refined(n // d.sheet.nx) for d in designs]
    s = designs[0].sheet
    groups = [[(int(e), float(d.fold_angles[e])) for e in d.creases if d.fold_angles[e] == a]
              for d in designs for a in (180.0, -180.0)]
    th = threading_plan(s, groups, group_ids=list(range(1, len(groups) + 1)))
    acts = [Actuator("thread", int(a.edge), (th.group_ids[int(th.threads_group[a.thread])],), int(a.tile))
            for a in th.actuators]
    return s, acts, True


def tray_refined(n=128):
    """The tray refined to n × n with an edge actuator on every crease (640 at 128), all in one
    group: the wiring of a one-group plan of the refined tray, without running the planner."""
    d = load_design("tray")
    d = d.refined(n // d.sheet.nx)
    return d.sheet, [Actuator("edge", int(e), (1,)) for e in sorted(d.creases)], False


def from_plan(path):
    doc = json.loads(Path(path).read_text())
    s = sheet_for(doc["sheet"]["nx"], doc["sheet"]["ny"])

    def edge(h):
        return s.edge_at(tuple(h[0]), tuple(h[1]))

    if doc["model"] == "thread":
        acts = []
        for a in doc["actuators"]:
            t = doc["threads"][a["thread"]]
            tile = next(f for f in range(s.num_faces)
                        if sorted(s.vertices_coords[s.faces_vertices[f]].tolist()) == sorted(a["tile"]))
            acts.append(Actuator("thread", edge(a["edge"]), (t["group"],), tile))
        return s, acts, True
    by: dict[int, set] = {}
    for g in doc["groups"]:
        for f in g["folds"]:
            by.setdefault(edge(f["hinge"]), set()).add(g["id"])
    return s, [Actuator("edge", edge(a["hinge"]), tuple(sorted(by.get(edge(a["hinge"]), ())))) for a in doc["actuators"]], False


def from_data(path):
    """A planner instance of tests/data/wiring (sheet, hinges or tiles by corners, groups)."""
    doc = json.loads(Path(path).read_text())
    s = sheet_for(doc["sheet"]["nx"], doc["sheet"]["ny"])
    X = s.vertices_coords
    acts = []
    for a in doc["actuators"]:
        if doc["model"] == "thread":
            tile = next(f for f in range(s.num_faces) if sorted(X[s.faces_vertices[f]].tolist()) == sorted(a["tile"]))
            acts.append(Actuator("thread", s.edge_at(*map(tuple, a["edge"])), tuple(a["groups"]), tile))
        else:
            acts.append(Actuator("edge", s.edge_at(*map(tuple, a["hinge"])), tuple(a["groups"])))
    return s, acts, doc["model"] == "thread"


def bench_rows(argv, peak=False) -> list[Row]:
    """Runs the bench on ``argv``'s instances (see the module doc), prints its table and returns a
    :class:`~measure.Row` per instance and layer count (routing time; target :data:`TARGET_S` on
    8 × 8 sheets); ``peak``: one more traced routing each."""
    rows: list[Row] = []
    data = "--data" in argv
    argv = [a for a in argv if a != "--data"]
    cases = [(Path(p).parent.name or p, lambda p=p: from_plan(p)) for p in argv]
    if data:
        cases += [(f"plan {p.stem}", lambda p=p: from_data(p)) for p in sorted((ROOT / "tests/data/wiring").glob("*.json"))]
    if not cases:
        cases = [
            ("airplane+boat+table", lambda: samples(("airplane", "boat", "table"))),
            ("tray+boat", lambda: samples(("tray", "boat"))),
            ("cup+bench+elephant", lambda: samples(("cup", "bench", "elephant"))),
            ("tray+boat thread", lambda: threaded(("tray", "boat"))),
            ("tray 128x128 1 group", lambda: tray_refined(128)),
        ]
    print(f"{'instance':24} {'L':>2} {'nets':>5} {'acts':>5} {'rounds':>6} {'length':>8} {'pins':>5} {'vias':>5} "
          f"{'graph ms':>9} {'route ms':>9} {'conf1':>5} {'conf':>4} routed")
    for name, make in cases:
        s, acts, holes = make()
        wiring._routing_graph.cache_clear()
        t0 = time.perf_counter()
        wiring.routing_graph(s, holes=holes)
        graph = time.perf_counter() - t0
        for layers in (2, 3):
            t0 = time.perf_counter()
            w = route_wiring(s, acts, layers=layers, holes=holes, find_fix=False)
            route = time.perf_counter() - t0
            vias = sum(len(n["vias"]) for n in w.nets)
            print(f"{name:24} {layers:>2} {len(w.nets):>5} {len(acts):>5} {w.iterations:>6} {w.total_length:>8.2f} "
                  f"{len(w.pins):>5} {vias:>5} {graph * 1e3:>9.1f} {route * 1e3:>9.1f} "
                  f"{w.info.get('first_conflicts', 0):>5} {len(w.info.get('conflicted', ())):>4} {w.routed}")
            traced = peak_mib(lambda: route_wiring(s, acts, layers=layers, holes=holes, find_fix=False)) if peak else None
            rows.append(Row(f"wiring, {layers} layers", name, s.nx if s.nx == s.ny else None, len(s.hinges), route,
                            TARGET_S if (s.nx, s.ny) == (8, 8) else None, traced,
                            f"{len(w.nets)} nets, {len(acts)} actuators, {w.iterations} rounds, routed {w.routed}"
                            + (f"; routing graph {graph * 1e3:.0f} ms (once per sheet)" if graph else "")))
            graph = 0.0
    # (the process's peak: the last and largest instance's, 128 × 128 without arguments)
    print(f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    return rows


def main(argv):
    bench_rows(argv)


if __name__ == "__main__":
    main(sys.argv[1:])
