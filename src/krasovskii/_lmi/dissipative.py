"""Dissipativity analysis and synthesis LMIs: (33)+(49), Theorem 1 (21)-(23) and the
full-slack program (40).  The robust counterparts (Theorem 2, Remark 9 with Lemma 6) are
in :mod:`.robust`, built from the helpers here.

Slot layout.  The analysis matrices act on chi = [x, x(t-r), int M x, w, z~] with sizes
(n, n, n rho, q, k); the synthesis matrices prepend the slot of x'(t) (size n), as in (22).
The supply rate enters through its "z~ slot" (see :func:`supply_slot`): for an L2 gain
with gamma linear (J1 = gamma I, J3 = -gamma I), z~ = z and the slot carries -gamma I; for a
fixed supply with J1^{-1} = L L^T (rank k) it carries -I_k and the coupling L^T; for
passivity k = 0 and there is no Schur complement at all.

All data are in the basis orthonormal on [-r, 0] (F = I), see :mod:`.data`.
"""

from __future__ import annotations

import numpy as np

from .analysis import functional_block, lyapunov_variables
from .blocks import bmat, dsum, f_kron, kron_eye, sy
from .program import Block, LMIProgram, Var, variable

__all__ = ["supply_slot", "dissipativity_program", "theorem1_program"]


# ----------------------------------------------------------------------------- supply
def supply_slot(supply, m: int, q: int) -> dict:
    """Constant data describing how the supply rate (4) enters the LMIs.

    Returns a dict with ``J2`` (m x q), ``Lz`` (k x m), ``k``, ``gamma_var`` (bool) and,
    for a fixed supply, ``J3`` and ``Dz`` (the z~-slot diagonal block).
    """
    if supply.kind == "l2":
        out = {"J2": np.zeros((m, q)), "Lz": np.eye(m), "k": m,
               "gamma_var": supply.gamma is None}
        if supply.gamma is not None:
            out["J3"] = -supply.gamma * np.eye(q)
            out["Dz"] = -supply.gamma * np.eye(m)
        return out
    J1inv, J2, J3 = supply.matrices(m, q)
    w, V = np.linalg.eigh(0.5 * (J1inv + J1inv.T))
    keep = w > 1e-12 * max(1.0, float(np.max(np.abs(w), initial=0.0)))
    L = V[:, keep] * np.sqrt(w[keep])  # J1inv = L L^T
    k = int(keep.sum())
    return {"J2": np.asarray(J2, float), "Lz": L.T, "k": k, "gamma_var": False,
            "J3": np.asarray(J3, float), "Dz": -np.eye(k)}


def _J3_Dz(v, d, xp):
    if d["gamma_var"]:
        g = v["gamma"]
        return -kron_eye(d["q"], g, xp), -kron_eye(d["k"], g, xp)
    return d["J3"], d["Dz"]


def _diag_terms(first, second, third, v, d, xp):
    """(first) (+) (second) (+) (third) (+) J3 (+) Dz, dropping an empty z~ slot."""
    J3, Dz = _J3_Dz(v, d, xp)
    parts = [first, second, third, J3]
    if d["k"]:
        parts.append(Dz)
    return dsum(parts, xp)


def zcols(d):
    return d["k"]


# ----------------------------------------------------------------------------- (33)
def psi_matrix(v, d, xp):
    """Psi of (33) on [x, x(t-r), int, w, z~] for a given (closed-loop) system.

    Psi = Sy([[P, Q], [0, 0], [Q^T, R], [0, 0], [0, 0]] [[A1, A2, A3, B2, 0],
                                                         [M(0), -M(-r), -Mhat, 0, 0]])
          + (S + rU) (+) (-S) (+) (-F (x) U) (+) J3 (+) Dz
          + Sy([0; 0; 0; J2^T; Lz] [C1, C2, C3, D2, 0])
    """
    n, rho, q, m, k = d["n"], d["rho"], d["q"], d["m"], zcols(d)
    P, Q, R, S, U = v["P"], v["Q"], v["R"], v["S"], v["U"]
    Z = np.zeros
    left_rows = [[P, Q], [Z((n, n)), Z((n, n * rho))], [xp.transpose(Q), R],
                 [Z((q, n)), Z((q, n * rho))]]
    if k:
        left_rows.append([Z((k, n)), Z((k, n * rho))])
    left = bmat(left_rows, xp)
    right = bmat([[d["A1"], d["A2"], d["A3"], d["B2"], Z((n, k))],
                  [d["M0"], -d["Mr"], -d["Mhat"], Z((n * rho, q)), Z((n * rho, k))]], xp)
    crow = bmat([[d["C1"], d["C2"], d["C3"], d["D2"], Z((m, k))]], xp)
    gout = np.vstack([Z((2 * n + n * rho, m)), d["J2"].T] + ([d["Lz"]] if k else []))
    diag = _diag_terms(S + d["r"] * U, -S, -f_kron(d, U, xp), v, d, xp)
    return sy(left @ right, xp) + diag + sy(gout @ crow, xp)


def gamma_vars(slot):
    return (Var("gamma", (1, 1), True),) if slot["gamma_var"] else ()


def _gamma_cost(v, d, xp):
    return xp.trace(v["gamma"])


def regular_cost(v, d, xp):
    return xp.trace(functional_block(v, d, xp)) + xp.trace(v["S"]) + xp.trace(v["U"])


def objective_keywords(slot, margin_bound):
    """LMIProgram keywords: minimise gamma (or a trace, fixed supply), or — with
    ``margin_bound`` — the margin problem max t, every block >= t I, trace <= bound (used to
    certify a fixed gamma with room to spare, see :func:`krasovskii.dissipativity.solve_certified`)."""
    if margin_bound is None:
        return {"objective": "minimize",
                "cost": _gamma_cost if slot["gamma_var"] else regular_cost}
    if slot["gamma_var"]:
        raise ValueError("a margin problem needs a fixed supply rate (gamma given)")
    return {"objective": "margin", "normalization": regular_cost,
            "normalization_bound": float(margin_bound)}


def system_data(system, slot):
    return {"A1": system.A1, "A2": system.A2, "B1": system.B1, "B2": system.B2,
            "C1": system.C1, "C2": system.C2, "D1": system.D1, "D2": system.D2,
            "n": system.n, "rho": system.rho, "m": system.m, "q": system.q, "p": system.p,
            **slot}


def dissipativity_program(system, supply, *, margin_bound=None) -> LMIProgram:
    """Dissipativity analysis of a given system: (33) with (49) (Remark 3).

    For an L2 gain with gamma free, minimises gamma; otherwise a feasibility problem.
    ``system`` is the open loop, or a closed loop from ``DelaySystem.closed_loop(K)``.
    """
    supply.check_dimensions(system.m, system.q)
    slot = supply_slot(supply, system.m, system.q)
    n, rho = system.n, system.rho
    blocks = (Block("functional", functional_block, +1, True, "(49)"),
              Block("S", variable("S"), +1, True, "(49)", static=True),
              Block("U", variable("U"), +1, True, "(49)", static=True),
              Block("dissipation", psi_matrix, -1, True, "(33)"))
    variables = lyapunov_variables(n, rho) + gamma_vars(slot)
    return LMIProgram(name="dissipativity", variables=variables, blocks=blocks,
                      **objective_keywords(slot, margin_bound),
                      constant_data=system_data(system, slot), equations="(33), (49)")


# ----------------------------------------------------------------------------- Theorem 1
def I_tilde(v, d, xp):
    """I~ of (23) (n x total): the slack structure of (41) after the congruence (43).

    Three forms, all sufficient conditions (any fixed I~ = [I, N1, N2, N3, 0, 0] is, since
    the slack of (40) is then W = Xcheck^{-T} I~^T with X invertible):
    * the paper's scalars: N1 = eta1 I, N2 = eta2 I, N3 = row(eps_i I) (data eta1, eta2, eps);
    * fixed matrices N1, N2, N3 (data), e.g. read off an analysis certificate;
    * free slack W1..W4 (variables): the full slack of (40) when X = I, V = K are fixed,
      which by the Projection Lemma is exactly as strong as (33) for that K.
    """
    n, rho, q, k = d["n"], d["rho"], d["q"], zcols(d)
    Z = np.zeros
    tail = [Z((n, q))] + ([Z((n, k))] if k else [])
    if "W1" in v:
        T = xp.transpose
        return bmat([[T(v["W1"]), T(v["W2"]), T(v["W3"]), T(v["W4"])] + tail], xp)
    I = np.eye(n)
    if "N1" in d:
        return np.hstack([I, d["N1"], d["N2"], d["N3"]] + tail)
    eps = np.asarray(d["eps"], float).reshape(1, rho)
    return np.hstack([I, d["eta1"] * I, d["eta2"] * I, np.kron(eps, I)] + tail)


def theta_matrix(v, d, xp):
    """Theta of (22)-(23) on [x', x, x(t-r), int, w, z~]."""
    n, rho, q, m, k = d["n"], d["rho"], d["q"], d["m"], zcols(d)
    X = v["X"] if "X" in v else d["X"]
    V = v["V"] if "V" in v else d["V"]
    Pc, Qc, Rc, Sc, Uc = v["P"], v["Q"], v["R"], v["S"], v["U"]
    Z = np.zeros
    IX = kron_eye(rho, X, xp)
    Itil = I_tilde(v, d, xp)
    Y = bmat([[-X, d["A1"] @ X + d["B1"] @ V, d["A2"] @ X, d["A3"] @ IX, d["B2"], Z((n, k))]], xp)
    # [[0, P~], [P~^T, Phi~]] = Sy(E_x' [0, P~]) + (0 (+) Phi~_rest)
    top = bmat([[Z((n, n)), Pc, Z((n, n)), Qc, Z((n, q)), Z((n, k))]], xp)
    Ex = np.vstack([np.eye(n), Z((2 * n + n * rho + q + k, n))])
    qrows = [[Z((n, n * rho))], [Qc], [Z((n, n * rho))], [Rc], [Z((q, n * rho))]]
    if k:
        qrows.append([Z((k, n * rho))])
    qcol = bmat(qrows, xp)  # rows over [x', x, xd, int, w, z~]
    mrow = bmat([[Z((n * rho, n)), d["M0"], -d["Mr"], -d["Mhat"], Z((n * rho, q)), Z((n * rho, k))]], xp)
    crow = bmat([[Z((m, n)), d["C1"] @ X + d["D1"] @ V, d["C2"] @ X, d["C3"] @ IX, d["D2"], Z((m, k))]], xp)
    gout = np.vstack([Z((3 * n + n * rho, m)), d["J2"].T] + ([d["Lz"]] if k else []))
    diag = _diag_terms(Sc + d["r"] * Uc, -Sc, -f_kron(d, Uc, xp), v, d, xp)
    diag = dsum([Z((n, n)), diag], xp)
    return sy(xp.transpose(Itil) @ Y + Ex @ top + qcol @ mrow + gout @ crow, xp) + diag


def synthesis_variables(n, rho, p, slot):
    """P~, X, V, Q~, R~, S~, U~ of Theorem 1 (and gamma)."""
    return (Var("P", (n, n), True), Var("X", (n, n)), Var("V", (p, n)),
            Var("Q", (n, n * rho)), Var("R", (n * rho, n * rho), True),
            Var("S", (n, n), True), Var("U", (n, n), True)) + gamma_vars(slot)


def synthesis_blocks():
    return (Block("functional", functional_block, +1, True, "(21)"),
            Block("S", variable("S"), +1, True, "(21)", static=True),
            Block("U", variable("U"), +1, True, "(21)", static=True))


def theorem1_program(system, supply, *, margin_bound=None) -> LMIProgram:
    """Theorem 1: (21) and (22); K = V X^{-1}.  Minimises gamma for an L2 gain.

    Data per solve: r, M0, Mr, Mhat, A3, C3 (orthonormal basis), eta1, eta2, eps.
    """
    supply.check_dimensions(system.m, system.q)
    if system.p == 0:
        from .._errors import DimensionError
        raise DimensionError("B1: synthesis needs a control input (B1 has no columns)")
    slot = supply_slot(supply, system.m, system.q)
    blocks = synthesis_blocks() + (Block("theta", theta_matrix, -1, True, "(22)"),)
    return LMIProgram(name="theorem1",
                      variables=synthesis_variables(system.n, system.rho, system.p, slot),
                      blocks=blocks, **objective_keywords(slot, margin_bound),
                      constant_data=system_data(system, slot), equations="(21), (22)")


# ----------------------------------------------------------------------------- (40)
def slack_program(system, supply, *, margin_bound=None) -> LMIProgram:
    """(40) with the full slack W = col(W1, W2, W3, W4) for a fixed gain K (data X = I,
    V = K): by the Projection Lemma (Lemma 2) exactly as strong as (33) for that K.  Its
    solution gives the matrix tuning factors N1, N2, N3 for a redesign with Theorem 1."""
    supply.check_dimensions(system.m, system.q)
    slot = supply_slot(supply, system.m, system.q)
    n, rho = system.n, system.rho
    variables = (lyapunov_variables(n, rho) + gamma_vars(slot)
                 + (Var("W1", (n, n)), Var("W2", (n, n)), Var("W3", (n, n)),
                    Var("W4", (n * rho, n))))
    blocks = (Block("functional", functional_block, +1, True, "(49)"),
              Block("S", variable("S"), +1, True, "(49)", static=True),
              Block("U", variable("U"), +1, True, "(49)", static=True),
              Block("slack theta", theta_matrix, -1, True, "(40)"))
    return LMIProgram(name="slack analysis", variables=variables, blocks=blocks,
                      **objective_keywords(slot, margin_bound),
                      constant_data=system_data(system, slot), equations="(40), (49)")


def tuning_from_slack(values, rho):
    """Matrix tuning factors from a solution of :func:`slack_program`:
    X0 = W1^{-T}, N1 = W2^T X0, N2 = W3^T X0, N3 = W4^T (I (x) X0)."""
    X0 = np.linalg.inv(values["W1"]).T
    return {"N1": values["W2"].T @ X0, "N2": values["W3"].T @ X0,
            "N3": values["W4"].T @ np.kron(np.eye(rho), X0)}
