"""The characteristic matrix Delta(s) of one system at one delay, and what is built on it.

    Delta(s) = s I - A1 - A2 e^{-s r} - sum_i J_i(s) A3_i.

:class:`_Problem` gathers the system matrices (cached per system in :class:`_SystemData`),
evaluates Delta(s) and Delta'(s) vectorised over s, the relative residual
sigma_min(Delta(s)) / scale(s) by which roots are accepted, the a-priori root bound
R(alpha), and the eigenvalues of the collocation matrix.
"""

from __future__ import annotations

import math
import weakref

import numpy as np

from ...errors import ValidationError
from ...model.system import DelaySystem
from .collocation import _collocation_data, _derivative_rows
from .transform import _transform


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


def _check_system(system):
    if not isinstance(system, DelaySystem):
        raise ValidationError(f"system: expected a DelaySystem, got {type(system).__name__}")
