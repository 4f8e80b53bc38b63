"""The Legendre-augmented functional: the degree of the LMIs as a property of their data.

Lemma 5 and everything after it hold for any basis with dm/dtau = M m, so the kernel
basis m(tau) of Assumption 1 may be enlarged by functions with zero kernel coefficients
without changing the system.  At degree d >= 1 the LMIs use the basis

    [m; 1 if absent; l_1 ... l_d]      (Legendre polynomials on [-r, 0], eq 17),

whose span is span(m) + P_d (P_d: polynomials of degree <= d).  Lower powers already in
span(m) are not added twice: span(m) contains exactly P_k for some k >= -1 (both spaces are
closed under d/dtau), and the functions l_{k+1} ... l_d are added.  The feasible set at
degree d contains the one at d - 1 (the functional at d - 1 is the one at d with zero
blocks), so certified margins and gamma converge as d grows.  Degree 0 is the paper.

Two objects carry the degree:

* :func:`augmented_system`: the same system written in the basis [m; tau^{k+1} ... tau^d]
  with zero coefficients (an exact, r-independent description; the programs are built
  from it, so every builder stays as it is);
* :func:`augmented_window_data`: the per-r data of the LMIs in the basis
  [m~; l~] orthonormal on [-r, 0], where m~ = T m is the kernel basis orthonormalised as
  at degree 0 and l~ the added Legendre functions orthonormalised against it.  The data of
  the Legendre functions are closed-form polynomials in r (no matrix exponential): with
  l^_j = sqrt((2j + 1)/r) l_j, Gram = I, l^_j(0) = sqrt((2j+1)/r), l^_j(-r) = (-1)^j l^_j(0),
  dl^_j/dtau = sum_{i < j, j - i odd} 2 sqrt((2j+1)(2i+1))/r l^_i.  Only their cross Gram
  matrix with a non-polynomial kernel basis needs one block exponential (Van Loan), in
  extended precision when it cancels.

The judges (spectrum, frequency response, simulation) never see the added functions:
they take the system itself.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.linalg as sla

from .. import limits
from ..errors import KernelError, ValidationError
from ..model.basis import KernelBasis
from ..model.system import DelaySystem

__all__ = ["as_degree", "polynomial_chain", "added_functions", "augmented_system",
           "augmented_window_data", "legendre_window", "MAX_AUTO_DEGREE"]

#: default cap of ``degree="auto"`` (``--max-degree``)
MAX_AUTO_DEGREE = 6

#: the smallest eigenvalue of the Gram matrix of the added functions' residuals (outside
#: span(m)) for which the orthonormalisation is done in float64 (its errors, amplified by
#: the inverse, only degrade the conditioning: F is computed from the final data); below
#: it, extended precision
PIVOT_MIN = 1e-9


def as_degree(degree, field: str = "degree", *, allow_auto: bool = True):
    """Validate a degree: an int >= 0, or ``"auto"`` (when allowed).

    Raises
    ------
    ValidationError
        For anything else (negative, fractional, a bool, another string), and
        :class:`~krasovskii.limits.LimitError` above the documented ``lmi_degree`` limit.
    """
    if allow_auto and isinstance(degree, str) and degree.strip().lower() == "auto":
        return "auto"
    ok = isinstance(degree, (int, np.integer)) and not isinstance(degree, bool)
    if isinstance(degree, float) and degree.is_integer():
        ok, degree = True, int(degree)
    if not ok or degree < 0:
        expected = "a non-negative integer or 'auto'" if allow_auto else "a non-negative integer"
        raise ValidationError(f"{field}: expected {expected}, got {degree!r}")
    degree = int(degree)
    limits.check("lmi_degree", degree, field)
    return degree


# ----------------------------------------------------------------------------- P_k in span(m)
def polynomial_chain(basis: KernelBasis) -> tuple:
    """Coordinates of the powers of tau in span(m): ``c[p]`` with tau^p = c[p]^T m(tau).

    Algebraic, independent of r: the constant is in span(m) iff c^T M = 0 has a solution
    with c^T m(0) = 1; then tau^p is iff M^T c_p = p c_{p-1} has one with c_p^T m(0) = 0.
    The chain stops at the first power not in the span (its length is k + 1).
    """
    hit = basis._cache.get("polynomial_chain")
    if hit is not None:
        return hit
    M, m0, rho = basis.M, basis.m0, basis.rho
    scale = max(1.0, float(np.max(np.abs(M), initial=0.0)))
    chain = []
    U, s, Vt = np.linalg.svd(M.T)
    if s[-1] <= 1e-11 * scale:
        v = Vt[-1]
        if abs(v @ m0) > 1e-12 * max(1.0, float(np.abs(m0).max())):
            chain.append(v / (v @ m0))
    while chain and len(chain) < rho:
        p = len(chain)
        A = np.vstack([M.T, m0.reshape(1, -1)])
        rhs = np.concatenate([p * chain[-1], [0.0]])
        c, *_ = np.linalg.lstsq(A, rhs, rcond=None)
        res = float(np.abs(A @ c - rhs).max())
        if res > 1e-9 * (scale * float(np.abs(c).max()) + p * float(np.abs(chain[-1]).max())):
            break
        chain.append(c)
    out = tuple(chain)
    basis._cache["polynomial_chain"] = out
    return out


def added_functions(basis: KernelBasis, degree: int) -> tuple:
    """The Legendre indices j added at ``degree``: (k + 1, ..., degree), none at degree 0."""
    if not degree:
        return ()
    k = len(polynomial_chain(basis)) - 1
    return tuple(range(k + 1, int(degree) + 1))


def augmented_system(system: DelaySystem, degree: int) -> DelaySystem:
    """``system`` in the basis [m; tau^{k+1}, ..., tau^d] with zero kernel coefficients.

    The same system (A3~ and C3~ are unchanged); the LMI programs of degree d are built
    from it.  Returns ``system`` itself when nothing is added.
    """
    J = added_functions(system.basis, degree)
    if not J:
        return system
    b = system.basis
    chain = polynomial_chain(b)
    rho, a = b.rho, len(J)
    M = np.zeros((rho + a, rho + a))
    M[:rho, :rho] = b.M
    m0 = np.concatenate([b.m0, np.zeros(a)])
    for t, j in enumerate(J):
        row = rho + t
        if j == 0:
            m0[row] = 1.0
        elif j - 1 < len(chain):  # d/dtau tau^j = j tau^{j-1}, tau^{j-1} in span(m)
            M[row, :rho] = j * chain[j - 1]
        else:
            M[row, row - 1] = j
    exprs = None
    if b.expressions is not None:
        from ..model.expressions import TAU
        exprs = tuple(b.expressions) + tuple(TAU ** j for j in J)
    basis = KernelBasis(M=M, m0=m0, expressions=exprs,
                        name=f"{b.name or 'm'} + polynomials to degree {int(degree)}")
    n = system.n
    pad = lambda X: np.hstack([X, np.zeros((X.shape[0], n * a))])  # noqa: E731
    from dataclasses import replace
    return replace(system, A3=pad(system.A3), C3=pad(system.C3), basis=basis)


# ----------------------------------------------------------------------------- Legendre data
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
    with mpmath.workdps(40):
        Lr = mpmath.zeros(D + 1, D + 1)
        for jj in range(D + 1):
            for ii in range(jj - 1, -1, -2):
                Lr[ii, jj] = -2 * mpmath.sqrt((2 * jj + 1) * (2 * ii + 1))  # -(L r)^T
        term, out = mpmath.eye(D + 1), mpmath.eye(D + 1)
        for p in range(1, D + 1):  # nilpotent: the series ends
            term = term * Lr / p
            out = out + term
        return np.array(out.tolist(), dtype=float)


def _cross_gram(basis, r, D, L, l0, *, exact_needed: bool):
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


def augmented_window_data(system: DelaySystem, r: float, degree: int):
    """The :class:`~krasovskii.lmi.data.WindowData` of degree ``degree`` at delay ``r``.

    The basis used is [m~; l~]: m~ = T m as at degree 0 (first rho functions, carrying the
    kernel coefficients A3 (T^{-1} (x) I)), then the added l^_j (j = k+1 ... d)
    orthonormalised against m~ with zero coefficients.  In [m~; l^_J] coordinates
    d/dtau = [[M~, 0], [Lambda, L_JJ]], Lambda holding the parts of dl^_j/dtau on the
    l^_i (i <= k) that lie in span(m~) (their coordinates F C_i, C = int m~ l^^T).  F is
    the exact inverse Gram matrix of the basis used, as at degree 0.
    """
    from .data import WindowData, user_window, window_data
    b = system.basis
    J = added_functions(b, degree)
    if not J:
        from dataclasses import replace
        return replace(window_data(system, r), degree=int(degree))
    D, rho, a, n = int(degree), b.rho, len(J), system.n
    k = J[0] - 1
    T, Mt, m0t, mrt, A3t, C3t, Fm, Gm = user_window(system, r)
    base_exact = Gm is None
    if Gm is None:
        Gm = np.linalg.inv(Fm)
    L, l0, lr = legendre_window(D, r)
    X, ok = _cross_gram(b, r, D, L, l0, exact_needed=base_exact)
    poly = b._nilpotent()
    C = T @ X
    if poly:
        C[:, list(J)] = 0.0  # l^_j (j > k) is orthogonal to P_k = span(m): exactly zero
    coupling = [sum((L[j, i] * (Fm @ C[:, i]) for i in range(k + 1)), np.zeros(rho))
                for j in J]
    Mb, b0, br = _blocks(Mt, m0t, mrt, coupling, L, l0, lr, J)
    out = _assemble_float(Mb, b0, br, r, Fm, Gm, C[:, list(J)]) if (ok or poly) else None
    if out is None:  # cancellation in the exponential, or a nearly dependent window
        out = _assemble_mp(Mb, b0, rho, r)
    Mu, b0, br, F = out
    I = np.eye(n)
    kron = (lambda Z: np.asarray(Z, float)) if n == 1 else (lambda Z: np.kron(Z, I))  # noqa: E731
    pad = lambda Z: np.hstack([Z, np.zeros((Z.shape[0], n * a))])  # noqa: E731
    F = 0.5 * (F + F.T)
    return WindowData(r=r, T=T, M0=kron(b0.reshape(-1, 1)), Mr=kron(br.reshape(-1, 1)),
                      Mhat=kron(Mu), F=F, A3=pad(A3t), C3=pad(C3t), Fk=kron(F),
                      degree=D, added=a)


def _blocks(Mt, m0t, mrt, coupling, L, l0, lr, J):
    rho, a = Mt.shape[0], len(J)
    Mb = np.zeros((rho + a, rho + a))
    Mb[:rho, :rho] = Mt
    Jl = list(J)
    for t, j in enumerate(J):
        Mb[rho + t, :rho] = coupling[t]
        Mb[rho + t, rho:] = L[j, Jl]
    return Mb, np.concatenate([m0t, l0[Jl]]), np.concatenate([mrt, lr[Jl]])


def _assemble_float(Mb, b0, br, r, Fm, Gm, CJ):
    """Orthonormalise [m~; l^_J] (derivative matrix ``Mb``, values ``b0``, ``br``) against
    m~: l~ = L2^{-1} (l^_J - P^T m~), P = F CJ, L2 L2^T = I - CJ^T P.

    The orthonormalisation only has to be good enough to condition the LMIs; exactness
    comes after it: F and b(-r) are those of the final (rounded) data themselves, by
    Van Loan's exponential (in extended precision when it cancels,
    :func:`~krasovskii.model.windows.van_loan_window`).  None when the residuals are too
    close to span(m~) for float64 (then :func:`_assemble_mp`).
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
    with mpmath.workdps(dps):
        mp = lambda Z: mpmath.matrix(np.atleast_2d(Z).tolist())  # noqa: E731
        Gm, bm = _van_loan_mp(mp(M), mp(b0.reshape(-1, 1)), mpmath.mpf(r))
        return np.array(Gm.tolist(), dtype=float), np.array(bm.tolist(), dtype=float).ravel()


def _van_loan_arb(M, b0, r, dps):
    """:func:`_final_window`'s Gram matrix and b(-r) in ball arithmetic (python-flint)."""
    import flint
    k = M.shape[0]
    old = flint.ctx.prec
    flint.ctx.prec = int(dps * 3.33) + 16
    try:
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
    finally:
        flint.ctx.prec = old


def _van_loan_mp(M, b0, r):
    """Gram matrix int_{-r}^0 e^{M tau} b0 b0^T e^{M^T tau} dtau and e^{-M r} b0 of the
    functions described by the (mp) pair (M, b0), in the current mpmath precision."""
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


def _assemble_mp(Mb, b0, rho, r):
    """The orthonormalisation of :func:`_assemble_float` in extended precision, for
    nearly dependent windows.

    The Gram matrix of [m~; l^_J] as given by their derivative matrix ``Mb`` and values
    ``b0`` (float64, taken as exact) is computed at 40 digits, enough to orthonormalise
    residuals down to ~1e-30; F and b(-r) are then those of the final (rounded) data, as
    in :func:`_assemble_float`.
    """
    import mpmath
    a = Mb.shape[0] - rho
    mp = lambda Z: mpmath.matrix(np.atleast_2d(Z).tolist())  # noqa: E731
    tof = lambda Z: np.array(Z.tolist(), dtype=float)  # noqa: E731
    with mpmath.workdps(40):
        rr = mpmath.mpf(r)
        Mm, bm = mp(Mb), mp(b0.reshape(-1, 1))
        G, _ = _van_loan_mp(Mm, bm, rr)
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
