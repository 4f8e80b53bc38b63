"""Scaled norms and overflow-safe arithmetic for the root bounds and residuals.

Entries up to the float64 maximum must not overflow in a norm (a Frobenius norm of
[[1e308]] is 1e308, not inf with a RuntimeWarning); what is beyond the float64 range
becomes inf, which every caller reads as "no bound" -- a status, never a warning.
Also the eigen-decomposition of A1 behind the Bauer-Fike root bound.
"""

from __future__ import annotations

import math

import numpy as np


def norm2(X: np.ndarray) -> float:
    """The 2-norm, scaled so that entries near the float64 maximum do not overflow
    (inf if the norm itself is beyond it)."""
    X = np.asarray(X)
    if X.size == 0:
        return 0.0
    if X.shape == (1, 1):
        return abs(float(X[0, 0]))
    big = float(np.max(np.abs(X)))
    if big == 0.0 or not math.isfinite(big):
        return big
    with np.errstate(all="ignore"):
        try:
            v = float(np.linalg.svd(X / big, compute_uv=False)[0]) * big
        except (np.linalg.LinAlgError, ValueError):  # pragma: no cover - a finite matrix
            v = fro(X)
    return v if math.isfinite(v) else math.inf


def fro(X: np.ndarray) -> float:
    """The Frobenius norm, scaled like :func:`norm2`."""
    X = np.asarray(X)
    if X.size == 0:
        return 0.0
    big = float(np.max(np.abs(X)))
    if big == 0.0 or not math.isfinite(big):
        return big
    with np.errstate(all="ignore"):
        v = float(np.linalg.norm(X / big)) * big
    return v if math.isfinite(v) else math.inf


def eigen_data(A1: np.ndarray):
    """(eig A1, kappa(V), ||A1 - V Lambda V^{-1}||) for the Bauer-Fike bound, or None.

    With A1 = V Lambda V^{-1} + F (F the rounding of the computed decomposition,
    ||F|| <= ||A1 V - V Lambda|| ||V^{-1}||), every eigenvalue of A1 + P lies within
    kappa(V) (||F|| + ||P||) of an eigenvalue of A1.
    """
    n = A1.shape[0]
    if n == 1:
        return np.array([complex(A1[0, 0])]), 1.0, 0.0
    try:
        with np.errstate(all="ignore"):
            big = float(np.max(np.abs(A1)))
            if big == 0.0:
                return np.zeros(n, complex), 1.0, 0.0
            lam, V = np.linalg.eig(A1 / big)
            sv = np.linalg.svd(V, compute_uv=False)
            if not sv[-1] > 0:  # defective A1: no Bauer-Fike bound
                return None
            kappa = float(sv[0] / sv[-1])
            res = float(np.linalg.svd(A1 / big @ V - V * lam[None, :], compute_uv=False)[0])
            fres = res / float(sv[-1]) * big
            lam = lam.astype(complex) * big
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not (math.isfinite(kappa) and kappa < 1e12 and math.isfinite(fres)
            and np.all(np.isfinite(lam))):
        return None
    return lam, kappa, fres


def times_exp(a: float, x: float) -> float:
    """a e^x for a >= 0 without overflow errors (inf beyond the float64 range)."""
    if a == 0.0:
        return 0.0
    if x > 700.0:
        return math.inf
    return finite_or_inf(a * math.exp(x))


def finite_or_inf(x: float) -> float:
    return x if x == x and x != -math.inf else math.inf  # NaN (inf - inf, 0 inf) -> inf


def smallest_singular_values(D: np.ndarray) -> np.ndarray:
    """sigma_min of a stack of finite matrices (inf where LAPACK does not converge)."""
    try:
        return np.linalg.svd(D, compute_uv=False)[:, -1]
    except np.linalg.LinAlgError:
        out = np.full(D.shape[0], np.inf)
        for i, Di in enumerate(D):
            try:
                out[i] = np.linalg.svd(Di, compute_uv=False)[-1]
            except np.linalg.LinAlgError:
                pass
        return out
