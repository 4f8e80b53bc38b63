"""Robust LMIs under the norm-bounded uncertainty: Theorem 2 (62)-(65), the robust
analysis of Remark 9 (67)-(68) and the robust full-slack program (40), all through
Lemma 6 (59); the uncertainty's constant data (64) and its H rows per delay.

Slot layout, supply slot and basis as in :mod:`.dissipative`, whose matrices (Psi of (33),
Theta of (22), I~ of (23)) these programs extend.
"""

from __future__ import annotations

import numpy as np

from .analysis import functional_block, lyapunov_variables
from .blocks import bmat, dsum, kron_eye
from .dissipative import (gamma_vars, I_tilde, objective_keywords, synthesis_blocks, system_data,
                          zcols, psi_matrix, supply_slot, synthesis_variables, theta_matrix)
from .program import Block, LMIProgram, Var, variable

__all__ = ["theorem2_program", "robust_analysis_program", "lemma6", "multiplier_vars",
           "multiplier_values", "multiplier_positivity"]


# ----------------------------------------------------------------------------- Theorem 2
def _H_matrix(v, d, xp, *, synthesis: bool):
    """H of (65) (synthesis, columns [x', x, xd, int, w, z~]) or of (68) (analysis, no x')."""
    n, rho, q, k = d["n"], d["rho"], d["q"], zcols(d)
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
    n, rho, q, m, k = d["n"], d["rho"], d["q"], d["m"], zcols(d)
    Z = np.zeros
    Gs, Go = d["unc_Gs"], d["unc_Go"]
    gout = np.vstack([Z(((3 if synthesis else 2) * n + n * rho, m)), d["J2"].T]
                     + ([d["Lz"]] if k else []))
    if synthesis:
        return xp.transpose(I_tilde(v, d, xp)) @ Gs + gout @ Go
    rows = [[v["P"]], [Z((n, n))], [xp.transpose(v["Q"])], [Z((q, n))]]
    if k:
        rows.append([Z((k, n))])
    left = bmat(rows, xp)
    return left @ Gs + gout @ Go


def _lemma6(Theta, G, H, d, xp, *, mult, congruent: bool):
    """Lemma 6, (59) with kappa on Theta3 (PAPER-NOTES item 2), one multiplier per
    uncertainty block.

    The S-procedure is applied block by block: the constraint of each Delta_i gets its
    own kappa_i > 0, so kappa I becomes K1 = (+) kappa_i I_{p_i} on the H side and
    K3 = (+) kappa_i I_{m_i} on the Delta side (the paper's single kappa is the special
    case of equal multipliers).  ``mult`` is a list of 1 x 1 multipliers, one per block
    (or a single one for the paper's form).  With D_p, D_m the direct sums above:

    ``congruent=False`` (kappa, linear when H is constant: analysis):
    [[Theta, G + H^T T2 D_m, H^T D_p], [*, F^T T2 D_m + D_m T2^T F + D_m T3, F^T D_p],
    [*, *, -D_p T1]].
    ``congruent=True`` (lambda_i = 1/kappa_i, after the congruence diag(I, D_m, D_p) with
    the lambdas: linear when G is constant and H holds X, V: synthesis, PAPER-NOTES item 3):
    [[Theta, G D_m + H^T T2, H^T], [*, D_m F^T T2 + T2^T F D_m + D_m T3, D_m F^T],
    [*, *, -D_p T1]].
    """
    F, T1, T2, T3 = d["unc_F"], d["unc_T1"], d["unc_T2"], d["unc_T3"]
    Ht = xp.transpose(H)
    Dm, Dp = _multiplier_sums(mult, d, xp)
    FT2, T2F = F.T @ T2, T2.T @ F
    if congruent:
        b12 = G @ Dm + Ht @ T2
        b13 = Ht
        b22 = Dm @ FT2 + T2F @ Dm + Dm @ T3
        b23 = Dm @ F.T
        b33 = -(Dp @ T1)
    else:
        b12 = G + (Ht @ T2) @ Dm
        b13 = Ht @ Dp
        b22 = FT2 @ Dm + Dm @ T2F + Dm @ T3
        b23 = F.T @ Dp
        b33 = -(Dp @ T1)
    return bmat([[Theta, b12, b13],
                 [xp.transpose(b12), b22, b23],
                 [xp.transpose(b13), xp.transpose(b23), b33]], xp)


def _multiplier_sums(mult, d, xp):
    """D_m = (+) mult_i I_{m_i} (Delta side) and D_p = (+) mult_i I_{p_i} (H side)."""
    if not isinstance(mult, (list, tuple)):
        mult = [mult]
    sizes = d["unc_sizes"]  # ((m_i, p_i), ...) in the order of (64)
    if len(mult) == 1:
        mt = sum(m for m, _ in sizes)
        pt = sum(p for _, p in sizes)
        return kron_eye(mt, mult[0], xp), kron_eye(pt, mult[0], xp)
    return (dsum([kron_eye(m, k, xp) for (m, _), k in zip(sizes, mult)], xp),
            dsum([kron_eye(p, k, xp) for (_, p), k in zip(sizes, mult)], xp))


MULTIPLIERS = ("block", "single")


def _multiplier_vars(name, uncertainty, multipliers):
    """One 1 x 1 multiplier per uncertainty block (``"block"``) or one for all
    (``"single"``, the paper's kappa)."""
    if multipliers not in MULTIPLIERS:
        from .._errors import ValidationError
        raise ValidationError(f"multipliers: expected 'block' or 'single', got {multipliers!r}")
    k = len(uncertainty.blocks) if multipliers == "block" else 1
    names = [name] if k == 1 else [f"{name}{i + 1}" for i in range(k)]
    return tuple(Var(nm, (1, 1), True) for nm in names)


def _mult(v, d):
    """The multipliers of Lemma 6 (names in the program's data ``unc_mult``)."""
    return [v[nm] for nm in d["unc_mult"]]


def _positivity(vars_, equation):
    return tuple(Block(x.name, variable(x.name), +1, True, equation, static=True) for x in vars_)


# the same pieces under public names, for the programs of several delays
# (:mod:`.multi_delay_robust`), which apply Lemma 6 to the matrices of one block per segment
lemma6 = _lemma6
multiplier_vars = _multiplier_vars
multiplier_values = _mult
multiplier_positivity = _positivity


# the robust blocks (module-level functions, so that the programs can be pickled)
def _robust_theta(v, d, xp):
    """(62) in lambda_i = 1/kappa_i: Lemma 6 on Theta of (22)."""
    return _lemma6(theta_matrix(v, d, xp), _G_matrix(v, d, xp, synthesis=True),
                   _H_matrix(v, d, xp, synthesis=True), d, xp, mult=_mult(v, d), congruent=True)


def _robust_psi(v, d, xp):
    """(67) with Lemma 6 (59): Psi of (33) of the closed loop."""
    return _lemma6(psi_matrix(v, d, xp), _G_matrix(v, d, xp, synthesis=False),
                   _H_matrix(v, d, xp, synthesis=False), d, xp, mult=_mult(v, d),
                   congruent=False)


def _robust_slack(v, d, xp):
    """(40) with Lemma 6 (59), X = I and V = K fixed."""
    return _lemma6(theta_matrix(v, d, xp), _G_matrix(v, d, xp, synthesis=True),
                   _H_matrix(v, d, xp, synthesis=True), d, xp, mult=_mult(v, d),
                   congruent=False)


def theorem2_program(system, supply, uncertainty, *, margin_bound=None,
                     multipliers: str = "block") -> LMIProgram:
    """Theorem 2: (21) and (62) as an exact LMI in lambda = 1/kappa_2 (PAPER-NOTES item 3).

    The well-posedness condition (the first matrix of (62)) does not involve the design
    variables; each block's (57) is checked when the uncertainty is built.
    ``multipliers``: ``"block"`` (default) one lambda_i per uncertainty block (Lemma 6
    block by block), ``"single"`` the paper's one kappa_2.
    """
    supply.check_dimensions(system.m, system.q)
    if system.p == 0:
        from .._errors import DimensionError
        raise DimensionError("B1: synthesis needs a control input (B1 has no columns)")
    slot = supply_slot(supply, system.m, system.q)
    lams = _multiplier_vars("lam", uncertainty, multipliers)
    blocks = synthesis_blocks() + (Block("robust theta", _robust_theta, -1, True, "(62)"),) \
        + _positivity(lams, "(62)")
    variables = synthesis_variables(system.n, system.rho, system.p, slot) + lams
    return LMIProgram(name="theorem2", variables=variables, blocks=blocks, **objective_keywords(slot, margin_bound),
                      constant_data={**system_data(system, slot), **uncertainty_data(uncertainty, system),
                                     "unc_mult": tuple(x.name for x in lams)},
                      equations="(21), (62)")


def robust_analysis_program(system, supply, uncertainty, K, *, margin_bound=None,
                            multipliers: str = "block") -> LMIProgram:
    """Robust dissipativity of the closed loop under a given K: (49) and Lemma 6 applied to
    (67)-(68) (Remark 9).  ``system`` is the OPEN loop; K enters Pi1, Omega1 and the B1/D1
    uncertainty (H2 K, H7 K).  ``multipliers`` as in :func:`theorem2_program`."""
    supply.check_dimensions(system.m, system.q)
    slot = supply_slot(supply, system.m, system.q)
    cl = system.closed_loop(K)
    kaps = _multiplier_vars("kappa", uncertainty, multipliers)
    blocks = (Block("functional", functional_block, +1, True, "(49)"),
              Block("S", variable("S"), +1, True, "(49)", static=True),
              Block("U", variable("U"), +1, True, "(49)", static=True),
              Block("robust dissipation", _robust_psi, -1, True, "(67), (59)")) \
        + _positivity(kaps, "(59)")
    variables = lyapunov_variables(system.n, system.rho) + gamma_vars(slot) + kaps
    data = {**system_data(cl, slot), **uncertainty_data(uncertainty, system), "K": np.asarray(K, float),
            "unc_mult": tuple(x.name for x in kaps)}
    return LMIProgram(name="robust analysis", variables=variables, blocks=blocks,
                      **objective_keywords(slot, margin_bound),
                      constant_data=data, equations="(49), (67), (59)")


def uncertainty_data(unc, system) -> dict:
    """Constant stacked data of the uncertainty: G rows, multipliers (64).  The H rows of
    blocks on A3 / C3 depend on the basis change and are added per delay (``unc_H``)."""
    F, T1, T2, T3 = unc.multipliers()
    Gs, Go = unc.G_rows(system.n, system.m)
    return {"unc_F": F, "unc_T1": T1, "unc_T2": T2, "unc_T3": T3, "unc_Gs": Gs, "unc_Go": Go,
            "unc_blocks": tuple(unc.ordered()),
            "unc_sizes": tuple((b.G.shape[1], b.H.shape[0]) for b in unc.ordered())}


def uncertainty_H_rows(unc_blocks, T, n, *, added: int = 0):
    """(on, H) per block with H of A3 / C3 blocks rewritten in the orthonormal basis:
    H (m (x) I) = H (T^{-1} (x) I)(m~ (x) I).  ``added``: functions appended to the basis
    by the degree of the LMIs (:mod:`.augmented`), which carry zero coefficients."""
    Tk = np.kron(np.linalg.inv(T), np.eye(n))

    def rows(H):
        out = H @ Tk
        return np.hstack([out, np.zeros((out.shape[0], n * added))]) if added else out
    return tuple((b.on, rows(b.H) if b.on in ("A3", "C3") else b.H) for b in unc_blocks)


# ----------------------------------------------------------------------------- (40), (59)
def robust_slack_program(system, supply, uncertainty, *, margin_bound=None,
                         multipliers: str = "block") -> LMIProgram:
    """The robust counterpart of :func:`.dissipative.slack_program`: Lemma 6 (59) applied to (40) with
    the full slack W for a fixed K (data X = I, V = K).  With X, V fixed, H is constant and
    the kappa form of (59) is linear in (P, Q, R, S, U, W, kappa, gamma)."""
    supply.check_dimensions(system.m, system.q)
    slot = supply_slot(supply, system.m, system.q)
    n, rho = system.n, system.rho
    kaps = _multiplier_vars("kappa", uncertainty, multipliers)
    variables = (lyapunov_variables(n, rho) + gamma_vars(slot)
                 + (Var("W1", (n, n)), Var("W2", (n, n)), Var("W3", (n, n)),
                    Var("W4", (n * rho, n))) + kaps)
    blocks = (Block("functional", functional_block, +1, True, "(49)"),
              Block("S", variable("S"), +1, True, "(49)", static=True),
              Block("U", variable("U"), +1, True, "(49)", static=True),
              Block("robust slack theta", _robust_slack, -1, True, "(40), (59)")) \
        + _positivity(kaps, "(59)")
    return LMIProgram(name="robust slack analysis", variables=variables, blocks=blocks,
                      **objective_keywords(slot, margin_bound),
                      constant_data={**system_data(system, slot),
                                     **uncertainty_data(uncertainty, system),
                                     "unc_mult": tuple(x.name for x in kaps)},
                      equations="(40), (49), (59)")
