"""Which tuning factors of Theorem 1 can work: an exact necessary condition on eta1, eta2,
eps (checked before any solve; the proof is in :func:`check_tuning_factors`)."""

from __future__ import annotations

import numpy as np

from .._errors import ValidationError

__all__ = ["check_tuning_factors", "WindowFactors", "factor_data"]


class WindowFactors:
    """The tuning factors eps of a design in the two bases of its window data ``self.wd``
    (:class:`~krasovskii._lmi.data.WindowData`): the user's basis m and the basis the
    LMIs use, m~ = T m, in which eps~ = T^{-T} eps (the term eps^T m = eps~^T m~), zero
    on the functions added by the degree.  Mixed into the designers (state feedback, H2,
    estimator)."""

    def eps_internal(self, eps):
        """eps on the user's basis -> eps~ on the basis used."""
        return np.concatenate([np.linalg.solve(self.wd.T.T, np.asarray(eps, float)),
                               np.zeros(self.wd.added)])

    def eps_user(self, eps_internal):
        """eps~ on the basis used -> eps on the user's basis (the added functions' entries
        dropped)."""
        return self.wd.T.T @ np.asarray(eps_internal, float)[:self.wd.T.shape[0]]


def factor_data(eta1, eta2, eps, rho: int) -> dict:
    """The per-solve data of scalar tuning factors: eta1, eta2 and eps~ padded with zeros
    to the ``rho`` functions of the basis used (None: all zero)."""
    eps = np.zeros(0) if eps is None else np.asarray(eps, float)
    return {"eta1": float(eta1), "eta2": float(eta2),
            "eps": np.concatenate([eps, np.zeros(rho - eps.size)])}


def kernel_integrals(system, r, internal=None):
    """int_{-r}^0 m(tau) dtau in the system's basis, or (``internal``: a Designer) in the
    basis orthonormal on [-r, 0] that the LMIs use."""
    J0 = np.real(np.asarray(system.basis.laplace(0.0, r))).reshape(-1)
    if internal is not None:  # m~ = T m, eps~ = T^{-T} eps: eps~ . J~ = eps . J
        J0 = internal.wd.T @ J0
    return J0


def check_tuning_factors(system, r, eta1, eta2, eps) -> None:
    """Refuse tuning factors for which Theorem 1 (and 2) cannot be feasible.

    Theorem 1 takes eta1, eta2, eps_i in R, and any real values give a valid sufficient
    condition; but some make (22) infeasible for every system.  Take in Theta of (22) the
    vectors whose x'(t) slot is minus eta1 x + eta2 x(t-r) + sum_i eps_i (int M x)_i (and
    w = 0, z = 0): on them Sy(I~^T Y~) vanishes and Theta < 0 reads exactly as (52) for
    the scalar system, applied to each coordinate,

        y'(t) = -eta1 y(t) - eta2 y(t-r) - sum_i eps_i int_{-r}^0 m_i(tau) y(t+tau) dtau,

    with P~, Q~, R~, S~, U~, which satisfy (49) by (21).  So (21)-(22) feasible implies
    that this scalar system is exponentially stable (Remark 3).  Its characteristic
    function f(s) = s + eta1 + eta2 e^{-s r} + sum_i eps_i int m_i(tau) e^{s tau} dtau is
    real and continuous for real s >= 0 and tends to +inf, so f(0) <= 0 gives a real root
    s >= 0: infeasible.  Hence the exact necessary condition, checked here before any
    solve,

        eta1 + eta2 + sum_i eps_i int_{-r}^0 m_i(tau) dtau > 0

    (with the paper's eta2 = eps = 0: eta1 > 0).  Theorem 2 contains Theta of (22) as a
    principal block of (62), so the same holds.  Values that pass may still be infeasible;
    that is a status of the result, not an error.

    Raises
    ------
    ValidationError
        One line naming the factors, the value of the sum and the reason.
    """
    J0 = kernel_integrals(system, r)
    val = float(eta1) + float(eta2) + float(np.dot(np.asarray(eps, float), J0))
    if val > 0:
        return
    plain = float(eta2) == 0 and not np.any(np.asarray(eps) != 0)
    if plain:
        raise ValidationError(
            f"eta1: expected a positive number, got {float(eta1):g}: with eta2 = eps = 0 "
            f"Theorem 1 (22) implies that y' = -eta1 y is stable, so eta1 <= 0 can never be "
            f"feasible")
    raise ValidationError(
        f"eta1, eta2, eps: eta1 + eta2 + sum_i eps_i int_-r^0 m_i = {val:.6g} <= 0 can never "
        f"be feasible: Theorem 1 (22) implies that y' = -eta1 y - eta2 y(t-r) - sum_i eps_i "
        f"int m_i(tau) y(t+tau) dtau is stable, which needs that sum > 0")
