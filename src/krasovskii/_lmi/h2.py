"""H2 bounds from the Liapunov-Krasovskii functional: analysis and synthesis LMIs.

Derivation and equation numbers: docs/pages/h2.md.  In short, with w = 0 and the
functional v of (20) (one block per segment with several delays),

    v_dot + z^T z <= chi^T (Phi + Cz^T Cz) chi,   Cz = [C1, C2, C3] on chi = [x, x(t-r), int M x]

so (49) with [[Phi, Cz^T], [Cz, -I]] < 0 (H4) gives int_0^T ||z||^2 <= v(x_0) - v(x_T)
<= v(x_0); the impulse w = delta e_j with a zero history starts from x(0) = B2 e_j,
where v = e_j^T B2^T P B2 e_j, so ||G||_2^2 <= trace(B2^T P B2) (H5).  Minimising it is
the epigraph gamma > sum_j b_j^T P b_j (H6), b_j the columns of B2.

Synthesis (H8)-(H10): Theorem 1's Projection Lemma and congruence on (H4) (the slots of
(22) without w) and, since P = X^{-T} P~ X^{-1}, the bound through
[[W, B2^T], [B2, X + X^T - P~]] > 0 (X P~^{-1} X^T >= X + X^T - P~): trace(W) bounds
trace(B2^T P B2) and is linear in (W, X, P~).

Slot layout: analysis [x, x(t-r), int, z~] (sizes n, n, n rho, m); synthesis
[x', x, x(t-r), int, z~]; several delays [x_0 .. x_S, I_1 .. I_S, z~].  All data are in
the basis orthonormal on [-r, 0] (or on each segment), as for every other program.
"""

from __future__ import annotations

import numpy as np

from .analysis import functional_block, lyapunov_variables, stability_phi
from .blocks import bmat, dsum, f_kron, kron_eye, sy
from .dissipative import regular_cost
from .multi_delay import derivative_block, lyapunov_vars, multi_regular_cost
from .multi_delay import functional_block as multi_functional_block
from .program import Block, LMIProgram, Var, variable

__all__ = ["EQ_H2", "EQ_H2_MULTI", "EQ_H2_SYN", "h2_analysis_program", "h2_multi_program",
           "h2_synthesis_program", "h2_slack_program", "h2_bound_squared", "h2_tuning_from_slack"]

EQ_H2 = "(49), (H4), (H6)"
EQ_H2_MULTI = "(49), (H4), (H6) per segment (several delays)"
EQ_H2_SYN = "(21), (H8), (H9)"


def h2_bound_squared(P, B2) -> float:
    """trace(B2^T P B2) in float64 (H5): the certified bound on ||G||_2^2 of a solution
    whose blocks re-checked."""
    P = np.asarray(P, float)
    B2 = np.asarray(B2, float)
    return float(np.sum(B2 * (0.5 * (P + P.T) @ B2)))


def _columns_quadratic(P, B2):
    """sum_j b_j^T P b_j as a 1 x 1 matrix (a product of matrices in every back end)."""
    B2 = np.asarray(B2, float)
    out = None
    for j in range(B2.shape[1]):
        b = B2[:, j:j + 1]
        t = b.T @ P @ b
        out = t if out is None else out + t
    return out


def _bound_level(v, d):
    return v["gamma"] if "gamma" in v else np.array([[d["h2_level"]]])


def bound_block(v, d, xp):
    """(H6): gamma - sum_j b_j^T P b_j > 0 (gamma the variable, or the data ``h2_level``)."""
    return _bound_level(v, d) - _columns_quadratic(v["P"], d["B2"])


def _gamma_cost(v, d, xp):
    return xp.trace(v["gamma"])


def _objective(margin_bound, normalization):
    if margin_bound is None:
        return {"objective": "minimize", "cost": _gamma_cost}
    return {"objective": "margin", "normalization": normalization,
            "normalization_bound": float(margin_bound)}


def _check_channel(system):
    from .._errors import DimensionError
    if system.q == 0 or system.m == 0:
        raise DimensionError("B2, C1: the H2 bound needs a disturbance w (B2) and an output "
                             "z (C1)")


# ----------------------------------------------------------------------------- analysis
def h2_derivative(v, d, xp):
    """(H4): [[Phi, Cz^T], [Cz, -I_m]] (< 0), Phi of (52), Cz = [C1, C2, C3]."""
    m = d["m"]
    phi = stability_phi(v, d, xp)
    cz = bmat([[d["C1"], d["C2"], d["C3"]]], xp)
    return bmat([[phi, xp.transpose(cz)], [cz, -np.eye(m)]], xp)


def h2_analysis_program(system, *, level=None, margin_bound=None) -> LMIProgram:
    """The H2 bound of a given system (open loop or ``closed_loop(K)``): (49), (H4) and
    the epigraph (H6); minimises gamma >= trace(B2^T P B2), or, with ``margin_bound``, the
    margin problem max t (every block >= t I) at the fixed level ``d["h2_level"]`` with
    the normalisation of (49) bounded by ``margin_bound``."""
    _check_channel(system)
    n, rho = system.n, system.rho
    variables = lyapunov_variables(n, rho)
    if margin_bound is None:
        variables += (Var("gamma", (1, 1), True),)
    blocks = (Block("functional", functional_block, +1, True, "(49)"),
              Block("S", variable("S"), +1, True, "(49)", static=True),
              Block("U", variable("U"), +1, True, "(49)", static=True),
              Block("h2 derivative", h2_derivative, -1, True, "(H4)"),
              Block("h2 bound", bound_block, +1, True, "(H6)"))
    const = {"A1": system.A1, "A2": system.A2, "B2": system.B2, "C1": system.C1,
             "C2": system.C2, "n": n, "rho": rho, "m": system.m}
    if level is not None:
        const["h2_level"] = float(level)
    return LMIProgram(name="h2 bound", variables=variables, blocks=blocks,
                      **_objective(margin_bound, regular_cost), constant_data=const,
                      equations=EQ_H2)


# ----------------------------------------------------------------------------- several delays
def h2_multi_derivative(v, d, xp):
    """(H4) per segment: [[Phi, Cz^T], [Cz, -I]], Cz = [C1, C_1..C_S, C3_1..C3_S] on
    [x_0, x_1..x_S, I_1..I_S]."""
    S = d["S"]
    phi = derivative_block(v, d, xp)
    cz = bmat([[d["C1"]] + [d[f"Cc_{i}"] for i in range(1, S + 1)]
               + [d[f"C3_{i}"] for i in range(1, S + 1)]], xp)
    return bmat([[phi, xp.transpose(cz)], [cz, -np.eye(d["m"])]], xp)


def _multi_parameters(S):
    keys = ["r"]
    for i in range(1, S + 1):
        keys += [f"M0_{i}", f"Mr_{i}", f"Mhat_{i}", f"Fk_{i}", f"A3_{i}", f"C3_{i}", f"L_{i}"]
    return tuple(keys)


def h2_multi_program(system, sig, *, level=None, margin_bound=None) -> LMIProgram:
    """:func:`h2_analysis_program` for the functional with one block per segment
    (several delays, kernel segments; :mod:`.multi_delay`), data of shape ``sig`` =
    (S, rhos).  The disturbance must enter undelayed (checked by the caller)."""
    _check_channel(system)
    S, rhos = sig[0], tuple(sig[1])
    n = system.n
    variables = lyapunov_vars(n, (S, rhos))
    if margin_bound is None:
        variables += (Var("gamma", (1, 1), True),)
    blocks = [Block("functional", multi_functional_block, +1, True, "(49)")]
    for i in range(1, S + 1):
        blocks.append(Block(f"S_{i}", variable(f"S_{i}"), +1, True, "(49)", static=True))
        blocks.append(Block(f"U_{i}", variable(f"U_{i}"), +1, True, "(49)", static=True))
    blocks += [Block("h2 derivative", h2_multi_derivative, -1, True, "(H4)"),
               Block("h2 bound", bound_block, +1, True, "(H6)")]
    const = {"A1": system.A1, "B2": system.B2, "C1": system.C1, "n": n, "m": system.m,
             "S": S, "rhos": rhos}
    if level is not None:
        const["h2_level"] = float(level)
    return LMIProgram(name="h2 bound (several delays)", variables=variables,
                      blocks=tuple(blocks), **_objective(margin_bound, multi_regular_cost),
                      constant_data=const, equations=EQ_H2_MULTI,
                      parameters=_multi_parameters(S), objective_depends_on_data=True)


# ----------------------------------------------------------------------------- synthesis
def h2_itil(v, d, xp):
    """I~ over [x', x, x(t-r), int, z~]: the paper's scalars (eta1, eta2, eps), fixed
    matrices N1, N2, N3, or the free slack W1..W4 of (40) (as
    :func:`~krasovskii._lmi.dissipative.I_tilde`, without the w slot)."""
    n, rho, m = d["n"], d["rho"], d["m"]
    if "W1" in v:
        T = xp.transpose
        return bmat([[T(v["W1"]), T(v["W2"]), T(v["W3"]), T(v["W4"]), np.zeros((n, m))]], xp)
    I = np.eye(n)
    if "N1" in d:
        return np.hstack([I, d["N1"], d["N2"], d["N3"], np.zeros((n, m))])
    eps = np.asarray(d["eps"], float).reshape(1, rho)
    return np.hstack([I, d["eta1"] * I, d["eta2"] * I, np.kron(eps, I), np.zeros((n, m))])


def h2_theta(v, d, xp):
    """(H8): Theta of (22) on [x', x, x(t-r), int, z~] with J1 = I and no w slot."""
    n, rho, m = d["n"], d["rho"], d["m"]
    X = v["X"] if "X" in v else d["X"]
    V = v["V"] if "V" in v else d["V"]
    Pc, Qc, Rc, Sc, Uc = v["P"], v["Q"], v["R"], v["S"], v["U"]
    Z = np.zeros
    IX = kron_eye(rho, X, xp)
    Y = bmat([[-X, d["A1"] @ X + d["B1"] @ V, d["A2"] @ X, d["A3"] @ IX, Z((n, m))]], xp)
    top = bmat([[Z((n, n)), Pc, Z((n, n)), Qc, Z((n, m))]], xp)
    Ex = np.vstack([np.eye(n), Z((2 * n + n * rho + m, n))])
    qcol = bmat([[Z((n, n * rho))], [Qc], [Z((n, n * rho))], [Rc], [Z((m, n * rho))]], xp)
    mrow = bmat([[Z((n * rho, n)), d["M0"], -d["Mr"], -d["Mhat"], Z((n * rho, m))]], xp)
    crow = bmat([[Z((m, n)), d["C1"] @ X + d["D1"] @ V, d["C2"] @ X, d["C3"] @ IX,
                  Z((m, m))]], xp)
    Ez = np.vstack([Z((3 * n + n * rho, m)), np.eye(m)])
    diag = dsum([Z((n, n)), Sc + d["r"] * Uc, -Sc, -f_kron(d, Uc, xp), -np.eye(m)], xp)
    return sy(xp.transpose(h2_itil(v, d, xp)) @ Y + Ex @ top + qcol @ mrow + Ez @ crow,
              xp) + diag


def synthesis_bound_block(v, d, xp):
    """(H9): [[W, B2^T], [B2, X L^T + L X^T - L P~ L^T]] > 0 with L = ``d["L"]`` (default
    I), so that trace(W) > trace(B2^T P B2): X P~^{-1} X^T >= X L^T + L X^T - L P~ L^T for
    every L, with equality at L = X P~^{-1} (the convex-concave rounds of the design)."""
    X, B2 = v["X"], np.asarray(d["B2"], float)
    L = d.get("L")
    if L is None:
        inner = X + xp.transpose(X) - v["P"]
    else:
        inner = X @ L.T + L @ xp.transpose(X) - L @ v["P"] @ L.T
    return bmat([[v["W"], B2.T], [B2, inner]], xp)


def synthesis_level_block(v, d, xp):
    """trace(W) below the level (the margin form of the objective of (H9))."""
    q = d["q"]
    out = None
    for j in range(q):
        e = np.zeros((q, 1))
        e[j, 0] = 1.0
        t = e.T @ v["W"] @ e
        out = t if out is None else out + t
    return np.array([[d["h2_level"]]]) - out


def _trace_W(v, d, xp):
    return xp.trace(v["W"])


def h2_synthesis_program(system, *, level=None, margin_bound=None,
                         bound: bool = True) -> LMIProgram:
    """H2 state feedback (Theorem 1's change of variables): (21), (H8), (H9); K = V X^{-1}.

    Minimises trace(W); with ``margin_bound``, the margin problem at trace(W) < ``level``;
    with ``bound=False``, the margin problem of (21), (H8) alone (a stabilising start for
    the convex-concave rounds, data ``L``).  The tuning factors are data (as in (23)):
    ``eta1``, ``eta2``, ``eps``, or matrices ``N1``, ``N2``, ``N3``."""
    _check_channel(system)
    if system.p == 0:
        from .._errors import DimensionError
        raise DimensionError("B1: synthesis needs a control input (B1 has no columns)")
    n, rho, p, q = system.n, system.rho, system.p, system.q
    variables = (Var("P", (n, n), True), Var("X", (n, n)), Var("V", (p, n)),
                 Var("Q", (n, n * rho)), Var("R", (n * rho, n * rho), True),
                 Var("S", (n, n), True), Var("U", (n, n), True))
    blocks = [Block("functional", functional_block, +1, True, "(21)"),
              Block("S", variable("S"), +1, True, "(21)", static=True),
              Block("U", variable("U"), +1, True, "(21)", static=True),
              Block("theta", h2_theta, -1, True, "(H8)")]
    const = {"A1": system.A1, "A2": system.A2, "B1": system.B1, "B2": system.B2,
             "C1": system.C1, "C2": system.C2, "D1": system.D1, "n": n, "rho": rho,
             "m": system.m, "p": p, "q": q}
    if not bound:
        return LMIProgram(name="h2 synthesis start", variables=variables,
                          blocks=tuple(blocks), objective="margin",
                          normalization=regular_cost, constant_data=const,
                          equations="(21), (H8)")
    variables += (Var("W", (q, q), True),)
    blocks.append(Block("h2 bound", synthesis_bound_block, +1, True, "(H9)"))
    if margin_bound is None:
        obj = {"objective": "minimize", "cost": _trace_W}
    else:
        const["h2_level"] = float(level)
        blocks.append(Block("h2 level", synthesis_level_block, +1, True, "(H9)"))
        obj = {"objective": "margin", "normalization": synthesis_cost,
               "normalization_bound": float(margin_bound)}
    return LMIProgram(name="h2 synthesis", variables=variables, blocks=tuple(blocks), **obj,
                      constant_data=const, equations=EQ_H2_SYN)


def synthesis_cost(v, d, xp):
    """The normalisation of the design's margin problems: that of (21) plus trace(W)."""
    return regular_cost(v, d, xp) + xp.trace(v["W"])


def h2_slack_program(system, *, level=None, margin_bound=None) -> LMIProgram:
    """(H8) with the full slack W1..W4 for a fixed gain (data X = I, V = K) and the
    analysis bound (H6) on P (exact when X = I): by the Projection Lemma as strong as
    (H4) for that K; its slack gives matrix tuning factors (:func:`h2_tuning_from_slack`)."""
    _check_channel(system)
    n, rho = system.n, system.rho
    variables = lyapunov_variables(n, rho) + (
        Var("W1", (n, n)), Var("W2", (n, n)), Var("W3", (n, n)), Var("W4", (n * rho, n)))
    if margin_bound is None:
        variables += (Var("gamma", (1, 1), True),)
    blocks = (Block("functional", functional_block, +1, True, "(49)"),
              Block("S", variable("S"), +1, True, "(49)", static=True),
              Block("U", variable("U"), +1, True, "(49)", static=True),
              Block("slack theta", h2_theta, -1, True, "(H8), (40)"),
              Block("h2 bound", bound_block, +1, True, "(H6)"))
    const = {"A1": system.A1, "A2": system.A2, "B1": system.B1, "B2": system.B2,
             "C1": system.C1, "C2": system.C2, "D1": system.D1, "n": n, "rho": rho,
             "m": system.m, "p": system.p, "q": system.q}
    if level is not None:
        const["h2_level"] = float(level)
    return LMIProgram(name="h2 slack analysis", variables=variables, blocks=blocks,
                      **_objective(margin_bound, regular_cost), constant_data=const,
                      equations="(49), (H8) with the slack of (40), (H6)")


def h2_tuning_from_slack(values, rho):
    """Matrix tuning factors from :func:`h2_slack_program`: X0 = W1^{-T}, N1 = W2^T X0,
    N2 = W3^T X0, N3 = W4^T (I (x) X0)."""
    X0 = np.linalg.inv(values["W1"]).T
    return {"N1": values["W2"].T @ X0, "N2": values["W3"].T @ X0,
            "N3": values["W4"].T @ np.kron(np.eye(rho), X0)}
