"""The dense solution of a simulation: the history on [-r, 0] and one segment per delay
(on [-H, 0] and one segment per step of the method of steps for several delays:
:class:`~krasovskii._judges.simulation.several.SeveralTrajectory`).

:class:`Trajectory` evaluates x, zeta and the output z of eq (1) anywhere in [-r, T]
from the solver's dense output, and gives the Gauss-Legendre nodes (8 per solver step)
on which L2 norms are integrated.
"""

from __future__ import annotations

import numpy as np

# Gauss-Legendre nodes on [0, 1] used to integrate over each solver step
GL_X, GL_W = np.polynomial.legendre.leggauss(8)
GL_X = 0.5 * (GL_X + 1.0)
GL_W = 0.5 * GL_W


class Trajectory:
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
        #: the width of the augmented state [x; zeta] and the length of the history
        self.width = self.n * (1 + system.rho)
        self.H = r

    def add(self, t0, t1, sol):
        self.segments.append((t0, t1, sol))
        self.starts = np.array([s[0] for s in self.segments])

    @property
    def T(self):
        return self.segments[-1][1] if self.segments else 0.0

    def y_at(self, times):
        """[x; zeta] at times in [0, T], shape (k, n (1 + rho))."""
        times = np.asarray(times, dtype=float).ravel()
        out = np.empty((times.size, self.width))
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
        """x at times in [-H, T] (the history for negative times), shape (k, n)."""
        times = np.asarray(times, dtype=float).ravel()
        out = np.empty((times.size, self.n))
        neg = times < 0
        if np.any(neg):
            out[neg] = self.history.values(np.maximum(times[neg], -self.H))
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
            nodes.append((a[:, None] + h[:, None] * GL_X[None, :]).ravel())
            weights.append((h[:, None] * GL_W[None, :]).ravel())
        return np.concatenate(nodes), np.concatenate(weights)


def integrate_step(traj, rhs, t0, t1, y0, rtol, atol, stats, *, t_out, signals, partial):
    """One interval of the method of steps: DOP853 on [t0, t1] from ``y0`` with dense
    output, added to ``traj`` and counted in ``stats`` (nfev, segments, steps); returns
    the solver's answer.

    A failure (or a non-finite solution) raises
    :class:`~krasovskii._errors.SolverFailure` carrying the trajectory so far
    (``partial(traj, t)``, the result at the output times ``t`` reached; None before the
    first interval) and saying which of the input ``signals`` (u, w; None when absent) is
    not finite there.
    """
    import scipy.integrate as si

    from ..._errors import SolverFailure
    sol = si.solve_ivp(rhs, (t0, t1), y0, method="DOP853", rtol=rtol, atol=atol,
                       dense_output=True)
    stats["nfev"] += int(sol.nfev)
    if sol.status != 0 or not np.all(np.isfinite(sol.y)):
        result = None
        if traj.segments:
            tp = t_out[t_out <= traj.T]
            result = partial(traj, tp if tp.size else np.array([traj.T]))
        hint = ""
        for sig in signals:
            if sig is not None:
                tt = np.linspace(t0, t1, 101)
                if not all(np.all(np.isfinite(sig(ti))) for ti in tt):
                    nm = getattr(sig, "name", "w")
                    hint = f"; {nm}(t) is not finite on this interval"
        raise SolverFailure(f"simulate: the integrator failed on [{t0:g}, {t1:g}]: "
                            f"{sol.message}{hint}", result=result)
    traj.add(t0, t1, sol.sol)
    stats["segments"] += 1
    stats["steps"] += len(sol.t) - 1
    return sol
