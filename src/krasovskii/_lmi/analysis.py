"""Stability and dissipativity analysis LMIs (eqs 33, 49, 52; Remark 3).

Builders are pure: they describe an :class:`~krasovskii._lmi.program.LMIProgram`;
:mod:`krasovskii.solve` solves it and checks the certificate.
"""

from __future__ import annotations

import numpy as np

from .blocks import bmat, dsum, f_kron, sy
from .program import Block, LMIProgram, Var, variable

__all__ = ["lyapunov_variables", "functional_block", "stability_phi", "stability_program"]


def lyapunov_variables(n: int, rho: int) -> tuple:
    """P, Q, R, S, U of the functional (20)."""
    return (Var("P", (n, n), True), Var("Q", (n, n * rho)),
            Var("R", (n * rho, n * rho), True), Var("S", (n, n), True),
            Var("U", (n, n), True))


def functional_block(v, d, xp):
    """The matrix of (49): [[P, Q], [*, R + F (x) S]] (must be > 0).

    The data are in the basis orthonormal on [-r, 0], where F is the identity up to rounding
    (kept exact in ``d["Fk"]``).
    """
    return bmat([[v["P"], v["Q"]],
                 [xp.transpose(v["Q"]), v["R"] + f_kron(d, v["S"], xp)]], xp)


def stability_phi(v, d, xp):
    """Phi of (52) (printed "> 0"; it must read "< 0", PAPER-NOTES item 1).

    Phi = Sy([[P, Q], [0, 0], [Q^T, R]] [[A1, A2, A3], [M(0), -M(-r), -Mhat]])
          + (S + rU) (+) (-S) (+) (-F (x) U)

    Parameters
    ----------
    v : dict
        Decision variables P, Q, R, S, U (cvxpy variables or float arrays).
    d : dict
        Data: A1, A2, A3, M0, Mr, Mhat, r, n, rho.
    xp : back end (NUMPY, BATCH or CVXPY from :mod:`krasovskii._lmi.blocks`)
    """
    n, rho = d["n"], d["rho"]
    P, Q, R, S, U = v["P"], v["Q"], v["R"], v["S"], v["U"]
    left = bmat([[P, Q], [np.zeros((n, n)), np.zeros((n, n * rho))],
                 [xp.transpose(Q), R]], xp)
    right = bmat([[d["A1"], d["A2"], d["A3"]], [d["M0"], -d["Mr"], -d["Mhat"]]], xp)
    diag = dsum([S + d["r"] * U, -S, -f_kron(d, U, xp)], xp)
    return sy(left @ right, xp) + diag


def normalization_block(v, d, xp):
    return xp.trace(functional_block(v, d, xp)) + xp.trace(v["S"]) + xp.trace(v["U"])


def stability_program(system) -> LMIProgram:
    """The stability test of Remark 3: (49) and (52) with S > 0, U > 0.

    Decision variables P, Q, R, S, U: n(n+1)/2 + n^2 rho + n rho (n rho + 1)/2 + n(n+1)
    of them (12 for Example 4.1).  Solved as a margin problem: maximise t with every block
    >= t I under trace normalisation, so t* > 0 iff the LMIs are feasible.
    """
    n, rho = system.n, system.rho
    blocks = (
        Block("functional", functional_block, +1, True, "(49)"),
        Block("S", variable("S"), +1, True, "(49)", static=True),
        Block("U", variable("U"), +1, True, "(49)", static=True),
        Block("derivative", stability_phi, -1, True, "(52)"),
    )
    return LMIProgram(name="stability", variables=lyapunov_variables(n, rho), blocks=blocks,
                      objective="margin", normalization=normalization_block,
                      constant_data={"A1": system.A1, "A2": system.A2, "n": n, "rho": rho},
                      equations="(49), (52)")
