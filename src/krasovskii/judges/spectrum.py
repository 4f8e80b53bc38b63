"""Characteristic roots of the open-loop system (u = w = 0).

The characteristic matrix of eq (1) is

    Delta(s) = s I - A1 - A2 e^{-s r} - sum_i J_i(s) A3_i,
    J(s) = int_{-r}^0 e^{s tau} m(tau) dtau,

(A3 = [A3_1, ..., A3_rho], the blocks of :meth:`DelaySystem.kernel_blocks`), and the
characteristic roots are the zeros of det Delta(s).  They are computed in two stages:

1. **Collocation** of the infinitesimal generator of the solution semigroup on the
   Chebyshev nodes theta_0 = 0 > ... > theta_N = -r (Breda, Maset & Vermiglio, "Pseudospectral
   differencing methods for characteristic roots of delay differential equations", SIAM J.
   Sci. Comput. 27 (2005) 482-495; and "Stability of linear delay differential equations",
   Springer 2015).  Rows 1..N of the matrix are the differentiation matrix (x) I_n; row 0 is
   the right-hand side of the equation applied to the interpolating polynomial:
   A1 at node 0, A2 at node N and sum_k [int_{-r}^0 A3~(tau) l_k(tau) dtau] at node k
   (l_k the Lagrange polynomials), the integrals by Gauss-Legendre quadrature.
2. **Newton refinement** of every candidate on the exact equation det Delta(s) = 0,
   s <- s - 1 / trace(Delta(s)^{-1} Delta'(s)), with J(s) and dJ/ds in closed form (no
   quadrature).  A root is reported only if its relative residual
   sigma_min(Delta(s)) / scale(s) is at rounding level and Newton stayed near the
   collocation eigenvalue it started from; the rest are counted as spurious.

The number of nodes N is chosen from an a-priori bound: a root with Re s >= alpha satisfies
|s| <= ||A(s)|| <= ||A1|| + ||A2|| e^{-alpha r} + int ||A3~(tau)|| e^{alpha tau} dtau =: R(alpha),
and the collocation resolves every eigenvalue with |s| r up to about rho_max(N) (the
Chebyshev interpolation error of e^{s theta} on [-r, 0] is below 1e-6 there).  N is
increased until R(alpha) r <= rho_max(N) for alpha the real part of the last reported root,
so that no root to the right of it is missed (``complete``).
"""

from __future__ import annotations

import math
import weakref
from collections import OrderedDict
from dataclasses import dataclass
from numbers import Integral
from typing import Optional

import numpy as np
from scipy.special import roots_legendre

from .._validate import as_positive
from ..model.basis import KernelBasis
from ..errors import ValidationError
from ..model.system import DelaySystem

__all__ = ["SpectrumResult", "spectrum", "spectral_abscissa", "characteristic_matrix"]

#: smallest and largest number of collocation intervals chosen automatically
N_MIN = 20
MAX_MATRIX_SIZE = 800  # n (N + 1) <= this when N is chosen automatically
#: Chebyshev interpolation error of e^{s theta} accepted inside the trusted region
_RESOLUTION_TOL = 1e-6
#: relative residual sigma_min(Delta) / scale below which a point is a root
RESIDUAL_TOL = 1e-9
_NEWTON_MAXIT = 40
_NEWTON_STEP_TOL = 1e-13


# ====================================================================== kernel transforms
class _KernelTransform:
    """m(tau), J(s) = int_{-r}^0 e^{s tau} m dtau and dJ/ds for one (basis, r), in closed form.

    When M is diagonalisable with well-conditioned eigenvectors (every basis of sines,
    cosines and exponentials), M = V diag(mu) V^{-1} and

        J(s) = V diag(phi(s + mu)) V^{-1} m(0),   phi(z) = (1 - e^{-z r}) / z = r E(-z r),

    E(w) = expm1(w) / w, with Taylor polynomials where |w| is tiny, so that s = -mu (where
    s I + M is singular) is handled exactly.  This is about 100 times faster than
    :meth:`KernelBasis.laplace` (one block exponential per s) and agrees with it to
    rounding; the agreement is checked once per basis, and the basis' own methods are used
    when the check fails or M is defective (polynomial bases).
    """

    def __init__(self, basis: KernelBasis, r: float):
        self.basis = basis
        self.r = r
        self.rho = basis.rho
        info = _lru_get(_basis_cache(basis), "eigen", lambda: _basis_eigen(basis))
        self.mu_max = info["mu_max"]
        self.fast = info["fast"]
        if self.fast:
            self.mu = info["mu"]
            self.Vc = info["Vc"]
            self.VcT = np.ascontiguousarray(self.Vc.T)
        self._norm_grid = None

    # -------------------------------------------------------------- m(tau)
    def m(self, tau: np.ndarray) -> np.ndarray:
        """m at every tau at once: (len(tau), rho)."""
        tau = np.asarray(tau, dtype=float)
        if self.fast:
            return _fast_m(self.mu, self.Vc, tau)
        return np.asarray(self.basis(tau), dtype=float).reshape(tau.shape + (self.rho,))

    def norm_grid(self):
        """A fine Gauss-Legendre grid on [-r, 0] with m at its nodes (root bounds)."""
        if self._norm_grid is None:
            Q = _round_up(64 + int(math.ceil(2.0 * self.r * self.mu_max)))
            xg, wg = _gauss(Q)
            tau = 0.5 * self.r * (xg - 1.0)
            self._norm_grid = (tau, 0.5 * self.r * wg, self.m(tau))
        return self._norm_grid

    # -------------------------------------------------------------- J(s)
    def J(self, s, derivative: bool = False):
        """J(s) (and dJ/ds): (..., rho) complex arrays, vectorised over s."""
        s = np.asarray(s, dtype=complex)
        if self.fast:
            return _fast_J(self.mu, self.VcT, self.r, s, derivative)
        return self.basis.laplace(s, self.r, derivative=derivative)


def _fast_m(mu, Vc, tau):
    return (np.exp(np.multiply.outer(tau, mu)) @ Vc.T).real


_TINY_W = 1e-3


def _fast_J(mu, VcT, r, s, derivative):
    """J(s) = V diag(r E(-(s + mu) r)) V^{-1} m0 and dJ/ds = -r^2 V diag(E'(..)) V^{-1} m0."""
    w = np.add.outer(s, mu) * (-r)  # (..., rho)
    aw = np.abs(w)
    with np.errstate(all="ignore"):
        e = np.exp(w)
        E = np.expm1(w) / w
        tiny = aw < _TINY_W
        if tiny.any():
            wt = w[tiny]
            # E(w) = sum w^k/(k+1)!  (error < |w|^5 / 720)
            E[tiny] = 1.0 + wt * (0.5 + wt * (1.0 / 6 + wt * (1.0 / 24 + wt / 120)))
        J = (r * E) @ VcT
        if not derivative:
            return J
        # E'(w) = (e^w - E(w)) / w = sum (k+1) w^k / (k+2)!
        dE = (e - E) / w
        if tiny.any():
            dE[tiny] = 0.5 + wt * (1.0 / 3 + wt * (0.125 + wt * (1.0 / 30 + wt / 144)))
    return J, (-r * r * dE) @ VcT


def _basis_eigen(basis: KernelBasis) -> dict:
    """Eigen-decomposition of M for the fast transforms, checked once against the basis."""
    M = basis.M
    mu_all = np.linalg.eigvals(M)
    info = {"fast": False, "mu_max": float(np.max(np.abs(mu_all))) if M.size else 0.0}
    try:
        mu, V = np.linalg.eig(M)
        cond = np.linalg.cond(V)
    except np.linalg.LinAlgError:  # pragma: no cover
        return info
    if not (np.isfinite(cond) and cond < 1e4):
        return info
    mu = mu.astype(complex)
    V = V.astype(complex)
    c = np.linalg.solve(V, basis.m0.astype(complex))
    Vc = V * c[None, :]
    # one check against the block-exponential formulas of the basis (r = 1 and r = 0.1)
    try:
        for r in (1.0, 0.1):
            s = np.concatenate([[0.0, 1.0 / r, 1j / r, (-2.0 + 3.0j) / r], -mu, -mu + 0.3 / r])
            J_ref, dJ_ref = basis.laplace(s, r, derivative=True)
            J, dJ = _fast_J(mu, np.ascontiguousarray(Vc.T), r, s, True)
            tau = np.array([0.0, -0.37 * r, -r])
            m_ref = basis(tau)
            m = _fast_m(mu, Vc, tau)
            for a, b in ((J, J_ref), (dJ, dJ_ref), (m, m_ref)):
                if not np.all(np.abs(a - b) <= 1e-11 * (1.0 + np.max(np.abs(b)))):
                    return info
    except Exception:  # pragma: no cover - any failure selects the safe path
        return info
    info.update(fast=True, mu=mu, Vc=Vc)
    return info


# ====================================================================== caches
_BASIS_CACHE: "weakref.WeakKeyDictionary[KernelBasis, OrderedDict]" = weakref.WeakKeyDictionary()
_CHEB_CACHE: OrderedDict = OrderedDict()
_CACHE_SIZE = 48


def _lru_get(cache: OrderedDict, key, make, size=_CACHE_SIZE):
    try:
        val = cache[key]
        cache.move_to_end(key)
        return val
    except KeyError:
        val = make()
        cache[key] = val
        if len(cache) > size:
            cache.popitem(last=False)
        return val


def _basis_cache(basis: KernelBasis) -> OrderedDict:
    try:
        return _BASIS_CACHE[basis]
    except KeyError:
        d = OrderedDict()
        _BASIS_CACHE[basis] = d
        return d


def _transform(basis: KernelBasis, r: float) -> _KernelTransform:
    return _lru_get(_basis_cache(basis), ("transform", r), lambda: _KernelTransform(basis, r))


def _chebyshev(N: int, r: float):
    """Nodes theta_j = (r/2)(cos(j pi/N) - 1), the differentiation matrix, barycentric weights."""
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
        theta = 0.5 * r * (x - 1.0)
        theta[0], theta[-1] = 0.0, -r
        return theta, D * (2.0 / r), x, w
    return _lru_get(_CHEB_CACHE, (N, r), make)


def _lagrange_matrix(t, x, w):
    """L[q, k] = l_k(t_q) for the nodes x with barycentric weights w (second form)."""
    diff = t[:, None] - x[None, :]
    exact = diff == 0
    diff[exact] = 1.0
    C = w[None, :] / diff
    L = C / C.sum(axis=1, keepdims=True)
    rows = np.flatnonzero(exact.any(axis=1))
    for q in rows:
        L[q] = exact[q].astype(float)
    return L


def _collocation_data(basis: KernelBasis, r: float, N: int):
    """What depends only on (basis, r, N): nodes, D, W[k, i] = int m_i l_k, quadrature."""
    def make():
        theta, D, x, w = _chebyshev(N, r)
        tr = _transform(basis, r)
        # exact for polynomials of degree 2Q - 1 >= N + (degree resolving m on [-r, 0])
        Q = _round_up(N + 24 + int(math.ceil(1.5 * r * tr.mu_max)))
        xg, wg = _gauss(Q)
        tau = 0.5 * r * (xg - 1.0)
        wq = 0.5 * r * wg
        L = _lagrange_matrix(xg, x, w)  # l_k at tau_q (same affine map)
        mq = tr.m(tau)  # (Q, rho), all nodes at once
        W = L.T @ (wq[:, None] * mq)  # (N+1, rho)
        return {"theta": theta, "D": D, "W": W, "tau": tau, "wq": wq, "mq": mq}
    return _lru_get(_basis_cache(basis), ("colloc", r, N), make)


def _derivative_rows(N: int, r: float, n: int) -> np.ndarray:
    """The collocation matrix with rows 1..N filled (D (x) I_n) and block row 0 zero."""
    def make():
        _, D, _, _ = _chebyshev(N, r)
        A = np.zeros(((N + 1) * n, (N + 1) * n))
        A[n:, :] = np.kron(D[1:, :], np.eye(n))
        A.setflags(write=False)
        return A
    return _lru_get(_CHEB_CACHE, ("rows", N, r, n), make)


# ====================================================================== the system
def _norm2(X: np.ndarray) -> float:
    if X.shape == (1, 1):
        return abs(float(X[0, 0]))
    return float(np.linalg.norm(X, 2))


class _SystemData:
    """What depends only on the (immutable) system: blocks, norms, flags."""

    def __init__(self, system: DelaySystem):
        self.n = n = system.n
        self.A1 = np.asarray(system.A1)
        self.A2 = np.asarray(system.A2)
        self.A3b = np.ascontiguousarray(system.kernel_blocks("A3"))  # (rho, n, n)
        self.has_delay = bool(np.any(self.A2 != 0))
        self.has_kernel = bool(np.any(self.A3b != 0))
        self.basis = system.basis
        self.I = np.eye(n)
        self.nA1 = _norm2(self.A1)
        self.nA2 = _norm2(self.A2)
        self.fA1 = float(np.linalg.norm(self.A1))
        self.fA2 = float(np.linalg.norm(self.A2))
        self.fA3 = np.sqrt(np.sum(self.A3b ** 2, axis=(1, 2)))  # (rho,)
        # ||A3~(tau)||_F^2 = m(tau)^T G m(tau), G_ij = <A3_i, A3_j>_F
        self.G3 = np.einsum("iab,jab->ij", self.A3b, self.A3b)
        self.Iflat = self.I.ravel().astype(complex)
        self.A1flat = self.A1.ravel()
        self.A2flat = self.A2.ravel()
        self.A3flat = self.A3b.reshape(self.A3b.shape[0], n * n)


_SYSTEM_CACHE: "weakref.WeakKeyDictionary[DelaySystem, _SystemData]" = weakref.WeakKeyDictionary()


def _system_data(system: DelaySystem) -> _SystemData:
    try:
        return _SYSTEM_CACHE[system]
    except KeyError:
        d = _SystemData(system)
        _SYSTEM_CACHE[system] = d
        return d


_GAUSS_CACHE: OrderedDict = OrderedDict()


def _gauss(Q: int):
    """Gauss-Legendre nodes and weights on [-1, 1] (cached)."""
    return _lru_get(_GAUSS_CACHE, Q, lambda: roots_legendre(Q))


def _round_up(Q: int, k: int = 16) -> int:
    return k * ((Q + k - 1) // k)


class _Problem:
    """One system at one delay: matrices, characteristic matrix, root bound."""

    def __init__(self, system: DelaySystem, r: float):
        d = _system_data(system)
        self.r = r
        self.n = d.n
        self.A1, self.A2, self.A3b, self.I = d.A1, d.A2, d.A3b, d.I
        self.has_delay, self.has_kernel, self.basis = d.has_delay, d.has_kernel, d.basis
        self.nA1, self.nA2, self.fA1, self.fA2, self.fA3 = d.nA1, d.nA2, d.fA1, d.fA2, d.fA3
        self.G3 = d.G3
        self.Iflat, self.A1flat, self.A2flat, self.A3flat = d.Iflat, d.A1flat, d.A2flat, d.A3flat
        if d.n == 1:
            self.a1, self.a2, self.a3 = float(d.A1[0, 0]), float(d.A2[0, 0]), d.A3flat[:, 0]
        self.tr = _transform(d.basis, r) if d.has_kernel else None
        self._kernel_norms = None

    # -------------------------------------------------------------- Delta(s)
    def delta(self, s: np.ndarray, derivative: bool = False):
        """Delta(s) (and Delta'(s)) as (k, n, n) arrays; also J(s) (or None)."""
        r, n = self.r, self.n
        k = s.shape[0]
        if n == 1:
            return self._delta_scalar(s, derivative)
        with np.errstate(over="ignore", invalid="ignore"):
            E = np.exp(-r * s)
            D = np.multiply.outer(s, self.Iflat) - self.A1flat - np.multiply.outer(E, self.A2flat)
            Dp = None
            if derivative:
                Dp = self.Iflat + np.multiply.outer(r * E, self.A2flat)
            J = None
            if self.has_kernel:
                if derivative:
                    J, dJ = self.tr.J(s, True)
                    Dp = Dp - dJ @ self.A3flat
                else:
                    J = self.tr.J(s)
                D = D - J @ self.A3flat
        D = D.reshape(k, n, n)
        if derivative:
            Dp = Dp.reshape(k, n, n)
        return D, Dp, J

    def _delta_scalar(self, s, derivative):
        r = self.r
        with np.errstate(over="ignore", invalid="ignore"):
            E = np.exp(-r * s)
            D = s - self.a1 - self.a2 * E
            Dp = 1.0 + (r * self.a2) * E if derivative else None
            J = None
            if self.has_kernel:
                if derivative:
                    J, dJ = self.tr.J(s, True)
                    Dp = Dp - dJ @ self.a3
                else:
                    J = self.tr.J(s)
                D = D - J @ self.a3
        D = D.reshape(-1, 1, 1)
        if derivative:
            Dp = Dp.reshape(-1, 1, 1)
        return D, Dp, J

    def scale(self, s: np.ndarray, J) -> np.ndarray:
        """The size of the terms of Delta(s): residuals are relative to it."""
        with np.errstate(over="ignore", invalid="ignore"):
            sc = np.abs(s) + self.fA1 + self.fA2 * np.exp(-s.real * self.r)
            if J is not None:
                sc = sc + np.abs(J) @ self.fA3
        return np.maximum(sc, np.finfo(float).tiny)

    def residual(self, s: np.ndarray) -> np.ndarray:
        """sigma_min(Delta(s)) / scale(s); inf where not finite."""
        if s.size == 0:
            return np.zeros(0)
        D, _, J = self.delta(s)
        return self.residual_of(D, s, J)

    def residual_of(self, D, s, J) -> np.ndarray:
        """The relative residual from Delta(s) (and J(s)) already computed."""
        with np.errstate(all="ignore"):
            if self.n == 1:
                smin = np.abs(D[:, 0, 0])
            else:
                ok = np.all(np.isfinite(D), axis=(1, 2))
                smin = np.full(s.shape, np.inf)
                if np.any(ok):
                    smin[ok] = np.linalg.svd(D[ok], compute_uv=False)[:, -1]
            res = smin / self.scale(s, J)
        res[~np.isfinite(res)] = np.inf
        return res

    # -------------------------------------------------------------- root bound
    def bound(self, alpha: float) -> float:
        """R(alpha): every root with Re s >= alpha has |s| <= R(alpha).

        From s v = A(s) v: |s| <= c + K0 with c = ||A1|| + ||A2|| e^{-alpha r} and
        K0 = int ||A3~(tau)|| e^{alpha tau} dtau; and, integrating the kernel term by parts,
        |s| <= c + K1 / |s| with K1 = ||A3~(0)|| + ||A3~(-r)|| e^{-alpha r} +
        int ||A3~'(tau)|| e^{alpha tau} dtau.  The smaller of the two bounds is returned.
        """
        r = self.r
        c = self.nA1 + self.nA2 * math.exp(min(-alpha * r, 700.0))
        if not self.has_kernel:
            return c
        if self._kernel_norms is None:
            # Frobenius norms of A3~ and A3~' = A3 ((M m) (x) I) on a fine Gauss-Legendre
            # grid (the kernel is smooth), and at the ends
            tau, wq, mq = self.tr.norm_grid()
            dmq = mq @ self.basis.M.T
            quad = lambda X: np.sqrt(np.maximum(np.einsum("qi,ij,qj->q", X, self.G3, X), 0.0))
            ends = self.tr.m(np.array([0.0, -r]))
            self._kernel_norms = (tau, wq, quad(mq), quad(dmq), quad(ends))
        tau, wq, kn, dkn, ends = self._kernel_norms
        with np.errstate(over="ignore"):
            weight = wq * np.exp(np.maximum(alpha * tau, -700.0))
            K0 = 1.05 * float(np.sum(weight * kn))
            K1 = (float(ends[0]) + float(ends[1]) * math.exp(min(-alpha * r, 700.0))
                  + 1.05 * float(np.sum(weight * dkn)))
        R0 = c + K0
        R1 = 0.5 * (c + math.sqrt(c * c + 4.0 * K1))
        return min(R0, R1)

    # -------------------------------------------------------------- collocation
    def collocation_eigenvalues(self, N: int) -> np.ndarray:
        n, r = self.n, self.r
        A = _derivative_rows(N, r, n).copy()
        if n == 1:
            if self.has_kernel:
                W = _collocation_data(self.basis, r, N)["W"]  # (N+1, rho)
                A[0] = W @ self.a3  # int A3~(tau) l_k(tau) dtau
            A[0, 0] += self.a1
            A[0, N] += self.a2
        else:
            row0 = A[:n]
            if self.has_kernel:
                W = _collocation_data(self.basis, r, N)["W"]
                # block k of row 0: sum_i W[k, i] A3_i
                row0[:] = np.tensordot(W, self.A3b, axes=(1, 0)).transpose(1, 0, 2).reshape(
                    n, (N + 1) * n)
            row0[:, :n] += self.A1
            row0[:, N * n:] += self.A2
        ev = np.linalg.eigvals(A)
        return ev if ev.dtype == complex else ev.astype(complex)


# ====================================================================== resolution
def _rho_max(N: int) -> float:
    """The largest |s| r resolved by N intervals: (rho/4)^N / N! = tol."""
    return 4.0 * math.exp((math.log(_RESOLUTION_TOL) + math.lgamma(N + 1)) / N)


def _N_for(rho: float, n: int) -> int:
    """The smallest N >= N_MIN resolving |s| r <= rho (capped by the matrix size)."""
    N_cap = _N_cap(n)
    N = N_MIN
    while N < N_cap and _rho_max(N) < rho:
        N = int(math.ceil(N * 1.15)) if _rho_max(int(math.ceil(N * 1.15))) < rho else N + 1
    return min(N, N_cap)


def _N_cap(n: int) -> int:
    return max(N_MIN, MAX_MATRIX_SIZE // n - 1)


# ====================================================================== refinement
def _newton(P: _Problem, s0: np.ndarray, cap: np.ndarray):
    """Vectorised Newton on det Delta = 0 from s0.

    Iterates s <- s - 1 / trace(Delta(s)^{-1} Delta'(s)) until the correction is below
    1e-13 (1 + |s|) (the last correction is applied; the residual reported is the one at
    the point before it, an upper bound at quadratic convergence), or the iterate leaves
    the disc of radius ``cap`` around s0, or becomes non-finite.

    Returns
    -------
    s : the last iterates
    res : relative residuals (inf where not converged)
    conv, div : bool arrays (converged, diverged)
    """
    k = s0.size
    s = s0.copy()
    res = np.full(k, np.inf)
    real = s0.imag == 0
    done = np.zeros(k, bool)
    conv = np.zeros(k, bool)
    div = np.zeros(k, bool)
    n = P.n
    for _ in range(_NEWTON_MAXIT):
        idx = np.flatnonzero(~done)
        if idx.size == 0:
            break
        si = s[idx]
        D, Dp, J = P.delta(si, derivative=True)
        with np.errstate(all="ignore"):
            if n == 1:
                step = D[:, 0, 0] / Dp[:, 0, 0]
            else:
                step = _newton_steps(D, Dp)
            snew = si - step
        snew[real[idx]] = snew[real[idx]].real
        bad = ~np.isfinite(snew) | (np.abs(snew - s0[idx]) > cap[idx])
        ok = ~bad & (np.abs(step) <= _NEWTON_STEP_TOL * (1.0 + np.abs(si)))
        if np.any(ok):
            res[idx[ok]] = P.residual_of(D[ok], si[ok], None if J is None else J[ok])
        s[idx[~bad]] = snew[~bad]
        div[idx[bad]] = True
        conv[idx[ok]] = True
        done[idx[bad | ok]] = True
    return s, res, conv, div


def _newton_steps(D, Dp):
    """1 / trace(D^{-1} Dp) for a stack of n x n matrices (0 where D is exactly singular)."""
    step = np.empty(D.shape[0], complex)
    fin = np.all(np.isfinite(D), axis=(1, 2)) & np.all(np.isfinite(Dp), axis=(1, 2))
    step[~fin] = np.nan
    if np.any(fin):
        try:
            t = np.trace(np.linalg.solve(D[fin], Dp[fin]), axis1=1, axis2=2)
            step[fin] = 1.0 / t
        except np.linalg.LinAlgError:
            st = []
            for Di, Dpi in zip(D[fin], Dp[fin]):
                try:
                    st.append(1.0 / np.trace(np.linalg.solve(Di, Dpi)))
                except np.linalg.LinAlgError:
                    st.append(0.0)  # Delta exactly singular: a root
            step[fin] = st
    return step


def _refine(P: _Problem, lam: np.ndarray, ev_all: np.ndarray):
    """Refine collocation eigenvalues lam (Im >= 0); return (roots, residuals, accepted)."""
    # distance to the nearest other collocation eigenvalue (incl. conjugates)
    d = np.abs(lam[:, None] - ev_all[None, :])
    d[d == 0] = np.inf  # the eigenvalue itself (exact duplicates are harmless)
    dnn = np.min(d, axis=1) if ev_all.size > 1 else np.full(lam.shape, np.inf)
    scale = 1.0 + np.abs(lam)
    near = np.maximum(np.minimum(0.75 * dnn, 0.2 * scale), 1e-8 * scale)
    s, res, conv, div = _newton(P, lam, 2.0 * near)
    nc = ~conv & ~div  # ran out of iterations (e.g. a multiple root): judge the residual
    if np.any(nc):
        res[nc] = P.residual(s[nc])
    acc = ~div & (res <= RESIDUAL_TOL) & (np.abs(s - lam) <= near)
    # Newton failed: keep the collocation value only if it is itself a root
    fb = ~acc
    if np.any(fb):
        res_l = P.residual(lam[fb])
        keep = res_l <= RESIDUAL_TOL
        idx = np.flatnonzero(fb)[keep]
        s[idx] = lam[idx]
        res[idx] = res_l[keep]
        acc[idx] = True
    # a real root: drop an imaginary part at rounding level
    tiny = acc & (s.imag != 0) & (np.abs(s.imag) <= 1e-9 * (1.0 + np.abs(s)))
    if np.any(tiny):
        sr = s[tiny].real.astype(complex)
        rr = P.residual(sr)
        idx = np.flatnonzero(tiny)[rr <= RESIDUAL_TOL]
        s[idx] = s[idx].real
        res[idx] = rr[rr <= RESIDUAL_TOL]
    return s, res, acc


def _order(z: np.ndarray) -> np.ndarray:
    """Rightmost first; for equal real parts the positive imaginary part first."""
    return np.lexsort((-z.imag, -np.round(z.real, 12)))


def _dedupe(roots, res):
    """Merge refined roots that coincide (several candidates -> one root)."""
    keep_r, keep_e = [], []
    for z, e in zip(roots, res):
        for j, y in enumerate(keep_r):
            if abs(z - y) <= 1e-7 * (1.0 + abs(z)):
                keep_e[j] = min(keep_e[j], e)
                break
        else:
            keep_r.append(z)
            keep_e.append(e)
    return np.array(keep_r, complex), np.array(keep_e, float)


def _with_conjugates(roots, res):
    cz = roots[roots.imag > 0].conj()
    ce = res[roots.imag > 0]
    z = np.concatenate([roots, cz])
    e = np.concatenate([res, ce])
    o = _order(z)
    return z[o], e[o]


def _roots_at(P: _Problem, N: int, count: int, trusted_only: bool = True):
    """Refined rightmost roots from the collocation with N intervals.

    Returns (roots incl. conjugates, residuals, dropped, alpha_covered) where every root with
    Re s > alpha_covered within the resolved disc was examined.
    """
    ev = P.collocation_eigenvalues(N)
    rho_max = _rho_max(N)
    cand = ev[ev.imag >= 0]
    if trusted_only:  # eigenvalues beyond the resolved disc are discretisation artefacts
        cand = cand[np.abs(cand) * P.r <= 1.25 * rho_max]
    cand = cand[np.argsort(-cand.real, kind="stable")]
    found_r = np.zeros(0, complex)
    found_e = np.zeros(0)
    dropped = 0
    pos = 0
    batch = count
    while pos < cand.size:
        lam = cand[pos:pos + batch]
        pos += lam.size
        s, res, acc = _refine(P, lam, ev)
        dropped += int(np.count_nonzero(~acc))
        found_r = np.concatenate([found_r, s[acc]])
        found_e = np.concatenate([found_e, res[acc]])
        found_r, found_e = _dedupe(found_r, found_e)
        z, _ = _with_conjugates(found_r, found_e)
        if z.size >= count:
            # stop once the next candidate is clearly to the left of the count-th root
            last = z[count - 1]
            if pos >= cand.size or cand[pos].real < last.real - 1e-3 * (1 + abs(last)):
                break
        batch = max(batch, 2 * lam.size)
    z, e = _with_conjugates(found_r, found_e)
    return z, e, dropped, rho_max


def _ode_roots(P: _Problem):
    ev = np.linalg.eigvals(P.A1).astype(complex)
    real = np.abs(ev.imag) <= 1e-14 * (1 + np.abs(ev))
    ev[real] = ev[real].real
    res = P.residual(ev)
    o = _order(ev)
    return ev[o], res[o]


# ====================================================================== public API
@dataclass(frozen=True, eq=False)
class SpectrumResult:
    """Rightmost characteristic roots of a delay system.

    Attributes
    ----------
    roots : ndarray of complex, read-only
        The roots, rightmost first (conjugate pairs: positive imaginary part first).
    abscissa : float
        The spectral abscissa max Re s (the system is exponentially stable iff < 0).
    dropped_spurious : int
        Collocation eigenvalues examined and rejected (Newton left them, or the exact
        residual was not small): discretisation artefacts.
    residuals : ndarray of float, read-only
        sigma_min(Delta(s)) / scale(s) at each root.
    N : int
        Number of Chebyshev collocation intervals used.
    r : float
        The delay.
    complete : bool
        True when the root bound R(alpha) certifies that no root to the right of the last
        reported one was missed by the discretisation; False when N hit its cap or was
        fixed too small by the caller.
    """

    roots: np.ndarray
    abscissa: float
    dropped_spurious: int
    residuals: np.ndarray
    N: int
    r: float
    complete: bool = True

    def to_dict(self) -> dict:
        """JSON-ready: {"abscissa", "roots": [[re, im], ...], "dropped_spurious", ...}."""
        return {
            "abscissa": float(self.abscissa),
            "roots": [[float(z.real), float(z.imag)] for z in self.roots],
            "dropped_spurious": int(self.dropped_spurious),
            "residuals": [float(e) for e in self.residuals],
            "N": int(self.N),
            "r": float(self.r),
            "complete": bool(self.complete),
            "stable": bool(self.abscissa < 0),
        }

    def __str__(self) -> str:
        lines = [f"characteristic roots at r = {self.r:g} (N = {self.N}, "
                 f"{self.dropped_spurious} spurious dropped"
                 + ("" if self.complete else ", NOT certified complete") + ")",
                 f"  spectral abscissa {self.abscissa:+.10g} "
                 f"({'stable' if self.abscissa < 0 else 'unstable'})"]
        for z, e in zip(self.roots, self.residuals):
            im = f"{z.imag:+.10g}i" if z.imag != 0 else ""
            lines.append(f"  {z.real:+18.10g} {im:<19s} residual {e:.1e}")
        return "\n".join(lines)


def _check_system(system):
    if not isinstance(system, DelaySystem):
        raise ValidationError(f"system: expected a DelaySystem, got {type(system).__name__}")


def _check_N(N):
    if N is None:
        return None
    if isinstance(N, bool) or not isinstance(N, Integral) or N < 2:
        raise ValidationError(f"N: expected an integer >= 2 (collocation intervals), got {N!r}")
    return int(N)


def _compute(system, r, count, N):
    _check_system(system)
    r = as_positive(r, "r")
    if isinstance(count, bool) or not isinstance(count, Integral) or count < 1:
        raise ValidationError(f"count: expected a positive integer, got {count!r}")
    N = _check_N(N)
    P = _Problem(system, r)
    if not (P.has_delay or P.has_kernel):
        z, e = _ode_roots(P)
        z, e = z[:count], e[:count]
        return z, e, 0, 0, r, True
    auto = N is None
    if auto:
        N = _N_for(P.bound(-1.0 / r) * r * 1.1, P.n)
    N_cap = _N_cap(P.n)
    looked_further = 0
    while True:
        z, e, dropped, rho_max = _roots_at(P, N, count, trusted_only=auto)
        z, e = z[:count], e[:count]
        # complete: the root bound at the last reported root lies in the resolved disc,
        # so every root to its right has been found
        need = P.bound(float(z[-1].real)) * r * 1.1 if z.size else np.inf
        complete = need <= rho_max
        if not auto or N >= N_cap:
            break
        if complete:
            if z.size >= count or looked_further >= 2:
                break
            # fewer roots than asked for in the resolved disc: look a little further
            looked_further += 1
            N = min(2 * N, N_cap)
            continue
        # grow at most geometrically: a larger N may find roots further right, which
        # lowers the bound
        N_new = _N_for(need, P.n) if np.isfinite(need) else 2 * N
        N = min(max(N_new, N + 1), 2 * N, N_cap)
    return z, e, dropped, N, r, bool(complete)


def spectrum(system: DelaySystem, r: float, *, count: int = 6,
             N: Optional[int] = None) -> SpectrumResult:
    """The rightmost characteristic roots of the open-loop system (u = w = 0).

    Pseudospectral (Chebyshev) collocation of the infinitesimal generator (Breda, Maset &
    Vermiglio 2005) gives candidates; each is refined by Newton's method on the exact
    characteristic equation det Delta(s) = 0 with the kernel transform in closed form, and
    kept only if its relative residual is at rounding level.

    Parameters
    ----------
    system : DelaySystem
        Only A1, A2, A3 and the basis are used (apply :meth:`DelaySystem.closed_loop`
        first for a closed loop).
    r : float
        The delay, > 0.
    count : int
        How many roots (conjugates counted separately) to return.
    N : int, optional
        Number of collocation intervals.  By default it is chosen, and increased, until the
        root bound certifies that no root to the right of the last one returned is missed.

    Returns
    -------
    SpectrumResult

    Raises
    ------
    ValidationError
        If ``r`` is not a finite positive number, or ``count``/``N`` are not valid.

    Examples
    --------
    >>> from krasovskii.io import read_system_file, example_path
    >>> sys = read_system_file(example_path("example_4_1")).system   # doctest: +SKIP
    >>> spectrum(sys, 0.13).abscissa                                  # doctest: +SKIP
    -0.0220802...
    """
    z, e, dropped, N, r, complete = _compute(system, r, count, N)
    roots = np.array(z, dtype=complex)
    res = np.array(e, dtype=float)
    roots.setflags(write=False)
    res.setflags(write=False)
    abscissa = float(roots[0].real) if roots.size else float("nan")
    return SpectrumResult(roots=roots, abscissa=abscissa, dropped_spurious=int(dropped),
                          residuals=res, N=int(N), r=float(r), complete=complete)


def spectral_abscissa(system: DelaySystem, r: float, *, N: Optional[int] = None) -> float:
    """max Re s over the characteristic roots (the fast path of :func:`spectrum`).

    Same machinery with ``count=1``: one collocation eigenvalue problem (cached
    quadrature and differentiation matrices per basis, r and N) and a few vectorised Newton
    steps on the exact characteristic equation.  NaN if no root could be verified, or if
    (with the automatic N) the size cap was reached before the result was certified
    complete: callers read NaN as "not known to be stable".

    Parameters
    ----------
    system : DelaySystem
    r : float
        The delay, > 0.
    N : int, optional
        Number of collocation intervals (chosen automatically by default).

    Returns
    -------
    float
    """
    z, _, _, _, _, complete = _compute(system, r, 1, N)
    if not z.size:
        return float("nan")
    if not complete and N is None:
        # the discretisation hit its size cap before it could certify that no root lies
        # to the right of the one found: "unknown" (NaN), never a possibly false "stable".
        # Every judge treats NaN as not stable.
        return float("nan")
    return float(z[0].real)


def characteristic_matrix(system: DelaySystem, r: float, s, *, derivative: bool = False):
    """Delta(s) = s I - A1 - A2 e^{-s r} - sum_i J_i(s) A3_i, vectorised over s.

    Parameters
    ----------
    system : DelaySystem
    r : float
    s : complex or array of complex
    derivative : bool
        Also return dDelta/ds.

    Returns
    -------
    (..., n, n) complex array (and its derivative)
    """
    _check_system(system)
    r = as_positive(r, "r")
    s_arr = np.asarray(s, dtype=complex)
    P = _Problem(system, r)
    D, Dp, _ = P.delta(s_arr.ravel(), derivative=derivative)
    shape = s_arr.shape + (P.n, P.n)
    if derivative:
        return D.reshape(shape), np.array(Dp).reshape(shape)
    return D.reshape(shape)
