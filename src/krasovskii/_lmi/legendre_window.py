"""The numerics of the Legendre-augmented window data (:mod:`.augmented`).

Closed forms of the orthonormal Legendre polynomials on [-r, 0]; their cross Gram matrix
with a kernel basis (Gauss-Legendre for polynomial bases, one Van Loan exponential
otherwise); the orthonormalisation of the added functions against the kernel basis; and
the Gram matrix and end values of the final data themselves (Van Loan in float64, in ball
arithmetic when the product cancels), so that F is exact for the basis the numbers
describe.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.linalg as sla

from .._threads import arb_precision, mpmath_workdps
from .._errors import KernelError
from .._model.windows import van_loan_mp

__all__ = ["legendre_window", "cross_gram", "blocks", "assemble_float", "assemble_mp",
           "PIVOT_MIN", "GROWTH_MAX"]

#: the smallest eigenvalue of the Gram matrix of the added functions' residuals (outside
#: span(m)) for which the orthonormalisation is done in float64 (its errors, amplified by
#: the inverse, only degrade the conditioning: F is computed from the final data); below
#: it, extended precision
PIVOT_MIN = 1e-9


def legendre_window(D: int, r: float):
    """The orthonormal Legendre polynomials l^_0 ... l^_D on [-r, 0] in closed form.

    Returns
    -------
    (L, l0, lr)
        dl^/dtau = L l^ (strictly lower triangular), l^(0), l^(-r); their Gram matrix on
        [-r, 0] is the identity (Remark 2: int l_j^2 = r / (2j + 1)).
    """
    j = np.arange(D + 1)
    s = np.sqrt((2 * j + 1) / r)
    L = np.zeros((D + 1, D + 1))
    for jj in range(D + 1):
        for ii in range(jj - 1, -1, -2):
            L[jj, ii] = 2.0 * np.sqrt((2 * jj + 1) * (2 * ii + 1)) / r
    return L, s, np.where(j % 2 == 0, 1.0, -1.0) * s


@lru_cache(maxsize=32)
def _shift_back(D: int) -> np.ndarray:
    """expm(-(L r)^T), independent of r (L r is), computed once in extended precision."""
    import mpmath
    with mpmath_workdps(40):
        Lr = mpmath.zeros(D + 1, D + 1)
        for jj in range(D + 1):
            for ii in range(jj - 1, -1, -2):
                Lr[ii, jj] = -2 * mpmath.sqrt((2 * jj + 1) * (2 * ii + 1))  # -(L r)^T
        term, out = mpmath.eye(D + 1), mpmath.eye(D + 1)
        for p in range(1, D + 1):  # nilpotent: the series ends
            term = term * Lr / p
            out = out + term
        return np.array(out.tolist(), dtype=float)


def cross_gram(basis, r, D, L, l0, *, exact_needed: bool):
    """X = int_{-r}^0 m(tau) l^(tau)^T dtau (rho x (D+1)), and whether it is accurate.

    Polynomial bases: Gauss-Legendre quadrature, exact.  Otherwise Van Loan:
    E = expm([[-M, m0 l^(0)^T], [0, L^T]] r) gives E12 = X expm(L^T r), X = E12 expm(-L^T r).
    """
    rho = basis.rho
    if basis._nilpotent():
        x, w = np.polynomial.legendre.leggauss((rho + D) // 2 + 2)
        tau = 0.5 * r * (x - 1.0)
        mv = basis(tau)
        lv = np.polynomial.legendre.legval(2.0 * (tau + r) / r - 1.0, np.eye(D + 1)).T
        lv = lv * np.sqrt((2 * np.arange(D + 1) + 1) / r)
        return (mv * (0.5 * r * w)[:, None]).T @ lv, True
    blk = np.zeros((rho + D + 1, rho + D + 1))
    blk[:rho, :rho] = -basis.M
    blk[:rho, rho:] = np.outer(basis.m0, l0)
    blk[rho:, rho:] = L.T
    E12 = sla.expm(blk * r)[:rho, rho:]
    K = _shift_back(D)
    X = E12 @ K
    growth = np.linalg.norm(E12) * np.linalg.norm(K) / max(np.linalg.norm(X), 1e-300)
    ok = np.isfinite(growth) and growth <= 1e6 and not exact_needed
    return X, ok


def blocks(Mt, m0t, mrt, coupling, L, l0, lr, J):
    rho, a = Mt.shape[0], len(J)
    Mb = np.zeros((rho + a, rho + a))
    Mb[:rho, :rho] = Mt
    Jl = list(J)
    for t, j in enumerate(J):
        Mb[rho + t, :rho] = coupling[t]
        Mb[rho + t, rho:] = L[j, Jl]
    return Mb, np.concatenate([m0t, l0[Jl]]), np.concatenate([mrt, lr[Jl]])


def assemble_float(Mb, b0, br, r, Fm, Gm, CJ):
    """Orthonormalise [m~; l^_J] (derivative matrix ``Mb``, values ``b0``, ``br``) against
    m~: l~ = L2^{-1} (l^_J - P^T m~), P = F CJ, L2 L2^T = I - CJ^T P.

    The orthonormalisation only has to be good enough to condition the LMIs; exactness
    comes after it: F and b(-r) are those of the final (rounded) data themselves, by
    Van Loan's exponential (in extended precision when it cancels,
    :func:`~krasovskii._model.windows.van_loan_window`).  None when the residuals are too
    close to span(m~) for float64 (then :func:`assemble_mp`).
    """
    rho, a = Gm.shape[0], CJ.shape[1]
    if not np.any(CJ):  # polynomial kernel basis: already orthonormal, data in closed form
        return Mb, b0, br, np.linalg.inv(sla.block_diag(Gm, np.eye(a)))
    P = Fm @ CJ
    R = np.eye(a) - CJ.T @ P
    R = 0.5 * (R + R.T)
    if float(np.linalg.eigvalsh(R)[0]) < PIVOT_MIN:
        return None
    L2 = np.linalg.cholesky(R)
    L2i = sla.solve_triangular(L2, np.eye(a), lower=True)
    T2 = np.block([[np.eye(rho), np.zeros((rho, a))], [-L2i @ P.T, L2i]])
    T2i = np.block([[np.eye(rho), np.zeros((rho, a))], [P.T, L2]])
    Mu = T2 @ Mb @ T2i
    bu = T2 @ b0
    Mu[:rho, :rho], Mu[:rho, rho:], bu[:rho] = Mb[:rho, :rho], 0.0, b0[:rho]
    G, bru = _final_window(Mu, bu, r)
    return Mu, bu, bru, np.linalg.inv(0.5 * (G + G.T))


#: cancellation (|e^{-M r}| |E12| / |G|) of the float64 Van Loan product accepted for the
#: final data: rounding then stays near 1e-12, far under the certificate's margins
GROWTH_MAX = 1e4


def _final_window(M, b0, r):
    """Gram matrix and b(-r) of the functions e^{M tau} b0 described by the final data:
    Van Loan in float64, or in extended precision when the product cancels."""
    k = M.shape[0]
    blk = np.zeros((2 * k, 2 * k))
    blk[:k, :k] = M
    blk[:k, k:] = np.outer(b0, b0)
    blk[k:, k:] = -M.T
    E = sla.expm(blk * r)
    Em = E[k:, k:].T
    G = Em @ E[:k, k:]
    growth = np.linalg.norm(Em) * np.linalg.norm(E[:k, k:]) / max(np.linalg.norm(G), 1e-300)
    if np.isfinite(growth) and growth <= GROWTH_MAX:
        return G, Em @ b0
    dps = 30 + (int(np.ceil(np.log10(growth))) if np.isfinite(growth) else 30)
    try:
        return _van_loan_arb(M, b0, r, dps)
    except ImportError:  # pragma: no cover - python-flint is a dependency
        pass
    import mpmath
    with mpmath_workdps(dps):
        mp = lambda Z: mpmath.matrix(np.atleast_2d(Z).tolist())  # noqa: E731
        Gm, bm = van_loan_mp(mp(M), mp(b0.reshape(-1, 1)), mpmath.mpf(r))
        return np.array(Gm.tolist(), dtype=float), np.array(bm.tolist(), dtype=float).ravel()


def _van_loan_arb(M, b0, r, dps):
    """:func:`_final_window`'s Gram matrix and b(-r) in ball arithmetic (python-flint)."""
    import flint
    k = M.shape[0]
    # flint keeps its precision in one process-wide context: set under the lock every ball
    # computation of the package holds (the proofs, root validation), so that a proof in
    # another thread never runs at this precision (it was the mpmath lock, which they do
    # not take)
    with arb_precision(int(dps * 3.33) + 16):
        blk = np.zeros((2 * k, 2 * k))
        blk[:k, :k], blk[k:, k:] = M, -M.T
        A = flint.arb_mat(2 * k, 2 * k, [float(x) for x in blk.ravel()])
        bb = flint.arb_mat(k, 1, [float(x) for x in b0])
        Q = bb * bb.transpose()
        for i in range(k):  # the exact product b0 b0^T, not its float rounding
            for j in range(k):
                A[i, k + j] = Q[i, j]
        E = (A * flint.arb(r)).exp()
        Em = flint.arb_mat(k, k, [E[k + j, k + i] for i in range(k) for j in range(k)])
        E12 = flint.arb_mat(k, k, [E[i, k + j] for i in range(k) for j in range(k)])
        G, br = Em * E12, Em * bb
        tof = lambda X: np.array([[float(X[i, j].mid()) for j in range(X.ncols())]  # noqa: E731
                                  for i in range(X.nrows())])
        return tof(G), tof(br).ravel()


def assemble_mp(Mb, b0, rho, r):
    """The orthonormalisation of :func:`assemble_float` in extended precision, for
    nearly dependent windows.

    The Gram matrix of [m~; l^_J] as given by their derivative matrix ``Mb`` and values
    ``b0`` (float64, taken as exact) is computed at 40 digits, enough to orthonormalise
    residuals down to ~1e-30; F and b(-r) are then those of the final (rounded) data, as
    in :func:`assemble_float`.
    """
    import mpmath
    a = Mb.shape[0] - rho
    mp = lambda Z: mpmath.matrix(np.atleast_2d(Z).tolist())  # noqa: E731
    tof = lambda Z: np.array(Z.tolist(), dtype=float)  # noqa: E731
    with mpmath_workdps(40):
        rr = mpmath.mpf(r)
        Mm, bm = mp(Mb), mp(b0.reshape(-1, 1))
        G, _ = van_loan_mp(Mm, bm, rr)
        G11, G12, G22 = G[:rho, :rho], G[:rho, rho:], G[rho:, rho:]
        P = G11 ** -1 * G12
        R = G22 - G12.T * P
        R = (R + R.T) / 2
        try:
            L2 = mpmath.cholesky(R)
            small = min(L2[i, i] for i in range(a)) ** 2 < mpmath.mpf(10) ** -30
        except (ValueError, ZeroDivisionError):
            small = True
        if small:
            raise KernelError(
                f"the added polynomials are numerically in the span of the kernel basis on "
                f"[-{r:g}, 0]; use a lower degree")
        L2i = L2 ** -1
        T2, T2i = mpmath.eye(rho + a), mpmath.eye(rho + a)
        LP = L2i * P.T
        for t in range(a):
            for u in range(a):
                T2[rho + t, rho + u] = L2i[t, u]
                T2i[rho + t, rho + u] = L2[t, u]
            for i in range(rho):
                T2[rho + t, i] = -LP[t, i]
                T2i[rho + t, i] = P[i, t]
        Mu = tof(T2 * Mm * T2i)
        bu = tof(T2 * bm).ravel()
    Mu[:rho, :rho], Mu[:rho, rho:], bu[:rho] = Mb[:rho, :rho], 0.0, b0[:rho]
    G, bru = _final_window(Mu, bu, r)
    return Mu, bu, bru, np.linalg.inv(0.5 * (G + G.T))
