"""The smallest kernel basis m(tau), closed under d/dtau, spanning given entries (Remark 11).

Each entry is first decomposed exactly into modes tau^k e^{a tau} cos / sin(b tau)
(:mod:`krasovskii._model.exppoly`, steps 1 and 2); this module builds the basis from them.

How it works
------------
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
``basis=`` to :func:`krasovskii._model.system.system_from_kernels` to use a chosen basis
such as (70) instead.
For eq (71) the derived basis is [1, e^tau sin 20 tau, e^tau cos 20 tau] (rho = 3), which
is (72) without its factor 10.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Optional, Sequence

import numpy as np
import sympy as sp

from .. import _limits as limits
from .._validate import as_positive
from .basis import KernelBasis
from .closure import ExactBasis
from .._errors import KernelError, ValidationError
from .._limits import KernelLimitError
from .expressions import TAU
from .exppoly import (Modes, Unsupported, decompose, real_terms, to_expr,
                      unsupported_message)

__all__ = ["derive_basis", "MAX_RHO"]


@dataclass(frozen=True)
class _Fn:
    """One basis function tau^k e^{a tau} {1, sin(b tau), cos(b tau)}."""

    mode: int        # index into the real-mode list
    k: int
    kind: str        # "exp" (b = 0), "sin", "cos"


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


#: the largest derived basis even under ``limits.lifted()`` (the LMIs grow like
#: rho^2 n^2 decision variables; the soft limit ``basis_size`` is checked first)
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
    basis, C, _blocks = derive_with_modes(entries, names=names, scale_on=scale_on,
                                include_constant=include_constant)
    return basis, C


def derive_with_modes(entries, *, names=None, scale_on=None, include_constant=True):
    """:func:`derive_basis`, also returning the indices of each mode's functions."""
    if isinstance(entries, (str, bytes)) or not isinstance(entries, (Sequence, np.ndarray)):
        raise KernelError("entries: expected a list of expressions in tau")
    entries = list(entries)
    if names is None:
        names = [f"entries[{i}]" for i in range(len(entries))]
    if len(names) != len(entries):
        raise ValidationError("names: expected one name per entry")
    if include_constant:
        basis, C, blocks = derive_with_modes(entries + [sp.Integer(1)], names=list(names) + ["1"],
                                   scale_on=scale_on, include_constant=False)
        return basis, C[:-1], blocks
    if scale_on is not None:
        scale_on = as_positive(scale_on, "scale_on")
    exprs = [to_expr(e, nm) for e, nm in zip(entries, names)]
    modes = Modes()
    rmodes = []
    real = []
    for ex, nm in zip(exprs, names):
        free = ex.free_symbols - {TAU}
        if free:
            raise KernelError(f"{nm}: unknown symbols {sorted(map(str, free))} in {ex}; "
                              "kernels are functions of tau only")
        try:
            p = decompose(ex, modes)
        except Unsupported as exc:
            raise KernelError(unsupported_message(nm, ex, exc)) from None
        terms = real_terms(p, modes, rmodes, nm, ex)
        _check_terms(terms, rmodes, nm, ex)
        real.append(terms)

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
    # checked before the basis is built and verified (that work grows like rho^3)
    limits.check("basis_size", rho, "the kernel basis derived from the kernels",
                 shown=f"rho = {rho}", error=KernelLimitError)
    if rho > MAX_RHO:
        raise KernelError(f"the kernels need {rho} basis functions (more than {MAX_RHO}); "
                          "simplify the kernel or give a smaller basis and project onto it "
                          "(project_onto_basis)")
    index = {(f.mode, f.k, f.kind): i for i, f in enumerate(fns)}

    # d/dtau of tau^k e^{a tau} g(b tau):  k tau^{k-1} ... + a (same) + b (partner), written
    # down exactly (the rates as exact numbers, their decimals read as the rationals they
    # spell); the float M is the rounding of that exact M
    Mx = [[Fraction(0)] * rho for _ in range(rho)]
    m0x = [Fraction(0)] * rho
    for i, f in enumerate(fns):
        a_x, b_x = (_exact_number(x) for x in rmodes[f.mode][2:])
        Mx[i][i] = a_x
        if f.k > 0:
            Mx[i][index[(f.mode, f.k - 1, f.kind)]] = Fraction(f.k)
        if f.kind == "sin":
            Mx[i][index[(f.mode, f.k, "cos")]] = b_x
        elif f.kind == "cos":
            Mx[i][index[(f.mode, f.k, "sin")]] = -b_x
        if f.k == 0 and f.kind in ("exp", "cos"):
            m0x[i] = Fraction(1)
    fexprs = [_fn_expr(rmodes[f.mode][2], rmodes[f.mode][3], f.k, f.kind) for f in fns]

    C = np.zeros((len(exprs), rho))
    for i, terms in enumerate(real):
        for key, (c, _s) in terms.items():
            C[i, index[key]] = c

    if scale_on is not None:
        taus = np.linspace(-scale_on, 0.0, 2001)
        w = np.ones(rho)
        for i, fe in enumerate(fexprs):
            with np.errstate(all="ignore"):
                vals = np.broadcast_to(sp.lambdify(TAU, fe, "numpy")(taus), taus.shape)
                mx = float(np.max(np.abs(vals)))
            if not math.isfinite(mx) or mx <= 0:
                raise KernelError(f"scale_on: basis function {fe} is not finite on [-{scale_on:g}, 0]")
            w[i] = _round_sig(mx)
        # m_i = c_i f_i with c_i = 1 / w_i as the float written into the expression (read
        # exactly as the decimal it spells): M -> C M C^{-1}, m0 -> C m0, coefficients -> C W
        cx = [Fraction(1) if wi == 1 else Fraction(repr(float(1.0 / wi))) for wi in w]
        Mx = [[Mx[i][j] * cx[i] / cx[j] if Mx[i][j] != 0 else Mx[i][j] for j in range(rho)]
              for i in range(rho)]
        m0x = [m0x[i] * cx[i] for i in range(rho)]
        C = C / np.array([float(c) for c in cx])[None, :]
        fexprs = [sp.Float(1.0 / wi) * fe if wi != 1 else fe for wi, fe in zip(w, fexprs)]
    exact = ExactBasis(M=tuple(map(tuple, Mx)), m0=tuple(m0x),
                       functions=tuple(_exact_expr(fe) for fe in fexprs))
    M, m0 = exact.float_M(), exact.float_m0()

    try:
        basis = KernelBasis(M=M, m0=m0, expressions=tuple(fexprs),
                            name="[" + ", ".join(map(str, fexprs)) + "]", exact=exact)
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


def _exact_expr(ex):
    """``ex`` with every float read as the decimal it spells."""
    return ex.xreplace({f: sp.Rational(repr(float(f))) for f in ex.atoms(sp.Float)})


def _exact_number(x):
    """An exact rate: a Fraction when rational, else the exact sympy number."""
    x = _exact_expr(sp.sympify(x))
    return Fraction(int(x.p), int(x.q)) if x.is_Rational else x


def _check_terms(terms, rmodes, name, expr) -> None:
    """The limit ``entry_magnitude`` on what the decomposition of one entry puts into the
    model: its coefficients (entries of A3, C3) and its rates a, b (entries of M)."""
    lim = limits.value("entry_magnitude")
    for (rm, k, kind), (c, _s) in terms.items():
        a, b = rmodes[rm][:2]
        if not np.isfinite(c):
            raise KernelError(f"{name}: {expr} has a coefficient that overflows a float")
        if abs(c) > lim:  # the message (which prints expr) only when it fires
            limits.check("entry_magnitude", abs(c), f"{name} (a coefficient of {expr})")
        if max(abs(a), abs(b)) > lim:
            rate = f"{a:g}" if b == 0 else f"{a:g} +/- {abs(b):g}i"
            limits.check("entry_magnitude", max(abs(a), abs(b)),
                         f"{name} (the rate {rate} of {expr})")


def _check_basis(basis: KernelBasis) -> None:
    """Cross-check the analytic (M, m0) against the expressions on [-1, 0] (shorter
    where a function would overflow there)."""
    lam = np.abs(np.real(np.linalg.eigvals(basis.M)))
    amax = float(np.max(lam)) if lam.size else 0.0
    h = 1.0 if amax <= 300.0 else 300.0 / amax
    taus = np.linspace(-h, 0.0, 41)
    with np.errstate(all="ignore"):
        ref = np.column_stack([
            np.broadcast_to(np.asarray(sp.lambdify(TAU, e, "numpy")(taus), float), taus.shape)
            for e in basis.expressions])
        got = basis(taus)
    err = np.max(np.abs(got - ref), axis=0)
    scale = np.maximum(np.max(np.abs(ref), axis=0), 1e-300)
    if np.any(err > 1e-9 * scale):  # pragma: no cover - a bug, not a user error
        raise KernelError("derived basis: M, m(0) do not reproduce the functions "
                          f"(relative error {np.max(err / scale):.2e})")
