"""What one solve returns: the solver's status in our words, the float64 check of one
block (:class:`BlockCheck`), and the :class:`Solution` that carries both."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Optional

import numpy as np

from ..._status import Status

__all__ = ["SolverStatus", "BlockCheck", "Solution", "MARGIN_REL_TOL"]

#: the default relative margin tolerance (see :meth:`Solution.margin_threshold`)
MARGIN_REL_TOL = 1e-9


class SolverStatus(str, Enum):
    """What the solver said, in our words."""

    SOLVED = "solved"
    INACCURATE = "inaccurate"
    INFEASIBLE = "infeasible"
    UNBOUNDED = "unbounded"
    ERROR = "error"

    @property
    def answer_status(self) -> Status:
        """In the library's vocabulary: SOLVED -> COMPUTED, INACCURATE -> UNKNOWN,
        INFEASIBLE -> INFEASIBLE, UNBOUNDED / ERROR -> FAILED."""
        return {SolverStatus.SOLVED: Status.COMPUTED, SolverStatus.INACCURATE: Status.UNKNOWN,
                SolverStatus.INFEASIBLE: Status.INFEASIBLE}.get(self, Status.FAILED)


@dataclass(frozen=True)
class BlockCheck:
    """The float64 re-check of one matrix inequality."""

    name: str
    equation: str
    sign: int
    min_eigenvalue: float  # of sign * B (must be > 0 for a strict block)
    asymmetry: float
    size: int

    @property
    def holds(self) -> bool:
        return self.min_eigenvalue > 0


@dataclass(frozen=True, eq=False)
class Solution:
    """The raw answer of one solve."""

    status: SolverStatus
    values: dict  # name -> float ndarray
    objective: float
    margin: float  # t* for margin problems, the strict margin used otherwise
    solver: str
    engine: str
    solve_time_s: float  # the solver's own reported time
    wall_time_s: float  # our call, data building included
    message: str = ""
    checks: tuple = field(default=())
    #: the largest coefficient of the strict blocks' affine maps B(x) = B0 + sum x_k B_k
    #: (the scale of the program's data; see :func:`~.margin.margin_threshold`)
    data_scale: float = float("nan")
    #: the solver's relative accuracy (:func:`~.choice.solver_accuracy`; 0: interior point)
    accuracy: float = 0.0
    #: the solver's own status word ("Solved", "optimal", ...; "" when none) and its
    #: iteration count (None when it does not report one)
    solver_status: str = ""
    iterations: Optional[int] = None

    def stats(self, decision_variables: int, margin_tol: Optional[float] = None):
        """The :class:`~krasovskii._lmi.solve.stats.SolverStats` of this solve, for a
        program of ``decision_variables`` held to the margin threshold ``margin_tol``."""
        from .stats import SolverStats
        return SolverStats(self.solver, self.engine, self.solver_status,
                           float(self.solve_time_s), self.iterations, int(decision_variables),
                           None if margin_tol is None else float(margin_tol))

    @property
    def certified(self) -> bool:
        return bool(self.checks) and all(c.holds for c in self.checks)

    @property
    def answer_status(self) -> Status:
        """:attr:`status` in the library's vocabulary (see :class:`SolverStatus`)."""
        return self.status.answer_status

    @property
    def why(self) -> str:
        """The solver's message."""
        return self.message

    def margin_threshold(self, rel_tol: float) -> float:
        """The smallest margin t* accepted as a margin: ``max(rel_tol, accuracy) *
        max(1, data_scale)``.

        Relative to the program's data: t* is in the units of the blocks' entries, so a
        program whose blocks are multiplied by c >= 1 (or whose normalisation bound, the
        size of its variables, is) has c t* and c times the threshold, and the same
        verdict.  ``data_scale`` is the largest entry scale of the strict blocks' affine
        maps B(x) = B0 + sum x_k B_k, max(max|B0|, bound max|B_k|), ``bound`` the
        normalisation bound of a margin program.  The floor 1 is the solvers' own: their
        stopping tolerances are absolute below unit data (Clarabel's t* stays ~3e-11 at an
        unstable delay of Example 4.1 when the variables are scaled by 1e-6, while the
        data scale drops to 4e-4).  A first-order solver's tolerance (``accuracy``, SCS:
        1e-5) replaces ``rel_tol`` when larger.  The threshold only decides whether t* is
        distinguishable from zero: the float64 re-check (:attr:`certified`) stays the
        judge of every certificate.  Without a data scale (a crashed solve): ``rel_tol``.
        """
        scale = self.data_scale if np.isfinite(self.data_scale) else 1.0
        return max(float(rel_tol), float(self.accuracy)) * max(1.0, scale)

    def min_check(self) -> float:
        return min((c.min_eigenvalue for c in self.checks), default=float("nan"))
