"""The numbers an LMI needs at one delay r, in a well-conditioned basis.

The conditions of the paper are invariant under a change of basis m~ = T m (the functional
(20) is the same with Q~ = Q (T^{-1} (x) I), R~ = (T^{-1} (x) I)^T R (T^{-1} (x) I)).  At each
r we therefore write the system in the basis that is orthonormal on [-r, 0] (Remark 12,
taken to its end): F = I up to rounding, and the ill-conditioning of F for nearly dependent
functions on short windows (1, sin 12 tau, cos 12 tau at r = 0.1) never reaches the solver.
F itself is still passed to the builders (``Fk``), computed exactly for the rounded basis,
so no certificate rests on F = I.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._threads import mpmath_workdps
from .. import _limits as limits
from .._validate import as_positive
from .._model.system import DelaySystem
from .augmented import added_functions, augmented_window_data

__all__ = ["WindowData", "window_data", "user_window"]


@dataclass(frozen=True, eq=False)
class WindowData:
    """Basis-dependent data of the LMIs at delay r, eqs (8), (19), (23), (27).

    Attributes
    ----------
    r : float
    T : ndarray (rho, rho)
        The change of basis m~ = T m from the user's basis (for ``degree`` >= 1: of the
        first rho functions of the basis used, which are m~; the ``added`` others carry
        zero kernel coefficients).
    M0, Mr : ndarray (n rho, n)
        M(0) = m~(0) (x) I_n and M(-r) = m~(-r) (x) I_n.
    Mhat : ndarray (n rho, n rho)
        M~ (x) I_n, eq (19).
    F : ndarray (rho, rho)
        The inverse Gram matrix of the basis used (the identity up to rounding).
    A3, C3 : ndarray
        The kernel coefficients in the basis used: A3 (T^{-1} (x) I_n).
    Fk : ndarray (n rho, n rho)
        F (x) I_n, used by the builders as F (x) X = Fk (I_rho (x) X).
    """

    r: float
    T: np.ndarray
    M0: np.ndarray
    Mr: np.ndarray
    Mhat: np.ndarray
    F: np.ndarray
    A3: np.ndarray
    C3: np.ndarray
    Fk: np.ndarray
    #: the Legendre degree of the augmentation (0: the kernel's own basis, the paper's)
    degree: int = 0
    #: functions added to the kernel basis m (the constant if absent, l_{k+1} ... l_d)
    added: int = 0

    def as_dict(self) -> dict:
        return {"r": self.r, "M0": self.M0, "Mr": self.Mr, "Mhat": self.Mhat,
                "A3": self.A3, "C3": self.C3, "Fk": self.Fk}


def window_data(system: DelaySystem, r: float, *, degree: int = 0) -> WindowData:
    """Compute the :class:`WindowData` of ``system`` at delay ``r``.

    Always in the basis orthonormal on [-r, 0]: the LMI builders rely on F = I (there is
    deliberately no option to keep the user's basis, which would need F in every block).

    Parameters
    ----------
    degree : int
        0 (default): the kernel's own basis m(tau), as in the paper.  d >= 1: the basis
        [m; 1 if absent; l_1 ... l_d] (Legendre polynomials on [-r, 0], zero kernel
        coefficients), see :mod:`krasovskii._lmi.augmented`; build the programs from
        :func:`~krasovskii._lmi.augmented.augmented_system` of the same degree.
    """
    if hasattr(system, "require_single_delay"):
        system.require_single_delay("the LMIs")
    r = as_positive(r, "r")
    limits.check("delay", r, "r")
    base = user_window(system, r)
    if degree and added_functions(system.basis, degree):
        return WindowData(r=r, **augmented_window_data(system, r, degree, base))
    T, Mt, m0, mr, A3, C3, F, _ = base
    n = system.n
    if n == 1:
        kron = lambda X: np.asarray(X, float)  # noqa: E731
    else:
        I = np.eye(n)
        kron = lambda X: np.kron(X, I)  # noqa: E731
    return WindowData(r=r, T=T, M0=kron(m0.reshape(-1, 1)), Mr=kron(mr.reshape(-1, 1)),
                      Mhat=kron(Mt), F=F, A3=A3, C3=C3, Fk=kron(F), degree=int(degree))


def user_window(system: DelaySystem, r: float):
    """The kernel basis m of ``system`` orthonormalised on [-r, 0], at the level of rho.

    Returns
    -------
    (T, Mt, m0, mr, A3, C3, F, G)
        m~ = T m; M~ = T M T^{-1}; m~(0), m~(-r); A3 (T^{-1} (x) I), C3 (T^{-1} (x) I);
        F, the exact inverse Gram matrix of m~ (identity up to rounding), and G, the Gram
        matrix of m~ (None when computed in extended precision, then G = F^{-1}).
    """
    n = system.n
    b = system.basis
    mr = b.at_minus_r(r)
    G0 = b.gram(r)
    cond = b.gram_condition(r)
    if math.isfinite(cond) and cond <= COND_LIMIT:
        L = np.linalg.cholesky(G0)  # G0 = L L^T; m~ = L^{-1} m is orthonormal on [-r, 0]
        T = np.linalg.inv(L)
        Mt = T @ b.M @ L
        m0, mr = T @ b.m0, T @ mr
        Tk = L if n == 1 else np.kron(L, np.eye(n))
        A3, C3 = system.A3 @ Tk, system.C3 @ Tk
        G = T @ G0 @ T.T
        F = np.linalg.inv(G)
    else:
        T, L, Mt, m0, mr, A3, C3, F = _orthonormal_mp(system, r, cond)
        G = None
    F = 0.5 * (F + F.T)
    return T, Mt, m0, mr, A3, C3, F, G


#: condition number of the Gram matrix above which the basis change is done in extended
#: precision (rounding then leaves T G T^T - I ~ eps cond, far below every margin)
COND_LIMIT = 1e6


def _orthonormal_mp(system, r, cond):
    """The basis change of :func:`window_data` in extended precision.

    T is computed from the Cholesky factor of the accurate Gram matrix and rounded; then
    everything that depends on it (T^{-1}, M~, m~(0), m~(-r), A3 T^{-1}, and the exact
    inverse Gram F of the rounded basis T m) is computed from that rounded T in extended
    precision, so the data describe the same system exactly up to the final rounding.
    """
    import mpmath
    b = system.basis
    n = system.n
    dps = 30 + int(np.ceil(np.log10(cond))) if np.isfinite(cond) else 80
    with mpmath_workdps(dps):  # thread-safe: holds the mpmath lock
        G, mr_mp = b.gram_mp(r, dps=dps)
        Lm = mpmath.cholesky(G)
        T = np.array((Lm ** -1).tolist(), dtype=float)
        Tm = mpmath.matrix(T.tolist())
        Ti = Tm ** -1
        Mt = Tm * mpmath.matrix(b.M.tolist()) * Ti
        m0 = Tm * mpmath.matrix(b.m0.tolist())
        mr = Tm * mr_mp
        F = (Tm * G * Tm.T) ** -1
        def times_Tinv(X):  # X (T^{-1} (x) I_n), accumulated in extended precision
            if X.size == 0:
                return np.array(X, float)
            rows = X.shape[0]
            out = np.zeros_like(X, dtype=float)
            rho = b.rho
            for i in range(rows):
                for col in range(rho * n):
                    k, c = divmod(col, n)  # block k of T^{-1}, column c of I_n
                    acc = mpmath.mpf(0)
                    for j in range(rho):
                        acc += mpmath.mpf(X[i, j * n + c]) * Ti[j, k]
                    out[i, col] = float(acc)
            return out
        A3, C3 = times_Tinv(system.A3), times_Tinv(system.C3)
        tof = lambda X: np.array(X.tolist(), dtype=float)  # noqa: E731
        return (T, tof(Ti), tof(Mt), tof(m0).ravel(), tof(mr).ravel(), A3, C3, tof(F))
