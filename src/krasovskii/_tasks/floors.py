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
local ascent with the analytic gradient (:func:`rank_one_objective`; every value found is
attained by an admissible Delta, so the floor reported is a valid lower bound even if a
better local maximum exists).  Floors are pure functions of the data: memoised per
process on the numbers of D2 and of the blocks on D2 (thread-safe).  With F != 0 the floor is
the largest value over sampled boundary Deltas (again attained, so valid).
"""

from __future__ import annotations

import threading
from collections import OrderedDict

import numpy as np
import scipy.linalg as sla

__all__ = ["feedthrough_floor", "robust_feedthrough_floor", "gamma_floor",
           "rank_one_objective", "clear_floor_cache"]

#: floors kept per process (least recently used dropped first)
_CACHE_SIZE = 64
_cache: "OrderedDict[tuple, float]" = OrderedDict()
_cache_lock = threading.Lock()


def _array_key(a) -> tuple:
    a = np.ascontiguousarray(np.asarray(a, float))
    return (a.shape, a.tobytes())


def _floor_key(system, uncertainty, seed) -> tuple:
    """The floor depends on D2 and the blocks on D2 only: key on their numbers (so a
    system rebuilt from the same data shares the entry, and an array changed in place
    does not reuse a stale one)."""
    blocks = () if uncertainty is None else tuple(
        tuple(_array_key(getattr(b, f)) for f in ("G", "H", "F", "Xi", "Lambda", "Gamma"))
        for b in uncertainty.blocks if b.on == "D2")
    return (_array_key(system.D2), blocks, int(seed))


def clear_floor_cache() -> None:
    """Forget the memoised floors (tests, benchmarks)."""
    with _cache_lock:
        _cache.clear()


def gamma_floor(system, supply, uncertainty=None):
    """The floor of a certified gamma for ``supply`` (None unless an L2 gain with an
    output and a disturbance): nominal, or robust under ``uncertainty``.  A pure function
    of the data, memoised (thread-safe) on D2 and the uncertainty's blocks on D2."""
    if supply is None or supply.kind != "l2" or not (system.m and system.q):
        return None
    from .meter import phase
    with phase("floors"):
        return (feedthrough_floor(system) if uncertainty is None
                else robust_feedthrough_floor(system, uncertainty))


def feedthrough_floor(system) -> float:
    """sigma_max(D2): no L2 gain of any closed loop of ``system`` is below it."""
    D2 = np.asarray(system.D2, float)
    return float(np.linalg.norm(D2, 2)) if D2.size else 0.0


def robust_feedthrough_floor(system, uncertainty, *, seed: int = 0,
                             memo: bool = True) -> float:
    """The worst admissible feedthrough sigma_max(D2(Delta)) as omega -> infinity.

    Parameters
    ----------
    system : DelaySystem
    uncertainty : Uncertainty
    seed : int
        Of the random starts of the local search (and of the samples when F != 0).
    memo : bool
        Reuse the value computed for the same D2 and blocks on D2 (default); False
        computes it afresh (and stores nothing).

    Returns
    -------
    float
        Attained by an admissible Delta, hence a valid floor of every robust gamma.
    """
    if not memo:
        return _robust_floor(system, uncertainty, seed)
    key = _floor_key(system, uncertainty, seed)
    with _cache_lock:
        if key in _cache:
            _cache.move_to_end(key)
            return _cache[key]
    value = _robust_floor(system, uncertainty, seed)  # outside the lock: pure, idempotent
    with _cache_lock:
        _cache[key] = value
        while len(_cache) > _CACHE_SIZE:
            _cache.popitem(last=False)
    return value


def _robust_floor(system, uncertainty, seed) -> float:
    D2 = np.asarray(system.D2, float)
    if not D2.size:
        return 0.0
    blocks = [b for b in uncertainty.blocks if b.on == "D2"]
    if not blocks:
        return feedthrough_floor(system)
    if any(np.any(b.F) for b in blocks):
        return _sampled(system, blocks, seed)
    D, As, Bs = _rank_one_data(D2, blocks)
    return max(_worst_rank_one(D, As, Bs, seed), feedthrough_floor(system))


def _rank_one_data(D2, blocks):
    """(D2', [A_i], [B_i]) of the module docstring (F = 0)."""
    D, As, Bs = D2.copy(), [], []
    for b in blocks:
        Gi = np.linalg.inv(b.Gamma)
        center = -Gi @ b.Lambda.T
        W = np.linalg.inv(b.Xi) - b.Lambda @ Gi @ b.Lambda.T
        D = D + b.G @ center @ b.H
        As.append(b.G @ np.real(sla.sqrtm(np.linalg.inv(-b.Gamma))))
        Bs.append(np.real(sla.sqrtm(0.5 * (W + W.T))) @ b.H)
    return D, As, Bs


def _sphere_gradients(u, v, D, As, Bs):
    """f(u, v) = u^T D v + sum_i |A_i^T u| |B_i v| at unit u, v and its gradients g_u, g_v
    (a term with A_i^T u = 0 or B_i v = 0 contributes its subgradient 0)."""
    f = float(u @ D @ v)
    gu, gv = D @ v, D.T @ u
    for A, B in zip(As, Bs):
        Au, Bv = A.T @ u, B @ v
        nau, nbv = np.linalg.norm(Au), np.linalg.norm(Bv)
        f += nau * nbv
        if nau > 0:
            gu = gu + (nbv / nau) * (A @ Au)
        if nbv > 0:
            gv = gv + (nau / nbv) * (B.T @ Bv)
    return f, gu, gv


def rank_one_objective(z, D, As, Bs):
    """The worst feedthrough over rank-one Q_i at the directions of ``z`` and its gradient.

    With z = (a, b), u = a / |a|, v = b / |b| (unit vectors) and the rank-one
    Q_i = (A_i^T u)(B_i v)^T / (|A_i^T u| |B_i v|) (||Q_i|| = 1, admissible),

        f(z) = u^T D v + sum_i |A_i^T u| |B_i v| = u^T D2(Delta(z)) v <= sigma_max(D2(Delta(z))).

    Its gradient: with g_u = D v + sum_i |B_i v| A_i A_i^T u / |A_i^T u| and
    g_v = D^T u + sum_i |A_i^T u| B_i^T B_i v / |B_i v| (the gradient in the unit vectors;
    a term with A_i^T u = 0 or B_i v = 0 contributes its subgradient 0), the projection
    of the normalisation gives df/da = (I - u u^T) g_u / |a| and
    df/db = (I - v v^T) g_v / |b|.

    Returns
    -------
    (float, ndarray)
        f(z) and df/dz (zeros where |a| = 0 or |b| = 0, where f is set to 0).
    """
    z = np.asarray(z, float)
    m = D.shape[0]
    a, b = z[:m], z[m:]
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na == 0 or nb == 0:
        return 0.0, np.zeros_like(z)
    u, v = a / na, b / nb
    f, gu, gv = _sphere_gradients(u, v, D, As, Bs)
    da = (gu - u * (u @ gu)) / na
    db = (gv - v * (v @ gv)) / nb
    return f, np.concatenate([da, db])


def _ascend(u, v, D, As, Bs, iters=2000):
    """Monotone ascent of f on the two unit spheres: u <- g_u / |g_u|, then
    v <- g_v / |g_v| (the power iteration when there are no blocks).  For fixed v, f is
    convex and 1-homogeneous in u, so g_u . u = f and f(u', v) >= g_u . u' = |g_u| >= f(u, v)
    for u' = g_u / |g_u|; likewise in v.  Returns the last value."""
    f = _sphere_gradients(u, v, D, As, Bs)[0]
    for _ in range(iters):
        _, gu, _ = _sphere_gradients(u, v, D, As, Bs)
        n = np.linalg.norm(gu)
        if n == 0:
            break
        u = gu / n
        _, _, gv = _sphere_gradients(u, v, D, As, Bs)
        n = np.linalg.norm(gv)
        if n == 0:
            break
        v = gv / n
        f_new = _sphere_gradients(u, v, D, As, Bs)[0]
        if f_new <= f + 1e-15 * max(1.0, abs(f)):
            f = max(f, f_new)
            break
        f = f_new
    return f


def _worst_rank_one(D, As, Bs, seed):
    """max f over the two unit spheres (:func:`rank_one_objective`) by the gradient
    ascent of :func:`_ascend` (monotone, no line search) from the top singular pair of D
    and 40 random starts; every value is attained (a valid floor)."""
    m, q = D.shape
    rng = np.random.default_rng(seed)
    U, s, Vt = np.linalg.svd(D)
    starts = [np.concatenate([U[:, 0], Vt[0]])]
    starts += [rng.standard_normal(m + q) for _ in range(40)]
    best = 0.0
    for z0 in starts:
        a, b = z0[:m], z0[m:]
        na, nb = np.linalg.norm(a), np.linalg.norm(b)
        if na == 0 or nb == 0:
            continue
        best = max(best, _ascend(a / na, b / nb, D, As, Bs))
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
