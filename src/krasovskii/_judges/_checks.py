"""Argument checks shared by the judges: the delay and the documented limits on work."""

from __future__ import annotations

from numbers import Integral

from .. import _limits as limits
from .._validate import check_delay
from .._errors import ValidationError

__all__ = ["check_delay", "check_count", "check_collocation"]


def check_count(count, field: str = "count") -> int:
    """A positive integer within the documented limit ``root_count``."""
    if isinstance(count, bool) or not isinstance(count, Integral) or count < 1:
        raise ValidationError(f"{field}: expected a positive integer, got {count!r}")
    limits.check("root_count", int(count), field)
    return int(count)


def check_collocation(N, n: int, field: str = "N") -> int:
    """An explicit number of collocation intervals: an integer >= 2 whose matrix order
    n (N + 1) and memory (about 24 (n (N + 1))^2 bytes: the matrix, LAPACK's copy and its
    workspace) are within the documented limits, checked before anything is allocated."""
    if isinstance(N, bool) or not isinstance(N, Integral) or N < 2:
        raise ValidationError(f"{field}: expected an integer >= 2 (collocation intervals), "
                              f"got {N!r}")
    N = int(N)
    m = n * (N + 1)
    limits.check("collocation_size", m, field, shown=f"n (N + 1) = {m}")
    limits.check("collocation_memory", 24.0 * m * m, field,
                 shown=f"{24.0 * m * m:.3g}")
    return N
