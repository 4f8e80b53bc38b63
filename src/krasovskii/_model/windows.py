"""Integrals of a kernel basis over the window [-r, 0], in closed form.

Pure functions of the pair (M, m(0)) of eq (2) and the window length r; the caching and
the choice of method per basis live in :class:`~krasovskii._model.basis.KernelBasis`.

* the Gram matrix F^{-1} = int_{-r}^0 m m^T dtau (eq 15) and m(-r), by Van Loan's block
  exponential, recomputed in extended precision when the product cancels;
* J(s) = int_{-r}^0 e^{s tau} m(tau) dtau by one block exponential of size rho + 2 where
  |s| r is large, and by composite Gauss-Legendre quadrature where |s| r is moderate (the
  closed form cancels there: 1e-6 relative error for a polynomial basis at r = 200);
* the growth max ||m(tau)|| / ||m(0)|| over the window (the limit ``kernel_growth`` of
  :mod:`krasovskii._limits`, checked by the basis before any of the above): sampled on 33
  points (:func:`window_growth`), after a closed-form upper bound (:func:`growth_modes`,
  :func:`growth_upper`) that settles the check without sampling when it is far below the
  limit (a bound monotone in r: a sweep pays for nothing at its fresh delays).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from .. import _limits as limits
from .._threads import arb_precision, mpmath_workdps
from .._limits import KernelLimitError

__all__ = ["van_loan_window", "van_loan_mp", "gram_mp", "laplace_window", "laplace_nodes",
           "window_growth", "check_growth", "growth_modes", "growth_upper"]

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


#: the largest condition number of the eigenvectors of M for the closed-form growth bound
_MODES_MAX_COND = 1e6


def growth_modes(M: np.ndarray, m0: np.ndarray):
    """The modes of m(tau) = sum_i V_i c_i e^{mu_i tau} (M = V diag(mu) V^{-1},
    c = V^{-1} m(0)) behind :func:`growth_upper`: ``(log w_i, Re mu_i, kappa)`` with
    w_i = ||V_i|| |c_i| and kappa = cond(V) ||M|| (the size of the rounding of the
    decomposition) and ||M||, or None when M is not safely diagonalisable (defective or
    nearly so, cond(V) > 1e6: polynomial bases) or the modes do not reproduce m(0)."""
    M = np.asarray(M, dtype=float)
    m0 = np.asarray(m0, dtype=float)
    with np.errstate(all="ignore"):
        try:
            mu, V = np.linalg.eig(M)
            sv = np.linalg.svd(V, compute_uv=False)
            if not (sv[-1] > 0 and sv[0] / sv[-1] <= _MODES_MAX_COND):
                return None
            c = np.linalg.solve(V, m0.astype(complex))
        except (np.linalg.LinAlgError, ValueError):
            return None
        n0 = float(np.linalg.norm(m0))
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(mu)) and n0 > 0
                and float(np.linalg.norm(V @ c - m0)) <= 1e-10 * n0):
            return None
        w = np.linalg.norm(V, axis=0) * np.abs(c)
        keep = w > 0
        nM = float(np.linalg.norm(M, 2))
    # plain floats: the bound is evaluated at every fresh delay, a few modes each
    return (np.log(w[keep]).tolist(), mu.real[keep].tolist(), float(sv[0] / sv[-1]) * nM, nM)


def growth_upper(modes, L: float, b: float, norm_b: float) -> float:
    """log10 of an upper bound of max_{sigma in [-L, 0]} ||m(b + sigma)|| / ||m(b)||, in
    closed form from :func:`growth_modes` (inf when no bound is available).

    From m(tau) = sum_i V_i c_i e^{mu_i tau}: ||m(b + sigma)|| <= sum_i w_i e^{Re mu_i b}
    max(1, e^{-Re mu_i L}) for -L <= sigma <= 0 (each mode's modulus is monotone in
    sigma).  The bound is non-decreasing in L, and it is at least the growth the 33
    samples of :func:`window_growth` see, up to the rounding of the decomposition (about
    1e-16 kappa max(L, |b|) relative; inf is returned where that exceeds 1e-3).
    ``norm_b`` is ||m(b)|| (||m(0)|| for the window [-L, 0]).

    Also inf unless every sample's norm stays well inside the range where its float
    evaluation neither underflows nor overflows (the samples lie within ||m(b)||
    e^{+-2 ||M|| L}; required: ||m(b)|| in [1e-30, 1e30] and 2 ||M|| L <= 250): there
    :func:`window_growth` reads an underflow or an overflow as an infinite growth, and so
    must the check.
    """
    if modes is None or not (1e-30 <= norm_b <= 1e30):
        return math.inf
    logw, re, kappa, nM = modes
    if not (kappa * max(L, abs(b)) * 1e-16 <= 1e-3 and 2.0 * nM * L <= 250.0):
        return math.inf
    e = [lw + x * b + max(0.0, -x * L) for lw, x in zip(logw, re)]
    top = max(e)
    if not math.isfinite(top):
        return math.inf
    log_u = top + math.log(math.fsum(math.exp(x - top) for x in e))
    return (log_u - math.log(norm_b)) / math.log(10.0)


def below_growth_limit(log10_bound: float) -> bool:
    """The closed-form bound is below half the limit ``kernel_growth``: the sampled
    check (:func:`check_growth` of :func:`window_growth`) passes, it need not be run."""
    return log10_bound + math.log10(2.0) <= math.log10(limits.value("kernel_growth"))


def check_growth(log10_growth: float, name: str, r: float) -> None:
    """Raise :class:`~krasovskii._limits.KernelLimitError` naming the basis and r if the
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
        growth = _fro(Em) * _fro(E[:rho, rho:]) / max(_fro(G), 1e-300)
        finite = bool(np.isfinite(E).all() and np.isfinite(G).all())
        if finite:
            cond = _cond(0.5 * (G + G.T))
    if not finite:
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
    if not np.isfinite(growth) or growth > 1e6 or not np.isfinite(cond) or cond > 1e6:
        G, Em = _window_mp(blk, r, rho, max(growth, cond if np.isfinite(cond) else 1e30))
    return G, Em, float(cond)


def _fro(X) -> float:
    """np.linalg.norm(X) of a real matrix (the same float: the sum of squares in the
    array's memory order), without its dispatch."""
    x = X.ravel(order="K")
    return float(np.sqrt(x.dot(x)))


def _cond(X) -> float:
    """np.linalg.cond(X) of a finite square matrix (the same float: the ratio of its
    extreme singular values, inf when singular), without its dispatch."""
    sv = np.linalg.svd(X, compute_uv=False)
    c = sv[0] / sv[-1]
    return float(c) if c == c else math.inf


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
    E = expm_mp(blk)
    Em = E[k:, k:].T
    return Em * E[:k, k:], Em * b0


def expm_mp(A):
    """``mpmath.expm(A)`` at mpmath's current precision, by python-flint's ``arb_mat.exp``
    (C; 20-45x faster than mpmath's pure-Python expm on the 10-20 order blocks of the
    degree >= 4 window data, issue 20).

    The entries go to balls exactly (each mpf is m 2^e), the exponential is computed with
    30 guard bits over mpmath's precision, and each midpoint is rounded to that precision:
    the rounding of the exact exponential to within the ball's radius (~2^-(prec+20)),
    the accuracy mpmath's own expm aims at.  Measured on random order-18 blocks at 50
    digits: equal to mpmath's result entry for entry.
    """
    import mpmath
    import flint

    n = A.rows

    def ball(x):
        sign, man, exp, _ = x._mpf_
        return flint.arb((-1) ** sign * int(man)) * flint.arb(2) ** int(exp) if man else \
            flint.arb(0)

    with arb_precision(mpmath.mp.prec + 30):
        E = flint.arb_mat([[ball(mpmath.mpf(A[i, j])) for j in range(A.cols)]
                           for i in range(n)]).exp()
        out = mpmath.matrix(n, n)
        for i in range(n):
            for j in range(n):
                m, e = E[i, j].mid().man_exp()
                out[i, j] = mpmath.ldexp(int(m), int(e))
    return out


def gram_mp(M: np.ndarray, m0: np.ndarray, r: float, dps: int = 40):
    """F^{-1} and m(-r) as mpmath matrices at ``dps`` digits (Van Loan, extended precision)."""
    import mpmath
    with mpmath_workdps(dps):
        return van_loan_mp(mpmath.matrix(M.tolist()), mpmath.matrix(m0.tolist()), r)


#: J(s) by quadrature where |s| r <= this; the closed form beyond (it is accurate to
#: ~1e-13 there and cancels below: tests/test_soundness_spectrum.py checks both regimes
#: against mpmath up to r = 200)
LAPLACE_QUADRATURE_ZR = 64.0
#: half-width c = (|s| + mu_max) L / 2 of e^{(s + mu) tau} on one quadrature panel of length L
_PANEL_C = 8.0
_MAX_PANELS = 64


def _log_cheb_tail(n: int, c: float) -> float:
    """log of a bound on the Chebyshev tail 2 sum_{k > n} I_k(c) of e^{c x}, |x| <= 1,
    relative to its size at x = 0: I_k(c) <= (c/2)^k / k! e^{c^2 / (4 (k + 1))} and the
    ratio of consecutive bounds is below c / (2 (n + 2)) (requires n + 2 > c)."""
    k = n + 1
    q = c / (2.0 * (k + 1))
    return (math.log(2.0) + k * math.log(c / 2.0) - math.lgamma(k + 1.0)
            + c * c / (4.0 * (k + 1)) - math.log1p(-q))


def laplace_nodes(M: np.ndarray, m0: np.ndarray, r: float, *, evaluator=None, tol=1e-17):
    """The composite Gauss-Legendre rule behind :func:`laplace_window`, or None.

    [-r, 0] is cut into P equal panels so that (|s| + mu_max) L / 2 <= 8 on each for
    |s| r <= :data:`LAPLACE_QUADRATURE_ZR` (mu_max the spectral radius of M); each panel
    gets the fewest nodes q for which the a-priori bound of the Chebyshev tail of
    e^{(s + mu) tau} beyond degree 2q - 2 - d (d = rho - 1 the degree of the polynomial
    factor; one more for dJ/ds) is below ``tol``: the rule integrates e^{s tau} m(tau) and
    tau e^{s tau} m(tau) to about ``tol`` relative to max |e^{s tau} m(tau)| on each
    panel, with no cancellation near s = 0 or where s I + M is singular.

    Returns
    -------
    (tau, w, mw, extra) : nodes (Q,), weights (Q,), w[:, None] * m(tau) (Q, rho) and the
    data of the resolvent form of :func:`laplace_window` (the scaling D = 1 / max |m_i|
    on the nodes, the scaled M~ = D M D^{-1}, ||M~||_2 and m(-r)); None when the basis
    grows too fast for a moderate rule (more than 64 panels).
    """
    rho = M.shape[0]
    with np.errstate(all="ignore"):
        mu = float(np.max(np.abs(np.linalg.eigvals(M)))) if rho else 0.0
    scale = float(np.max(np.abs(M), initial=0.0))
    nilpotent = rho > 0 and float(np.max(np.abs(np.linalg.matrix_power(
        M / max(scale, 1.0), rho)), initial=0.0)) < 1e-12
    if nilpotent:
        mu = 0.0
    if not math.isfinite(mu):
        return None
    mu += 1e-6 * scale  # (the eigenvalues of a defective M are inaccurate)
    P = max(1, int(math.ceil((LAPLACE_QUADRATURE_ZR + mu * r) / (2.0 * _PANEL_C))))
    if P > _MAX_PANELS:
        return None
    d = rho - 1
    q = 8
    while 2 * q - 1 - d <= _PANEL_C or _log_cheb_tail(2 * q - 3 - d, _PANEL_C) > math.log(tol):
        q += 1
    x, wx = np.polynomial.legendre.leggauss(q)
    L = r / P
    left = -r + L * np.arange(P)
    tau = (left[:, None] + 0.5 * L * (x[None, :] + 1.0)).ravel()
    w = np.tile(0.5 * L * wx, P)
    if evaluator is not None:
        m = np.asarray(evaluator(tau), dtype=float).reshape(tau.size, rho)
    elif nilpotent:  # m(tau) = sum_{j < rho} tau^j M^j m0 / j!, exactly a polynomial
        m = np.zeros((tau.size, rho))
        term = np.tile(m0.astype(float), (tau.size, 1))
        for j in range(rho):
            m += term
            term = (term @ M.T) * (tau[:, None] / (j + 1))
    else:
        m = sla.expm(tau[:, None, None] * M[None, :, :]) @ m0
    if evaluator is not None:
        m_r = np.asarray(evaluator(np.array([-r])), dtype=float).reshape(rho)
    elif nilpotent:
        m_r, term = np.zeros(rho), m0.astype(float)
        for j in range(rho):
            m_r, term = m_r + term, (M @ term) * (-r / (j + 1))
    else:
        m_r = sla.expm(-r * M) @ m0
    with np.errstate(all="ignore"):
        big = np.max(np.abs(m), axis=0)
        D = np.where(big > 0, 1.0 / big, 1.0)
        Mt = D[:, None] * M / D[None, :]
        nMt = float(np.linalg.norm(Mt, 2)) if rho else 0.0
    extra = {"D": D, "Mt": Mt, "nMt": nMt, "m_r": m_r, "m0": np.asarray(m0, float)}
    if not (np.all(np.isfinite(Mt)) and math.isfinite(nMt) and np.all(np.isfinite(m_r))):
        extra = None
    return tau, w, w[:, None] * m, extra


def _laplace_from_nodes(nodes, s, derivative):
    tau, _, mw, _ = nodes
    with np.errstate(all="ignore"):
        E = np.exp(np.multiply.outer(s, tau))
        J = E @ mw
        if not derivative:
            return J
        return J, E @ (tau[:, None] * mw)


def laplace_window(M: np.ndarray, m0: np.ndarray, s, r: float, *, derivative: bool = False,
                   nodes=False, evaluator=None):
    """J(s) = int_{-r}^0 e^{s tau} m(tau) dtau, and optionally dJ/ds.

    Where |s| r <= :data:`LAPLACE_QUADRATURE_ZR`: the composite Gauss-Legendre rule of
    :func:`laplace_nodes` (``nodes``: that rule, precomputed by a caller that caches it;
    ``evaluator``: a stable evaluation of m for it), whose a-priori error bound is at
    rounding level there.  Elsewhere (and when the basis grows too fast for the rule) the
    closed form through one block exponential of size rho + 2,
    expm([[-(sI + M), m0, 0], [0, 0, 1], [0, 0, 0]] r): stable also where sI + M is
    singular (s = -eig(M)), where naive formulas (sI + M)^{-1}(...) break down, but it
    cancels for moderate |s| r when M is nilpotent with a large r (the polynomial part:
    a relative error 1e-6 at r = 200, s = 1e-3).
    """
    s_arr = np.asarray(s, dtype=complex)
    rho = M.shape[0]
    flat = s_arr.ravel()
    if nodes is False:
        nodes = laplace_nodes(M, m0, r, evaluator=evaluator)
    J = np.zeros((flat.size, rho), complex)
    dJ = np.zeros((flat.size, rho), complex) if derivative else None
    quad = np.zeros(flat.size, bool)
    if nodes is not None:
        quad = np.abs(flat) * r <= LAPLACE_QUADRATURE_ZR
        if np.any(quad):
            got = _laplace_from_nodes(nodes, flat[quad], derivative)
            if derivative:
                J[quad], dJ[quad] = got
            else:
                J[quad] = got
    rest = ~quad
    extra = nodes[3] if nodes is not None else None
    if extra is not None and np.any(rest):
        # (s I + M) J = m(0) - e^{-s r} m(-r) (integration by parts), solved in the
        # scaling D of the window where s I + M~ is well conditioned: |s| >= 4 ||M~||
        res = rest & (np.abs(flat) >= 4.0 * extra["nMt"])
        if np.any(res):
            got = _laplace_resolvent(extra, flat[res], r, derivative)
            if derivative:
                J[res], dJ[res] = got
            else:
                J[res] = got
            rest = rest & ~res
    if np.any(rest):
        got = _laplace_closed(M, m0, flat[rest], r, derivative)
        if derivative:
            J[rest], dJ[rest] = got
        else:
            J[rest] = got
    J = J.reshape(s_arr.shape + (rho,))
    if not derivative:
        return J
    return J, dJ.reshape(s_arr.shape + (rho,))


def _laplace_resolvent(extra, s, r, derivative):
    """J(s) = D^{-1} (s I + M~)^{-1} D (m(0) - e^{-s r} m(-r)), and dJ/ds from
    J + (s I + M) J' = r e^{-s r} m(-r), for |s| >= 4 ||M~|| (relative error of the solve
    below 2 eps cond, cond <= 5/3)."""
    D, Mt, m0, m_r = extra["D"], extra["Mt"], extra["m0"], extra["m_r"]
    rho = Mt.shape[0]
    with np.errstate(all="ignore"):
        A = s[:, None, None] * np.eye(rho)[None] + Mt[None].astype(complex)
        e = np.exp(-r * s)
        rhs = (D * m0)[None, :] - e[:, None] * (D * m_r)[None, :]
        Jt = np.linalg.solve(A, rhs[..., None])[..., 0]
        if not derivative:
            return Jt / D
        dJt = np.linalg.solve(A, ((r * e)[:, None] * (D * m_r)[None, :] - Jt)[..., None])[..., 0]
    return Jt / D, dJt / D


def _laplace_closed(M, m0, flat, r, derivative):
    """The block-exponential closed form of :func:`laplace_window` for a flat array s."""
    rho = M.shape[0]
    blk = np.zeros((flat.size, rho + 2, rho + 2), dtype=complex)
    blk[:, :rho, :rho] = -M[None, :, :]
    idx = np.arange(rho)
    blk[:, idx, idx] -= flat[:, None]
    blk[:, :rho, rho] = m0
    blk[:, rho, rho + 1] = 1.0
    E = sla.expm(blk * r)
    J = E[:, :rho, rho]
    if not derivative:
        return J
    # int_0^r u e^{Bu} m0 du = r E12 - E13 ;  dJ/ds = -that
    return J, -(r * E[:, :rho, rho] - E[:, :rho, rho + 1])
