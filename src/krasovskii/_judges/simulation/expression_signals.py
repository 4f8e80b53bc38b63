"""Disturbance signals w(t) given as expressions in t (the CLI's ``--disturbance``)."""

from __future__ import annotations

import json
from typing import Optional

import numpy as np

from ..._errors import ValidationError
from ..._model.expressions import parse_expression

__all__ = ["ExpressionSignal", "disturbance_from_expressions"]


def _T_SYMBOL():
    from ..._model.expressions import T  # the sympy symbol t (sympy loads on first use)
    return T


class ExpressionSignal:
    """A signal t -> (q,) array built from expressions in t (for ``--disturbance``).

    Calling it with a scalar returns shape (q,); with an array of k times, (k, q).
    """

    def __init__(self, expressions, functions):
        self.expressions = tuple(expressions)
        self._functions = tuple(functions)

    @property
    def q(self) -> int:
        return len(self.expressions)

    def __call__(self, t):
        tt = np.asarray(t, dtype=float)
        with np.errstate(all="ignore"):
            cols = [np.broadcast_to(np.asarray(f(tt), dtype=float), tt.shape)
                    for f in self._functions]
        return np.stack(cols, axis=-1)

    def __repr__(self):
        return "ExpressionSignal([" + ", ".join(f"'{e}'" for e in self.expressions) + "])"


def disturbance_from_expressions(exprs, *, q: Optional[int] = None) -> ExpressionSignal:
    """Build a disturbance w(t) from one expression in ``t`` per component.

    Parameters
    ----------
    exprs : str or sequence of (str or number)
        A JSON list such as ``'["sin(2*t)", "0.5*exp(-t)"]'`` or the list itself.  Every
        entry goes through the whitelist parser :func:`~krasovskii.expressions.parse_expression`
        (with the variable ``t`` only); nothing is evaluated as Python.
    q : int, optional
        The expected number of components (the system's disturbance dimension).

    Returns
    -------
    ExpressionSignal
        A callable t -> (q,) array.

    Raises
    ------
    ExpressionError
        If an entry is outside the grammar.
    ValidationError
        If ``exprs`` is not a (JSON) list or has the wrong length.
    """
    import sympy as sp

    if isinstance(exprs, (bytes, bytearray)):
        exprs = exprs.decode("utf-8", errors="replace")
    if isinstance(exprs, str):
        try:
            exprs = json.loads(exprs)
        except json.JSONDecodeError as exc:
            raise ValidationError(
                f"disturbance: expected a JSON list of expressions in t, e.g. "
                f"'[\"sin(t)\", \"0\"]' ({exc.msg})") from None
    if isinstance(exprs, (str, int, float)) and not isinstance(exprs, bool):
        exprs = [exprs]
    if not isinstance(exprs, (list, tuple)) or len(exprs) == 0:
        raise ValidationError("disturbance: expected a non-empty list of expressions in t")
    if q is not None and len(exprs) != q:
        raise ValidationError(f"disturbance: expected {q} expressions (one per component of w), "
                              f"got {len(exprs)}")
    parsed, funcs = [], []
    for i, e in enumerate(exprs):
        ex = parse_expression(e, variables=("t",), name=f"disturbance[{i}]")
        parsed.append(ex)
        funcs.append(sp.lambdify(_T_SYMBOL(), ex, modules="numpy"))
    return ExpressionSignal(parsed, funcs)
