"""Solver trouble as a status: what happened, to which program, in words.

Nothing a solver call raises escapes from :meth:`Solver.solve`: an exception becomes a
:class:`Solution` with status ``error`` and a message that names the solver, the program,
its equations and the delay, and translates the solver's or LAPACK's text.  This covers
exceptions that are not :class:`Exception` subclasses, such as the ``PanicException``
that Clarabel's Rust core raises through pyo3 (a ``BaseException``; seen with data whose
entries are ~1e100).  ``KeyboardInterrupt``, ``SystemExit`` and ``GeneratorExit`` are
never caught, and neither are this library's own errors about the input
(:class:`~krasovskii._errors.KrasovskiiError` other than
:class:`~krasovskii._errors.SolverFailure`: a bad option, a limit).
"""

from __future__ import annotations

import numpy as np

from ..._errors import KrasovskiiError, SolverFailure
from .solution import Solution, SolverStatus

__all__ = ["PASS_THROUGH", "explain", "error_solution", "passes_through"]

#: never turned into a status
PASS_THROUGH = (KeyboardInterrupt, SystemExit, GeneratorExit)

#: solver and LAPACK texts, and what they mean here
_TRANSLATIONS = (
    ("did not converge", "a LAPACK eigenvalue or singular-value iteration did not converge "
                         "(the numbers are too large or not finite)"),
    ("not positive definite", "a matrix expected positive definite is not (a Cholesky "
                              "factorisation failed: the data are ill-scaled)"),
    ("not positive-definite", "a matrix expected positive definite is not (a Cholesky "
                              "factorisation failed: the data are ill-scaled)"),
    ("singular matrix", "a linear system was singular"),
)


def passes_through(exc: BaseException) -> bool:
    """True for the exceptions :meth:`Solver.solve` lets through unchanged."""
    if isinstance(exc, PASS_THROUGH):
        return True
    return isinstance(exc, KrasovskiiError) and not isinstance(exc, SolverFailure)


def explain(exc: BaseException) -> str:
    """The exception in words (its type when that says something, and its text)."""
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    kind = type(exc).__name__
    if isinstance(exc, SolverFailure):
        return text
    if kind == "PanicException":
        return (f"the solver's native code panicked ({text or 'no message'}); this "
                "happens with ill-scaled data (entries of very different magnitudes)")
    if isinstance(exc, MemoryError):
        return "out of memory"
    if isinstance(exc, FloatingPointError):
        return f"floating-point overflow or invalid operation ({text})"
    low = text.lower()
    for key, meaning in _TRANSLATIONS:
        if key in low:
            return f"{meaning} [{kind}: {text}]"
    return f"{kind}: {text}" if text else kind


def where(program, data) -> str:
    """'the stability LMIs (49), (52) at r = 0.13'."""
    eq = f" {program.equations}" if getattr(program, "equations", "") else ""
    r = data.get("r") if isinstance(data, dict) else None
    at = ""
    if r is not None:
        try:
            at = f" at r = {float(r):g}"
        except (TypeError, ValueError):  # pragma: no cover
            at = ""
    return f"the {program.name} LMIs{eq}{at}"


def error_solution(program, data, exc: BaseException, *, solver: str, engine: str,
                   stage: str = "failed on", wall: float = float("nan")) -> Solution:
    """A :class:`Solution` with status ``error`` describing ``exc`` (no values, no checks)."""
    values = {v.name: np.full(v.shape, np.nan) for v in program.variables}
    msg = f"{solver} {stage} {where(program, data)}: {explain(exc)}"
    return Solution(status=SolverStatus.ERROR, values=values, objective=float("nan"),
                    margin=float("nan"), solver=solver, engine=engine,
                    solve_time_s=float("nan"), wall_time_s=wall, message=msg, checks=())
