"""How many SDP solves a piece of work made: a counter scoped by a context variable.

Every solve goes through :meth:`~krasovskii._lmi.solve.Solver.solve`, which calls
:func:`record_solve`; a :class:`SolveCounter` entered with ``with count_solves() as c:``
counts the solves made in that context (the enclosing counters too, so nested counts add
up).  The counter lives in a :class:`contextvars.ContextVar`, not in a global: a thread
starts with its own context (Dask's thread workers included), so two threads counting at
the same time get their own counts; work handed to another thread inside
``contextvars.copy_context().run`` is counted by the counter of the copied context (its
increments are locked).
"""

from __future__ import annotations

import contextvars
import threading

__all__ = ["SolveCounter", "count_solves", "record_solve", "current_counter"]

_CURRENT: contextvars.ContextVar = contextvars.ContextVar("krasovskii_solve_counter",
                                                          default=None)


class SolveCounter:
    """The SDP solves made while it is entered (``with count_solves() as c``).

    Attributes
    ----------
    calls : int
        Solves started (every call of the solve front, whatever its outcome).
    solver_time_s : float
        Wall seconds spent in those solves (the solver and the float64 re-check).
    """

    def __init__(self):
        self.calls = 0
        self.solver_time_s = 0.0
        self._lock = threading.Lock()
        self._parent = None
        self._token = None

    def _add(self, seconds: float) -> None:
        c = self
        while c is not None:
            with c._lock:
                c.calls += 1
                c.solver_time_s += seconds
            c = c._parent

    def __enter__(self) -> "SolveCounter":
        self._parent = _CURRENT.get()
        self._token = _CURRENT.set(self)
        return self

    def __exit__(self, *exc) -> None:
        _CURRENT.reset(self._token)
        self._token = None

    def __repr__(self) -> str:
        return f"SolveCounter(calls={self.calls}, solver_time_s={self.solver_time_s:.3f})"


def count_solves() -> SolveCounter:
    """A fresh :class:`SolveCounter` to enter: ``with count_solves() as c: ...; c.calls``."""
    return SolveCounter()


def current_counter():
    """The innermost counter of this context (None when nothing is counting)."""
    return _CURRENT.get()


def record_solve(seconds: float = 0.0) -> None:
    """Count one solve in this context's counters (nothing when none is entered)."""
    c = _CURRENT.get()
    if c is not None:
        c._add(float(seconds))
