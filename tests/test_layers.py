"""Layer orders of flat states (planner.layers), against orders replayed from fold sequences.

The oracle: a stack of simple folds is replayed tile by tile with heights — a fold turning the
tiles on one side of its line half a turn towards the top of the stack puts them above everything,
in reverse order (and towards the bottom, below everything) — so the true order of every flat
state of the sequence is known independently of the SAT encoding.
"""

from __future__ import annotations

import numpy as np
import pytest

import itertools
import math

from planner.continuous import _faces, _Flow, _Layers, _Planner, sheet_linkage
from planner.families import _Stack, random_simple_folds, simple_fold_design
from planner.layers import FlatOrders, order_conflicts, slots_of


def _replay(nx, ny, folds):
    """Heights along the stack's top (F,) and each tile's orientation sign after the folds."""
    st = _Stack(nx, ny)
    h = np.zeros(st.sheet.num_faces)
    for kind, c, angle in folds:
        side, _ = st.side(kind, c)
        st.fold(kind, c, angle)
        if angle > 0:
            top = h.max()
            h[side] = 2 * top + 1 - h[side]
        else:
            bottom = h.min()
            h[side] = 2 * bottom - 1 - h[side]
    return h, np.sign(np.linalg.det(st.M))


def _flat_state(nx, ny, folds):
    """(design, fold angles, tile corners, up, true heights along up) of a flat stack."""
    d = simple_fold_design("stack", nx, ny, folds)
    rho = np.zeros(d.sheet.num_edges)
    rho[d.creases] = np.deg2rad(d.fold_angles[d.creases])
    fc = _faces(d, rho)
    r = d.root_tile
    up = np.cross(fc[r, 1] - fc[r, 0], fc[r, 2] - fc[r, 0])
    up /= np.linalg.norm(up)
    h, det = _replay(nx, ny, folds)
    return d, rho, fc, up, h * det[r]  # the stack's top is the root's front when it lies face up


def _flat_stacks(count=24):
    """Random flat stacks (every fold ±180°) of 2 to 9 folds on square and oblong sheets."""
    out = []
    for i, (nx, ny) in enumerate([(4, 6), (5, 7), (6, 6), (8, 8), (8, 12), (12, 12)] * (count // 6)):
        folds = random_simple_folds(np.random.default_rng([nx, ny, i, 11]), nx, ny, 9)
        folds = [(k, c, 180 * (1 if a > 0 else -1)) for k, c, a in folds]
        if len(folds) >= 2:
            out.append((nx, ny, folds))
    return out


STACKS = _flat_stacks()


def _agree(slot, h1, h2) -> bool:
    """Whether two height vectors order every same-slot pair alike."""
    for s in np.unique(slot):
        m = np.flatnonzero(slot == s)
        if len(m) > 1:
            a, b = np.triu_indices(len(m), 1)
            if np.any((h1[m[a]] > h1[m[b]]) != (h2[m[a]] > h2[m[b]])):
                return False
    return True


@pytest.mark.parametrize("nx,ny,folds", STACKS, ids=[f"{nx}x{ny}-{len(f)}" for nx, ny, f in STACKS])
def test_the_replayed_order_meets_every_constraint(nx, ny, folds):
    d, rho, fc, up, truth = _flat_state(nx, ny, folds)
    assert order_conflicts(d.sheet, fc, rho, up, truth) == 0
    orders = FlatOrders(d.sheet, fc, rho, up)
    assert orders.feasible
    orders.close()


def test_a_broken_order_is_caught():
    """Swapping the two tiles of one flat fold, or reversing the whole stack, breaks constraints."""
    nx, ny, folds = STACKS[3]
    d, rho, fc, up, truth = _flat_state(nx, ny, folds)
    e = int(d.creases[np.argmax(np.abs(rho[d.creases]))])
    a, b = d.sheet.edges_faces[e]
    swapped = truth.copy()
    swapped[[a, b]] = swapped[[b, a]]
    assert order_conflicts(d.sheet, fc, rho, up, swapped) > 0
    assert order_conflicts(d.sheet, fc, rho, up, -truth) > 0


def _planner(d):
    flow = _Flow(sheet_linkage(d.sheet), d.creases, np.ones(d.sheet.num_edges), math.radians(2))
    return _Planner(d, flow, 3, 10_000, None, flat_rigid_only=True, layered=True)


def _states(d, nx, ny, folds):
    """Fold angles (E,) of the design's sheet after each prefix of the fold list."""
    out = []
    for k in range(len(folds) + 1):
        rho = np.zeros(d.sheet.num_edges)
        if k:
            dk = simple_fold_design("prefix", nx, ny, folds[:k])
            rho[dk.creases] = np.deg2rad(dk.fold_angles[dk.creases])
        out.append(rho)
    return out


def _true_release(planner, rho, before):
    """The rigid release candidate that undoes the last fold (from ``rho`` to ``before``)."""
    d = planner.design
    held = d.creases[np.abs(rho[d.creases]) > 1e-9]
    for c in planner.rigid_candidates(rho, held):
        r = rho + c.delta
        r[c.creases] = 0.0
        if np.abs(r - before).max() < 1e-9:
            return c
    raise AssertionError("the last fold is not among the rigid releases")


def _top_segment(slot, height, moving, up) -> bool:
    """Whether ``moving`` lies above (below) every other tile of each slot it occupies."""
    mv = np.zeros(len(slot), bool)
    mv[moving] = True
    h = height if up else -height
    return all(h[mv & (slot == s)].min() > h[~mv & (slot == s)].max(initial=-np.inf) for s in np.unique(slot[mv]))


@pytest.mark.parametrize("nx,ny,folds", STACKS[:12], ids=[f"{nx}x{ny}-{len(f)}" for nx, ny, f in STACKS[:12]])
def test_the_true_unfolding_passes_the_layer_test_all_the_way(nx, ny, folds):
    """Undoing the folds in reverse order: each last fold turns its tiles to the side the replayed
    order has them on (the planner's turning direction agrees with the oracle), and the layer test
    with the assumptions of every turn before it lets it turn."""
    d, rho, fc, up, truth = _flat_state(nx, ny, folds)
    planner = _planner(d)
    S = _states(d, nx, ny, folds)
    orders = FlatOrders(d.sheet, fc, rho, up)
    F = d.sheet.num_faces
    layers = _Layers(orders, np.zeros(F, np.int64), np.zeros(F, bool), np.zeros(0, np.int64))
    first = _true_release(planner, S[-1], S[-2])
    assert _top_segment(slots_of(fc), truth, first.moving, first.up)
    for k in range(len(folds), 0, -1):
        c = _true_release(planner, S[k], S[k - 1])
        lits = orders.turn_literals(slots_of(_faces(d, S[k])), layers.body, layers.flipped, c.moving, c.up)
        assert orders.consistent(np.concatenate([layers.assumed, lits])), f"fold {k}"
        # the other way the tiles would pass through the layers the fold laid them on
        other = orders.turn_literals(slots_of(_faces(d, S[k])), layers.body, layers.flipped, c.moving, not c.up)
        if len(other):
            assert not orders.consistent(np.concatenate([layers.assumed, other])), f"fold {k} upside down"
        layers = layers.after(type("Turn", (), {"moving": c.moving, "turn": lits})())
    orders.close()


def _brute_orders(slot):
    """Every layer order of the slots (heights), by brute force over permutations per slot."""
    groups = [np.flatnonzero(slot == s) for s in np.unique(slot)]
    for perms in itertools.product(*(itertools.permutations(range(len(g))) for g in groups)):
        h = np.zeros(len(slot))
        for g, p in zip(groups, perms):
            h[g] = p
        yield h


SMALL = [(2, 2, [("x", 1, 180), ("y", 1, -180)]), (2, 2, [("y", 1, 180), ("x", 1, 180)]),
         (3, 2, [("x", 2, 180), ("x", 1, -180)]), (3, 2, [("x", 1, -180), ("x", 0, 180)]),
         (2, 3, [("y", 2, 180), ("y", 1, 180)]), (3, 3, [("d", 0, 180), ("x", 2, -180)]),
         (2, 2, [("d", 0, 180), ("a", 2, -180)]), (4, 1, [("x", 3, -180), ("x", 2, 180), ("x", 1, -180)]),
         (4, 1, [("x", 2, 180), ("x", 1, 180)])]


@pytest.mark.parametrize("nx,ny,folds", SMALL, ids=[f"{nx}x{ny}-{f}" for nx, ny, f in SMALL])
def test_the_layer_test_matches_brute_force_on_small_stacks(nx, ny, folds):
    """For every rigid release of a small flat stack: the SAT answer equals "some layer order
    without conflicts has the moving tiles on top (or at the bottom) of every slot they share"."""
    d, rho, fc, up, truth = _flat_state(nx, ny, folds)
    slot = slots_of(fc)
    valid = [h for h in _brute_orders(slot) if order_conflicts(d.sheet, fc, rho, up, h) == 0]
    assert any(_agree(slot, h, truth) for h in valid)  # the replayed order is one of them
    planner = _planner(d)
    held = d.creases[np.abs(rho[d.creases]) > 1e-9]
    orders = FlatOrders(d.sheet, fc, rho, up)
    F = d.sheet.num_faces
    answers = []
    for c in planner.rigid_candidates(rho, held):
        for way in (c.up, not c.up):
            lits = orders.turn_literals(slot, np.zeros(F, np.int64), np.zeros(F, bool), c.moving, way)
            expected = any(_top_segment(slot, h, c.moving, way) for h in valid)
            assert orders.consistent(lits) == expected
            answers.append(expected)
    assert True in answers and False in answers  # both answers occur: the test can tell
    orders.close()
