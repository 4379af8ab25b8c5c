"""Execution margin: how far short the actuators may stop and the plan still folds (docs/design.md §3.9).

Real actuators stop short of their targets. :func:`execution_margin` finds, for a design's phase
commands, the largest δ in [0, ``hi``] (bisection, to ``resolution``) for which the simulated
execution with every actuator stopping δ short (:func:`planner.execution.simulate_execution`
with ``shortfall=δ``) still reaches every phase with no tiles crossing, under each model of the
hinges a phase does not command: ``held`` (fixed) and ``compliant`` (stiff springs at their last
target, which lets a later phase re-seat a fold that stopped short).

The search assumes that a plan that folds with its actuators δ short also folds with them less
short; it returns a δ that was simulated and folds (0 when even the exact plan does not). A run
that fails stops at its first failing phase, so the failing probes are the cheap ones.
"""

from __future__ import annotations

import time
from typing import Sequence

from .design import Design
from .execution import HOLDING, Execution, PhaseCommand, execution_reaches, simulate_execution

#: Upper end of the margin search (degrees).
MARGIN_HI = 3.0
#: Resolution of the bisection (degrees).
MARGIN_RESOLUTION = 0.1


def _folds(ex: Execution) -> bool:
    return ex.reached


def margin_for(
    design: Design,
    commands: Sequence[PhaseCommand],
    holding: str,
    *,
    hi: float = MARGIN_HI,
    resolution: float = MARGIN_RESOLUTION,
    deadline: float | None = None,
    exact: Execution | None = None,
    **simulate_options,
) -> float:
    """The margin under one holding model (degrees; see the module doc).

    ``exact`` is the execution at δ = 0 under that model, when the caller has it. With
    ``deadline`` (a :func:`time.perf_counter` value) the bisection stops early and returns the
    largest δ shown to fold so far.
    """
    if holding not in HOLDING:
        raise ValueError(f"holding must be one of {HOLDING}, got {holding!r}")
    simulate_options.pop("shortfall", None)
    simulate_options.pop("seed", None)

    def folds(delta: float) -> bool:
        return execution_reaches(design, commands, holding=holding, shortfall=delta, **simulate_options)

    if exact is None:
        exact = simulate_execution(design, commands, holding=holding, **simulate_options)
    if not _folds(exact):
        return 0.0
    if folds(hi):
        return float(hi)
    if not folds(resolution):  # no margin: the common case of a plan that needs exact stops
        return 0.0
    lo, up = float(resolution), float(hi)
    while up - lo > resolution:
        if deadline is not None and time.perf_counter() > deadline:
            break
        mid = 0.5 * (lo + up)
        if folds(mid):
            lo = mid
        else:
            up = mid
    return float(lo)


def execution_margin(
    design: Design,
    commands: Sequence[PhaseCommand],
    *,
    holdings: Sequence[str] = HOLDING,
    hi: float = MARGIN_HI,
    resolution: float = MARGIN_RESOLUTION,
    time_limit: float | None = None,
    exact: dict | None = None,
    **simulate_options,
) -> dict[str, float]:
    """``{"held": δ, "compliant": δ}``: the largest actuator shortfall (degrees, in [0, ``hi``],
    to ``resolution``) under which the execution of ``commands`` still reaches ``design`` with no
    crossing, per holding model (docs/design.md §3.9).

    ``exact`` maps a holding model to its execution at δ = 0 when the caller already has it.
    ``time_limit`` (seconds, shared by the models) cuts the bisection short: each model then
    reports the largest δ shown to fold. Cost: about 2 + log₂(hi / resolution) simulations per
    model, fewer when a plan has no margin (failing runs stop at their first failing phase).
    """
    deadline = None if time_limit is None else time.perf_counter() + time_limit
    exact = exact or {}
    return {
        h: margin_for(design, commands, h, hi=hi, resolution=resolution, deadline=deadline, exact=exact.get(h),
                      **simulate_options)
        for h in holdings
    }
