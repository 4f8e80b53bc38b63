"""The kernel transform J(s) = int_{-r}^0 e^{s tau} m(tau) dtau, its derivative and m(tau).

One :class:`_KernelTransform` per (basis, r), cached on the basis (:func:`kernel_transform`):
closed forms through the eigen-decomposition of M when that is safe; otherwise (defective
M: polynomial and quasi-polynomial bases) composite Gauss-Legendre quadrature where
|s| r is moderate -- the block-exponential closed form cancels there (a relative error
1e-6 near s = 0 for the basis 1..tau^4 at r = 200) -- and the closed form beyond
(:func:`~krasovskii._model.windows.laplace_window`; the rule, chosen by an a-priori error
bound, is cached per (basis, r)).  Used by the characteristic matrix, the collocation
quadrature and the transfer function of :mod:`krasovskii._judges.frequency`.

A distributed term on a window [a, b] of the history (issue 17) is a
:class:`SegmentTransform`: with L = b - a and sigma = tau - b,

    int_a^b e^{s tau} m(tau) dtau = e^{s b} int_{-L}^0 e^{s sigma} e^{M sigma} m(b) dsigma,

the transform of the shifted functions sigma -> m(b + sigma) (the same M, m(b) in place of
m(0)) on [-L, 0], so that the same closed forms and quadrature rules apply.  A window
[-r, 0] is the paper's and uses :func:`kernel_transform` itself.
"""

from __future__ import annotations

import math

import numpy as np

from ..._limits import KernelLimitError
from ..._model.basis import KernelBasis
from ..._model.windows import check_growth, laplace_nodes, laplace_window, window_growth
from .caches import QUIET, basis_cache, gauss, ignore_errors, lru_get, quiet_numpy, round_up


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
        basis.check_window(r)  # the limit kernel_growth (krasovskii._limits), before any work
        self.basis = basis
        self.r = r
        self.rho = basis.rho
        info = lru_get(basis_cache(basis), "eigen", lambda: _basis_eigen(basis))
        self.mu_max = info["mu_max"]
        self.fast = info["fast"]
        if self.fast:
            self.mu = info["mu"]
            self.Vc = info["Vc"]
            self.VcT = np.ascontiguousarray(self.Vc.T)
            self._consts = _fast_consts(r)
        self._norm_grid = None
        self._nodes = None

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
            Q = round_up(64 + int(math.ceil(2.0 * self.r * self.mu_max)))
            xg, wg = gauss(Q, f"kernel norm quadrature at r = {self.r:g}")
            tau = 0.5 * self.r * (xg - 1.0)
            self._norm_grid = (tau, 0.5 * self.r * wg, self.m(tau))
        return self._norm_grid

    # -------------------------------------------------------------- J(s)
    def J(self, s, derivative: bool = False):
        """J(s) (and dJ/ds): (..., rho) complex arrays, vectorised over s."""
        s = np.asarray(s, dtype=complex)
        if self.fast:
            return _fast_J(self.mu, self.VcT, self.r, s, derivative, self._consts)
        if self._nodes is None:
            b = self.basis
            self._nodes = (laplace_nodes(b.M, b.m0, self.r, evaluator=b.evaluator),)
        return laplace_window(self.basis.M, self.basis.m0, s, self.r, derivative=derivative,
                              nodes=self._nodes[0])


def _fast_m(mu, Vc, tau):
    return np.exp(np.multiply.outer(tau, mu)).dot(Vc.T).real


_TINY_W = 1e-3


def _fast_J(mu, VcT, r, s, derivative, consts=None):
    """J(s) = V diag(r E(-(s + mu) r)) V^{-1} m0 and dJ/ds = -r^2 V diag(E'(..)) V^{-1} m0.

    ``consts``: :func:`_fast_consts` of r (made here when not given).  The scalars enter
    as 0-d complex arrays in the places of the Python floats they replace (the same
    complex products, without the cast of a float on every call), and the temporaries
    are updated in place (the same ufuncs on the same operands): the same floats."""
    if not QUIET.depth:  # (errors ignored: inside quiet_numpy, without a nested errstate)
        with quiet_numpy():
            return _fast_J(mu, VcT, r, s, derivative, consts)
    c_r, c_neg_r, c_neg_r2 = _fast_consts(r) if consts is None else consts
    w = np.add.outer(s, mu)  # (..., rho)
    np.multiply(w, c_neg_r, out=w)  # (s + mu) (-r)
    tiny = np.abs(w) < _TINY_W
    any_tiny = np.count_nonzero(tiny)
    E = np.expm1(w)
    np.divide(E, w, out=E)
    if any_tiny:
        wt = w[tiny]
        # E(w) = sum w^k/(k+1)!  (error < |w|^5 / 720)
        E[tiny] = 1.0 + wt * (0.5 + wt * (1.0 / 6 + wt * (1.0 / 24 + wt / 120)))
    J = (c_r * E).dot(VcT)
    if not derivative:
        return J
    # E'(w) = (e^w - E(w)) / w = sum (k+1) w^k / (k+2)!
    dE = np.exp(w)
    np.subtract(dE, E, out=dE)
    np.divide(dE, w, out=dE)
    if any_tiny:
        dE[tiny] = 0.5 + wt * (1.0 / 3 + wt * (0.125 + wt * (1.0 / 30 + wt / 144)))
    np.multiply(c_neg_r2, dE, out=dE)  # (-r r) dE
    return J, dE.dot(VcT)


def _fast_consts(r: float):
    """r, -r and -r r as 0-d complex arrays (for :func:`_fast_J`)."""
    return (np.array(complex(r)), np.array(complex(-r)), np.array(complex(-r * r)))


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


def kernel_transform(basis: KernelBasis, r: float) -> _KernelTransform:
    return lru_get(basis_cache(basis), ("transform", r), lambda: _KernelTransform(basis, r))


class SegmentTransform:
    """m(tau), J(s) = int_a^b e^{s tau} m(tau) dtau and dJ/ds for one window [a, b], b <= 0.

    J(s) = e^{s b} J~(s) and dJ/ds = e^{s b} (b J~(s) + dJ~/ds), J~ the transform of the
    shifted functions sigma -> m(b + sigma) on [-L, 0], L = b - a.  For b = 0 this is
    exactly :func:`kernel_transform` (the paper's window when L = r).  The shifted
    functions reuse the eigen-decomposition of M (fast path: V diag(e^{mu b}) V^{-1} m(0)
    = m(b)) or, for defective M, the composite Gauss-Legendre rule of
    :func:`~krasovskii._model.windows.laplace_nodes` on [-L, 0] with m(b) in place of m(0)
    (and the basis' stable evaluator, shifted).  The growth of m over [a, b] relative to
    m(b) is checked against the limit ``kernel_growth`` first.

    Attributes
    ----------
    a, b, L : float
        The window and its length.
    basis : KernelBasis
        The functions m(tau) (tau absolute).
    mu_max : float
        The spectral radius of M.
    """

    def __init__(self, basis: KernelBasis, a: float, b: float):
        self.a, self.b = float(a), float(b)
        self.L = L = self.b - self.a
        self.basis = basis
        self.M = basis.M
        self.rho = basis.rho
        if self.b == 0.0:
            self._tr = kernel_transform(basis, L)
            self.mu_max = self._tr.mu_max
            self.fast = self._tr.fast
            return
        self._tr = None
        info = lru_get(basis_cache(basis), "eigen", lambda: _basis_eigen(basis))
        self.mu_max = info["mu_max"]
        b = self.b
        ev = basis.evaluator
        self._ev = None if ev is None else (lambda sig: np.asarray(ev(np.asarray(sig) + b)))
        self.fast = bool(info["fast"])
        self._mb = None
        settled = False
        finite_Vc = False
        if self.fast:
            with ignore_errors():
                Vc = info["Vc"] * np.exp(info["mu"] * b)[None, :]
                # m(b) from the modes: when the closed-form growth bound settles the limit
                # with it, m(b) by a matrix exponential (the check's own) would too
                mb_modes = Vc.sum(axis=1).real
                # (np.linalg.norm of a vector: the square root of the dot of its
                # contiguous copy with itself)
                x = mb_modes.ravel(order="K")
                nb = math.sqrt(float(x.dot(x)))
            finite_Vc = np.count_nonzero(np.isfinite(Vc)) == Vc.size
            settled = bool(finite_Vc and nb > 0 and basis.growth_settled(L, b, nb))
        if not settled:
            mb = self.mb
            name = f"{basis.name or f'rho={self.rho}'} on the window [{self.a:g}, {self.b:g}]"
            if not np.all(np.isfinite(mb)) or not np.any(mb):
                check_growth(math.inf, name, L)
            if not basis.growth_settled(L, b, float(np.linalg.norm(mb))):  # (closed form)
                with np.errstate(all="ignore"):
                    growth = window_growth(basis.M, mb, L, evaluator=self._ev)
                check_growth(growth, name, L)
        if self.fast:
            if not finite_Vc:  # pragma: no cover - caught by the growth check
                raise KernelLimitError(f"kernel basis {basis.name or f'rho={self.rho}'} on "
                                       f"the window [{self.a:g}, {self.b:g}]: m(b) beyond "
                                       f"the float64 range")
            self.mu = info["mu"]
            self.Vc = Vc  # m(b + sigma) = Re V diag(e^{mu sigma}) c_b
            self.VcT = np.ascontiguousarray(Vc.T)
            self._consts = _fast_consts(L)
        self._b = np.array(complex(b))  # (b as a 0-d complex array: the same products)
        self._nodes = None
        self._norm_grid = None

    @property
    def mb(self) -> np.ndarray:
        """m(b) by the basis' own evaluation (a matrix exponential), made on first use."""
        if self._mb is None:
            self._mb = np.asarray(self.basis(self.b), dtype=float).reshape(self.rho)
        return self._mb

    def m(self, tau) -> np.ndarray:
        """m at the absolute tau (in [a, b]): (len(tau), rho)."""
        tau = np.asarray(tau, dtype=float)
        if self._tr is not None:
            return self._tr.m(tau)
        if self.fast:
            return _fast_m(self.mu, self.Vc, tau - self.b)
        return np.asarray(self.basis(tau), dtype=float).reshape(tau.shape + (self.rho,))

    def norm_grid(self):
        """A fine Gauss-Legendre grid on [a, b] (absolute tau), its weights and m there."""
        if self._tr is not None:
            return self._tr.norm_grid()
        if self._norm_grid is None:
            Q = round_up(64 + int(math.ceil(2.0 * self.L * self.mu_max)))
            xg, wg = gauss(Q, f"kernel norm quadrature on [{self.a:g}, {self.b:g}]")
            tau = self.b + 0.5 * self.L * (xg - 1.0)
            self._norm_grid = (tau, 0.5 * self.L * wg, self.m(tau))
        return self._norm_grid

    def J(self, s, derivative: bool = False):
        """J(s) (and dJ/ds): (..., rho) complex arrays, vectorised over s."""
        if self._tr is not None:
            return self._tr.J(s, derivative)
        s = np.asarray(s, dtype=complex)
        # (J~ is the same number with or without its derivative)
        if self.fast:
            got = _fast_J(self.mu, self.VcT, self.L, s, derivative, self._consts)
        else:
            if self._nodes is None:
                self._nodes = (laplace_nodes(self.M, self.mb, self.L, evaluator=self._ev),)
            got = laplace_window(self.M, self.mb, s, self.L, derivative=derivative,
                                 nodes=self._nodes[0])
        Jt, dJt = got if derivative else (got, None)
        if not QUIET.depth:
            with quiet_numpy():
                return self._shifted(s, Jt, dJt, derivative)
        return self._shifted(s, Jt, dJt, derivative)

    def _shifted(self, s, Jt, dJt, derivative):
        """J = e^{s b} J~ and dJ/ds = e^{s b} (b J~ + dJ~/ds) (errors ignored by the caller)."""
        b = self._b
        e = np.exp(s * b)[..., None]
        J = e * Jt
        if not derivative:
            return J
        return J, e * (b * Jt + dJt)


def segment_transform(basis: KernelBasis, a: float, b: float) -> SegmentTransform:
    """The :class:`SegmentTransform` of ``basis`` on [a, b] (cached on the basis)."""
    return lru_get(basis_cache(basis), ("segment", float(a), float(b)),
                   lambda: SegmentTransform(basis, a, b))
