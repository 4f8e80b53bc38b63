"""A time-domain lower estimate of the L2 gain: ||z||_2 / ||w||_2 from zero history."""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..._errors import SolverFailure, ValidationError
from ..._model.system import DelaySystem
from .integrator import simulate
from .options import IntegratorOptions

__all__ = ["l2_gain_estimate"]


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
    ValidationError, LimitError
        Invalid arguments (or beyond the documented limits of :func:`simulate`), or w
        vanishing on [0, T].
    SolverFailure
        If the integration fails or the norms overflow.
    """
    check_io(system)
    res = simulate(system, r, T, K=K, w=w, t_eval=[T],
                   integrator=IntegratorOptions(rtol=rtol, atol=atol))
    with np.errstate(all="ignore"):
        zn, wn = l2_norms(res._trajectory)
    if not (np.isfinite(zn) and np.isfinite(wn)):
        raise SolverFailure("l2_gain_estimate: ||z||_2 or ||w||_2 on [0, T] is beyond the "
                            "float64 range", result=res)
    if wn == 0:
        raise ValidationError("w: the disturbance is identically zero on [0, T]")
    return zn / wn


def l2_norms(traj):
    """||z||_2 and ||w||_2 on [0, T] by 8-point Gauss-Legendre on every solver step."""
    nodes, weights = traj.quadrature_nodes()
    z, wv = traj.output_and_w(nodes)
    return (float(np.sqrt(weights @ np.sum(z * z, axis=1))),
            float(np.sqrt(weights @ np.sum(wv * wv, axis=1))))


def check_io(system):
    if not isinstance(system, DelaySystem):
        raise ValidationError(f"system: expected a DelaySystem, got {type(system).__name__}")
    if system.q == 0:
        raise ValidationError("system: no disturbance input (q = 0, B2 absent)")
    if system.m == 0:
        raise ValidationError("system: no output (m = 0, C1/C2/C3/D1/D2 absent)")
