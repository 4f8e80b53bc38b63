"""M from samples of m(tau) and m'(tau): the closure check of Assumption 1 (eq 2).

Shared by the two paths of :meth:`KernelBasis.from_expressions
<krasovskii.model.basis.KernelBasis.from_expressions>`: the sympy path (any expression of
the grammar) and the numpy path :func:`_from_simple_texts` (the common simple texts,
evaluated by :func:`~krasovskii.model.expressions.numeric_function` without importing
sympy, which costs ~0.4 s of every command's start).
"""

from __future__ import annotations

import numpy as np

from ..errors import KernelError, ValidationError
from .numeric_expressions import LazyExpressions, numeric_function

__all__ = []


def _sample_points(rho: int) -> np.ndarray:
    """Chebyshev points on [-1, 0] (functions are analytic, so independence / closure on any
    interval is the same as everywhere)."""
    nsamp = max(4 * rho + 24, 40)
    return -0.5 * (1.0 + np.cos(np.pi * (np.arange(nsamp) + 0.5) / nsamp))


def _closure(values, derivs):
    """``(problem, M)``: M with m' = M m on the samples, or the first problem found
    (``"not finite"``, ``"vanishes"`` / ``"not closed"`` with the index in place of M,
    ``"dependent"``)."""
    if not (np.all(np.isfinite(values)) and np.all(np.isfinite(derivs))):
        return "not finite", None
    rho = values.shape[1]
    scale = np.max(np.abs(values), axis=0)
    for i in range(rho):
        if scale[i] == 0:
            return "vanishes", i
    V = values / scale
    sv = np.linalg.svd(V, compute_uv=False)
    if sv[-1] < 1e-13 * sv[0]:
        return "dependent", None
    # V diag(scale) M^T = derivs  ->  solve for M^T
    Mt, *_ = np.linalg.lstsq(values, derivs, rcond=None)
    resid = np.abs(values @ Mt - derivs)
    dscale = np.maximum(np.max(np.abs(derivs), axis=0), scale)
    for i in range(rho):
        if np.max(resid[:, i]) > 1e-7 * dscale[i]:
            return "not closed", i
    return None, _snap(Mt.T)


def _from_simple_texts(cls, expressions, name):
    """``cls.from_expressions(expressions)`` for texts that
    :func:`~krasovskii.model.expressions.numeric_function` evaluates (numpy only), or None
    -- also when any check fails, so that the sympy path gives the error message."""
    if not all(isinstance(e, str) for e in expressions):
        return None
    fns = [numeric_function(e) for e in expressions]
    if any(f is None for f in fns):
        return None
    taus = _sample_points(len(fns))
    vd = [f(taus) for f in fns]
    values = np.column_stack([np.broadcast_to(v, taus.shape) for v, _ in vd])
    derivs = np.column_stack([np.broadcast_to(d, taus.shape) for _, d in vd])
    problem, M = _closure(values, derivs)
    if problem is not None:
        return None
    m0 = np.array([float(f(np.zeros(1))[0][0]) for f in fns])
    if not np.all(np.isfinite(m0)):
        return None
    texts = ["".join(e.split()) for e in expressions]
    try:
        return cls(M=M, m0=m0,
                   expressions=LazyExpressions(expressions,
                                               [f"basis[{i}]" for i in range(len(texts))]),
                   name=name or "[" + ", ".join(texts) + "]")
    except (KernelError, ValidationError):
        return None


def _snap(M: np.ndarray) -> np.ndarray:
    """Round entries that are integers up to rounding (derived M are exact otherwise)."""
    R = np.round(M)
    close = np.abs(M - R) <= 1e-10 * np.maximum(1.0, np.abs(M))
    out = np.where(close, R, M)
    return out + 0.0
