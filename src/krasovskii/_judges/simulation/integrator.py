"""The simulator: :func:`simulate`, the method of steps for eq (1) / the closed loop (3).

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

from typing import Callable, Optional

import numpy as np

from ... import _limits as limits
from ..._validate import as_positive
from ..._errors import ValidationError
from .._checks import check_delay
from ..._model.system import DelaySystem
from .delayed_state import delayed_from
from .history import History
from .options import IntegratorOptions
from .result import SimulationResult
from .several import check_steps, integrate_several, make_result, prepare
from .trajectory import GL_W, GL_X, Trajectory, integrate_step

__all__ = ["simulate"]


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


def simulate(system: DelaySystem, r, T, *, K=None, history=0.0, history_grid=None,
             w: Optional[Callable] = None, u: Optional[Callable] = None, t_eval=None,
             integrator: IntegratorOptions = None) -> SimulationResult:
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

    A system with several delays (``system.delays``, ``system.segments``; issue 17) is
    integrated likewise (:mod:`~krasovskii._judges.simulation.several`): one augmented
    state zeta_j per distributed term of ``system.distributed_terms(r)``, exact on its
    own window [a_j, b_j]; a mesh holding every breakpoint (sums of the lags), no step
    longer than the smallest lag of the state.  Its history is given on [-H, 0],
    H = ``system.history_length(r)`` (the largest delay or window edge).  Delayed inputs
    u(t - h), w(t - h) are zero for t < h: the inputs start at t = 0 and have no history.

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
        The initial function phi(tau), tau in [-r, 0] ([-H, 0] with several delays): a
        constant (a scalar is applied to every component), samples on ``history_grid``
        (or, without it, on the uniform grid ``linspace(-r, 0, k)``, resp. of [-H, 0];
        interpolated by a not-a-knot cubic spline), or a callable phi(tau) -> (n,).
        x(0) = phi(0).
    history_grid : (k,) array_like, optional
        Increasing times from -r (-H) to 0 at which the samples in ``history`` are given.
    w : callable, optional
        The disturbance, t -> (q,) array, for t >= 0 (w(t - h) = 0 for t < h).
    u : callable, optional
        An open-loop control input, t -> (p,) array, for t >= 0 (u(t - h) = 0 for t < h).
    t_eval : array_like, optional
        Output times in [0, T], non-decreasing; T is appended when missing.  Default: a
        uniform grid with at least 20 points per delay interval (501 to 20001 points).
    integrator : IntegratorOptions, optional
        The tolerances ``rtol``, ``atol`` (of the integrator and of the quadrature for
        zeta(0)) and the re-synchronisation ``resync`` of zeta
        (:class:`~krasovskii._judges.simulation.options.IntegratorOptions`; defaults
        rtol = 1e-10, atol = 1e-12).

    Returns
    -------
    SimulationResult

    Raises
    ------
    ValidationError
        For invalid arguments (the message names the argument).
    LimitError
        Checked before any work: r beyond the limit ``delay``, T beyond
        ``simulation_horizon``, T / r (and T over the smallest delay of the state) beyond
        ``simulation_delays``, a kernel basis growing beyond ``kernel_growth`` on its
        window, or at least
        ||A_aug|| T / 6 explicit steps beyond ``simulation_steps`` (stiff data).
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
    r, T = check_horizon(r, T)
    if system.single_delay and system.rho:
        # a kernel basis that grows beyond float64 over [-r, 0] (exp(-800 tau) at r = 2.5)
        # is refused by the documented limit before the history is integrated
        system.basis.check_window(r)
    opts = IntegratorOptions.parse(integrator)
    rtol, atol, resync = opts.rtol, opts.atol, opts.resync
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
    if system.single_delay:
        hist = History(history, history_grid, n, r)
    else:
        mdl = prepare(system, r, T)  # the terms at r and the limits, before any work
        hist = History(history, history_grid, n, mdl.H, label="H")
    t_out = _output_times(t_eval, T, r)
    return integrate(system, r, T, hist, u, w, rtol, atol, t_out, resync)


def check_horizon(r, T, field: str = "T"):
    """(r, T) checked: 0 < r <= the limit ``delay``, 0 < T <= ``simulation_horizon`` and
    T / r <= ``simulation_delays`` (one-line errors, before any work)."""
    r = check_delay(r)
    T = as_positive(T, field)
    limits.check("simulation_horizon", T, field)
    limits.check("simulation_delays", T / r, f"{field} / r", shown=f"{T / r:.4g}")
    return r, T


def integrate(system, r, T, hist, u, w, rtol, atol, t_out, resync=None):
    """The method of steps on validated arguments (see :func:`simulate`); numerical
    overflow ends as :class:`SolverFailure`, never as a numpy warning.  A system with
    several delays goes to :func:`~.several.integrate_several` (``hist`` on [-H, 0])."""
    if not system.single_delay:
        return integrate_several(system, r, T, hist, u, w, rtol, atol, t_out, resync)
    with np.errstate(all="ignore"):
        return _integrate_checked(system, r, T, hist, u, w, rtol, atol, t_out, resync)


def _integrate_checked(system, r, T, hist, u, w, rtol, atol, t_out, resync):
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
    check_steps(Ay, Bd, T)
    if resync is None:
        resync = bool(np.max(np.real(np.linalg.eigvals(-basis.M))) > 1e-12)

    y0 = np.concatenate([hist(0.0), hist.zeta0(basis, rtol, atol)])
    traj = Trajectory(system, r, hist, u, w)
    stats = {"segments": 0, "steps": 0, "nfev": 0, "rtol": rtol, "atol": atol,
             "resync": resync, "zeta0_error": hist.zeta0_error,
             "zeta0_converged": hist.zeta0_converged}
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
            delayed = delayed_from(prev, p0, p1, r, n)
            if resync:
                y0 = y0.copy()
                y0[n:] = _zeta_by_quadrature(prev, p0, p1, basis, n)
        rhs = _make_rhs(Ay, Bd, Bu, Bw, delayed, u, w)
        sol = integrate_step(traj, rhs, t0, t1, y0, rtol, atol, stats, t_out=t_out,
                             signals=(u, w),
                             partial=lambda tr, t: make_result(tr, system, r, stats, t))
        y0 = sol.y[:, -1]
    return make_result(traj, system, r, stats, t_out)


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


def _zeta_by_quadrature(sol, t0, t1, basis, n):
    """zeta(t1) = int_{t0}^{t1} (m(s - t1) (x) I) x(s) ds on one full segment, by
    8-point Gauss-Legendre on each solver step of the dense output ``sol``."""
    ts = np.asarray(sol.ts)
    a, b = ts[:-1], ts[1:]
    h = b - a
    s = (a[:, None] + h[:, None] * GL_X[None, :]).ravel()
    wts = (h[:, None] * GL_W[None, :]).ravel()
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
