"""Exact basis data: M and m(0) of eq (2) as rationals, verified against the functions.

The float matrix M of a basis built from expressions is found by least squares and
snapped (:meth:`~krasovskii._model.basis.KernelBasis.from_expressions`); a proof cannot
rest on that.  Here each entry is read as a rational (the decimal it spells, else the
nearest rational with a small denominator) and the identity

    d/dtau m_i(tau) - sum_j M_ij m_j(tau) = 0

is verified *symbolically* (sympy, trigonometric and hyperbolic functions written as
exponentials, expanded: zero only if every term cancels), with the functions' own
decimals read as rationals.  The same test verifies kernel coefficients given through
expressions (Remark 11): A3~_ab(tau) = sum_i A3[a, i n + b] m_i(tau).

A basis without expressions is defined by its (M, m(0)): they are the truth, read as the
decimals they spell.
"""

from __future__ import annotations

import threading
import weakref
from collections.abc import Sequence
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np

from .balls import decimal_fraction

if TYPE_CHECKING:  # sympy loads on first use (~0.4 s): not for a file's own basis texts
    import sympy as sp

__all__ = ["NotProvable", "exact_expression", "exact_basis", "verify_combination"]


class NotProvable(Exception):
    """The data cannot be made exact (the proof is then "undecided", with this reason)."""


def exact_expression(expr) -> sp.Expr:
    """``expr`` with every float read as the rational it spells: for a text, the decimal
    literals as written (``"0.3"`` -> 3/10, also beyond 17 digits); for a sympy
    expression, the decimal each float spells (its shortest ``repr``)."""
    import sympy as sp

    from .._model.expressions import parse_expression
    if isinstance(expr, str):
        parsed = parse_expression(expr)
        literal = _float_literals(expr)
        floats = parsed.atoms(sp.Float)
        return parsed.xreplace({f: literal.get(float(f), sp.Rational(
            str(decimal_fraction(float(f))))) for f in floats})
    expr = sp.sympify(expr)
    floats = expr.atoms(sp.Float)
    if not floats:
        return expr
    return expr.xreplace({f: sp.Rational(str(decimal_fraction(float(f)))) for f in floats})


def _float_literals(text: str) -> dict:
    """float value -> the sympy Rational of its literal, for the float literals of ``text``
    (the same grammar as :func:`~krasovskii._model.expressions.parse_expression`)."""
    import sympy as sp
    import ast
    src = text.replace("^", "**").strip()
    out = {}
    for node in ast.walk(ast.parse(src, mode="eval")):
        if isinstance(node, ast.Constant) and isinstance(node.value, float):
            lit = sp.Rational(ast.get_source_segment(src, node).replace("_", ""))
            if out.setdefault(node.value, lit) != lit:
                raise NotProvable(f"two decimals of {text!r} round to the same float")
    return out


def _is_zero(g) -> bool:
    """True only if ``g`` is identically zero (sound: sympy rewrites are identities)."""
    import sympy as sp
    if g == 0:
        return True
    g = sp.expand(g.rewrite(sp.exp))
    g = sp.expand(sp.powsimp(g, combine="exp"))
    return g == 0


def _candidates(x: float):
    yield decimal_fraction(x)
    f = Fraction(x).limit_denominator(10 ** 12)
    if abs(float(f) - x) <= 1e-14 * max(1.0, abs(x)):
        yield f


def verify_combination(target, exprs, coeffs_float) -> list:
    """Exact coefficients c with target = sum_i c_i exprs_i, verified symbolically.

    Raises :class:`NotProvable` if no rational reading of ``coeffs_float`` satisfies it.
    """
    import sympy as sp
    tries = [list(_candidates(float(c))) for c in coeffs_float]
    first = [t[0] for t in tries]
    if _is_zero(target - sum(sp.Rational(str(c)) * e for c, e in zip(first, exprs))):
        return first
    alt = [t[-1] for t in tries]
    if alt != first and _is_zero(target - sum(sp.Rational(str(c)) * e
                                              for c, e in zip(alt, exprs))):
        return alt
    exact = _solve_exactly(target, exprs, coeffs_float)
    if exact is not None:
        return exact
    raise NotProvable(f"the coefficients {list(map(float, coeffs_float))} do not reproduce "
                      f"{target} exactly")


def _solve_exactly(target, exprs, coeffs_float):
    """The exact coefficients of ``target`` in ``exprs`` (exponential-polynomial
    coordinates, :func:`~krasovskii._model.exact_modes.solve_in_span`), when they round to
    ``coeffs_float`` (1e-9 relative): irrational ones (``pi``) included.  None otherwise."""
    from .._model.exact_modes import Undecided, Unsupported, exact_terms, solve_in_span
    try:
        values, _d, _r = exact_terms(list(exprs) + [target])
        X, problem = solve_in_span(values[:-1], values[-1:])
    except (Unsupported, Undecided, ValueError):
        return None
    if problem is not None:
        return None
    out = [_exact_entry(x) for x in X[0]]
    got = np.array([float(x) for x in out], dtype=float)
    want = np.asarray(coeffs_float, dtype=float)
    if np.max(np.abs(got - want), initial=0.0) > 1e-9 * (1.0 + np.max(np.abs(want), initial=0.0)):
        return None
    return out


def _exact_entry(x):
    """A Fraction when ``x`` is rational, else the exact (simplified) sympy number."""
    import sympy as sp
    x = sp.sympify(x)
    if not x.is_Rational:
        x = sp.simplify(x)
    return Fraction(int(x.p), int(x.q)) if x.is_Rational else x


_BASIS_CACHE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_BASIS_LOCK = threading.Lock()


def exact_basis(basis, texts=None):
    """(M, m0, expressions, source) of ``basis`` with M, m0 as Fraction arrays.

    Parameters
    ----------
    basis : KernelBasis
    texts : list of str, optional
        The basis as written in a system file (its decimals are then exact as written).

    Raises
    ------
    NotProvable
        If M is not a rational matrix verified against the functions, or m(0) is not
        rational (for a basis without proved exact data, :attr:`KernelBasis.exact`).

    Notes
    -----
    A basis built by :meth:`~krasovskii._model.basis.KernelBasis.from_expressions`,
    :meth:`~krasovskii._model.basis.KernelBasis.monomials` or derived from kernels carries
    its exact (M, m(0)), proved when it was built; their entries are Fractions or exact
    sympy numbers (``pi/3``), which the proofs turn into balls
    (:func:`~.balls.arb_of_exact`).
    """
    key = tuple(texts) if texts is not None else None
    with _BASIS_LOCK:
        hit = _BASIS_CACHE.get(basis, {}).get(key)
    if hit is not None:
        return hit
    rho = basis.rho
    if getattr(basis, "exact", None) is not None:
        out = _proved_basis(basis, texts)
    elif basis.expressions is None:
        M = np.array([[decimal_fraction(x) for x in row] for row in basis.M], dtype=object)
        m0 = np.array([decimal_fraction(x) for x in basis.m0], dtype=object)
        out = (M, m0, None, "the basis' own (M, m(0)) read as decimals")
    else:
        import sympy as sp

        from .._model.expressions import TAU
        if texts is not None and len(texts) == rho:
            exprs = [exact_expression(str(t)) for t in texts]
            _same_functions(basis, exprs)
            source = "the file's basis, M verified symbolically"
        else:
            exprs = [exact_expression(e) for e in basis.expressions]
            source = "the basis expressions, M verified symbolically"
        M = np.empty((rho, rho), dtype=object)
        for i in range(rho):
            try:
                M[i] = verify_combination(sp.diff(exprs[i], TAU), exprs, basis.M[i])
            except NotProvable:
                raise NotProvable(
                    f"basis: the derivative of {exprs[i]} is not verified to be "
                    f"{basis.M[i].tolist()} . m(tau) exactly") from None
        m0 = np.empty(rho, dtype=object)
        for i, e in enumerate(exprs):
            v = sp.simplify(e.subs(TAU, 0))
            if not (v.is_number and v.is_real):
                raise NotProvable(f"basis: m_{i}(0) = {v} is not an exact real number")
            m0[i] = _exact_entry(v)
        out = (M, m0, tuple(exprs), source)
    with _BASIS_LOCK:
        _BASIS_CACHE.setdefault(basis, {})[key] = out
    return out


def _proved_basis(basis, texts):
    """exact_basis for a basis whose exact (M, m(0)) were proved when it was built
    (:class:`~krasovskii._model.closure.ExactBasis`): taken as they are, after a check that
    the file's functions, if given, are exactly the ones proved."""
    ex = basis.exact
    exprs = _ProvedExpressions(ex)
    if texts is not None and len(texts) == basis.rho:
        for i, t in enumerate(texts):
            if isinstance(ex.functions[i], str) and str(t) == ex.functions[i]:
                continue  # the very text the closure was proved for: the same function
            e = exprs[i]
            f = exact_expression(str(t))
            if f != e and not _is_zero(_sympify(f) - e):
                raise NotProvable(f"basis[{i}]: the file's function {f} is not the model's {e}")
    rho = basis.rho
    M = np.empty((rho, rho), dtype=object)
    for i in range(rho):
        for j in range(rho):
            M[i, j] = ex.M[i][j]
    m0 = np.empty(rho, dtype=object)
    for i in range(rho):
        m0[i] = ex.m0[i]
    return (M, m0, exprs, "the basis' exact M (closure under d/dtau proved in exact "
            "arithmetic when it was built)")


def _sympify(x):
    import sympy as sp
    return sp.sympify(x)


class _ProvedExpressions(Sequence):
    """The exact sympy expressions of a proved basis (:meth:`ExactBasis.expressions`),
    parsed on first use: a file whose basis texts are the proved ones needs no sympy
    (``roots`` validates on the file's numbers without it)."""

    def __init__(self, ex):
        self._ex = ex
        self._parsed = None

    def _exprs(self):
        if self._parsed is None:
            self._parsed = tuple(self._ex.expressions())
        return self._parsed

    def __len__(self):
        return len(self._ex.functions)

    def __getitem__(self, i):
        return self._exprs()[i]

    def __iter__(self):
        return iter(self._exprs())


def _same_functions(basis, exprs):
    """The file's functions are the basis' (a guard against a mismatched literal table):
    the same expressions once exact, else the same values at a few points."""
    if basis.expressions is not None and all(
            exact_expression(a) == b for a, b in zip(basis.expressions, exprs)):
        return
    import sympy as sp

    from .._model.expressions import TAU
    from .._threads import single_threaded_blas
    taus = np.array([-0.7, -0.31, -0.05])
    with single_threaded_blas():
        vals = basis(taus)
    for i, e in enumerate(exprs):
        f = sp.lambdify(TAU, e, "numpy")
        got = np.broadcast_to(np.asarray(f(taus), dtype=float), taus.shape)
        if not np.allclose(got, vals[:, i], rtol=1e-9, atol=1e-12):
            raise NotProvable(f"basis[{i}]: the file's function {e} is not the model's")
