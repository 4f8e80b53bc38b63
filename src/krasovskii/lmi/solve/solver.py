"""The solve front: engine choice, compiled-program caching, and the certificate check
attached to every answer; :func:`solve_program` for one-off solves, solver availability."""

from __future__ import annotations

import numpy as np

from ...errors import ValidationError
from ..program import LMIProgram
from .cache import _same_data
from .certificate import check_certificate
from .clarabel_direct import _DirectClarabel
from .cvxpy_engine import _Cvxpy
from .solution import Solution

__all__ = ["Solver", "solve_program", "DEFAULT_SOLVER"]

DEFAULT_SOLVER = "CLARABEL"


class Solver:
    """A compiled program: solve it for new data without rebuilding.

    Parameters
    ----------
    program : LMIProgram
    solver : str
        ``"CLARABEL"`` (default), ``"SCS"``, or any solver name cvxpy knows.
    engine : {"auto", "direct", "cvxpy"}
        ``"auto"``: the direct conic path for Clarabel, cvxpy otherwise.
    strict_margin : float
        For "minimize" programs, strict blocks are imposed as >= strict_margin I.
    options : dict
        Passed to the solver.
    """

    def __init__(self, program: LMIProgram, *, solver: str = DEFAULT_SOLVER,
                 engine: str = "auto", strict_margin: float = 1e-6, options=None):
        solver = (solver or DEFAULT_SOLVER).upper()
        if engine not in ("auto", "direct", "cvxpy"):
            raise ValidationError(f"engine: expected 'auto', 'direct' or 'cvxpy', got {engine!r}")
        if engine == "direct" and solver != "CLARABEL":
            raise ValidationError("engine 'direct' is only available with solver CLARABEL")
        if solver != "CLARABEL" or engine == "cvxpy":
            _check_solver_available(solver)
        self.program = program
        self.solver = solver
        self.engine = "direct" if (engine == "auto" and solver == "CLARABEL") else (
            "cvxpy" if engine == "auto" else engine)
        self.strict_margin = float(strict_margin)
        self.options = dict(options or {})
        self._impl = _DirectClarabel(program) if self.engine == "direct" else None

    def solve(self, data: dict) -> Solution:
        """Solve for ``data`` and attach the certificate check."""
        if self.engine == "direct":
            sol = self._impl.solve(data, strict_margin=self.strict_margin, options=self.options)
        else:
            if self._impl is None or not _same_data(self._impl.fixed, data):
                self._impl = _Cvxpy(self.program, data, self.strict_margin)
            sol = self._impl.solve(data, solver=self.solver, options=self.options)
        ok_values = all(np.all(np.isfinite(v)) for v in sol.values.values())
        if not ok_values:
            checks = ()
        elif self.engine == "direct":
            checks = self._impl.affine_checks(self._impl.last_x)
        else:  # rebuilt by the builders themselves, independently of cvxpy's compilation
            checks = check_certificate(self.program, sol.values, data)
        return Solution(**{**sol.__dict__, "checks": checks})


def solve_program(program: LMIProgram, data: dict, **kwargs) -> Solution:
    """One-shot solve (builds a :class:`Solver`)."""
    return Solver(program, **kwargs).solve(data)


def _check_solver_available(name):
    import cvxpy as cp
    if name not in cp.installed_solvers():
        raise ValidationError(
            f"solver {name!r}: not installed; available: {', '.join(sorted(cp.installed_solvers()))}")
