"""Kernels given as expressions: derive the basis m(tau) and the coefficients (Remark 11).

The paper writes the distributed term with kernels A3~(tau) = A3 (m(tau) (x) I_n) where
dm/dtau = M m (Assumption 1, eq 2), and remarks (Remark 11) that A3 and C3 follow from the
kernels "via direct observations" once m(tau) is known, e.g. (71) -> (72), (73).  This
module does that step automatically for the class of *exponential polynomials* (finite
sums of c tau^k e^{a tau} cos(b tau) and c tau^k e^{a tau} sin(b tau)):
:func:`kernel_coefficients` turns the kernel matrices A3~(tau), C3~(tau) into a basis and
the coefficient matrices A3, C3, and verifies the result numerically.

The steps live in their own modules, re-exported here:

* :mod:`krasovskii._model.exppoly` -- the exponential-polynomial algebra and the exact
  decomposition of an expression into modes;
* :mod:`krasovskii._model.derived_basis` -- :func:`derive_basis`, the smallest basis
  closed under d/dtau spanning the entries (with the order and scale of its functions);
* :mod:`krasovskii._model.projection` -- :func:`project_onto_basis`, the L2 approximation
  of other kernels in a given basis.

A :class:`~krasovskii._model.system.DelaySystem` is built from kernels by
:func:`krasovskii._model.system.system_from_kernels` (or ``DelaySystem.from_kernels``),
which calls :func:`kernel_coefficients`; this module does not know about systems.
"""

from __future__ import annotations

from typing import Optional

import numpy as np
import sympy as sp

from .basis import KernelBasis
from .._errors import DimensionError, KernelError, ValidationError
from .expressions import TAU
from .derived_basis import MAX_RHO, derive_with_modes, derive_basis
from .exppoly import SUPPORTED, to_expr
from .projection import Projection, project_onto_basis

__all__ = ["kernel_coefficients", "derive_basis", "project_onto_basis", "Projection",
           "SUPPORTED", "MAX_RHO"]

_CHECK_R = 10.0        # kernels are checked on [-_CHECK_R, 0] (shortened if they overflow)
_CHECK_TOL = 1e-12     # relative accuracy demanded of the derived representation
_CHECK_POINTS = 201
# scipy's expm(M tau) loses up to ~2e-13 per unit of |lambda tau| (1e-14 per radian of a
# rotation, 2e-13 per unit of a growing exponential next to other blocks); the tolerance
# grows by _CHECK_TOL for every _CHECK_PHASE units
_CHECK_PHASE = 1.0


def kernel_coefficients(*, A3_tau=None, C3_tau=None, n: int, m: Optional[int] = None,
                        m_from: Optional[str] = None, basis: Optional[KernelBasis] = None,
                        scale_on: Optional[float] = None, include_constant: bool = True):
    """The basis m(tau) and the coefficients A3, C3 of kernels written as expressions.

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
    n : int
        The state dimension (the size of A1).
    m : int, optional
        The output dimension when another output matrix already fixes it; ``C3_tau`` must
        then have m rows.
    m_from : str, optional
        The name of the matrix that fixed ``m`` (for the error message).
    basis : KernelBasis, optional
        Use this basis instead of deriving one; every entry must lie in its span exactly
        (e.g. eq (70) for Example 4.1).  For an approximation use
        :func:`project_onto_basis`.
    scale_on : float, optional
        Passed to :func:`derive_basis` (scale the derived functions on [-r, 0]).
    include_constant : bool
        Passed to :func:`derive_basis` (ignored with ``basis=``).

    Returns
    -------
    basis : KernelBasis or None
        The derived basis, or ``basis`` when given.  When neither kernel is given,
        ``basis`` unchanged (possibly None) and no coefficients.
    A3 : (n, n*rho) ndarray or None
        None when ``A3_tau`` is not given.
    C3 : (m, n*rho) ndarray or None
        None when ``C3_tau`` is not given.

    Raises
    ------
    KernelError
        An entry is not an exponential polynomial or not in the span of ``basis``; the
        message names the entry, e.g. ``A3_tau[0][1]``.  Also raised if the derived
        representation fails the numerical check (relative 1e-12 on a grid of [-10, 0]).
    ExpressionError
        An entry is outside the expression grammar (nothing in it is ever executed).
    DimensionError
        A kernel is ragged, or its shape does not match n or m.

    Notes
    -----
    The derived kernels A3 (m(tau) (x) I_n), evaluated through m(tau) = expm(M tau) m(0),
    are compared with the parsed expressions evaluated directly on 201 points of [-10, 0]
    (shortened when a kernel would overflow there).  At each tau the error must be below
    tol(tau) times sum_i |c_i| ||m_B(i)(tau)||, the coefficients of the entry times the
    norms of the mode blocks their functions belong to (the scale of the rounding error of
    expm), with tol(tau) = 1e-12 (1 + |lambda|max |tau|): scipy's expm loses up to about
    2e-13 per unit of |lambda tau| (e.g. 1.1e-12 for cos(12 tau) at tau = -10, 1.7e-12 for
    e^{-tau} at tau = -8.5 next to a rotation block).  On [-1, 0] and for the paper's
    kernels the error is about 1e-13.
    """
    items = []
    a_shape = c_shape = None
    if A3_tau is not None:
        a_shape, a_items = _coerce_kernel(A3_tau, "A3_tau", n, n)
        items += a_items
    if C3_tau is not None:
        c_shape, c_items = _coerce_kernel(C3_tau, "C3_tau", None, n)
        if m is not None and c_shape[0] != m:
            raise DimensionError(f"C3_tau: expected {m} rows (as {m_from}), got "
                                 f"{c_shape[0]}")
        items += c_items
    if not items:
        return basis, None, None

    names = [nm for nm, _ in items]
    exprs = [to_expr(e, nm) for nm, e in items]
    if basis is not None and not isinstance(basis, KernelBasis):
        raise ValidationError(f"basis: expected a KernelBasis, got {type(basis).__name__}")
    # the derivation validates every entry (class, symbols); with basis= its exact
    # representation is re-expressed in the chosen basis
    own, C_own, blocks = derive_with_modes(exprs, names=names, scale_on=scale_on,
                                 include_constant=include_constant and basis is None)
    if basis is None:
        the_basis, C = own, C_own
    else:
        the_basis = basis
        C = _reexpress_exact(basis, names, [e for _, e in items], exprs)
        if C is None:  # a basis defined by (M, m(0)) alone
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
    _verify(the_basis, A3, C3, n, a_shape, c_shape, names, exprs, (own, C_own, blocks))
    return the_basis, A3, C3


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


def _reexpress_exact(target: KernelBasis, names, entries, exprs):
    """Coefficients in ``target`` of the entries, solved exactly in the exponential-polynomial
    coordinates (:mod:`~krasovskii._model.exact_modes`); None when ``target`` has no
    functions (only (M, m(0))).  An entry outside the span is refused, never fitted."""
    if target.exact is not None:
        funcs = list(target.exact.expressions())
    elif target.expressions is not None:
        funcs = [_decimal_expr(sp.sympify(e)) for e in target.expressions]
    else:
        return None
    from .expressions import parse_expression
    from .exact_modes import Undecided, Unsupported, exact_terms, solve_in_span, term_text
    exact_entries = [parse_expression(e, name=nm, exact=True) if isinstance(e, str)
                     else _decimal_expr(ex) for nm, e, ex in zip(names, entries, exprs)]
    try:
        values, _d, rates = exact_terms(funcs + exact_entries)
        X, problem = solve_in_span(values[:len(funcs)], values[len(funcs):])
    except (Unsupported, Undecided, ValueError):
        return None
    if problem is not None and problem[0] == "outside":
        _, i, key, left = problem
        raise KernelError(
            f"{names[i]}: {exprs[i]} is not in the span of the basis {target.name or target} "
            f"(it leaves {float(sp.N(left, 17)):.3g}*{term_text(key, rates)}); omit basis= to "
            "derive one, or use project_onto_basis for an approximation")
    if problem is not None:
        return None
    from .exact_modes import exact_float
    return np.array([[exact_float(sp.simplify(x) if not x.is_Rational else x) for x in row]
                     for row in X], dtype=float)


def _decimal_expr(ex):
    return ex.xreplace({f: sp.Rational(repr(float(f))) for f in ex.atoms(sp.Float)})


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


def _verify(basis, A3, C3, n, a_shape, c_shape, names, exprs, derived):
    """The numerical check of :func:`kernel_coefficients` (see its Notes)."""
    own, C_own, blocks = derived
    r = min(_check_range(own), _check_range(basis))
    taus = np.linspace(-r, 0.0, _CHECK_POINTS)
    # the scale of each entry: sum of |coefficient| x (norm of the function's mode block)
    mv = basis(taus)                                                # (k, rho)
    mv_own = mv if own is basis else own(taus)
    env = _amplitudes(mv_own, blocks) @ np.abs(C_own.T)             # (k, entries)
    lam = np.max(np.abs(np.linalg.eigvals(basis.M)))
    tol = _CHECK_TOL * (1.0 + lam * np.abs(taus) / _CHECK_PHASE)    # (k,)
    with np.errstate(all="ignore"):
        funcs = sp.lambdify(TAU, list(exprs), "numpy")
        vals = funcs(taus)
    ref = np.column_stack([np.broadcast_to(np.asarray(v, dtype=float), taus.shape)
                           for v in vals])
    # A3 (m(tau) (x) I_n), entry (i, j) = sum_l m_l(tau) A3[i, l n + j]  (as A3_tilde)
    rho = basis.rho
    got = []
    for shape, X in ((a_shape, A3), (c_shape, C3)):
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

