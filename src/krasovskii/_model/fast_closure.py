"""The numpy-free route to an exact M (Assumption 1, eq 2): one-term texts, Fractions.

Texts that are each **one term** c tau^k e^{a tau} {1, sin(b tau), cos(b tau)} with
rational c, a, b (``"1"``, ``"tau**2"``, ``"sin(12*tau)"``, ``"10*exp(tau)*cos(20*tau)"``)
are read off their syntax tree with Python fractions (every decimal the rational it
spells), and closure under d/dtau is decided structurally: the derivative of
tau^k e^{a tau} g(b tau) is k tau^(k-1) e^{a tau} g + a (itself) +- b (its sin/cos partner),
so the basis is closed exactly when each of those terms with a nonzero factor is a basis
function.  M then follows exactly.  No sympy (it costs ~0.4 s of every command's start),
no sampling; a text of any other form gives None and
:func:`~krasovskii._model.closure.sympy_exact` decides (and words every refusal).
"""

from __future__ import annotations

import ast
from fractions import Fraction

import numpy as np

__all__ = ["fast_exact", "fast_values"]


class _NotSimple(Exception):
    pass


_MAX_FAST_LENGTH = 200
_MAX_POWER = 12
_BIG = Fraction(10) ** 300


def _rational(node, src) -> Fraction:
    """A constant subtree (numbers, + - * /, whole powers) as the rational it spells."""
    if isinstance(node, ast.Constant):
        v = node.value
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise _NotSimple
        out = Fraction(v) if isinstance(v, int) else \
            Fraction(ast.get_source_segment(src, node).replace("_", ""))
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        out = _rational(node.operand, src)
        out = -out if isinstance(node.op, ast.USub) else out
    elif isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub, ast.Mult,
                                                               ast.Div, ast.Pow)):
        a, b = _rational(node.left, src), _rational(node.right, src)
        if isinstance(node.op, ast.Pow):
            if b.denominator != 1 or abs(b) > 64 or (a == 0 and b < 0):
                raise _NotSimple
            out = a ** int(b)
        elif isinstance(node.op, ast.Div):
            if b == 0:
                raise _NotSimple
            out = a / b
        else:
            out = {ast.Add: a + b, ast.Sub: a - b, ast.Mult: a * b}[type(node.op)]
    else:
        raise _NotSimple
    if abs(out) > _BIG or (out != 0 and abs(out) < 1 / _BIG):
        raise _NotSimple
    return out


def _linear(node, src):
    """alpha + beta tau as (alpha, beta) rationals."""
    try:
        return _rational(node, src), Fraction(0)
    except _NotSimple:
        pass
    if isinstance(node, ast.Name) and node.id == "tau":
        return Fraction(0), Fraction(1)
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        a, b = _linear(node.operand, src)
        return (-a, -b) if isinstance(node.op, ast.USub) else (a, b)
    if isinstance(node, ast.BinOp):
        if isinstance(node.op, (ast.Add, ast.Sub)):
            (a1, b1), (a2, b2) = _linear(node.left, src), _linear(node.right, src)
            s = 1 if isinstance(node.op, ast.Add) else -1
            return a1 + s * a2, b1 + s * b2
        if isinstance(node.op, ast.Mult):
            (a1, b1), (a2, b2) = _linear(node.left, src), _linear(node.right, src)
            if b1 and b2:
                raise _NotSimple
            return a1 * a2, a1 * b2 + b1 * a2
        if isinstance(node.op, ast.Div):
            a, b = _linear(node.left, src)
            d = _rational(node.right, src)
            if d == 0:
                raise _NotSimple
            return a / d, b / d
    raise _NotSimple


def _term(node, src):
    """One term c tau^k e^{a tau} trig as (c, k, a, trig), trig None or (kind, b > 0)."""
    try:
        return _rational(node, src), 0, Fraction(0), None
    except _NotSimple:
        pass
    if isinstance(node, ast.Name) and node.id == "tau":
        return Fraction(1), 1, Fraction(0), None
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        c, k, a, t = _term(node.operand, src)
        return (-c if isinstance(node.op, ast.USub) else c), k, a, t
    if isinstance(node, ast.BinOp):
        if isinstance(node.op, ast.Mult):
            c1, k1, a1, t1 = _term(node.left, src)
            c2, k2, a2, t2 = _term(node.right, src)
            if t1 is not None and t2 is not None:
                raise _NotSimple
            return c1 * c2, k1 + k2, a1 + a2, t1 if t1 is not None else t2
        if isinstance(node.op, ast.Div):
            c, k, a, t = _term(node.left, src)
            d = _rational(node.right, src)
            if d == 0:
                raise _NotSimple
            return c / d, k, a, t
        if isinstance(node.op, ast.Pow) and isinstance(node.left, ast.Name) and \
                node.left.id == "tau":
            k = _rational(node.right, src)
            if k.denominator != 1 or not 0 <= k <= _MAX_POWER:
                raise _NotSimple
            return Fraction(1), int(k), Fraction(0), None
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and \
            node.func.id in ("exp", "sin", "cos") and len(node.args) == 1 and \
            not node.keywords:
        alpha, beta = _linear(node.args[0], src)
        if alpha != 0 or abs(beta) > 10 ** 15:
            raise _NotSimple
        if node.func.id == "exp":
            return Fraction(1), 0, beta, None
        if beta == 0:
            raise _NotSimple
        sign = -1 if (beta < 0 and node.func.id == "sin") else 1
        return Fraction(sign), 0, Fraction(0), (node.func.id, abs(beta))
    raise _NotSimple


def fast_exact(texts):
    """``(M, m0)`` as Fraction arrays for texts that are each one term with rational data
    (see the module notes) and closed under d/dtau, else None (also for every text that is
    malformed or not closed: the sympy route gives the message)."""
    if not all(isinstance(t, str) and len(t) <= _MAX_FAST_LENGTH for t in texts):
        return None
    terms = []
    try:
        for t in texts:
            src = t.replace("^", "**").strip()
            c, k, a, trig = _term(ast.parse(src, mode="eval").body, src)
            if c == 0 or abs(a) > 10 ** 15:
                return None
            kind, b = trig if trig is not None else ("exp", Fraction(0))
            terms.append((c, k, a, b, kind))
    except (_NotSimple, SyntaxError, ValueError, RecursionError, ZeroDivisionError):
        return None
    index = {}
    for i, (_c, k, a, b, kind) in enumerate(terms):
        if (k, a, b, kind) in index:
            return None  # dependent
        index[(k, a, b, kind)] = i
    rho = len(terms)
    M = [[Fraction(0)] * rho for _ in range(rho)]
    for i, (c, k, a, b, kind) in enumerate(terms):
        # d/dtau tau^k e^{a tau} g(b tau) = k tau^(k-1)... + a (same) + b (partner)
        need = [((k, a, b, kind), a)]
        if k:
            need.append(((k - 1, a, b, kind), Fraction(k)))
        if kind == "sin":
            need.append(((k, a, b, "cos"), b))
        elif kind == "cos":
            need.append(((k, a, b, "sin"), -b))
        for key, coeff in need:
            if coeff == 0:
                continue
            j = index.get(key)
            if j is None:
                return None
            M[i][j] += coeff * c / terms[j][0]
    m0 = [c if k == 0 and kind in ("exp", "cos") else Fraction(0)
          for c, k, a, b, kind in terms]
    return tuple(map(tuple, M)), tuple(m0)


def fast_values(texts, taus) -> np.ndarray:
    """The functions of :func:`fast_exact` evaluated with numpy (the independent check)."""
    cols = []
    for t in texts:
        src = t.replace("^", "**").strip()
        c, k, a, trig = _term(ast.parse(src, mode="eval").body, src)
        with np.errstate(all="ignore"):
            v = float(c) * taus ** k * np.exp(float(a) * taus)
            if trig is not None:
                v = v * (np.sin if trig[0] == "sin" else np.cos)(float(trig[1]) * taus)
        cols.append(v)
    return np.column_stack(cols)
