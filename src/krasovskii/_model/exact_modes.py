"""Exact coordinates of exponential polynomials, and M of eq (2) proved, not fitted.

An exponential polynomial is a finite sum of c tau^k e^{lambda tau} (k >= 0, lambda = a + i b).
These functions are linearly independent for distinct pairs (k, lambda), so two
exponential polynomials are equal exactly when their coefficients are, and d/dtau acts on
the coefficients exactly:

    d/dtau (c tau^k e^{lambda tau}) = c k tau^(k-1) e^{lambda tau} + c lambda tau^k e^{lambda tau}.

This module decomposes an expression of the grammar (:mod:`~krasovskii._model.expressions`,
its decimals read as the rationals they spell) into such terms with **exact** sympy
coefficients and rates (rationals, ``pi``, ``exp(1)``, ``log(2)``, ...), the exact
counterpart of :func:`~krasovskii._model.exppoly.decompose` (which keeps float
coefficients and merges rates within 1e-12, right for kernels, where a rounding is a
rounding, wrong for a closure test, where a hidden term of size 1e-18 is a different
function).  :func:`solve_in_span` then solves ``target_i = sum_j X_ij f_j`` exactly in
these coordinates (Gauss-Jordan elimination in exact arithmetic): it is how
:meth:`~krasovskii._model.basis.KernelBasis.from_expressions` proves a basis closed under
d/dtau (``target_i = f_i'``, X = M) and how the proofs read kernel coefficients exactly.

Deciding that an exact number is zero: a rational (Gaussian) number is decided by
arithmetic; any other number is nonzero if its value at 50 digits is above 1e-40, zero if
``sympy.simplify`` makes it 0, and otherwise undecided (the basis is then refused with that
reason: never accepted on a guess).
"""

from __future__ import annotations

import sympy as sp

from .expressions import TAU

__all__ = ["Undecided", "Unsupported", "exact_terms", "solve_in_span", "term_text",
           "exact_float", "is_zero"]

_MAX_TERMS = 4096


class Undecided(Exception):
    """A decision (is this number zero? are these rates equal?) sympy cannot make."""


class Unsupported(Exception):
    """The expression is not an exponential polynomial (``part``: where, ``reason``)."""

    def __init__(self, part, reason=""):
        super().__init__(reason)
        self.part = part
        self.reason = reason


# ------------------------------------------------------------------ exact numbers
def _gaussian_rational(x) -> bool:
    """``x`` (expanded) is p + q i with rationals p, q (decided by its form alone)."""
    for t in sp.Add.make_args(x):
        c, rest = t.as_coeff_Mul()
        if not (c.is_Rational and (rest == 1 or rest == sp.I)):
            return False
    return True


def is_zero(x) -> bool:
    """Whether the exact number ``x`` is zero (raises :class:`Undecided` if sympy cannot
    tell)."""
    x = sp.expand(x)
    if x == 0:
        return True
    if x.is_Rational or _gaussian_rational(x):
        return False
    if x.is_Mul and all(a.is_Atom for a in x.args):  # 2*pi/3, I*log(2)...: a product of
        return False                                  # nonzero atoms (x != 0 after expand)
    if abs(sp.N(x, 50)) > sp.Float("1e-40"):
        return False
    s = sp.simplify(x)
    if s == 0:
        return True
    if abs(sp.N(s, 120)) > sp.Float("1e-100"):
        return False
    raise Undecided(f"cannot decide whether {s} is zero")


def _norm(x):
    x = sp.expand(x)
    if not (x.is_Rational or _gaussian_rational(x)) and is_zero(x):
        return sp.Integer(0)
    return x


def _real_const(x, part):
    """``x`` (no tau) as an exact real number, or Unsupported."""
    if x.free_symbols:
        raise Unsupported(x, f"unknown symbols {sorted(map(str, x.free_symbols))}")
    if x.is_real is True:
        return x
    if x.is_real is False:
        raise Unsupported(part, "complex numbers are not allowed")
    if x.is_number and is_zero(sp.im(x)):
        return sp.re(x)
    raise Unsupported(part, f"cannot decide that {x} is real")


def _parts(x):
    """(re, im) of an expanded exact number whose imaginary unit appears explicitly."""
    x = sp.expand(x)
    re, im = [], []
    for t in sp.Add.make_args(x):
        c, rest = t.as_independent(sp.I, as_Add=False)
        if rest == 1:
            re.append(t)
        elif rest == sp.I:
            im.append(c)
        else:  # I**k, left by expand only in odd forms; fall back
            r, i = t.as_real_imag()
            re.append(r)
            im.append(i)
    return sp.Add(*re), sp.Add(*im)


def exact_float(x) -> float:
    """The float nearest to the exact real number ``x`` (via 40 digits)."""
    if x.is_Rational:
        return int(x.p) / int(x.q)
    return float(sp.N(x, 40))


# ------------------------------------------------------------------ the modes
class _Rates:
    """The distinct rates lambda = a + i b (exact), compared exactly."""

    def __init__(self):
        self.items = []  # (a, b)

    def index(self, a, b) -> int:
        a, b = sp.expand(a), sp.expand(b)
        for i, (ai, bi) in enumerate(self.items):
            if _same(ai, a) and _same(bi, b):
                return i
        self.items.append((a, b))
        return len(self.items) - 1


def _same(x, y) -> bool:
    if x.is_Rational and y.is_Rational:
        return x == y
    return is_zero(x - y)


class _Decomposer:
    """Structural recursion over the sympy tree, with exact coefficients."""

    def __init__(self):
        self.rates = _Rates()
        self.zero = self.rates.index(sp.Integer(0), sp.Integer(0))

    # a decomposition: {(k, rate index): exact complex coefficient}
    def const(self, c):
        return {} if c == 0 else {(0, self.zero): c}

    @staticmethod
    def add(p, q):
        out = dict(p)
        for key, c in q.items():
            out[key] = out[key] + c if key in out else c
        return out

    @staticmethod
    def clean(p):
        out = {}
        for key, c in p.items():
            c = _norm(c)
            if c != 0:
                out[key] = c
        return out

    def mul(self, p, q, part):
        out = {}
        for (k1, m1), c1 in p.items():
            for (k2, m2), c2 in q.items():
                a1, b1 = self.rates.items[m1]
                a2, b2 = self.rates.items[m2]
                key = (k1 + k2, self.rates.index(a1 + a2, b1 + b2))
                out[key] = out[key] + c1 * c2 if key in out else c1 * c2
        if len(out) > _MAX_TERMS:
            raise Unsupported(part, f"its expansion has more than {_MAX_TERMS} terms")
        return self.clean(out)

    def power(self, p, n, part):
        result, base = self.const(sp.Integer(1)), p
        while n:
            if n & 1:
                result = self.mul(result, base, part)
            n >>= 1
            if n:
                base = self.mul(base, base, part)
        return result

    @staticmethod
    def linear(arg):
        e = sp.expand(arg)
        beta = sp.diff(e, TAU)
        if beta.has(TAU):
            raise Unsupported(arg, "the argument is not linear in tau")
        alpha = sp.expand(e - beta * TAU)
        if alpha.has(TAU):
            raise Unsupported(arg, "the argument is not linear in tau")
        return _real_const(alpha, arg), _real_const(beta, arg)

    def __call__(self, expr):
        if not expr.has(TAU):
            return self.const(_real_const(expr, expr))
        if expr == TAU:
            return {(1, self.zero): sp.Integer(1)}
        if expr.is_Add:
            out = {}
            for a in expr.args:
                out = self.add(out, self(a))
            return self.clean(out)
        if expr.is_Mul:
            out = self.const(sp.Integer(1))
            for a in expr.args:
                out = self.mul(out, self(a), expr)
                if not out:
                    return {}
            return out
        if expr.is_Pow:
            return self._pow(expr)
        if isinstance(expr, sp.exp):
            alpha, beta = self.linear(expr.args[0])
            return {(0, self.rates.index(beta, sp.Integer(0))): sp.exp(alpha)}
        if isinstance(expr, (sp.sin, sp.cos)):
            alpha, beta = self.linear(expr.args[0])
            up = self.rates.index(sp.Integer(0), beta)
            dn = self.rates.index(sp.Integer(0), -beta)
            e1 = sp.cos(alpha) + sp.I * sp.sin(alpha)
            e2 = sp.cos(alpha) - sp.I * sp.sin(alpha)
            if isinstance(expr, sp.sin):  # (e^{ix} - e^{-ix}) / 2i
                return self.clean(self.add({(0, up): -sp.I * e1 / 2}, {(0, dn): sp.I * e2 / 2}))
            return self.clean(self.add({(0, up): e1 / 2}, {(0, dn): e2 / 2}))
        if isinstance(expr, (sp.sinh, sp.cosh)):
            alpha, beta = self.linear(expr.args[0])
            up = self.rates.index(beta, sp.Integer(0))
            dn = self.rates.index(-beta, sp.Integer(0))
            sign = -1 if isinstance(expr, sp.sinh) else 1
            return self.clean(self.add({(0, up): sp.exp(alpha) / 2},
                                       {(0, dn): sign * sp.exp(-alpha) / 2}))
        raise Unsupported(expr)

    def _pow(self, expr):
        base, ex = expr.args
        if ex.has(TAU):  # c^(alpha + beta tau) = c^alpha e^{beta log(c) tau}, c > 0
            if base.has(TAU):
                raise Unsupported(expr)
            c = _real_const(base, expr)
            if not c.is_positive:
                raise Unsupported(expr, "a power with a variable exponent needs a positive base")
            alpha, beta = self.linear(ex)
            return {(0, self.rates.index(beta * sp.log(c), sp.Integer(0))): c ** alpha}
        n = _real_const(ex, expr)
        p = self(base)
        if n.is_Integer and n >= 0:
            return self.power(p, int(n), expr)
        if len(p) == 1:
            (k, m), c = next(iter(p.items()))
            a, b = self.rates.items[m]
            if k == 0 and n.is_Integer:  # (c e^{lambda tau})^(-n)
                return {(0, self.rates.index(a * n, b * n)): c ** n}
            if k == 0 and b == 0 and c.is_positive:
                return {(0, self.rates.index(a * n, sp.Integer(0))): c ** n}
        raise Unsupported(expr)


# ------------------------------------------------------------------ public helpers
def exact_terms(exprs):
    """The exact real coordinates of ``exprs`` and of their derivatives.

    Returns ``(values, derivatives, rates)``: ``values[i]`` is ``{(k, rate, kind): c}``
    meaning sum c tau^k e^{a tau} g(b tau), ``g = 1`` (kind ``"exp"``, b = 0), ``cos`` or
    ``sin`` (b > 0), with exact real sympy coefficients c; ``derivatives[i]`` the same for
    d/dtau of entry i, computed on the terms; ``rates[j]`` the exact (a, b) of a rate.
    Raises :class:`Unsupported` (with ``.index`` set to the entry), :class:`Undecided`
    or ``ValueError`` (an entry that is not real-valued, with ``.index``).
    """
    dec = _Decomposer()
    values, derivs = [], []
    for i, ex in enumerate(exprs):
        try:
            p = dec(sp.sympify(ex))
            d = _derivative(p, dec.rates.items)
            values.append(_real(p, dec.rates))
            derivs.append(_real(d, dec.rates))
        except (Unsupported, ValueError) as exc:
            exc.index = i
            raise
    return values, derivs, list(dec.rates.items)


def _derivative(p, rates):
    """d/dtau of a complex decomposition, exactly."""
    out = {}
    for (k, m), c in p.items():
        a, b = rates[m]
        for key, v in (((k - 1, m), c * k), ((k, m), c * (a + sp.I * b))):
            if key[0] >= 0 and v != 0:
                out[key] = out[key] + v if key in out else v
    return {key: c for key, c in ((key, _norm(c)) for key, c in out.items()) if c != 0}


def _real(p, rates):
    """Conjugate pairs recombined: {(k, rate with b >= 0, kind): exact real coefficient}."""
    out = {}
    for (k, m), c in p.items():
        a, b = rates.items[m]
        if b == 0 or (not b.is_Rational and is_zero(b)):
            re, im = _parts(c)
            if im != 0 and not is_zero(im):
                raise ValueError("not real-valued")
            out[(k, m, "exp")] = out.get((k, m, "exp"), 0) + re
            continue
        conj = bool(sp.N(b, 30) < 0)  # b != 0 (decided above)
        up = rates.index(a, -b) if conj else m
        # c e^{(a + ib) tau} = c (cos + i sin): real part of the pair = re(c) cos - im(c) sin
        # for b > 0 (and re(c) cos + im(c) sin for the conjugate, b < 0); the imaginary
        # parts of a pair cancel for a real function (checked below)
        re, im = _parts(c)
        cs, sn, imag_c, imag_s = (re, im, im, -re) if conj else (re, -im, im, re)
        for kind, v in (("cos", cs), ("sin", sn), ("icos", imag_c), ("isin", imag_s)):
            if v != 0:
                out[(k, up, kind)] = out.get((k, up, kind), 0) + v
    for key in [key for key in out if key[2] in ("icos", "isin")]:
        if not is_zero(out.pop(key)):
            raise ValueError("not real-valued")
    return {key: c for key, c in ((key, _norm(c)) for key, c in out.items()) if c != 0}


def term_text(key, rates) -> str:
    """A readable function for the term (k, rate, kind): tau**k*exp(a*tau)*cos(b*tau)."""
    k, m, kind = key
    a, b = rates[m]
    f = TAU ** k * sp.exp(a * TAU)
    if kind in ("cos", "sin"):
        f = f * (sp.cos if kind == "cos" else sp.sin)(sp.Abs(b) * TAU)
    return str(f)


def _magnitude(x) -> float:
    try:
        return float(abs(sp.N(x, 20)))
    except (TypeError, ValueError):
        return float("inf")


def solve_in_span(basis_terms, targets):
    """Exact X with ``targets[i] = sum_j X[i][j] basis_j`` (decompositions), by Gauss-Jordan
    elimination in exact arithmetic.

    Returns ``(X, problem)``: ``problem`` is None, ``("dependent", j)`` (basis function j is
    a combination of the previous ones), or ``("outside", i, key, leftover)`` (target i has
    a component ``leftover`` on the term ``key`` that no combination of the basis matches).
    """
    rho, nt = len(basis_terms), len(targets)
    keys = []
    for p in list(basis_terms) + list(targets):
        for key in p:
            if key not in keys:
                keys.append(key)
    rows = [[p.get(key, sp.Integer(0)) for p in basis_terms] +
            [t.get(key, sp.Integer(0)) for t in targets] for key in keys]
    pivots = []
    free = list(range(len(rows)))
    for j in range(rho):
        cands = [r for r in free if rows[r][j] != 0 and not is_zero(rows[r][j])]
        if not cands:
            return None, ("dependent", j)
        p = max(cands, key=lambda r: _magnitude(rows[r][j]))
        free.remove(p)
        piv = rows[p][j]
        rows[p] = [_norm(v / piv) if v != 0 else v for v in rows[p]]
        for r in range(len(rows)):
            if r != p and rows[r][j] != 0:
                f = rows[r][j]
                rows[r] = [_norm(a - f * b) if b != 0 else a for a, b in zip(rows[r], rows[p])]
        pivots.append(p)
    for r in free:
        for i in range(nt):
            v = rows[r][rho + i]
            if v != 0 and not is_zero(v):
                return None, ("outside", i, keys[r], v)
    X = [[rows[pivots[j]][rho + i] for j in range(rho)] for i in range(nt)]
    return X, None
