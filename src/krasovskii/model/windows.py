"""Integrals of a kernel basis over the window [-r, 0], in closed form.

Pure functions of the pair (M, m(0)) of eq (2) and the window length r; the caching and
the choice of method per basis live in :class:`~krasovskii.model.basis.KernelBasis`.

* the Gram matrix F^{-1} = int_{-r}^0 m m^T dtau (eq 15) and m(-r), by Van Loan's block
  exponential, recomputed in extended precision when the product cancels;
* J(s) = int_{-r}^0 e^{s tau} m(tau) dtau by one block exponential of size rho + 2;
* the growth max ||m(tau)|| / ||m(0)|| over the window (the limit ``kernel_growth`` of
  :mod:`krasovskii.limits`, checked by the basis before any of the above).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from .. import limits
from .._threads import mpmath_workdps
from ..limits import KernelLimitError

__all__ = ["van_loan_window", "van_loan_mp", "gram_mp", "laplace_window", "window_growth", "check_growth"]

_GROWTH_POINTS = 33


def window_growth(M: np.ndarray, m0: np.ndarray, r: float, *, evaluator=None) -> float:
    """log10 of max_{tau in [-r, 0]} ||m(tau)|| / ||m(0)|| (2-norms), on 33 points.

    m(-t) = e^{-M t} m0 = e^{alpha t} e^{-(M + alpha I) t} m0 with alpha the largest real
    part of the eigenvalues of -M (at least 0): the exponential factor is taken out
    analytically, so the result is finite (and the check cheap) even where m(-r) itself
    overflows a float.  With ``evaluator`` (a stable evaluation of m, e.g. Clenshaw for
    Legendre polynomials) the values come from it.  Returns inf if even the scaled values
    overflow (polynomial growth beyond 1e308).
    """
    t = np.linspace(0.0, r, _GROWTH_POINTS)
    n0 = float(np.linalg.norm(m0))
    with np.errstate(all="ignore"):
        if evaluator is not None:
            vals = np.asarray(evaluator(-t), dtype=float)
            logs = np.log10(np.linalg.norm(vals, axis=1))
        else:
            lam = np.linalg.eigvals(M)
            alpha = max(0.0, float(np.max(-lam.real))) if lam.size else 0.0
            shifted = M + alpha * np.eye(M.shape[0])
            E = sla.expm((-t)[:, None, None] * shifted[None, :, :])
            logs = alpha * t / np.log(10.0) + np.log10(np.linalg.norm(E @ m0, axis=1))
    if not np.all(np.isfinite(logs[1:])) or not np.isfinite(n0) or n0 == 0:
        return float("inf")
    return float(max(0.0, np.max(logs) - np.log10(n0)))


def check_growth(log10_growth: float, name: str, r: float) -> None:
    """Raise :class:`~krasovskii.limits.KernelLimitError` naming the basis and r if the
    growth 10^log10_growth exceeds the limit ``kernel_growth``.

    A basis that grows by more than the limit over the window (``exp(-800*tau)`` at
    r = 0.5 grows by e^400) has a Gram matrix (15) and m(-r) that overflow or lose every
    digit in float64: no LMI or spectrum of it means anything.
    """
    if log10_growth <= np.log10(limits.value("kernel_growth")):
        return
    if len(name) > 80:
        name = name[:77] + "..."
    g = log10_growth
    shown = "inf" if not np.isfinite(g) else f"{10 ** (g - np.floor(g)):.2g}e+{int(np.floor(g))}"
    limits.check("kernel_growth", np.inf, f"kernel basis {name} at r = {r:g}", shown=shown,
                 error=KernelLimitError)


def van_loan_window(M: np.ndarray, m0: np.ndarray, r: float):
    """F^{-1} = int_{-r}^0 m m^T dtau and expm(-M r), with the condition number of F^{-1}.

    With tau = -s, F^{-1} = int_0^r e^{-Ms} m0 m0^T e^{-M^T s} ds is read off
    E = expm([[M, m0 m0^T], [0, -M^T]] r) as E22^T E12; m(-r) = E22^T m0.

    Returns
    -------
    G : (rho, rho) ndarray
        F^{-1} (not yet symmetrised).
    Em : (rho, rho) ndarray
        expm(-M r).
    cond : float
        The 2-norm condition number of the symmetric part of G (inf if singular).
    """
    rho = M.shape[0]
    blk = np.zeros((2 * rho, 2 * rho))
    blk[:rho, :rho] = M
    blk[:rho, rho:] = np.outer(m0, m0)
    blk[rho:, rho:] = -M.T
    with np.errstate(all="ignore"):
        E = sla.expm(blk * r)
        Em = E[rho:, rho:].T  # expm(-M r)
        G = Em @ E[:rho, rho:]
        # Rounding in the product is about eps |Em| |E12|; for strongly non-normal M that
        # cancels: recompute the same closed form in extended precision (rare: high-degree
        # quasi-polynomial bases).
        growth = np.linalg.norm(Em) * np.linalg.norm(E[:rho, rho:]) / max(np.linalg.norm(G), 1e-300)
    if not (np.all(np.isfinite(E)) and np.all(np.isfinite(G))):
        # expm(M r) overflows although m decays over the window (e^{800 tau} at r = 1:
        # E11 = e^{800}); the extended-precision exponent range holds it
        G, Em = _window_mp(blk, r, rho, np.inf)
        with np.errstate(all="ignore"):
            cond = np.linalg.cond(0.5 * (G + G.T)) if np.all(np.isfinite(G)) else np.inf
        return G, Em, float(cond)
    # Nearly dependent functions on a short window (1, sin 12 tau, cos 12 tau at
    # r = 1e-3) make F^{-1} ill-conditioned; its small eigenvalues then carry a relative
    # error ~ eps cond(F^{-1}), which the orthonormalisation would turn into F != I.
    # Both cases: recompute in extended precision (rare, cached per r by the basis).
    with np.errstate(all="ignore"):
        cond = np.linalg.cond(0.5 * (G + G.T))
    if not np.isfinite(growth) or growth > 1e6 or not np.isfinite(cond) or cond > 1e6:
        G, Em = _window_mp(blk, r, rho, max(growth, cond if np.isfinite(cond) else 1e30))
    return G, Em, float(cond)


def _window_mp(blk, r, rho, growth):
    """The Van Loan exponential of :func:`van_loan_window` in extended precision."""
    import mpmath
    digits = 20 + int(np.ceil(np.log10(growth))) if np.isfinite(growth) else 60
    with mpmath_workdps(min(max(digits, 30), 120)):
        A = mpmath.matrix(blk.tolist()) * mpmath.mpf(r)
        E = mpmath.expm(A)
        Em = E[rho:, rho:].T
        G = Em * E[:rho, rho:]
        G = np.array(G.tolist(), dtype=float)
        Em = np.array(Em.tolist(), dtype=float)
    return G, Em


def van_loan_mp(M, b0, r):
    """Gram matrix int_{-r}^0 e^{M tau} b0 b0^T e^{M^T tau} dtau and e^{-M r} b0 of the
    functions described by the mpmath pair (M, b0), at the current mpmath precision
    (Van Loan's block exponential)."""
    import mpmath
    k = M.rows
    blk = mpmath.zeros(2 * k, 2 * k)
    for i in range(k):
        for j in range(k):
            blk[i, j] = M[i, j] * r
            blk[i, k + j] = b0[i] * b0[j] * r
            blk[k + i, k + j] = -M[j, i] * r
    E = mpmath.expm(blk)
    Em = E[k:, k:].T
    return Em * E[:k, k:], Em * b0


def gram_mp(M: np.ndarray, m0: np.ndarray, r: float, dps: int = 40):
    """F^{-1} and m(-r) as mpmath matrices at ``dps`` digits (Van Loan, extended precision)."""
    import mpmath
    with mpmath_workdps(dps):
        return van_loan_mp(mpmath.matrix(M.tolist()), mpmath.matrix(m0.tolist()), r)


def laplace_window(M: np.ndarray, m0: np.ndarray, s, r: float, *, derivative: bool = False):
    """J(s) = int_{-r}^0 e^{s tau} m(tau) dtau, and optionally dJ/ds.

    Closed form through one block exponential of size rho + 2,
    expm([[-(sI + M), m0, 0], [0, 0, 1], [0, 0, 0]] r): stable also where sI + M is
    singular (s = -eig(M)), where naive formulas (sI + M)^{-1}(...) break down.
    """
    s_arr = np.asarray(s, dtype=complex)
    rho = M.shape[0]
    flat = s_arr.ravel()
    blk = np.zeros((flat.size, rho + 2, rho + 2), dtype=complex)
    blk[:, :rho, :rho] = -M[None, :, :]
    idx = np.arange(rho)
    blk[:, idx, idx] -= flat[:, None]
    blk[:, :rho, rho] = m0
    blk[:, rho, rho + 1] = 1.0
    E = sla.expm(blk * r)
    J = E[:, :rho, rho].reshape(s_arr.shape + (rho,))
    if not derivative:
        return J
    # int_0^r u e^{Bu} m0 du = r E12 - E13 ;  dJ/ds = -that
    dJ = -(r * E[:, :rho, rho] - E[:, :rho, rho + 1])
    return J, dJ.reshape(s_arr.shape + (rho,))
