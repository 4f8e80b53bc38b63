"""The design programs of one system at one delay, compiled once: Theorem 1 (21)-(23) or
Theorem 2 (62)-(65), the slack-free re-analysis (33)+(49) or (67)+(59) of a gain, and the
matrix tuning factors read off the full-slack condition (40).  Used by
:func:`krasovskii._tasks.synthesis.synthesize`."""

from __future__ import annotations

from typing import Optional

import numpy as np

from .._errors import SolverFailure
from .._lmi.augmented import as_degree, augmented_system
from .._lmi.data import window_data
from .._lmi.dissipative import (dissipativity_program, slack_program, theorem1_program,
                              tuning_from_slack)
from .._lmi.robust import (robust_analysis_program, robust_slack_program, theorem2_program,
                         uncertainty_H_rows)
from .._lmi.solve import Solver, SolverStatus
from .._model.supply import SupplyRate
from .._model.system import DelaySystem
from .degree import check_program_size
from .dissipativity import result_from_solution, solve_certified
from .tuning import WindowFactors, factor_data

__all__ = ["Designer", "DesignSolves"]


class DesignSolves:
    """The solves every state-feedback designer makes the same way (mixed into
    :class:`Designer` and :class:`~krasovskii._tasks.multi_designer.MultiDesigner`):
    the design program at given data with the certified back-off, one-off programs, and
    K = V X^{-1}.  Reads ``_design`` (the design Solver), ``_design_factory``,
    ``design_program``, ``supply``, ``_kw``; counts ``solves`` and ``solve_time``."""

    def _solve_design(self, data, certify):
        """The design program at ``data``; None if the solver crashed.  Backs gamma off and
        certifies with a margin (see solve_certified); ``certify=False``: the answer as it
        is (a redesign whose gain is certified by its re-analysis)."""
        try:
            sol = self._design.solve(data)
        except SolverFailure:
            return None
        self.solves += 1
        self.solve_time += sol.solve_time_s
        if certify and not sol.certified:
            _, sol, _ = solve_certified(self._design_factory, self.supply, data,
                                        first=(self.design_program, sol), **self._kw)
            self.solves += 1
        return sol

    @staticmethod
    def gain(sol):
        return sol.values["V"] @ np.linalg.inv(sol.values["X"])

    def _solve_once(self, factory, data):
        """Solve a one-off program ``factory(supply, margin_bound)`` with the certified
        back-off (counted in the cost); (program, solution) or None if the solver crashed."""
        try:
            prog, sol, _ = solve_certified(factory, self.supply, data, **self._kw)
        except SolverFailure:
            return None
        self.solves += 1
        self.solve_time += sol.solve_time_s
        return prog, sol


class Designer(WindowFactors, DesignSolves):
    """The design programs of one system at one delay, compiled once.

    Parameters
    ----------
    system : DelaySystem
        The open loop (needs B1).
    r : float
    supply : SupplyRate, optional
        Default: L2 gain, gamma minimised.
    uncertainty : Uncertainty, optional
        Theorem 2 when given, Theorem 1 otherwise.
    solver : SolverOptions or str, optional
        The solver, its settings and engine
        (:class:`~krasovskii._tasks.options.SolverOptions`).
    degree : int
        Legendre degree of the functional (:mod:`krasovskii._lmi.augmented`): every program
        is built from the augmented system, every datum at that degree.
    multipliers : {"block", "single"}
        Lemma 6 with one multiplier per uncertainty block, or the paper's single one.
    """

    def __init__(self, system: DelaySystem, r: float, *, supply: Optional[SupplyRate] = None,
                 uncertainty=None, solver=None, degree: int = 0, multipliers: str = "block"):
        from .options import SolverOptions
        opts = SolverOptions.parse(solver)
        self.system = system
        self.r = float(r)  # a delay validated by the caller (synthesize, once)
        self.supply = supply or SupplyRate.l2_gain()
        self.uncertainty = uncertainty
        self.degree, self.multipliers = as_degree(degree, allow_auto=False), multipliers
        self.lmi_system = lsys = augmented_system(system, self.degree)
        self.wd = window_data(system, self.r, degree=self.degree)
        self.base = self.wd.as_dict()
        kw = opts.keywords
        self.solver_name = opts.name
        if uncertainty is None:
            self._design_factory = lambda sup, bound: theorem1_program(lsys, sup, margin_bound=bound)
        else:
            self._design_factory = lambda sup, bound: theorem2_program(
                lsys, sup, uncertainty, margin_bound=bound, multipliers=multipliers)
        self.design_program = self._design_factory(self.supply, None)
        check_program_size(self.design_program, self.degree)
        if uncertainty is not None:
            self.base["unc_H"] = uncertainty_H_rows(
                self.design_program.constant_data["unc_blocks"], self.wd.T, system.n,
                added=self.wd.added)
        # not reuse=True: the tuning factors are fixed data that change from solve to solve
        # (a table would be rebuilt every time)
        self._design = Solver(self.design_program, **kw)
        self._kw = kw
        self.solves = 0
        self.solve_time = 0.0

    def design(self, *, eta1=1.0, eta2=0.0, eps=None, N=None, certify=True):
        """Solve the design LMIs; ``eps`` in the orthonormal basis, or matrices ``N``;
        ``certify=False`` skips the back-off solves of an uncertified answer."""
        data = dict(self.base)
        if N is not None:
            data.update(N)
        else:
            data.update(factor_data(eta1, eta2, eps, self.lmi_system.rho))
        return self._solve_design(data, certify)

    def analyze(self, K):
        """Slack-free re-analysis of K: (33)+(49), or (67)+(59) when robust."""
        if self.uncertainty is None:
            cl = self.lmi_system.closed_loop(K)
            factory = lambda sup, b: dissipativity_program(cl, sup, margin_bound=b)  # noqa: E731
            eq = "(33), (49)"
        else:
            factory = lambda sup, b: robust_analysis_program(  # noqa: E731
                self.lmi_system, sup, self.uncertainty, K, margin_bound=b,
                multipliers=self.multipliers)
            eq = "(49), (67), (59)"
        got = self._solve_once(factory, dict(self.base))
        if got is None:
            return None
        prog, sol = got
        return result_from_solution(sol, prog, self.r, self.supply, equations=eq)

    def slack_tuning(self, K):
        """Matrix tuning factors from the full-slack condition (40) at K (with Lemma 6 when
        robust)."""
        if self.uncertainty is None:
            factory = lambda sup, b: slack_program(self.lmi_system, sup, margin_bound=b)  # noqa: E731
        else:
            factory = lambda sup, b: robust_slack_program(  # noqa: E731
                self.lmi_system, sup, self.uncertainty, margin_bound=b,
                multipliers=self.multipliers)
        data = {**self.base, "X": np.eye(self.system.n), "V": np.asarray(K, float)}
        got = self._solve_once(factory, data)
        if got is None:
            return None
        sol = got[1]
        if sol.status not in (SolverStatus.SOLVED, SolverStatus.INACCURATE) or not sol.certified:
            return None
        return tuning_from_slack(sol.values, self.lmi_system.rho)


def certified_gamma(sol):
    if sol is None or sol.status not in (SolverStatus.SOLVED, SolverStatus.INACCURATE) \
            or not sol.certified:
        return None
    if "gamma" in sol.values:
        return float(sol.values["gamma"][0, 0])
    return 0.0
