"""Discrete planner: step functions and phases from a folding motion (paper §3.3, Fig. 8).

The continuous plan gives every crease's fold angle at T sample times. The sheet's actuators do
not follow curves: each is either idle or driving its hinge to an actuator angle (0, ±90°, ±180°).
The discrete planner therefore

1. approximates each crease's samples by the step function with the fewest steps that stays
   within ±ε of every sample (Díaz-Báñez & Mesa, "Fitting rectilinear polygonal curves to a set
   of points in the plane", 2001 — the greedy sweep below is optimal);
2. calls a crease *stationary* where its step value is 0 or its global minimum or maximum, a
   *pause* a time where every crease is stationary, and a *phase* the motion between two
   consecutive pauses (docs/design.md §3.3);
3. records for each phase the creases whose step value changes in it, each with the angle it rests
   at during the phase's closing pause (median of its samples there) rounded to an actuator angle.

Ties (a crease paused at exactly 45° or 135°) round away from zero, as
:func:`planner.design.snap_to_actuator_angle` does: a stationary crease that is not at 0 sits at
its global extreme, i.e. it has folded as far as this motion takes it, so the farther actuator
angle is the one the motion was heading for (135° → 180°, −45° → −90°).

The start of the motion (flat) and its end (the design) are pauses by definition, and the last
phase records the design's own angles (rounded), so the phases applied in order end exactly at
the design (:meth:`PhasePlan.fold_angles_after`).

The greedy sweep is done once per distinct trajectory. Small inputs are swept sample by sample;
larger ones on the monotone pieces of each trajectory, all creases at once: inside a monotone
piece a step ends at the first sample beyond a threshold, a binary search, so the sweep costs
O(C·T) vectorised set-up plus (steps + pieces of the worst crease) vectorised binary searches,
and its cuts are checked exactly against the scalar sweep's definition. The pauses and phases
are vectorised over creases and samples.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from .design import Design, snap_to_actuator_angle
from .motion import Motion
from .sheet import orient_angles

#: Default tolerance ε in degrees. The continuous planner caps each crease's change per sample at
#: about 1° and closes to ~1e-8, so 5° absorbs its numerical wobble and keeps the step count at
#: ~18 per 180° crease, while staying far below the 45° margin of actuator-angle rounding (a step
#: value within 5° of a pause angle always rounds to the right actuator angle).
DEFAULT_EPSILON = 5.0

#: Slack on the ±ε test, so samples exactly 2ε apart (e.g. 0° and 10° at ε = 5°) share a step.
_SLACK = 1e-9


def _sweep_rows(x: np.ndarray, width: float) -> np.ndarray:
    """The greedy sweep, one scalar pass per row: O(C·T)."""
    C, T = x.shape
    starts = np.zeros((C, T), dtype=bool)
    for r, row in enumerate(x.tolist()):
        hi = lo = row[0]
        cut = [0]
        for t in range(1, T):
            v = row[t]
            if v > hi:
                if v - lo > width:
                    cut.append(t)
                    hi = lo = v
                else:
                    hi = v
            elif v < lo:
                if hi - v > width:
                    cut.append(t)
                    hi = lo = v
                else:
                    lo = v
        starts[r, cut] = True
    return starts


def _sweep_blocks(x: np.ndarray, width: float, block: int = 32) -> np.ndarray:
    """The same sweep for all rows at once, ``block`` samples per row per vectorised step.

    Each step gathers the next ``block`` samples of every unfinished row, takes running extrema
    from its current step's range, and moves the row to its first violation (a new step starts
    there) or past the block. O(C·T) work in O(max steps + T / block) numpy steps.
    """
    C, T = x.shape
    starts = np.zeros((C, T), dtype=bool)
    starts[:, 0] = True
    # Pad with each row's last sample: it lies within the range once processed, so the padding
    # never starts a step.
    xp = np.concatenate([x, np.repeat(x[:, -1:], block, axis=1)], axis=1)
    ar = np.arange(block)
    hi, lo = x[:, 0].copy(), x[:, 0].copy()
    cur = np.ones(C, dtype=np.int64)
    rows = np.flatnonzero(cur < T)
    while len(rows):
        blk = xp[rows[:, None], cur[rows, None] + ar]
        rh = np.maximum(np.maximum.accumulate(blk, axis=1), hi[rows, None])
        rl = np.minimum(np.minimum.accumulate(blk, axis=1), lo[rows, None])
        bad = (rh - rl) > width
        cut = bad.any(axis=1)
        first = bad.argmax(axis=1)
        at = cur[rows] + first
        c_rows, c_at = rows[cut], at[cut]
        starts[c_rows, c_at] = True
        hi[c_rows] = lo[c_rows] = x[c_rows, c_at]
        cur[c_rows] = c_at + 1
        n_rows = rows[~cut]
        hi[n_rows], lo[n_rows] = rh[~cut, -1], rl[~cut, -1]
        cur[n_rows] += block
        rows = rows[cur[rows] < T]
    return starts


def _monotone_pieces(x: np.ndarray):
    """Monotone runs of every row of ``x`` (C, T), numbered over the flattened array.

    Returns ``piece_of`` (C·T,) the piece of each sample, ``piece_end`` (P,) the flat index one
    past each piece's last sample, ``rising`` (P,) True for a non-decreasing piece (else
    decreasing) and ``count`` (C,) the pieces per row. Diff ``t`` (sample t → t + 1) is rising
    when ``x[t + 1] ≥ x[t]``; a new piece starts at sample ``t + 1`` where the direction of diff
    t differs from that of diff t − 1 (sample t is the extreme closing the previous piece), so
    every sample of a piece, including its first, continues the piece's direction from the
    sample before it.
    """
    C, T = x.shape
    up = x[:, 1:] >= x[:, :-1]  # (C, T-1)
    new = np.zeros((C, T), dtype=bool)
    new[:, 0] = True
    np.not_equal(up[:, 1:], up[:, :-1], out=new[:, 2:])
    heads = np.flatnonzero(new.ravel())
    piece_end = np.append(heads[1:], C * T)
    piece_of = np.repeat(np.arange(len(heads)), piece_end - heads)
    # A piece's direction: that of the diff entering its first sample (the first piece of a
    # row: that of the row's first diff).
    col = heads % T
    rising = up.ravel()[(heads // T) * (T - 1) + np.maximum(col - 1, 0)]
    return piece_of, piece_end, rising, np.bincount(heads // T, minlength=C)


def _sweep_pieces(x: np.ndarray, width: float, pieces=None) -> np.ndarray:
    """The greedy sweep, vectorised over rows, one monotone piece or one step per numpy step.

    Inside a non-decreasing piece the current step's minimum ``lo`` stays put (the piece starts
    at or above the trough that ended the previous one), so the step ends at the first sample
    above ``lo + width``: a binary search. Non-increasing pieces mirror this with ``hi − width``.
    All rows advance together with one ``searchsorted`` on a key sorted over the whole array
    (each piece's directed values, offset by its number), so the cost is O(C·T) to set up plus
    (steps + pieces of the worst row) vectorised steps. The offsets round the values by about
    one unit in the last place of the key, so the caller checks the cuts exactly
    (:func:`_same_sweep`) and re-sweeps any row where rounding decided a tie.
    """
    C, T = x.shape
    piece_of, piece_end, rising, _ = _monotone_pieces(x) if pieces is None else pieces
    flat = x.ravel()
    # Wider than any piece's directed values (±x) and thresholds, so pieces never interleave.
    span = 2.0 * float(np.abs(flat).max()) + 2.0 * width + 1.0
    offset = np.arange(len(piece_end)) * span
    directed = np.where(rising[piece_of], flat, -flat)  # every piece non-decreasing
    key = offset[piece_of] + directed
    # Per sample: its piece's offset plus the width, and the end of its piece.
    off_w, end_of = offset[piece_of] + width, piece_end[piece_of]
    starts = np.zeros(C * T, dtype=bool)
    starts[::T] = True
    pos = np.arange(C) * T  # next flat sample to process, per unfinished row
    row_end = pos + T
    # The current step's range in the directed values of pos's piece: [dlo, dhi].
    dlo, dhi = directed[pos], directed[pos]
    cut_at = []  # per vectorised step: where rows cut (marked at the end, in one go)
    while True:
        at = key.searchsorted(off_w[pos] + dlo, side="right")
        np.maximum(at, pos, out=at)
        end = end_of[pos]
        cut = at < end
        cut_at.append(at[cut])
        # Cut: a new step starts at ``at`` with that sample's value; no cut: the step takes in
        # the rest of the piece, whose last sample is its directed maximum. Consecutive pieces
        # of a row alternate direction, so entering the next one negates the directed range.
        j = np.where(cut, at, end - 1)
        v = directed[j]
        pos = j + 1
        sv = np.where(pos == end, -v, v)  # a cut at a piece's last sample enters the next one
        dlo, dhi = np.where(cut, sv, -np.maximum(dhi, v)), np.where(cut, sv, -dlo)
        going = pos < row_end
        if not going.all():
            if not going.any():
                break
            pos, row_end, dlo, dhi = pos[going], row_end[going], dlo[going], dhi[going]
    starts[np.concatenate(cut_at)] = True
    return starts.reshape(C, T)


def greedy_segments(samples: np.ndarray, epsilon: float, method: str = "auto") -> np.ndarray:
    """Fewest-steps segmentation of each row of ``samples`` (C, T) within ±``epsilon``.

    A run of samples fits one step iff its range ``max − min ≤ 2ε`` (the step value is then any
    point of ``[max − ε, min + ε]``). The greedy sweep — extend the current step while the run
    still fits, else start a new one — gives the fewest steps (Díaz-Báñez & Mesa 2001: any
    solution's k-th step ends no later than the greedy's k-th step, by induction).

    Returns ``starts`` (C, T) bool: True where a new step begins (always at sample 0).
    O(C·T): rows that repeat (a long crease split into hinges, symmetric creases) are swept once;
    rows equal up to round-off share a sweep where that is provably exact; small inputs are swept
    row by row (``method="rows"``), large ones all rows at once, one binary search per monotone
    piece or step (``method="pieces"``, :func:`_sweep_pieces`, checked exactly), or a block of
    samples at a time (``method="blocks"``). Every method gives the same result.
    """
    x = np.atleast_2d(np.asarray(samples, dtype=float))
    C, T = x.shape
    if T == 0 or C == 0:
        return np.zeros((C, T), dtype=bool)
    # Creases often share a trajectory (a long crease split into hinges, symmetric creases):
    # segment each distinct row once.
    width = 2.0 * float(epsilon) + _SLACK
    if C == 1:
        return _sweep(x, width, method)
    weights = _weights(T)
    _, first, inverse = np.unique(x @ weights, return_index=True, return_inverse=True)
    dup = np.flatnonzero(first[inverse] != np.arange(C))  # rows that repeat an earlier one
    if len(dup) and np.array_equal(x[dup], x[first[inverse[dup]]]):
        return _greedy_distinct(x[first], width, method, weights)[inverse]
    return _greedy_distinct(x, width, method, weights)


@lru_cache(maxsize=16)
def _weights(T: int) -> np.ndarray:
    """Generic weights whose dot product tells rows apart (equalities found are verified)."""
    w = np.cos(np.arange(T) * 0.7548776662466927 + 0.5)
    w.flags.writeable = False
    return w


def _greedy_distinct(x: np.ndarray, width: float, method: str, weights: np.ndarray) -> np.ndarray:
    """:func:`greedy_segments` of rows that are pairwise distinct."""
    C = len(x)
    if C > 1:
        # Planned motions give the hinges of one crease line trajectories equal up to round-off:
        # sweep one row per near-equal class and keep its cuts for every member whose own sweep
        # provably makes the same cuts (checked exactly below); sweep the others themselves.
        _, first, inverse = np.unique(np.round(x, 3) @ weights, return_index=True, return_inverse=True)
        if len(first) <= 0.8 * C:
            # (the check below covers the swept rows too, so the sweep need not check itself)
            starts = _sweep(x[first], width, method, checked=False)[inverse]
            bad = ~_same_sweep(x, starts, width)
            if bad.any():
                starts[bad] = _sweep(x[bad], width, method)
            return starts
    return _sweep(x, width, method)


def _sweep(x: np.ndarray, width: float, method: str, checked: bool = True) -> np.ndarray:
    C, T = x.shape
    if method == "auto":
        # Measured costs: ~50 ns per sample scalar; ~15 µs per vectorised piece step, of which
        # there are (steps + monotone pieces of the worst row), about 20 + pieces.
        method = "rows" if 50e-9 * C * T <= 15e-6 * 30 + 2e-9 * C * T else "pieces"
    if method == "rows":
        return _sweep_rows(x, width)
    if method == "blocks":
        return _sweep_blocks(x, width)
    if T < 2:
        return _sweep_rows(x, width)
    return _sweep_checked(x, width, checked)


#: Rows with more monotone pieces than this (noisy plateaus) are swept a block at a time.
_MAX_PIECES = 48


def _sweep_checked(x: np.ndarray, width: float, checked: bool = True) -> np.ndarray:
    """:func:`_sweep_pieces` on the samples rounded to 1e-6°, then checked exactly.

    Rounding removes the planner's round-off wobble (~1e-9°) on plateaus, which would otherwise
    split a plateau into many tiny monotone pieces; it can only change a cut where a sample lies
    within 1e-6° of a threshold. So the cuts are checked on the exact samples
    (:func:`_same_sweep`) and any row the check rejects is re-swept row by row: the result is
    always the greedy sweep's. Rows with many pieces even so (noisy data) go to
    :func:`_sweep_blocks`. ``checked=False`` returns the unchecked cuts, for a caller that checks
    every row anyway.
    """
    xr = np.round(x, 6)
    pieces = _monotone_pieces(xr)
    few = pieces[3] <= _MAX_PIECES
    if few.all():
        starts = _sweep_pieces(xr, width, pieces)
    else:
        starts = np.zeros(x.shape, dtype=bool)
        if few.any():
            starts[few] = _sweep_pieces(xr[few], width)
        starts[~few] = _sweep_blocks(x[~few], width)
    if not checked:
        return starts
    bad = ~_same_sweep(x, starts, width)
    if bad.any():
        starts[bad] = _sweep_rows(x[bad], width)
    return starts


def _same_sweep(x: np.ndarray, starts: np.ndarray, width: float) -> np.ndarray:
    """(C,) True where the greedy sweep of row ``x[c]`` cuts exactly at ``starts[c]``.

    The sweep cuts at t iff the run since the last cut still fits before t and no longer fits
    with t: so every step must fit, and every step extended by the next step's first sample
    must not.
    """
    C, T = x.shape
    flat = x.ravel()
    seg = np.flatnonzero(starts.ravel())
    hi = np.maximum.reduceat(flat, seg)
    lo = np.minimum.reduceat(flat, seg)
    fits = hi - lo <= width
    row = seg // T
    nxt = seg[1:]
    inner = row[1:] == row[:-1]  # the next step is on the same row
    ext_hi = np.maximum(hi[:-1], flat[nxt])
    ext_lo = np.minimum(lo[:-1], flat[nxt])
    overflows = np.ones(len(seg), dtype=bool)
    overflows[:-1] = ~inner | (ext_hi - ext_lo > width)
    ok = fits & overflows
    return np.bincount(row, weights=~ok, minlength=C) == 0


def fewest_steps(samples, epsilon: float) -> np.ndarray:
    """Number of steps of the optimal step function of each row of ``samples`` (C,) ."""
    return greedy_segments(samples, epsilon).sum(axis=1)


@dataclass(frozen=True, eq=False)
class StepFunctions:
    """Optimal step functions of a motion's creases (paper §3.3).

    ``edges`` (C,) the creases; ``starts`` (C, T) True where a step begins; ``step_values`` (S,)
    the value of every step, row by row; ``steps`` (C,) the number of steps per crease;
    ``values`` (C, T) the step value at each sample time (every one within ε of its sample).
    """

    edges: np.ndarray
    times: np.ndarray
    starts: np.ndarray
    step_values: np.ndarray
    steps: np.ndarray
    epsilon: float

    @cached_property
    def step_index(self) -> np.ndarray:
        """(C, T) index into ``step_values`` of the step each sample lies in."""
        return (np.cumsum(self.starts.ravel()) - 1).reshape(self.starts.shape)

    @cached_property
    def values(self) -> np.ndarray:
        return self.step_values[self.step_index] if self.starts.size else np.zeros(self.starts.shape)


def step_functions(motion: Motion, epsilon: float = DEFAULT_EPSILON) -> StepFunctions:
    """Fewest-steps step function within ±ε for every crease of ``motion`` (paper §3.3).

    Each step's value is chosen in its feasible interval ``[max − ε, min + ε]`` preferring, in
    order, 0, the crease's final angle, its sample maximum, its sample minimum, else the middle.
    Preferring these exact values makes flat and fully folded stretches exactly stationary
    (docs/design.md §3.3), so pauses do not depend on floating-point luck.
    """
    return _step_functions(motion, epsilon)[0]


def _step_functions(motion: Motion, epsilon: float) -> tuple[StepFunctions, np.ndarray]:
    """:func:`step_functions` and the creases' samples ``x`` (C, T), C-contiguous."""
    if not epsilon > 0:
        raise ValueError(f"epsilon must be positive, got {epsilon!r}")
    angles = motion.fold_angles
    edges = np.flatnonzero((angles != 0).any(axis=0) | (motion.design.fold_angles != 0))
    x = angles.T[edges]  # (C, T), one gather into rows
    C, T = x.shape
    starts = greedy_segments(x, epsilon)
    value = np.zeros(0)
    if C and T:
        flat = x.ravel()
        seg_start = np.flatnonzero(starts.ravel())
        seg_hi = np.maximum.reduceat(flat, seg_start)
        seg_lo = np.minimum.reduceat(flat, seg_start)
        lo, hi = seg_hi - epsilon, seg_lo + epsilon
        row = seg_start // T
        value = 0.5 * (lo + hi)
        # Later assignments win, so apply the preferences from least to most preferred.
        for pref in (x.min(axis=1)[row], x.max(axis=1)[row], x[:, -1][row], np.zeros_like(lo)):
            fits = (lo - _SLACK <= pref) & (pref <= hi + _SLACK)
            value = np.where(fits, pref, value)
    return StepFunctions(edges, motion.times, starts, value, starts.sum(axis=1), float(epsilon)), x


@dataclass(frozen=True, eq=False)
class Phase:
    """One phase: the creases that move, each with its target actuator angle (degrees)."""

    edges: np.ndarray  # (n,) sorted edge indices
    angles: np.ndarray  # (n,) actuator angles
    start: float  # time the phase starts (end of the pause before it)
    end: float  # time the phase ends (start of the pause after it)

    def __len__(self) -> int:
        return len(self.edges)


@dataclass(frozen=True, eq=False)
class PhasePlan:
    """The phases of one design (paper §3.3): applied in order from flat they fold the design.

    ``design`` is the design on the sheet the phases refer to (after any scaling/orientation);
    ``steps`` the step functions they came from (in the motion's original frame; None once the
    plan has been transformed).
    """

    design: Design
    phases: tuple[Phase, ...]
    epsilon: float
    steps: StepFunctions | None = None

    @property
    def num_phases(self) -> int:
        return len(self.phases)

    @property
    def pause_times(self) -> tuple[float, ...]:
        """Times at which the pauses between consecutive phases begin (for plots and viewers)."""
        return tuple(ph.end for ph in self.phases[:-1])

    def fold_angles_after(self, k: int | None = None) -> np.ndarray:
        """(E,) fold angles after applying the first ``k`` phases (all if None) from flat."""
        a = np.zeros(self.design.sheet.num_edges)
        for ph in self.phases[: len(self.phases) if k is None else k]:
            a[ph.edges] = ph.angles
        return a

    def _mapped(self, design: Design, edge_map) -> "PhasePlan":
        phases = []
        for ph in self.phases:
            e, a = edge_map(ph.edges, ph.angles)
            order = np.argsort(e, kind="stable")
            phases.append(Phase(e[order], a[order], ph.start, ph.end))
        return PhasePlan(design, tuple(phases), self.epsilon, None)

    def oriented(self, orientation: str) -> "PhasePlan":
        """The same plan on the sheet turned by a D4 element: a permutation of hinges (paper §6)."""
        if orientation == "id":
            return self
        d = self.design
        o = d.sheet.orientation(orientation)  # computed once per sheet and element
        a, root = orient_angles(d.sheet, orientation, d.fold_angles, d.root)
        design = Design(d.name, d.sheet, a, d.description, root)
        return self._mapped(design, lambda e, ang: (o.edges[e], ang))

    def refined(self, s: int) -> "PhasePlan":
        """The same plan on the s-times finer sheet: each hinge's fold goes to its s sub-hinges."""
        if s == 1:
            return self
        fine = self.design.sheet.refinement_edges(s)
        return self._mapped(self.design.refined(s), lambda e, a: (fine[e].ravel(), np.repeat(a, s)))


def phase_plan(motion: Motion, epsilon: float = DEFAULT_EPSILON) -> PhasePlan:
    """Phases of a motion (paper §3.3): step functions, stationary creases, pauses, phases.

    Elementary intervals are the maximal runs of samples where no step value changes. A crease
    is stationary on one if its value there is 0, or its step function's global min or max; an
    interval is a pause if every crease is stationary on it; the first (flat) and last (design)
    intervals are pauses by definition. Phase i runs from pause i to pause i + 1 and lists the
    creases whose value changes in between, with the median of their samples during pause i + 1
    rounded to an actuator angle (in the phase where a crease moves for the last time, the
    design's own angle, rounded). Ties round away from zero. O(C·T) for C creases, T samples.
    """
    steps, x = _step_functions(motion, epsilon)
    times = motion.times
    C, T = steps.starts.shape
    if C == 0 or T < 2:
        return PhasePlan(motion.design, (), float(epsilon), steps)
    # A crease's value changes exactly where one of its steps begins.
    changes = steps.starts[:, 1:]  # (C, T-1): a step begins at sample t + 1
    boundary = changes.any(axis=0)
    first_sample = np.concatenate([[0], np.flatnonzero(boundary) + 1])  # of each interval
    sv = steps.step_values
    Q = len(first_sample)
    row_first = np.concatenate([[0], np.cumsum(steps.steps)[:-1]])
    row = np.repeat(np.arange(C), steps.steps)  # of each step
    vmin = np.minimum.reduceat(sv, row_first)[row]
    vmax = np.maximum.reduceat(sv, row_first)[row]
    moving = (sv != 0) & (np.abs(sv - vmin) > _SLACK) & (np.abs(sv - vmax) > _SLACK)
    # An interval is a pause iff no moving (non-stationary) step covers it: count the moving
    # steps over each interval with a difference array on the intervals each step spans.
    interval_of = np.concatenate([[0], np.cumsum(boundary)])  # (T,) interval of each sample
    step_col = np.flatnonzero(steps.starts.ravel()) % T
    q_start = interval_of[step_col]
    q_end = np.append(q_start[1:], Q)
    q_end[row_first[1:] - 1] = Q  # a row's last step runs to the end
    cover = np.cumsum(
        np.bincount(q_start[moving], minlength=Q + 1) - np.bincount(q_end[moving], minlength=Q + 1)
    )[:Q]
    pause = cover == 0
    pause[0] = pause[-1] = True
    pauses = np.flatnonzero(pause)
    nph = len(pauses) - 1
    if nph == 0:
        return PhasePlan(motion.design, (), float(epsilon), steps)
    # Phase i holds the change columns of intervals P_i + 1 … P_{i+1}: a contiguous block.
    col_start = first_sample[pauses[:-1] + 1] - 1
    moved = np.logical_or.reduceat(changes, col_start, axis=1)  # (C, nph)
    # Where each crease rests during a phase's closing pause: the median of its samples there
    # (the step value may sit up to ε off a plateau, which would bias rounding at ties) —
    # except where a crease moves for the last time: it ends at the design's angle (within ε),
    # so use that. Only the creases that move in a phase need a target there, so medians are
    # taken only for moves that are not a crease's last (none in the final phase).
    last_of = np.concatenate([first_sample[1:] - 1, [T - 1]])
    last = nph - 1 - np.argmax(moved[:, ::-1], axis=1)
    has = moved.any(axis=1)
    target = np.zeros((C, nph))
    for i, q in enumerate(pauses[1:]):
        rows = np.flatnonzero(moved[:, i] & (last != i))
        if len(rows):
            target[rows, i] = np.median(x[rows, first_sample[q] : last_of[q] + 1], axis=1)
    target[np.flatnonzero(has), last[has]] = motion.fold_angles[-1, steps.edges[has]]
    target = snap_to_actuator_angle(target)
    phases = []
    for i in range(nph):
        rows = np.flatnonzero(moved[:, i])
        phases.append(
            Phase(
                steps.edges[rows],
                target[rows, i],
                float(times[last_of[pauses[i]]]),
                float(times[first_sample[pauses[i + 1]]]),
            )
        )
    return PhasePlan(motion.design, tuple(phases), float(epsilon), steps)
