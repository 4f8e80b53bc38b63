"""The method of steps for a system with several delays and kernel segments (issue 17).

    x'(t) = A1 x + sum_k A_k x(t - h_k) + sum_j int_{a_j}^{b_j} A3_j (m_j(tau) (x) I) x(t+tau) dtau
            + B1 u(t) + sum_k B1_k u(t - h_k) + B2 w(t) + sum_k B2_k w(t - h_k),
    z(t)  = C1 x + sum_k C_k x(t - h_k) + sum_j int_{a_j}^{b_j} C3_j (m_j (x) I) x(t+tau) dtau
            + D1 u(t) + sum_k D1_k u(t - h_k) + D2 w(t),

read from ``system.discrete_terms(r)`` and ``system.distributed_terms(r)`` (which include
the paper's x(t - r) and its kernel on [-r, 0]).  Every distributed term is exact, as for
one delay (eq 27): with dm_j/dtau = M_j m_j (m_j of absolute tau), an integration by parts
gives for zeta_j(t) = int_{a_j}^{b_j} (m_j(tau) (x) I) x(t + tau) dtau

    zeta_j' = (m_j(b_j) (x) I) x(t + b_j) - (m_j(a_j) (x) I) x(t + a_j) - (M_j (x) I) zeta_j,

so y = [x; zeta_1; ...] obeys a delay equation with the discrete lags h_k, -a_j and -b_j
(when b_j < 0) only; no quadrature of the stored trajectory enters the dynamics (except
the re-synchronisation of a decaying basis, as for one delay).

The method of steps: the mesh holds every breakpoint (0 and the sums of up to eight lags:
where the derivatives of x up to DOP853's order can jump, as k r for one delay), refined
so that no step is longer than the smallest lag of the state; each step is one DOP853
run with dense output, and every delayed state is read from the history or from the
finished steps (an interpolant of order 7, as for one delay).

Delayed inputs: u(t - h) and w(t - h) are zero for t < h.  The inputs start at t = 0
(they have no history, unlike the state, whose history is phi); a delayed input therefore
switches on at t = h, which is a breakpoint of the mesh.
"""

from __future__ import annotations

import math
from bisect import bisect_right

import numpy as np

from ... import _limits as limits
from ..._validate import frozen
from .delayed_state import DelayedState
from .result import SimulationResult
from .trajectory import GL_W, GL_X, Trajectory, integrate_step

__all__ = ["Augmented", "SeveralTrajectory", "integrate_several", "check_steps",
           "breakpoints"]

#: breakpoints: sums of up to this many lags (derivative jumps of a higher order are
#: beyond the order of DOP853 and need no mesh point)
LEVELS = 8
#: at most this many breakpoints from the sums of lags (more: the rest are not mesh points)
MAX_BREAKS = 20_000


def check_steps(Ay, Bd, T):
    """The least number of explicit steps, ||A_aug|| T / 6 (DOP853 is stable for
    |h lambda| up to about 6 on the negative axis), against ``simulation_steps``."""
    big = float(max(np.max(np.abs(Ay), initial=0.0), np.max(np.abs(Bd), initial=0.0)))
    if big == 0.0:
        return
    with np.errstate(all="ignore"):
        size = big * (np.linalg.norm(Ay / big, 2) + np.linalg.norm(Bd / big, 2))
    limits.check("simulation_steps", float(size) * T / 6.0, "T",
                 shown=f"||A_aug|| T / 6 = {float(size) * T / 6.0:.3g} steps")


class _Lags:
    """Matrices keyed by lags, lags closer than rounding merged."""

    def __init__(self, tol):
        self.tol, self.keys, self.mats = tol, [], []

    def add(self, h, rows, M, shape):
        for i, k in enumerate(self.keys):
            if abs(k - h) <= self.tol:
                break
        else:
            self.keys.append(float(h))
            self.mats.append(np.zeros(shape))
            i = len(self.keys) - 1
        self.mats[i][rows] += M

    def items(self):
        """(lag, matrix) pairs with a non-zero matrix, by increasing lag."""
        return sorted((k, M) for k, M in zip(self.keys, self.mats) if np.any(M))


class Augmented:
    """The augmented delay equation y' = Ay y + sum_l B_l x(t - h_l) + inputs at one r.

    Attributes
    ----------
    n, N : int
        The state dimension and the augmented one, n (1 + sum_j rho_j).
    H : float
        The length of the history, ``system.history_length(r)``.
    Ay : (N, N) ndarray
    x_lags, u_lags, w_lags : list of (float, ndarray)
        The lags of the state (h_k, -a_j, -b_j) with their (N, n) matrices, and of the
        inputs with their (N, p), (N, q) matrices (the present, lag 0, not included).
    Bu, Bw : ndarray
        u(t) and w(t) in y'.
    Cy : (m, N) ndarray
        [C1, C3_1, C3_2, ...] on y in z.
    zx_lags, zu_lags : list of (float, ndarray)
        C_k on x(t - h_k) and D1_k on u(t - h_k) in z.
    blocks : list of (slice, DistributedTerm)
        Where each zeta_j sits in y.
    """

    def __init__(self, system, r):
        n, p, q, m = system.n, system.p, system.q, system.m
        disc = system.discrete_terms(r)
        dist = system.distributed_terms(r)
        self.system, self.r, self.n = system, float(r), n
        self.H = float(system.history_length(r))
        In = np.eye(n)
        self.blocks, off = [], n
        for t in dist:
            size = n * t.basis.rho
            self.blocks.append((slice(off, off + size), t))
            off += size
        N = self.N = off
        tol = 1e-13 * max(1.0, self.H)
        xl, ul, wl, zx, zu = (_Lags(tol) for _ in range(5))
        Ay = np.zeros((N, N))
        Ay[:n, :n] = system.A1
        Cy = np.zeros((m, N))
        Cy[:, :n] = system.C1
        for sl, t in self.blocks:
            M = np.asarray(t.basis.M, float)
            Ay[:n, sl] = t.A3
            Cy[:, sl] = t.C3
            Ay[sl, sl] = -np.kron(M, In)
            mb = np.kron(np.asarray(t.basis(t.b), float)[:, None], In)
            ma = np.kron(np.asarray(t.basis(t.a), float)[:, None], In)
            if t.b == 0.0:
                Ay[sl, :n] += mb
            else:
                xl.add(-t.b, sl, mb, (N, n))
            xl.add(-t.a, sl, -ma, (N, n))
        for t in disc:
            xl.add(t.h, slice(0, n), t.A, (N, n))
            ul.add(t.h, slice(0, n), t.B1, (N, p))
            wl.add(t.h, slice(0, n), t.B2, (N, q))
            zx.add(t.h, slice(None), t.C, (m, n))
            zu.add(t.h, slice(None), t.D1, (m, p))
        self.Ay, self.Cy = Ay, Cy
        self.x_lags, self.u_lags, self.w_lags = xl.items(), ul.items(), wl.items()
        self.zx_lags, self.zu_lags = zx.items(), zu.items()
        self.Bu = np.vstack([system.B1, np.zeros((N - n, p))])
        self.Bw = np.vstack([system.B2, np.zeros((N - n, q))])
        self.D1, self.D2 = system.D1, system.D2

    @property
    def smallest_state_lag(self):
        """The smallest lag of the state (None when x' reads no delayed state)."""
        return min((h for h, _ in self.x_lags), default=None)

    def lags(self):
        """Every lag of the dynamics (state and inputs): the breakpoints' generators."""
        return sorted({h for h, _ in self.x_lags + self.u_lags + self.w_lags})

    def delayed_matrix(self):
        """[B_1, B_2, ...]: every delayed-state matrix side by side (for the step bound)."""
        if not self.x_lags:
            return np.zeros((self.N, 0))
        return np.hstack([B for _, B in self.x_lags])


def breakpoints(lags, T, hmax):
    """The mesh of the method of steps on [0, T]: 0, T and the sums of up to
    :data:`LEVELS` lags below T (merged within rounding), every interval split into
    equal parts no longer than ``hmax`` (None: not split)."""
    tol = 1e-12 * max(1.0, T)
    pts = {0.0}
    frontier = [0.0]
    for _ in range(LEVELS):
        if not lags or len(pts) > MAX_BREAKS:
            break
        cand = sorted({b + h for b in frontier for h in lags if b + h < T - tol})
        new = []
        known = sorted(pts)
        for c in cand:
            i = bisect_right(known, c)
            near = (i > 0 and c - known[i - 1] <= tol) or (i < len(known) and
                                                            known[i] - c <= tol)
            if not near and not (new and c - new[-1] <= tol):
                new.append(c)
        if not new:
            break
        pts.update(new)
        frontier = new
    pts = sorted(pts) + [float(T)]
    out = [0.0]
    for a, b in zip(pts, pts[1:]):
        if b - a <= tol:
            continue
        k = 1 if hmax is None else max(1, int(math.ceil((b - a) / hmax * (1.0 - 1e-12))))
        out += [a + (b - a) * i / k for i in range(1, k)] + [b]
    out[-1] = float(T)
    return out


class _Past:
    """x(s) for s in [-H, t]: the history for s <= 0, the finished steps after."""

    def __init__(self, hist, n, H):
        self.hist, self.n, self.H = hist, n, H
        self.starts, self.states = [], []

    def add(self, sol, t0, t1):
        self.starts.append(float(t0))
        self.states.append(DelayedState(sol, t0, t1, self.n))

    def __call__(self, s):
        if s <= 0.0:
            return self.hist(max(s, -self.H))
        i = bisect_right(self.starts, s) - 1
        return self.states[i](s)


class SeveralTrajectory(Trajectory):
    """The dense solution of :func:`integrate_several`: the history on [-H, 0], one
    OdeSolution per step of the mesh, and the output z of the model with several delays."""

    def __init__(self, model, r, history, u, w):
        super().__init__(model.system, r, history, u, w)
        self.model = model
        self.width = model.N
        self.H = model.H

    def output_and_w(self, times):
        """z(t) and w(t) at times in [0, T] (u(t - h) = 0 for t < h)."""
        mdl, s = self.model, self.system
        times = np.asarray(times, dtype=float).ravel()
        y = self.y_at(times)
        z = y @ mdl.Cy.T
        for h, C in mdl.zx_lags:
            z += self.x_at(times - h) @ C.T
        wv = np.zeros((times.size, s.q))
        if self.w is not None:
            wv = np.array([self.w(t) for t in times]).reshape(times.size, s.q)
            z += wv @ mdl.D2.T
        if self.u is not None:
            for h, D in [(0.0, mdl.D1)] + mdl.zu_lags:
                uv = np.array([self.u(t - h) if t - h >= 0.0 else np.zeros(s.p)
                               for t in times]).reshape(times.size, s.p)
                z += uv @ D.T
        return z, wv


def _segment_rhs(mdl, past, hist, t0, t1, u, w):
    """The right-hand side on the step [t0, t1]: a lag whose delayed time lies in the
    constant history throughout is a constant; a delayed input is on only after t = h
    (decided at the step's middle: h is a mesh point)."""
    mid = 0.5 * (t0 + t1)
    const = np.zeros(mdl.N)
    hs, Bs = [], []
    for h, B in mdl.x_lags:
        if hist.constant is not None and mid - h < 0.0:
            const += B @ hist.constant
        else:
            hs.append(h)
            Bs.append(B)
    Bst = np.hstack(Bs) if Bs else None
    terms = []
    for sig, B0, lags in ((u, mdl.Bu, mdl.u_lags), (w, mdl.Bw, mdl.w_lags)):
        if sig is None:
            continue
        if np.any(B0):
            terms.append((sig, 0.0, B0))
        terms += [(sig, h, B) for h, B in lags if mid - h > 0.0]
    Ay = mdl.Ay
    has_const = bool(np.any(const))

    def rhs(t, y):
        dy = Ay @ y
        if has_const:
            dy = dy + const
        if Bst is not None:
            dy = dy + Bst @ np.concatenate([past(t - h) for h in hs])
        for sig, h, B in terms:
            dy = dy + B @ sig(t - h)
        return dy
    return rhs


def _window_quadrature(traj, hist, t0, term, rtol, atol):
    """zeta_j(t0) = int_{t0+a}^{t0+b} (m(s - t0) (x) I) x(s) ds from the history (s < 0)
    and the finished steps (8-point Gauss-Legendre on each solver step)."""
    n, basis = traj.n, term.basis
    lo, hi = t0 + term.a, t0 + term.b
    out = np.zeros(n * basis.rho)
    if lo < 0.0:
        val, _, _ = hist.window_integral(basis, max(lo, -traj.H), min(hi, 0.0), -t0,
                                         rtol, atol)
        out += val
    for s0, s1, sol in traj.segments:
        if s1 <= max(lo, 0.0) or s0 >= hi:
            continue
        ts = np.asarray(sol.ts)
        a = np.clip(ts[:-1], max(lo, s0), min(hi, s1))
        b = np.clip(ts[1:], max(lo, s0), min(hi, s1))
        keep = b > a
        a, b = a[keep], b[keep]
        if a.size == 0:
            continue
        h = b - a
        s = (a[:, None] + h[:, None] * GL_X[None, :]).ravel()
        wts = (h[:, None] * GL_W[None, :]).ravel()
        x = np.asarray(sol(s))[:n].T
        mv = basis(s - t0)
        out += np.einsum("k,ki,kj->ij", wts, mv, x).ravel()
    return out


def integrate_several(system, r, T, hist, u, w, rtol, atol, t_out, resync=None):
    """The method of steps for several delays on validated arguments (module docstring);
    ``hist`` is the history on [-H, 0].  Numerical overflow ends as
    :class:`~krasovskii._errors.SolverFailure`, never as a numpy warning."""
    with np.errstate(all="ignore"):
        return _integrate(system, r, T, hist, u, w, rtol, atol, t_out, resync)


def _decaying(basis):
    return bool(np.max(np.real(np.linalg.eigvals(-np.asarray(basis.M, float)))) > 1e-12)


def prepare(system, r, T):
    """The augmented model at r with the documented limits checked before any work:
    every kernel basis on its window (``kernel_growth``), T over the smallest state lag
    (``simulation_delays``: one solver run per step) and the explicit steps."""
    mdl = Augmented(system, r)
    for _, t in mdl.blocks:
        t.basis.check_window(-t.a)
    hmin = mdl.smallest_state_lag
    if hmin is not None:
        limits.check("simulation_delays", T / hmin, "T / smallest delay",
                     shown=f"{T / hmin:.4g}")
    check_steps(mdl.Ay, mdl.delayed_matrix(), T)
    return mdl


def _integrate(system, r, T, hist, u, w, rtol, atol, t_out, resync):
    mdl = prepare(system, r, T)
    n = mdl.n
    if resync is None:
        sync = [j for j, (_, t) in enumerate(mdl.blocks) if _decaying(t.basis)]
    else:
        sync = list(range(len(mdl.blocks))) if resync else []
    z0, err0, conv0 = [hist(0.0)], 0.0, True
    for _, t in mdl.blocks:
        val, err, ok = hist.window_integral(t.basis, t.a, t.b, 0.0, rtol, atol)
        z0.append(val)
        err0, conv0 = max(err0, err), conv0 and ok
    y0 = np.concatenate(z0)
    traj = SeveralTrajectory(mdl, r, hist, u, w)
    past = _Past(hist, n, mdl.H)
    stats = {"segments": 0, "steps": 0, "nfev": 0, "rtol": rtol, "atol": atol,
             "resync": bool(sync), "zeta0_error": err0, "zeta0_converged": conv0,
             "lags": [h for h, _ in mdl.x_lags], "history_length": mdl.H}
    mesh = breakpoints(mdl.lags(), T, mdl.smallest_state_lag)
    for t0, t1 in zip(mesh, mesh[1:]):
        if sync and traj.segments:
            y0 = y0.copy()
            for j in sync:
                sl, term = mdl.blocks[j]
                y0[sl] = _window_quadrature(traj, hist, t0, term, rtol, atol)
        rhs = _segment_rhs(mdl, past, hist, t0, t1, u, w)
        sol = integrate_step(traj, rhs, t0, t1, y0, rtol, atol, stats, t_out=t_out,
                             signals=(u, w),
                             partial=lambda tr, t: make_result(tr, system, r, stats, t))
        past.add(sol.sol, t0, t1)
        y0 = sol.y[:, -1]
    return make_result(traj, system, r, stats, t_out)


def make_result(traj, system, r, stats, t_out):
    """The :class:`SimulationResult` of a finished (or partial) trajectory."""
    y = traj.y_at(t_out)
    n = system.n
    z = None
    if system.m > 0:
        z, _ = traj.output_and_w(t_out)
        z = frozen(z)
    return SimulationResult(t=frozen(t_out), x=frozen(y[:, :n]), z=z, zeta=frozen(y[:, n:]),
                            r=r, system=system, stats=dict(stats), _trajectory=traj)
