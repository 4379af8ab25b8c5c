"""User-facing errors of the planner.

Every error a user can cause (a bad file, a crease off the grid, an inconsistent design) is a
:class:`SelffoldError` that carries *where* it happened. The edges of the product (CLI, API) turn
it into one clear line: exit code 2, or an HTTP 4xx with ``{"detail": str(error)}``. Anything else
that escapes is a bug and must stay loud.
"""

from __future__ import annotations


class SelffoldError(ValueError):
    """A problem with the user's input, with a location.

    ``where`` is a short human-readable location: a file name and line, a crease given by its
    lattice endpoints, a vertex ``(i, j)``. ``str(error)`` is the one line shown to the user.
    """

    def __init__(self, message: str, where: str | None = None):
        self.message = message
        self.where = where
        super().__init__(f"{where}: {message}" if where else message)


class DesignError(SelffoldError):
    """A design that is malformed or does not describe a valid folded state."""


class FormatError(SelffoldError):
    """A file that cannot be read (syntax, schema, or geometry that is not a box-pleat grid)."""


class PlanningError(SelffoldError):
    """A planning stage that cannot succeed on this input (e.g. no threading exists)."""
