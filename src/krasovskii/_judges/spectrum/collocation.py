"""Stage 1: Chebyshev collocation of the infinitesimal generator of the solution semigroup.

The nodes are theta_0 = 0 > ... > theta_N = -H, H the history the system reads (H = r
for the paper's model; below, r stands for H) (Breda, Maset & Vermiglio, "Pseudospectral
differencing methods for characteristic roots of delay differential equations", SIAM J.
Sci. Comput. 27 (2005) 482-495; and "Stability of linear delay differential equations",
Springer 2015).  Rows 1..N of the matrix are the differentiation matrix (x) I_n; row 0 is
the right-hand side of the equation applied to the interpolating polynomial:
A1 at node 0, A2 at node N and sum_k [int_{-r}^0 A3~(tau) l_k(tau) dtau] at node k
(l_k the Lagrange polynomials), the integrals by Gauss-Legendre quadrature.  With several
delays (issue 17) each A_k acts on the interpolated value at -h_k (the row l_k(-h_k),
:func:`delay_row`) and each kernel is integrated on its own window
(:func:`segment_weights`).

This module holds what depends only on (N, r) or (basis, r, N) -- nodes, differentiation
matrix, block rows 1..N, the quadrature weights W[k, i] = int m_i l_k, all cached -- and
the resolution: N intervals resolve every eigenvalue with |s| r up to about rho_max(N)
(the Chebyshev interpolation error of e^{s theta} on [-r, 0] is below 1e-6 there).  Row 0
and the eigenvalues are assembled by :meth:`CharacteristicProblem.collocation_eigenvalues`
(:mod:`.characteristic`), which knows the system.
"""

from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np

from ... import _limits as limits
from ..._model.basis import KernelBasis
from .caches import basis_cache, gauss, lru_get, round_up
from .transform import kernel_transform


#: smallest number of collocation intervals chosen automatically
N_MIN = 20
#: n (N + 1) of the first automatic try
FIRST_MATRIX_SIZE = 800
#: n (N + 1) of the search for unstable roots when the root bound shows that completeness
#: is out of reach
SEARCH_MATRIX_SIZE = 400
#: n (N + 1) <= this when N is chosen automatically (inside ``limits.lifted()``: the
#: documented limit ``collocation_size``).  The cost of the dense eigenvalue problem
#: (LAPACK geev, ~25 m^3 flops), CPU seconds on one core of the project's machine
#: (``benchmarks/spectrum_collocation.py``): 0.3 s at m = 800, 2 s at 1600, 7 s at 2400,
#: 30 s at 4000 (the wall time was 3-5 times that with the machine shared).  1600 is the
#: cost accepted without asking (``--force`` accepts 4000); it is never tried when the
#: lower bound R(alpha*) r of what completeness needs already shows it cannot suffice.
MAX_MATRIX_SIZE = 1600
#: Chebyshev interpolation error of e^{s theta} accepted inside the trusted region
RESOLUTION_TOL = 1e-6
_CHEB_CACHE: OrderedDict = OrderedDict()


_UNIT_CACHE: OrderedDict = OrderedDict()  # per N: what does not depend on r
_LAGRANGE_CACHE: OrderedDict = OrderedDict()  # per (N, Q): l_k at the Gauss nodes
#: largest Lagrange table kept (entries): the collocation quadrature of a delay reuses
#: the one of the same (N, Q) at every other delay
_LAGRANGE_MAX_ENTRIES = 1 << 20


def _chebyshev_unit(N: int):
    """x_j = cos(j pi/N), the differentiation matrix on [-1, 1] and the barycentric
    weights: what depends on N only (cached; read-only)."""
    def make():
        j = np.arange(N + 1)
        x = np.cos(np.pi * j / N)
        c = np.ones(N + 1)
        c[0] = c[-1] = 2.0
        c *= (-1.0) ** j
        dX = x[:, None] - x[None, :]
        D = np.outer(c, 1.0 / c) / (dX + np.eye(N + 1))
        D -= np.diag(D.sum(axis=1))
        w = (-1.0) ** j
        w[0] *= 0.5
        w[-1] *= 0.5
        for a in (x, D, w):
            a.setflags(write=False)
        return x, D, w
    return lru_get(_UNIT_CACHE, N, make, size=8)


def _chebyshev(N: int, r: float):
    """Nodes theta_j = (r/2)(cos(j pi/N) - 1), the differentiation matrix, barycentric weights."""
    def make():
        x, D, w = _chebyshev_unit(N)
        theta = 0.5 * r * (x - 1.0)
        theta[0], theta[-1] = 0.0, -r
        return theta, D * (2.0 / r), x, w
    return lru_get(_CHEB_CACHE, (N, r), make)


def _lagrange_blocks(N: int, Q: int, xg: np.ndarray, step: int):
    """The Lagrange matrices l_k(xg[a:a + step]) of the Chebyshev nodes for every block a
    of the Gauss nodes xg (Q of them): independent of r, so cached per (N, Q) when small
    (None when not cached: the caller makes them block by block)."""
    if (N + 1) * Q > _LAGRANGE_MAX_ENTRIES:
        return None

    def make():
        x, _, w = _chebyshev_unit(N)
        out = []
        for a in range(0, xg.size, step):
            L = _lagrange_matrix(xg[a:a + step], x, w)
            L.setflags(write=False)
            out.append(L)
        return out
    return lru_get(_LAGRANGE_CACHE, (N, Q, step), make, size=8)


def _lagrange_matrix(t, x, w):
    """L[q, k] = l_k(t_q) for the nodes x with barycentric weights w (second form)."""
    diff = t[:, None] - x[None, :]
    exact = diff == 0
    hits = np.count_nonzero(exact)  # (a node hit exactly: rare)
    if hits:
        diff[exact] = 1.0
    C = w[None, :] / diff
    L = C / np.add.reduce(C, axis=1, keepdims=True)  # (C.sum: the same reduction)
    if hits:
        for q in np.flatnonzero(exact.any(axis=1)):
            L[q] = exact[q].astype(float)
    return L


def collocation_data(basis: KernelBasis, r: float, N: int):
    """What depends only on (basis, r, N): nodes, D, W[k, i] = int m_i l_k, quadrature."""
    def make():
        theta, D, x, w = _chebyshev(N, r)
        tr = kernel_transform(basis, r)
        # exact for polynomials of degree 2Q - 1 >= N + (degree resolving m on [-r, 0])
        Q = round_up(N + 24 + int(math.ceil(1.5 * r * tr.mu_max)))
        xg, wg = gauss(Q, f"collocation quadrature at r = {r:g}, N = {N}")
        tau = 0.5 * r * (xg - 1.0)
        wq = 0.5 * r * wg
        mq = tr.m(tau)  # (Q, rho), all nodes at once
        W = np.zeros((N + 1, mq.shape[1]))
        # l_k at tau_q (same affine map), a block of nodes at a time (bounded memory)
        step = max(1, (1 << 22) // (N + 1))
        blocks = _lagrange_blocks(N, Q, xg, step)
        for i, a in enumerate(range(0, xg.size, step)):
            L = blocks[i] if blocks is not None else _lagrange_matrix(xg[a:a + step], x, w)
            W += L.T @ (wq[a:a + step, None] * mq[a:a + step])  # (N+1, rho)
        return {"theta": theta, "D": D, "W": W}
    return lru_get(basis_cache(basis), ("colloc", r, N), make)


def segment_weights(seg, H: float, N: int) -> np.ndarray:
    """W[k, i] = int_a^b m_i(tau) l_k(tau) dtau for a window [a, b] of [-H, 0].

    ``seg`` is a :class:`~.transform.SegmentTransform`; l_k are the Lagrange polynomials
    of the Chebyshev nodes on [-H, 0].  The window [-H, 0] itself is
    :func:`collocation_data` (the paper's); any other by Gauss-Legendre on [a, b], exact
    for polynomials of degree 2Q - 1 >= N + (the degree resolving m on the window).
    Cached on the basis per (a, b, H, N).
    """
    if seg.b == 0.0 and seg.L == H:
        return collocation_data(seg.basis, H, N)["W"]

    def make():
        _, _, x, w = _chebyshev(N, H)
        L, b = seg.L, seg.b
        Q = round_up(N + 24 + int(math.ceil(1.5 * L * seg.mu_max)))
        xg, wg = gauss(Q, f"collocation quadrature on [{seg.a:g}, {b:g}], N = {N}")
        tau = b + 0.5 * L * (xg - 1.0)
        wq = 0.5 * L * wg
        mq = seg.m(tau)  # (Q, rho)
        xe = np.clip(2.0 * tau / H + 1.0, -1.0, 1.0)  # the Chebyshev coordinate of tau
        W = np.zeros((N + 1, mq.shape[1]))
        step = max(1, (1 << 22) // (N + 1))
        for i in range(0, xg.size, step):
            Lm = _lagrange_matrix(xe[i:i + step], x, w)
            W += Lm.T @ (wq[i:i + step, None] * mq[i:i + step])
        return W
    return lru_get(basis_cache(seg.basis), ("colloc_segment", seg.a, seg.b, H, N), make)


def delay_row(N: int, H: float, h: float) -> np.ndarray:
    """l_k(-h), k = 0..N: the interpolated value at theta = -h of the Chebyshev nodes on
    [-H, 0] (a delayed value between the nodes), cached."""
    def make():
        _, _, x, w = _chebyshev(N, H)
        xe = min(max(1.0 - 2.0 * h / H, -1.0), 1.0)
        row = _lagrange_matrix(np.array([xe]), x, w)[0]
        row.setflags(write=False)
        return row
    return lru_get(_CHEB_CACHE, ("delay", N, H, h), make)


def derivative_rows(N: int, r: float, n: int) -> np.ndarray:
    """The collocation matrix with rows 1..N filled (D (x) I_n) and block row 0 zero."""
    def make():
        _, D, _, _ = _chebyshev(N, r)
        A = np.zeros(((N + 1) * n, (N + 1) * n))
        # (n = 1: D itself, which is what the Kronecker product with [[1.0]] gives)
        A[n:, :] = D[1:, :] if n == 1 else np.kron(D[1:, :], np.eye(n))
        A.setflags(write=False)
        return A
    return lru_get(_CHEB_CACHE, ("rows", N, r, n), make)


# ====================================================================== resolution
def resolved_rho(N: float, tol: float = RESOLUTION_TOL) -> float:
    """The largest |s| r resolved by N intervals: (rho/4)^N / N! = tol.

    ``tol`` is the accepted interpolation error of e^{s theta} relative to its maximum on
    [-r, 0]; the default suits data of the size of the roots, :meth:`CharacteristicProblem.resolution_tol`
    is smaller when the delayed terms are much larger than the roots.
    """
    return 4.0 * math.exp((math.log(tol) + math.lgamma(N + 1.0)) / N)


def N_for(rho: float, n: int, N_cap: int = None, tol: float = RESOLUTION_TOL) -> int:
    """The smallest N >= N_MIN resolving |s| r <= rho (capped by ``N_cap``)."""
    if N_cap is None:
        N_cap = automatic_N_cap(n)
    if not rho <= resolved_rho(N_cap, tol):  # also NaN
        return N_cap
    N = N_MIN
    while N < N_cap and resolved_rho(N, tol) < rho:
        N1 = int(math.ceil(N * 1.15))
        N = N1 if resolved_rho(N1, tol) < rho else N + 1
    return min(N, N_cap)


def N_needed(rho: float, tol: float = RESOLUTION_TOL) -> float:
    """The smallest N (a float, not capped) with rho_max(N) >= rho; inf if rho is not finite."""
    if not math.isfinite(rho):
        return math.inf
    if rho <= resolved_rho(N_MIN, tol):
        return float(N_MIN)
    if rho > 1e12:  # (N!)^(1/N) ~ N / e: rho_max(N) ~ 4 N / e
        return float(math.ceil(rho * math.e / 4.0))
    lo, hi = float(N_MIN), max(2.0 * N_MIN, rho)
    while resolved_rho(hi, tol) < rho:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if resolved_rho(mid, tol) < rho:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 0.5:
            break
    return float(math.ceil(hi))


def automatic_N_cap(n: int, size: int = None) -> int:
    """The largest automatic N for state dimension n: n (N + 1) <= size (default: the
    automatic cap, :data:`MAX_MATRIX_SIZE`, or the documented limit ``collocation_size``
    inside ``limits.lifted()``)."""
    if size is None:
        size = int(limits.value("collocation_size")) if limits.is_lifted() else MAX_MATRIX_SIZE
    return max(N_MIN, size // n - 1)
