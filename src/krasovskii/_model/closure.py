"""The closure of a basis under d/dtau (Assumption 1, eq 2): M proved exactly, or refused.

A basis given by expressions is accepted only if m' = M m is an **identity**: each
derivative is decomposed exactly into modes tau^k e^{a tau} cos / sin(b tau) and solved for
in the coordinates of those modes in exact arithmetic
(:func:`~krasovskii._model.exact_modes.solve_in_span`).  No sampling, no tolerance: a
function with a hidden term (``exp(tau) + 5e-18*exp(-20*tau)``, ``1 + 3e-8*tau**4``) is
refused, with the term its derivative leaves over.  The exact M (rationals, or exact sympy
numbers such as ``pi/3``) is kept on the basis (:class:`ExactBasis`) for the proofs, and the
float M every numerical path uses is its rounding, entry by entry.

Two routes, the same result:

* :func:`~krasovskii._model.fast_closure.fast_exact` -- texts that are each **one term** c tau^k e^{a tau} {1, sin(b tau),
  cos(b tau)} with rational c, a, b (``"1"``, ``"tau**2"``, ``"sin(12*tau)"``,
  ``"10*exp(tau)*cos(20*tau)"``): read off the syntax tree with Python fractions, closure
  decided structurally (each derivative's terms k tau^(k-1)..., a (same), +-b (partner)
  must be basis functions).  sympy is not imported (it costs ~0.4 s of every command's
  start).  Anything else returns None.
* :func:`sympy_exact` -- any exponential polynomial of the grammar, ``pi`` included.

Expressions outside the class are refused; the sampled test of the previous versions
(:func:`_closure`, a least-squares fit on [-1, 0]) only chooses the message then.

The numerical check (:func:`check_reproduces`): with M exact there is nothing left to test
about closure; expm(M tau) m(0) with the float M is still compared with the functions at
nine points of [-1, 0] (1e-8 relative), which catches a float model that cannot represent
the functions (overflow, ``exp(-800*tau)``; extreme conditioning).  It is not repeated on
[-r, 0] for every delay: the rounding of M moves m(tau) by about 1e-16 |M| r relative to
the block norms, and the growth of m over the window is bounded by the limit
``kernel_growth`` (:meth:`~krasovskii._model.basis.KernelBasis.check_window`).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import scipy.linalg as sla

from .._errors import KernelError
from .fast_closure import fast_exact, fast_values

__all__ = ["ExactBasis", "build_from_expressions", "fast_exact", "sympy_exact",
           "check_reproduces"]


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
        if x.is_Atom or (x.is_Mul and all(a.is_Atom for a in x.args)):
            return x  # pi/3: already in its simplest form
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
    """Chebyshev points on [-1, 0] (the sampled test of :func:`_legacy_message`)."""
    nsamp = max(4 * rho + 24, 40)
    return -0.5 * (1.0 + np.cos(np.pi * (np.arange(nsamp) + 0.5) / nsamp))


#: the points of :func:`check_reproduces`: tau = -k / 8, k = 0..8
CHECK_POINTS = -np.arange(9) / 8.0


def check_reproduces(basis, values, taus=CHECK_POINTS) -> None:
    """The float (M, m(0)) reproduce the functions (``values`` at :data:`CHECK_POINTS`) on
    [-1, 0]: a check of the float arithmetic, not of closure (M is proved exactly; its
    rounding moves m(tau) by ~1e-16 |tau| |M| relative, far below the 1e-8 demanded).
    One exponential E = expm(-M / 8) and its powers (cheap: this runs for every basis)."""
    if not np.all(np.isfinite(values)):
        raise KernelError("basis: a function is not finite on [-1, 0]")
    E = sla.expm(basis.M * (taus[1] - taus[0]))
    got = np.empty_like(values)
    v = np.asarray(basis.m0, dtype=float)
    with np.errstate(all="ignore"):
        for k in range(len(taus)):
            got[k] = v
            v = E @ v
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


# ------------------------------------------------------------------ the constructor
def build_from_expressions(cls, expressions, name):
    """The body of :meth:`KernelBasis.from_expressions
    <krasovskii._model.basis.KernelBasis.from_expressions>` (after its checks of the list):
    the numpy-free route, else the sympy route, then the numerical check on [-1, 0]."""
    from .expressions import parse_expression
    from .numeric_expressions import LazyExpressions
    fast = fast_exact(expressions)  # numpy only: sympy not loaded
    if fast is not None:
        texts = tuple(expressions)
        exact = ExactBasis(M=fast[0], m0=fast[1], functions=texts)
        basis = cls(M=exact.float_M(), m0=exact.float_m0(),
                    expressions=LazyExpressions(texts, [f"basis[{i}]"
                                                        for i in range(len(texts))]),
                    name=name or "[" + ", ".join("".join(t.split()) for t in texts) + "]",
                    exact=exact)
        check_reproduces(basis, fast_values(texts, CHECK_POINTS))
        return basis
    import sympy as sp

    from .expressions import TAU
    shown, exprs = [], []
    for i, e in enumerate(expressions):
        if isinstance(e, sp.Basic):
            ex = sp.sympify(e)
            exact_ex = ex.xreplace({f: sp.Rational(repr(float(f)))
                                    for f in ex.atoms(sp.Float)})
        else:
            ex = sp.sympify(parse_expression(e, name=f"basis[{i}]"))
            exact_ex = parse_expression(e, name=f"basis[{i}]", exact=True)
        free = ex.free_symbols - {TAU}
        if free:
            raise KernelError(f"basis[{i}]: unknown symbols {sorted(map(str, free))}")
        shown.append(ex)
        exprs.append(exact_ex)
    M, m0 = sympy_exact(exprs, shown)
    exact = ExactBasis(M=M, m0=m0, functions=tuple(exprs))
    basis = cls(M=exact.float_M(), m0=exact.float_m0(), expressions=tuple(shown),
                name=name or "[" + ", ".join(map(str, shown)) + "]", exact=exact)
    with np.errstate(all="ignore"):
        values = np.column_stack([
            np.broadcast_to(np.asarray(sp.lambdify(TAU, ex, "numpy")(CHECK_POINTS),
                                       dtype=float), CHECK_POINTS.shape) for ex in shown])
    check_reproduces(basis, values)
    return basis


def _from_simple_texts(cls, expressions, name):
    """``cls.from_expressions(expressions)`` when the texts take the numpy-free route of
    :func:`fast_exact`, else None (kept for callers of 0.2)."""
    if fast_exact(expressions) is None:
        return None
    return cls.from_expressions(expressions, name=name)
