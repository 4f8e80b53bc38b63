"""Exceptions raised by krasovskii.

Every error derives from :class:`KrasovskiiError` and also from the built-in
exception it means, so ``except ValueError`` keeps working for callers that do
not know this library.  Answers such as "infeasible" are *not* exceptions: they
are statuses in a result object.
"""

from __future__ import annotations

__all__ = [
    "KrasovskiiError",
    "ApproximationWarning",
    "DimensionError",
    "ValidationError",
    "KernelError",
    "ExpressionError",
    "SystemFileError",
    "SolverFailure",
    "ResultError",
]


class KrasovskiiError(Exception):
    """Base class of every error raised by krasovskii."""


class ValidationError(KrasovskiiError, ValueError):
    """A value is not what was expected (sign, symmetry, finiteness, range)."""


class DimensionError(ValidationError):
    """A matrix has the wrong shape; the message names the field and both shapes."""


class KernelError(ValidationError):
    """A kernel basis is not admissible (not closed under d/dtau, dependent, unsupported)."""


class ExpressionError(ValidationError):
    """An expression string is outside the accepted grammar."""


class SystemFileError(KrasovskiiError, ValueError):
    """A system file is missing, unreadable or malformed."""


class SolverFailure(KrasovskiiError, RuntimeError):
    """The SDP solver crashed (not: reported infeasible).  Carries the partial result."""

    def __init__(self, message: str, result=None):
        super().__init__(message)
        self.result = result


class ResultError(KrasovskiiError):
    """A result's ``raise_for_status()`` found no positive answer.

    Parameters
    ----------
    message : str
        The class, its :class:`~krasovskii._status.Status` and why.
    result : object
        The result itself, kept as :attr:`result` (its ``status`` and ``why`` say more).

    Attributes
    ----------
    result : object
        The result whose status is not a positive answer.
    """

    def __init__(self, message: str, result=None):
        super().__init__(message)
        self.result = result


class ApproximationWarning(UserWarning):
    """A result is an approximation the user asked for by name (e.g. the delay-free part of
    a system with delay terms: ``to_statespace(delay_free=True)``); the message says what
    was left out."""
