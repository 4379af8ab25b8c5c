"""Sampling-based fallback of the continuous plan: RRT-Connect on the constraint manifold
(docs/design.md §3.2 (e)).

When the unfolding strategies of :mod:`planner.continuous` find no motion, two trees grow in
the space of the design's fold angles (every other hinge stays at 0), one rooted at the flat
sheet and one at the design, until they meet (Kuffner & LaValle's RRT-Connect):

* a random target is drawn in the box [−180°, 180°]ⁿ (or, now and then, the other tree's root);
* the nearest node of the growing tree takes one step of at most ``step_deg`` per crease
  towards it: the direction is projected onto the tangent space of the closure constraints
  (``(I − C⁺C) d`` over the creases that can move: a crease at ±180° may only turn back), then
  the Newton corrector of the unfolding (:meth:`planner.continuous._Flow.correct`) puts the new
  state back on the manifold; a crease is never carried beyond ±180° (it is clamped and held);
* a new node is kept only if it closes, stays within the step limit of its parent, has no
  crossing tiles and keeps the layer order of coplanar stacked tiles along the tree edge from
  its parent (:class:`planner.collision.LayerOrder`, one per node);
* the other tree then greedily extends towards the new node; when the two meet within one step
  the path root → node → node → root is the motion, which the caller checks once more as a
  whole (:func:`planner.collision.motion_penetration`).

The search stops at the time limit, or early when the design's tree cannot grow at all (a
design whose ±180° creases cannot leave that state). The failure names how far each tree got
and the creases that differ most where the trees came closest.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .collision import LayerOrder, penetrating_pairs
from .design import Design
from .errors import PlanningError
from .kinematics import facet_walk

_PI = math.pi
#: Angles within this of ±π count as held at ±180° (radians).
_FLAT = 1e-9
#: A crease that ends a step within this of 0 or ±180° is put there exactly (degrees).
SNAP_DEG = 1.0


@dataclass
class _Tree:
    """Nodes (crease angles, radians), their parents and the layer order reached at each."""

    q: np.ndarray  # (capacity, n)
    size: int = 0
    parent: list = field(default_factory=list)
    order: list = field(default_factory=list)

    def add(self, q, parent, order) -> int:
        if self.size == len(self.q):
            self.q = np.concatenate([self.q, np.zeros_like(self.q)])
        self.q[self.size] = q
        self.parent.append(parent)
        self.order.append(order)
        self.size += 1
        return self.size - 1

    def nearest(self, q) -> int:
        return int(np.argmin(np.abs(self.q[: self.size] - q).max(axis=1)))

    def path(self, i) -> list[int]:
        out = []
        while i >= 0:
            out.append(i)
            i = self.parent[i]
        return out


@dataclass
class SamplingResult:
    """States from the design to flat (full fold-angle vectors, radians) and statistics."""

    path: list
    info: dict


class _Sampler:
    def __init__(self, design: Design, flow, step_deg: float, rng: np.random.Generator):
        self.design = design
        self.flow = flow
        self.creases = np.asarray(flow.creases, int)
        self.E = design.sheet.num_edges
        self.eta = math.radians(step_deg)
        self.rng = rng
        moving = np.zeros(self.E, bool)
        moving[self.creases] = True
        walk = facet_walk(design.sheet, moving, design.root_tile)  # the unfolding's walk (cached)
        self.faces = walk.faces_coords
        self.facets = walk.label
        self.col_of = np.full(self.E, -1)
        self.reasons: dict[str, int] = {}
        self.snap = math.radians(SNAP_DEG)

    def full(self, q: np.ndarray) -> np.ndarray:
        rho = np.zeros(self.E)
        rho[self.creases] = q
        return rho

    def refuse(self, why: str):
        self.reasons[why] = self.reasons.get(why, 0) + 1
        return None

    def step(self, q0: np.ndarray, target: np.ndarray, order):
        """One projected step from ``q0`` towards ``target``: (q, layer order) or None."""
        d = target - q0
        at_pi = np.abs(np.abs(q0) - _PI) <= _FLAT
        d[at_pi & (d * np.sign(q0) >= 0)] = 0.0  # a crease at ±180° may only turn back
        size = np.abs(d).max(initial=0.0)
        if size < 1e-12:
            return self.refuse("no direction")
        d *= min(1.0, self.eta / size)
        movable = np.flatnonzero(d != 0)
        free_idx = np.flatnonzero(~at_pi | (d != 0))
        free = self.creases[free_idx]
        rho0 = self.full(q0)
        system = self.flow.system
        _, Wk, _ = system.kernel(rho0)  # the fused kernel and its cached index plan per free set
        C = system.build(Wk, system.plan(free))
        dd = d[free_idx]
        dt = dd - self.flow.system.min_norm(C, C @ dd)
        ts = np.abs(dt).max(initial=0.0)
        if ts < 1e-9 or len(movable) == 0:
            return self.refuse("no tangent direction")
        dt *= min(1.0, self.eta / ts)
        trial = rho0.copy()
        trial[free] += dt
        f = free
        over = np.abs(trial[f]) > _PI
        if over.any():
            trial[f[over]] = np.sign(trial[f[over]]) * _PI
        f = f[np.abs(np.abs(trial[f]) - _PI) > _FLAT]
        out = self.flow.correct(trial, f)
        if out is None:
            return self.refuse("the corrector does not converge")
        if (np.abs(out[self.creases]) > _PI + 1e-12).any():
            return self.refuse("a crease beyond ±180°")
        # Land exactly on the singular strata (a crease at 0 or ±180°), where the branches of
        # the manifold meet and the tree can turn onto another one.
        q = out[self.creases]
        near0 = (np.abs(q) < self.snap) & (q != 0)
        nearpi = (np.abs(np.abs(q) - _PI) < self.snap) & (np.abs(np.abs(q) - _PI) > _FLAT)
        if near0.any() or nearpi.any():
            snapped = out.copy()
            snapped[self.creases[near0]] = 0.0
            snapped[self.creases[nearpi]] = np.sign(q[nearpi]) * _PI
            keep = ~(near0 | nearpi) & (np.abs(np.abs(q) - _PI) > _FLAT)
            fixed = self.flow.correct(snapped, self.creases[keep])
            if fixed is not None:
                out = fixed
                q = out[self.creases]
        if np.abs(q - q0).max() > self.flow.frame_cap or np.abs(q - q0).max() < 1e-6:
            return self.refuse("step too long or too short")
        fc = self.faces(out)
        if len(penetrating_pairs(self.design.sheet, fc, facets=self.facets)):
            return self.refuse("crossing tiles")
        o = order.copy()
        if o.update(fc) is not None:
            return self.refuse("layers passing through each other")
        return q, o


def sampling_plan(
    design: Design,
    flow,
    *,
    time_limit: float = 30.0,
    step_deg: float = 3.0,
    seed: int = 0,
    goal_bias: float = 0.1,
    max_nodes: int = 200_000,
) -> SamplingResult:
    """RRT-Connect between the flat sheet and ``design`` (module docstring).

    ``flow`` is the unfolding's :class:`planner.continuous._Flow` (its constraint system and
    corrector). Returns the states from the design to flat; raises :class:`PlanningError`
    saying how far the trees got, where they came closest and which vertices block, and
    suggesting that a motion be supplied.
    """
    t0 = time.perf_counter()
    s = _Sampler(design, flow, step_deg, np.random.default_rng(seed))
    n = len(s.creases)
    q_design = np.deg2rad(design.fold_angles[s.creases])
    q_design[np.abs(np.abs(q_design) - _PI) <= 1e-9] = np.sign(q_design[np.abs(np.abs(q_design) - _PI) <= 1e-9]) * _PI
    q_flat = np.zeros(n)
    sheet = design.sheet
    o_flat = LayerOrder(sheet, facets=s.facets)
    o_flat.update(s.faces(s.full(q_flat)))
    o_design = LayerOrder(sheet, facets=s.facets)
    o_design.update(s.faces(s.full(q_design)))
    A = _Tree(np.zeros((256, n)))
    B = _Tree(np.zeros((256, n)))
    A.add(q_flat, -1, o_flat)
    B.add(q_design, -1, o_design)
    roots = {id(A): q_flat, id(B): q_design}
    best = (np.inf, 0, 0)  # closest approach (distance, node in A, node in B)
    iters = 0
    grow, other = B, A  # start from the design: a blocked design is found at once

    def extend(tree, target):
        i = tree.nearest(target)
        res = s.step(tree.q[i].copy(), target, tree.order[i])
        if res is None:
            return None
        return tree.add(res[0], i, res[1])

    while time.perf_counter() - t0 < time_limit and A.size + B.size < max_nodes:
        iters += 1
        if B.size == 1 and iters > 200:
            break  # the design cannot move at all
        target = roots[id(other)] if s.rng.random() < goal_bias else s.rng.uniform(-_PI, _PI, n)
        j = extend(grow, target)
        if j is not None:
            # connect: the other tree walks towards the new node while it can
            q_new = grow.q[j]
            k = None
            while time.perf_counter() - t0 < time_limit:
                k2 = extend(other, q_new)
                if k2 is None:
                    break
                k = k2
                if np.abs(other.q[k] - q_new).max() <= s.flow.frame_cap:
                    break
            if k is None:
                k = other.nearest(q_new)
            dist = float(np.abs(other.q[k] - q_new).max())
            ia, ib = (j, k) if grow is A else (k, j)
            if dist < best[0]:
                best = (dist, ia, ib)
            if dist <= s.flow.frame_cap:
                pa, pb = A.path(ia)[::-1], B.path(ib)
                states = [s.full(A.q[i]) for i in pa] + [s.full(B.q[i]) for i in pb]
                info = {
                    "nodes": int(A.size + B.size),
                    "iterations": iters,
                    "sampling_time_s": time.perf_counter() - t0,
                }
                return SamplingResult(states[::-1], info)
        grow, other = other, grow
    # failure: how far each tree got, where they came closest
    reach_a = float(np.abs(A.q[: A.size]).max(axis=1).max(initial=0.0))
    dist_b = float(np.abs(B.q[: B.size] - q_design).max(axis=1).max(initial=0.0))
    dist, ia, ib = best
    gap = np.abs(A.q[ia] - B.q[ib])
    worst = s.creases[np.argsort(-gap)[:6]]
    vs = np.unique(sheet.edges_vertices[worst].ravel())
    vs = vs[~sheet.vertices_is_boundary[vs]]
    names = [f"({i},{j})" for i, j in sheet.vertices_coords[vs].tolist()]
    why = ", ".join(f"{k} ×{v}" for k, v in sorted(s.reasons.items(), key=lambda x: -x[1])[:3])
    blocked = "the design's tree could not leave the design" if B.size == 1 else (
        f"closest approach {math.degrees(dist):.1f}° at creases "
        + ", ".join(sheet.edge_label(e, prefix="") for e in worst[:3])
    )
    err = PlanningError(
        f"sampling fallback (RRT-Connect, {time.perf_counter() - t0:.1f} s, {A.size + B.size} states) found no "
        f"motion: from flat it reached creases up to {math.degrees(reach_a):.1f}°, from the design it moved "
        f"creases up to {math.degrees(dist_b):.1f}°; {blocked}"
        + (f"; blocking vertices {', '.join(names[:8])}" if names else "")
        + (f"; refused steps: {why}" if why else ""),
        design.name or "design",
    )
    err.configuration = np.rad2deg(s.full(A.q[ia]))
    err.blocking_vertices = [tuple(p) for p in sheet.vertices_coords[vs].tolist()]
    raise err
