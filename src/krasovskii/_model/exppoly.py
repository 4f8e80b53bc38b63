"""Exponential polynomials: their algebra and the exact decomposition of an expression.

Remark 11 of the paper derives the coefficients of a kernel once its basis m(tau) is known
(see :mod:`krasovskii._model.kernels`); the basis can be derived automatically for the class
of *exponential polynomials*: finite sums of

    c tau^k e^{a tau} cos(b tau)   and   c tau^k e^{a tau} sin(b tau)

(k >= 0 an integer, a, b real).  This covers constants, polynomials, exp, sin, cos, sinh,
cosh and any sums, products and non-negative integer powers of these.  It is exactly the
class of functions that lie in a finite-dimensional space closed under d/dtau, i.e. the
class Assumption 1 can represent without approximation.

How it works
------------
1. Every entry is parsed with the whitelist parser
   :func:`krasovskii.expressions.parse_expression` (never ``eval`` / ``sympify``).
2. The sympy tree is decomposed *exactly* (no sampling, no least squares) into terms
   c tau^k e^{lambda tau}, lambda = a + i b, by structural recursion: sin, cos, sinh, cosh
   of a linear argument are written with exponentials, products are expanded term by term,
   integer powers by repeated multiplication.  Each term's exponent lambda is kept as an
   exact sympy number (so ``sin(pi*tau)`` stays ``sin(pi*tau)``); coefficients are
   complex floats.  Complex-conjugate pairs are then recombined into real cos / sin terms.

The basis built from these modes (steps 3 and 4) is :mod:`krasovskii._model.derived_basis`.
Float coefficients and rates merged within 1e-12 are right for kernels (data: a rounding
is a rounding) but not for deciding that a *given* basis is closed, where a term of size
1e-18 is another function: that is :mod:`krasovskii._model.exact_modes` (exact
coefficients, rates compared exactly).
"""

from __future__ import annotations

import math

import numpy as np
import sympy as sp

from .._errors import KernelError
from .expressions import TAU, parse_expression

SUPPORTED = ("sums of tau^k exp(a tau) cos(b tau) / sin(b tau) (constants, polynomials, "
             "exp, sin, cos, sinh, cosh and their products)")

_DROP = 1e-13          # a coefficient below _DROP x (sum of |contributions|) is rounding noise
_MODE_TOL = 1e-12      # exponents closer than this (relative) are the same mode
_SNAP_TOL = 1e-14      # exponent parts smaller than this (relative) are rounding: zero
_MAX_TERMS = 4096      # guard against expressions whose expansion explodes

__all__ = ["SUPPORTED"]


# ---------------------------------------------------------------------------- internals
class Unsupported(Exception):
    """Raised inside the decomposition; turned into a KernelError naming the entry."""

    def __init__(self, part, reason=""):
        super().__init__(reason)
        self.part = part
        self.reason = reason


def _number(x) -> complex:
    """The value of a sympy number (no tau), as a finite complex."""
    if x.free_symbols:
        raise Unsupported(x, f"unknown symbols {sorted(map(str, x.free_symbols))}")
    try:
        v = complex(sp.N(x, 20))
    except (TypeError, ValueError, OverflowError):
        raise Unsupported(x, "not a finite number") from None
    if not (math.isfinite(v.real) and math.isfinite(v.imag)):
        raise Unsupported(x, "not a finite number")
    return v


def _exp(x: float, part) -> float:
    """math.exp, or Unsupported if the value does not fit a float."""
    try:
        return math.exp(x)
    except OverflowError:
        raise Unsupported(part, f"exp({x:g}) overflows a float") from None


def _pow(c, e, part):
    """c ** e for floats / complex numbers, or Unsupported if it does not fit a float."""
    try:
        v = c ** e
    except (OverflowError, ZeroDivisionError):
        raise Unsupported(part, "not a finite number") from None
    v = complex(v)
    if not (math.isfinite(v.real) and math.isfinite(v.imag)):
        raise Unsupported(part, "not a finite number")
    return v


def _real_number(x) -> float:
    v = _number(x)
    if abs(v.imag) > 1e-14 * max(abs(v.real), 1e-300):
        raise Unsupported(x, "complex numbers are not allowed")
    return v.real


class Modes:
    """Registry of exponents lambda = a + i b (exact sympy a, b; clustered numerically)."""

    def __init__(self):
        self.items = []          # (a_float, b_float, a_sym, b_sym)
        self._sum = {}
        self.zero = self.index(sp.Integer(0), sp.Integer(0))

    def index(self, a_sym, b_sym) -> int:
        a, b = _real_number(a_sym), _real_number(b_sym)
        # exponents that cancel up to rounding (0.1 + 0.2 - 0.3) are exactly zero
        if abs(b) <= _SNAP_TOL * max(1.0, abs(a)):
            b, b_sym = 0.0, sp.Integer(0)
        if abs(a) <= _SNAP_TOL * max(1.0, abs(b)):
            a, a_sym = 0.0, sp.Integer(0)
        for i, (ai, bi, _, _) in enumerate(self.items):
            if (abs(ai - a) <= _MODE_TOL * max(1.0, abs(a))
                    and abs(bi - b) <= _MODE_TOL * max(1.0, abs(b))):
                return i
        self.items.append((a, b, a_sym, b_sym))
        return len(self.items) - 1

    def add(self, i, j) -> int:
        key = (min(i, j), max(i, j))
        if key not in self._sum:
            ai, bi = self.items[i][2:]
            aj, bj = self.items[j][2:]
            self._sum[key] = self.index(ai + aj, bi + bj)
        return self._sum[key]

    def scaled(self, i, factor) -> int:
        a, b = self.items[i][2:]
        return self.index(a * factor, b * factor)


# A decomposition is a dict {(k, mode): (coefficient, magnitude)} meaning
# sum coefficient * tau^k * exp(lambda_mode * tau); "magnitude" is the sum of the moduli of
# everything that was added into the coefficient (the scale of its rounding error).

def _const(c: complex) -> dict:
    return {} if c == 0 else {(0, 0): (c, abs(c))}


def _add(p: dict, q: dict) -> dict:
    out = dict(p)
    for key, (c, s) in q.items():
        if key in out:
            c0, s0 = out[key]
            out[key] = (c0 + c, s0 + s)
        else:
            out[key] = (c, s)
    return out


def _mul(p: dict, q: dict, modes: Modes, part) -> dict:
    out = {}
    for (k1, m1), (c1, s1) in p.items():
        for (k2, m2), (c2, s2) in q.items():
            key = (k1 + k2, modes.add(m1, m2))
            if key in out:
                c0, s0 = out[key]
                out[key] = (c0 + c1 * c2, s0 + s1 * s2)
            else:
                out[key] = (c1 * c2, s1 * s2)
    if len(out) > _MAX_TERMS:
        raise Unsupported(part, f"its expansion has more than {_MAX_TERMS} terms")
    return _clean(out, part)


def _clean(p: dict, part=None) -> dict:
    for c, s in p.values():
        if not (math.isfinite(s) and math.isfinite(c.real) and math.isfinite(c.imag)):
            raise Unsupported(part, "a coefficient overflows a float")
    return {key: (c, s) for key, (c, s) in p.items() if abs(c) > _DROP * s}


def _power(p: dict, n: int, modes: Modes, part) -> dict:
    result = _const(1.0)
    base = p
    while n:
        if n & 1:
            result = _mul(result, base, modes, part)
        n >>= 1
        if n:
            base = _mul(base, base, modes, part)
    return result


def _linear(arg):
    """arg = alpha + beta tau with real numbers alpha, beta; returns (alpha float, beta sym)."""
    e = sp.expand(arg)
    beta = sp.diff(e, TAU)
    if beta.has(TAU):
        raise Unsupported(arg, "the argument is not linear in tau")
    alpha = sp.expand(e - beta * TAU)
    if alpha.has(TAU):
        raise Unsupported(arg, "the argument is not linear in tau")
    return _real_number(alpha), beta


def decompose(expr, modes: Modes) -> dict:
    """Exact decomposition of ``expr`` into terms c tau^k e^{lambda tau}."""
    if not expr.has(TAU):
        c = _real_number(expr)
        return _const(complex(c))
    if expr == TAU:
        return {(1, modes.zero): (1.0 + 0j, 1.0)}
    if expr.is_Add:
        out = {}
        for a in expr.args:
            out = _add(out, decompose(a, modes))
        return _clean(out, expr)
    if expr.is_Mul:
        out = _const(1.0)
        for a in expr.args:
            out = _mul(out, decompose(a, modes), modes, expr)
            if not out:
                return {}
        return out
    if expr.is_Pow:
        base, ex = expr.args
        if ex.has(TAU):
            # c^(alpha + beta tau) = c^alpha e^{beta log(c) tau}, c > 0
            if base.has(TAU):
                raise Unsupported(expr)
            c = _real_number(base)
            if c <= 0:
                raise Unsupported(expr, "a power with a variable exponent needs a positive base")
            alpha, beta = _linear(ex)
            lam = modes.index(beta * sp.log(base), sp.Integer(0))
            v = _pow(c, alpha, expr).real
            return {(0, lam): (complex(v), abs(v))}
        nval = _real_number(ex)
        p = decompose(base, modes)
        if nval == int(nval) and nval >= 0:
            return _power(p, int(nval), modes, expr)
        single = len(p) == 1 and next(iter(p))[0] == 0
        if single:
            (k, m), (c, s) = next(iter(p.items()))
            if nval == int(nval):  # (c e^{lambda tau})^(-n) = c^(-n) e^{-n lambda tau}
                return {(0, modes.scaled(m, ex)): (_pow(c, nval, expr),
                                                   _pow(abs(c), nval, expr).real)}
            if modes.items[m][1] == 0 and abs(c.imag) <= 1e-15 * abs(c) and c.real > 0:
                v = _pow(c.real, nval, expr).real
                return {(0, modes.scaled(m, ex)): (complex(v), v)}
        raise Unsupported(expr)
    if isinstance(expr, sp.exp):
        alpha, beta = _linear(expr.args[0])
        v = _exp(alpha, expr)
        return {(0, modes.index(beta, sp.Integer(0))): (complex(v), v)}
    if isinstance(expr, (sp.sin, sp.cos)):
        alpha, beta = _linear(expr.args[0])
        up, dn = modes.index(sp.Integer(0), beta), modes.index(sp.Integer(0), -beta)
        e1, e2 = complex(math.cos(alpha), math.sin(alpha)), complex(math.cos(alpha), -math.sin(alpha))
        if isinstance(expr, sp.sin):   # (e^{i x} - e^{-i x}) / 2i
            return _add({(0, up): (e1 / 2j, 0.5)}, {(0, dn): (-e2 / 2j, 0.5)})
        return _add({(0, up): (e1 / 2, 0.5)}, {(0, dn): (e2 / 2, 0.5)})
    if isinstance(expr, (sp.sinh, sp.cosh)):
        alpha, beta = _linear(expr.args[0])
        up, dn = modes.index(beta, sp.Integer(0)), modes.index(-beta, sp.Integer(0))
        e1, e2 = _exp(alpha, expr) / 2, _exp(-alpha, expr) / 2
        sign = -1.0 if isinstance(expr, sp.sinh) else 1.0
        return _add({(0, up): (complex(e1), e1)}, {(0, dn): (complex(sign * e2), e2)})
    raise Unsupported(expr)


def real_terms(p: dict, modes: Modes, rmodes: list, name, expr) -> dict:
    """Recombine conjugate pairs: {(_Fn fields): (real coefficient, magnitude)}.

    The keys (real mode, k, kind) are the fields of :class:`krasovskii._model.derived_basis._Fn`.
    """
    groups = {}
    for (k, m), (c, s) in p.items():
        a, b, a_sym, b_sym = modes.items[m]
        key_r = _real_mode(rmodes, a, abs(b), a_sym, b_sym)
        g = groups.setdefault((k, key_r), [0j, 0.0, 0j, 0.0])
        if b < 0:
            g[2] += c
            g[3] += s
        else:
            g[0] += c
            g[1] += s
    out = {}
    for (k, rm), (cp, sp_, cm, sm) in groups.items():
        b = rmodes[rm][1]
        if b == 0:
            if abs(cp.imag) > 1e-10 * sp_ + 1e-300:
                raise KernelError(f"{name}: {expr} is not real-valued")
            out[(rm, k, "exp")] = (cp.real, sp_)
        else:
            scale = sp_ + sm
            if (abs((cp + cm).imag) > 1e-10 * scale or abs((cp - cm).real) > 1e-10 * scale):
                raise KernelError(f"{name}: {expr} is not real-valued")
            out[(rm, k, "cos")] = ((cp + cm).real, scale)
            out[(rm, k, "sin")] = (-(cp - cm).imag, scale)
    return {key: v for key, v in out.items() if abs(v[0]) > _DROP * v[1]}


def _real_mode(rmodes, a, b, a_sym, b_sym) -> int:
    for i, (ai, bi, _, _) in enumerate(rmodes):
        if (abs(ai - a) <= _MODE_TOL * max(1.0, abs(a))
                and abs(bi - b) <= _MODE_TOL * max(1.0, abs(b))):
            return i
    if b_sym.is_number and _real_number(b_sym) < 0:
        b_sym = -b_sym
    rmodes.append((a, b, a_sym, b_sym))
    return len(rmodes) - 1


def to_expr(entry, name):
    if isinstance(entry, sp.Basic):
        ex = entry
        # a plain Symbol("tau") (not real) is the same variable to the user
        subs = {s: TAU for s in ex.free_symbols if s.name == "tau" and s != TAU}
        if subs:
            ex = ex.subs(subs)
        return ex
    if isinstance(entry, (np.integer, np.floating)):
        entry = entry.item()
    return parse_expression(entry, name=name)


def unsupported_message(name, expr, exc: Unsupported) -> str:
    msg = f"{name}: {expr} is not an exponential polynomial"
    detail = []
    if exc.part is not None and exc.part != expr:
        detail.append(f"at {exc.part}")
    if exc.reason:
        detail.append(exc.reason)
    if detail:
        msg += " (" + "; ".join(detail) + ")"
    return msg + f"; supported: {SUPPORTED}"

