"""Orientation search: a D4 element per design minimising (or maximising) a plan metric (§6).

The paper tries every combination of orientations (8^k) and reports the best and the worst for
edge actuators, groups and bidirectional edges (Table V). Here the search is exact and faster:

* Orienting a design permutes its hinges, so its phase plan is permuted, never re-planned
  (:meth:`PhasePlan.oriented`).
* The metrics are invariant under one global symmetry applied to every design, so the first
  design is fixed at ``id``; orientations that give a design the same phase plan (its own
  symmetry, e.g. all 8 for the 4-fold symmetric tray) are tried once; and the first design's own
  symmetries also act on the second design's choices, so only one choice per orbit is tried.
* Branch and bound, designs assigned one at a time with all of a design's orientations scored at
  once (numpy over hinges): every metric only grows as designs are added (the union of hinges
  grows; a hinge once bidirectional stays so; groups only split or get added), so a partial
  plan's value bounds the minimum below — sharpened by a look-ahead, the largest over the
  unassigned designs of the best value each would give alone. The maximum is bounded above by
  the value plus, per unassigned design, the most it could add (new hinges for actuators;
  creases on not-yet-bidirectional hinges for biedges; new angled edges for groups, since there
  are never more groups than angled edges).

Groups are counted exactly: each angled edge carries a bit set of the (design, phase) pairs that
command it, and groups are the distinct non-empty bit sets.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from .discrete import PhasePlan
from .groups import angle_codes, group_plan
from .sheet import Sheet, compose_orientations
from .threads import threading_formula, threading_plan
from .twosat import solve_2sat

#: Objectives of the search and the metric each one minimises.
OBJECTIVES = ("actuators", "groups", "biedges")
METRIC = {"actuators": "actuators", "groups": "groups", "biedges": "bidirectional_edges"}


def plan_metrics(phase_plans: Sequence[PhasePlan]) -> dict:
    """Exact metrics of designs on one sheet: actuators, groups, bidirectional_edges, phases."""
    return group_plan(phase_plans).metrics


def _plan_key(pp: PhasePlan) -> tuple:
    return tuple((ph.edges.tobytes(), ph.angles.tobytes()) for ph in pp.phases)


@dataclass(frozen=True, eq=False)
class DesignOrientations:
    """The distinct oriented phase plans of one design.

    ``names[k]`` is the first orientation (in ``ORIENTATIONS`` order) giving ``plans[k]``;
    ``class_of[name]`` the index k of the plan an orientation gives; ``stabilizer`` the
    orientations that leave the plan unchanged (the design's own symmetry group).
    """

    names: tuple[str, ...]
    plans: tuple[PhasePlan, ...]
    class_of: dict
    stabilizer: tuple[str, ...]


def distinct_orientations(pp: PhasePlan) -> DesignOrientations:
    """Group the allowed orientations of a design by the phase plan they produce."""
    names, plans, keys, class_of = [], [], {}, {}
    for o in pp.design.sheet.allowed_orientations:
        oriented = pp.oriented(o)
        key = _plan_key(oriented)
        if key not in keys:
            keys[key] = len(names)
            names.append(o)
            plans.append(oriented)
        class_of[o] = keys[key]
    stab = tuple(o for o, k in class_of.items() if k == 0)
    return DesignOrientations(tuple(names), tuple(plans), class_of, stab)


@dataclass(frozen=True)
class OrientationSearch:
    """Best and worst orientation per design for one objective (paper §6, Table V).

    ``best``/``worst`` give one orientation name per design, in the designs' order, the first
    always ``id``; ``best_value``/``worst_value`` the metric there. ``nodes`` counts the partial
    or complete combinations scored, ``combinations`` the full search space (allowed
    orientations per design multiplied), ``distinct`` the distinct oriented plans per design.
    """

    objective: str
    best: tuple[str, ...]
    best_value: int
    worst: tuple[str, ...]
    worst_value: int
    nodes: int
    combinations: int
    distinct: tuple[int, ...]


# ------------------------------------------------------------------------ encoding
@dataclass
class _Options:
    """The distinct orientations of one design as dense arrays over hinges and angled edges."""

    names: list
    any: np.ndarray  # (O, E) bool: hinge commanded
    pos: np.ndarray  # (O, E) bool: valley commanded
    neg: np.ndarray  # (O, E) bool: mountain commanded
    present: np.ndarray  # (O, A) bool: angled edge commanded
    sig: np.ndarray  # (O, A, W) uint64: its (design, phase) bits


def _encode(choices: Sequence[DesignOrientations], options: Sequence[Sequence[int]], E: int):
    """Encode the options (indices into each design's distinct plans) over compressed angled ids."""
    rows = []  # (design, option, angled id, bit)
    offset = 0
    for d, (ch, opts) in enumerate(zip(choices, options)):
        for o, k in enumerate(opts):
            for p, ph in enumerate(ch.plans[k].phases):
                ids = ph.edges * 5 + angle_codes(ph.angles)
                rows.append((np.full(len(ids), d), np.full(len(ids), o), ids, np.full(len(ids), offset + p)))
        offset += choices[d].plans[0].num_phases
    W = max(1, -(-offset // 64))
    if rows:
        dd, oo, ids, bit = (np.concatenate([r[k] for r in rows]).astype(np.int64) for k in range(4))
    else:
        dd = oo = ids = bit = np.zeros(0, dtype=np.int64)
    uniq, a = np.unique(ids, return_inverse=True)
    A = len(uniq)
    out = []
    for d, opts in enumerate(options):
        O = len(opts)
        m = dd == d
        o, e, aa, b = oo[m], ids[m] // 5, a[m], bit[m]
        code = ids[m] % 5
        anyh = np.zeros((O, E), dtype=bool)
        anyh[o, e] = True
        pos = np.zeros((O, E), dtype=bool)
        pos[o[code > 2], e[code > 2]] = True
        neg = np.zeros((O, E), dtype=bool)
        neg[o[code < 2], e[code < 2]] = True
        present = np.zeros((O, A), dtype=bool)
        present[o, aa] = True
        sig = np.zeros((O, A, W), dtype=np.uint64)
        np.bitwise_or.at(sig, (o, aa, b // 64), np.left_shift(np.uint64(1), (b % 64).astype(np.uint64)))
        out.append(_Options([choices[d].names[k] for k in opts], anyh, pos, neg, present, sig))
    return out, A, W


def _distinct_nonzero(sig: np.ndarray) -> np.ndarray:
    """Number of distinct non-zero bit sets per row of (B, A, W) -> (B,)."""
    B, A, W = sig.shape
    if A == 0:
        return np.zeros(B, dtype=np.int64)
    if W == 1:
        s = np.sort(sig[:, :, 0], axis=1)
        return (s[:, 1:] != s[:, :-1]).sum(axis=1) + 1 - (s[:, 0] == 0)
    out = np.empty(B, dtype=np.int64)
    for r in range(B):
        u = np.unique(sig[r], axis=0)
        out[r] = len(u) - int(not u[0].any())
    return out


class _State:
    __slots__ = ("any", "pos", "neg", "present", "sig")

    def __init__(self, any_, pos, neg, present, sig):
        self.any, self.pos, self.neg, self.present, self.sig = any_, pos, neg, present, sig


def _expand(state: _State, opt: _Options, objective: str):
    """All children of ``state`` for one design's options: new states and their metric values."""
    anyh = state.any[None] | opt.any
    pos = state.pos[None] | opt.pos
    neg = state.neg[None] | opt.neg
    present = state.present[None] | opt.present
    sig = state.sig[None] | opt.sig
    if objective == "actuators":
        values = anyh.sum(axis=1)
    elif objective == "biedges":
        values = (pos & neg).sum(axis=1)
    else:
        values = _distinct_nonzero(sig)
    return values, (anyh, pos, neg, present, sig)


def _added_at_most(state: _State, opt: _Options, objective: str) -> int:
    """The most one design can add to the metric of a partial plan (for the upper bound)."""
    if objective == "actuators":
        return int((opt.any & ~state.any[None]).sum(axis=1).max())
    if objective == "biedges":
        bi = state.pos & state.neg
        return int((opt.any & ~bi[None]).sum(axis=1).max())
    return int((opt.present & ~state.present[None]).sum(axis=1).max())


def _branch_and_bound(opts: list[_Options], order: list[int], objective: str, sense: int, root: _State):
    """Exact min (sense = 1) or max (sense = -1) over one option per design."""
    k = len(order)
    best = [np.inf if sense > 0 else -np.inf, None]
    nodes = [0]

    def better(v):
        return sense * v < sense * best[0]

    def dfs(depth: int, state: _State, combo: list, expanded=None):
        d = order[depth]
        values, arrays = expanded if expanded is not None else _expand(state, opts[d], objective)
        nodes[0] += len(values)
        idx = np.argsort(sense * values, kind="stable")
        if depth == k - 1:
            o = int(idx[0])
            if better(values[o]):
                best[0], best[1] = int(values[o]), combo + [o]
            return
        for o in idx.tolist():
            v = int(values[o])
            if sense > 0 and not better(v):
                break  # sorted: no later sibling can do better
            child = _State(*(a[o] for a in arrays))
            rest = order[depth + 1 :]
            nxt = None
            if sense > 0:
                # Look-ahead lower bound: each remaining design alone adds at least its best.
                bound = v
                for j, dj in enumerate(rest):
                    vals, arr = _expand(child, opts[dj], objective)
                    nodes[0] += len(vals)
                    bound = max(bound, int(vals.min()))
                    if j == 0:
                        nxt = (vals, arr)
                    if not better(bound):
                        break
            else:
                if objective == "groups":
                    bound = int(child.present.sum())
                else:
                    bound = v
                bound += sum(_added_at_most(child, opts[dj], objective) for dj in rest)
                if objective == "groups":
                    bound = max(bound, v)
            if not better(bound):
                continue
            dfs(depth + 1, child, combo + [o], nxt)

    dfs(0, root, [])
    return best[0], best[1], nodes[0]


def _search_space(phase_plans: Sequence[PhasePlan]):
    choices = [distinct_orientations(pp) for pp in phase_plans]
    options: list[list[int]] = [[0]] + [list(range(len(c.names))) for c in choices[1:]]
    if len(choices) > 1:
        # The first design's symmetries act on the second design's choices: keep one per orbit.
        first, second = choices[0], choices[1]
        keep = []
        for k, name in enumerate(second.names):
            orbit = {second.class_of[compose_orientations(g, name)] for g in first.stabilizer}
            if min(orbit) == k:
                keep.append(k)
        options[1] = keep
    return choices, options


def orientation_search(phase_plans: Sequence[PhasePlan], objective: str = "actuators") -> OrientationSearch:
    """Exact best and worst orientations of each design for ``objective`` (paper §6, Table V).

    ``phase_plans`` are the designs' phases on one common sheet (already scaled, not oriented).
    ``objective`` is ``"actuators"`` (edge actuators), ``"groups"`` or ``"biedges"``
    (bidirectional hinges). Returns the optimum and the worst value with an orientation per
    design that attains each. Exact: equals the brute force over all 8^k combinations (see
    :func:`brute_force_orientations`), typically scoring a small fraction of them.
    """
    return orientation_searches(phase_plans, (objective,))[objective]


def orientation_searches(
    phase_plans: Sequence[PhasePlan], objectives: Sequence[str] = OBJECTIVES
) -> dict[str, OrientationSearch]:
    """:func:`orientation_search` for several objectives, sharing the oriented plans."""
    for objective in objectives:
        if objective not in OBJECTIVES:
            raise ValueError(f"unknown objective {objective!r}; use one of {', '.join(OBJECTIVES)}")
    phase_plans = list(phase_plans)
    sheet = phase_plans[0].design.sheet
    choices, options = _search_space(phase_plans)
    opts, A, W = _encode(choices, options, sheet.num_edges)
    E = sheet.num_edges
    k = len(phase_plans)
    # Search the first design first (fixed), then the others largest first (tighter bounds).
    size = [int(o.any.sum(axis=1).max()) for o in opts]
    order = [0] + sorted(range(1, k), key=lambda d: (-size[d], d))
    root = _State(np.zeros(E, bool), np.zeros(E, bool), np.zeros(E, bool), np.zeros(A, bool), np.zeros((A, W), np.uint64))
    total = int(np.prod([len(pp.design.sheet.allowed_orientations) for pp in phase_plans]))
    out = {}
    for objective in objectives:
        results = {}
        nodes = 0
        for sense in (1, -1):
            value, combo, n = _branch_and_bound(opts, order, objective, sense, root)
            nodes += n
            names = [None] * k
            for depth, o in enumerate(combo):
                names[order[depth]] = opts[order[depth]].names[o]
            results[sense] = (tuple(names), int(value))
        out[objective] = OrientationSearch(
            objective,
            results[1][0],
            results[1][1],
            results[-1][0],
            results[-1][1],
            nodes,
            total,
            tuple(len(c.names) for c in choices),
        )
    return out


def reduced_combinations(phase_plans: Sequence[PhasePlan]):
    """Yield ``(orientation names, oriented plans)`` over the reduced space: the first design
    fixed, each design's own symmetries skipped, the first design's symmetries acting on the
    second. Every combination of all 8^k has one here with equal metrics."""
    choices, options = _search_space(phase_plans)
    for combo in itertools.product(*options):
        yield (
            tuple(choices[d].names[o] for d, o in enumerate(combo)),
            tuple(choices[d].plans[o] for d, o in enumerate(combo)),
        )


def enumerate_orientations(
    phase_plans: Sequence[PhasePlan],
    evaluate: Callable[[tuple[PhasePlan, ...]], float],
) -> tuple[tuple[tuple[str, ...], float], tuple[tuple[str, ...], float], int]:
    """Best and worst of any metric by enumerating :func:`reduced_combinations` — for metrics
    without a bound, e.g. thread counts (paper §5).

    Returns ``((best names, value), (worst names, value), combinations evaluated)``.
    """
    best = worst = None
    count = 0
    for names, plans in reduced_combinations(phase_plans):
        v = evaluate(plans)
        count += 1
        if best is None or v < best[1]:
            best = (names, v)
        if worst is None or v > worst[1]:
            worst = (names, v)
    return best, worst, count


def brute_force_orientations(phase_plans: Sequence[PhasePlan]) -> dict[str, tuple[int, int]]:
    """``{objective: (min, max)}`` over *all* combinations of allowed orientations (8^k), each
    scored by :func:`plan_metrics` — the paper's exhaustive search, as a reference."""
    values = {o: [] for o in OBJECTIVES}
    for combo in itertools.product(*(pp.design.sheet.allowed_orientations for pp in phase_plans)):
        m = plan_metrics([pp.oriented(o) for pp, o in zip(phase_plans, combo)])
        for objective in OBJECTIVES:
            values[objective].append(m[METRIC[objective]])
    return {o: (min(v), max(v)) for o, v in values.items()}


# ----------------------------------------------------------------------------------------------
# The thread model (paper §5 with §6): orientations by thread count
# ----------------------------------------------------------------------------------------------
def thread_groups(groups) -> list[list]:
    """Each group's (hinge, angle) folds, the input of the threading formula."""
    return [list(g.folds) for g in groups]


def thread_orientation_search(sheet: Sheet, scaled: Sequence[PhasePlan]) -> dict:
    """Best and worst thread counts over every reduced orientation combination.

    Thread counts have no monotone bound (adding a design can merge runs of one group), so the
    reduced space (first design fixed, own symmetries skipped) is searched depth first in the
    order of :func:`reduced_combinations`. Unthreadability *is* monotone: adding a design only
    adds folds and splits groups, so every clause of the threading formula of the first d designs
    is a clause of any completion's formula — when the first d designs cannot be threaded, no
    completion can, and the whole subtree is counted unthreadable without threading it (a 2-SAT
    check per node). The same holds for any subset of the designs, so first every orientation of
    every other design is paired with the first design alone and dropped when that pair cannot be
    threaded. Complete combinations are threaded as before; combinations that cannot be threaded
    are counted and skipped. Raises the first combination's conflict when no combination can be
    threaded.
    """
    choices, options = _search_space(scaled)
    k = len(scaled)
    count = int(np.prod([len(o) for o in options], dtype=np.int64))
    best = worst = None
    threaded = 0

    def threadable(plans) -> bool:
        gp = group_plan(plans)
        formula = threading_formula(sheet, thread_groups(gp.groups))
        return solve_2sat(formula.num_vars, formula.clauses).satisfiable

    first = choices[0].plans[options[0][0]]
    options = [options[0]] + [
        [o for o in options[d] if threadable((first, choices[d].plans[o]))] if k > 2 else options[d]
        for d in range(1, k)
    ]

    def visit(depth: int, combo: list):
        nonlocal best, worst, threaded
        for o in options[depth]:
            combo.append(o)
            plans = tuple(choices[d].plans[c] for d, c in enumerate(combo))
            if depth + 1 < k:
                if depth < 2 or threadable(plans):  # (depth 1: the pair check above)
                    visit(depth + 1, combo)
            else:
                names = tuple(choices[d].names[c] for d, c in enumerate(combo))
                gp = group_plan(plans)
                groups = thread_groups(gp.groups)
                formula = threading_formula(sheet, groups)
                if solve_2sat(formula.num_vars, formula.clauses).satisfiable:  # (no explanation built)
                    threaded += 1
                    n = threading_plan(sheet, groups, group_ids=[g.id for g in gp.groups]).num_threads
                    if best is None or n < best[1]:
                        best = (names, n)
                    if worst is None or n > worst[1]:
                        worst = (names, n)
            combo.pop()

    if all(options):
        visit(0, [])
    if best is None:
        names, plans = next(iter(reduced_combinations(scaled)))
        gp = group_plan(plans)
        threading_plan(sheet, thread_groups(gp.groups), group_ids=[g.id for g in gp.groups])  # raises its conflict
    return {
        "best": int(best[1]),
        "worst": int(worst[1]),
        "best_orientations": best[0],
        "worst_orientations": worst[0],
        "combinations": count,
        "unthreadable": count - threaded,
    }
