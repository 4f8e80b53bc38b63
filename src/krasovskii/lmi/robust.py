"""Robust LMIs under the norm-bounded uncertainty: Theorem 2 (62)-(65), the robust
analysis of Remark 9 (67)-(68) and the robust full-slack program (40), all through
Lemma 6 (59); the uncertainty's constant data (64) and its H rows per delay.

Slot layout, supply slot and basis as in :mod:`.dissipative`, whose matrices (Psi of (33),
Theta of (22), I~ of (23)) these programs extend.
"""

from __future__ import annotations

import numpy as np

from .analysis import functional_block, lyapunov_variables
from .blocks import bmat, kron_eye
from .dissipative import (_gamma_vars, _I_tilde, _objective, _synthesis_blocks, _system_data,
                          _zcols, psi_matrix, supply_slot, synthesis_variables, theta_matrix)
from .program import Block, LMIProgram, Var, variable

__all__ = ["theorem2_program", "robust_analysis_program"]


# ----------------------------------------------------------------------------- Theorem 2
def _H_matrix(v, d, xp, *, synthesis: bool):
    """H of (65) (synthesis, columns [x', x, xd, int, w, z~]) or of (68) (analysis, no x')."""
    n, rho, q, k = d["n"], d["rho"], d["q"], _zcols(d)
    lead = n if synthesis else 0
    Z = np.zeros
    X = (v["X"] if "X" in v else d["X"]) if synthesis else None
    V = (v["V"] if "V" in v else d["V"]) if synthesis else None
    rows = []
    for (on, Hb) in d["unc_H"]:
        p_i = Hb.shape[0]
        cols = [Z((p_i, n)), Z((p_i, n)), Z((p_i, n * rho)), Z((p_i, q))]
        if on in ("A1", "C1"):
            cols[0] = Hb @ X if synthesis else Hb
        elif on in ("B1", "D1"):
            cols[0] = Hb @ V if synthesis else Hb @ d["K"]
        elif on in ("A2", "C2"):
            cols[1] = Hb @ X if synthesis else Hb
        elif on in ("A3", "C3"):
            cols[2] = Hb @ kron_eye(rho, X, xp) if synthesis else Hb
        else:  # B2, D2
            cols[3] = Hb
        row = ([Z((p_i, lead))] if lead else []) + cols + ([Z((p_i, k))] if k else [])
        rows.append(row)
    return bmat(rows, xp)


def _G_matrix(v, d, xp, *, synthesis: bool):
    """G of (63) (synthesis) or of (68) (analysis)."""
    n, rho, q, m, k = d["n"], d["rho"], d["q"], d["m"], _zcols(d)
    Z = np.zeros
    Gs, Go = d["unc_Gs"], d["unc_Go"]
    gout = np.vstack([Z(((3 if synthesis else 2) * n + n * rho, m)), d["J2"].T]
                     + ([d["Lz"]] if k else []))
    if synthesis:
        return xp.transpose(_I_tilde(v, d, xp)) @ Gs + gout @ Go
    rows = [[v["P"]], [Z((n, n))], [xp.transpose(v["Q"])], [Z((q, n))]]
    if k:
        rows.append([Z((k, n))])
    left = bmat(rows, xp)
    return left @ Gs + gout @ Go


def _lemma6(Theta, G, H, d, xp, *, mult, congruent: bool):
    """Lemma 6, (59) with kappa on Theta3 (PAPER-NOTES item 2).

    ``congruent=False``: [[Theta, G + k H^T T2, k H^T], [*, k(F^T T2 + T2^T F + T3), k F^T],
    [*, *, -k T1]] with k = ``mult`` (linear when H is constant: analysis).
    ``congruent=True``: the same after the congruence diag(I, l I, l I), l = 1/kappa = ``mult``:
    [[Theta, l G + H^T T2, H^T], [*, l(F^T T2 + T2^T F + T3), l F^T], [*, *, -l T1]]
    (linear when G is constant and H holds X, V: synthesis, PAPER-NOTES item 3).
    """
    F, T1, T2, T3 = d["unc_F"], d["unc_T1"], d["unc_T2"], d["unc_T3"]
    Ht = xp.transpose(H)
    mid = F.T @ T2 + T2.T @ F + T3
    if congruent:
        b12 = mult_scale(G, mult, xp) + Ht @ T2
        b13 = Ht
        b22 = mult_scale(mid, mult, xp)
        b23 = mult_scale(F.T, mult, xp)
        b33 = mult_scale(-T1, mult, xp)
    else:
        b12 = G + mult_scale(Ht @ T2, mult, xp)
        b13 = mult_scale(Ht, mult, xp)
        b22 = mult_scale(mid, mult, xp)
        b23 = mult_scale(F.T, mult, xp)
        b33 = mult_scale(-T1, mult, xp)
    return bmat([[Theta, b12, b13],
                 [xp.transpose(b12), b22, b23],
                 [xp.transpose(b13), xp.transpose(b23), b33]], xp)


def mult_scale(A, s, xp):
    """s * A for a 1 x 1 variable s (cvxpy needs the product written as kron or matmul)."""
    if not hasattr(A, "shape") or A.shape[0] == 0:
        return A
    return kron_eye(A.shape[0], s, xp) @ A


# the robust blocks (module-level functions, so that the programs can be pickled)
def _robust_theta(v, d, xp):
    """(62) in lambda = 1/kappa_2: Lemma 6 on Theta of (22)."""
    return _lemma6(theta_matrix(v, d, xp), _G_matrix(v, d, xp, synthesis=True),
                   _H_matrix(v, d, xp, synthesis=True), d, xp, mult=v["lam"], congruent=True)


def _robust_psi(v, d, xp):
    """(67) with Lemma 6 (59): Psi of (33) of the closed loop."""
    return _lemma6(psi_matrix(v, d, xp), _G_matrix(v, d, xp, synthesis=False),
                   _H_matrix(v, d, xp, synthesis=False), d, xp, mult=v["kappa"],
                   congruent=False)


def _robust_slack(v, d, xp):
    """(40) with Lemma 6 (59), X = I and V = K fixed."""
    return _lemma6(theta_matrix(v, d, xp), _G_matrix(v, d, xp, synthesis=True),
                   _H_matrix(v, d, xp, synthesis=True), d, xp, mult=v["kappa"],
                   congruent=False)


def theorem2_program(system, supply, uncertainty, *, margin_bound=None) -> LMIProgram:
    """Theorem 2: (21) and (62) as an exact LMI in lambda = 1/kappa_2 (PAPER-NOTES item 3).

    The well-posedness condition (the first matrix of (62)) does not involve the design
    variables; each block's (57) is checked when the uncertainty is built.
    """
    supply.check_dimensions(system.m, system.q)
    if system.p == 0:
        from ..errors import DimensionError
        raise DimensionError("B1: synthesis needs a control input (B1 has no columns)")
    slot = supply_slot(supply, system.m, system.q)
    blocks = _synthesis_blocks() + (
        Block("robust theta", _robust_theta, -1, True, "(62)"),
        Block("lambda", variable("lam"), +1, True, "(62)", static=True))
    variables = synthesis_variables(system.n, system.rho, system.p, slot) + (Var("lam", (1, 1), True),)
    return LMIProgram(name="theorem2", variables=variables, blocks=blocks, **_objective(slot, margin_bound),
                      constant_data={**_system_data(system, slot), **uncertainty_data(uncertainty, system)},
                      equations="(21), (62)")


def robust_analysis_program(system, supply, uncertainty, K, *, margin_bound=None) -> LMIProgram:
    """Robust dissipativity of the closed loop under a given K: (49) and Lemma 6 applied to
    (67)-(68) (Remark 9).  ``system`` is the OPEN loop; K enters Pi1, Omega1 and the B1/D1
    uncertainty (H2 K, H7 K)."""
    supply.check_dimensions(system.m, system.q)
    slot = supply_slot(supply, system.m, system.q)
    cl = system.closed_loop(K)
    blocks = (Block("functional", functional_block, +1, True, "(49)"),
              Block("S", variable("S"), +1, True, "(49)", static=True),
              Block("U", variable("U"), +1, True, "(49)", static=True),
              Block("robust dissipation", _robust_psi, -1, True, "(67), (59)"),
              Block("kappa", variable("kappa"), +1, True, "(59)", static=True))
    variables = lyapunov_variables(system.n, system.rho) + _gamma_vars(slot) + (Var("kappa", (1, 1), True),)
    data = {**_system_data(cl, slot), **uncertainty_data(uncertainty, system), "K": np.asarray(K, float)}
    return LMIProgram(name="robust analysis", variables=variables, blocks=blocks,
                      **_objective(slot, margin_bound),
                      constant_data=data, equations="(49), (67), (59)")


def uncertainty_data(unc, system) -> dict:
    """Constant stacked data of the uncertainty: G rows, multipliers (64).  The H rows of
    blocks on A3 / C3 depend on the basis change and are added per delay (``unc_H``)."""
    F, T1, T2, T3 = unc.multipliers()
    Gs, Go = unc.G_rows(system.n, system.m)
    return {"unc_F": F, "unc_T1": T1, "unc_T2": T2, "unc_T3": T3, "unc_Gs": Gs, "unc_Go": Go,
            "unc_blocks": tuple(unc.ordered())}


def uncertainty_H_rows(unc_blocks, T, n):
    """(on, H) per block with H of A3 / C3 blocks rewritten in the orthonormal basis:
    H (m (x) I) = H (T^{-1} (x) I)(m~ (x) I)."""
    Tk = np.kron(np.linalg.inv(T), np.eye(n))
    return tuple((b.on, b.H @ Tk if b.on in ("A3", "C3") else b.H) for b in unc_blocks)


# ----------------------------------------------------------------------------- (40), (59)
def robust_slack_program(system, supply, uncertainty, *, margin_bound=None) -> LMIProgram:
    """The robust counterpart of :func:`.dissipative.slack_program`: Lemma 6 (59) applied to (40) with
    the full slack W for a fixed K (data X = I, V = K).  With X, V fixed, H is constant and
    the kappa form of (59) is linear in (P, Q, R, S, U, W, kappa, gamma)."""
    supply.check_dimensions(system.m, system.q)
    slot = supply_slot(supply, system.m, system.q)
    n, rho = system.n, system.rho
    variables = (lyapunov_variables(n, rho) + _gamma_vars(slot)
                 + (Var("W1", (n, n)), Var("W2", (n, n)), Var("W3", (n, n)),
                    Var("W4", (n * rho, n)), Var("kappa", (1, 1), True)))
    blocks = (Block("functional", functional_block, +1, True, "(49)"),
              Block("S", variable("S"), +1, True, "(49)", static=True),
              Block("U", variable("U"), +1, True, "(49)", static=True),
              Block("robust slack theta", _robust_slack, -1, True, "(40), (59)"),
              Block("kappa", variable("kappa"), +1, True, "(59)", static=True))
    return LMIProgram(name="robust slack analysis", variables=variables, blocks=blocks,
                      **_objective(slot, margin_bound),
                      constant_data={**_system_data(system, slot),
                                     **uncertainty_data(uncertainty, system)},
                      equations="(40), (49), (59)")
