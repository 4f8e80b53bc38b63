"""Simple expressions evaluated with numpy alone (sympy is not loaded for them).

:func:`numeric_function` evaluates the common simple kernel texts (numbers, ``tau``,
``pi``, + - * / and integer powers, ``sin cos exp sinh cosh`` of linear arguments) and
their derivative by forward-mode dual numbers; anything else is left to
:func:`~krasovskii._model.expressions.parse_expression` (the caller falls back).
:class:`LazyExpressions` holds texts and parses them with sympy only when asked.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Sequence

from .expressions import FUNCTION_NAMES, MAX_LENGTH, parse_expression

__all__ = ["numeric_function", "LazyExpressions"]


# ------------------------------------------------------------------ numbers without sympy
class _Unsupported(Exception):
    """Outside the subset :func:`numeric_function` evaluates (the caller falls back)."""


_MAX_NUMERIC_INT = 10 ** 15
_MAX_NUMERIC_POWER = 12


def _constant(node):
    """The value of a constant subtree (numbers, pi, + - * / **), or raise _Unsupported."""
    if isinstance(node, ast.Constant):
        v = node.value
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise _Unsupported
        if isinstance(v, int) and abs(v) > _MAX_NUMERIC_INT:
            raise _Unsupported
        v = float(v)
    elif isinstance(node, ast.Name) and node.id == "pi":
        v = math.pi
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        v = _constant(node.operand)
        v = -v if isinstance(node.op, ast.USub) else v
    elif isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub, ast.Mult,
                                                               ast.Div)):
        a, b = _constant(node.left), _constant(node.right)
        if isinstance(node.op, ast.Div) and b == 0:
            raise _Unsupported
        v = {ast.Add: a + b, ast.Sub: a - b, ast.Mult: a * b}.get(type(node.op)) \
            if not isinstance(node.op, ast.Div) else a / b
    else:
        raise _Unsupported
    if not math.isfinite(v) or abs(v) > 1e15:
        raise _Unsupported
    return v


def _dual(node, var, x):
    """(value, d/dvar) of ``node`` at the points ``x`` (numpy arrays)."""
    import numpy as np
    try:
        c = _constant(node)
        return np.full_like(x, c), np.zeros_like(x)
    except _Unsupported:
        pass
    if isinstance(node, ast.Name):
        if node.id != var:
            raise _Unsupported
        return x.copy(), np.ones_like(x)
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        v, d = _dual(node.operand, var, x)
        return (-v, -d) if isinstance(node.op, ast.USub) else (v, d)
    if isinstance(node, ast.BinOp):
        op = type(node.op)
        if op is ast.Div:  # only by a constant: f / c
            c = _constant(node.right)
            if c == 0:
                raise _Unsupported
            v, d = _dual(node.left, var, x)
            return v / c, d / c
        if op is ast.Pow:  # only the variable itself to a small whole power: tau ** k
            k = _constant(node.right)
            if not (isinstance(node.left, ast.Name) and node.left.id == var) or \
                    k != int(k) or not 0 <= k <= _MAX_NUMERIC_POWER:
                raise _Unsupported
            k = int(k)
            return x ** k, (k * x ** (k - 1) if k else np.zeros_like(x))
        if op not in (ast.Add, ast.Sub, ast.Mult):
            raise _Unsupported
        a, da = _dual(node.left, var, x)
        b, db = _dual(node.right, var, x)
        if op is ast.Add:
            return a + b, da + db
        if op is ast.Sub:
            return a - b, da - db
        return a * b, da * b + a * db
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and \
            node.func.id in FUNCTION_NAMES and len(node.args) == 1 and not node.keywords:
        u, du = _dual(node.args[0], var, x)
        f = node.func.id
        if f == "sin":
            return np.sin(u), np.cos(u) * du
        if f == "cos":
            return np.cos(u), -np.sin(u) * du
        if f == "exp":
            e = np.exp(u)
            return e, e * du
        if f == "sinh":
            return np.sinh(u), np.cosh(u) * du
        return np.cosh(u), np.sinh(u) * du
    raise _Unsupported


def numeric_function(text, variable: str = "tau"):
    """A numpy evaluator ``f(x) -> (value, derivative)`` of a simple expression, or None.

    The subset: numbers, ``pi``, the variable, ``+ - *``, division by a constant, whole
    powers (0 to 12) of the variable itself, and ``sin cos exp sinh cosh``.  Everything the
    subset accepts is accepted by :func:`parse_expression` with the same meaning; anything
    else (including every malformed entry) gives None, and the caller uses the sympy path,
    which gives the proper error.  sympy is never imported here.

    Parameters
    ----------
    text : str or int or float
    variable : str

    Returns
    -------
    callable or None
    """
    import numpy as np
    if isinstance(text, bool):
        return None
    if isinstance(text, (int, float)):
        text = repr(text)
    if not isinstance(text, str) or len(text) > MAX_LENGTH:
        return None
    src = text.replace("^", "**").strip()
    try:
        tree = ast.parse(src, mode="eval").body
    except (SyntaxError, ValueError, RecursionError):
        return None
    try:
        with np.errstate(all="ignore"):
            _dual(tree, variable, np.zeros(1))  # the subset check
    except (_Unsupported, RecursionError):
        return None

    def f(x):
        x = np.asarray(x, dtype=float)
        with np.errstate(all="ignore"):
            return _dual(tree, variable, x)
    return f


class LazyExpressions(Sequence):
    """The sympy expressions of texts that passed :func:`numeric_function`, parsed by
    :func:`parse_expression` on first use (so sympy loads only if someone looks)."""

    def __init__(self, texts, names=None):
        self._texts = tuple(texts)
        self._names = tuple(names) if names is not None else \
            tuple(f"expression[{i}]" for i in range(len(self._texts)))
        self._parsed = None

    def _exprs(self):
        if self._parsed is None:
            import sympy as sp
            self._parsed = tuple(sp.sympify(parse_expression(t, name=n))
                                 for t, n in zip(self._texts, self._names))
        return self._parsed

    @property
    def texts(self) -> tuple:
        """The texts as given."""
        return self._texts

    def __len__(self):
        return len(self._texts)

    def __getitem__(self, i):
        return self._exprs()[i]

    def __iter__(self):
        return iter(self._exprs())

    def __eq__(self, other):
        if isinstance(other, LazyExpressions):
            other = other._exprs()
        return tuple(self._exprs()) == tuple(other) if isinstance(other, (tuple, list)) \
            else NotImplemented

    __hash__ = None

    def __repr__(self):
        return "(" + ", ".join(self._texts) + ("," if len(self._texts) == 1 else "") + ")"

    def __getstate__(self):
        return {"_texts": self._texts, "_names": self._names, "_parsed": None}
