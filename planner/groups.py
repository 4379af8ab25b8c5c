"""Several designs on one sheet: common scale, angled union, signatures and groups (paper §4).

Designs of different resolutions share the sheet at the least common multiple of their
resolutions (each hinge of an ``n × n`` design becomes ``s`` hinges of the ``s·n × s·n`` sheet,
docs/design.md §1). An *angled edge* is a pair (hinge, actuator angle); the *angled union* holds every
angled edge some phase of some design commands. Its *signature* is the sorted list of (design,
phase) pairs that command it; angled edges with equal signatures are always switched together, so
wiring each distinct signature as one electrical *group* gives every phase as a union of groups,
and Theorem 1 of the paper shows no wiring does with fewer. A hinge needs an *edge actuator* when
any phase moves it; it is *bidirectional* when it is folded valley somewhere and mountain
somewhere else (such an actuator must drive both ways).

Indices in results are 0-based: ``signature`` entries ``(d, p)`` are design ``d`` of the plan,
phase ``p`` of that design (``PhasePlan.phases[p]``); group ``id`` s are 1-based as in the
paper's figures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .design import ACTUATOR_ANGLES
from .discrete import PhasePlan
from .errors import DesignError
from .sheet import Sheet, sheet_for

#: Actuator angles as small codes: angled edge id = edge * 5 + code.
ANGLE_CODES = {a: k for k, a in enumerate(ACTUATOR_ANGLES)}
CODE_ANGLES = np.array(ACTUATOR_ANGLES)


def angle_codes(angles: np.ndarray) -> np.ndarray:
    """Code of each actuator angle (phases only command 0, ±90°, ±180°)."""
    a = np.asarray(angles, dtype=float)
    code = np.rint(a / 90.0).astype(np.int64) + 2
    if a.size and (np.any(code < 0) or np.any(code > 4) or np.any(CODE_ANGLES[np.clip(code, 0, 4)] != a)):
        bad = a[(code < 0) | (code > 4) | (CODE_ANGLES[np.clip(code, 0, 4)] != a)][0]
        raise ValueError(f"{bad:g}° is not an actuator angle (0, ±90, ±180)")
    return code


# ------------------------------------------------------------------------------- scale
def common_scale(sheets: Sequence[Sheet], names: Sequence[str] | None = None) -> tuple[Sheet, tuple[int, ...]]:
    """The shared sheet at the least common multiple resolution and each design's scale (§4).

    All sheets must have the same aspect ratio (``nx : ny``); a 4 × 4 and an 8 × 8 design share
    an 8 × 8 sheet with scales (2, 1). Raises :class:`DesignError` naming the two designs whose
    shapes differ, or when the common sheet would exceed the largest supported side.
    """
    if not sheets:
        raise DesignError("no designs given")
    names = list(names) if names is not None else [f"design {k}" for k in range(len(sheets))]
    g0 = math.gcd(sheets[0].nx, sheets[0].ny)
    p, q = sheets[0].nx // g0, sheets[0].ny // g0  # reduced aspect ratio
    units = []
    for s, name in zip(sheets, names):
        g = math.gcd(s.nx, s.ny)
        if (s.nx // g, s.ny // g) != (p, q):
            raise DesignError(
                f"sheet {s.nx}×{s.ny} has aspect ratio {s.nx // g}:{s.ny // g} but "
                f"{names[0]!r} is {sheets[0].nx}×{sheets[0].ny} ({p}:{q}); designs of different "
                "shapes cannot share one sheet",
                name,
            )
        units.append(s.nx // p)
    m = math.lcm(*units)
    scales = tuple(m // u for u in units)
    return sheet_for(p * m, q * m), scales


# ---------------------------------------------------------------------- angled union
def angled_union(phase_plans: Sequence[PhasePlan]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every commanded fold as rows ``(edge, angle code, design, phase)``, as four arrays."""
    phases = [(d, p, ph) for d, pp in enumerate(phase_plans) for p, ph in enumerate(pp.phases)]
    if not phases:
        z = np.zeros(0, dtype=np.int64)
        return z, z, z, z
    sizes = np.array([len(ph) for _, _, ph in phases])
    edge = np.concatenate([ph.edges for _, _, ph in phases]).astype(np.int64)
    code = angle_codes(np.concatenate([ph.angles for _, _, ph in phases]))
    design = np.repeat(np.array([d for d, _, _ in phases], dtype=np.int64), sizes)
    phase = np.repeat(np.array([p for _, p, _ in phases], dtype=np.int64), sizes)
    return edge, code, design, phase


def _check_same_sheet(phase_plans: Sequence[PhasePlan]) -> Sheet:
    sheets = {pp.design.sheet for pp in phase_plans}
    if len(sheets) > 1:
        raise ValueError(f"phase plans are on different sheets {sorted(map(repr, sheets))}; scale them first")
    return next(iter(sheets))


@dataclass(frozen=True)
class Group:
    """One electrical group: the angled edges switched together, and when (paper §4).

    ``folds`` are ``(edge, angle)`` pairs sorted by edge; ``signature`` the sorted (design, phase)
    pairs that activate it.
    """

    id: int
    folds: tuple[tuple[int, float], ...]
    signature: tuple[tuple[int, int], ...]


def signatures(phase_plans: Sequence[PhasePlan]) -> dict[tuple[int, float], tuple[tuple[int, int], ...]]:
    """Signature of every angled edge: the sorted (design, phase) pairs that command it (§4)."""
    return _signatures(angled_union(phase_plans))


def _signatures(union) -> dict[tuple[int, float], tuple[tuple[int, int], ...]]:
    edge, code, design, phase = union
    out: dict[tuple[int, float], list] = {}
    if not len(edge):
        return {}
    # One row per distinct (angled edge, design, phase), sorted: each angled edge's pairs are a
    # contiguous, sorted run.
    key = np.unique(((edge * 5 + code) * (design.max() + 1) + design) * (phase.max() + 1) + phase)
    dp, ae = key % ((design.max() + 1) * (phase.max() + 1)), key // ((design.max() + 1) * (phase.max() + 1))
    d_of, p_of = dp // (phase.max() + 1), dp % (phase.max() + 1)
    head = np.flatnonzero(np.r_[True, ae[1:] != ae[:-1]])
    pairs = list(zip(d_of.tolist(), p_of.tolist()))
    bounds = np.r_[head, len(ae)].tolist()
    angles = CODE_ANGLES[ae[head] % 5].tolist()
    for k, (e, a) in enumerate(zip((ae[head] // 5).tolist(), angles)):
        out[(e, a)] = tuple(pairs[bounds[k] : bounds[k + 1]])
    return out


def groups(phase_plans: Sequence[PhasePlan]) -> tuple[Group, ...]:
    """The minimum set of groups: one per distinct signature (paper §4, Theorem 1).

    Every phase of every design is the union of the groups whose signature contains it; two
    groups can never be merged, since some phase contains one and not the other (their signatures
    differ). Groups are ordered by signature (the groups of design 0's first phase first).
    O(N log N) for N commanded folds.
    """
    if phase_plans:
        _check_same_sheet(phase_plans)
    return _groups(_signatures(angled_union(phase_plans)))


def _groups(sigs) -> tuple[Group, ...]:
    by_sig: dict[tuple, list] = {}
    for ae, sig in sigs.items():  # angled edges in sorted order, so each group's folds are sorted
        by_sig.setdefault(sig, []).append(ae)
    return tuple(Group(k + 1, tuple(by_sig[sig]), sig) for k, sig in enumerate(sorted(by_sig)))


def edge_actuators(phase_plans: Sequence[PhasePlan]) -> np.ndarray:
    """Hinges that need an edge actuator: those some phase moves (sorted edge indices, §3.5).

    When the motions move only the designs' creases (the continuous planner freezes every other
    hinge) these are exactly the hinges that are a crease in at least one design.
    """
    return _edge_actuators(angled_union(phase_plans))


def _edge_actuators(union) -> np.ndarray:
    return np.unique(union[0])


def bidirectional_edges(phase_plans: Sequence[PhasePlan]) -> np.ndarray:
    """Hinges commanded to a valley angle somewhere and a mountain angle somewhere (§3.5)."""
    return _bidirectional_edges(angled_union(phase_plans))


def _bidirectional_edges(union) -> np.ndarray:
    edge, code, _, _ = union
    valley = np.unique(edge[code > 2])
    mountain = np.unique(edge[code < 2])
    return np.intersect1d(valley, mountain, assume_unique=True)


@dataclass(frozen=True, eq=False)
class GroupPlan:
    """The multi-design plan on one sheet (paper §4, Fig. 12).

    ``phase_plans`` are the (scaled, oriented) designs' phases; ``groups`` the minimum groups;
    ``phase_groups[d][p]`` the ids of the groups that fire in phase p of design d (their union is
    that phase); ``edge_actuators`` and ``bidirectional_edges`` hinge indices.
    """

    sheet: Sheet
    phase_plans: tuple[PhasePlan, ...]
    groups: tuple[Group, ...]
    phase_groups: tuple[tuple[tuple[int, ...], ...], ...]
    edge_actuators: np.ndarray
    bidirectional_edges: np.ndarray

    @property
    def metrics(self) -> dict:
        return {
            "actuators": int(len(self.edge_actuators)),
            "groups": len(self.groups),
            "bidirectional_edges": int(len(self.bidirectional_edges)),
            "phases": int(sum(pp.num_phases for pp in self.phase_plans)),
        }


def group_plan(phase_plans: Sequence[PhasePlan]) -> GroupPlan:
    """Angled union, groups, edge actuators and bidirectional hinges of designs on one sheet."""
    phase_plans = tuple(phase_plans)
    sheet = _check_same_sheet(phase_plans)
    union = angled_union(phase_plans)  # built once for all four results
    gs = _groups(_signatures(union))
    fired = [[[] for _ in pp.phases] for pp in phase_plans]
    for g in gs:
        for d, p in g.signature:
            fired[d][p].append(g.id)
    return GroupPlan(
        sheet,
        phase_plans,
        gs,
        tuple(tuple(tuple(f) for f in per) for per in fired),
        _edge_actuators(union),
        _bidirectional_edges(union),
    )


def scaled_phase_plans(phase_plans: Sequence[PhasePlan]) -> tuple[Sheet, tuple[int, ...], tuple[PhasePlan, ...]]:
    """Each design's phases refined onto the common sheet (LCM scale, paper §4)."""
    sheet, scales = common_scale([pp.design.sheet for pp in phase_plans], [pp.design.name for pp in phase_plans])
    return sheet, scales, tuple(pp.refined(s) for pp, s in zip(phase_plans, scales))
