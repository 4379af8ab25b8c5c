"""The thread model: threading planner and thread-actuator placement (paper §5, Theorems 2–4;
docs/design.md §3.6–3.7).

* :mod:`~planner.threads.formula` — the 2-SAT clauses over ``x(u, v, i)`` (docs/design.md §3.6);
* :mod:`~planner.threads.extraction` — :func:`threading_plan`: solve, read the threads off the
  model, one thread actuator per thread (docs/design.md §3.7);
* :mod:`~planner.threads.explanation` — why no threading exists (:class:`NoThreadingError`);
* :mod:`~planner.threads.validate` — an independent check from the definitions.

The drawing of a threading is :func:`planner.drawings.threads_svg`.
"""

from .explanation import NoThreadingError, ThreadingConflict
from .extraction import Thread, ThreadActuator, Threading, threading_plan
from .formula import ANGLE_TOL, FLAT_FOLD, Fold, ThreadingFormula, threading_formula
from .validate import validate_threading

__all__ = [
    "ANGLE_TOL",
    "FLAT_FOLD",
    "Fold",
    "NoThreadingError",
    "Thread",
    "ThreadActuator",
    "Threading",
    "ThreadingConflict",
    "ThreadingFormula",
    "threading_formula",
    "threading_plan",
    "validate_threading",
]
