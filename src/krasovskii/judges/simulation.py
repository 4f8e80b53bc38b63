"""Time-domain simulation of the distributed-delay system (1) / closed loop (3).

The distributed term is treated exactly, not by a quadrature of the stored history.  With

    zeta(t) = int_{-r}^0 (m(tau) (x) I_n) x(t + tau) dtau,

Assumption 1 (dm/dtau = M m, eq 2) and an integration by parts give eq (27),

    zeta'(t) = (m(0) (x) I_n) x(t) - (m(-r) (x) I_n) x(t - r) - (M (x) I_n) zeta(t),

so the augmented state y = [x; zeta] of size n (1 + rho) obeys an ordinary differential
equation with the single discrete delay r,

    x' = A1 x + A2 x(t - r) + A3 zeta + B1 u + B2 w.

It is integrated by the method of steps: one adaptive DOP853 run (scipy ``solve_ivp``
with dense output) per segment [k r, (k + 1) r], so that the points k r, where the
solution's derivatives jump, are mesh points.  On the first segment x(t - r) is the
initial history; afterwards it is the previous segment's dense output (an interpolant of
order 7).  Only the initial value zeta(0) may need a quadrature: it is exact for a
constant history (basis.laplace(0, r) = int m) and an adaptive Gauss-Kronrod quadrature
of phi otherwise.

When -M has an eigenvalue with positive real part (a basis that decays as tau increases,
e.g. m = exp(-a tau)), the zeta equation amplifies rounding like exp(-M t) although the
true zeta stays bounded.  Then zeta is re-synchronised at every segment start with a
Gauss-Legendre quadrature of the previous segment's dense output (``resync``).
"""

from __future__ import annotations

import json
import numbers
import warnings
from bisect import bisect_right
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
import scipy.integrate as si
from scipy.interpolate import CubicSpline
from scipy.optimize import minimize_scalar

from .._validate import as_positive, frozen
from ..errors import SolverFailure, ValidationError
from ..model.expressions import T as _T_SYMBOL
from ..model.expressions import parse_expression
from ..model.system import DelaySystem

__all__ = [
    "SimulationResult",
    "SinusoidSearch",
    "ExpressionSignal",
    "simulate",
    "l2_gain_estimate",
    "worst_case_sinusoid",
    "disturbance_from_expressions",
]

# Gauss-Legendre nodes on [0, 1] used to integrate over each solver step
_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W

# Chebyshev points of the first kind on [0, 1] and the matrix taking values there to
# Chebyshev coefficients: a degree-7 polynomial (one DOP853 dense-output step) is
# reproduced exactly, in a well-conditioned basis.
_CH_DEG = 7
_CH_THETA = np.pi * (np.arange(_CH_DEG + 1) + 0.5) / (_CH_DEG + 1)
_CH_X = 0.5 * (1.0 + np.cos(_CH_THETA))
_CH_V2C = (2.0 / (_CH_DEG + 1)) * np.cos(np.outer(np.arange(_CH_DEG + 1), _CH_THETA))
_CH_V2C[0] *= 0.5


# ---------------------------------------------------------------------------- history
class _History:
    """The initial function phi(tau), tau in [-r, 0], and zeta(0)."""

    def __init__(self, history, history_grid, n, r):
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
                    f"history_grid: expected times from -r = {-r:g} to 0, got "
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
                f"(k, {n}) on a uniform grid of [-r, 0] (or on history_grid), or a callable "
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
        """phi(tau) for a scalar tau in [-r, 0]."""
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
        epsabs = atol, splitting at the sample points of a sampled history.
        """
        r = self.r
        if self.constant is not None:
            if not np.any(self.constant):
                return np.zeros(basis.rho * self.n)
            Jm = np.real(basis.laplace(0.0, r))
            return np.kron(Jm, self.constant)

        def f(tau):
            return np.kron(basis(tau), self(tau))

        pts = None if self.knots is None or self.knots.size <= 2 else tuple(self.knots[1:-1])
        res, err, info = si.quad_vec(f, -r, 0.0, epsabs=atol, epsrel=rtol, norm="max",
                                     points=pts, full_output=True, limit=10000)
        if not info.success:
            warnings.warn(f"history: the quadrature of zeta(0) did not reach the tolerance "
                          f"(error estimate {err:.2e}); is phi smooth?", RuntimeWarning,
                          stacklevel=3)
        return np.asarray(res, dtype=float)


def _checked_signal(fun, name, size):
    """Wrap a callable t -> (size,) array with a shape check (finiteness is checked at
    t = 0 here and, for later times, when the integrator fails)."""
    if not callable(fun):
        raise ValidationError(f"{name}: expected a callable t -> ({size},) array, "
                              f"got {type(fun).__name__}")
    shape = (size,)

    def g(t):
        try:
            v = np.asarray(fun(t), dtype=float)
        except (TypeError, ValueError):
            raise ValidationError(f"{name}: {name}({t:g}) did not return numbers") from None
        if v.shape != shape:
            if v.size == size and v.ndim <= 1:
                v = v.reshape(size)
            else:
                raise ValidationError(
                    f"{name}: expected {name}(t) to return shape ({size},), got {v.shape} "
                    f"at t = {t:g}")
        return v

    if not np.all(np.isfinite(g(0.0))):
        raise ValidationError(f"{name}: {name}(0) is not finite")
    g.name = name
    return g


# ---------------------------------------------------------------------------- trajectory
class _Trajectory:
    """Dense solution: the history on [-r, 0] and one OdeSolution per segment."""

    def __init__(self, system, r, history, u, w):
        self.system = system
        self.r = r
        self.history = history
        self.u = u
        self.w = w
        self.n = system.n
        self.segments = []  # (t0, t1, OdeSolution)
        self.starts = np.zeros(0)

    def add(self, t0, t1, sol):
        self.segments.append((t0, t1, sol))
        self.starts = np.array([s[0] for s in self.segments])

    @property
    def T(self):
        return self.segments[-1][1] if self.segments else 0.0

    def y_at(self, times):
        """[x; zeta] at times in [0, T], shape (k, n (1 + rho))."""
        times = np.asarray(times, dtype=float).ravel()
        out = np.empty((times.size, self.n * (1 + self.system.rho)))
        if times.size == 0:
            return out
        idx = np.clip(np.searchsorted(self.starts, times, side="right") - 1,
                      0, len(self.segments) - 1)
        for k in np.unique(idx):
            sel = idx == k
            t0, t1, sol = self.segments[k]
            out[sel] = np.asarray(sol(np.clip(times[sel], t0, t1))).T.reshape(sel.sum(), -1)
        return out

    def x_at(self, times):
        """x at times in [-r, T] (the history for negative times), shape (k, n)."""
        times = np.asarray(times, dtype=float).ravel()
        out = np.empty((times.size, self.n))
        neg = times < 0
        if np.any(neg):
            out[neg] = self.history.values(np.maximum(times[neg], -self.r))
        if np.any(~neg):
            out[~neg] = self.y_at(times[~neg])[:, :self.n]
        return out

    def output_and_w(self, times):
        """z(t) (eq 1) and w(t) at times in [0, T]."""
        s = self.system
        times = np.asarray(times, dtype=float).ravel()
        y = self.y_at(times)
        x, zeta = y[:, :self.n], y[:, self.n:]
        xd = self.x_at(times - self.r)
        z = x @ s.C1.T + xd @ s.C2.T + zeta @ s.C3.T
        wv = np.zeros((times.size, s.q))
        if self.w is not None:
            wv = np.array([self.w(t) for t in times]).reshape(times.size, s.q)
            z += wv @ s.D2.T
        if self.u is not None:
            uv = np.array([self.u(t) for t in times]).reshape(times.size, s.p)
            z += uv @ s.D1.T
        return z, wv

    def quadrature_nodes(self):
        """Gauss-Legendre nodes and weights (8 per solver step) covering [0, T]."""
        nodes, weights = [], []
        for t0, t1, sol in self.segments:
            ts = np.asarray(sol.ts)
            a, b = ts[:-1], ts[1:]
            h = b - a
            nodes.append((a[:, None] + h[:, None] * _GL_X[None, :]).ravel())
            weights.append((h[:, None] * _GL_W[None, :]).ravel())
        return np.concatenate(nodes), np.concatenate(weights)


# ---------------------------------------------------------------------------- result
@dataclass(frozen=True, eq=False, repr=False)
class SimulationResult:
    """A trajectory of eq (1) (or of the closed loop (3) when a gain was given).

    Attributes
    ----------
    t : (N,) ndarray
        Output times, increasing, ``t[-1] == T``.
    x : (N, n) ndarray
        The state x(t).
    z : (N, m) ndarray or None
        The output z(t) of eq (1); ``None`` when the system has no output (m = 0).
    zeta : (N, n rho) ndarray
        zeta(t) = int_{-r}^0 (m(tau) (x) I_n) x(t + tau) dtau, integrated with eq (27).
    r : float
        The delay.
    system : DelaySystem
        The system that was integrated (the closed loop when a gain K was given).
    stats : dict
        ``segments``, ``steps`` (accepted solver steps), ``nfev`` (right-hand side
        evaluations), ``rtol``, ``atol``, ``resync``.

    All arrays are read-only.  :meth:`state_at`, :meth:`zeta_at` and :meth:`output_at`
    evaluate the dense solution anywhere in [0, T] (the state also on [-r, 0]).
    """

    t: np.ndarray
    x: np.ndarray
    z: Optional[np.ndarray]
    zeta: np.ndarray
    r: float
    system: DelaySystem = field(repr=False)
    stats: dict = field(default_factory=dict)
    _trajectory: Optional[_Trajectory] = field(default=None, repr=False)

    def __repr__(self):
        return (f"SimulationResult(n={self.x.shape[1]}, r={self.r:g}, T={self.T:g}, "
                f"points={self.t.size}, final_norm={self.final_norm:.6g})")

    def __str__(self):
        lines = [f"simulation of {self.system!r}",
                 f"  delay r = {self.r:g}, t in [0, {self.T:g}], {self.t.size} output points",
                 f"  ||x(0)|| = {np.linalg.norm(self.x[0]):.6g}, "
                 f"||x(T)|| = {self.final_norm:.6g}, max ||x|| = "
                 f"{float(np.max(np.linalg.norm(self.x, axis=1))):.6g}"]
        if self.z is not None:
            lines.append(f"  ||z(T)|| = {float(np.linalg.norm(self.z[-1])):.6g}")
        st = self.stats
        if st:
            lines.append(f"  DOP853 rtol={st.get('rtol', 0):g} atol={st.get('atol', 0):g}: "
                         f"{st.get('segments', 0)} segments, {st.get('steps', 0)} steps, "
                         f"{st.get('nfev', 0)} evaluations")
        return "\n".join(lines)

    @property
    def T(self) -> float:
        """The final time."""
        return float(self.t[-1])

    @property
    def final_norm(self) -> float:
        """||x(T)||, the Euclidean norm of the final state."""
        return float(np.linalg.norm(self.x[-1]))

    def _times(self, times, lo):
        arr = np.asarray(times, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise ValidationError("times: expected finite times")
        tol = 1e-12 * max(1.0, self.T)
        if arr.size and (arr.min() < lo - tol or arr.max() > self.T + tol):
            raise ValidationError(
                f"times: expected times in [{lo:g}, {self.T:g}], got "
                f"[{arr.min():g}, {arr.max():g}]")
        return arr

    def state_at(self, times) -> np.ndarray:
        """x at arbitrary times in [-r, T] from the dense output (history for t < 0).

        Returns shape (n,) for a scalar time and (k, n) for k times.
        """
        arr = self._times(times, -self.r)
        out = self._trajectory.x_at(np.clip(arr.ravel(), -self.r, self.T))
        return out[0] if arr.ndim == 0 else out.reshape(arr.shape + (out.shape[1],))

    def zeta_at(self, times) -> np.ndarray:
        """zeta at times in [0, T] (dense): (n rho,) for a scalar, (k, n rho) for k times."""
        arr = self._times(times, 0.0)
        y = self._trajectory.y_at(np.clip(arr.ravel(), 0.0, self.T))[:, self.system.n:]
        return y[0] if arr.ndim == 0 else y.reshape(arr.shape + (y.shape[1],))

    def output_at(self, times) -> Optional[np.ndarray]:
        """z at times in [0, T] (dense), or None when m = 0."""
        if self.system.m == 0:
            return None
        arr = self._times(times, 0.0)
        z, _ = self._trajectory.output_and_w(np.clip(arr.ravel(), 0.0, self.T))
        return z[0] if arr.ndim == 0 else z.reshape(arr.shape + (z.shape[1],))

    def to_dict(self) -> dict:
        """JSON-ready dict: ``t``, ``x``, ``z`` (only when there is an output), ``final_norm``."""
        d = {"t": self.t.tolist(), "x": self.x.tolist()}
        if self.z is not None:
            d["z"] = self.z.tolist()
        d["final_norm"] = self.final_norm
        return d

    def plot(self, ax=None, path=None):
        """Plot the state components (and the output, if any) against t.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Draw into these axes; a new figure is made otherwise.
        path : str or Path, optional
            Save the figure there (rendered with the Agg backend; the global matplotlib
            backend is left alone).

        Returns
        -------
        matplotlib.axes.Axes

        Raises
        ------
        ImportError
            If matplotlib is not installed (``pip install krasovskii[plot]``).
        """
        try:
            import matplotlib  # noqa: F401
        except ImportError:  # pragma: no cover - depends on the environment
            raise ImportError("plotting needs matplotlib: pip install 'krasovskii[plot]'") from None
        if ax is None:
            if path is not None:
                from matplotlib.backends.backend_agg import FigureCanvasAgg
                from matplotlib.figure import Figure
                fig = Figure(figsize=(7, 4))
                FigureCanvasAgg(fig)
                ax = fig.add_subplot(1, 1, 1)
            else:
                import matplotlib.pyplot as plt
                _, ax = plt.subplots(figsize=(7, 4))
        for i in range(self.x.shape[1]):
            ax.plot(self.t, self.x[:, i], label=f"x{i + 1}")
        if self.z is not None:
            for i in range(self.z.shape[1]):
                ax.plot(self.t, self.z[:, i], linestyle="--", label=f"z{i + 1}")
        ax.set_xlabel("t")
        ax.set_title(f"simulation, r = {self.r:g}")
        ax.axhline(0.0, color="0.7", linewidth=0.5)
        ax.legend(loc="best", fontsize="small")
        if path is not None:
            fig = ax.figure
            if fig.canvas is None or type(fig.canvas).__name__ == "FigureCanvasBase":
                from matplotlib.backends.backend_agg import FigureCanvasAgg
                FigureCanvasAgg(fig)
            fig.savefig(str(path), dpi=120, bbox_inches="tight")
        return ax


# ---------------------------------------------------------------------------- simulate
def simulate(system: DelaySystem, r, T, *, K=None, history=0.0, history_grid=None,
             w: Optional[Callable] = None, u: Optional[Callable] = None,
             rtol: float = 1e-10, atol: float = 1e-12, t_eval=None,
             resync: Optional[bool] = None) -> SimulationResult:
    """Simulate eq (1), or the closed loop (3) under u = K x, from an initial history.

    The augmented state [x; zeta] with zeta(t) = int_{-r}^0 (m(tau) (x) I_n) x(t+tau) dtau
    satisfies the delay equation

        x'    = A1 x + A2 x(t-r) + A3 zeta + B1 u + B2 w,
        zeta' = (m(0) (x) I) x - (m(-r) (x) I) x(t-r) - (M (x) I) zeta        (27),

    integrated by the method of steps with DOP853 on each segment [k r, (k+1) r] (the
    jump points of the derivatives are mesh points); x(t - r) comes from the history on
    the first segment and from the previous segment's dense output afterwards.  The
    distributed term is exact: no quadrature of the stored trajectory enters the
    dynamics (except the re-synchronisation ``resync`` below, for decaying bases).

    Parameters
    ----------
    system : DelaySystem
    r : float
        The delay, r > 0.
    T : float
        The final time, T > 0.
    K : (p, n) array_like, optional
        A state-feedback gain: simulate ``system.closed_loop(K)`` (u = K x, eq 3).
        Cannot be combined with ``u``.
    history : float, (n,) array_like, (k, n) array_like or callable, default 0
        The initial function phi(tau), tau in [-r, 0]: a constant (a scalar is applied to
        every component), samples on ``history_grid`` (or, without it, on the uniform grid
        ``linspace(-r, 0, k)``; interpolated by a not-a-knot cubic spline), or a callable
        phi(tau) -> (n,).  x(0) = phi(0).
    history_grid : (k,) array_like, optional
        Increasing times from -r to 0 at which the samples in ``history`` are given.
    w : callable, optional
        The disturbance, t -> (q,) array.
    u : callable, optional
        An open-loop control input, t -> (p,) array.
    rtol, atol : float
        Tolerances of the integrator (and of the quadrature for zeta(0)).  With the
        defaults the closed loop of Example 4.2.1 on [0, 30] agrees with a run at
        rtol = 1e-13 to 4e-13 relative in x and 1e-10 in zeta (``benchmarks/simulate.py``);
        rtol = 1e-6 already gives 1e-9.
    t_eval : array_like, optional
        Output times in [0, T], non-decreasing; T is appended when missing.  Default: a
        uniform grid with at least 20 points per delay interval (501 to 20001 points).
    resync : bool, optional
        Recompute zeta at each segment start by Gauss-Legendre quadrature of the previous
        segment's dense output.  Default (None): only when -M has an eigenvalue with
        positive real part, where eq (27) amplifies rounding errors.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ValidationError
        For invalid arguments (the message names the argument).
    SolverFailure
        If the integrator fails on a segment; ``exc.result`` holds the trajectory up to the
        last completed segment.

    Notes
    -----
    zeta(0) = int_{-r}^0 (m(tau) (x) I) phi(tau) dtau is exact for a constant history
    (``basis.laplace(0, r)`` gives int m in closed form) and otherwise computed by adaptive
    Gauss-Kronrod quadrature (``scipy.integrate.quad_vec``) to epsrel = rtol,
    epsabs = atol.
    """
    if not isinstance(system, DelaySystem):
        raise ValidationError(f"system: expected a DelaySystem, got {type(system).__name__}")
    r = as_positive(r, "r")
    T = as_positive(T, "T")
    rtol = as_positive(rtol, "rtol")
    atol = as_positive(atol, "atol")
    if K is not None:
        if u is not None:
            raise ValidationError("u: give either an open-loop input u or a gain K, not both")
        if system.p == 0:
            raise ValidationError("K: the system has no control input (p = 0, B1 absent)")
        system = system.closed_loop(K)
    n = system.n
    if u is not None:
        if system.p == 0:
            raise ValidationError("u: the system has no control input (p = 0, B1 absent)")
        u = _checked_signal(u, "u", system.p)
    if w is not None:
        if system.q == 0:
            raise ValidationError("w: the system has no disturbance input (q = 0, B2 absent)")
        w = _checked_signal(w, "w", system.q)
    hist = _History(history, history_grid, n, r)
    t_out = _output_times(t_eval, T, r)
    if resync is not None and not isinstance(resync, (bool, np.bool_)):
        raise ValidationError(f"resync: expected True, False or None, got {resync!r}")
    return _integrate(system, r, T, hist, u, w, rtol, atol, t_out, resync)


def _integrate(system, r, T, hist, u, w, rtol, atol, t_out, resync=None):
    """The method of steps on validated arguments (see :func:`simulate`)."""
    n, rho = system.n, system.rho
    basis = system.basis
    In = np.eye(n)
    m0 = np.asarray(basis.m0, dtype=float)
    mr = np.asarray(basis(-r), dtype=float)
    Mk = np.kron(basis.M, In)
    N = n * (1 + rho)
    Ay = np.zeros((N, N))
    Ay[:n, :n] = system.A1
    Ay[:n, n:] = system.A3
    Ay[n:, :n] = np.kron(m0[:, None], In)
    Ay[n:, n:] = -Mk
    Bd = np.vstack([system.A2, -np.kron(mr[:, None], In)])
    Bu = np.vstack([system.B1, np.zeros((n * rho, system.p))])
    Bw = np.vstack([system.B2, np.zeros((n * rho, system.q))])
    if resync is None:
        resync = bool(np.max(np.real(np.linalg.eigvals(-basis.M))) > 1e-12)

    y0 = np.concatenate([hist(0.0), hist.zeta0(basis, rtol, atol)])
    traj = _Trajectory(system, r, hist, u, w)
    stats = {"segments": 0, "steps": 0, "nfev": 0, "rtol": rtol, "atol": atol,
             "resync": resync}
    # the last segment ends at T; a remainder below rounding is merged into it
    nseg = max(1, int(np.ceil(T / r * (1.0 - 1e-12))))
    for k in range(nseg):
        t0 = k * r
        t1 = T if k == nseg - 1 else (k + 1) * r
        if k == 0:
            if hist.constant is not None:
                xc = hist.constant.copy()
                delayed = lambda t, xc=xc: xc  # noqa: E731
            else:
                delayed = lambda t: hist(min(max(t - r, -r), 0.0))  # noqa: E731
        else:
            p0, p1, prev = traj.segments[-1]
            delayed = _delayed_from(prev, p0, p1, r, n)
            if resync:
                y0 = y0.copy()
                y0[n:] = _zeta_by_quadrature(prev, p0, p1, basis, n)
        rhs = _make_rhs(Ay, Bd, Bu, Bw, delayed, u, w)
        sol = si.solve_ivp(rhs, (t0, t1), y0, method="DOP853", rtol=rtol, atol=atol,
                           dense_output=True)
        stats["nfev"] += int(sol.nfev)
        if sol.status != 0 or not np.all(np.isfinite(sol.y)):
            partial = None
            if traj.segments:
                tp = t_out[t_out <= traj.T]
                partial = _make_result(traj, system, r, stats,
                                       tp if tp.size else np.array([traj.T]))
            hint = ""
            for sig in (u, w):
                if sig is not None:
                    tt = np.linspace(t0, t1, 101)
                    if not all(np.all(np.isfinite(sig(ti))) for ti in tt):
                        nm = getattr(sig, "name", "w")
                        hint = f"; {nm}(t) is not finite on this interval"
            raise SolverFailure(f"simulate: the integrator failed on [{t0:g}, {t1:g}]: "
                                f"{sol.message}{hint}", result=partial)
        traj.add(t0, t1, sol.sol)
        stats["segments"] += 1
        stats["steps"] += len(sol.t) - 1
        y0 = sol.y[:, -1]
    return _make_result(traj, system, r, stats, t_out)


def _make_rhs(Ay, Bd, Bu, Bw, delayed, u, w):
    if u is None and w is None:
        def rhs(t, y):
            return Ay @ y + Bd @ delayed(t)
    else:
        def rhs(t, y):
            dy = Ay @ y + Bd @ delayed(t)
            if u is not None:
                dy += Bu @ u(t)
            if w is not None:
                dy += Bw @ w(t)
            return dy
    return rhs


class _DelayedState:
    """x(s) on one finished segment, fast for scalar s (the delayed term in the RHS).

    Each solver step of the dense output is a polynomial of degree 7 (DOP853); it is
    sampled at 8 Chebyshev points and stored by its Chebyshev coefficients, which
    reproduces the interpolant to rounding and evaluates without scipy's per-call
    overhead.
    """

    def __init__(self, sol, t0, t1, n):
        ts = np.asarray(sol.ts, dtype=float)
        a, h = ts[:-1], np.diff(ts)
        nodes = (a[:, None] + h[:, None] * _CH_X[None, :]).ravel()
        vals = np.asarray(sol(nodes))[:n].T.reshape(a.size, _CH_DEG + 1, n)
        coef = np.einsum("kj,sjn->skn", _CH_V2C, vals)  # (steps, 8, n)
        # plain Python containers: scalar access without numpy-scalar overhead
        self.ts = ts.tolist()
        self.a = a.tolist()
        self.scale = (2.0 / h).tolist()
        self.coef = list(coef)
        self.t0, self.t1 = float(t0), float(t1)
        self._last = a.size - 1
        self._sol, self._n = sol, n
        # the representation is exact only if every step is a polynomial of degree <= 7:
        # check at off-node points of a few steps, else fall back to the OdeSolution
        pick = np.unique(np.linspace(0, a.size - 1, min(a.size, 3)).astype(int))
        probe = a[pick] + 0.3141592653589793 * h[pick]
        ref = np.asarray(sol(probe))[:n].T
        mine = np.array([self._eval(float(t)) for t in probe]).reshape(ref.shape)
        scale = max(1.0, float(np.max(np.abs(vals))))
        self.exact = bool(np.max(np.abs(mine - ref), initial=0.0) <= 1e-12 * scale)
        if not self.exact:  # pragma: no cover - only if scipy changes its interpolant
            self._eval = lambda s: np.asarray(
                self._sol(min(max(s, self.t0), self.t1)))[:self._n]

    def __call__(self, s):
        return self._eval(s)

    def _eval(self, s):
        if s <= self.t0:
            i, s = 0, self.t0
        elif s >= self.t1:
            i, s = self._last, self.t1
        else:
            i = bisect_right(self.ts, s) - 1
            if i > self._last:
                i = self._last
        u = (s - self.a[i]) * self.scale[i] - 1.0
        u2 = 2.0 * u
        t2 = u2 * u - 1.0
        t3 = u2 * t2 - u
        t4 = u2 * t3 - t2
        t5 = u2 * t4 - t3
        t6 = u2 * t5 - t4
        t7 = u2 * t6 - t5
        return np.dot((1.0, u, t2, t3, t4, t5, t6, t7), self.coef[i])


def _delayed_from(prev, p0, p1, r, n):
    """x(t - r) from the previous segment's dense output (clipped to its interval)."""
    ev = _DelayedState(prev, p0, p1, n)

    def delayed(t):
        return ev(t - r)
    return delayed


def _zeta_by_quadrature(sol, t0, t1, basis, n):
    """zeta(t1) = int_{t0}^{t1} (m(s - t1) (x) I) x(s) ds on one full segment, by
    8-point Gauss-Legendre on each solver step of the dense output ``sol``."""
    ts = np.asarray(sol.ts)
    a, b = ts[:-1], ts[1:]
    h = b - a
    s = (a[:, None] + h[:, None] * _GL_X[None, :]).ravel()
    wts = (h[:, None] * _GL_W[None, :]).ravel()
    x = np.asarray(sol(s))[:n].T  # (k, n)
    mv = basis(s - t1)  # (k, rho)
    return np.einsum("k,ki,kj->ij", wts, mv, x).ravel()


def _output_times(t_eval, T, r):
    if t_eval is None:
        npts = int(min(max(501, 20 * np.ceil(T / r) + 1), 20001))
        return np.linspace(0.0, T, npts)
    try:
        arr = np.array(t_eval, dtype=float)
    except (TypeError, ValueError):
        raise ValidationError("t_eval: expected an array of times") from None
    if arr.ndim != 1 or arr.size == 0:
        raise ValidationError(
            f"t_eval: expected a non-empty 1-D array of times, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValidationError("t_eval: expected finite times")
    if np.any(np.diff(arr) < 0):
        raise ValidationError("t_eval: expected non-decreasing times")
    tol = 1e-12 * max(1.0, T)
    if arr[0] < -tol or arr[-1] > T + tol:
        raise ValidationError(f"t_eval: expected times in [0, T] = [0, {T:g}], got "
                              f"[{arr[0]:g}, {arr[-1]:g}]")
    arr = np.clip(arr, 0.0, T)
    if arr[-1] < T:
        arr = np.append(arr, T)
    return arr


def _make_result(traj, system, r, stats, t_out):
    y = traj.y_at(t_out)
    n = system.n
    z = None
    if system.m > 0:
        z, _ = traj.output_and_w(t_out)
        z = frozen(z)
    return SimulationResult(t=frozen(t_out), x=frozen(y[:, :n]), z=z, zeta=frozen(y[:, n:]),
                            r=r, system=system, stats=dict(stats), _trajectory=traj)


# ---------------------------------------------------------------------------- L2 gain
def l2_gain_estimate(system: DelaySystem, r, w: Callable, T, *, K=None,
                     rtol: float = 1e-9, atol: float = 1e-12) -> float:
    """A lower estimate of the L2 gain: ||z||_2 / ||w||_2 on [0, T] from zero history.

    For zero initial history the ratio over any finite horizon is at most the L2 gain,
    hence at most any gamma certified by Theorem 1 (supply rate (4) with
    J1 = -gamma^-1 I, J2 = 0, J3 = gamma I).  Both norms are integrated on the dense
    output with 8-point Gauss-Legendre on every solver step, so the quadrature error is
    far below the integrator tolerance.

    Parameters
    ----------
    system : DelaySystem
        Must have a disturbance (q > 0) and an output (m > 0).
    r, T : float
        Delay and horizon, both > 0.
    w : callable
        The disturbance, t -> (q,) array.
    K : (p, n) array_like, optional
        Evaluate the closed loop (3) under u = K x.
    rtol, atol : float
        Integrator tolerances.

    Returns
    -------
    float

    Raises
    ------
    ValidationError
        Invalid arguments, or w vanishing on [0, T].
    """
    _check_io(system)
    res = simulate(system, r, T, K=K, w=w, rtol=rtol, atol=atol, t_eval=[T])
    zn, wn = _l2_norms(res._trajectory)
    if wn == 0:
        raise ValidationError("w: the disturbance is identically zero on [0, T]")
    return zn / wn


def _l2_norms(traj):
    """||z||_2 and ||w||_2 on [0, T] by 8-point Gauss-Legendre on every solver step."""
    nodes, weights = traj.quadrature_nodes()
    z, wv = traj.output_and_w(nodes)
    return (float(np.sqrt(weights @ np.sum(z * z, axis=1))),
            float(np.sqrt(weights @ np.sum(wv * wv, axis=1))))


def _check_io(system):
    if not isinstance(system, DelaySystem):
        raise ValidationError(f"system: expected a DelaySystem, got {type(system).__name__}")
    if system.q == 0:
        raise ValidationError("system: no disturbance input (q = 0, B2 absent)")
    if system.m == 0:
        raise ValidationError("system: no output (m = 0, C1/C2/C3/D1/D2 absent)")


def _frequency_response(system: DelaySystem, r, omegas, *, K=None) -> np.ndarray:
    """The transfer matrix from w to z on the imaginary axis, G(i omega), shape (k, m, q).

    The Laplace transform of eq (1) (of the closed loop (3) when K is given):

        G(s) = [C1 + C2 e^{-sr} + C3 (J(s) (x) I_n)]
               (sI - A1 - A2 e^{-sr} - A3 (J(s) (x) I_n))^{-1} B2 + D2,

    with J(s) = int_{-r}^0 e^{s tau} m(tau) dtau in closed form
    (:func:`krasovskii.frequency.transfer_function`).  It only picks the input directions
    and frequencies to simulate; the gain estimate itself comes from the time domain.

    Parameters
    ----------
    system : DelaySystem
    r : float
    omegas : array_like
        Real frequencies.
    K : (p, n) array_like, optional
    """
    _check_io(system)
    r = as_positive(r, "r")
    if K is not None:
        if system.p == 0:
            raise ValidationError("K: the system has no control input (p = 0, B1 absent)")
        system = system.closed_loop(K)
    try:
        om = np.atleast_1d(np.array(omegas, dtype=float))
    except (TypeError, ValueError):
        raise ValidationError("omegas: expected an array of real frequencies") from None
    if om.ndim != 1 or not np.all(np.isfinite(om)):
        raise ValidationError("omegas: expected a 1-D array of finite frequencies")
    from .frequency import transfer_function  # the closed form, shared with l2_gain
    return transfer_function(system, r, 1j * om)


@dataclass(frozen=True, eq=False)
class SinusoidSearch:
    """The outcome of :func:`worst_case_sinusoid`.

    Attributes
    ----------
    ratio : float
        The best simulated ||z||_2 / ||w||_2 on [0, T] from zero history (a lower bound
        of the L2 gain).
    frequency : float
        The frequency omega of that input.
    direction : (q,) complex ndarray
        The unit input direction v: w_j(t) = |v_j| sin(omega t + arg v_j).
    peak_gain : float
        sigma_max(G(i omega)) at ``frequency``: the steady-state gain the simulated ratio
        approaches from below as T grows (the L2 gain if that frequency is the peak and
        the system is stable).
    frequencies, gains : ndarray
        The frequency grid and sigma_max(G(i omega)) on it.
    candidates : tuple of (frequency, ratio)
        Every simulated candidate.
    T : float
        The horizon.
    """

    ratio: float
    frequency: float
    direction: np.ndarray
    peak_gain: float
    frequencies: np.ndarray = field(repr=False)
    gains: np.ndarray = field(repr=False)
    candidates: tuple = ()
    T: float = 0.0

    def to_dict(self) -> dict:
        """JSON-ready dict (complex direction entries as [re, im])."""
        return {"ratio": self.ratio, "frequency": self.frequency,
                "direction": [[float(v.real), float(v.imag)] for v in self.direction],
                "peak_gain": self.peak_gain, "T": self.T,
                "candidates": [list(c) for c in self.candidates]}


def worst_case_sinusoid(system: DelaySystem, r, *, K=None, frequencies=None,
                        T: float = 20.0, candidates: int = 3, rtol: float = 1e-6,
                        atol: float = 1e-10) -> SinusoidSearch:
    """Search sinusoidal disturbances w(t) = Im(v e^{i omega t}) for the largest L2 ratio.

    sigma_max(G(i omega)), with G the transfer matrix w -> z of eq (1) (computed here,
    so that the simulator stays independent of :mod:`krasovskii.frequency`), is evaluated
    on the frequency grid; its ``candidates`` largest local maxima are refined by a
    bounded scalar search and, for each, the input along the top right singular vector v
    of G(i omega),
    w_j(t) = |v_j| sin(omega t + arg v_j), is simulated from zero history on [0, T] and
    ||z||_2 / ||w||_2 computed as in :func:`l2_gain_estimate`.  Every simulated ratio is
    a lower bound of the L2 gain (zero history, finite horizon).

    Parameters
    ----------
    system : DelaySystem
        Must have a disturbance (q > 0) and an output (m > 0).
    r : float
    K : (p, n) array_like, optional
        Evaluate the closed loop (3) under u = K x.
    frequencies : array_like, optional
        The grid of omega > 0.  Default: up to w_hi = max(100, 50 / r, 10 max|Im eig M|),
        400 log-spaced points from 1e-3, a linear grid with 8 points per period 2 pi / r
        of e^{-i omega r}, and the frequencies of the kernel basis.
    T : float
        Simulation horizon.  Transients make the ratio fall short of sigma_max by O(1/T);
        the cost grows like omega T (explicit steps per period of the input).
    candidates : int
        How many local maxima to simulate.
    rtol, atol : float
        Integrator tolerances (a ratio needs far less than a trajectory).

    Returns
    -------
    SinusoidSearch
    """
    _check_io(system)
    r = as_positive(r, "r")
    T = as_positive(T, "T")
    rtol = as_positive(rtol, "rtol")
    atol = as_positive(atol, "atol")
    if isinstance(candidates, bool) or not isinstance(candidates, numbers.Integral) \
            or candidates < 1:
        raise ValidationError(f"candidates: expected a positive integer, got {candidates!r}")
    if K is not None:
        if system.p == 0:
            raise ValidationError("K: the system has no control input (p = 0, B1 absent)")
        system = system.closed_loop(K)
    if frequencies is None:
        eig = np.abs(np.imag(np.linalg.eigvals(system.basis.M)))
        hi = max(100.0, 50.0 / r, 10.0 * float(np.max(eig, initial=0.0)))
        # log-spaced, plus 8 points per period 2 pi / r of the factor e^{-i omega r}
        nlin = int(min(20000, np.ceil(8.0 * hi * r / (2.0 * np.pi)) + 1))
        om = np.unique(np.concatenate([np.logspace(-3, np.log10(hi), 400),
                                       np.linspace(0.0, hi, nlin)[1:], eig[eig > 0]]))
    else:
        try:
            om = np.array(frequencies, dtype=float).ravel()
        except (TypeError, ValueError):
            raise ValidationError("frequencies: expected an array of numbers") from None
        if om.size == 0 or not np.all(np.isfinite(om)) or np.any(om <= 0):
            raise ValidationError("frequencies: expected positive finite frequencies")
        om = np.unique(om)

    def sigma(o):
        return float(np.linalg.svd(_frequency_response(system, r, [o])[0], compute_uv=False)[0])

    gains = np.linalg.svd(_frequency_response(system, r, om), compute_uv=False)[:, 0]
    peaks = [i for i in range(om.size)
             if (i == 0 or gains[i] >= gains[i - 1])
             and (i == om.size - 1 or gains[i] >= gains[i + 1])]
    # refine the largest local maxima (cheap: frequency response only), rank the
    # refined values, then simulate the best ``candidates`` of them
    refined = []
    for i in sorted(peaks, key=lambda i: -gains[i])[:max(10, candidates)]:
        o, g = float(om[i]), float(gains[i])
        if 0 < i < om.size - 1:
            opt = minimize_scalar(lambda v: -sigma(v), bounds=(om[i - 1], om[i + 1]),
                                  method="bounded", options={"xatol": 1e-9 * om[i]})
            if -opt.fun > g:
                o, g = float(opt.x), float(-opt.fun)
        refined.append((g, o))
    refined.sort(reverse=True)
    hist = _History(0.0, None, system.n, r)
    tried, best = [], None
    for _, o in refined[:candidates]:
        _, sv, Vh = np.linalg.svd(_frequency_response(system, r, [o])[0])
        v = Vh[0].conj()
        v = v / np.linalg.norm(v)
        amp, ph = np.abs(v), np.angle(v)

        def wfun(t, o=o, amp=amp, ph=ph):
            return amp * np.sin(o * t + ph)

        traj = _integrate(system, r, T, hist, None, wfun, rtol, atol, np.array([T]))._trajectory
        zn, wn = _l2_norms(traj)
        ratio = zn / wn
        tried.append((o, float(ratio)))
        if best is None or ratio > best[0]:
            best = (float(ratio), o, v, float(sv[0]))
    return SinusoidSearch(ratio=best[0], frequency=best[1], direction=np.array(best[2]),
                          peak_gain=best[3], frequencies=frozen(om), gains=frozen(gains),
                          candidates=tuple(tried), T=T)


# ---------------------------------------------------------------------------- expressions
class ExpressionSignal:
    """A signal t -> (q,) array built from expressions in t (for ``--disturbance``).

    Calling it with a scalar returns shape (q,); with an array of k times, (k, q).
    """

    def __init__(self, expressions, functions):
        self.expressions = tuple(expressions)
        self._functions = tuple(functions)

    @property
    def q(self) -> int:
        return len(self.expressions)

    def __call__(self, t):
        tt = np.asarray(t, dtype=float)
        with np.errstate(all="ignore"):
            cols = [np.broadcast_to(np.asarray(f(tt), dtype=float), tt.shape)
                    for f in self._functions]
        return np.stack(cols, axis=-1)

    def __repr__(self):
        return "ExpressionSignal([" + ", ".join(f"'{e}'" for e in self.expressions) + "])"


def disturbance_from_expressions(exprs, *, q: Optional[int] = None) -> ExpressionSignal:
    """Build a disturbance w(t) from one expression in ``t`` per component.

    Parameters
    ----------
    exprs : str or sequence of (str or number)
        A JSON list such as ``'["sin(2*t)", "0.5*exp(-t)"]'`` or the list itself.  Every
        entry goes through the whitelist parser :func:`~krasovskii.expressions.parse_expression`
        (with the variable ``t`` only); nothing is evaluated as Python.
    q : int, optional
        The expected number of components (the system's disturbance dimension).

    Returns
    -------
    ExpressionSignal
        A callable t -> (q,) array.

    Raises
    ------
    ExpressionError
        If an entry is outside the grammar.
    ValidationError
        If ``exprs`` is not a (JSON) list or has the wrong length.
    """
    import sympy as sp

    if isinstance(exprs, (bytes, bytearray)):
        exprs = exprs.decode("utf-8", errors="replace")
    if isinstance(exprs, str):
        try:
            exprs = json.loads(exprs)
        except json.JSONDecodeError as exc:
            raise ValidationError(
                f"disturbance: expected a JSON list of expressions in t, e.g. "
                f"'[\"sin(t)\", \"0\"]' ({exc.msg})") from None
    if isinstance(exprs, (str, int, float)) and not isinstance(exprs, bool):
        exprs = [exprs]
    if not isinstance(exprs, (list, tuple)) or len(exprs) == 0:
        raise ValidationError("disturbance: expected a non-empty list of expressions in t")
    if q is not None and len(exprs) != q:
        raise ValidationError(f"disturbance: expected {q} expressions (one per component of w), "
                              f"got {len(exprs)}")
    parsed, funcs = [], []
    for i, e in enumerate(exprs):
        ex = parse_expression(e, variables=("t",), name=f"disturbance[{i}]")
        parsed.append(ex)
        funcs.append(sp.lambdify(_T_SYMBOL, ex, modules="numpy"))
    return ExpressionSignal(parsed, funcs)
