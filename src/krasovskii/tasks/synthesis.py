"""State-feedback synthesis: Theorem 1 (21)-(23), Theorem 2 (62)-(65), tuning factors.

Every design is re-certified: K is re-analysed with the slack-free conditions (33)+(49)
(or the robust analysis (67) for Theorem 2), which are less conservative, and the
reported gamma is the smallest certified one.  The closed loop's spectral abscissa and
true L2 gain sup_w sigma_max(G(iw)) are computed independently of the LMIs.

Tuning beyond the paper (``tune=True``): the paper fixes eta1 = 1, eta2 = eps_i = 0.
1. A derivative-free search (Nelder-Mead) over (eta1, eta2, eps) with the design SDP
   inside, within a budget of SDP solves.
2. Alternating analysis and redesign: the full-slack condition (40) for the current K (as
   strong as (33) by the Projection Lemma; with Lemma 6 applied for robust designs) yields
   matrix tuning factors N1, N2, N3 in place of eta1 I, eta2 I, eps_i I; Theorem 1 (or 2)
   with those (still a sufficient convex condition) gives a new K whose certified gamma
   cannot be worse than the last one's slack bound.
"""

from __future__ import annotations

from .._threads import with_single_threaded_blas

import time
from typing import Optional, Sequence

import numpy as np

from .._validate import as_positive, as_real
from .dissipativity import result_from_solution, solve_certified
from ..errors import SolverFailure, ValidationError
from ..lmi.data import window_data
from ..lmi.dissipative import (dissipativity_program, slack_program, theorem1_program,
                              tuning_from_slack)
from ..lmi.robust import (robust_analysis_program, robust_slack_program, theorem2_program,
                         uncertainty_H_rows)
from .results import SynthesisResult, Verdict
from ..lmi.solve import DEFAULT_SOLVER, Solver, SolverStatus
from ..model.supply import SupplyRate
from ..model.system import DelaySystem

__all__ = ["synthesize", "Designer"]


class Designer:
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
    """

    def __init__(self, system: DelaySystem, r: float, *, supply: Optional[SupplyRate] = None,
                 uncertainty=None, solver: str = DEFAULT_SOLVER, engine: str = "auto",
                 options=None):
        self.system = system
        self.r = as_positive(r, "r")
        self.supply = supply or SupplyRate.l2_gain()
        self.uncertainty = uncertainty
        self.wd = window_data(system, self.r)
        self.base = self.wd.as_dict()
        kw = dict(solver=solver, engine=engine, options=options)
        self.solver_name = (solver or DEFAULT_SOLVER).upper()
        if uncertainty is None:
            self._design_factory = lambda sup, bound: theorem1_program(system, sup, margin_bound=bound)
        else:
            self._design_factory = lambda sup, bound: theorem2_program(system, sup, uncertainty,
                                                                       margin_bound=bound)
        self.design_program = self._design_factory(self.supply, None)
        if uncertainty is not None:
            self.base["unc_H"] = uncertainty_H_rows(
                self.design_program.constant_data["unc_blocks"], self.wd.T, system.n)
        self._design = Solver(self.design_program, **kw)
        self._kw = kw
        self.solves = 0
        self.solve_time = 0.0

    # eps in the user's basis <-> the orthonormal one: eps~ = T^{-T} eps
    def eps_internal(self, eps):
        return np.linalg.solve(self.wd.T.T, np.asarray(eps, float))

    def eps_user(self, eps_internal):
        return self.wd.T.T @ np.asarray(eps_internal, float)

    def design(self, *, eta1=1.0, eta2=0.0, eps=None, N=None):
        """Solve the design LMIs; ``eps`` in the orthonormal basis, or matrices ``N``."""
        data = dict(self.base)
        if N is not None:
            data.update(N)
        else:
            data.update(eta1=float(eta1), eta2=float(eta2),
                        eps=np.zeros(self.system.rho) if eps is None else np.asarray(eps, float))
        try:
            sol = self._design.solve(data)
        except SolverFailure:
            return None
        self.solves += 1
        self.solve_time += sol.solve_time_s
        if not sol.certified:  # back off gamma and certify with a margin (see solve_certified)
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

    def analyze(self, K):
        """Slack-free re-analysis of K: (33)+(49), or (67)+(59) when robust."""
        if self.uncertainty is None:
            cl = self.system.closed_loop(K)
            factory = lambda sup, b: dissipativity_program(cl, sup, margin_bound=b)  # noqa: E731
            eq = "(33), (49)"
        else:
            factory = lambda sup, b: robust_analysis_program(  # noqa: E731
                self.system, sup, self.uncertainty, K, margin_bound=b)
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
            factory = lambda sup, b: slack_program(self.system, sup, margin_bound=b)  # noqa: E731
        else:
            factory = lambda sup, b: robust_slack_program(  # noqa: E731
                self.system, sup, self.uncertainty, margin_bound=b)
        data = {**self.base, "X": np.eye(self.system.n), "V": np.asarray(K, float)}
        got = self._solve_once(factory, data)
        if got is None:
            return None
        sol = got[1]
        if sol.status not in (SolverStatus.SOLVED, SolverStatus.INACCURATE) or not sol.certified:
            return None
        return tuning_from_slack(sol.values, self.system.rho)


def _gamma_of(sol):
    if sol is None or sol.status not in (SolverStatus.SOLVED, SolverStatus.INACCURATE) \
            or not sol.certified:
        return None
    if "gamma" in sol.values:
        return float(sol.values["gamma"][0, 0])
    return 0.0


@with_single_threaded_blas
def synthesize(system: DelaySystem, r: float, *, supply: Optional[SupplyRate] = None,
               uncertainty=None, eta1: Optional[float] = None, eta2: Optional[float] = None,
               eps: Optional[Sequence[float]] = None, tune: bool = False,
               tune_budget: int = 40, rounds: int = 3, solver: str = DEFAULT_SOLVER,
               engine: str = "auto", options=None, check: bool = True,
               prove: bool = False, literals=None) -> SynthesisResult:
    """Design u = K x by Theorem 1 (nominal) or Theorem 2 (with ``uncertainty``).

    Parameters
    ----------
    system : DelaySystem
        Open loop with a control input B1.
    r : float
        The delay.
    supply : SupplyRate, optional
        Default: L2 gain, gamma minimised.
    uncertainty : Uncertainty, optional
        Linear-fractional uncertainty (54)-(56): robust design by Theorem 2.
    eta1, eta2, eps : float, float, sequence of float
        Tuning factors of (23) (defaults 1, 0, 0 as in the paper); ``eps`` in the basis of
        the system (one per basis function).
    tune : bool
        Search the tuning factors (Nelder-Mead within ``tune_budget`` SDP solves), then
        alternate analysis and redesign for ``rounds`` rounds.
    check : bool
        Compute the closed loop's spectral abscissa and true L2 gain.
    prove : bool
        Prove the returned gamma an upper bound on the closed loop's (robust) L2 gain under
        the returned K (``result.proof``, a :class:`~krasovskii.proofs.GainProof`; see
        :func:`~krasovskii.tasks.gain_proof.prove_design`).
    literals : dict or ExactSystem, optional
        The exact model for ``prove`` (``SystemFile.literals``).

    Returns
    -------
    SynthesisResult
        An infeasible design is a status (``verdict``), not an exception.
    """
    t0 = time.perf_counter()
    rho = system.rho
    eta1 = 1.0 if eta1 is None else as_real(eta1, "eta1")
    eta2 = 0.0 if eta2 is None else as_real(eta2, "eta2")
    if eps is None:
        eps = np.zeros(rho)
    eps = np.asarray([as_real(e, "eps") for e in eps], float)
    if eps.shape != (rho,):
        raise ValidationError(f"eps: expected {rho} values (one per basis function), got {eps.size}")
    des = Designer(system, r, supply=supply, uncertainty=uncertainty, solver=solver,
                   engine=engine, options=options)
    supply = des.supply
    eq = "Theorem 1: (21), (22)" if uncertainty is None else "Theorem 2: (21), (62)"
    history = []
    best = None  # (gamma, K, source)

    bounds = {}  # id(K) -> {"design": gamma, "analysis": gamma} of that very gain

    def consider(gamma, K, source, kind):
        nonlocal best
        if gamma is None or K is None:
            return
        history.append({"source": source, "gamma": gamma})
        rec = bounds.setdefault(id(K), {"K": K})
        rec[kind] = min(gamma, rec.get(kind, np.inf))
        if best is None or gamma < best[0] - 1e-12:
            best = (gamma, K, source)

    eps_int = des.eps_internal(eps)
    sol = des.design(eta1=eta1, eta2=eta2, eps=eps_int)
    g0 = _gamma_of(sol)
    design_checks = sol.checks if sol is not None else ()
    if g0 is None:
        if sol is None:
            msg = "the solver crashed on the design LMIs"
        elif sol.status == SolverStatus.INFEASIBLE:
            msg = "design LMIs infeasible"
        elif sol.status in (SolverStatus.SOLVED, SolverStatus.INACCURATE):
            msg = (f"the solver answered ({sol.message}) but the float64 re-check of the design "
                   f"LMIs failed (smallest margin {sol.min_check():.2e}); an interior-point "
                   "solver (CLARABEL) or tighter tolerances may decide it")
        else:
            msg = f"design LMIs not solved ({sol.message})"
        return SynthesisResult(verdict=Verdict.INFEASIBLE if sol is not None and
                               sol.status == SolverStatus.INFEASIBLE else Verdict.INCONCLUSIVE,
                               K=None, gamma=None, gamma_design=None, gamma_analysis=None,
                               certified=False, closed_loop_abscissa=None,
                               closed_loop_l2_gain=None,
                               decision_variables=des.design_program.decision_variables,
                               solve_time_s=des.solve_time, wall_time_s=time.perf_counter() - t0,
                               r=des.r, supply=supply.describe(), robust=uncertainty is not None,
                               solver=des.solver_name, checks=design_checks, message=msg,
                               equations=eq)
    K0 = des.gain(sol)
    gamma_design = g0
    tuning = {"eta1": eta1, "eta2": eta2, "eps": eps.tolist()}
    consider(g0, K0, "design (paper's factors)" if not tune else "design (initial factors)",
             "design")
    has_gamma = supply.minimizes_gamma

    if tune and has_gamma:
        from scipy.optimize import minimize
        x0 = np.concatenate([[eta1, eta2], eps_int])
        cache = {}

        def f(x):
            key = tuple(np.round(x, 12))
            if key not in cache:
                s_ = des.design(eta1=x[0], eta2=x[1], eps=x[2:])
                g = _gamma_of(s_)
                cache[key] = (np.inf if g is None else g, s_)
            return cache[key][0]

        step = np.full(x0.size, 0.25)
        simplex = np.vstack([x0] + [x0 + np.diag(step)[i] for i in range(x0.size)])
        minimize(f, x0, method="Nelder-Mead",
                 options={"maxfev": int(tune_budget), "initial_simplex": simplex,
                          "xatol": 1e-4, "fatol": 1e-6})
        xb = min(cache, key=lambda k: cache[k][0])
        gb, sb = cache[xb]
        if np.isfinite(gb) and gb < gamma_design:
            gamma_design = gb
            xb = np.asarray(xb)
            tuning.update(eta1=float(xb[0]), eta2=float(xb[1]),
                          eps=des.eps_user(xb[2:]).tolist())
            consider(gb, des.gain(sb), "design (tuned scalar factors)", "design")
        tuning["scalar_search_solves"] = len(cache)

    # re-analysis of every candidate K (the paper's design and the tuned one), then
    # alternating redesign from the best certified one
    gamma_analysis, K_start = None, best[1]
    candidates = [(K0, "initial")] + ([(best[1], "tuned")] if best[1] is not K0 else [])
    for Kc, label in candidates:
        a = des.analyze(Kc)
        ga = a.gamma if a is not None and a.certified else None
        if has_gamma and ga is not None:
            consider(ga, Kc, ("re-analysis (33)+(49)" if uncertainty is None
                              else "robust re-analysis (67)") + f" of the {label} design",
                     "analysis")
            if gamma_analysis is None or ga < gamma_analysis:
                gamma_analysis, K_start = ga, Kc
    if tune and has_gamma:
        K = K_start
        done = 0
        for j in range(int(rounds)):
            N = des.slack_tuning(K)
            if N is None:
                break
            s_ = des.design(N=N)
            if s_ is None or not np.all(np.isfinite(s_.values["X"])):
                break
            try:
                Kn = des.gain(s_)
            except np.linalg.LinAlgError:
                break
            g = _gamma_of(s_)  # None when the solver's point fails the float64 re-check
            consider(g, Kn, f"redesign round {j + 1} (matrix factors)", "design")
            # the gain is a candidate either way: its own certificate is the re-analysis
            a = des.analyze(Kn)
            ga = a.gamma if a is not None and a.certified else None
            consider(ga, Kn, f"re-analysis round {j + 1}", "analysis")
            done += 1
            if ga is None:
                break
            if gamma_analysis is None or ga < gamma_analysis:
                gamma_analysis = ga
            if g is not None:
                gamma_design = min(gamma_design, g)
            K = Kn
        tuning["rounds"] = done
    tuning["solves"] = des.solves
    fixed_gamma = supply.gamma if supply.kind == "l2" and not has_gamma else None
    if has_gamma:
        gamma, K, source = best
        # report the design and re-analysis bounds of the returned gain itself
        rec = bounds.get(id(K), {})
        gamma_design, gamma_analysis = rec.get("design"), rec.get("analysis")
    else:  # a fixed L2 bound is certified by the design itself; other supplies have no gamma
        gamma, K, source = fixed_gamma, K0, "design"
    tuning["source"] = source
    tuning["history"] = history

    abscissa = l2 = None
    ok = True
    msg = f"K from {source}"
    if check:
        from ..judges.spectrum import spectral_abscissa
        cl = system.closed_loop(K)
        abscissa = float(spectral_abscissa(cl, des.r))
        ok = abscissa < 0
        if cl.m and cl.q and ok:
            from ..judges.frequency import l2_gain
            l2 = float(l2_gain(cl, des.r).gain)
            if gamma is not None and l2 > gamma * (1 + 1e-6):
                ok = False
                msg += f"; WARNING: true L2 gain {l2:.6g} exceeds the certified gamma"
        if not ok and abscissa >= 0:
            msg += "; WARNING: closed loop not stable by its characteristic roots"
    proof = None
    if prove:
        from .gain_proof import prove_design
        proof = prove_design(system, des.r, K, gamma, supply=supply, uncertainty=uncertainty,
                             literals=literals, solver=solver, engine=engine, options=options)
    return SynthesisResult(verdict=Verdict.FEASIBLE, K=np.asarray(K), gamma=gamma,
                           gamma_design=gamma_design if has_gamma else fixed_gamma,
                           gamma_analysis=gamma_analysis, certified=bool(ok),
                           closed_loop_abscissa=abscissa, closed_loop_l2_gain=l2,
                           decision_variables=des.design_program.decision_variables,
                           solve_time_s=des.solve_time, wall_time_s=time.perf_counter() - t0,
                           r=des.r, supply=supply.describe(), robust=uncertainty is not None,
                           solver=des.solver_name, tuning=tuning, checks=design_checks,
                           message=msg, equations=eq, proof=proof)

