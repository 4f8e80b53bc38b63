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
from .meter import phase, span
from .._lmi.solve import count_solves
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
        ``time_budget`` s).  With ``tune`` the search warm-starts: the first degree is
        designed from the caller's factors with a scalar search of at most
        :data:`AUTO_SCALAR_BUDGET` solves and alternation rounds while each lowers gamma
        by :data:`PAY_REL`; every later degree re-analyses the best certified gain so far
        (the feasible sets are nested, so its bound can only improve) and runs only the
        tools that paid at the degree before (a short scalar search from the factors
        handed on, :data:`AUTO_WARM_BUDGET` solves; alternation rounds from the best
        gain, at most :data:`AUTO_ROUNDS` or ``tune.rounds``).  On Examples 4.2.1 and
        4.2.2 (robust) this takes 45 and 47 SDP solves instead of 195 and ~340, for a
        gamma no worse (``benchmarks/synthesis_search.py``).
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
    job = _Job(system, r, supply, uncertainty, tuning, eps, opts, check, progress, fallback,
               auto=policy.auto and tuning.search)
    if policy.auto:
        from .degree import synthesize_auto
        with span("degree_search"):
            res = synthesize_auto(job.design, job.designer_at, system, supply, uncertainty,
                                  policy)
    else:
        res = job.design(policy.degree)
    if not proof.prove:
        return res
    with phase("proof"):
        return _with_proof(res, job, proof)


#: the scalar search's budget (SDP solves) at the first degree of ``degree="auto"``; the
#: later degrees start from the best gain found so far instead of searching again
AUTO_SCALAR_BUDGET = 12
#: in the ``degree="auto"`` search an alternation round earns the next one only when it
#: lowered the best certified gamma by at least this (relative)
PAY_REL = 1e-4
#: alternation rounds at most, at each later degree of the ``degree="auto"`` search
#: (unless the caller's ``TuningOptions.rounds`` says otherwise)
AUTO_ROUNDS = 2
#: alternation rounds at most at the first degree of ``degree="auto"`` (while they pay)
AUTO_FIRST_ROUNDS = 6
#: the scalar search's budget (SDP solves) at each later degree of ``degree="auto"``,
#: from the factors handed on, and its initial step
AUTO_WARM_BUDGET = 6
AUTO_WARM_STEP = 0.25


class _Warm:
    """What a degree of the ``"auto"`` search hands to the next: the best certified gains
    so far (the best one, and the best re-analysed one when that is another), the best
    gamma and its degree, and the scalar factors of the search."""

    def __init__(self, gains, gamma, degree, factors):
        self.gains, self.gamma, self.degree, self.factors = gains, gamma, degree, factors


class _Job:
    """One :func:`synthesize` call on validated arguments and option objects: the design
    at a degree (:meth:`design`), and its Designers (:meth:`designer`).

    In the ``degree="auto"`` search with tuning (``auto=True``) the first degree is
    designed from the caller's factors with a small scalar search
    (:data:`AUTO_SCALAR_BUDGET`) and at most :data:`AUTO_FIRST_ROUNDS` rounds of
    alternation, each earning the next by lowering gamma by :data:`PAY_REL`.  Every later
    degree starts from the best certified gain so far (:class:`_Warm`): its re-analysis at
    the new degree (the feasible sets are nested, so its bound can only improve), then the
    tools that paid at the last degree that ran them (:attr:`pays`; both at first): a
    scalar search of :data:`AUTO_WARM_BUDGET` solves from the factors handed on (with the
    re-analysis of its gain), and at most :data:`AUTO_ROUNDS` alternation rounds from the
    best gain.  The Designers of the job's own system are built once per degree, the
    judges run once per distinct gain."""

    def __init__(self, system, r, supply, uncertainty, tuning, eps, opts, check, progress,
                 fallback, auto=False):
        self.system, self.r, self.supply, self.uncertainty = system, r, supply, uncertainty
        self.tuning, self.eps, self.opts = tuning, eps, opts
        self.check, self.progress, self.fallback = check, progress, fallback
        self.auto = bool(auto)
        self.warm = None  # _Warm of the best certified degree so far (auto only)
        self.last_candidates = None  # the _Candidates of the last design
        # which tools paid at the last later degree of the auto search that ran them
        self.pays = {"scalar": True, "rounds": True}
        self._designers = {}  # degree -> Designer of (system, opts)
        self._judged = {}  # K bytes -> (SpectralCheck, GainCheck or None)

    def designer(self, system, opts: SolverOptions, degree: int) -> Designer:
        own = system is self.system and opts is self.opts
        if own and degree in self._designers:
            return self._designers[degree]
        cls = Designer if system.single_delay else MultiDesigner
        with phase("setup"):
            des = cls(system, self.r, supply=self.supply, uncertainty=self.uncertainty,
                      solver=opts, degree=degree, multipliers=self.tuning.multipliers)
        if own:
            self._designers[degree] = des
        return des

    def designer_at(self, degree: int) -> Designer:
        return self.designer(self.system, self.opts, degree)

    def design(self, degree: int) -> SynthesisResult:
        self.last_candidates = None
        with count_solves() as counter:
            res = _design(self, degree, counter)
        if self.auto and res.K is not None and res.certified and res.gamma is not None and (
                self.warm is None or res.gamma < self.warm.gamma):
            t = res.tuning or {}
            gains = [np.asarray(res.K)]
            other = (self.last_candidates.best_of("analysis")
                     if self.last_candidates is not None else None)
            if other is not None and not np.array_equal(other[1], res.K):
                gains.append(np.asarray(other[1]))
            self.warm = _Warm(gains, res.gamma, degree,
                              {k: t[k] for k in ("eta1", "eta2", "eps") if k in t})
        return res

    def judges(self, K):
        """The spectral check and (L2, with an output and a disturbance, stable) the true
        gain of the closed loop under K, computed once per gain."""
        key = (np.asarray(K, float).shape, np.asarray(K, float).tobytes())
        if key not in self._judged:
            with phase("judges"):
                cl = self.system.closed_loop(K)
                spec = spectral_check(cl, self.r)
                g = gain_check(cl, self.r, spec) if (spec.known and cl.m and cl.q
                                                     and spec.stable) else None
            self._judged[key] = (spec, g)
        return self._judged[key]


class _Candidates:
    """The certified bounds found for the gains of one design: the history, the best
    (gamma, K, source) and the design and re-analysis bounds of each gain."""

    def __init__(self):
        self.history = []
        self.best = None  # (gamma, K, source)
        self.bounds = {}  # id(K) -> {"K": K, "design": gamma, "analysis": gamma}

    def consider(self, gamma, K, source, kind):
        if gamma is None or K is None:
            return
        self.history.append({"source": source, "gamma": gamma})
        rec = self.bounds.setdefault(id(K), {"K": K})
        rec[kind] = min(gamma, rec.get(kind, np.inf))
        if self.best is None or gamma < self.best[0] - 1e-12:
            self.best = (gamma, K, source)

    def best_of(self, kind):
        """(gamma, K) of the gain with the smallest bound of that kind, or None."""
        recs = [(rec[kind], rec["K"]) for rec in self.bounds.values() if kind in rec]
        return min(recs, key=lambda t: t[0]) if recs else None


def _failed_data(job, degree, exc, t0) -> SynthesisResult:
    """The LMI data cannot be computed (ill-scaled): a status."""
    system, supply, uncertainty = job.system, job.supply, job.uncertainty
    multipliers = job.tuning.multipliers
    eq = "Theorem 1: (21), (22)" if uncertainty is None else "Theorem 2: (21), (62)"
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
                           wall_time_s=time.perf_counter() - t0, r=job.r,
                           supply=sup.describe(), robust=uncertainty is not None,
                           solver=job.opts.name, message=f"the LMI data at r = {job.r:g} "
                           f"could not be computed ({type(exc).__name__}: {exc})",
                           equations=eq, degree=degree, degrees_tried=(degree,))


def _design(job: _Job, degree: int, counter=None) -> SynthesisResult:
    """The design at one degree (the body of :func:`synthesize`); ``counter`` counts its
    solves (``tuning["solves"]``)."""
    t0 = time.perf_counter()
    try:
        des = job.designer_at(degree)
    except (KrasovskiiError, KeyboardInterrupt, SystemExit):
        raise
    except Exception as exc:  # the LMI data cannot be computed (ill-scaled): a status
        return _failed_data(job, degree, exc, t0)
    if job.auto and job.warm is not None:
        return _design_warm(job, des, degree, counter, t0)
    return _design_cold(job, des, degree, counter, t0)


def _design_cold(job: _Job, des, degree: int, counter, t0, factors=None) -> SynthesisResult:
    """The design from the caller's factors: the first design (with its fallbacks), the
    scalar search, the re-analyses and the alternation.  ``factors`` (a later degree of
    the auto search whose handed-on gains failed): start from those, without a search."""
    system, uncertainty = job.system, job.uncertainty
    tuning, opts, progress = job.tuning, job.opts, job.progress
    tune, tune_budget = tuning.search, tuning.budget
    eta1, eta2, eps = tuning.eta1, tuning.eta2, job.eps
    solver = opts.name
    rounds = (3 if degree == 0 else 6) if tuning.rounds is None else tuning.rounds
    pay = None  # a fixed degree: every round, as long as its gain is certified
    if job.auto:  # the first degree of the auto search: a small search, rounds that pay
        tune_budget, pay = min(int(tune_budget), AUTO_SCALAR_BUDGET), PAY_REL
        if tuning.rounds is None:
            rounds = AUTO_FIRST_ROUNDS
    if factors:  # a later degree: the search's factors, rounds that pay, no new search
        eta1, eta2 = factors.get("eta1", eta1), factors.get("eta2", eta2)
        eps = np.asarray(factors.get("eps", eps), float)
        tune_budget = 0
        rounds = AUTO_ROUNDS if tuning.rounds is None else tuning.rounds
    supply = des.supply
    cands = _Candidates()
    consider = cands.consider

    eps_int = des.eps_internal(eps)

    def make_designer(sys_, solver_):
        other = opts if solver_ == solver else SolverOptions(
            solver_, second_solver_options(solver_))
        return job.designer(sys_, other, degree)

    with phase("design"):
        first = first_design(des, eta1=eta1, eta2=eta2, eps_int=eps_int,
                             make_designer=make_designer, gamma_of=certified_gamma,
                             fallback=job.fallback)
    attempts = tuple(first.attempts)
    sol = first.solution
    design_checks = sol.checks if sol is not None else ()
    if first.analysis is not None:  # K certified by its re-analysis, not by the design
        design_checks = first.analysis.checks
    if first.K is None:
        return _no_design(job, des, sol, attempts, design_checks, t0)
    K0 = first.K
    g0 = gamma_design = first.gamma_design
    tuned = {"eta1": eta1, "eta2": eta2, "eps": eps.tolist()}
    first_label = ("design (paper's factors)" if not tune else "design (initial factors)") \
        if first.analysis is None else first.label
    consider(g0, K0, first_label, "design")
    has_gamma = supply.minimizes_gamma

    bar = progress_bar(int(tune_budget) + 2 + 2 * int(rounds),
                       "robust tuning" if uncertainty is not None else "tuning",
                       enabled=progress and tune and has_gamma, unit="solve")
    if tune and has_gamma and tune_budget > 0:
        x0 = _search_start(des, system, eta1, eta2, eps_int)
        with phase("tuning"):
            xb, gb, sb, n_cache = _scalar_search(des, system, x0, tune_budget, bar)
        if np.isfinite(gb) and (gamma_design is None or gb < gamma_design):
            gamma_design = gb
            tuned.update(_factors(des, xb))
            consider(gb, des.gain(sb), "design (tuned scalar factors)", "design")
        tuned["scalar_search_solves"] = n_cache

    # re-analysis of every candidate K (the paper's design and the tuned one), then
    # alternating redesign from the best certified one
    best = cands.best
    gamma_analysis, K_start = None, best[1] if best is not None else K0
    candidates = [(K0, "initial")] + ([(best[1], "tuned")] if best is not None
                                      and best[1] is not K0 else [])
    for Kc, label in candidates:
        if Kc is K0 and first.analysis is not None:
            a = first.analysis
        else:
            with phase("analysis"):
                a = des.analyze(Kc)
        bar.update()
        ga = a.gamma if a is not None and a.certified else None
        if has_gamma and ga is not None:
            consider(ga, Kc, ("re-analysis (33)+(49)" if uncertainty is None
                              else "robust re-analysis (67)") + f" of the {label} design",
                     "analysis")
            if gamma_analysis is None or ga < gamma_analysis:
                gamma_analysis, K_start = ga, Kc
    if tune and has_gamma:
        with phase("tuning"):
            done, gamma_analysis, g_des = _alternate(des, cands, K_start, rounds, bar,
                                                     pay=pay, gamma_analysis=gamma_analysis)
        if g_des is not None:
            gamma_design = g_des if gamma_design is None else min(gamma_design, g_des)
        tuned["rounds"] = done
    bar.close()
    job.last_candidates = cands
    return _finish(job, des, cands, tuned, counter, t0, sol=sol, K0=K0,
                   first_analysis=first.analysis, first_label=first.label,
                   attempts=attempts, design_checks=design_checks)


def _search_start(des, system, eta1, eta2, eps_int):
    """The scalar factors' start of the search: (eta1, eta2, eps in the LMIs' basis on the
    kernel's own functions), or (eta1[, eta2]) with several delays."""
    if getattr(des, "multi", False):  # several delays: eta1 (and eta2 on x(t - r))
        return np.array([eta1, eta2][:des.search_dims], dtype=float)
    return np.concatenate([[eta1, eta2], np.asarray(eps_int, float)[:system.rho]])


def _factors(des, x) -> dict:
    """The user's eta1, eta2, eps of a point of the scalar search."""
    x = np.asarray(x, float)
    return {"eta1": float(x[0]), "eta2": float(x[1]) if x.size > 1 else 0.0,
            "eps": des.eps_user(x[2:]).tolist()}


def _scalar_search(des, system, x0, budget, bar, step=0.25):
    """Nelder-Mead over the scalar factors from ``x0`` within ``budget`` design solves
    (points that cannot work, :func:`~.tuning.check_tuning_factors`, cost none).
    Returns (best point, its certified design gamma or inf, its solution, points tried)."""
    from scipy.optimize import minimize
    J0 = des.kernel_integrals() if getattr(des, "multi", False) else \
        kernel_integrals(system, des.r, internal=des)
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

    x0 = np.asarray(x0, float)
    steps = np.full(x0.size, float(step))
    simplex = np.vstack([x0] + [x0 + np.diag(steps)[i] for i in range(x0.size)])
    minimize(f, x0, method="Nelder-Mead",
             options={"maxfev": int(budget), "initial_simplex": simplex,
                      "xatol": 1e-4, "fatol": 1e-6})
    xb = min(cache, key=lambda k: cache[k][0])
    gb, sb = cache[xb]
    return np.asarray(xb), gb, sb, len(cache)


def _alternate(des, cands, K, rounds, bar, *, pay=None, gamma_analysis=None,
               certify_design=True, label=""):
    """Rounds of alternating analysis and redesign from K: the matrix factors of the
    full-slack condition (40) at K, Theorem 1 (or 2) with them, the re-analysis of the new
    gain.  ``pay`` None: every round while the re-analysis certifies (the fixed-degree
    search); a number: a round earns the next only when it lowered the best certified
    gamma by that much (relative).  ``certify_design`` False: the redesign's own bound is
    taken only when its first answer is certified (no back-off solves: the gain's
    certificate is its re-analysis).  Returns (rounds done, best re-analysis gamma, best
    design gamma of the rounds)."""
    consider = cands.consider
    done, g_des = 0, None
    for j in range(int(rounds)):
        before = cands.best[0] if cands.best is not None else np.inf
        N = des.slack_tuning(K)
        if N is None:
            break
        s_ = des.design(N=N, certify=certify_design)
        if s_ is None or not np.all(np.isfinite(s_.values["X"])):
            break
        try:
            Kn = des.gain(s_)
        except np.linalg.LinAlgError:
            break
        g = certified_gamma(s_)  # None when the solver's point fails the float64 re-check
        consider(g, Kn, f"redesign round {j + 1}{label} (matrix factors)", "design")
        # the gain is a candidate either way: its own certificate is the re-analysis
        with phase("analysis"):
            a = des.analyze(Kn)
        bar.update(2)
        ga = a.gamma if a is not None and a.certified else None
        consider(ga, Kn, f"re-analysis round {j + 1}{label}", "analysis")
        done += 1
        if ga is None:
            break
        if gamma_analysis is None or ga < gamma_analysis:
            gamma_analysis = ga
        if g is not None:
            g_des = g if g_des is None else min(g_des, g)
        K = Kn
        if pay is not None and not cands.best[0] < before * (1 - pay):
            break
    return done, gamma_analysis, g_des


def _design_warm(job: _Job, des, degree: int, counter, t0) -> SynthesisResult:
    """A later degree of the auto search: the best certified gain so far re-analysed at
    this degree (the feasible sets are nested: it can only improve), then the tools that
    paid at the last degree that ran them (:attr:`_Job.pays`): a short scalar search from
    the factors handed on, and alternation rounds from the best gain while they pay (at
    most :data:`AUTO_ROUNDS`).  When no gain handed on is certified here (numerical
    trouble), the design starts from the handed-on factors, without a new search."""
    warm = job.warm
    uncertainty, tuning = job.uncertainty, job.tuning
    cands = _Candidates()
    rounds = AUTO_ROUNDS if tuning.rounds is None else tuning.rounds
    K = a = None
    for Kw in warm.gains:
        with phase("analysis"):
            aw = des.analyze(Kw)
        if aw is not None and aw.certified and aw.gamma is not None:
            K, a = Kw, aw
            break
    if K is None:
        return _design_cold(job, des, degree, counter, t0, factors=warm.factors)
    cands.consider(a.gamma, K, ("re-analysis (33)+(49)" if uncertainty is None else
                                "robust re-analysis (67)") + f" of the degree-{warm.degree} "
                   "gain", "analysis")
    tuned = dict(warm.factors)
    tuned["warm_start"] = {"degree": int(warm.degree), "gamma": float(warm.gamma)}
    bar = progress_bar(int(AUTO_WARM_BUDGET) + 2 * int(rounds), "robust tuning"
                       if uncertainty is not None else "tuning", enabled=job.progress,
                       unit="solve")
    if job.pays["scalar"] and AUTO_WARM_BUDGET > 0 and warm.factors:
        # the search's factors at this degree, and a short search from them
        before = cands.best[0]
        eps_int = des.eps_internal(np.asarray(warm.factors.get("eps", job.eps), float))
        x0 = _search_start(des, job.system, warm.factors.get("eta1", tuning.eta1),
                           warm.factors.get("eta2", tuning.eta2), eps_int)
        with phase("tuning"):
            xb, gb, sb, n_cache = _scalar_search(des, job.system, x0, AUTO_WARM_BUDGET,
                                                 bar, step=AUTO_WARM_STEP)
        tuned["scalar_search_solves"] = n_cache
        if np.isfinite(gb):
            Kd = des.gain(sb)
            cands.consider(gb, Kd, "design (warm scalar factors)", "design")
            with phase("analysis"):
                ad = des.analyze(Kd)
            if ad is not None and ad.certified and ad.gamma is not None:
                cands.consider(ad.gamma, Kd, ("re-analysis (33)+(49)" if uncertainty is None
                                              else "robust re-analysis (67)")
                               + " of the warm scalar design", "analysis")
        job.pays["scalar"] = cands.best[0] < before * (1 - PAY_REL)
        if job.pays["scalar"]:
            tuned.update(_factors(des, xb))
    done = 0
    if job.pays["rounds"]:
        before = cands.best[0]
        with phase("tuning"):
            done, _, _ = _alternate(des, cands, cands.best[1], rounds, bar, pay=PAY_REL,
                                    gamma_analysis=a.gamma, certify_design=False)
        job.pays["rounds"] = cands.best[0] < before * (1 - PAY_REL)
    tuned["rounds"] = done
    bar.close()
    job.last_candidates = cands
    return _finish(job, des, cands, tuned, counter, t0, sol=None, K0=K, first_analysis=a,
                   first_label=f"re-analysis of the degree-{warm.degree} gain", attempts=(),
                   design_checks=a.checks)


def _no_design(job, des, sol, attempts, design_checks, t0) -> SynthesisResult:
    """No certified K from the first design and its fallbacks: a status."""
    uncertainty, supply = job.uncertainty, des.supply
    eq = "Theorem 1: (21), (22)" if uncertainty is None else "Theorem 2: (21), (62)"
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
                           gamma_floor=gamma_floor(job.system, supply, uncertainty),
                           attempts=attempts, **_first_solve(sol))


def _finish(job, des, cands, tuned, counter, t0, *, sol, K0, first_analysis, first_label,
            attempts, design_checks) -> SynthesisResult:
    """The result of a design: the best gain, its own design and re-analysis bounds, the
    independent judges."""
    uncertainty, supply = job.uncertainty, des.supply
    eq = "Theorem 1: (21), (22)" if uncertainty is None else "Theorem 2: (21), (62)"
    has_gamma = supply.minimizes_gamma
    tuned["solves"] = counter.calls if counter is not None else des.solves
    fixed_gamma = supply.gamma if supply.kind == "l2" and not has_gamma else None
    gamma_design = gamma_analysis = None
    if has_gamma:
        gamma, K, source = cands.best
        # report the design and re-analysis bounds of the returned gain itself
        rec = cands.bounds.get(id(K), {})
        gamma_design, gamma_analysis = rec.get("design"), rec.get("analysis")
    else:  # a fixed L2 bound is certified by the design itself; other supplies have no gamma
        gamma, K, source = fixed_gamma, K0, "design" if first_analysis is None else first_label
    tuned["source"] = source
    tuned["history"] = cands.history

    abscissa = l2 = None
    ok = True
    msg = f"K from {source}"
    if len(attempts) > 1:
        msg += (f"; the first design gave no certified K ({attempts[0]['outcome']}): found at "
                f"attempt {len(attempts)} ({first_label})")
    if job.check:
        # the independent judges; unknown is never "certified" and never a contradiction
        spec, g = job.judges(K)
        abscissa = spec.abscissa
        ok = spec.stable
        if not spec.known:
            msg += f"; {spec.describe('closed-loop spectrum')}"
        elif g is not None:
            if not g.known:
                msg += f"; closed-loop L2 gain unknown: {g.reason}"
            else:
                l2 = g.gain
                if gamma is not None and l2 > gamma * (1 + 1e-6):
                    ok = False
                    msg += f"; WARNING: true L2 gain {l2:.6g} exceeds the certified gamma"
        if spec.unstable:
            msg += "; WARNING: closed loop not stable by its characteristic roots"
    first_solve = _first_solve(sol) if sol is not None else _first_solve_of(first_analysis)
    return SynthesisResult(verdict=Verdict.FEASIBLE, K=np.asarray(K), gamma=gamma,
                           gamma_design=gamma_design if has_gamma else fixed_gamma,
                           gamma_analysis=gamma_analysis, certified=bool(ok),
                           closed_loop_abscissa=abscissa, closed_loop_l2_gain=l2,
                           decision_variables=des.design_program.decision_variables,
                           solve_time_s=des.solve_time, wall_time_s=time.perf_counter() - t0,
                           r=des.r, supply=supply.describe(), robust=uncertainty is not None,
                           solver=des.solver_name, tuning=tuned, checks=design_checks,
                           message=msg, equations=eq, degree=des.degree,
                           degrees_tried=(des.degree,), **first_solve,
                           gamma_floor=gamma_floor(job.system, supply, uncertainty),
                           attempts=attempts)


def _first_solve_of(analysis) -> dict:
    """The engine, status word and iterations of a re-analysis (a warm degree's first
    solve), empty when there was none."""
    if analysis is None:
        return {}
    return {"engine": getattr(analysis, "engine", ""),
            "solver_status": getattr(analysis, "solver_status", ""),
            "iterations": getattr(analysis, "iterations", None)}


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
