"""Frequency response of the disturbance channel w -> z.

With u = 0 (apply :meth:`DelaySystem.closed_loop` first for a closed loop),

    G(s) = C(s) (s I - A(s))^{-1} B2 + D2,
    A(s) = A1 + A2 e^{-s r} + sum_i J_i(s) A3_i,
    C(s) = C1 + C2 e^{-s r} + sum_i J_i(s) C3_i,
    J(s) = int_{-r}^0 e^{s tau} m(tau) dtau      (closed form, no quadrature).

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
from ..spectrum.transform import kernel_transform

__all__ = ["transfer_function"]


class Channel:
    """The matrices of w -> z at one delay, and fast batched evaluations of G."""

    def __init__(self, system: DelaySystem, r: float):
        self.r = r
        self.n, self.m, self.q = system.n, system.m, system.q
        n = self.n
        self.A1, self.A2 = np.asarray(system.A1), np.asarray(system.A2)
        self.B2 = np.asarray(system.B2)
        self.C1, self.C2 = np.asarray(system.C1), np.asarray(system.C2)
        self.D2 = np.asarray(system.D2)
        A3b = np.asarray(system.kernel_blocks("A3"))  # (rho, n, n)
        C3b = np.asarray(system.kernel_blocks("C3"))  # (rho, m, n)
        self.rho = A3b.shape[0]
        self.A3flat = A3b.reshape(self.rho, n * n)
        self.C3flat = C3b.reshape(self.rho, self.m * n)
        self.has_kernel = bool(np.any(A3b != 0) or np.any(C3b != 0))
        self.basis = system.basis
        self.tr = kernel_transform(system.basis, r) if self.has_kernel else None
        self.evaluations = 0
        # norms for the high-frequency bounds: ||A(i w)|| <= a_bar, ||C(i w)|| <= c_bar
        kA = kC = 0.0
        if self.has_kernel:
            tau, wq, mq = self.tr.norm_grid()
            with np.errstate(all="ignore"):
                kA = 1.05 * float(np.sum(wq * _row_norms(mq @ self.A3flat)))
                kC = 1.05 * float(np.sum(wq * _row_norms(mq @ self.C3flat)))
        self.a_bar = scaled_norm2(self.A1) + scaled_norm2(self.A2) + kA
        self.c_bar = scaled_norm2(self.C1) + scaled_norm2(self.C2) + kC
        self.b_norm = scaled_norm2(self.B2)
        # does G depend on z = e^{-i w r} at all (a delay or a kernel)?
        self.delayed = bool(np.any(self.A2 != 0) or np.any(self.C2 != 0) or self.has_kernel)

    # -------------------------------------------------------------- G(s)
    def _assemble(self, s, J, E):
        """(k, n, n) s I - A(s), (k, m, n) C(s) from J(s) (k, rho) and E = e^{-s r}."""
        n, m = self.n, self.m
        k = s.shape[0]
        A = self.A1.ravel() + np.multiply.outer(E, self.A2.ravel())
        C = self.C1.ravel() + np.multiply.outer(E, self.C2.ravel())
        if J is not None:
            A = A + J @ self.A3flat
            C = C + J @ self.C3flat
        A = A.reshape(k, n, n)
        C = C.reshape(k, m, n)
        Z = s[:, None, None] * np.eye(n) - A
        return Z, C

    def _finish(self, Z, C):
        k = Z.shape[0]
        if self.n <= 2:
            with np.errstate(all="ignore"):
                X = _solve_small(Z, self.B2)
            X[~np.isfinite(X)] = np.nan  # s is a characteristic root
            return C @ X + self.D2
        B = np.broadcast_to(self.B2, (k,) + self.B2.shape)
        try:
            X = np.linalg.solve(Z, B)
        except np.linalg.LinAlgError:
            X = np.empty((k, self.n, self.q), complex)
            for i in range(k):
                try:
                    X[i] = np.linalg.solve(Z[i], self.B2)
                except np.linalg.LinAlgError:  # s is a characteristic root
                    X[i] = np.nan
        return C @ X + self.D2

    def G(self, s) -> np.ndarray:
        """G(s) for a 1-D array of s: (k, m, q)."""
        s = np.asarray(s, dtype=complex).ravel()
        self.evaluations += s.size
        with np.errstate(over="ignore", invalid="ignore"):
            E = np.exp(-self.r * s)
            J = self.tr.J(s) if self.has_kernel else None
            Z, C = self._assemble(s, J, E)
        return self._finish(Z, C)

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
    def envelope(self, w: np.ndarray, nz: int = 64):
        """f*(w) = max over |z| = 1 of sigma_max F(w, z), with z in place of e^{-i w r}.

        Valid for w above every |eig M| (J(i w) = (i w I + M)^{-1}(m(0) - z m(-r))).
        Returns (f*, the maximising z angle).
        """
        w = np.asarray(w, dtype=float)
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
            M = self.basis.M
            rho = self.rho
            R = s[:, None, None] * np.eye(rho) + M  # (K, rho, rho)
            rhs = np.stack([self.basis.m0, self.basis(-self.r)], axis=1)  # (rho, 2)
            try:
                jj = np.linalg.solve(R, np.broadcast_to(rhs, (K, rho, 2)))  # (K, rho, 2)
            except np.linalg.LinAlgError:  # i w = -eig M exactly: no bound there
                jj = np.full((K, rho, 2), np.inf + 0j)
            j0, j1 = jj[:, :, 0], -jj[:, :, 1]  # J = j0 + z j1
            a0 = a0 + j0 @ self.A3flat
            a1 = a1 + j1 @ self.A3flat
            c0 = c0 + j0 @ self.C3flat
            c1 = c1 + j1 @ self.C3flat
        # all (w, z) pairs
        A = (a0[:, None, :] + z[None, :, None] * a1[:, None, :]).reshape(K * nz, n, n)
        C = (c0[:, None, :] + z[None, :, None] * c1[:, None, :]).reshape(K * nz, m, n)
        ss = np.repeat(s, nz)
        Z = ss[:, None, None] * np.eye(n) - A
        self.evaluations += K * nz
        Gv = self._finish(Z, C)
        sv = _smax(Gv).reshape(K, nz)
        k = np.argmax(sv, axis=1)
        rows = np.arange(K)
        f0 = sv[rows, k]
        if nz < 3:
            return f0, phi[k]
        fm = sv[rows, (k - 1) % nz]
        fp = sv[rows, (k + 1) % nz]
        # the maximum between the z-points: parabola through the three (an upper estimate)
        curv = 2.0 * f0 - fm - fp
        with np.errstate(all="ignore"):
            bump = np.where(curv > 0, (fp - fm) ** 2 / (8.0 * curv), 0.0)
        bump = np.minimum(np.nan_to_num(bump, nan=0.0, posinf=0.0),
                          np.abs(f0 - fm) + np.abs(f0 - fp))
        return f0 + bump, phi[k]

    def tail_bound(self, w: float) -> float:
        """sigma_max G(i w') <= sigma_max(D2) + this, for every w' >= w > a_bar."""
        if w <= self.a_bar:
            return np.inf
        return self.c_bar * self.b_norm / (w - self.a_bar)


def _row_norms(X: np.ndarray) -> np.ndarray:
    """Euclidean norms of the rows, scaled (inf only beyond the float64 range)."""
    big = float(np.max(np.abs(X))) if X.size else 0.0
    if big == 0.0 or not np.isfinite(big):
        return np.full(X.shape[0], big)
    return big * np.sqrt(np.sum((X / big) ** 2, axis=1))


def _solve_small(Z, B):
    """Z^{-1} B for a stack of 1 x 1 or 2 x 2 matrices (Cramer; inf/nan where singular)."""
    if Z.shape[1] == 1:
        return B[None, :, :] / Z
    a, b, c, d = Z[:, 0, 0], Z[:, 0, 1], Z[:, 1, 0], Z[:, 1, 1]
    det = a * d - b * c
    X = np.empty((Z.shape[0], 2, B.shape[1]), complex)
    X[:, 0, :] = (d[:, None] * B[0] - b[:, None] * B[1]) / det[:, None]
    X[:, 1, :] = (a[:, None] * B[1] - c[:, None] * B[0]) / det[:, None]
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
    """G(s) = C(s)(s I - A(s))^{-1} B2 + D2 of the channel w -> z (with u = 0).

    A(s) = A1 + A2 e^{-s r} + sum_i J_i(s) A3_i and C(s) = C1 + C2 e^{-s r} +
    sum_i J_i(s) C3_i, with J(s) = int_{-r}^0 e^{s tau} m(tau) dtau in closed form.

    Parameters
    ----------
    system : DelaySystem
    r : float
        The delay, > 0.
    s : complex or array_like of complex
        Points of the complex plane (use ``1j * omega`` for the frequency response).

    Returns
    -------
    ndarray of complex, shape s.shape + (m, q)
        NaN where s is a characteristic root.
    """
    if hasattr(system, "require_single_delay"):
        system.require_single_delay("the frequency response")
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
