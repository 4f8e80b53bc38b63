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
import numpy as np

from .._display import progress_bar
from .._errors import KrasovskiiError, ValidationError
from .._lmi.augmented import augmented_system
from .._lmi.dissipative import theorem1_program
from .._lmi.robust import theorem2_program
from .._lmi.solve import SolverStatus
from .._model.supply import SupplyRate
from .checks import gain_check, spectral_check
from .attempts import first_design, second_solver_options
from .designer import Designer, certified_gamma
from .multi_designer import MultiDesigner
from .floors import gamma_floor
from .options import DegreePolicy, ProofOptions, SolverOptions, TuningOptions, unpack
from .results import SynthesisResult, Verdict
from .tuning import kernel_integrals, check_tuning_factors

__all__ = ["synthesize", "Designer"]


@with_single_threaded_blas
def synthesize(system, r: float = None, *, uncertainty=None, tune=False, solver=None,
               degree=0, prove=False, check: bool = True, progress: bool = False,
               fallback: bool = True) -> SynthesisResult:
    """Design u = K x by Theorem 1 (nominal) or Theorem 2 (with ``uncertainty``).

    Parameters
    ----------
    system : DelaySystem or Problem
        Open loop with a control input B1, or a
        :class:`~krasovskii._tasks.options.Problem` (a system file's ``.problem``).  The
        supply rate is problem data: default L2 gain, gamma minimised; another supply
        comes with the problem (``kr.Problem(system, supply=kr.SupplyRate.passivity())``).
    r : float, optional
        The delay (validated here, once); default the problem's delay.
    uncertainty : Uncertainty, optional
        Linear-fractional uncertainty (54)-(56): robust design by Theorem 2 (default the
        problem's); for several delays Theorem 2 per segment of the history
        (:mod:`krasovskii._lmi.multi_delay_robust`).
    tune : bool or TuningOptions
        The tuning factors of (23), the search and the Lemma 6 multipliers
        (:class:`~krasovskii._tasks.options.TuningOptions`; ``True``: search from the
        paper's factors, ``False``: one design at them).  Any real factors are a valid
        sufficient condition, but those with eta1 + eta2 + sum_i eps_i int_{-r}^0 m_i <= 0
        (with eta2 = eps = 0: eta1 <= 0) make (22) infeasible for every system and are
        refused with a one-line :class:`~krasovskii._errors.ValidationError` before any
        solve (the proof is in :func:`check_tuning_factors`); the search skips them.  The
        search is Nelder-Mead within ``budget`` SDP solves, then ``rounds`` rounds of
        alternating analysis and redesign (default 3 at degree 0, 6 above it, where the
        larger functional lets the alternation approach the floor).
    solver : SolverOptions or str, optional
        The solver and its settings (:class:`~krasovskii._tasks.options.SolverOptions`).
    degree : DegreePolicy, int or "auto"
        The Legendre degree of every LMI of the design, tuning and alternation
        (:mod:`krasovskii._lmi.augmented`; 0 is the paper's); ``"auto"`` keeps the best
        certified gamma of degrees 0, 1, ... (:func:`.degree.auto_gamma`: until the floor
        of :mod:`.floors` within 0.1 %, no improvement, the policy's ``max_degree`` or
        ``time_budget`` s).
    prove : bool or ProofOptions
        Prove the returned gamma an upper bound on the closed loop's (robust) L2 gain under
        the returned K, at the degree used (``result.proof``, a
        :class:`~krasovskii._proofs.GainProof`; see
        :func:`~krasovskii._tasks.design_proof.prove_design`), on the exact model of the
        :class:`~krasovskii._tasks.options.ProofOptions` or of the problem.
    check : bool
        Compute the closed loop's spectral abscissa and true L2 gain.
    progress : bool
        Show a progress bar of the tuning's SDP solves on a terminal (stderr).
    fallback : bool
        When the first design gives no certified K, try before giving up: the re-analysis
        of its gain, rescaled data, other starts (eta1 = 0.2, 5) and a second solver
        (:mod:`.attempts`); every attempt is recorded in ``result.attempts``.

    Returns
    -------
    SynthesisResult
        An infeasible design is a status (``verdict``), not an exception; ``attempts``
        lists the first design's attempts (one when the first one was certified).
    """
    system, r, supply, uncertainty, literals = unpack(system, r, uncertainty=uncertainty)
    opts, policy = SolverOptions.parse(solver), DegreePolicy.parse(degree)
    proof, tuning = ProofOptions.parse(prove, literals), TuningOptions.parse(tune)
    if proof.prove and uncertainty is not None:  # several delays: robust bounds not proved
        system.require_single_delay("the proofs of robust bounds")
    rho = system.rho
    eps = np.zeros(rho) if tuning.eps is None else np.asarray(tuning.eps, float)
    if eps.shape != (rho,):
        raise ValidationError(f"eps: expected {rho} values (one per basis function), got {eps.size}")
    check_tuning_factors(system, r, tuning.eta1, tuning.eta2, eps)
    job = _Job(system, r, supply, uncertainty, tuning, eps, opts, check, progress, fallback)
    if policy.auto:
        from .degree import synthesize_auto
        res = synthesize_auto(job.design, lambda d: job.designer(system, opts, d),
                              system, supply, uncertainty, policy)
    else:
        res = job.design(policy.degree)
    return _with_proof(res, job, proof) if proof.prove else res


class _Job:
    """One :func:`synthesize` call on validated arguments and option objects: the design
    at a degree (:meth:`design`), and its Designers (:meth:`designer`)."""

    def __init__(self, system, r, supply, uncertainty, tuning, eps, opts, check, progress,
                 fallback):
        self.system, self.r, self.supply, self.uncertainty = system, r, supply, uncertainty
        self.tuning, self.eps, self.opts = tuning, eps, opts
        self.check, self.progress, self.fallback = check, progress, fallback

    def designer(self, system, opts: SolverOptions, degree: int) -> Designer:
        cls = Designer if system.single_delay else MultiDesigner
        return cls(system, self.r, supply=self.supply, uncertainty=self.uncertainty,
                   solver=opts, degree=degree, multipliers=self.tuning.multipliers)

    def design(self, degree: int) -> SynthesisResult:
        return _design(self, degree)


def _design(job: _Job, degree: int) -> SynthesisResult:
    """The design at one degree (the body of :func:`synthesize`)."""
    system, r, supply, uncertainty = job.system, job.r, job.supply, job.uncertainty
    tuning, opts, check, progress = job.tuning, job.opts, job.check, job.progress
    multipliers, tune, tune_budget = tuning.multipliers, tuning.search, tuning.budget
    eta1, eta2, eps = tuning.eta1, tuning.eta2, job.eps
    solver = opts.name
    t0 = time.perf_counter()
    rho = system.rho
    rounds = (3 if degree == 0 else 6) if tuning.rounds is None else tuning.rounds
    eq = "Theorem 1: (21), (22)" if uncertainty is None else "Theorem 2: (21), (62)"
    try:
        des = job.designer(system, opts, degree)
    except (KrasovskiiError, KeyboardInterrupt, SystemExit):
        raise
    except Exception as exc:  # the LMI data cannot be computed (ill-scaled): a status
        sup = supply or SupplyRate.l2_gain()
        if not system.single_delay:
            from .._lmi.multi_delay import multi_synthesis_program
            from .._lmi.multi_delay_robust import multi_theorem2_program
            from .._lmi.segments import reference_signature
            sig = reference_signature(system, degree, with_w=True) or (1, (degree + 1,), ())
            prog = (multi_synthesis_program(system, sup, sig) if uncertainty is None else
                    multi_theorem2_program(system, sup, uncertainty, sig,
                                           multipliers=multipliers))
        else:
            lsys = augmented_system(system, degree)
            prog = (theorem1_program(lsys, sup) if uncertainty is None
                    else theorem2_program(lsys, sup, uncertainty, multipliers=multipliers))
        return SynthesisResult(verdict=Verdict.INCONCLUSIVE, K=None, gamma=None,
                               gamma_design=None, gamma_analysis=None, certified=False,
                               closed_loop_abscissa=None, closed_loop_l2_gain=None,
                               decision_variables=prog.decision_variables, solve_time_s=0.0,
                               wall_time_s=time.perf_counter() - t0, r=r,
                               supply=sup.describe(), robust=uncertainty is not None,
                               solver=solver, message=f"the LMI data at r = {r:g} could not "
                               f"be computed ({type(exc).__name__}: {exc})", equations=eq,
                               degree=degree, degrees_tried=(degree,))
    supply = des.supply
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

    def make_designer(sys_, solver_):
        other = opts if solver_ == solver else SolverOptions(
            solver_, second_solver_options(solver_))
        return job.designer(sys_, other, degree)

    first = first_design(des, eta1=eta1, eta2=eta2, eps_int=eps_int,
                         make_designer=make_designer, gamma_of=certified_gamma,
                         fallback=job.fallback)
    attempts = tuple(first.attempts)
    sol = first.solution
    design_checks = sol.checks if sol is not None else ()
    if first.analysis is not None:  # K certified by its re-analysis, not by the design
        design_checks = first.analysis.checks
    if first.K is None:
        msg = attempts[0]["outcome"] if attempts else "no design"
        if len(attempts) > 1:
            msg += (f"; {len(attempts) - 1} fallback attempt(s) (re-analysis of the gain, "
                    "rescaled data, other starts, a second solver) gave no certified K "
                    "either (see attempts)")
        return SynthesisResult(verdict=Verdict.INFEASIBLE if sol is not None and
                               sol.status == SolverStatus.INFEASIBLE else Verdict.INCONCLUSIVE,
                               K=None, gamma=None, gamma_design=None, gamma_analysis=None,
                               certified=False, closed_loop_abscissa=None,
                               closed_loop_l2_gain=None,
                               decision_variables=des.design_program.decision_variables,
                               solve_time_s=des.solve_time, wall_time_s=time.perf_counter() - t0,
                               r=des.r, supply=supply.describe(), robust=uncertainty is not None,
                               solver=des.solver_name, checks=design_checks, message=msg,
                               equations=eq, degree=des.degree, degrees_tried=(des.degree,),
                               gamma_floor=gamma_floor(system, supply, uncertainty),
                               attempts=attempts, **_first_solve(sol))
    K0 = first.K
    g0 = gamma_design = first.gamma_design
    tuning = {"eta1": eta1, "eta2": eta2, "eps": eps.tolist()}
    first_label = ("design (paper's factors)" if not tune else "design (initial factors)") \
        if first.analysis is None else first.label
    consider(g0, K0, first_label, "design")
    has_gamma = supply.minimizes_gamma

    bar = progress_bar(int(tune_budget) + 2 + 2 * int(rounds),
                       "robust tuning" if uncertainty is not None else "tuning",
                       enabled=progress and tune and has_gamma, unit="solve")
    if tune and has_gamma:
        from scipy.optimize import minimize
        if getattr(des, "multi", False):  # several delays: eta1 (and eta2 on x(t - r))
            x0 = np.array([eta1, eta2][:des.search_dims], dtype=float)
            J0 = des.kernel_integrals()
        else:
            x0 = np.concatenate([[eta1, eta2], eps_int[:rho]])  # the kernel's own functions
            J0 = kernel_integrals(system, des.r, internal=des)
        cache = {}

        def f(x):
            key = tuple(np.round(x, 12))
            e2 = x[1] if x.size > 1 else 0.0
            if key not in cache and not x[0] + e2 + float(np.dot(x[2:], J0)) > 0:
                cache[key] = (np.inf, None)  # cannot work (see check_tuning_factors)
            if key not in cache:
                s_ = des.design(eta1=x[0], eta2=e2, eps=x[2:])
                g = certified_gamma(s_)
                cache[key] = (np.inf if g is None else g, s_)
                bar.update()
            return cache[key][0]

        step = np.full(x0.size, 0.25)
        simplex = np.vstack([x0] + [x0 + np.diag(step)[i] for i in range(x0.size)])
        minimize(f, x0, method="Nelder-Mead",
                 options={"maxfev": int(tune_budget), "initial_simplex": simplex,
                          "xatol": 1e-4, "fatol": 1e-6})
        xb = min(cache, key=lambda k: cache[k][0])
        gb, sb = cache[xb]
        if np.isfinite(gb) and (gamma_design is None or gb < gamma_design):
            gamma_design = gb
            xb = np.asarray(xb)
            tuning.update(eta1=float(xb[0]), eta2=float(xb[1]) if xb.size > 1 else 0.0,
                          eps=des.eps_user(xb[2:]).tolist())
            consider(gb, des.gain(sb), "design (tuned scalar factors)", "design")
        tuning["scalar_search_solves"] = len(cache)

    # re-analysis of every candidate K (the paper's design and the tuned one), then
    # alternating redesign from the best certified one
    gamma_analysis, K_start = None, best[1] if best is not None else K0
    candidates = [(K0, "initial")] + ([(best[1], "tuned")] if best is not None
                                      and best[1] is not K0 else [])
    for Kc, label in candidates:
        a = first.analysis if Kc is K0 and first.analysis is not None else des.analyze(Kc)
        bar.update()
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
            g = certified_gamma(s_)  # None when the solver's point fails the float64 re-check
            consider(g, Kn, f"redesign round {j + 1} (matrix factors)", "design")
            # the gain is a candidate either way: its own certificate is the re-analysis
            a = des.analyze(Kn)
            bar.update(2)
            ga = a.gamma if a is not None and a.certified else None
            consider(ga, Kn, f"re-analysis round {j + 1}", "analysis")
            done += 1
            if ga is None:
                break
            if gamma_analysis is None or ga < gamma_analysis:
                gamma_analysis = ga
            if g is not None:
                gamma_design = g if gamma_design is None else min(gamma_design, g)
            K = Kn
        tuning["rounds"] = done
    bar.close()
    tuning["solves"] = des.solves
    fixed_gamma = supply.gamma if supply.kind == "l2" and not has_gamma else None
    if has_gamma:
        gamma, K, source = best
        # report the design and re-analysis bounds of the returned gain itself
        rec = bounds.get(id(K), {})
        gamma_design, gamma_analysis = rec.get("design"), rec.get("analysis")
    else:  # a fixed L2 bound is certified by the design itself; other supplies have no gamma
        gamma, K, source = fixed_gamma, K0, "design" if first.analysis is None else first.label
    tuning["source"] = source
    tuning["history"] = history

    abscissa = l2 = None
    ok = True
    msg = f"K from {source}"
    if len(attempts) > 1:
        msg += (f"; the first design gave no certified K ({attempts[0]['outcome']}): found at "
                f"attempt {len(attempts)} ({first.label})")
    if check:
        # the independent judges; unknown is never "certified" and never a contradiction
        cl = system.closed_loop(K)
        spec = spectral_check(cl, des.r)
        abscissa = spec.abscissa
        ok = spec.stable
        if not spec.known:
            msg += f"; {spec.describe('closed-loop spectrum')}"
        elif cl.m and cl.q and ok:
            g = gain_check(cl, des.r, spec)
            if not g.known:
                msg += f"; closed-loop L2 gain unknown: {g.reason}"
            else:
                l2 = g.gain
                if gamma is not None and l2 > gamma * (1 + 1e-6):
                    ok = False
                    msg += f"; WARNING: true L2 gain {l2:.6g} exceeds the certified gamma"
        if spec.unstable:
            msg += "; WARNING: closed loop not stable by its characteristic roots"
    res = SynthesisResult(verdict=Verdict.FEASIBLE, K=np.asarray(K), gamma=gamma,
                          gamma_design=gamma_design if has_gamma else fixed_gamma,
                          gamma_analysis=gamma_analysis, certified=bool(ok),
                          closed_loop_abscissa=abscissa, closed_loop_l2_gain=l2,
                          decision_variables=des.design_program.decision_variables,
                          solve_time_s=des.solve_time, wall_time_s=time.perf_counter() - t0,
                          r=des.r, supply=supply.describe(), robust=uncertainty is not None,
                          solver=des.solver_name, tuning=tuning, checks=design_checks,
                          message=msg, equations=eq, degree=des.degree,
                          degrees_tried=(des.degree,), **_first_solve(sol),
                          gamma_floor=gamma_floor(system, supply, uncertainty),
                          attempts=attempts)
    return res


def _first_solve(sol) -> dict:
    """The engine, status word and iterations of the first design solve (for the
    result's :attr:`~.results.SynthesisResult.stats`), empty when there was none."""
    if sol is None:
        return {}
    return {"engine": sol.engine, "solver_status": sol.solver_status,
            "iterations": sol.iterations}


def _with_proof(res, job: _Job, proof: ProofOptions):
    """``res`` with the proof of its gamma (:func:`~.design_proof.prove_design`)."""
    from dataclasses import replace

    from .design_proof import prove_design
    if res.K is None:
        return res
    return replace(res, proof=prove_design(job.system, res.r, res.K, res.gamma,
                                           supply=job.supply, uncertainty=job.uncertainty,
                                           literals=proof.literals, solver=job.opts,
                                           degree=res.degree,
                                           multipliers=job.tuning.multipliers))
