"""Integrals of a kernel basis over the window [-r, 0], in closed form.

Pure functions of the pair (M, m(0)) of eq (2) and the window length r; the caching and
the choice of method per basis live in :class:`~krasovskii.model.basis.KernelBasis`.

* the Gram matrix F^{-1} = int_{-r}^0 m m^T dtau (eq 15) and m(-r), by Van Loan's block
  exponential, recomputed in extended precision when the product cancels;
* J(s) = int_{-r}^0 e^{s tau} m(tau) dtau by one block exponential of size rho + 2.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from .._threads import mpmath_workdps

__all__ = ["van_loan_window", "gram_mp", "laplace_window"]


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
    E = sla.expm(blk * r)
    Em = E[rho:, rho:].T  # expm(-M r)
    G = Em @ E[:rho, rho:]
    # Rounding in the product is about eps |Em| |E12|; for strongly non-normal M that
    # cancels: recompute the same closed form in extended precision (rare: high-degree
    # quasi-polynomial bases).
    growth = np.linalg.norm(Em) * np.linalg.norm(E[:rho, rho:]) / max(np.linalg.norm(G), 1e-300)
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


def gram_mp(M: np.ndarray, m0: np.ndarray, r: float, dps: int = 40):
    """F^{-1} and m(-r) as mpmath matrices at ``dps`` digits (Van Loan, extended precision)."""
    import mpmath
    rho = M.shape[0]
    with mpmath_workdps(dps):
        Mm = mpmath.matrix(M.tolist())
        m0m = mpmath.matrix(m0.tolist())
        blk = mpmath.zeros(2 * rho, 2 * rho)
        for i in range(rho):
            for j in range(rho):
                blk[i, j] = Mm[i, j] * r
                blk[i, rho + j] = m0m[i] * m0m[j] * r
                blk[rho + i, rho + j] = -Mm[j, i] * r
        E = mpmath.expm(blk)
        Em = E[rho:, rho:].T
        G = Em * E[:rho, rho:]
        mr = Em * m0m
    return G, mr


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
