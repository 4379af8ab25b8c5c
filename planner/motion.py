"""A folding motion: fold angles of every edge sampled over time, from flat to a design.

The continuous planner (paper §3.2) produces one; a user may supply one (FOLD ``file_frames`` or
CSV); the discrete planner (§3.3) consumes one. Angles are stored per *edge* of the sheet (not per
crease), so applying a D4 orientation is a column permutation and nothing else.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .design import Design
from .sheet import orient_angles


@dataclass(frozen=True, eq=False)
class Motion:
    """``fold_angles[k]`` (degrees, one per edge) at ``times[k]``; ``times`` rise from 0 to 1.

    The first sample is flat and the last equals ``design.fold_angles``. ``closure[k]`` is the
    largest vertex closure residual of sample k. ``info`` holds planner statistics (steps, wall
    time, strategy) for reports and benchmarks.
    """

    design: Design
    times: np.ndarray  # (T,)
    fold_angles: np.ndarray  # (T, E) degrees
    closure: np.ndarray  # (T,)
    info: dict = field(default_factory=dict)

    def __post_init__(self):
        for name in ("times", "fold_angles", "closure"):
            a = np.array(getattr(self, name), dtype=float)
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        E = self.design.sheet.num_edges
        T = len(self.times)
        if self.fold_angles.shape != (T, E) or self.closure.shape != (T,):
            raise ValueError(f"motion arrays disagree: times {T}, angles {self.fold_angles.shape}, closure {self.closure.shape}")

    @property
    def num_samples(self) -> int:
        return len(self.times)

    @property
    def creases(self) -> np.ndarray:
        """Edges that move at some time."""
        return np.flatnonzero(np.abs(self.fold_angles).max(axis=0) > 0)

    def oriented(self, orientation: str) -> "Motion":
        """The same motion on the sheet turned by a D4 element (a permutation of edges)."""
        a, _ = orient_angles(self.design.sheet, orientation, self.fold_angles)
        return Motion(self.design.oriented(orientation), self.times, a, self.closure, dict(self.info))

    @property
    def method(self) -> str:
        """Which method produced the motion: ``"user"`` (supplied, then validated like any motion
        file), ``"unfolding"`` or ``"sampling"`` (the continuous planner's two methods,
        docs/design.md §3.2), ``"unknown"`` for a motion built by other code."""
        if self.info.get("user_motion"):
            return "user"
        return str(self.info.get("method", "unknown"))

    def refined(self, s: int) -> "Motion":
        """The same motion on the s-times finer grid."""
        if s == 1:
            return self
        fine = self.design.refined(s)
        a = np.zeros((self.num_samples, fine.sheet.num_edges))
        idx = self.design.sheet.refinement_edges(s)  # (E, s)
        a[:, idx] = self.fold_angles[:, :, None]
        return Motion(fine, self.times, a, self.closure, dict(self.info))
