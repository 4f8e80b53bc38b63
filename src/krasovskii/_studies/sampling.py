"""Admissible uncertainties: samplers of the set (55)-(56) and the worst feedthrough.

Each block Delta_i (m_i x p_i) of (54) ranges over the set (55)

    Xi^{-1} + Lambda Delta + Delta^T Lambda^T + Delta^T Gamma Delta >= 0,   Gamma < 0,

which, completing the square, is the image of the spectral-norm unit ball ||Q|| <= 1 under
the affine map

    Delta = C + N Q W,   C = -Gamma^{-1} Lambda^T,  N = (-Gamma)^{-1/2},
                         W = (Xi^{-1} - Lambda Gamma^{-1} Lambda^T)^{1/2}

(symmetric square roots), an invertible map.  The blocks are independent (the set (56) is
their direct sum).  The samplers draw Q and map it:

* **boundary** (``boundary=True``): Q = U V^T, the orthogonal polar factor of a matrix of
  independent standard normals -- Haar-distributed on the matrices whose singular values
  are all 1, the extreme points of the ball (where convex quantities such as
  sigma_max(D2(Delta)) take their maxima);
* **uniform** (``boundary=False``): Q uniform on the ball, by rejection from the cube
  [-1, 1]^{m x p}; Delta is then uniform (Lebesgue) on the set, interior and boundary.

Sample k of a study with seed s uses the generator ``numpy.random.default_rng([s, k])``, so
every sample is reproducible on its own, whatever the chunking or the order of execution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._errors import ValidationError

__all__ = ["BlockGeometry", "geometry", "sample_deltas", "admissibility",
           "feedthrough_supremum", "MAX_REJECTIONS"]

#: draws of the uniform sampler before giving up on one block (acceptance is 0.41 for 2x2)
MAX_REJECTIONS = 100_000


def _sym_power(S, power, what):
    S = 0.5 * (S + S.T)
    w, V = np.linalg.eigh(S)
    if np.min(w) <= 0:
        raise ValidationError(f"{what}: expected a positive definite matrix for sampling")
    return (V * w ** power) @ V.T


@dataclass(frozen=True)
class BlockGeometry:
    """Delta = center + N Q W for ||Q|| <= 1 (one uncertainty block)."""

    on: str
    center: np.ndarray
    N: np.ndarray
    W: np.ndarray

    @property
    def shape(self):
        return (self.N.shape[0], self.W.shape[0])

    def delta(self, Q):
        return self.center + self.N @ Q @ self.W


def geometry(block) -> BlockGeometry:
    """The affine map of one :class:`~krasovskii._model.uncertainty.UncertaintyBlock`."""
    where = f"uncertainty on {block.on}"
    negG = -np.asarray(block.Gamma, dtype=float)
    N = _sym_power(negG, -0.5, f"{where}: -Gamma (sampling needs Gamma < 0)")
    Gi = -np.linalg.inv(negG)  # Gamma^{-1}
    L = np.asarray(block.Lambda, dtype=float)
    W2 = np.linalg.inv(np.asarray(block.Xi, dtype=float)) - L @ Gi @ L.T
    W = _sym_power(W2, 0.5, f"{where}: Xi^-1 - Lambda Gamma^-1 Lambda^T")
    return BlockGeometry(on=block.on, center=-Gi @ L.T, N=N, W=W)


def _unit_q(rng, shape, boundary):
    if boundary:
        U, _, Vt = np.linalg.svd(rng.standard_normal(shape), full_matrices=False)
        return U @ Vt
    for _ in range(MAX_REJECTIONS):
        Q = rng.uniform(-1.0, 1.0, size=shape)
        if np.linalg.norm(Q, 2) <= 1.0:
            return Q
    raise ValidationError(f"uncertainty block of shape {shape[0]}x{shape[1]}: the uniform "
                          "sampler's acceptance is too low; use boundary samples (--boundary)")


def sample_deltas(geometries, seed: int, index: int, *, boundary: bool):
    """Sample ``index`` of the study with ``seed``: one Delta_i per block (see module)."""
    rng = np.random.default_rng([int(seed), int(index)])
    return [g.delta(_unit_q(rng, g.shape, boundary)) for g in geometries]


def admissibility(block, delta) -> float:
    """Smallest eigenvalue of the matrix of (55) at ``delta`` (>= 0: admissible)."""
    Xi_inv = np.linalg.inv(block.Xi)
    L, G = np.asarray(block.Lambda), np.asarray(block.Gamma)
    S = Xi_inv + L @ delta + delta.T @ L.T + delta.T @ G @ delta
    return float(np.linalg.eigvalsh(0.5 * (S + S.T))[0])


def _feedthrough_objective(D, As, Bs):
    """f(u, v) = u^T D v + sum_i |A_i^T u| |B_i v| over unit vectors (vectorised on rows)."""
    def f(U, V):
        U = U / np.linalg.norm(U, axis=1, keepdims=True)
        V = V / np.linalg.norm(V, axis=1, keepdims=True)
        val = np.einsum("ki,ij,kj->k", U, D, V)
        for A, B in zip(As, Bs):
            val = val + np.linalg.norm(U @ A, axis=1) * np.linalg.norm(V @ B.T, axis=1)
        return val
    return f


def feedthrough_supremum(system, uncertainty, *, starts: int = 400, seed: int = 0):
    """The worst admissible feedthrough sup_Delta sigma_max(D2 + sum_i G_i Delta_i H_i).

    As w -> infinity the closed-loop transfer function of w -> z tends to the perturbed D2
    (the gain K does not enter it), so every admissible Delta has an L2 gain at least
    sigma_max(D2(Delta)); this supremum is a floor under the worst L2 gain of the set.

    With Delta_i = C_i + N_i Q_i W_i and ||Q_i|| <= 1,

        sup sigma_max = max_{|u| = |v| = 1}  u^T D v + sum_i |N_i G_i^T u| |W_i H_i v|,

    D = D2 + sum_i G_i C_i H_i, attained at the rank-one Q_i = a_i b_i^T / (|a_i| |b_i|).
    The maximum over the two spheres is found from ``starts`` random starts refined by BFGS;
    the value returned is sigma_max at the maximising Delta, computed directly (a value the
    set attains).

    Returns
    -------
    (value, deltas) or (None, None)
        ``deltas``: the maximising Delta of each D2 block (None for the other blocks).
        (None, None) when a D2 block has F != 0 (the perturbation is not affine in Delta).
    """
    from scipy.optimize import minimize
    D2 = np.asarray(system.D2, dtype=float)
    if D2.size == 0:
        return None, None
    blocks = [(k, b) for k, b in enumerate(uncertainty.blocks) if b.on == "D2"]
    if any(np.any(b.F) for _, b in blocks):
        return None, None
    geos = [geometry(b) for _, b in blocks]
    D = D2 + sum((b.G @ g.center @ b.H for (_, b), g in zip(blocks, geos)), np.zeros_like(D2))
    As = [b.G @ g.N for (_, b), g in zip(blocks, geos)]  # a_i = A_i^T u
    Bs = [g.W @ b.H for (_, b), g in zip(blocks, geos)]  # b_i = B_i v
    m, q = D.shape
    f = _feedthrough_objective(D, As, Bs)
    rng = np.random.default_rng(seed)
    U0, V0 = rng.standard_normal((starts, m)), rng.standard_normal((starts, q))
    # the singular vectors of D itself are natural starts as well
    Us, _, Vts = np.linalg.svd(D)
    U0[0], V0[0] = Us[:, 0], Vts[0]
    vals = f(U0, V0)
    best_x, best = None, -np.inf
    for k in np.argsort(-vals)[:12]:
        x0 = np.concatenate([U0[k], V0[k]])
        res = minimize(lambda x: -f(x[None, :m], x[None, m:])[0], x0, method="BFGS",
                       options={"gtol": 1e-12, "maxiter": 500})
        if -res.fun > best:
            best, best_x = -res.fun, res.x
    u = best_x[:m] / np.linalg.norm(best_x[:m])
    v = best_x[m:] / np.linalg.norm(best_x[m:])
    deltas = [None] * len(uncertainty.blocks)
    total = D2.copy()
    for (k, b), g, A, B in zip(blocks, geos, As, Bs):
        a, bb = A.T @ u, B @ v
        na, nb = np.linalg.norm(a), np.linalg.norm(bb)
        Q = np.outer(a, bb) / (na * nb) if na > 0 and nb > 0 else np.zeros(g.shape)
        deltas[k] = g.delta(Q)
        total = total + b.G @ deltas[k] @ b.H
    return float(np.linalg.norm(total, 2)), deltas
