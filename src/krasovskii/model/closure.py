"""The closure of a basis under d/dtau (Assumption 1, eq 2): M proved exactly, or refused.

A basis given by expressions is accepted only if m' = M m is an **identity**: each
derivative is decomposed exactly into modes tau^k e^{a tau} cos / sin(b tau) and solved for
in the coordinates of those modes in exact arithmetic
(:func:`~krasovskii.model.exact_modes.solve_in_span`).  No sampling, no tolerance: a
function with a hidden term (``exp(tau) + 5e-18*exp(-20*tau)``, ``1 + 3e-8*tau**4``) is
refused, with the term its derivative leaves over.  The exact M (rationals, or exact sympy
numbers such as ``pi/3``) is kept on the basis (:class:`ExactBasis`) for the proofs, and the
float M every numerical path uses is its rounding, entry by entry.

Two routes, the same result:

* :func:`fast_exact` -- texts that are each **one term** c tau^k e^{a tau} {1, sin(b tau),
  cos(b tau)} with rational c, a, b (``"1"``, ``"tau**2"``, ``"sin(12*tau)"``,
  ``"10*exp(tau)*cos(20*tau)"``): read off the syntax tree with Python fractions, closure
  decided structurally (each derivative's terms k tau^(k-1)..., a (same), +-b (partner)
  must be basis functions).  sympy is not imported (it costs ~0.4 s of every command's
  start).  Anything else returns None.
* :func:`sympy_exact` -- any exponential polynomial of the grammar, ``pi`` included.

Expressions outside the class are refused; the sampled test of the previous versions
(:func:`_closure`, a least-squares fit on [-1, 0]) only chooses the message then.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ..errors import KernelError

__all__ = ["ExactBasis", "fast_exact", "sympy_exact", "check_reproduces"]


@dataclass(frozen=True, eq=False)
class ExactBasis:
    """The exact (M, m(0)) of a basis and the functions they were proved for.

    Attributes
    ----------
    M : tuple of tuples
        Fractions, or exact sympy numbers (``pi/3``) where not rational.
    m0 : tuple
    functions : tuple
        The functions as texts (read with their decimals exact) or exact sympy expressions.
    """

    M: tuple
    m0: tuple
    functions: tuple

    def expressions(self) -> tuple:
        """The functions as exact sympy expressions (decimals read as the rationals they spell)."""
        from .expressions import parse_expression
        return tuple(parse_expression(f, name=f"basis[{i}]", exact=True)
                     if isinstance(f, str) else f for i, f in enumerate(self.functions))

    def float_M(self) -> np.ndarray:
        """The float nearest to each entry of M."""
        return np.array([[_float(x) for x in row] for row in self.M], dtype=float)

    def float_m0(self) -> np.ndarray:
        return np.array([_float(x) for x in self.m0], dtype=float)


def _float(x) -> float:
    if isinstance(x, (int, Fraction)):
        return float(x)
    from .exact_modes import exact_float
    return exact_float(x)


# ------------------------------------------------------------------ the numpy-free route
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


# ------------------------------------------------------------------ the sympy route
def sympy_exact(exprs, shown):
    """``(M, m0)`` exact for the exact sympy expressions ``exprs`` (``shown``: the
    expressions as the user wrote them, for messages), or :class:`KernelError`."""
    import sympy as sp

    from .exact_modes import (Undecided, Unsupported, exact_terms, is_zero, solve_in_span,
                              term_text)
    from .expressions import TAU
    try:
        values, derivs, rates = exact_terms(exprs)
    except Unsupported as exc:
        raise KernelError(_legacy_message(shown) or _unsupported(exc, shown)) from None
    except ValueError as exc:
        i = exc.index
        raise KernelError(f"basis[{i}]: {shown[i]} is not real-valued") from None
    except Undecided as exc:
        raise KernelError(f"basis: cannot prove closure under d/dtau ({exc})") from None
    for i, p in enumerate(values):
        if not p:
            raise KernelError(f"basis[{i}]: {shown[i]} vanishes identically")
    try:
        X, problem = solve_in_span(values, derivs)
    except Undecided as exc:
        raise KernelError(f"basis: cannot prove closure under d/dtau ({exc})") from None
    if problem is not None and problem[0] == "dependent":
        raise KernelError(
            f"basis: the functions {[str(e) for e in shown]} are linearly dependent")
    if problem is not None:
        _, i, key, left = problem
        raise KernelError(
            f"basis: not closed under d/dtau: the derivative of basis[{i}] = {shown[i]}, "
            f"{sp.diff(shown[i], TAU)}, is not a linear combination of the basis functions "
            f"(it leaves {float(sp.N(left, 17)):.3g}*{term_text(key, rates)}); add the "
            "missing functions (e.g. cos with sin, lower powers of tau)")

    def exact(x):
        x = sp.nsimplify(x) if x.is_Float else x
        if x.is_Rational:
            return Fraction(int(x.p), int(x.q))
        s = sp.simplify(x)
        return Fraction(int(s.p), int(s.q)) if s.is_Rational else s

    M = tuple(tuple(exact(x) for x in row) for row in X)
    m0 = []
    for p in values:
        v = sum((c for (k, _m, kind), c in p.items() if k == 0 and kind in ("exp", "cos")),
                sp.Integer(0))
        m0.append(exact(sp.Integer(0) if is_zero(v) else v))
    return M, tuple(m0)


def _unsupported(exc, shown) -> str:
    from .exppoly import SUPPORTED
    i = exc.index
    msg = f"basis[{i}]: {shown[i]} is not an exponential polynomial"
    detail = [f"at {exc.part}"] if exc.part is not None and exc.part != shown[i] else []
    if exc.reason:
        detail.append(exc.reason)
    if detail:
        msg += " (" + "; ".join(detail) + ")"
    return msg + f"; a basis must be closed under d/dtau exactly: {SUPPORTED}"


# ------------------------------------------------------------------ the numerical check
def sample_points(rho: int) -> np.ndarray:
    """Chebyshev points on [-1, 0]."""
    nsamp = max(4 * rho + 24, 40)
    return -0.5 * (1.0 + np.cos(np.pi * (np.arange(nsamp) + 0.5) / nsamp))


def check_reproduces(basis, values, taus) -> None:
    """The float (M, m(0)) reproduce the functions on [-1, 0] (a bug catcher: M is proved
    exactly; its rounding moves m(tau) by ~1e-16 |tau| |M| relative, far below 1e-8)."""
    if not np.all(np.isfinite(values)):
        raise KernelError("basis: a function is not finite on [-1, 0]")
    got = basis(taus)
    scale = np.max(np.abs(values), axis=0)
    err = np.max(np.abs(got - values), axis=0)
    tol = 1e-8 * scale + 1e-12 * float(np.max(scale))
    if not np.all(np.isfinite(got)) or np.any(err > tol):
        worst = float(np.max(err / np.maximum(scale, 1e-300)))
        raise KernelError("basis: m(tau) = expm(M tau) m(0) does not reproduce the functions "
                          f"on [-1, 0] (relative error {worst:.1e}); the basis is too badly "
                          "conditioned for float arithmetic")


def _legacy_message(shown):
    """The sampled test's message for functions outside the class (None if it finds none)."""
    import sympy as sp

    from .expressions import TAU
    taus = sample_points(len(shown))
    values = np.empty((taus.size, len(shown)))
    derivs = np.empty_like(values)
    for i, ex in enumerate(shown):
        with np.errstate(all="ignore"):
            try:
                values[:, i] = np.broadcast_to(np.asarray(
                    sp.lambdify(TAU, ex, "numpy")(taus), dtype=float), taus.shape)
                derivs[:, i] = np.broadcast_to(np.asarray(
                    sp.lambdify(TAU, sp.diff(ex, TAU), "numpy")(taus), dtype=float), taus.shape)
            except (TypeError, ValueError):
                values[:, i] = np.nan
    problem, i = _closure(values, derivs)
    if problem == "not finite":
        return "basis: a function is not finite on [-1, 0]"
    if problem == "vanishes":
        return f"basis[{i}]: {shown[i]} vanishes identically"
    if problem == "dependent":
        return f"basis: the functions {[str(e) for e in shown]} are linearly dependent"
    if problem == "not closed":
        return (f"basis: not closed under d/dtau: the derivative of basis[{i}] = {shown[i]}, "
                f"{sp.diff(shown[i], TAU)}, is not a linear combination of the basis "
                "functions; add the missing functions (e.g. cos with sin, lower powers of tau)")
    return None


def _closure(values, derivs):
    """The sampled test of earlier versions, kept only to word the refusal of a function
    outside the exponential polynomials: ``"not finite"``, ``"vanishes"`` / ``"not
    closed"`` (with an index), ``"dependent"``, or None."""
    if not (np.all(np.isfinite(values)) and np.all(np.isfinite(derivs))):
        return "not finite", None
    rho = values.shape[1]
    scale = np.max(np.abs(values), axis=0)
    for i in range(rho):
        if scale[i] == 0:
            return "vanishes", i
    sv = np.linalg.svd(values / scale, compute_uv=False)
    if sv[-1] < 1e-13 * sv[0]:
        return "dependent", None
    Mt, *_ = np.linalg.lstsq(values, derivs, rcond=None)
    resid = np.abs(values @ Mt - derivs)
    dscale = np.maximum(np.max(np.abs(derivs), axis=0), scale)
    for i in range(rho):
        if np.max(resid[:, i]) > 1e-7 * dscale[i]:
            return "not closed", i
    return None, None


def _from_simple_texts(cls, expressions, name):
    """``cls.from_expressions(expressions)`` when the texts take the numpy-free route of
    :func:`fast_exact`, else None (kept for callers of 0.2)."""
    if fast_exact(expressions) is None:
        return None
    return cls.from_expressions(expressions, name=name)
