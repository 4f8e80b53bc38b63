"""The description of an LMI program: variables, named matrix inequalities, objective.

An :class:`LMIProgram` is pure data plus pure builder functions ``builder(v, d, xp)``
that return a matrix affine in the decision variables ``v`` for the data ``d``.  The
same builder produces the cvxpy constraint (``xp = CVXPY``), the coefficient matrices of
the direct conic form (``xp = BATCH``), and the float64 matrix rebuilt from the solver's
answer for the certificate check (``xp = NUMPY``).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Callable, Optional


__all__ = ["Var", "Block", "LMIProgram", "variable"]


def _variable(name, v, d, xp):
    return v[name]


def variable(name: str) -> Callable:
    """The builder of a block that is one decision variable, ``v[name]`` (``S > 0``).

    A :func:`functools.partial` of a module-level function rather than a lambda, so that
    programs (and a :class:`~krasovskii._lmi.solve.Solver` holding one) can be pickled.
    """
    return functools.partial(_variable, name)


@dataclass(frozen=True)
class Var:
    """A decision variable: a matrix of the given shape, symmetric or full."""

    name: str
    shape: tuple
    symmetric: bool = False

    @property
    def size(self) -> int:
        r, c = self.shape
        return r * (r + 1) // 2 if self.symmetric else r * c

    def coordinates(self):
        """The (i, j) entries each scalar unknown sets (both (i, j) and (j, i) if symmetric)."""
        r, c = self.shape
        if self.symmetric:
            return [(i, j) for j in range(c) for i in range(j + 1)]
        return [(i, j) for j in range(c) for i in range(r)]


@dataclass(frozen=True)
class Block:
    """A named matrix inequality ``sign * builder(v, d) > 0`` (strict) or ``>= 0``.

    ``sign = +1`` for "> 0", ``-1`` for "< 0".  ``equation`` cites the paper.
    """

    name: str
    builder: Callable
    sign: int = 1
    strict: bool = True
    equation: str = ""
    #: True when the block does not depend on the per-solve data (compiled once)
    static: bool = False


@dataclass(frozen=True, eq=False)
class LMIProgram:
    """A family of LMI problems indexed by data ``d`` (e.g. the delay r).

    Attributes
    ----------
    name : str
    variables : tuple of Var
        The decision variables counted by :attr:`decision_variables`.
    blocks : tuple of Block
    objective : str
        ``"margin"``: maximise t with every strict block >= t I under ``normalization``
        (a feasibility test whose answer t* > 0 is a margin); ``"minimize"``: minimise
        the linear ``cost`` with strict blocks >= ``strict_margin`` I.
    normalization : callable, optional
        ``normalization(v, d, xp)`` -> a scalar affine expression bounded by 1 (margin
        problems), so that t* is bounded and comparable across r.
    cost : callable, optional
        ``cost(v)`` -> scalar affine expression to minimise (``"minimize"`` problems).
    constant_data : dict
        Data that never changes between solves (system matrices).
    """

    name: str
    variables: tuple
    blocks: tuple
    objective: str = "margin"
    normalization: Optional[Callable] = None
    cost: Optional[Callable] = None
    constant_data: dict = field(default_factory=dict)
    equations: str = ""
    #: data keys that change from solve to solve (cvxpy Parameters in the cvxpy engine);
    #: any other key given per solve is a constant of the compiled problem.
    parameters: tuple = ("r", "M0", "Mr", "Mhat", "A3", "C3", "Fk")
    #: whether ``normalization`` / ``cost`` change with the per-solve data (they do not for
    #: the paper's programs: the data are in an orthonormal basis, F = I)
    objective_depends_on_data: bool = False
    #: the right-hand side of the normalisation of margin problems (normalization <= bound)
    normalization_bound: float = 1.0

    @functools.cached_property
    def decision_variables(self) -> int:
        """Number of scalar decision variables (the paper's NDV; computed once)."""
        return int(sum(v.size for v in self.variables))

    def var(self, name) -> Var:
        for v in self.variables:
            if v.name == name:
                return v
        raise KeyError(name)
