"""LMIs of a functional with one block per segment of the history (several delays, kernel
segments; issue 17).  Derivation and proofs: docs/pages/several-delays.md.

With the cut points 0 = theta_0 > theta_1 > ... > theta_S of :mod:`.segments` and the
bases f_i of the segments,

    V = xi^T Pbar xi + sum_i int_{theta_i}^{theta_{i-1}} x(t+tau)^T (S_i + (tau - theta_i) U_i) x(t+tau) dtau,
    xi = [x(t); I_1; ...; I_S],   I_i = int_{seg i} (f_i(tau) (x) I) x(t+tau) dtau,
    Pbar = [[P, Q], [Q^T, R]],

(plus int_{t-h}^t w^T W_c w for each delayed disturbance B2_k w(t - h_k), dissipativity).
Slot layout of the derivative matrices:

    chi = [x_0, x_1, ..., x_S, I_1, ..., I_S, (w, w_c..., z~)]      x_i = x(t + theta_i)

and the synthesis matrices prepend the slot of x'(t), as (22) does.  With one segment
(the paper's system) every matrix here is the paper's: (49), (52), (33), Theorem 1 (21)-(23).

Builders are pure (``builder(v, d, xp)``) on the back ends of :mod:`.blocks`, so the
solve and the float64 re-check of the certificate are those of every other program.
"""

from __future__ import annotations

import numpy as np

from .blocks import bmat, dsum, kron_eye, sy
from .program import Block, LMIProgram, Var, variable

__all__ = ["multi_stability_program", "multi_dissipativity_program",
           "multi_synthesis_program", "multi_slack_program", "multi_tuning_from_slack",
           "multi_regular_cost", "multi_paper_itil", "multi_decision_variables"]

EQ_STAB = "(49), (52) per segment (several delays)"
EQ_DISS = "(33), (49) per segment (several delays)"
EQ_SYN = "Theorem 1 (21), (22) per segment (several delays)"
EQ_SLACK = "(40), (49) per segment (several delays)"


# ----------------------------------------------------------------------------- variables
def _shape(sig):
    S, rhos = sig[0], tuple(sig[1])
    return S, rhos


def lyapunov_vars(n: int, sig) -> tuple:
    """P, Q, R and S_i, U_i (i = 1..S) of the functional."""
    S, rhos = _shape(sig)
    nI = n * sum(rhos)
    out = [Var("P", (n, n), True), Var("Q", (n, nI)), Var("R", (nI, nI), True)]
    for i in range(1, S + 1):
        out += [Var(f"S_{i}", (n, n), True), Var(f"U_{i}", (n, n), True)]
    return tuple(out)


def _w_vars(q: int, wcuts) -> tuple:
    return tuple(Var(f"W_{c}", (q, q), True) for c in wcuts)


def _gamma_vars(slot) -> tuple:
    return (Var("gamma", (1, 1), True),) if slot["gamma_var"] else ()


def multi_decision_variables(n: int, sig) -> int:
    """Scalar decision variables of the stability program of shape ``sig``."""
    return int(sum(v.size for v in lyapunov_vars(n, sig)))


# ----------------------------------------------------------------------------- pieces
def functional_block(v, d, xp):
    """[[P, Q], [Q^T, R + (+)_i F_i (x) S_i]] (> 0): (49) per segment."""
    S, rhos = d["S"], d["rhos"]
    FS = dsum([d[f"Fk_{i}"] @ kron_eye(rhos[i - 1], v[f"S_{i}"], xp)
               for i in range(1, S + 1)], xp)
    return bmat([[v["P"], v["Q"]], [xp.transpose(v["Q"]), v["R"] + FS]], xp)


def multi_regular_cost(v, d, xp):
    """trace(functional) + sum_i trace S_i + trace U_i (+ trace W_c): the normalisation of
    margin problems and the cost of fixed-supply problems."""
    out = xp.trace(functional_block(v, d, xp))
    for i in range(1, d["S"] + 1):
        out = out + xp.trace(v[f"S_{i}"]) + xp.trace(v[f"U_{i}"])
    for c in d.get("wcuts", ()):
        out = out + xp.trace(v[f"W_{c}"])
    return out


def _extras(d):
    """Sizes of the slots after the integrals: w, the delayed w's, z~ (dissipativity)."""
    if not d.get("supply", False):
        return []
    k = d["k"]
    return [d["q"]] + [d["q"]] * len(d["wcuts"]) + ([k] if k else [])


def _left(v, d, xp, lead: int):
    """Rows over [(x'), x_0..x_S, I, extras] of Pbar's columns: x_0 -> [P, Q], I -> [Q^T, R]."""
    n, S = d["n"], d["S"]
    nI = n * sum(d["rhos"])
    Z = np.zeros
    rows = ([[Z((lead, n)), Z((lead, nI))]] if lead else []) + [[v["P"], v["Q"]]]
    rows += [[Z((n, n)), Z((n, nI))] for _ in range(S)]
    rows.append([xp.transpose(v["Q"]), v["R"]])
    rows += [[Z((e, n)), Z((e, nI))] for e in _extras(d)]
    return bmat(rows, xp)


def _integral_rows(d, xp, lead: int):
    """d/dt I_i = (f_i(theta_{i-1}) (x) I) x_{i-1} - (f_i(theta_i) (x) I) x_i - (N_i (x) I) I_i,
    as rows (n sum rho) over the slots [(x'), x_0..x_S, I, extras]."""
    n, S, rhos = d["n"], d["S"], d["rhos"]
    Z = np.zeros
    ex = _extras(d)
    rows = []
    for i in range(1, S + 1):
        h = n * rhos[i - 1]
        row = ([Z((h, lead))] if lead else [])
        for c in range(S + 1):
            if c == i - 1:
                row.append(d[f"M0_{i}"])
            elif c == i:
                row.append(-d[f"Mr_{i}"])
            else:
                row.append(Z((h, n)))
        for j in range(1, S + 1):
            row.append(-d[f"Mhat_{i}"] if j == i else Z((h, n * rhos[j - 1])))
        row += [Z((h, e)) for e in ex]
        rows.append(row)
    return bmat(rows, xp)


def _J3_Dz(v, d, xp):
    if d["gamma_var"]:
        g = v["gamma"]
        return -kron_eye(d["q"], g, xp), -kron_eye(d["k"], g, xp)
    return d["J3"], d["Dz"]


def _diagonal(v, d, xp, lead: int):
    """(S_1 + L_1 U_1) (+) (S_{i+1} + L_{i+1} U_{i+1} - S_i) ... (+) (-S_S) (+) (-F_i (x) U_i)
    (+) [J3 + sum_c W_c] (+) (-W_c) ... (+) Dz."""
    S, rhos = d["S"], d["rhos"]
    Sv = [v[f"S_{i}"] for i in range(1, S + 1)]
    Uv = [v[f"U_{i}"] for i in range(1, S + 1)]
    parts = [np.zeros((lead, lead))] if lead else []
    parts.append(Sv[0] + d["L_1"] * Uv[0])
    for i in range(1, S):
        parts.append(Sv[i] + d[f"L_{i + 1}"] * Uv[i] - Sv[i - 1])
    parts.append(-Sv[S - 1])
    for i in range(1, S + 1):
        parts.append(-(d[f"Fk_{i}"] @ kron_eye(rhos[i - 1], Uv[i - 1], xp)))
    if d.get("supply", False):
        J3, Dz = _J3_Dz(v, d, xp)
        for c in d["wcuts"]:
            J3 = J3 + v[f"W_{c}"]
        parts.append(J3)
        parts += [-v[f"W_{c}"] for c in d["wcuts"]]
        if d["k"]:
            parts.append(Dz)
    return dsum(parts, xp)


def _supply_terms(d, xp, crow, lead: int):
    """Sy([0; J2^T; 0; Lz] crow): the cross terms of the supply rate and the z~ slot."""
    n, S = d["n"], d["S"]
    nI = n * sum(d["rhos"])
    m, q, k = d["m"], d["q"], d["k"]
    Z = np.zeros
    parts = [Z((lead + (S + 1) * n + nI, m)), d["J2"].T]
    parts += [Z((q, m)) for _ in d["wcuts"]]
    if k:
        parts.append(d["Lz"])
    gout = np.vstack(parts)
    return sy(gout @ crow, xp)


# ----------------------------------------------------------------------------- analysis
def derivative_block(v, d, xp):
    """Phi (stability) or Psi (dissipativity) on chi: (52) / (33) per segment."""
    n, S = d["n"], d["S"]
    Z = np.zeros
    xrow = [d["A1"]] + [d[f"Ac_{i}"] for i in range(1, S + 1)] \
        + [d[f"A3_{i}"] for i in range(1, S + 1)]
    if d.get("supply", False):
        xrow += [d["B2"]] + [d[f"B2c_{c}"] for c in d["wcuts"]] + ([Z((n, d["k"]))] if d["k"] else [])
    right = bmat([xrow], xp)
    right = bmat([[right], [_integral_rows(d, xp, 0)]], xp)
    out = sy(_left(v, d, xp, 0) @ right, xp) + _diagonal(v, d, xp, 0)
    if d.get("supply", False):
        crow = [d["C1"]] + [d[f"Cc_{i}"] for i in range(1, S + 1)] \
            + [d[f"C3_{i}"] for i in range(1, S + 1)] + [d["D2"]]
        crow += [Z((d["m"], d["q"])) for _ in d["wcuts"]]
        if d["k"]:
            crow.append(Z((d["m"], d["k"])))
        out = out + _supply_terms(d, xp, bmat([crow], xp), 0)
    return out


def _positivity_blocks(S, wcuts=()):
    out = [Block("functional", functional_block, +1, True, "(49)")]
    for i in range(1, S + 1):
        out.append(Block(f"S_{i}", variable(f"S_{i}"), +1, True, "(49)", static=True))
        out.append(Block(f"U_{i}", variable(f"U_{i}"), +1, True, "(49)", static=True))
    for c in wcuts:
        out.append(Block(f"W_{c}", variable(f"W_{c}"), +1, True, "(33)", static=True))
    return tuple(out)


def _parameters(S):
    keys = ["r"]
    for i in range(1, S + 1):
        keys += [f"M0_{i}", f"Mr_{i}", f"Mhat_{i}", f"Fk_{i}", f"A3_{i}", f"C3_{i}", f"L_{i}"]
    return tuple(keys)


def _constants(system, sig, **extra):
    S, rhos = _shape(sig)
    return {"A1": system.A1, "n": system.n, "S": S, "rhos": rhos, **extra}


def multi_stability_program(system, sig) -> LMIProgram:
    """The stability test for data of shape ``sig`` = (S, rhos): (49) and (52) per segment,
    S_i > 0, U_i > 0; the margin problem max t (every block >= t I, trace normalisation)."""
    S, rhos = _shape(sig)
    blocks = _positivity_blocks(S) + (
        Block("derivative", derivative_block, -1, True, "(52)"),)
    return LMIProgram(name="stability (several delays)", variables=lyapunov_vars(system.n, sig),
                      blocks=blocks, objective="margin", normalization=multi_regular_cost,
                      constant_data=_constants(system, sig), equations=EQ_STAB,
                      parameters=_parameters(S), objective_depends_on_data=True)


# ----------------------------------------------------------------------------- supply
def _objective(slot, margin_bound):
    if margin_bound is None:
        return {"objective": "minimize",
                "cost": _gamma_cost if slot["gamma_var"] else multi_regular_cost,
                "normalization": multi_regular_cost}
    if slot["gamma_var"]:
        raise ValueError("a margin problem needs a fixed supply rate (gamma given)")
    return {"objective": "margin", "normalization": multi_regular_cost,
            "normalization_bound": float(margin_bound)}


def _gamma_cost(v, d, xp):
    return xp.trace(v["gamma"])


def _supply_constants(system, slot, wcuts):
    return {"B1": system.B1, "B2": system.B2, "C1": system.C1, "D1": system.D1,
            "D2": system.D2, "m": system.m, "q": system.q, "p": system.p,
            "supply": True, "wcuts": tuple(wcuts), **slot}


def multi_dissipativity_program(system, supply, sig, *, margin_bound=None) -> LMIProgram:
    """Dissipativity of ``system`` (open loop, or a closed loop) for data of shape ``sig``
    = (S, rhos, wcuts): (33) and (49) per segment.  Minimises gamma for an L2 gain."""
    from .dissipative import supply_slot
    supply.check_dimensions(system.m, system.q)
    slot = supply_slot(supply, system.m, system.q)
    S, rhos = _shape(sig)
    wcuts = tuple(sig[2]) if len(sig) > 2 else ()
    blocks = _positivity_blocks(S, wcuts) + (
        Block("dissipation", derivative_block, -1, True, "(33)"),)
    variables = lyapunov_vars(system.n, sig) + _w_vars(system.q, wcuts) + _gamma_vars(slot)
    return LMIProgram(name="dissipativity (several delays)", variables=variables,
                      blocks=blocks, **_objective(slot, margin_bound),
                      constant_data=_constants(system, sig,
                                               **_supply_constants(system, slot, wcuts)),
                      equations=EQ_DISS, parameters=_parameters(S),
                      objective_depends_on_data=True)


# ----------------------------------------------------------------------------- synthesis
def multi_paper_itil(n: int, sig, eta1: float, eta2: float = 0.0, r_cut: int = 0):
    """I~ = [I, eta1 I (x(t)), 0 ... (eta2 I at the cut x(t - r) when ``r_cut`` > 0), 0 ...]
    over [x', x_0..x_S, I_1..I_S]: the paper's scalar tuning factors (eps = 0)."""
    S, rhos = _shape(sig)
    nI = n * sum(rhos)
    I = np.eye(n)
    parts = [I, eta1 * I] + [(eta2 * I if c == r_cut else np.zeros((n, n)))
                             for c in range(1, S + 1)] + [np.zeros((n, nI))]
    return np.hstack(parts)


def _itil(v, d, xp):
    """I~ over all slots: the data ``Itil`` (fixed factors) or the free slack W (variable
    ``Wt``, rows over [x', x_0..x_S, I]), padded with zeros on the supply slots."""
    n = d["n"]
    ex = _extras(d)
    base = xp.transpose(v["Wt"]) if "Wt" in v else d["Itil"]
    if not ex:
        return base
    return bmat([[base] + [np.zeros((n, e)) for e in ex]], xp)


def theta_block(v, d, xp):
    """Theta of (22) per segment on [x', x_0..x_S, I, w, w_c..., z~]; with X = I, V = K and
    the free slack ``Wt`` it is (40)."""
    n, S, rhos = d["n"], d["S"], d["rhos"]
    X = v["X"] if "X" in v else d["X"]
    V = v["V"] if "V" in v else d["V"]
    Z = np.zeros
    ex = _extras(d)
    nI = n * sum(rhos)
    IX = [kron_eye(rhos[i - 1], X, xp) for i in range(1, S + 1)]
    Y = [-X, d["A1"] @ X + d["B1"] @ V]
    Y += [d[f"Ac_{i}"] @ X + d[f"B1c_{i}"] @ V for i in range(1, S + 1)]
    Y += [d[f"A3_{i}"] @ IX[i - 1] for i in range(1, S + 1)]
    if ex:
        Y += [d["B2"]] + [d[f"B2c_{c}"] for c in d["wcuts"]] + ([Z((n, d["k"]))] if d["k"] else [])
    Y = bmat([Y], xp)
    total = n + (S + 1) * n + nI + sum(ex)
    top = bmat([[Z((n, n)), v["P"]] + [Z((n, n)) for _ in range(S)] + [v["Q"]]
                + [Z((n, e)) for e in ex]], xp)
    Ex = np.vstack([np.eye(n), Z((total - n, n))])
    # the I-part of Pbar's columns, over all slots, multiplies the integral rows
    qcolI = bmat([[Z((n, nI))], [v["Q"]]] + [[Z((n, nI))] for _ in range(S)]
                 + [[v["R"]]] + [[Z((e, nI))] for e in ex], xp)
    mrow = _integral_rows(d, xp, n)
    out = sy(xp.transpose(_itil(v, d, xp)) @ Y + Ex @ top + qcolI @ mrow, xp) \
        + _diagonal(v, d, xp, n)
    if ex:
        crow = [Z((d["m"], n)), d["C1"] @ X + d["D1"] @ V]
        crow += [d[f"Cc_{i}"] @ X + d[f"D1c_{i}"] @ V for i in range(1, S + 1)]
        crow += [d[f"C3_{i}"] @ IX[i - 1] for i in range(1, S + 1)] + [d["D2"]]
        crow += [Z((d["m"], d["q"])) for _ in d["wcuts"]]
        if d["k"]:
            crow.append(Z((d["m"], d["k"])))
        out = out + _supply_terms(d, xp, bmat([crow], xp), n)
    return out


def multi_synthesis_program(system, supply, sig, *, margin_bound=None) -> LMIProgram:
    """Theorem 1 per segment: (21) and (22) with K = V X^{-1}; the tuning factors are the
    data ``Itil`` (:func:`multi_paper_itil`, or matrices from :func:`multi_tuning_from_slack`).
    u(t - h_k) = K x(t - h_k) enters as B1_k V at the cut x(t - h_k) (linear in V)."""
    from .dissipative import supply_slot
    supply.check_dimensions(system.m, system.q)
    if system.p == 0:
        from .._errors import DimensionError
        raise DimensionError("B1: synthesis needs a control input (B1 has no columns)")
    slot = supply_slot(supply, system.m, system.q)
    S, rhos = _shape(sig)
    wcuts = tuple(sig[2]) if len(sig) > 2 else ()
    n, p = system.n, system.p
    variables = (Var("P", (n, n), True), Var("X", (n, n)), Var("V", (p, n)),
                 Var("Q", (n, n * sum(rhos))), Var("R", (n * sum(rhos), n * sum(rhos)), True))
    variables += tuple(x for x in lyapunov_vars(n, sig)[3:])
    variables += _w_vars(system.q, wcuts) + _gamma_vars(slot)
    blocks = _positivity_blocks(S, wcuts) + (Block("theta", theta_block, -1, True, "(22)"),)
    return LMIProgram(name="theorem1 (several delays)", variables=variables, blocks=blocks,
                      **_objective(slot, margin_bound),
                      constant_data=_constants(system, sig,
                                               **_supply_constants(system, slot, wcuts)),
                      equations=EQ_SYN, parameters=_parameters(S),
                      objective_depends_on_data=True)


def multi_slack_program(system, supply, sig, *, margin_bound=None) -> LMIProgram:
    """(40) with the full slack W (variable ``Wt``) for a fixed gain (data X = I, V = K):
    by the Projection Lemma exactly as strong as (33) for that K; its W gives matrix tuning
    factors (:func:`multi_tuning_from_slack`)."""
    from .dissipative import supply_slot
    supply.check_dimensions(system.m, system.q)
    slot = supply_slot(supply, system.m, system.q)
    S, rhos = _shape(sig)
    wcuts = tuple(sig[2]) if len(sig) > 2 else ()
    n = system.n
    rows = n + (S + 1) * n + n * sum(rhos)
    variables = lyapunov_vars(n, sig) + _w_vars(system.q, wcuts) + _gamma_vars(slot) \
        + (Var("Wt", (rows, n)),)
    blocks = _positivity_blocks(S, wcuts) + (
        Block("slack theta", theta_block, -1, True, "(40)"),)
    return LMIProgram(name="slack analysis (several delays)", variables=variables,
                      blocks=blocks, **_objective(slot, margin_bound),
                      constant_data=_constants(system, sig,
                                               **_supply_constants(system, slot, wcuts)),
                      equations=EQ_SLACK, parameters=_parameters(S),
                      objective_depends_on_data=True)


def multi_tuning_from_slack(values, n: int, sig):
    """I~ from a solution of :func:`multi_slack_program`: X0 = W_{x'}^{-T}, the block of a
    state slot N = W^T X0, of the integrals N_I = W_I^T (I (x) X0)."""
    S, rhos = _shape(sig)
    W = np.asarray(values["Wt"], float)
    X0 = np.linalg.inv(W[:n]).T
    parts = [np.eye(n)]
    for c in range(S + 1):
        parts.append(W[n + c * n: n + (c + 1) * n].T @ X0)
    WI = W[n + (S + 1) * n:]
    parts.append(WI.T @ np.kron(np.eye(sum(rhos)), X0))
    return np.hstack(parts)
