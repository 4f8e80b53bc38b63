"""The delayed state x(t - r) on a finished segment, fast for scalar times.

The right-hand side of the method of steps evaluates x(t - r) once per stage; each
DOP853 dense-output step (a polynomial of degree 7) is stored by its Chebyshev
coefficients so that this costs no scipy call.
"""

from __future__ import annotations

from bisect import bisect_right

import numpy as np

# Chebyshev points of the first kind on [0, 1] and the matrix taking values there to
# Chebyshev coefficients: a degree-7 polynomial (one DOP853 dense-output step) is
# reproduced exactly, in a well-conditioned basis.
_CH_DEG = 7
_CH_THETA = np.pi * (np.arange(_CH_DEG + 1) + 0.5) / (_CH_DEG + 1)
_CH_X = 0.5 * (1.0 + np.cos(_CH_THETA))
_CH_V2C = (2.0 / (_CH_DEG + 1)) * np.cos(np.outer(np.arange(_CH_DEG + 1), _CH_THETA))
_CH_V2C[0] *= 0.5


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


#: the public name of the evaluator (used by the method of steps for several delays)
DelayedState = _DelayedState


def delayed_from(prev, p0, p1, r, n):
    """x(t - r) from the previous segment's dense output (clipped to its interval)."""
    ev = _DelayedState(prev, p0, p1, n)

    def delayed(t):
        return ev(t - r)
    return delayed
