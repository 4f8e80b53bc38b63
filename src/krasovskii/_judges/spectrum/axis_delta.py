"""Delta(i omega; r) on many (omega, r) pairs at once, and the bounds of a crossing scan.

Used by :mod:`.crossings`.  With M = V diag(mu) V^{-1} well conditioned (sines, cosines,
exponentials), J(i omega; r) = V diag(r E(-(i omega + mu) r)) V^{-1} m(0), E(w) =
expm1(w) / w, is evaluated in closed form for every pair at once (checked once against the
public :func:`~.roots.characteristic_matrix`); otherwise, and when the check fails, the
public function is called once per delay.  The bounds are those of the scan: the
frequency bound W, the Lipschitz constant in omega and the bound of ||A3~(-r)||, the kernel
norms bounded panel by panel.
"""

from __future__ import annotations

import math

import numpy as np

from ..._model.system import DelaySystem
from .roots import characteristic_matrix

__all__ = ["AxisDelta"]

#: a relative inflation of every computed bound, for its own rounding
_INFLATE = 1.0 + 1e-9


class AxisDelta:
    """Delta(i omega; r) for many (omega, r) pairs at once, and the bounds of a scan.

    Parameters
    ----------
    system : DelaySystem
        Real data.
    """

    def __init__(self, system: DelaySystem):
        self.system = system
        self.n = system.n
        self.A1 = np.asarray(system.A1, float)
        self.A2 = np.asarray(system.A2, float)
        self.A3b = np.asarray(system.kernel_blocks("A3"), float)  # (rho, n, n)
        self.basis = system.basis
        self.has_kernel = bool(np.any(self.A3b != 0))
        self.nA1, self.nA2 = _norm2(self.A1), _norm2(self.A2)
        self.fast = False
        if self.has_kernel:
            M = np.asarray(self.basis.M, float)
            try:
                mu, V = np.linalg.eig(M)
                if np.linalg.cond(V) < 1e4:
                    c = np.linalg.solve(V.astype(complex), self.basis.m0.astype(complex))
                    self.mu, self.Vc = mu.astype(complex), V * c[None, :]
                    self.fast = True
            except np.linalg.LinAlgError:  # pragma: no cover
                pass

    def check(self, r: float) -> None:
        """Compare the closed form with the public :func:`characteristic_matrix` at r (a few
        frequencies); on a disagreement beyond rounding use the latter throughout."""
        if not self.fast:
            return
        w = np.array([0.0, 0.7 / r, 7.0 / r, 1.0 + self.nA1 + self.nA2])
        ref = characteristic_matrix(self.system, r, 1j * w)
        got = self.delta(w, np.full(w.size, r))
        err = np.max(np.abs(got - ref), axis=(1, 2))
        if not np.all(err <= 1e-9 * (1.0 + w + self.nA1 + self.nA2 + np.max(np.abs(ref)))):
            self.fast = False

    # ------------------------------------------------------------------ Delta
    def delta(self, w, r, derivative=False):
        """Delta(i w; r) (and dDelta/ds) for arrays w, r of one shape: (K, n, n)."""
        w, r = np.broadcast_arrays(np.asarray(w, float), np.asarray(r, float))
        w, r = w.ravel(), r.ravel()
        if self.has_kernel and not self.fast:
            return self._delta_slow(w, r, derivative)
        s = 1j * w
        I = np.eye(self.n)
        E = np.exp(-s * r)
        D = s[:, None, None] * I - self.A1 - E[:, None, None] * self.A2
        Ds = I + (r * E)[:, None, None] * self.A2 if derivative else None
        if self.has_kernel:
            z = -np.add.outer(s, self.mu) * r[:, None]  # (K, q)
            with np.errstate(all="ignore"):
                Ez = np.expm1(z) / z
                dE = (np.exp(z) - Ez) / z
            tiny = np.abs(z) < 1e-3
            if tiny.any():
                zt = z[tiny]
                Ez[tiny] = 1 + zt * (0.5 + zt * (1 / 6 + zt * (1 / 24 + zt / 120)))
                dE[tiny] = 0.5 + zt * (1 / 3 + zt * (0.125 + zt * (1 / 30 + zt / 144)))
            J = (r[:, None] * Ez) @ self.Vc.T  # (K, rho)
            D = D - np.einsum("ki,iab->kab", J, self.A3b)
            if derivative:
                dJ = (-(r * r)[:, None] * dE) @ self.Vc.T
                Ds = Ds - np.einsum("ki,iab->kab", dJ, self.A3b)
        return (D, Ds) if derivative else D

    def _delta_slow(self, w, r, derivative):
        D = np.empty((w.size, self.n, self.n), complex)
        Ds = np.empty_like(D) if derivative else None
        for rr in np.unique(r):
            idx = np.nonzero(r == rr)[0]
            got = characteristic_matrix(self.system, float(rr), 1j * w[idx],
                                        derivative=derivative)
            if derivative:
                D[idx], Ds[idx] = got
            else:
                D[idx] = got
        return (D, Ds) if derivative else D

    def sigma(self, w, r):
        """sigma_min(Delta(i w; r)); inf where Delta is not finite (never excluded)."""
        D = self.delta(w, r)
        with np.errstate(all="ignore"):
            if self.n == 1:
                out = np.abs(D[:, 0, 0])
            else:
                ok = np.all(np.isfinite(D), axis=(1, 2))
                out = np.full(D.shape[0], np.nan)
                if ok.any():
                    out[ok] = np.linalg.svd(D[ok], compute_uv=False)[:, -1]
        return np.where(np.isfinite(out), out, np.nan)

    def m(self, tau):
        tau = np.asarray(tau, float)
        if self.fast:
            return (np.exp(np.multiply.outer(tau, self.mu)) @ self.Vc.T).real
        return np.asarray(self.basis(tau), float).reshape(tau.shape + (self.basis.rho,))

    def kernel_at(self, tau: float) -> np.ndarray:
        """A3~(tau) (n x n)."""
        if not self.has_kernel:
            return np.zeros((self.n, self.n))
        return np.einsum("i,iab->ab", self.m(np.array([tau]))[0], self.A3b)

    def d_dr(self, s: complex, r: float) -> np.ndarray:
        """dDelta/dr at fixed s: s A2 e^{-sr} - e^{-sr} A3~(-r)."""
        e = np.exp(-s * r)
        return s * e * self.A2 - e * self.kernel_at(-r)

    # ------------------------------------------------------------------ bounds
    def bounds(self, a, b):
        """(W, Lw, K3, scale): the frequency bound, the omega-Lipschitz constant, the
        bound of ||A3~(-r)|| on [a, b] and the size of Delta's terms (without omega)."""
        K0 = K1 = K3 = 0.0
        if self.has_kernel:
            nM = _norm2(np.asarray(self.basis.M, float))
            P = int(min(max(64, math.ceil(100.0 * b * nM)), 100_000))
            h = b / P
            tau = -b + h * np.arange(P + 1)
            mt = self.m(tau)
            vecs = self.A3b.reshape(self.A3b.shape[0], -1)  # (rho, n^2)
            At = np.linalg.norm(mt @ vecs, axis=1)  # ||A3~(tau)||_F >= the 2-norm
            grow = math.expm1(nM * h) * _norm2(vecs.T)
            pan = (At[:-1] + grow * np.linalg.norm(mt[:-1], axis=1)) * _INFLATE
            K0 = float(h * pan.sum()) * _INFLATE
            K1 = float(h * (pan * np.abs(tau[:-1])).sum()) * _INFLATE
            K3 = float(pan[tau[:-1] <= -a].max()) if np.any(tau[:-1] <= -a) else float(pan[-1])
            self._panels = (b, h, _sparse_max(pan * _INFLATE))
        W = (self.nA1 + self.nA2 + K0) * _INFLATE + 1e-300
        Lw = (1.0 + b * self.nA2 + K1) * _INFLATE
        return W, Lw, K3 * _INFLATE, self.nA1 + self.nA2 + K0


    def kernel_bound(self, r_lo, r_hi, K3):
        """max ||A3~(-r)|| over each [r_lo, r_hi] (arrays; the panels meeting it, one more
        on each side), at most ``K3``; after :meth:`bounds`."""
        if not self.has_kernel:
            return np.zeros(np.shape(r_lo))
        b, h, table = self._panels
        P = table[0].size
        j0 = np.clip(np.floor((b - r_hi) / h).astype(int) - 1, 0, P - 1)
        j1 = np.clip(np.floor((b - r_lo) / h).astype(int) + 1, 0, P - 1)
        k = np.floor(np.log2(j1 - j0 + 1)).astype(int)
        out = np.empty(j0.shape)
        for lev in np.unique(k):
            sel = k == lev
            t = table[lev]
            out[sel] = np.maximum(t[j0[sel]], t[j1[sel] - (1 << lev) + 1])
        return np.minimum(out, K3)


def _sparse_max(x):
    """Sparse table of range maxima: level k holds the maxima of x over 2^k neighbours."""
    table = [x]
    while 2 ** len(table) <= x.size:
        half = 1 << (len(table) - 1)
        prev = table[-1]
        table.append(np.maximum(prev[:-half], prev[half:]))
    return table


def _norm2(X) -> float:
    X = np.asarray(X, float)
    return float(np.linalg.norm(X, 2)) if X.size else 0.0
