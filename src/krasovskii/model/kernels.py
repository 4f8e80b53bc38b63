"""Kernels given as expressions: derive the basis m(tau) and the coefficients (Remark 11).

The paper writes the distributed term with kernels A3~(tau) = A3 (m(tau) (x) I_n) where
dm/dtau = M m (Assumption 1, eq 2), and remarks (Remark 11) that A3 and C3 follow from the
kernels "via direct observations" once m(tau) is known, e.g. (71) -> (72), (73).  This
module does that step automatically for the class of *exponential polynomials*: finite
sums of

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
3. For every mode (a, |b|) used, with largest power K, the basis receives
   tau^j e^{a tau}            (j = 0..K)                    when b = 0, and
   tau^j e^{a tau} sin(b tau), tau^j e^{a tau} cos(b tau)  (j = 0..K)    when b != 0.
   This is the **smallest** space closed under d/dtau that contains all the entries: the
   space spanned by an entry and all its derivatives is annihilated exactly by
   prod (D - a)^(K+1) (b = 0) and ((D - a)^2 + b^2)^(K+1) (b != 0), whose degrees are the
   counts above.  ``M`` is written down analytically (block diagonal, one block per mode).
4. The coefficients of each entry in that basis are read off the decomposition, and
   everything is verified numerically.

Order and scale of the derived basis
------------------------------------
Polynomials first (1, tau, tau^2, ...), then the other real exponentials tau^j e^{a tau}
(increasing |a|), then the oscillating modes by increasing frequency b and, inside a
mode, ``sin`` before ``cos`` for each power as in the paper's (70) and (72).  The
functions have unit leading coefficient by default, so the coefficient blocks A3_i are
literally the numbers written in the kernels.  Pass ``scale_on=r`` to divide each function
by its maximum modulus on [-r, 0] (rounded to 3 significant digits) instead; that plays the
role of the factor 10 of Remark 12.  A scaling never changes the model, only the
conditioning of the Gram matrix F^{-1}; for a fully conditioned basis at a known delay use
:meth:`krasovskii.basis.KernelBasis.orthonormalized` (Remark 12) or
:meth:`krasovskii.system.DelaySystem.with_basis`.

Note on Example 4.1: the kernel -5 cos(12 tau) gives the basis [sin 12 tau, cos 12 tau]
(rho = 2, as in the paper's Section 4.1 table, "rho = 2, our approach"); eq (70) uses
[1, sin 12 tau, cos 12 tau] (rho = 3), whose constant function is not needed.  Pass
``basis=`` to :func:`system_from_kernels` to use a chosen basis such as (70) instead.
For eq (71) the derived basis is [1, e^tau sin 20 tau, e^tau cos 20 tau] (rho = 3), which
is (72) without its factor 10.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
import sympy as sp

from .._validate import as_matrix, as_positive
from .basis import KernelBasis
from ..errors import DimensionError, KernelError, ValidationError
from .expressions import TAU, parse_expression

__all__ = ["derive_basis", "system_from_kernels", "project_onto_basis", "Projection",
           "SUPPORTED"]

SUPPORTED = ("sums of tau^k exp(a tau) cos(b tau) / sin(b tau) (constants, polynomials, "
             "exp, sin, cos, sinh, cosh and their products)")

_DROP = 1e-13          # a coefficient below _DROP x (sum of |contributions|) is rounding noise
_MODE_TOL = 1e-12      # exponents closer than this (relative) are the same mode
_SNAP_TOL = 1e-14      # exponent parts smaller than this (relative) are rounding: zero
_MAX_TERMS = 4096      # guard against expressions whose expansion explodes
_CHECK_R = 10.0        # kernels are checked on [-_CHECK_R, 0] (shortened if they overflow)
_CHECK_TOL = 1e-12     # relative accuracy demanded of the derived representation
_CHECK_POINTS = 201
# scipy's expm(M tau) loses up to ~2e-13 per unit of |lambda tau| (1e-14 per radian of a
# rotation, 2e-13 per unit of a growing exponential next to other blocks); the tolerance
# grows by _CHECK_TOL for every _CHECK_PHASE units
_CHECK_PHASE = 1.0


# ---------------------------------------------------------------------------- internals
class _Unsupported(Exception):
    """Raised inside the decomposition; turned into a KernelError naming the entry."""

    def __init__(self, part, reason=""):
        super().__init__(reason)
        self.part = part
        self.reason = reason


def _number(x) -> complex:
    """The value of a sympy number (no tau), as a finite complex."""
    if x.free_symbols:
        raise _Unsupported(x, f"unknown symbols {sorted(map(str, x.free_symbols))}")
    try:
        v = complex(sp.N(x, 20))
    except (TypeError, ValueError, OverflowError):
        raise _Unsupported(x, "not a finite number") from None
    if not (math.isfinite(v.real) and math.isfinite(v.imag)):
        raise _Unsupported(x, "not a finite number")
    return v


def _real_number(x) -> float:
    v = _number(x)
    if abs(v.imag) > 1e-14 * max(abs(v.real), 1e-300):
        raise _Unsupported(x, "complex numbers are not allowed")
    return v.real


class _Modes:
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


def _mul(p: dict, q: dict, modes: _Modes, part) -> dict:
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
        raise _Unsupported(part, f"its expansion has more than {_MAX_TERMS} terms")
    return _clean(out)


def _clean(p: dict) -> dict:
    return {key: (c, s) for key, (c, s) in p.items() if abs(c) > _DROP * s}


def _power(p: dict, n: int, modes: _Modes, part) -> dict:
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
        raise _Unsupported(arg, "the argument is not linear in tau")
    alpha = sp.expand(e - beta * TAU)
    if alpha.has(TAU):
        raise _Unsupported(arg, "the argument is not linear in tau")
    return _real_number(alpha), beta


def _decompose(expr, modes: _Modes) -> dict:
    """Exact decomposition of ``expr`` into terms c tau^k e^{lambda tau}."""
    if not expr.has(TAU):
        c = _real_number(expr)
        return _const(complex(c))
    if expr == TAU:
        return {(1, modes.zero): (1.0 + 0j, 1.0)}
    if expr.is_Add:
        out = {}
        for a in expr.args:
            out = _add(out, _decompose(a, modes))
        return _clean(out)
    if expr.is_Mul:
        out = _const(1.0)
        for a in expr.args:
            out = _mul(out, _decompose(a, modes), modes, expr)
            if not out:
                return {}
        return out
    if expr.is_Pow:
        base, ex = expr.args
        if ex.has(TAU):
            # c^(alpha + beta tau) = c^alpha e^{beta log(c) tau}, c > 0
            if base.has(TAU):
                raise _Unsupported(expr)
            c = _real_number(base)
            if c <= 0:
                raise _Unsupported(expr, "a power with a variable exponent needs a positive base")
            alpha, beta = _linear(ex)
            lam = modes.index(beta * sp.log(base), sp.Integer(0))
            v = c ** alpha
            return {(0, lam): (complex(v), abs(v))}
        nval = _real_number(ex)
        p = _decompose(base, modes)
        if nval == int(nval) and nval >= 0:
            return _power(p, int(nval), modes, expr)
        single = len(p) == 1 and next(iter(p))[0] == 0
        if single:
            (k, m), (c, s) = next(iter(p.items()))
            if nval == int(nval):  # (c e^{lambda tau})^(-n) = c^(-n) e^{-n lambda tau}
                return {(0, modes.scaled(m, ex)): (c ** nval, abs(c) ** nval)}
            if modes.items[m][1] == 0 and abs(c.imag) <= 1e-15 * abs(c) and c.real > 0:
                v = c.real ** nval
                return {(0, modes.scaled(m, ex)): (complex(v), v)}
        raise _Unsupported(expr)
    if isinstance(expr, sp.exp):
        alpha, beta = _linear(expr.args[0])
        v = math.exp(alpha)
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
        e1, e2 = math.exp(alpha) / 2, math.exp(-alpha) / 2
        sign = -1.0 if isinstance(expr, sp.sinh) else 1.0
        return _add({(0, up): (complex(e1), e1)}, {(0, dn): (complex(sign * e2), e2)})
    raise _Unsupported(expr)


@dataclass(frozen=True)
class _Fn:
    """One basis function tau^k e^{a tau} {1, sin(b tau), cos(b tau)}."""

    mode: int        # index into the real-mode list
    k: int
    kind: str        # "exp" (b = 0), "sin", "cos"


def _real_terms(p: dict, modes: _Modes, rmodes: list, name, expr) -> dict:
    """Recombine conjugate pairs: {(_Fn fields): (real coefficient, magnitude)}."""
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


def _fn_expr(a_sym, b_sym, k, kind):
    f = TAU ** k
    if a_sym != 0:
        f = f * sp.exp(a_sym * TAU)
    if kind == "sin":
        f = f * sp.sin(b_sym * TAU)
    elif kind == "cos":
        f = f * sp.cos(b_sym * TAU)
    return f


def _round_sig(x: float, digits: int = 3) -> float:
    if x == 0 or not math.isfinite(x):
        return 1.0
    e = math.floor(math.log10(abs(x)))
    return round(x, -e + digits - 1)


def _to_expr(entry, name):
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


def _unsupported_message(name, expr, exc: _Unsupported) -> str:
    msg = f"{name}: {expr} is not an exponential polynomial"
    detail = []
    if exc.part is not None and exc.part != expr:
        detail.append(f"at {exc.part}")
    if exc.reason:
        detail.append(exc.reason)
    if detail:
        msg += " (" + "; ".join(detail) + ")"
    return msg + f"; supported: {SUPPORTED}"


# ---------------------------------------------------------------------------- public API
#: the largest derived basis (the LMIs grow like rho^2 n^2 decision variables)
MAX_RHO = 120


def derive_basis(entries: Sequence, *, names: Optional[Sequence[str]] = None,
                 scale_on: Optional[float] = None, include_constant: bool = True):
    """The smallest basis m(tau), closed under d/dtau, spanning the given kernel entries
    (and, by default, the constant function).

    Implements Remark 11 of the paper for exponential polynomials: each entry is
    decomposed exactly into terms tau^k e^{a tau} cos(b tau), tau^k e^{a tau} sin(b tau);
    every mode (a, |b|) with largest power K contributes tau^j e^{a tau} (j <= K) when b = 0,
    or tau^j e^{a tau} sin(b tau), tau^j e^{a tau} cos(b tau) (j <= K) when b != 0.  No
    smaller space closed under d/dtau contains the entries (see the module notes).

    Parameters
    ----------
    entries : sequence of str, number or sympy.Expr
        The kernel entries, functions of ``tau``.  Strings go through the whitelist parser
        :func:`~krasovskii.expressions.parse_expression`.
    names : sequence of str, optional
        A name per entry for error messages (default ``entries[i]``).
    scale_on : float, optional
        If given (a delay r > 0), each function is divided by its maximum modulus on
        [-r, 0], rounded to 3 significant digits (cf. Remark 12).  Default: unit leading
        coefficients, so the coefficients are the numbers written in the entries.
    include_constant : bool
        Also span the constant function 1 (default).  The basis is not only the kernel's
        span: it shapes the functional (20) and the integral inequality (16), and a larger
        basis never makes the LMIs more conservative.  Without the constant, Example 4.1's
        kernel -5 cos(12 tau) gives [sin 12 tau, cos 12 tau] and the LMIs (49)+(52) are
        infeasible at every r; with it, [1, sin 12 tau, cos 12 tau] as in the paper's (70),
        and the LMIs are exact.  The paper's (70) and (72) both contain the constant.

    Returns
    -------
    basis : KernelBasis
        With ``M`` built analytically (block diagonal per mode), ``m0`` and the sympy
        ``expressions``.  Ordered polynomials first, then real exponentials, then the
        oscillating modes by frequency with sin before cos (as (70), (72)).  When every
        entry is identically zero the basis is the constant [1].
    coefficients : (len(entries), rho) ndarray
        ``entries[i](tau) == coefficients[i] @ basis(tau)``, read off the decomposition
        (not fitted) and verified numerically.

    Raises
    ------
    KernelError
        An entry is not an exponential polynomial (the message names it), or uses
        symbols other than ``tau``.
    ExpressionError
        A string entry is outside the expression grammar.

    Examples
    --------
    >>> basis, C = derive_basis(["-5*cos(12*tau)"])
    >>> basis.expressions
    (1, sin(12*tau), cos(12*tau))
    >>> C
    array([[ 0.,  0., -5.]])
    >>> derive_basis(["-5*cos(12*tau)"], include_constant=False)[0].expressions
    (sin(12*tau), cos(12*tau))
    """
    basis, C, _blocks = _derive(entries, names=names, scale_on=scale_on,
                                include_constant=include_constant)
    return basis, C


def _derive(entries, *, names=None, scale_on=None, include_constant=True):
    """:func:`derive_basis`, also returning the indices of each mode's functions."""
    if isinstance(entries, (str, bytes)) or not isinstance(entries, (Sequence, np.ndarray)):
        raise KernelError("entries: expected a list of expressions in tau")
    entries = list(entries)
    if names is None:
        names = [f"entries[{i}]" for i in range(len(entries))]
    if len(names) != len(entries):
        raise ValidationError("names: expected one name per entry")
    if include_constant:
        basis, C, blocks = _derive(entries + [sp.Integer(1)], names=list(names) + ["1"],
                                   scale_on=scale_on, include_constant=False)
        return basis, C[:-1], blocks
    if scale_on is not None:
        scale_on = as_positive(scale_on, "scale_on")
    exprs = [_to_expr(e, nm) for e, nm in zip(entries, names)]
    modes = _Modes()
    rmodes = []
    real = []
    for ex, nm in zip(exprs, names):
        free = ex.free_symbols - {TAU}
        if free:
            raise KernelError(f"{nm}: unknown symbols {sorted(map(str, free))} in {ex}; "
                              "kernels are functions of tau only")
        try:
            p = _decompose(ex, modes)
        except _Unsupported as exc:
            raise KernelError(_unsupported_message(nm, ex, exc)) from None
        real.append(_real_terms(p, modes, rmodes, nm, ex))

    # the largest power used per real mode
    kmax = {}
    for terms in real:
        for (rm, k, _kind) in terms:
            kmax[rm] = max(kmax.get(rm, -1), k)
    if not kmax:
        basis = KernelBasis.from_expressions(["1"], name="[1]")
        return basis, np.zeros((len(exprs), 1)), []

    def order(rm):
        a, b = rmodes[rm][:2]
        return (b != 0, b, a != 0, abs(a), a)

    fns = []
    for rm in sorted(kmax, key=order):
        kinds = ("exp",) if rmodes[rm][1] == 0 else ("sin", "cos")
        for k in range(kmax[rm] + 1):
            for kind in kinds:
                fns.append(_Fn(rm, k, kind))
    rho = len(fns)
    if rho > MAX_RHO:
        raise KernelError(f"the kernels need {rho} basis functions (more than {MAX_RHO}); "
                          "simplify the kernel or give a smaller basis and project onto it "
                          "(project_onto_basis)")
    index = {(f.mode, f.k, f.kind): i for i, f in enumerate(fns)}

    # d/dtau of tau^k e^{a tau} g(b tau):  k tau^{k-1} ... + a (same) + b (partner)
    M = np.zeros((rho, rho))
    m0 = np.zeros(rho)
    for i, f in enumerate(fns):
        a, b = rmodes[f.mode][:2]
        M[i, i] = a
        if f.k > 0:
            M[i, index[(f.mode, f.k - 1, f.kind)]] = f.k
        if f.kind == "sin":
            M[i, index[(f.mode, f.k, "cos")]] = b
        elif f.kind == "cos":
            M[i, index[(f.mode, f.k, "sin")]] = -b
        if f.k == 0 and f.kind in ("exp", "cos"):
            m0[i] = 1.0
    fexprs = [_fn_expr(rmodes[f.mode][2], rmodes[f.mode][3], f.k, f.kind) for f in fns]

    C = np.zeros((len(exprs), rho))
    for i, terms in enumerate(real):
        for key, (c, _s) in terms.items():
            C[i, index[key]] = c

    if scale_on is not None:
        taus = np.linspace(-scale_on, 0.0, 2001)
        w = np.ones(rho)
        for i, fe in enumerate(fexprs):
            vals = np.broadcast_to(sp.lambdify(TAU, fe, "numpy")(taus), taus.shape)
            mx = float(np.max(np.abs(vals)))
            if not math.isfinite(mx) or mx <= 0:
                raise KernelError(f"scale_on: basis function {fe} is not finite on [-{scale_on:g}, 0]")
            w[i] = _round_sig(mx)
        # m_i = f_i / w_i:  M -> W^{-1} M W, m0 -> m0 / w, coefficients -> C W
        M = (M * w[None, :]) / w[:, None]
        m0 = m0 / w
        C = C * w[None, :]
        fexprs = [sp.Float(1.0 / wi) * fe if wi != 1 else fe for wi, fe in zip(w, fexprs)]

    try:
        basis = KernelBasis(M=M, m0=m0, expressions=tuple(fexprs),
                            name="[" + ", ".join(map(str, fexprs)) + "]")
    except KernelError as exc:
        # the functions are independent by construction; KernelBasis's numerical test
        # (conditioning of the Krylov matrix) rejects large or widely spread bases
        raise KernelError(
            f"the kernels need the {rho} basis functions "
            f"[{', '.join(map(str, fexprs))}], which KernelBasis rejects as numerically "
            f"dependent ({exc}); simplify the kernels (fewer frequencies / lower powers of "
            "tau) or approximate them with project_onto_basis") from None
    _check_basis(basis)
    blocks = {}
    for i, f in enumerate(fns):
        blocks.setdefault(f.mode, []).append(i)
    return basis, C, list(blocks.values())


def _check_basis(basis: KernelBasis) -> None:
    """Cross-check the analytic (M, m0) against the expressions on [-1, 0]."""
    taus = np.linspace(-1.0, 0.0, 41)
    ref = np.column_stack([np.broadcast_to(np.asarray(sp.lambdify(TAU, e, "numpy")(taus), float),
                                           taus.shape) for e in basis.expressions])
    got = basis(taus)
    err = np.max(np.abs(got - ref), axis=0)
    scale = np.maximum(np.max(np.abs(ref), axis=0), 1e-300)
    if np.any(err > 1e-9 * scale):  # pragma: no cover - a bug, not a user error
        raise KernelError("derived basis: M, m(0) do not reproduce the functions "
                          f"(relative error {np.max(err / scale):.2e})")


def _coerce_kernel(value, field, rows, cols):
    """A nested list of entries -> list of (name, entry), checking the shape."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (str, int, float, sp.Basic)) and not isinstance(value, bool):
        value = [[value]]
    if not isinstance(value, (list, tuple)) or not value:
        raise DimensionError(f"{field}: expected a non-empty nested list (rows of entries), "
                             f"got {type(value).__name__}")
    if not all(isinstance(row, (list, tuple, np.ndarray)) for row in value):
        raise DimensionError(f"{field}: expected a nested list (rows of entries), got a flat "
                             "list; write [[...], [...]]")
    lengths = [len(row) for row in value]
    if len(set(lengths)) != 1:
        raise DimensionError(f"{field}: expected a rectangular matrix, got ragged rows of "
                             f"lengths {lengths}")
    shape = (len(value), lengths[0])
    want = (rows, cols)
    if any(w is not None and w != g for w, g in zip(want, shape)):
        fmt = "(" + ", ".join("?" if w is None else str(w) for w in want) + ")"
        raise DimensionError(f"{field}: expected shape {fmt}, got {shape}")
    out = []
    for i, row in enumerate(value):
        for j, e in enumerate(row):
            if isinstance(e, (bool, np.bool_)) or isinstance(e, (list, tuple, dict)):
                raise ValidationError(f"{field}[{i}][{j}]: expected an expression in tau, "
                                      f"got {e!r}")
            out.append((f"{field}[{i}][{j}]", e))
    return shape, out


def system_from_kernels(*, A3_tau=None, C3_tau=None, A1, A2=None, B1=None, B2=None,
                        C1=None, C2=None, D1=None, D2=None,
                        basis: Optional[KernelBasis] = None,
                        scale_on: Optional[float] = None, include_constant: bool = True):
    """A :class:`~krasovskii.system.DelaySystem` from kernels written as expressions.

    The distributed terms are given as the kernels themselves, A3~(tau) (n x n) and
    C3~(tau) (m x n), instead of a basis and coefficients.  One basis m(tau) covering every
    entry of both is derived (:func:`derive_basis`, Remark 11) and A3 = [A3_1 ... A3_rho],
    C3 likewise, are built so that A3~(tau) = A3 (m(tau) (x) I_n).

    Parameters
    ----------
    A3_tau : (n, n) nested list of str or number, optional
        The kernel of the state equation, e.g. ``[["-5*cos(12*tau)"]]`` (eq 69).
    C3_tau : (m, n) nested list of str or number, optional
        The kernel of the output equation.
    A1, A2, B1, B2, C1, C2, D1, D2 : array_like
        As in :class:`~krasovskii.system.DelaySystem`.
    basis : KernelBasis, optional
        Use this basis instead of deriving one; every entry must lie in its span exactly
        (e.g. eq (70) for Example 4.1).  For an approximation use
        :func:`project_onto_basis`.
    scale_on : float, optional
        Passed to :func:`derive_basis` (scale the derived functions on [-r, 0]).

    Returns
    -------
    DelaySystem

    Raises
    ------
    KernelError
        An entry is not an exponential polynomial or not in the span of ``basis``; the
        message names the entry, e.g. ``A3_tau[0][1]``.  Also raised if the derived
        representation fails the numerical check (relative 1e-12 on a grid of [-10, 0]).
    ExpressionError
        An entry is outside the expression grammar (nothing in it is ever executed).
    DimensionError
        A kernel is ragged, or its shape does not match A1 (n) or the output matrices (m).

    Notes
    -----
    On construction the derived kernels A3 (m(tau) (x) I_n), evaluated through
    m(tau) = expm(M tau) m(0), are compared with the parsed expressions evaluated directly
    on 201 points of [-10, 0] (shortened when a kernel would overflow there).  At each tau
    the error must be below tol(tau) times sum_i |c_i| ||m_B(i)(tau)||, the coefficients of
    the entry times the norms of the mode blocks their functions belong to (the scale of
    the rounding error of expm), with tol(tau) = 1e-12 (1 + |lambda|max |tau|): scipy's
    expm loses up to about 2e-13 per unit of |lambda tau| (e.g. 1.1e-12 for cos(12 tau) at
    tau = -10, 1.7e-12 for e^{-tau} at tau = -8.5 next to a rotation block).  On [-1, 0]
    and for the paper's kernels the error is about 1e-13.
    """
    from .system import DelaySystem

    A1m = as_matrix(A1, "A1")
    n = A1m.shape[0]
    if A1m.shape != (n, n) or n == 0:
        raise DimensionError(f"A1: expected a non-empty square matrix, got shape {A1m.shape}")
    m_other, m_from = None, None
    for fname, val in (("C1", C1), ("C2", C2), ("D1", D1), ("D2", D2)):
        if val is not None:
            m_other, m_from = as_matrix(val, fname, (None, None)).shape[0], fname
            break
    items = []
    a_shape = c_shape = None
    if A3_tau is not None:
        a_shape, a_items = _coerce_kernel(A3_tau, "A3_tau", n, n)
        items += a_items
    if C3_tau is not None:
        c_shape, c_items = _coerce_kernel(C3_tau, "C3_tau", None, n)
        if m_other is not None and c_shape[0] != m_other:
            raise DimensionError(f"C3_tau: expected {m_other} rows (as {m_from}), got "
                                 f"{c_shape[0]}")
        items += c_items
    mats = dict(A1=A1, A2=A2, B1=B1, B2=B2, C1=C1, C2=C2, D1=D1, D2=D2)
    if not items:
        return DelaySystem(**mats, basis=basis)

    names = [nm for nm, _ in items]
    exprs = [_to_expr(e, nm) for nm, e in items]
    if basis is not None and not isinstance(basis, KernelBasis):
        raise ValidationError(f"basis: expected a KernelBasis, got {type(basis).__name__}")
    # the derivation validates every entry (class, symbols); with basis= its exact
    # representation is re-expressed in the chosen basis
    own, C_own, blocks = _derive(exprs, names=names, scale_on=scale_on,
                                 include_constant=include_constant and basis is None)
    if basis is None:
        the_basis, C = own, C_own
    else:
        the_basis = basis
        C = _reexpress(own, C_own, basis, names, exprs)
    rho = the_basis.rho

    def build(shape, offset):
        rows, cols = shape
        X = np.zeros((rows, cols * rho))
        for i in range(rows):
            for j in range(cols):
                X[i, j::cols] = C[offset + i * cols + j]
        return X

    A3 = build(a_shape, 0) if a_shape else None
    C3 = build(c_shape, (a_shape[0] * a_shape[1]) if a_shape else 0) if c_shape else None
    system = DelaySystem(**mats, A3=A3, C3=C3, basis=the_basis)
    _verify(system, a_shape, c_shape, names, exprs, (own, C_own, blocks))
    return system


def _reexpress(own: KernelBasis, C_own, target: KernelBasis, names, exprs):
    """Coefficients in ``target`` of functions given as C_own @ own(tau); exact or raise."""
    # both bases are analytic: agreement on a small interval means agreement everywhere.
    taus = -0.5 * (1.0 + np.cos(np.pi * (np.arange(80) + 0.5) / 80))
    V = target(taus)                        # (80, rho_t)
    mo = own(taus)
    F = mo @ C_own.T                        # (80, entries)
    colscale = np.maximum(np.max(np.abs(V), axis=0), 1e-300)
    X, *_ = np.linalg.lstsq(V / colscale, F, rcond=None)
    X = X / colscale[:, None]
    resid = np.abs(V @ X - F)
    fscale = np.max(np.abs(mo) @ np.abs(C_own.T), axis=0)
    for i in range(F.shape[1]):
        if np.max(resid[:, i]) > 1e-9 * max(fscale[i], 1e-300):
            raise KernelError(
                f"{names[i]}: {exprs[i]} is not in the span of the basis {target.name or target}; "
                "omit basis= to derive one, or use project_onto_basis for an approximation")
    return _snap_small(X.T)


def _snap_small(C):
    out = np.array(C, dtype=float)
    scale = np.max(np.abs(out), axis=1, keepdims=True) if out.size else 1.0
    out[np.abs(out) <= 1e-12 * scale] = 0.0
    return out


def _check_range(basis: KernelBasis) -> float:
    """[-r, 0] on which to check the kernels: 10, or less if e^{a tau} would overflow."""
    a = np.abs(np.real(np.linalg.eigvals(basis.M)))
    amax = float(np.max(a)) if a.size else 0.0
    return _CHECK_R if amax * _CHECK_R <= 300 else 300.0 / amax


def _amplitudes(mv: np.ndarray, blocks) -> np.ndarray:
    """For every function, the 2-norm of its mode block (m_i for i in the block) at tau.

    expm(M tau) m(0) is accurate relative to the norm of each invariant block (one block
    per mode a + i b, all powers of tau, sin and cos together), not relative to the
    possibly vanishing value of one function: this is the scale of its rounding error.
    """
    amp = np.abs(mv).copy()
    for idx in blocks:
        amp[:, idx] = np.linalg.norm(mv[:, idx], axis=1)[:, None]
    return amp


def _verify(system, a_shape, c_shape, names, exprs, derived):
    own, C_own, blocks = derived
    r = min(_check_range(own), _check_range(system.basis))
    taus = np.linspace(-r, 0.0, _CHECK_POINTS)
    # the scale of each entry: sum of |coefficient| x (norm of the function's mode block)
    mv = system.basis(taus)                                         # (k, rho)
    mv_own = mv if own is system.basis else own(taus)
    env = _amplitudes(mv_own, blocks) @ np.abs(C_own.T)             # (k, entries)
    lam = np.max(np.abs(np.linalg.eigvals(system.basis.M)))
    tol = _CHECK_TOL * (1.0 + lam * np.abs(taus) / _CHECK_PHASE)    # (k,)
    with np.errstate(all="ignore"):
        funcs = sp.lambdify(TAU, list(exprs), "numpy")
        vals = funcs(taus)
    ref = np.column_stack([np.broadcast_to(np.asarray(v, dtype=float), taus.shape)
                           for v in vals])
    # A3 (m(tau) (x) I_n), entry (i, j) = sum_l m_l(tau) A3[i, l n + j]  (as A3_tilde)
    n, rho = system.n, system.rho
    got = []
    for shape, X in ((a_shape, system.A3), (c_shape, system.C3)):
        if shape:
            blocks = X.reshape(X.shape[0], rho, n)
            got.append(np.einsum("kl,ilj->kij", mv, blocks).reshape(len(taus), -1))
    got = np.concatenate(got, axis=1)
    scale = np.maximum(env, np.abs(ref))
    err = np.abs(got - ref)
    bad = ~(err <= tol[:, None] * scale + 1e-300)
    if np.any(bad):
        k, i = np.argwhere(bad)[0]
        rel = float(err[k, i] / max(scale[k, i], 1e-300))
        raise KernelError(
            f"{names[i]}: the representation A3 (m(tau) (x) I_n) of {exprs[i]} does not "
            f"reproduce it (relative error {rel:.2e} at tau = {taus[k]:.4g}, tolerance "
            f"{tol[k]:.2g}); the basis is numerically ill-conditioned on [-{r:g}, 0]")


@dataclass(frozen=True)
class Projection:
    """The least-squares projection of kernel entries onto a basis on [-r, 0].

    Attributes
    ----------
    coefficients : (entries, rho) ndarray
        ``f_i(tau) ~ coefficients[i] @ basis(tau)``.
    l2_error : (entries,) ndarray
        ||f_i - projection||_{L2(-r, 0)} (the exact error of the best approximation, up to
        quadrature accuracy).
    relative_error : (entries,) ndarray
        l2_error / ||f_i||_{L2(-r, 0)} (0 where f_i = 0).
    basis : KernelBasis
    r : float
    """

    coefficients: np.ndarray
    l2_error: np.ndarray
    relative_error: np.ndarray
    basis: KernelBasis
    r: float

    def __str__(self):
        lines = [f"projection onto {self.basis.name or self.basis!r} on [-{self.r:g}, 0]:"]
        for i, (e, rel) in enumerate(zip(self.l2_error, self.relative_error)):
            lines.append(f"  entry {i}: L2 error {e:.3e} (relative {rel:.3e})")
        return "\n".join(lines)


def project_onto_basis(entries: Sequence, basis: KernelBasis, r: float, *,
                       names: Optional[Sequence[str]] = None) -> Projection:
    """Best L2(-r, 0) approximation of kernel entries in the span of ``basis``.

    For kernels outside the exponential-polynomial class (or to use a smaller basis than
    Remark 11 would derive), the coefficients c_i = F int_{-r}^0 m(tau) f_i(tau) dtau,
    with F^{-1} the Gram matrix of eq (15), give the closest element of span m; the
    returned L2 error is exact for that approximation up to the quadrature (composite
    Gauss-Legendre, refined until two levels agree to 1e-12).

    Parameters
    ----------
    entries : sequence of str, number or sympy.Expr
        Functions of ``tau`` finite on [-r, 0] (any expression of the grammar).
    basis : KernelBasis
    r : float
        The delay: the window is [-r, 0].
    names : sequence of str, optional
        For error messages.

    Returns
    -------
    Projection
    """
    r = as_positive(r, "r")
    if not isinstance(basis, KernelBasis):
        raise ValidationError(f"basis: expected a KernelBasis, got {type(basis).__name__}")
    if isinstance(entries, (str, bytes)) or not isinstance(entries, (Sequence, np.ndarray)):
        raise KernelError("entries: expected a list of expressions in tau")
    entries = list(entries)
    names = list(names) if names is not None else [f"entries[{i}]" for i in range(len(entries))]
    exprs = [_to_expr(e, nm) for e, nm in zip(entries, names)]
    for ex, nm in zip(exprs, names):
        free = ex.free_symbols - {TAU}
        if free:
            raise KernelError(f"{nm}: unknown symbols {sorted(map(str, free))} in {ex}")
    funcs = [sp.lambdify(TAU, ex, "numpy") for ex in exprs]
    xg, wg = np.polynomial.legendre.leggauss(16)

    def moments(panels):
        edges = np.linspace(-r, 0.0, panels + 1)
        h = np.diff(edges) / 2
        taus = ((edges[:-1] + h)[:, None] + h[:, None] * xg[None, :]).ravel()
        w = (h[:, None] * wg[None, :]).ravel()
        mv = basis(taus)
        with np.errstate(all="ignore"):
            F = np.column_stack([np.broadcast_to(np.asarray(f(taus), dtype=float), taus.shape)
                                 for f in funcs]) if funcs else np.zeros((len(taus), 0))
        if not np.all(np.isfinite(F)):
            bad = int(np.argwhere(~np.all(np.isfinite(F), axis=0))[0][0])
            raise KernelError(f"{names[bad]}: {exprs[bad]} is not finite on [-{r:g}, 0]")
        return (mv * w[:, None]).T @ F, (F * F * w[:, None]).sum(axis=0), (mv, F, w)

    panels = 16
    b, ff, _ = moments(panels)
    for _ in range(8):
        panels *= 2
        b2, ff2, nodes = moments(panels)
        done = (np.all(np.abs(b2 - b) <= 1e-12 * (np.abs(b2) + np.sqrt(ff2 + 1e-300)))
                and np.all(np.abs(ff2 - ff) <= 1e-12 * ff2 + 1e-300))
        b, ff = b2, ff2
        if done:
            break
    G = basis.gram(r)
    coef = np.linalg.solve(G, b).T                      # (entries, rho)
    # the error from the residual itself (ff - b.c would cancel catastrophically)
    mv, F, w = nodes
    resid = F - mv @ coef.T
    err = np.sqrt((resid * resid * w[:, None]).sum(axis=0))
    norm = np.sqrt(ff)
    rel = np.where(norm > 0, err / np.where(norm > 0, norm, 1.0), 0.0)
    return Projection(coefficients=coef, l2_error=err, relative_error=rel, basis=basis, r=r)
