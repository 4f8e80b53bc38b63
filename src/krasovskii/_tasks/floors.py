"""The floors below which no certified L2 gain can go, whatever the controller.

As omega -> infinity the transfer function of (1) from w to z tends to its feedthrough
D2 (the delayed and distributed terms are bounded on the imaginary axis, so
C(iw)(iw I - A(iw))^{-1} B2 -> 0), and u = K x adds none.  Hence

* nominal: every L2 gain, and every certified gamma, is >= sigma_max(D2);
* robust (54)-(56): every admissible Delta gives the feedthrough D2 + G (I - Delta F)^{-1}
  Delta H of the blocks on D2, so a robust gamma is >= the largest sigma_max of those.

With F = 0 the worst case is explicit: Delta_i = c_i + (-Gamma_i)^{-1/2} Q_i W_i^{1/2}
(the set (55) for ||Q_i|| <= 1, see :meth:`~krasovskii._model.uncertainty.UncertaintyBlock.sample_delta`),
so D2(Delta) = D2' + sum A_i Q_i B_i and

    max sigma_max = max_{|u| = |v| = 1} u^T D2' v + sum_i |A_i^T u| |B_i v|,

attained by rank-one Q_i; the maximum over the two unit spheres is found by multi-start
local search (every value found is attained by an admissible Delta, so the floor reported
is a valid lower bound even if a better local maximum exists).  With F != 0 the floor is
the largest value over sampled boundary Deltas (again attained, so valid).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

__all__ = ["feedthrough_floor", "robust_feedthrough_floor", "gamma_floor"]


def gamma_floor(system, supply, uncertainty=None):
    """The floor of a certified gamma for ``supply`` (None unless an L2 gain with an
    output and a disturbance): nominal, or robust under ``uncertainty``."""
    if supply is None or supply.kind != "l2" or not (system.m and system.q):
        return None
    return (feedthrough_floor(system) if uncertainty is None
            else robust_feedthrough_floor(system, uncertainty))


def feedthrough_floor(system) -> float:
    """sigma_max(D2): no L2 gain of any closed loop of ``system`` is below it."""
    D2 = np.asarray(system.D2, float)
    return float(np.linalg.norm(D2, 2)) if D2.size else 0.0


def robust_feedthrough_floor(system, uncertainty, *, seed: int = 0) -> float:
    """The worst admissible feedthrough sigma_max(D2(Delta)) as omega -> infinity."""
    D2 = np.asarray(system.D2, float)
    if not D2.size:
        return 0.0
    blocks = [b for b in uncertainty.blocks if b.on == "D2"]
    if not blocks:
        return feedthrough_floor(system)
    if any(np.any(b.F) for b in blocks):
        return _sampled(system, blocks, seed)
    D, As, Bs = D2.copy(), [], []
    for b in blocks:
        Gi = np.linalg.inv(b.Gamma)
        center = -Gi @ b.Lambda.T
        W = np.linalg.inv(b.Xi) - b.Lambda @ Gi @ b.Lambda.T
        D = D + b.G @ center @ b.H
        As.append(b.G @ np.real(sla.sqrtm(np.linalg.inv(-b.Gamma))))
        Bs.append(np.real(sla.sqrtm(0.5 * (W + W.T))) @ b.H)
    return max(_worst_rank_one(D, As, Bs, seed), feedthrough_floor(system))


def _worst_rank_one(D, As, Bs, seed):
    from scipy.optimize import minimize
    m, q = D.shape

    def value(z):
        u, v = z[:m], z[m:]
        nu, nv = np.linalg.norm(u), np.linalg.norm(v)
        if nu == 0 or nv == 0:
            return 0.0
        u, v = u / nu, v / nv
        return float(u @ D @ v + sum(np.linalg.norm(A.T @ u) * np.linalg.norm(B @ v)
                                     for A, B in zip(As, Bs)))

    rng = np.random.default_rng(seed)
    U, s, Vt = np.linalg.svd(D)
    starts = [np.concatenate([U[:, 0], Vt[0]])]
    starts += [rng.standard_normal(m + q) for _ in range(40)]
    best = 0.0
    for z0 in starts:
        res = minimize(lambda z: -value(z), z0, method="BFGS", options={"gtol": 1e-12})
        best = max(best, value(res.x), value(z0))
    return best


def _sampled(system, blocks, seed, count=4000):
    rng = np.random.default_rng(seed)
    D2 = np.asarray(system.D2, float)
    best = feedthrough_floor(system)
    for _ in range(count):
        D = D2.copy()
        for b in blocks:
            D = D + b.perturbation(b.sample_delta(rng, boundary=True))
        best = max(best, float(np.linalg.norm(D, 2)))
    return best
