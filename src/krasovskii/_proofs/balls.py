"""Exact numbers and balls: conversions, and the LDL^T test of positive definiteness.

Rationals are python-flint ``fmpq`` (matrices ``fmpq_mat``); balls are ``arb`` held in
numpy object arrays, the representation of the :data:`~krasovskii._lmi.blocks.ARB` back
end.  Every conversion here is exact or encloses the exact value: a float is the binary
rational it stores, a decimal literal the rational it spells, a rational becomes a ball
containing it.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

__all__ = ["DEFAULT_PRECISION", "fmpq_of", "decimal_fraction", "fmpq_matrix", "float_matrix",
           "arb_array", "arb_of", "arb_of_exact", "is_exact_irrational", "ldl_pivots", "lower_float", "upper_float", "Taylor1",
           "taylor_ends"]

#: working precision of the proofs (bits); retried at twice that when balls are too wide
DEFAULT_PRECISION = 128


def fmpq_of(x):
    """The exact rational of an int, Fraction, fmpq or float (a float: the binary
    rational it stores, no rounding)."""
    from flint import fmpq, fmpz
    if isinstance(x, fmpq):
        return x
    if isinstance(x, (bool, np.bool_)):
        raise TypeError("a boolean is not a number")
    if isinstance(x, (int, np.integer, fmpz)):
        return fmpq(int(x))
    if getattr(x, "is_Rational", False) is True:  # a sympy rational: exactly
        return fmpq(int(x.p), int(x.q))
    if is_exact_irrational(x):
        raise TypeError(f"{x} is not a rational number")
    f = x if isinstance(x, Fraction) else Fraction(float(x))
    return fmpq(f.numerator, f.denominator)


def decimal_fraction(x) -> Fraction:
    """The decimal a float spells: the shortest decimal that rounds to it (``repr``).

    For a literal with at most 15 significant digits this is the literal itself: two
    such decimals never round to the same double.
    """
    if isinstance(x, (int, np.integer)) and not isinstance(x, bool):
        return Fraction(int(x))
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"not a finite number: {x!r}")
    return Fraction(repr(x))


def fmpq_matrix(rows, shape=None):
    """An ``fmpq_mat`` from nested numbers (each converted by :func:`fmpq_of`)."""
    from flint import fmpq_mat
    if shape is None:
        arr = np.asarray(rows, dtype=object)
        if arr.ndim == 1:
            arr = arr.reshape(1, -1) if arr.size else arr.reshape(0, 0)
        shape = arr.shape
    else:
        arr = np.asarray(rows, dtype=object).reshape(shape)
    out = fmpq_mat(shape[0], shape[1])
    for i in range(shape[0]):
        for j in range(shape[1]):
            out[i, j] = fmpq_of(arr[i, j])
    return out


def float_matrix(A) -> np.ndarray:
    """The nearest floats of an ``fmpq_mat`` (for comparisons and solver data only)."""
    return np.array([[float(Fraction(int(A[i, j].p), int(A[i, j].q))) for j in range(A.ncols())]
                     for i in range(A.nrows())], dtype=float).reshape(A.nrows(), A.ncols())


def arb_of(x):
    """A ball containing x (an fmpq, int, float, Fraction, arb, or an exact real sympy
    number such as ``pi/3``: see :func:`arb_of_exact`)."""
    from flint import arb, fmpq
    if isinstance(x, arb):
        return x
    if isinstance(x, float):
        return arb(x)  # exact: a double has at most 53 significant bits
    if is_exact_irrational(x):
        return arb_of_exact(x)
    return arb(fmpq_of(x) if not isinstance(x, fmpq) else x)


def is_exact_irrational(x) -> bool:
    """``x`` is a sympy number that is not a rational (``pi/3``, ``log(2)``, ``cos(1)``)."""
    return getattr(x, "is_number", False) is True and not getattr(x, "is_Rational", True)


def arb_of_exact(x):
    """A ball containing the exact real sympy number ``x``, at the working precision.

    Built node by node: rationals exactly, ``pi`` and ``E`` by arb's constants, + * and
    powers (integer or rational exponents of positive bases), ``exp log sin cos sinh cosh
    sqrt tan``; every step of arb encloses its exact result, so the ball holds ``x``.
    Raises ``ValueError`` for anything else (the proof is then undecided).
    """
    import sympy as sp
    from flint import arb, fmpq
    if x.is_Rational:
        return arb(fmpq(int(x.p), int(x.q)))
    if x is sp.pi:
        return arb.pi()
    if x is sp.E:
        return arb(1).exp()
    if x.is_Add:
        out = arb(0)
        for a in x.args:
            out = out + arb_of_exact(a)
        return out
    if x.is_Mul:
        out = arb(1)
        for a in x.args:
            out = out * arb_of_exact(a)
        return out
    if x.is_Pow:
        base, ex = x.args
        b = arb_of_exact(base)
        if ex.is_Integer:
            n = int(ex)
            return b ** n if n >= 0 else 1 / (b ** (-n))
        if ex.is_Rational and base.is_positive:
            return (arb_of_exact(ex) * b.log()).exp()
        raise ValueError(f"no ball for {x}")
    funcs = {sp.exp: "exp", sp.log: "log", sp.sin: "sin", sp.cos: "cos", sp.sinh: "sinh",
             sp.cosh: "cosh", sp.tan: "tan"}
    name = funcs.get(type(x))
    if name is not None and len(x.args) == 1:
        return getattr(arb_of_exact(x.args[0]), name)()
    raise ValueError(f"no ball for {x}")


def arb_array(A) -> np.ndarray:
    """An object array of balls from an fmpq_mat / arb_mat or nested numbers."""
    if hasattr(A, "nrows"):
        r, c = A.nrows(), A.ncols()
        out = np.empty((r, c), dtype=object)
        for i in range(r):
            for j in range(c):
                out[i, j] = arb_of(A[i, j])
        return out
    arr = np.asarray(A, dtype=object)
    out = np.empty(arr.shape, dtype=object)
    for idx in np.ndindex(arr.shape):
        out[idx] = arb_of(arr[idx])
    return out


def _ldl(A, k):
    """LDL^T pivots of the symmetric ball matrix A (lists); stops at a pivot not > 0."""
    L = [[None] * k for _ in range(k)]
    d = []
    for j in range(k):
        s = A[j][j]
        for p in range(j):
            s = s - L[j][p] * L[j][p] * d[p]
        d.append(s)
        if not s > 0:  # ball comparison: True only if the whole ball is positive
            return False, tuple(d)
        for i in range(j + 1, k):
            t = A[i][j]
            for p in range(j):
                t = t - L[i][p] * L[j][p] * d[p]
            L[i][j] = t / s
    return True, tuple(d)


def ldl_pivots(B) -> tuple:
    """Pivots of an LDL^T factorisation proving the symmetric part of the ball matrix ``B``
    positive definite.

    With A = (B + B^T)/2, d_k = a_kk - sum_{j<k} l_kj^2 d_j and
    l_ik = (a_ik - sum_{j<k} l_ij l_kj d_j) / d_k, every operation in ball arithmetic:
    each pivot ball contains the pivot of every symmetric matrix inside the balls, so
    if every pivot has a positive lower bound, every such matrix (the exact block among
    them) is positive definite (Sylvester: the leading minors are products of pivots).

    Wide balls (a block over an interval of delays) grow through the elimination; then
    the midpoint-radius form is used: every symmetric A in the balls is Ac + E with
    |E_ij| <= R_ij, so ||E||_2 <= ||R||_F =: rho, and A > 0 follows from the LDL^T of the
    (point) matrix Ac - rho I (Weyl's inequality).  The pivots returned are those of the
    factorisation that succeeded (or of the direct one).

    Returns
    -------
    (ok, pivots)
        ``ok`` is True when all pivots are certainly positive; ``pivots`` holds the pivot
        balls computed (a factorisation stops at the first that is not).
    """
    from flint import arb
    k = B.shape[0]
    A = [[(arb_of(B[i, j]) + arb_of(B[j, i])) * arb(0.5) if i != j else arb_of(B[i, i])
          for j in range(k)] for i in range(k)]
    ok, d = _ldl(A, k)
    if ok or k == 0:
        return ok, d
    rho = arb(0)
    for i in range(k):
        for j in range(k):
            rad = A[i][j].rad()
            rho = rho + rad * rad
    rho = rho.sqrt().upper()
    shifted = [[arb(A[i][j].mid()) - (rho if i == j else 0) for j in range(k)] for i in range(k)]
    ok2, d2 = _ldl(shifted, k)
    return (True, d2) if ok2 else (False, d)


def _fraction(a) -> Fraction:
    man, exp = a.mid().man_exp()
    man, exp = int(man), int(exp)
    return Fraction(man * 2 ** exp) if exp >= 0 else Fraction(man, 2 ** -exp)


def lower_float(x) -> float:
    """A float not above the lower end of the ball ``x`` (for reporting bounds)."""
    if not x.is_finite():
        return -math.inf
    f = _fraction(x.lower())
    v = float(f)
    return math.nextafter(v, -math.inf) if Fraction(v) > f else v


def upper_float(x) -> float:
    """A float not below the upper end of the ball ``x``."""
    if not x.is_finite():
        return math.inf
    f = _fraction(x.upper())
    v = float(f)
    return math.nextafter(v, math.inf) if Fraction(v) < f else v


class Taylor1:
    """A first-order Taylor model in one small variable h in [-eta, eta]:

        x(h) in c0 + c1 h + rem     for every h of the interval,

    with ball coefficients ``c0``, ``c1`` and a ball ``rem`` (the remainder, all h at
    once).  Sums, differences and products (with balls, numbers or other models on the
    same interval) are rigorous: the h^2 term of a product goes into ``rem``.  The data
    of an LMI over an interval of delays r = c + h are such models; the block a builder
    makes of them is then affine in h up to a ball, and definite for every h as soon as
    it is at both ends (:func:`taylor_ends`): for a fixed remainder the block is affine
    in h, and the definite matrices form a convex cone.
    """

    __slots__ = ("c0", "c1", "rem", "eta")

    def __init__(self, c0, c1, rem, eta):
        self.c0, self.c1, self.rem, self.eta = c0, c1, rem, eta

    def _lift(self, y):
        if isinstance(y, Taylor1):
            return y
        return Taylor1(arb_of(y), 0, 0, self.eta)

    def __add__(self, y):
        if isinstance(y, np.ndarray):
            return NotImplemented
        y = self._lift(y)
        return Taylor1(self.c0 + y.c0, self.c1 + y.c1, self.rem + y.rem, self.eta)

    __radd__ = __add__

    def __neg__(self):
        return Taylor1(-self.c0, -self.c1, -self.rem, self.eta)

    def __sub__(self, y):
        if isinstance(y, np.ndarray):
            return NotImplemented
        return self + (-self._lift(y))

    def __rsub__(self, y):
        return self._lift(y) - self

    def __mul__(self, y):
        from flint import arb
        if isinstance(y, np.ndarray):
            return NotImplemented
        if not isinstance(y, Taylor1):
            y = arb_of(y)
            return Taylor1(self.c0 * y, self.c1 * y, self.rem * y, self.eta)
        H = arb(0, self.eta)  # contains every h
        HH = arb(0, self.eta * self.eta)
        rem = (self.c1 * y.c1) * HH + (self.c0 + self.c1 * H) * y.rem \
            + (y.c0 + y.c1 * H) * self.rem + self.rem * y.rem
        return Taylor1(self.c0 * y.c0, self.c0 * y.c1 + self.c1 * y.c0, rem, self.eta)

    __rmul__ = __mul__

    def at(self, h):
        """A ball containing x(h) for the given h (a ball or number)."""
        return self.c0 + self.c1 * h + self.rem


def taylor_ends(B: np.ndarray):
    """The ball matrices of ``B`` at both ends h = -eta, +eta when it holds Taylor models
    (:class:`Taylor1`), else ``[B]``."""
    eta = next((x.eta for x in B.flat if isinstance(x, Taylor1)), None)
    if eta is None:
        return [B]
    from flint import arb
    ends = []
    for h in (-arb(eta), arb(eta)):
        E = np.empty(B.shape, dtype=object)
        for idx in np.ndindex(B.shape):
            x = B[idx]
            E[idx] = x.at(h) if isinstance(x, Taylor1) else x
        ends.append(E)
    return ends
