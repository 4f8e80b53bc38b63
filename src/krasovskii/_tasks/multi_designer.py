"""The design programs of a system with several delays at one r: Theorem 1 with one block
per segment of the history (:func:`~krasovskii._lmi.multi_delay.multi_synthesis_program`),
the re-analysis (33) + (49) per segment of a gain, and the matrix tuning factors of the
full-slack condition (40); with an uncertainty, Theorem 2 per segment, the robust
re-analysis (67) per segment and the robust slack (40) with Lemma 6
(:mod:`~krasovskii._lmi.multi_delay_robust`).  The counterpart of :class:`~krasovskii._tasks.designer.Designer`
with the same interface, used by :func:`krasovskii._tasks.synthesis.synthesize` for such
systems.

Tuning factors.  I~ carries eta1 on x(t) and eta2 on x(t - r) when -r is a cut point of the
history (a delay or window edge equal to r); the paper's eps_i (on the integral of its one
kernel) have no counterpart and must be zero.  The alternation replaces them by matrices on
every slot (:func:`~krasovskii._lmi.multi_delay.multi_tuning_from_slack`).
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from .._errors import ValidationError
from .._lmi.augmented import as_degree
from .._lmi.multi_delay import (EQ_DISS, multi_dissipativity_program, multi_paper_itil,
                                multi_slack_program, multi_synthesis_program,
                                multi_tuning_from_slack)
from .._lmi.multi_delay_robust import (EQ_ROBUST_ANALYSIS, analysis_rows,
                                       multi_robust_analysis_program,
                                       multi_robust_slack_program, multi_theorem2_program,
                                       r_cut_index, robust_model, synthesis_rows)
from .._lmi.segments import segment_data
from .._lmi.solve import Solver, SolverStatus
from .._model.supply import SupplyRate
from .degree import check_program_size
from .designer import DesignSolves
from .dissipativity import result_from_solution

__all__ = ["MultiDesigner"]


class MultiDesigner(DesignSolves):
    """The design programs of one system with several delays at one delay r.

    Parameters
    ----------
    system : DelaySystem
        The open loop (needs B1); input delays B1_k u(t - h_k) allowed.
    r : float
    supply : SupplyRate, optional
        Default: L2 gain, gamma minimised.
    uncertainty : Uncertainty, optional
        Theorem 2 per segment when given (the blocks on A1 ... D2 as on one delay; the
        history is cut at -r too when A2/C2 or A3/C3 carry uncertainty,
        :func:`~krasovskii._lmi.multi_delay_robust.robust_model`), Theorem 1 otherwise.
    solver : SolverOptions or str, optional
    degree : int
    multipliers : {"block", "single"}
        Lemma 6 with one multiplier per uncertainty block, or the paper's single one.
    """

    multi = True

    def __init__(self, system, r: float, *, supply: Optional[SupplyRate] = None,
                 uncertainty=None, solver=None, degree: int = 0, multipliers: str = "block"):
        from .options import SolverOptions
        opts = SolverOptions.parse(solver)
        self.system = system
        self.r = float(r)
        self.supply = supply or SupplyRate.l2_gain()
        self.uncertainty = uncertainty
        self.degree, self.multipliers = as_degree(degree, allow_auto=False), multipliers
        # the model whose history has the uncertainty's slots (the system itself when
        # nominal, or when -r and the kernel on [-r, 0] are already there)
        self.model = model = system if uncertainty is None else \
            robust_model(system, uncertainty, self.r)
        self.sd = segment_data(model, self.r, degree=self.degree)
        self.sig = self.sd.signature(with_w=True)
        self.base = self.sd.as_dict()
        self.r_cut = r_cut_index(self.sd.cuts, self.r)
        kw = opts.keywords
        self.solver_name = opts.name
        if uncertainty is None:
            self._design_factory = lambda sup, bound: multi_synthesis_program(
                model, sup, self.sig, margin_bound=bound)
        else:
            self.base.update(synthesis_rows(uncertainty, self.sd, model, self.r, base=system))
            self._design_factory = lambda sup, bound: multi_theorem2_program(
                model, sup, uncertainty, self.sig, margin_bound=bound,
                multipliers=multipliers)
        self.design_program = self._design_factory(self.supply, None)
        check_program_size(self.design_program, self.degree)
        self._design = Solver(self.design_program, **kw)
        self._kw = kw
        self.solves = 0
        self.solve_time = 0.0

    # the paper's eps_i have no counterpart here (see the module)
    def eps_internal(self, eps):
        eps = np.asarray(eps, float)
        if np.any(eps != 0):
            raise ValidationError("eps: the tuning factors of the paper's kernel integral are "
                                  "not used with several delays; leave them 0 (tune=True "
                                  "finds matrix factors for every segment)")
        return np.zeros(0)

    def eps_user(self, eps_internal):
        return np.zeros(self.system.rho)

    def kernel_integrals(self):
        """No eps: nothing to integrate (see :func:`~.tuning.kernel_integrals`)."""
        return np.zeros(0)

    @property
    def search_dims(self) -> int:
        """The scalar factors a tuning search may vary: eta1, and eta2 when -r is a cut."""
        return 2 if self.r_cut else 1

    def itil(self, eta1, eta2):
        if eta2 and not self.r_cut:
            raise ValidationError(f"eta2: x(t - r) is not a delayed state of this system at "
                                  f"r = {self.r:g} (no delay or window edge at -r); leave it 0")
        return multi_paper_itil(self.system.n, self.sig, float(eta1), float(eta2), self.r_cut)

    def design(self, *, eta1=1.0, eta2=0.0, eps=None, N=None, certify=True):
        """Solve the design LMIs with the scalar factors, or the matrices ``N`` (a dict
        ``{"Itil": ...}`` from :meth:`slack_tuning`)."""
        data = dict(self.base)
        if N is not None:
            data.update(N)
        else:
            if eps is not None:
                self.eps_internal(eps)
            data["Itil"] = self.itil(eta1, eta2)
        return self._solve_design(data, certify)

    def analyze(self, K):
        """Slack-free re-analysis of K: (33) + (49) per segment of the closed loop, whose
        input delays B1_k K act on x(t - h_k); with an uncertainty the robust (67) per
        segment (Lemma 6)."""
        cl = self.model.closed_loop(K)
        sd = segment_data(cl, self.r, degree=self.degree)
        sig = sd.signature(with_w=True)
        unc, mult = self.uncertainty, self.multipliers
        data = sd.as_dict()
        if unc is None:
            def factory(sup, b):
                return multi_dissipativity_program(cl, sup, sig, margin_bound=b)
            eq = EQ_DISS
        else:
            data.update(analysis_rows(unc, sd, self.model, self.r, K, base=self.system))

            def factory(sup, b):
                return multi_robust_analysis_program(cl, sup, unc, sig, margin_bound=b,
                                                     multipliers=mult)
            eq = EQ_ROBUST_ANALYSIS
        got = self._solve_once(factory, data)
        if got is None:
            return None
        prog, sol = got
        return result_from_solution(sol, prog, self.r, self.supply, equations=eq)

    def slack_tuning(self, K):
        """Matrix tuning factors ``{"Itil": ...}`` from the full-slack condition (40) at K
        (with Lemma 6 when robust)."""
        unc, mult = self.uncertainty, self.multipliers

        def factory(sup, b):
            if unc is None:
                return multi_slack_program(self.model, sup, self.sig, margin_bound=b)
            return multi_robust_slack_program(self.model, sup, unc, self.sig,
                                              margin_bound=b, multipliers=mult)
        data = {**self.base, "X": np.eye(self.system.n), "V": np.asarray(K, float)}
        got = self._solve_once(factory, data)
        if got is None:
            return None
        sol = got[1]
        if sol.status not in (SolverStatus.SOLVED, SolverStatus.INACCURATE) or not sol.certified:
            return None
        try:
            return {"Itil": multi_tuning_from_slack(sol.values, self.system.n, self.sig)}
        except np.linalg.LinAlgError:
            return None
