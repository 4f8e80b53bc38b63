"""The initial function phi(tau), tau in [-H, 0], of a simulation, and zeta(0).

H is the delay r for the paper's model and ``system.history_length(r)`` (the largest delay
or window edge) for a system with several delays.  A history is a constant, samples
(interpolated by a not-a-knot cubic spline) or a callable; :meth:`History.zeta0` gives the
initial value of the distributed term zeta(0) = int_{-r}^0 (m(tau) (x) I_n) phi(tau) dtau,
exactly for a constant history, and :meth:`History.window_integral` the same integral on
any window of the history (the segments of a system with several delays).
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.integrate as si
from scipy.interpolate import CubicSpline

from ..._errors import ValidationError
from ..._model.windows import laplace_window


class History:
    """The initial function phi(tau), tau in [-r, 0] (r: the length of the history, named
    ``label`` in messages: "r" or "H"), and zeta(0)."""

    def __init__(self, history, history_grid, n, r, label="r"):
        self.n = n
        self.r = r
        self.constant = None
        self._fun = None
        self.knots = None
        if callable(history):
            if history_grid is not None:
                raise ValidationError("history_grid: only used with an array of history samples")
            self._user = history
            self._fun = self._checked_callable
            for tau in (-r, 0.0):
                self._checked_callable(tau)
            return
        if isinstance(history, (bool, np.bool_)):
            raise ValidationError("history: expected numbers, got a boolean")
        try:
            arr = np.array(history, dtype=float)
        except (TypeError, ValueError):
            raise ValidationError(
                "history: expected a number, a vector of length n, an array of samples "
                f"or a callable phi(tau), got {type(history).__name__}") from None
        if not np.all(np.isfinite(arr)):
            raise ValidationError("history: expected finite entries, got NaN or inf")
        if history_grid is not None:
            grid = np.array(history_grid, dtype=float)
            if grid.ndim != 1 or grid.size < 2:
                raise ValidationError(
                    "history_grid: expected a 1-D array of at least 2 times, got shape "
                    f"{grid.shape}")
            if not np.all(np.isfinite(grid)) or np.any(np.diff(grid) <= 0):
                raise ValidationError("history_grid: expected finite, strictly increasing times")
            tol = 1e-9 * max(1.0, r)
            if abs(grid[0] + r) > tol or abs(grid[-1]) > tol:
                raise ValidationError(
                    f"history_grid: expected times from -{label} = {-r:g} to 0, got "
                    f"[{grid[0]:g}, {grid[-1]:g}]")
            grid[0], grid[-1] = -r, 0.0
            if arr.size != grid.size * n or (arr.ndim == 2 and arr.shape != (grid.size, n)) \
                    or arr.ndim > 2:
                raise ValidationError(
                    f"history: expected samples of shape ({grid.size}, {n}) on history_grid, "
                    f"got shape {arr.shape}")
            self._set_samples(grid, arr.reshape(grid.size, n))
            return
        if arr.ndim == 0:
            self._set_constant(np.full(n, float(arr)))
        elif arr.ndim == 1 and arr.size == n:
            self._set_constant(arr)
        elif arr.ndim == 2 and arr.shape == (1, n):
            self._set_constant(arr[0])
        elif arr.ndim == 2 and arr.shape[1] == n and arr.shape[0] >= 2:
            self._set_samples(np.linspace(-r, 0.0, arr.shape[0]), arr)
        elif n == 1 and arr.ndim == 1 and arr.size >= 2:
            self._set_samples(np.linspace(-r, 0.0, arr.size), arr.reshape(-1, 1))
        else:
            raise ValidationError(
                f"history: expected a number, a vector of length {n}, samples of shape "
                f"(k, {n}) on a uniform grid of [-{label}, 0] (or on history_grid), or a callable "
                f"phi(tau) -> ({n},), got shape {arr.shape}")

    def _set_constant(self, v):
        self.constant = np.array(v, dtype=float)

    def _set_samples(self, grid, samples):
        self.knots = grid
        self._spline = CubicSpline(grid, samples, axis=0)
        self._fun = lambda tau: self._spline(tau)

    def _checked_callable(self, tau):
        try:
            v = self._user(tau)
        except Exception as exc:
            raise ValidationError(
                f"history: phi({tau:g}) raised {type(exc).__name__}: {exc}") from exc
        try:
            v = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise ValidationError(f"history: phi({tau:g}) did not return numbers") from None
        if v.shape != (self.n,):
            if v.size == self.n and v.ndim <= 1:
                v = v.reshape(self.n)
            else:
                raise ValidationError(
                    f"history: expected phi(tau) to return shape ({self.n},), got {v.shape} at "
                    f"tau = {tau:g}")
        if not np.all(np.isfinite(v)):
            raise ValidationError(f"history: phi({tau:g}) is not finite")
        return v

    def __call__(self, tau):
        """phi(tau) for a scalar tau in [-r, 0] (the history's own window)."""
        if self.constant is not None:
            return self.constant
        return self._fun(float(tau))

    def values(self, taus):
        taus = np.asarray(taus, dtype=float)
        if self.constant is not None:
            return np.broadcast_to(self.constant, (taus.size, self.n)).copy()
        if self.knots is not None:
            return np.asarray(self._spline(taus)).reshape(taus.size, self.n)
        return np.array([self._fun(float(t)) for t in taus]).reshape(taus.size, self.n)

    def zeta0(self, basis, rtol, atol):
        """zeta(0) = int_{-r}^0 (m(tau) (x) I_n) phi(tau) dtau.

        Exact (closed form, basis.laplace(0, r) = int m) for a constant history; otherwise
        adaptive Gauss-Kronrod (21 points, scipy ``quad_vec``) with epsrel = rtol and
        epsabs = atol, splitting at the sample points of a sampled history.  Its error
        estimate and whether it reached the tolerance are kept in ``zeta0_error`` and
        ``zeta0_converged`` (the simulation's ``stats``), not warned about.
        """
        r = self.r
        self.zeta0_error, self.zeta0_converged = 0.0, True
        if self.constant is not None:
            if not np.any(self.constant):
                return np.zeros(basis.rho * self.n)
            Jm = np.real(basis.laplace(0.0, r))
            return np.kron(Jm, self.constant)

        def f(tau):
            return np.kron(basis(tau), self(tau))

        pts = None if self.knots is None or self.knots.size <= 2 else tuple(self.knots[1:-1])
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res, err, info = si.quad_vec(f, -r, 0.0, epsabs=atol, epsrel=rtol, norm="max",
                                         points=pts, full_output=True, limit=10000)
        self.zeta0_error = float(err)
        self.zeta0_converged = bool(info.success)
        res = np.asarray(res, dtype=float)
        if not np.all(np.isfinite(res)):
            raise ValidationError("history: the integral zeta(0) of phi against the kernel "
                                  "basis is not finite")
        return res

    def window_integral(self, basis, lo, hi, shift, rtol, atol):
        """int_lo^hi (m(s + shift) (x) I_n) phi(s) ds for -r <= lo < hi <= 0: (rho n,).

        Exact for a constant history (int_lo^hi m(s + shift) ds =
        int_{-(hi - lo)}^0 e^{M sigma} m(hi + shift) dsigma in closed form); otherwise
        adaptive Gauss-Kronrod as in :meth:`zeta0`, splitting at the sample points inside
        (lo, hi).  Returns (value, error estimate, converged).
        """
        if not hi > lo:
            return np.zeros(basis.rho * self.n), 0.0, True
        if self.constant is not None:
            if not np.any(self.constant):
                return np.zeros(basis.rho * self.n), 0.0, True
            mb = np.asarray(basis(hi + shift), dtype=float)
            Jm = np.real(laplace_window(np.asarray(basis.M, float), mb, 0.0, hi - lo))
            return np.kron(Jm, self.constant), 0.0, True

        def f(s):
            return np.kron(basis(s + shift), self(s))

        pts = None
        if self.knots is not None:
            inner = self.knots[(self.knots > lo) & (self.knots < hi)]
            pts = tuple(inner) if inner.size else None
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res, err, info = si.quad_vec(f, lo, hi, epsabs=atol, epsrel=rtol, norm="max",
                                         points=pts, full_output=True, limit=10000)
        res = np.asarray(res, dtype=float)
        if not np.all(np.isfinite(res)):
            raise ValidationError("history: the integral of phi against a kernel basis "
                                  "is not finite")
        return res, float(err), bool(info.success)
