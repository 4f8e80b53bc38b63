"""The numbers an LMI needs at one delay r, in a well-conditioned basis.

The conditions of the paper are invariant under a change of basis m~ = T m (the functional
(20) is the same with Q~ = Q (T^{-1} (x) I), R~ = (T^{-1} (x) I)^T R (T^{-1} (x) I)).  At each
r we therefore write the system in the basis that is orthonormal on [-r, 0] (Remark 12,
taken to its end): F = I up to rounding, and the ill-conditioning of F for nearly dependent
functions on short windows (1, sin 12 tau, cos 12 tau at r = 0.1) never reaches the solver.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import as_positive
from ..system import DelaySystem

__all__ = ["WindowData", "window_data"]


@dataclass(frozen=True, eq=False)
class WindowData:
    """Basis-dependent data of the LMIs at delay r, eqs (8), (19), (23), (27).

    Attributes
    ----------
    r : float
    T : ndarray (rho, rho)
        The change of basis m~ = T m from the user's basis.
    M0, Mr : ndarray (n rho, n)
        M(0) = m~(0) (x) I_n and M(-r) = m~(-r) (x) I_n.
    Mhat : ndarray (n rho, n rho)
        M~ (x) I_n, eq (19).
    F : ndarray (rho, rho)
        The inverse Gram matrix of the basis used (the identity up to rounding).
    A3, C3 : ndarray
        The kernel coefficients in the basis used: A3 (T^{-1} (x) I_n).
    """

    r: float
    T: np.ndarray
    M0: np.ndarray
    Mr: np.ndarray
    Mhat: np.ndarray
    F: np.ndarray
    A3: np.ndarray
    C3: np.ndarray

    def as_dict(self) -> dict:
        return {"r": self.r, "M0": self.M0, "Mr": self.Mr, "Mhat": self.Mhat,
                "A3": self.A3, "C3": self.C3}


def window_data(system: DelaySystem, r: float, *, orthonormalize: bool = True) -> WindowData:
    """Compute the :class:`WindowData` of ``system`` at delay ``r``."""
    r = as_positive(r, "r")
    n, rho = system.n, system.rho
    b = system.basis
    I = np.eye(n)
    mr = b.at_minus_r(r)
    if orthonormalize:
        G0 = b.gram(r)
        L = np.linalg.cholesky(G0)
        Tinv = L
        T = np.linalg.inv(L)
        Mt = T @ b.M @ Tinv
        m0, mr = T @ b.m0, T @ mr
        Tk = Tinv if n == 1 else np.kron(Tinv, I)
        A3, C3 = system.A3 @ Tk, system.C3 @ Tk
        G = T @ G0 @ T.T
    else:
        T = np.eye(rho)
        Mt, m0 = b.M, b.m0
        A3, C3 = system.A3, system.C3
        G = b.gram(r)
    F = np.linalg.inv(G)
    F = 0.5 * (F + F.T)
    kron = (lambda X: np.asarray(X, float)) if n == 1 else (lambda X: np.kron(X, I))  # noqa: E731
    return WindowData(r=r, T=T, M0=kron(m0.reshape(-1, 1)), Mr=kron(mr.reshape(-1, 1)),
                      Mhat=kron(Mt), F=F, A3=A3, C3=C3)
