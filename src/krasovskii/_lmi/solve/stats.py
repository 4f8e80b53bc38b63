"""The solver facts of one LMI answer in one object: :class:`SolverStats`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from ..._serial import JsonLayout, Serialised

__all__ = ["SolverStats"]


@dataclass(frozen=True)
class SolverStats(Serialised):
    """What the solver did for one LMI answer (frozen; ``to_dict`` for JSON).

    Built from the facts a result already carries (its flat fields ``solver``,
    ``engine``, ``solve_time_s``, ``decision_variables``, ``margin_tol``), so the two
    never disagree; a result's ``stats`` is this object, its JSON key ``"solver_stats"``
    this object's :meth:`to_dict`.

    Attributes
    ----------
    solver : str
        The solver's name (``"CLARABEL"``, ``"SCS"``, ...).
    engine : str
        How it was called (``"direct"``: Clarabel without a modelling layer;
        ``"cvxpy"``).
    status : str
        The solver's own status word (``"Solved"``, ``"optimal"``, ...), "" when not known
        (no solve, or a result assembled from several solves).
    solve_time_s : float
        The solver's own reported time in seconds (NaN: no solve).
    iterations : int or None
        The solver's iteration count, None when it does not report one.
    decision_variables : int
        Scalar decision variables of the LMI program.
    margin_tol : float or None
        The margin threshold the margin t* was held to (absolute, the program's data scale
        included, :meth:`Solution.margin_threshold
        <krasovskii._lmi.solve.Solution.margin_threshold>`); None when the answer is not a
        margin test (a bound gamma).

    Examples
    --------
    >>> SolverStats("CLARABEL", "direct", "Solved", 0.004, 12, 30, 4e-8).to_dict()["status"]
    'Solved'
    """

    solver: str
    engine: str
    status: str
    solve_time_s: float
    iterations: Optional[int]
    decision_variables: int
    margin_tol: Optional[float] = None

    #: solver facts, not an answer: ``status`` is the solver's own word, no Status added
    _json = JsonLayout(status=None)

    def to_dict(self) -> dict:
        """The facts as a JSON-ready dict (keys: the attribute names)."""
        return super().to_dict()

