"""The H-infinity estimator LMI (issue 18): the dual of Theorem 1, with the gain L on the
left of the slack.  The derivation, with its equation numbers (E1)-(E10), is in the docs
page ``docs/pages/estimators.md``; the short form:

The estimation error e = x - x^ of the estimator (E2) obeys (E3), a closed loop of the
paper's form (3) whose matrices are affine in L:

    Pi_e = [A1 - L Cy1, A2 - L Cy2, A3 - L Cy3, B2 - L Dy, 0]       (on [x, x(t-r), int, w, z~])

and whose output is the error output z - z^ = C1 e + C2 e(t-r) + int C3~ e + D2 w.  The
dissipation inequality (33) of (E3) reads Psi_e = [*] [[0, P], [P^T, Phi^]] [Pi_e; I] < 0
(36), bilinear in (P, Q) and L.  By Lemma 2 (the paper's (40)) it holds iff some slack
W_bold = col(W1, W2, W3, W4) in R^{(3n + n rho) x n} gives

    Sy(U^T W_bold [-I, Pi_e]) + [[0, P], [P^T, Phi^]] < 0.

With the structure of (41), W_bold = I~^T W (I~ of (23): [I, eta1 I, eta2 I, row eps_i I]
or fixed matrices [I, N1, N2, N3]), the product W_bold Pi_e = I~^T (W Pi_e) and

    W Pi_e = [W A1 - Y Cy1, W A2 - Y Cy2, W A3 - Y Cy3, W B2 - Y Dy, 0],   Y := W L,

is linear in (W, Y): no congruence is needed (L multiplies from the left, where the slack
is; in Theorem 1 K multiplies from the right and needs X = W^{-T}).  This is (E5):

    Theta_E := Sy(I~^T [-W, W A1 - Y Cy1, W A2 - Y Cy2, W A3 - Y Cy3, W B2 - Y Dy, 0])
               + [[0, P_bold], [P_bold^T, Phi^_e]] < 0,

with (49) unchanged; the (1, 1) block -Sy(W) < 0 makes W invertible and L = W^{-1} Y (E6).
At a fixed L the full slack of (40) (:func:`krasovskii._lmi.dissipative.slack_program` of
the error system) is exactly (33); its W_bold gives W = W1 and the matrix factors
N_i = (W_{i+1} W1^{-1})^T (E7), with which (E5) holds at the same gamma with Y = W1 L:
the alternation of :mod:`krasovskii._tasks.estimator` cannot lose.

All data are in the basis orthonormal on [-r, 0] (F = I up to rounding, kept exact in
``Fk``), as for every program of :mod:`krasovskii._lmi`.
"""

from __future__ import annotations

import numpy as np

from .analysis import functional_block, lyapunov_variables
from .blocks import bmat, dsum, f_kron, kron_eye, sy
from .dissipative import (I_tilde, gamma_vars, objective_keywords, supply_slot, zcols)
from .program import Block, LMIProgram, Var, variable

__all__ = ["estimator_theta", "estimator_program", "estimator_variables", "estimator_data",
           "gain_bound_block", "factors_from_slack", "ESTIMATOR_EQUATIONS",
           "ESTIMATOR_PARAMETERS"]

#: the equations of the estimator design, as the results cite them
ESTIMATOR_EQUATIONS = "(49), (E5)"
#: the data that change from delay to delay (and degree to degree)
ESTIMATOR_PARAMETERS = ("r", "M0", "Mr", "Mhat", "A3", "C3", "Cy3", "Fk")


def _supply_diag(v, d, xp):
    """J3 (+) Dz of the supply slot (gamma free: -gamma I_q (+) -gamma I_k)."""
    if d["gamma_var"]:
        g = v["gamma"]
        parts = [-kron_eye(d["q"], g, xp)] + ([-kron_eye(d["k"], g, xp)] if d["k"] else [])
    else:
        parts = [d["J3"]] + ([d["Dz"]] if d["k"] else [])
    return parts


def estimator_theta(v, d, xp):
    """Theta_E of (E5) on [x', x, x(t-r), int M x, w, z~].

    Theta_E = Sy(I~^T [-W, W A1 - Y Cy1, W A2 - Y Cy2, W A3 - Y Cy3, W B2 - Y Dy, 0])
              + Sy(E_x' [0, P, 0, Q, 0, 0])
              + Sy([0; Q; 0; R; 0; 0] [0, M(0), -M(-r), -Mhat, 0, 0])
              + Sy([0; 0; 0; 0; J2^T; Lz] [0, C1, C2, C3, D2, 0])
              + 0 (+) (S + rU) (+) (-S) (+) (-F (x) U) (+) J3 (+) Dz

    Parameters
    ----------
    v : dict
        P, Q, R, S, U (the functional (20)), W (n x n), Y (n x ny) and gamma (when free).
    d : dict
        A1, A2, A3, B2 (plant), Cy1, Cy2, Cy3, Dy (measurement), C1, C2, C3, D2 (the
        error output), M0, Mr, Mhat, Fk, r, the tuning factors (eta1, eta2, eps or N1, N2,
        N3) and the supply slot (:func:`~krasovskii._lmi.dissipative.supply_slot`).
    xp : back end of :mod:`krasovskii._lmi.blocks`
    """
    n, rho, q, m, k = d["n"], d["rho"], d["q"], d["m"], zcols(d)
    W, Y = v["W"], v["Y"]
    P, Q, R, S, U = v["P"], v["Q"], v["R"], v["S"], v["U"]
    Z = np.zeros
    Itil = I_tilde(v, d, xp)
    Ye = bmat([[-W, W @ d["A1"] - Y @ d["Cy1"], W @ d["A2"] - Y @ d["Cy2"],
                W @ d["A3"] - Y @ d["Cy3"], W @ d["B2"] - Y @ d["Dy"], Z((n, k))]], xp)
    top = bmat([[Z((n, n)), P, Z((n, n)), Q, Z((n, q)), Z((n, k))]], xp)
    Ex = np.vstack([np.eye(n), Z((2 * n + n * rho + q + k, n))])
    qrows = [[Z((n, n * rho))], [Q], [Z((n, n * rho))], [R], [Z((q, n * rho))]]
    if k:
        qrows.append([Z((k, n * rho))])
    qcol = bmat(qrows, xp)
    mrow = bmat([[Z((n * rho, n)), d["M0"], -d["Mr"], -d["Mhat"], Z((n * rho, q)),
                  Z((n * rho, k))]], xp)
    crow = bmat([[Z((m, n)), d["C1"], d["C2"], d["C3"], d["D2"], Z((m, k))]], xp)
    gout = np.vstack([Z((3 * n + n * rho, m)), d["J2"].T] + ([d["Lz"]] if k else []))
    diag = dsum([Z((n, n)), S + d["r"] * U, -S, -f_kron(d, U, xp)] + _supply_diag(v, d, xp),
                xp)
    return sy(xp.transpose(Itil) @ Ye + Ex @ top + qcol @ mrow + gout @ crow, xp) + diag


def gain_bound_block(v, d, xp):
    """(E8): [[Sy(W) - I, Y], [Y^T, kappa^2 I]] > 0, which implies ||L||_2 < kappa.

    Its Schur complement is W L L^T W^T = Y Y^T < kappa^2 (Sy(W) - I) <= kappa^2 W W^T
    (as (W - I)(W - I)^T >= 0), so L L^T < kappa^2 I.  Sufficient; tight for one state and
    one output at the best scale of W (the rest of (E5) lets W be scaled up with the
    functional).
    """
    n, ny = d["n"], d["ny"]
    W, Y = v["W"], v["Y"]
    return bmat([[sy(W, xp) - np.eye(n), Y],
                 [xp.transpose(Y), d["kappa2"] * np.eye(ny)]], xp)


def estimator_variables(n, rho, ny, slot) -> tuple:
    """P, Q, R, S, U of (20), the slack W (n x n) and Y = W L (n x ny) of (E5), and gamma."""
    return lyapunov_variables(n, rho) + (Var("W", (n, n)), Var("Y", (n, ny))) + \
        gamma_vars(slot)


def estimator_data(system, measurement, slot) -> dict:
    """The constant data of (E5): the plant, the measurement and the supply slot.

    ``system`` is the LMI system (augmented at the degree used); ``measurement`` a
    :class:`~krasovskii._model.measurement.Measurement` checked against the plant.
    """
    return {"A1": system.A1, "A2": system.A2, "B2": system.B2, "C1": system.C1,
            "C2": system.C2, "D2": system.D2, "Cy1": measurement.C1, "Cy2": measurement.C2,
            "Dy": measurement.D2, "n": system.n, "rho": system.rho, "m": system.m,
            "q": system.q, "ny": measurement.ny, **slot}


def estimator_program(system, measurement, supply, *, margin_bound=None,
                      gain_bound=None) -> LMIProgram:
    """The estimator design (E5) with (49): minimise gamma over P, Q, R, S, U, W, Y.

    Parameters
    ----------
    system : DelaySystem
        The plant at the degree used (:func:`~krasovskii._lmi.augmented.augmented_system`).
    measurement : Measurement
        Checked against ``system``'s n, q (its C3 is passed per solve as ``Cy3``, in the
        basis of the window data).
    supply : SupplyRate
        Of the channel w -> z - z^ (default in the tasks: L2 gain, gamma minimised).
    margin_bound : float, optional
        The margin problem of :func:`~krasovskii._tasks.dissipativity.solve_certified`.
    gain_bound : float, optional
        kappa > 0: add (E8), so that ||L||_2 < kappa.

    Returns
    -------
    LMIProgram
        Per-solve data: ``r, M0, Mr, Mhat, A3, C3, Cy3, Fk`` and the tuning factors.
    """
    supply.check_dimensions(system.m, system.q)
    slot = supply_slot(supply, system.m, system.q)
    blocks = (Block("functional", functional_block, +1, True, "(49)"),
              Block("S", variable("S"), +1, True, "(49)", static=True),
              Block("U", variable("U"), +1, True, "(49)", static=True),
              Block("estimator theta", estimator_theta, -1, True, "(E5)"))
    data = estimator_data(system, measurement, slot)
    equations = ESTIMATOR_EQUATIONS
    if gain_bound is not None:
        blocks += (Block("gain bound", gain_bound_block, +1, True, "(E8)"),)
        data["kappa2"] = float(gain_bound) ** 2
        equations += ", (E8)"
    return LMIProgram(name="estimator", variables=estimator_variables(
                          system.n, system.rho, measurement.ny, slot),
                      blocks=blocks, **objective_keywords(slot, margin_bound),
                      constant_data=data, equations=equations,
                      parameters=ESTIMATOR_PARAMETERS)


def factors_from_slack(values, rho) -> dict:
    """The matrix factors (E7) of a full-slack solution of (40) at a fixed L.

    W_bold = col(W1, W2, W3, W4) = I~^T W with W = W1 and I~ = [I, N1, N2, N3]:
    N_i = (W_{i+1} W1^{-1})^T.  Returns ``{"N1", "N2", "N3"}`` (data of (E5)).
    """
    W1inv = np.linalg.inv(values["W1"])
    return {"N1": (values["W2"] @ W1inv).T, "N2": (values["W3"] @ W1inv).T,
            "N3": (values["W4"] @ W1inv).T}
