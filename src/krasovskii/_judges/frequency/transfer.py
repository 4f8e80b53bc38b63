"""Frequency response of the disturbance channel w -> z.

With u = 0 (apply :meth:`DelaySystem.closed_loop` first for a closed loop),

    G(s) = C(s) (s I - A(s))^{-1} B2 + D2,
    A(s) = A1 + A2 e^{-s r} + sum_i J_i(s) A3_i,
    C(s) = C1 + C2 e^{-s r} + sum_i J_i(s) C3_i,
    J(s) = int_{-r}^0 e^{s tau} m(tau) dtau      (closed form, no quadrature).

With further delays and kernel segments (issue 17) every delay h_k adds A_k e^{-s h_k}
to A(s), C_k e^{-s h_k} to C(s) and B2_k e^{-s h_k} to B(s) = B2 + sum_k B2_k e^{-s h_k}
(which goes through Delta(s)^{-1}), and every window [a_j, b_j] its
J_j(s) = int_{a_j}^{b_j} e^{s tau} m_j(tau) dtau (:class:`~..spectrum.transform.SegmentTransform`).

:class:`Channel` holds the matrices at one delay and evaluates G in batches, together with
what the L2-gain search (:mod:`.l2gain`) needs above its dense band: the envelope over
z = e^{-i w r} and a crude tail bound.
"""

from __future__ import annotations

import numpy as np

from ..._errors import ValidationError
from ..._model.system import DelaySystem
from .._checks import check_delay
from ..spectrum.characteristic import check_system
from ..spectrum.norms import norm2
from ..spectrum.transform import segment_transform

__all__ = ["transfer_function"]


def lag_max(system: DelaySystem, r: float) -> float:
    """The longest delay or window edge of the system at r (r for the paper's model, and
    when the system has no delayed term at all): the period 2 pi / H of the fastest factor
    e^{-i w h} of the frequency response."""
    hs = [t.h for t in system.discrete_terms(r)] + [-t.a for t in system.distributed_terms(r)]
    return float(max(hs, default=r))


class Channel:
    """The matrices of w -> z at one delay, and fast batched evaluations of G.

    G(s) = C(s) Delta(s)^{-1} B(s) + D(s) with Delta(s) = s I - A(s) and

        A(s) = A1 + sum_k A_k e^{-s h_k} + sum_j sum_i J_ji(s) A3_ji,
        C(s) = C1 + sum_k C_k e^{-s h_k} + sum_j sum_i J_ji(s) C3_ji,
        B(s) = B2 + sum_k B2_k e^{-s h_k},   D(s) = D2,

    the terms of :meth:`DelaySystem.discrete_terms` and
    :meth:`DelaySystem.distributed_terms` (the paper's A2, C2 at h = r and A3, C3 on
    [-r, 0] among them).  With ``all_inputs`` the input is [u; w]:
    B(s) = [B1 + sum_k B1_k e^{-s h_k}, B2 + sum_k B2_k e^{-s h_k}] and
    D(s) = [D1 + sum_k D1_k e^{-s h_k}, D2] (:func:`~.response.frequency_response`).
    """

    def __init__(self, system: DelaySystem, r: float, *, all_inputs: bool = False):
        self.r = r
        self.n, self.m = system.n, system.m
        n, m = self.n, self.m
        self.A1 = np.asarray(system.A1)
        self.C1 = np.asarray(system.C1)
        if all_inputs:
            self.B2 = np.hstack([system.B1, system.B2])
            self.D2 = np.hstack([system.D1, system.D2])
        else:
            self.B2, self.D2 = np.asarray(system.B2), np.asarray(system.D2)
        self.q = self.B2.shape[1]
        # the discrete terms (h, A, C, B, D); the paper's x(t - r) always (as before)
        if system.single_delay:
            self.terms = [(r, np.asarray(system.A2), np.asarray(system.C2), None, None)]
        else:
            self.terms = []
            for t in system.discrete_terms(r):
                if all_inputs:
                    Bk = np.hstack([t.B1, t.B2])
                    Dk = np.hstack([t.D1, np.zeros((m, system.q))])
                else:
                    Bk, Dk = np.asarray(t.B2), None
                Bk = Bk if np.any(Bk) else None
                Dk = Dk if Dk is not None and np.any(Dk) else None
                if np.any(t.A) or np.any(t.C) or Bk is not None or Dk is not None:
                    self.terms.append((float(t.h), np.asarray(t.A), np.asarray(t.C), Bk, Dk))
        self.A2, self.C2 = self.terms[0][1:3] if self.terms else (np.zeros((n, n)),
                                                                    np.zeros((m, n)))
        dist = system.distributed_terms(r)
        self.segments = [segment_transform(t.basis, t.a, t.b) for t in dist]
        self.kernel_bases = [t.basis for t in dist]
        self.has_kernel = bool(dist)
        self.H = float(max([t[0] for t in self.terms] + [-t.a for t in dist], default=r))
        flats = []
        for t in dist:
            rho = t.basis.rho
            A3b = np.asarray(t.A3).reshape(n, rho, n).transpose(1, 0, 2)  # (rho, n, n)
            C3b = np.asarray(t.C3).reshape(m, rho, n).transpose(1, 0, 2)  # (rho, m, n)
            flats.append((A3b.reshape(rho, n * n), C3b.reshape(rho, m * n)))
        self.kernel_flats = flats
        if flats:
            self.A3flat = np.concatenate([f[0] for f in flats], axis=0)
            self.C3flat = np.concatenate([f[1] for f in flats], axis=0)
        self.rho = sum(t.basis.rho for t in dist)
        self.mu_max = max([seg.mu_max for seg in self.segments], default=0.0)
        self.B_delayed = any(t[3] is not None for t in self.terms)
        self.D_delayed = any(t[4] is not None for t in self.terms)
        self.evaluations = 0
        # norms for the high-frequency bounds: ||A(i w)|| <= a_bar, ||C(i w)|| <= c_bar,
        # ||B(i w)|| <= b_norm, ||D(i w) - D2|| <= d_extra
        kA = kC = 0.0
        for seg, (A3f, C3f) in zip(self.segments, flats):
            tau, wq, mq = seg.norm_grid()
            with np.errstate(all="ignore"):
                kA += 1.05 * float(np.sum(wq * _row_norms(mq @ A3f)))
                kC += 1.05 * float(np.sum(wq * _row_norms(mq @ C3f)))
        self.a_bar = scaled_norm2(self.A1) + sum(scaled_norm2(t[1]) for t in self.terms) + kA
        self.c_bar = scaled_norm2(self.C1) + sum(scaled_norm2(t[2]) for t in self.terms) + kC
        self.b_norm = scaled_norm2(self.B2) + sum(scaled_norm2(t[3]) for t in self.terms
                                                  if t[3] is not None)
        self.d_extra = sum(scaled_norm2(t[4]) for t in self.terms if t[4] is not None)
        # does G depend on the factors e^{-i w h} at all (a delay or a kernel)?
        self.delayed = bool(any(np.any(t[1] != 0) or np.any(t[2] != 0) or t[3] is not None
                                or t[4] is not None for t in self.terms) or self.has_kernel)

    # -------------------------------------------------------------- G(s)
    def _kernel_J(self, s):
        if len(self.segments) == 1:
            return self.segments[0].J(s)
        return np.concatenate([seg.J(s) for seg in self.segments], axis=-1)

    def _assemble(self, s, J, E):
        """(k, n, n) s I - A(s), (k, m, n) C(s), B(s) and D(s) (constant matrices when
        they have no delayed term) from J(s) (k, rho) and E[k] = e^{-s h_k}."""
        n, m, q = self.n, self.m, self.q
        k = s.shape[0]
        A, C = self.A1.ravel(), self.C1.ravel()
        B, D = self.B2, self.D2
        if self.B_delayed:
            B = B.ravel().astype(complex)
        if self.D_delayed:
            D = D.ravel().astype(complex)
        for (h, Ak, Ck, Bk, Dk), Ek in zip(self.terms, E):
            A = A + np.multiply.outer(Ek, Ak.ravel())
            C = C + np.multiply.outer(Ek, Ck.ravel())
            if Bk is not None:
                B = B + np.multiply.outer(Ek, Bk.ravel())
            if Dk is not None:
                D = D + np.multiply.outer(Ek, Dk.ravel())
        if J is not None:
            A = A + J @ self.A3flat
            C = C + J @ self.C3flat
        A = np.broadcast_to(A, (k, n * n)).reshape(k, n, n)
        C = np.broadcast_to(C, (k, m * n)).reshape(k, m, n)
        if self.B_delayed:
            B = np.broadcast_to(B, (k, n * q)).reshape(k, n, q)
        if self.D_delayed:
            D = np.broadcast_to(D, (k, m * q)).reshape(k, m, q)
        Z = s[:, None, None] * np.eye(n) - A
        return Z, C, B, D

    def _finish(self, Z, C, B=None, D=None):
        k = Z.shape[0]
        B = self.B2 if B is None else B
        D = self.D2 if D is None else D
        if self.n <= 2:
            with np.errstate(all="ignore"):
                X = _solve_small(Z, B)
            X[~np.isfinite(X)] = np.nan  # s is a characteristic root
            return C @ X + D
        Bs = np.broadcast_to(B, (k,) + B.shape[-2:])
        try:
            X = np.linalg.solve(Z, Bs)
        except np.linalg.LinAlgError:
            X = np.empty((k, self.n, self.q), complex)
            for i in range(k):
                try:
                    X[i] = np.linalg.solve(Z[i], Bs[i])
                except np.linalg.LinAlgError:  # s is a characteristic root
                    X[i] = np.nan
        return C @ X + D

    def G(self, s) -> np.ndarray:
        """G(s) for a 1-D array of s: (k, m, q)."""
        s = np.asarray(s, dtype=complex).ravel()
        self.evaluations += s.size
        with np.errstate(over="ignore", invalid="ignore"):
            E = [np.exp(-h * s) for h, *_ in self.terms]
            J = self._kernel_J(s) if self.has_kernel else None
            Z, C, B, D = self._assemble(s, J, E)
        return self._finish(Z, C, B, D)

    def gain_at(self, w) -> np.ndarray:
        """sigma_max(G(i w)) for an array of frequencies."""
        w = np.atleast_1d(np.asarray(w, dtype=float))
        Gv = self.G(1j * w)
        out = np.full(w.shape, np.nan)
        ok = np.all(np.isfinite(Gv), axis=(1, 2))
        if np.any(ok):
            out[ok] = _smax(Gv[ok])
        return out

    # -------------------------------------------------------------- envelope F(w, z)
    def _phase_coefficients(self, w):
        """The coefficients of G's matrices in the fast factors, for w above every
        |eig M|: A(i w) = a0 + sum_l z_l a_l with z_l = e^{-i w l} over the distinct lags
        l (the delays h_k, and -a_j, -b_j of the windows: J_j(i w) = (i w I + M)^{-1}
        (e^{i w b} m(b) - e^{i w a} m(a))); likewise C, B, D.  Returns (lags, a0, c0,
        b0, d0, [a_l], [c_l], [b_l], [d_l]), each (K, .) (b, d None when constant)."""
        K = w.size
        n, m, q = self.n, self.m, self.q
        s = 1j * w
        a0 = np.broadcast_to(self.A1.ravel(), (K, n * n)).astype(complex)
        c0 = np.broadcast_to(self.C1.ravel(), (K, m * n)).astype(complex)
        b0 = np.broadcast_to(self.B2.ravel(), (K, n * q)).astype(complex)
        d0 = np.broadcast_to(self.D2.ravel(), (K, m * q)).astype(complex)
        lags, coef = [], []

        def slot(lag):
            for i, l in enumerate(lags):
                if l == lag:
                    return coef[i]
            lags.append(lag)
            coef.append([np.zeros((K, n * n), complex), np.zeros((K, m * n), complex),
                         np.zeros((K, n * q), complex), np.zeros((K, m * q), complex)])
            return coef[-1]

        for h, Ak, Ck, Bk, Dk in self.terms:
            c = slot(h)
            c[0] += Ak.ravel()
            c[1] += Ck.ravel()
            if Bk is not None:
                c[2] += Bk.ravel()
            if Dk is not None:
                c[3] += Dk.ravel()
        for seg, basis, (A3f, C3f) in zip(self.segments, self.kernel_bases, self.kernel_flats):
            M = basis.M
            rho = M.shape[0]
            R = s[:, None, None] * np.eye(rho) + M  # (K, rho, rho)
            mb = basis.m0 if seg.b == 0.0 else basis(seg.b)
            rhs = np.stack([mb, basis(seg.a)], axis=1)  # (rho, 2)
            try:
                jj = np.linalg.solve(R, np.broadcast_to(rhs, (K, rho, 2)))  # (K, rho, 2)
            except np.linalg.LinAlgError:  # i w = -eig M exactly: no bound there
                jj = np.full((K, rho, 2), np.inf + 0j)
            jb, ja = jj[:, :, 0], -jj[:, :, 1]  # J = jb z_{-b} + ja z_{-a}
            if seg.b == 0.0:
                a0 = a0 + jb @ A3f
                c0 = c0 + jb @ C3f
            else:
                c = slot(-seg.b)
                c[0] += jb @ A3f
                c[1] += jb @ C3f
            c = slot(-seg.a)
            c[0] += ja @ A3f
            c[1] += ja @ C3f
        return lags, a0, c0, b0, d0, coef

    def envelope(self, w: np.ndarray, nz: int = 64):
        """f*(w) = max over |z| = 1 of sigma_max F(w, z), with z in place of e^{-i w r}.

        Valid for w above every |eig M| (J(i w) = (i w I + M)^{-1}(m(0) - z m(-r))).
        With several delays and windows each distinct lag l has its factor z_l =
        e^{-i w l}: when the lags are small integer multiples n_l of one l0 (delays 1 and
        2), z_l = z^{n_l} on one circle sampled n_max times as densely; otherwise the z_l
        range over a torus (an upper envelope: the factors are treated as independent),
        sampled on a grid (up to four lags; beyond, the crude bound sigma_max(D2) +
        :meth:`tail_bound`).
        Returns (f*, the maximising angle of the first lag's factor).
        """
        w = np.asarray(w, dtype=float)
        if self.terms and len(self.terms) == 1 and not self.B_delayed and not self.D_delayed \
                and len(self.segments) <= 1 and (not self.segments or (
                    self.segments[0].b == 0.0 and -self.segments[0].a == self.terms[0][0])):
            return self._envelope_one(w, nz)
        return self._envelope_many(w, nz)

    def _envelope_one(self, w, nz):
        """The envelope with one fast factor z = e^{-i w r} (the paper's model)."""
        K = w.size
        if not self.delayed:
            nz = 1
        phi = 2.0 * np.pi * np.arange(nz) / nz
        z = np.exp(1j * phi)
        s = 1j * w
        n, m = self.n, self.m
        a0 = np.broadcast_to(self.A1.ravel(), (K, n * n)).astype(complex)
        a1 = np.broadcast_to(self.A2.ravel(), (K, n * n)).astype(complex)
        c0 = np.broadcast_to(self.C1.ravel(), (K, m * n)).astype(complex)
        c1 = np.broadcast_to(self.C2.ravel(), (K, m * n)).astype(complex)
        if self.has_kernel:
            basis = self.kernel_bases[0]
            A3f, C3f = self.kernel_flats[0]
            M = basis.M
            rho = M.shape[0]
            R = s[:, None, None] * np.eye(rho) + M  # (K, rho, rho)
            rhs = np.stack([basis.m0, basis(-self.r)], axis=1)  # (rho, 2)
            try:
                jj = np.linalg.solve(R, np.broadcast_to(rhs, (K, rho, 2)))  # (K, rho, 2)
            except np.linalg.LinAlgError:  # i w = -eig M exactly: no bound there
                jj = np.full((K, rho, 2), np.inf + 0j)
            j0, j1 = jj[:, :, 0], -jj[:, :, 1]  # J = j0 + z j1
            a0 = a0 + j0 @ A3f
            a1 = a1 + j1 @ A3f
            c0 = c0 + j0 @ C3f
            c1 = c1 + j1 @ C3f
        # all (w, z) pairs
        A = (a0[:, None, :] + z[None, :, None] * a1[:, None, :]).reshape(K * nz, n, n)
        C = (c0[:, None, :] + z[None, :, None] * c1[:, None, :]).reshape(K * nz, m, n)
        ss = np.repeat(s, nz)
        Z = ss[:, None, None] * np.eye(n) - A
        self.evaluations += K * nz
        Gv = self._finish(Z, C)
        sv = _smax(Gv).reshape(K, nz)
        return _peak(sv, phi, [nz])

    def _envelope_many(self, w, nz):
        K = w.size
        n, m, q = self.n, self.m, self.q
        lags = self._lags()
        if len(lags) == 0:
            f = self.gain_at(w)
            return f, np.zeros(K)
        grid = _phase_grid(lags, nz)
        if grid is None:  # too many independent factors: the crude bound
            f = np.full(K, np.inf)
            if self.D2.size:
                f = np.array([scaled_norm2(self.D2) + self.tail_bound(x) for x in w])
            return f, np.zeros(K)
        Zs, phi, shape = grid  # (P, L) the factors of each sample point
        P = Zs.shape[0]
        out = np.empty(K)
        ang = np.empty(K)
        step = max(1, (1 << 16) // P)
        for i0 in range(0, K, step):
            wk = w[i0:i0 + step]
            k = wk.size
            got_lags, a0, c0, b0, d0, coef = self._phase_coefficients(wk)
            order = [got_lags.index(l) for l in lags]
            A, C, B, D = (x[:, None, :].copy() for x in (a0, c0, b0, d0))
            for col, i in enumerate(order):
                zc = Zs[None, :, col, None]
                ca, cc, cb, cd = coef[i]
                A = A + zc * ca[:, None, :]
                C = C + zc * cc[:, None, :]
                B = B + zc * cb[:, None, :]
                D = D + zc * cd[:, None, :]
            ss = np.repeat(1j * wk, P)
            Z = ss[:, None, None] * np.eye(n) - A.reshape(k * P, n, n)
            Gv = self._finish(Z, C.reshape(k * P, m, n), B.reshape(k * P, n, q),
                              D.reshape(k * P, m, q))
            self.evaluations += k * P
            f, a = _peak(_smax(Gv).reshape(k, P), phi, shape)
            out[i0:i0 + k], ang[i0:i0 + k] = f, a
        return out, ang

    def _lags(self) -> list:
        """The distinct lags of the fast factors (delays, and window edges below 0)."""
        lags = []
        for h, *_ in self.terms:
            if h not in lags:
                lags.append(h)
        for seg in self.segments:
            for l in ((-seg.a,) if seg.b == 0.0 else (-seg.a, -seg.b)):
                if l not in lags:
                    lags.append(l)
        return lags

    def tail_bound(self, w: float) -> float:
        """sigma_max G(i w') <= sigma_max(D2) + this, for every w' >= w > a_bar."""
        if w <= self.a_bar:
            return np.inf
        return self.c_bar * self.b_norm / (w - self.a_bar) + self.d_extra


def _phase_grid(lags, nz):
    """Sample points of the fast factors: (Z (P, L), the first factor's angles (P,),
    the grid shape), or None for more than four independent lags.

    Lags that are integer multiples n_l <= 32 of one l0 share one circle, z_l = z^{n_l}
    (z sampled nz max(n_l) times, at most 2048); otherwise a torus grid of 48 (two
    lags), 16 (three) or 8 (four) angles per factor."""
    lags = [float(x) for x in lags]
    lo = min(lags)
    for d in range(1, 25):
        l0 = lo / d
        mult = [x / l0 for x in lags]
        ns = [int(round(x)) for x in mult]
        if all(1 <= k <= 32 and abs(x - k) <= 1e-13 * k for x, k in zip(mult, ns)):
            P = min(nz * max(ns), 2048)
            phi = 2.0 * np.pi * np.arange(P) / P
            z = np.exp(1j * phi)
            return np.stack([z ** k for k in ns], axis=1), phi, [P]
    per = {2: 48, 3: 16, 4: 8}.get(len(lags))
    if per is None:
        return None
    phis = np.meshgrid(*([2.0 * np.pi * np.arange(per) / per] * len(lags)), indexing="ij")
    Z = np.stack([np.exp(1j * p.ravel()) for p in phis], axis=1)
    return Z, phis[0].ravel(), [per] * len(lags)


def _peak(sv, phi, shape):
    """The largest sample of each row of sv (K, P) plus, along every axis of the sample
    grid of ``shape``, the rise of the parabola through it and its two neighbours (an
    upper estimate of the maximum between the samples); and the maximiser's angle."""
    K = sv.shape[0]
    k = np.argmax(sv, axis=1)
    rows = np.arange(K)
    f0 = sv[rows, k]
    if int(np.prod(shape)) < 3:
        return f0, phi[k]
    idx = np.array(np.unravel_index(k, shape))  # (axes, K)
    total = np.zeros(K)
    G = sv.reshape((K,) + tuple(shape))
    for ax, size in enumerate(shape):
        if size < 3:
            continue
        im, ip = idx.copy(), idx.copy()
        im[ax] = (im[ax] - 1) % size
        ip[ax] = (ip[ax] + 1) % size
        fm = G[(rows,) + tuple(im)]
        fp = G[(rows,) + tuple(ip)]
        # the maximum between the z-points: parabola through the three (an upper estimate)
        curv = 2.0 * f0 - fm - fp
        with np.errstate(all="ignore"):
            bump = np.where(curv > 0, (fp - fm) ** 2 / (8.0 * curv), 0.0)
        bump = np.minimum(np.nan_to_num(bump, nan=0.0, posinf=0.0),
                          np.abs(f0 - fm) + np.abs(f0 - fp))
        total = total + bump
    return f0 + total, phi[k]


def _row_norms(X: np.ndarray) -> np.ndarray:
    """Euclidean norms of the rows, scaled (inf only beyond the float64 range)."""
    big = float(np.max(np.abs(X))) if X.size else 0.0
    if big == 0.0 or not np.isfinite(big):
        return np.full(X.shape[0], big)
    return big * np.sqrt(np.sum((X / big) ** 2, axis=1))


def _solve_small(Z, B):
    """Z^{-1} B for a stack of 1 x 1 or 2 x 2 matrices (Cramer; inf/nan where singular)."""
    if Z.shape[1] == 1:
        return (B if B.ndim == 3 else B[None, :, :]) / Z
    a, b, c, d = Z[:, 0, 0], Z[:, 0, 1], Z[:, 1, 0], Z[:, 1, 1]
    det = a * d - b * c
    B0, B1 = B[..., 0, :], B[..., 1, :]  # (q,) or, for a stack of B, (k, q)
    X = np.empty((Z.shape[0], 2, B.shape[-1]), complex)
    X[:, 0, :] = (d[:, None] * B0 - b[:, None] * B1) / det[:, None]
    X[:, 1, :] = (a[:, None] * B1 - c[:, None] * B0) / det[:, None]
    return X


def scaled_norm2(X) -> float:
    """The 2-norm, scaled (no overflow for entries near the float64 maximum)."""
    return norm2(np.asarray(X, dtype=float))


def _smax(G: np.ndarray) -> np.ndarray:
    """sigma_max of a stack of matrices (closed forms when one side is 1 or 2)."""
    if G.shape[1] == 1 or G.shape[2] == 1:
        return np.sqrt(np.sum(G.real ** 2 + G.imag ** 2, axis=(1, 2)))
    if G.shape[1] == 2 or G.shape[2] == 2:
        # the 2 x 2 Hermitian H = G^H G (or G G^H): lambda_max without cancellation
        ax = 1 if G.shape[2] == 2 else 2
        if ax == 1:
            u, v = G[:, :, 0], G[:, :, 1]
        else:
            u, v = G[:, 0, :], G[:, 1, :]
        a = np.sum(u.real ** 2 + u.imag ** 2, axis=1)
        d = np.sum(v.real ** 2 + v.imag ** 2, axis=1)
        b = np.sum(np.conj(u) * v, axis=1)
        lam = 0.5 * (a + d) + np.sqrt(0.25 * (a - d) ** 2 + (b.real ** 2 + b.imag ** 2))
        return np.sqrt(lam)
    out = np.full(G.shape[0], np.inf)  # an upper estimate where G is not finite
    ok = np.all(np.isfinite(G), axis=(1, 2))
    if np.any(ok):
        try:
            out[ok] = np.linalg.svd(G[ok], compute_uv=False)[:, 0]
        except np.linalg.LinAlgError:  # LAPACK did not converge: one at a time
            for i in np.flatnonzero(ok):
                try:
                    out[i] = np.linalg.svd(G[i], compute_uv=False)[0]
                except np.linalg.LinAlgError:
                    pass
    return out


def transfer_function(system: DelaySystem, r: float, s) -> np.ndarray:
    """G(s) = C(s) Delta(s)^{-1} B(s) + D2 of the channel w -> z (with u = 0).

    A(s) = A1 + A2 e^{-s r} + sum_i J_i(s) A3_i and C(s) = C1 + C2 e^{-s r} +
    sum_i J_i(s) C3_i, with J(s) = int_{-r}^0 e^{s tau} m(tau) dtau in closed form,
    Delta(s) = s I - A(s) and B(s) = B2.  With further delays h_k and kernel segments
    [a_j, b_j]: A(s) and C(s) gain A_k e^{-s h_k}, C_k e^{-s h_k} and each window's
    int A3~_j(tau) e^{s tau} dtau (C3~_j likewise), and B(s) = B2 + sum_k B2_k e^{-s h_k}.

    Parameters
    ----------
    system : DelaySystem
    r : float
        The delay, > 0 (the r-dependent delays and windows are evaluated there).
    s : complex or array_like of complex
        Points of the complex plane (use ``1j * omega`` for the frequency response).

    Returns
    -------
    ndarray of complex, shape s.shape + (m, q)
        NaN where s is a characteristic root.
    """
    check_system(system)
    r = check_delay(r)
    try:
        s_arr = np.asarray(s, dtype=complex)
    except (TypeError, ValueError):
        raise ValidationError("s: expected complex numbers") from None
    if not np.all(np.isfinite(s_arr)):
        raise ValidationError("s: expected finite complex numbers")
    with np.errstate(all="ignore"):
        ch = Channel(system, r)
        out = ch.G(s_arr.ravel())
    return out.reshape(s_arr.shape + (system.m, system.q))
