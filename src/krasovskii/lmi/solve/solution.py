"""What one solve returns: the solver's status in our words, the float64 check of one
block (:class:`BlockCheck`), and the :class:`Solution` that carries both."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

__all__ = ["SolverStatus", "BlockCheck", "Solution"]


class SolverStatus(str, Enum):
    """What the solver said, in our words."""

    SOLVED = "solved"
    INACCURATE = "inaccurate"
    INFEASIBLE = "infeasible"
    UNBOUNDED = "unbounded"
    ERROR = "error"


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

    @property
    def certified(self) -> bool:
        return bool(self.checks) and all(c.holds for c in self.checks)

    def min_check(self) -> float:
        return min((c.min_eigenvalue for c in self.checks), default=float("nan"))
