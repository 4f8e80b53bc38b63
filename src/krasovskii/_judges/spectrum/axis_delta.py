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

from ..._model.delays import Lag
from ..._model.system import DelaySystem
from ..._model.windows import laplace_window
from .roots import characteristic_matrix

__all__ = ["AxisDelta", "SeveralAxisDelta"]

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
            Ez, dE = _E_dE(z)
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

    def delta_and_ds(self, w: float, r: float):
        """Delta(i w; r) and dDelta/ds at one point, (n, n) each."""
        if self.fast or not self.has_kernel:
            D, Ds = self.delta(np.array([w]), np.array([r]), derivative=True)
            return D[0], Ds[0]
        return characteristic_matrix(self.system, r, 1j * w, derivative=True)

    def slope_r(self, w_hi, r_lo, r_hi, K3):
        """A bound of ||dDelta/dr|| on cells with |omega| <= w_hi and r in [r_lo, r_hi]
        (arrays): w_hi ||A2|| + max ||A3~(-r)|| (after :meth:`bounds`)."""
        return w_hi * self.nA2 + self.kernel_bound(r_lo, r_hi, K3)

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
        return np.minimum(_range_max(table, j0, j1), K3)


def _range_max(table, j0, j1):
    """max x[j0[i] .. j1[i]] (inclusive) for each i, from the sparse table of
    :func:`_sparse_max` (two overlapping power-of-two ranges per query)."""
    k = np.floor(np.log2(j1 - j0 + 1)).astype(int)
    out = np.empty(j0.shape)
    for lev in np.unique(k):
        sel = k == lev
        t = table[lev]
        out[sel] = np.maximum(t[j0[sel]], t[j1[sel] - (1 << lev) + 1])
    return out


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


# ---------------------------------------------------------------------- several delays
def _E_dE(w):
    """E(w) = expm1(w) / w and dE(w) = (e^w - E(w)) / w, with their series near 0."""
    with np.errstate(all="ignore"):
        E = np.expm1(w) / w
        dE = (np.exp(w) - E) / w
    tiny = np.abs(w) < 1e-3
    if tiny.any():
        zt = w[tiny]
        E[tiny] = 1 + zt * (0.5 + zt * (1 / 6 + zt * (1 / 24 + zt / 120)))
        dE[tiny] = 0.5 + zt * (1 / 3 + zt * (0.125 + zt * (1 / 30 + zt / 144)))
    return E, dE


class _Segment:
    """One distributed term of Delta on its window [a(r), b(r)] (edges affine in r):
    J(s; r) = int_a^b e^{s tau} m(tau) dtau = e^{s b} int_{-L}^0 e^{s sigma} m(b + sigma)
    dsigma, L = b - a; in closed form through eig M when its eigenvectors are well
    conditioned, else by :func:`~krasovskii._model.windows.laplace_window` per delay."""

    def __init__(self, lo, hi, basis, A3, n):
        self.lo, self.hi, self.basis = lo, hi, basis
        rho = basis.rho
        self.A3b = np.asarray(A3, float).reshape(n, rho, n).transpose(1, 0, 2)
        self.M = np.asarray(basis.M, float)
        self.nM = _norm2(self.M)
        self.fast = False
        try:
            mu, V = np.linalg.eig(self.M)
            if np.linalg.cond(V) < 1e4:
                c = np.linalg.solve(V.astype(complex), basis.m0.astype(complex))
                self.mu, self.Vc = mu.astype(complex), V * c[None, :]
                self.fast = True
        except np.linalg.LinAlgError:  # pragma: no cover
            pass

    def edges(self, r):
        r = np.asarray(r, float)
        return self.lo.scale * r + self.lo.offset, self.hi.scale * r + self.hi.offset

    def m(self, tau):
        tau = np.asarray(tau, float)
        if self.fast:
            return (np.exp(np.multiply.outer(tau, self.mu)) @ self.Vc.T).real
        return np.asarray(self.basis(tau), float).reshape(tau.shape + (self.basis.rho,))

    def kernel_at(self, tau: float) -> np.ndarray:
        return np.einsum("i,iab->ab", self.m(np.array([tau]))[0], self.A3b)

    def J(self, s, r, derivative, fast=None):
        """J(s_k; r_k) and dJ/ds (K, rho) for arrays s, r of one length."""
        a, b = self.edges(r)
        L = b - a
        if self.fast if fast is None else fast:
            z = np.add.outer(s, self.mu)  # (K, q)
            E, dE = _E_dE(-z * L[:, None])
            with np.errstate(all="ignore"):
                eb = np.exp(z * b[:, None])
            J = (eb * (L[:, None] * E)) @ self.Vc.T
            if not derivative:
                return J, None
            dJ = (eb * ((b * L)[:, None] * E - (L * L)[:, None] * dE)) @ self.Vc.T
            return J, dJ
        rho = self.basis.rho
        J = np.empty((s.size, rho), complex)
        dJ = np.empty_like(J) if derivative else None
        ev = self.basis.evaluator
        for rr in np.unique(r):
            idx = np.nonzero(r == rr)[0]
            bb = float(self.hi.scale * rr + self.hi.offset)
            LL = bb - float(self.lo.scale * rr + self.lo.offset)
            mb = np.asarray(self.basis(bb), float)
            shifted = None if ev is None else (lambda t, bb=bb: ev(np.asarray(t) + bb))
            got = laplace_window(self.M, mb, s[idx], LL, derivative=derivative,
                                 evaluator=shifted)
            with np.errstate(all="ignore"):
                eb = np.exp(s[idx] * bb)[:, None]
            if derivative:
                J0, dJ0 = got
                J[idx], dJ[idx] = eb * J0, eb * (bb * J0 + dJ0)
            else:
                J[idx] = eb * got
        return J, dJ

    def bounds(self, ra, rb):
        """Panel bounds of ||A3~(tau)|| on the union of the windows over r in [ra, rb]:
        (int ||A3~||, int |tau| ||A3~||), and the panel table for the edges."""
        a0, b0 = self.edges(np.array([ra, rb]))
        U0, U1 = float(a0.min()), float(b0.max())
        P = int(min(max(64, math.ceil(100.0 * (U1 - U0) * self.nM)), 100_000))
        h = (U1 - U0) / P
        tau = U0 + h * np.arange(P + 1)
        mt = self.m(tau)
        vecs = self.A3b.reshape(self.A3b.shape[0], -1)
        At = np.linalg.norm(mt @ vecs, axis=1)
        grow = math.expm1(self.nM * h) * _norm2(vecs.T)
        pan = (At[:-1] + grow * np.linalg.norm(mt[:-1], axis=1)) * _INFLATE
        K0 = float(h * pan.sum()) * _INFLATE
        K1 = float(h * (pan * np.maximum(np.abs(tau[:-1]), np.abs(tau[1:]))).sum()) * _INFLATE
        self._panels = (U0, h, _sparse_max(pan * _INFLATE), float(pan.max()) * _INFLATE)
        return K0, K1

    def edge_bound(self, lag, r_lo, r_hi):
        """max ||A3~(tau)|| over the positions of the edge ``lag`` for r in [r_lo, r_hi]
        (arrays; the panels meeting them and one more on each side)."""
        U0, h, table, top = self._panels
        e0, e1 = lag.scale * r_lo + lag.offset, lag.scale * r_hi + lag.offset
        t_lo, t_hi = np.minimum(e0, e1), np.maximum(e0, e1)
        P = table[0].size
        j0 = np.clip(np.floor((t_lo - U0) / h).astype(int) - 1, 0, P - 1)
        j1 = np.clip(np.floor((t_hi - U0) / h).astype(int) + 1, 0, P - 1)
        return np.minimum(_range_max(table, j0, j1), top)


class SeveralAxisDelta(AxisDelta):
    """:class:`AxisDelta` for a system with several delays (issue 17):

        Delta(i w; r) = i w I - A1 - sum_k A_k e^{-i w h_k(r)}
                        - sum_j int_{a_j(r)}^{b_j(r)} A3~_j(tau) e^{i w tau} dtau,

    every delay h_k = c_k r + o_k and window edge affine in r (the paper's A2 at r and A3
    on [-r, 0] among them).  The bounds of the scan: |omega| <= ||A1|| + sum ||A_k|| +
    sum_j int ||A3~_j||; ||dDelta/domega|| <= 1 + sum_k ||A_k|| max h_k + sum_j
    int |tau| ||A3~_j||; ||dDelta/dr|| <= |omega| sum_k |c_k| ||A_k|| + sum over the
    moving edges e of |de/dr| max ||A3~_j(e)|| (the kernel norms bounded panel by panel on
    the union of the windows over the range of r).
    """

    def __init__(self, system: DelaySystem):
        self.system = system
        n = self.n = system.n
        self.A1 = np.asarray(system.A1, float)
        self.disc = []
        if np.any(system.A2):
            self.disc.append((Lag(1.0, 0.0, "r"), np.asarray(system.A2, float)))
        for d in system.delays:
            if np.any(d.A):
                self.disc.append((d.at, np.asarray(d.A, float)))
        self.segs = []
        if np.any(system.A3):
            self.segs.append(_Segment(Lag(-1.0, 0.0, "-r"), Lag(0.0, 0.0, "0"),
                                      system.basis, system.A3, n))
        for sg in system.segments:
            if np.any(sg.A3):
                self.segs.append(_Segment(sg.window[0], sg.window[1], sg.basis, sg.A3, n))
        self.has_kernel = bool(self.segs)
        self.fast = all(sg.fast for sg in self.segs)
        self.nA1 = _norm2(self.A1)
        norms = [_norm2(A) for _, A in self.disc]
        self.nA2 = float(sum(norms))  # sum ||A_k|| (the frequency bound)
        self.nAr = float(sum(nk * abs(lag.scale) for nk, (lag, _) in zip(norms, self.disc)))
        self._norms = norms

    def check(self, r: float) -> None:
        """Compare Delta with the public :func:`characteristic_matrix` at r (a few
        frequencies); on a disagreement beyond rounding evaluate every segment by the
        block-exponential transform (``laplace_window``) instead of eig M."""
        if not (self.has_kernel and any(sg.fast for sg in self.segs)):
            return
        w = np.array([0.0, 0.7 / r, 7.0 / r, 1.0 + self.nA1 + self.nA2])
        ref = characteristic_matrix(self.system, r, 1j * w)
        got = self.delta(w, np.full(w.size, float(r)))
        err = np.max(np.abs(got - ref), axis=(1, 2))
        if not np.all(err <= 1e-9 * (1.0 + w + self.nA1 + self.nA2 + np.max(np.abs(ref)))):
            for sg in self.segs:
                sg.fast = False
            self.fast = False

    def delta(self, w, r, derivative=False):
        """Delta(i w; r) (and dDelta/ds) for arrays w, r of one shape: (K, n, n)."""
        w, r = np.broadcast_arrays(np.asarray(w, float), np.asarray(r, float))
        w, r = w.ravel(), r.ravel()
        s = 1j * w
        I = np.eye(self.n)
        D = s[:, None, None] * I - self.A1
        Ds = np.broadcast_to(I, D.shape).astype(complex) if derivative else None
        for lag, A in self.disc:
            h = lag.scale * r + lag.offset
            with np.errstate(all="ignore"):
                E = np.exp(-s * h)
            D = D - E[:, None, None] * A
            if derivative:
                Ds = Ds + (h * E)[:, None, None] * A
        for sg in self.segs:
            J, dJ = sg.J(s, r, derivative)
            D = D - np.einsum("ki,iab->kab", J, sg.A3b)
            if derivative:
                Ds = Ds - np.einsum("ki,iab->kab", dJ, sg.A3b)
        return (D, Ds) if derivative else D

    def delta_and_ds(self, w: float, r: float):
        D, Ds = self.delta(np.array([w]), np.array([r]), derivative=True)
        return D[0], Ds[0]

    def d_dr(self, s: complex, r: float) -> np.ndarray:
        """dDelta/dr at fixed s: sum_k s c_k e^{-s h_k} A_k - sum_j (b_j' A3~_j(b_j)
        e^{s b_j} - a_j' A3~_j(a_j) e^{s a_j})."""
        out = np.zeros((self.n, self.n), complex)
        for lag, A in self.disc:
            if lag.scale:
                out += s * lag.scale * np.exp(-s * lag.at(r)) * A
        for sg in self.segs:
            for lag, sign in ((sg.hi, -1.0), (sg.lo, 1.0)):
                if lag.scale:
                    e = lag.at(r)
                    out += sign * lag.scale * np.exp(s * e) * sg.kernel_at(e)
        return out

    def bounds(self, a, b):
        """(W, Lw, K3, scale) as :meth:`AxisDelta.bounds` over r in [a, b] (K3 unused: 0)."""
        K0 = K1 = 0.0
        for sg in self.segs:
            k0, k1 = sg.bounds(a, b)
            K0, K1 = K0 + k0, K1 + k1
        hmax = sum(nk * max(lag.at(a), lag.at(b), 0.0)
                   for nk, (lag, _) in zip(self._norms, self.disc))
        W = (self.nA1 + self.nA2 + K0) * _INFLATE + 1e-300
        Lw = (1.0 + hmax + K1) * _INFLATE
        return W, Lw, 0.0, self.nA1 + self.nA2 + K0

    def slope_r(self, w_hi, r_lo, r_hi, K3):
        """A bound of ||dDelta/dr|| on cells with |omega| <= w_hi and r in [r_lo, r_hi]
        (arrays): w_hi sum_k |c_k| ||A_k|| + sum over the moving edges of their speed
        times the kernel's norm along their path (after :meth:`bounds`)."""
        out = w_hi * self.nAr * _INFLATE
        for sg in self.segs:
            for lag in (sg.lo, sg.hi):
                if lag.scale:
                    out = out + abs(lag.scale) * sg.edge_bound(lag, r_lo, r_hi)
        return out
