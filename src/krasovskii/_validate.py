"""The one helper that coerces and checks every matrix given to krasovskii.

All messages read the same: ``<field>: expected <what>, got <what>``.
"""

from __future__ import annotations

import numbers

import numpy as np

from . import _limits as limits
from ._errors import DimensionError, ValidationError

__all__ = ["as_matrix", "as_real", "as_positive", "frozen", "check_magnitude", "short_repr",
           "as_invertible", "check_delay"]


def short_repr(value, width: int = 60) -> str:
    """``repr(value)`` cut to about ``width`` characters, so that a message naming a bad
    value stays short (a 1 MB string in a file field must not become a 1 MB message)."""
    try:
        r = repr(value)
    except Exception:  # noqa: BLE001 - a hostile __repr__ must not replace the real error
        r = f"<{type(value).__name__}>"
    return r if len(r) <= width else r[:width - 3] + "..."


def frozen(a: np.ndarray) -> np.ndarray:
    """Return a read-only copy of ``a``."""
    out = np.array(a, dtype=float, copy=True)
    out.setflags(write=False)
    return out


def _fmt(shape) -> str:
    return "(" + ", ".join("?" if s is None else str(s) for s in shape) + ")"


def as_matrix(value, name: str, shape=(None, None), *, symmetric: bool = False,
              psd: bool = False, nsd: bool = False, allow_vector: bool = False,
              tol: float = 1e-9) -> np.ndarray:
    """Coerce ``value`` to a finite float matrix of the given shape.

    Parameters
    ----------
    value : array_like
        Nested lists, a scalar (read as 1 x 1) or an array.
    name : str
        Field name used in error messages.
    shape : tuple of (int or None)
        Expected shape; ``None`` entries are free.
    symmetric, psd, nsd : bool
        Further checks: symmetry, positive / negative semi-definiteness.
    allow_vector : bool
        Read a 1-D sequence as a single row.

    Returns
    -------
    numpy.ndarray
        A read-only float64 copy.
    """
    if isinstance(value, (bool, np.bool_)):
        raise ValidationError(f"{name}: expected a numeric matrix, got a boolean")
    if isinstance(value, np.ndarray) and value.dtype.kind == "O":
        value = value.tolist()
    if isinstance(value, (list, tuple, str)):
        bad = _first_non_numeric(value)
        if bad is not None:
            raise ValidationError(f"{name}: expected numeric entries, got {short_repr(bad)}")
    elif isinstance(value, np.ndarray) and value.dtype.kind not in "iuf":
        raise ValidationError(f"{name}: expected a numeric array, got dtype {value.dtype}")
    try:
        arr = np.array(value, dtype=float)
    except OverflowError:
        raise ValidationError(
            f"{name}: expected finite entries, got an integer too large for a float") from None
    except (TypeError, ValueError):
        # ragged lists or non-numeric entries
        bad = _first_non_numeric(value)
        if bad is not None:
            raise ValidationError(
                f"{name}: expected numeric entries, got {short_repr(bad)}") from None
        raise DimensionError(
            f"{name}: expected a rectangular matrix, got ragged rows") from None
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        if allow_vector or (shape[0] == 1):
            arr = arr.reshape(1, -1)
        elif shape[1] == 1:
            arr = arr.reshape(-1, 1)
        else:
            raise DimensionError(
                f"{name}: expected a matrix of shape {_fmt(shape)}, got a vector of "
                f"length {arr.shape[0]}")
    if arr.ndim != 2:
        raise DimensionError(f"{name}: expected a 2-D matrix, got {arr.ndim}-D data")
    for k, (want, got) in enumerate(zip(shape, arr.shape)):
        if want is not None and want != got:
            raise DimensionError(
                f"{name}: expected shape {_fmt(shape)}, got {_fmt(arr.shape)}")
    if not np.all(np.isfinite(arr)):
        raise ValidationError(f"{name}: expected finite entries, got NaN or inf")
    if symmetric or psd or nsd:
        if arr.shape[0] != arr.shape[1]:
            raise DimensionError(f"{name}: expected a square matrix, got {_fmt(arr.shape)}")
        scale = max(1.0, float(np.max(np.abs(arr)))) if arr.size else 1.0
        if np.max(np.abs(arr - arr.T), initial=0.0) > tol * scale:
            raise ValidationError(f"{name}: expected a symmetric matrix")
        arr = 0.5 * (arr + arr.T)
        if arr.size:
            eig = np.linalg.eigvalsh(arr)
            if psd and eig[0] < -tol * scale:
                raise ValidationError(
                    f"{name}: expected positive semi-definite, smallest eigenvalue {eig[0]:.3g}")
            if nsd and eig[-1] > tol * scale:
                raise ValidationError(
                    f"{name}: expected negative semi-definite, largest eigenvalue {eig[-1]:.3g}")
    return frozen(arr)


def _first_non_numeric(value):
    stack = [value]
    while stack:
        v = stack.pop()
        if isinstance(v, (list, tuple)):
            stack.extend(v)
        elif isinstance(v, np.ndarray):
            continue
        elif isinstance(v, (bool, np.bool_)):
            return v
        elif not isinstance(v, numbers.Real):
            return v
    return None


def check_magnitude(arr: np.ndarray, name: str) -> None:
    """Raise :class:`~krasovskii._limits.LimitError` (limit ``entry_magnitude``) naming the
    largest entry of ``arr`` if its magnitude exceeds the limit (NaN counts as exceeding).

    Used on the matrices of a model (system, basis, uncertainty, supply), not on every
    matrix :func:`as_matrix` sees: a gain K or a certificate may be large legitimately.
    """
    a = np.asarray(arr, dtype=float)
    if a.size == 0:
        return
    with np.errstate(invalid="ignore"):
        mags = np.where(np.isnan(a), np.inf, np.abs(a))
    k = int(np.argmax(mags))
    big = float(mags.flat[k])
    if big <= limits.value("entry_magnitude"):
        return
    idx = np.unravel_index(k, a.shape)
    field = name + "".join(f"[{i}]" for i in idx)
    limits.check("entry_magnitude", big, field)


def as_invertible(value, name: str, shape):
    """``(T, T^{-1})`` for a square matrix ``value``; ValidationError if it is singular."""
    T = as_matrix(value, name, shape)
    with np.errstate(all="ignore"):
        try:
            Tinv = np.linalg.inv(T)
        except np.linalg.LinAlgError:
            Tinv = None
        if Tinv is None or not np.all(np.isfinite(Tinv)) or np.linalg.cond(T) > 1e15:
            raise ValidationError(f"{name}: expected an invertible matrix, got a singular "
                                  "(or numerically singular) one")
    return T, Tinv


def as_real(value, name: str) -> float:
    """Coerce ``value`` to a finite float (booleans are refused)."""
    if isinstance(value, (bool, np.bool_)):
        raise ValidationError(f"{name}: expected a real number, got a boolean ({value})")
    if not isinstance(value, numbers.Real):
        try:
            value = float(value)
        except (TypeError, ValueError, OverflowError):
            raise ValidationError(
                f"{name}: expected a real number, got {short_repr(value)}") from None
    try:
        value = float(value)
    except OverflowError:
        raise ValidationError(f"{name}: expected a finite number, got an integer too large "
                              "for a float") from None
    if not np.isfinite(value):
        raise ValidationError(f"{name}: expected a finite number, got {value}")
    return value


def as_positive(value, name: str) -> float:
    """Coerce ``value`` to a finite float > 0."""
    v = as_real(value, name)
    if v <= 0:
        raise ValidationError(f"{name}: expected a positive number, got {v:g}")
    return v


def check_delay(r, field: str = "r") -> float:
    """A finite delay r > 0 within the documented limit ``delay`` (hard), checked before any
    work is done: the one check of a delay, used by every judge and task; one-line errors."""
    r = as_positive(r, field)
    limits.check("delay", r, field)
    return r
