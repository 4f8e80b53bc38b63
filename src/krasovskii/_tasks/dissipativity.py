"""Dissipativity analysis of a given system: (33) + (49), and robust analysis (Remark 9)."""

from __future__ import annotations

from typing import Optional

import numpy as np

from dataclasses import replace

from .._validate import as_matrix
from .._errors import KrasovskiiError, SolverFailure
from .._lmi.augmented import augmented_system
from .._lmi.data import window_data
from .._lmi.dissipative import dissipativity_program
from .._lmi.robust import robust_analysis_program, uncertainty_H_rows
from .checks import gain_check, spectral_check
from .degree import check_program_size
from .floors import gamma_floor
from .options import DegreePolicy, ProofOptions, SolverOptions, unpack
from .results import DissipativityResult, Verdict
from .._lmi.solve import DEFAULT_SOLVER, MARGIN_REL_TOL, Solver, SolverStatus
from .._model.supply import SupplyRate

__all__ = ["analyze_dissipativity", "analyze_robust_dissipativity", "result_from_solution",
           "solve_certified"]

#: relative back-offs of gamma tried in turn when the minimiser's point fails the float64
#: re-check (interior-point solvers can stop ~1e-3 below the true infimum on hard LMIs)
GAMMA_BACKOFF = (1e-4, 1e-3, 1e-2)


def solve_certified(make_program, supply, data, *, solver=DEFAULT_SOLVER, engine="auto",
                    options=None, first=None):
    """Solve ``make_program(supply, margin_bound)`` and make its answer certifiable.

    Minimising gamma (or a trace, for a fixed supply) drives the solution onto the boundary
    of the strict LMIs, where an interior-point solver's rounding can leave it outside by
    ~1e-6: solved, but not certifiable.  Then the problem is solved once more as a margin
    problem (max t with every block >= t I) at the backed-off gamma* (1 + f), f = 1e-4,
    1e-3, 1e-2 in turn (or at the fixed supply), with the normalisation bounded by 10x that
    of the first answer, which puts the certificate well inside the feasible set.  Its
    margin counts only above the relative threshold
    :meth:`~krasovskii._lmi.solve.Solution.margin_threshold` (1e-9 x the data scale, or
    the solver's own accuracy), and the float64 re-check must hold.

    ``first``: an already computed (program, solution) of the first step (compiled
    programs solved many times).

    Returns
    -------
    (program, solution, supply)
        The program solved last, its solution (``values["gamma"]`` holds the certified
        gamma also when it was fixed in the second solve), and the supply rate it used.
    """
    from .._lmi.blocks import NUMPY
    from .._lmi.dissipative import regular_cost
    if first is None:
        prog = make_program(supply, None)
        sol = Solver(prog, solver=solver, engine=engine, options=options).solve(data)
    else:
        prog, sol = first
    finite = sol.values and all(np.all(np.isfinite(v)) for v in sol.values.values())
    if sol.certified or sol.status not in (SolverStatus.SOLVED, SolverStatus.INACCURATE) \
            or not finite:
        return prog, sol, supply
    dd = {**prog.constant_data, **data}
    cost = prog.normalization or regular_cost  # the programs with several delays carry theirs
    bound = max(1.0, 10.0 * float(cost(sol.values, dd, NUMPY)))
    if supply.minimizes_gamma:
        g = float(sol.values["gamma"][0, 0])
        if not np.isfinite(g) or g <= 0:
            return prog, sol, supply
        trials = [SupplyRate.l2_gain(g * (1 + f) + 1e-12) for f in GAMMA_BACKOFF]
    else:
        trials = [supply]
    for fixed in trials:
        prog2 = make_program(fixed, bound)
        try:
            sol2 = Solver(prog2, solver=solver, engine=engine, options=options).solve(data)
        except SolverFailure:
            continue
        # a margin only when distinguishable from zero, relative to the data (and the
        # solver's accuracy): Solution.margin_threshold; the float64 re-check is the judge
        if not (sol2.certified and sol2.margin > sol2.margin_threshold(MARGIN_REL_TOL)):
            continue
        if fixed.kind == "l2" and fixed.gamma is not None:
            from dataclasses import replace
            note = (f"; certified at gamma = {fixed.gamma:.9g}, backed off from the minimiser's "
                    f"{sol.values['gamma'][0, 0]:.9g}" if supply.minimizes_gamma else "")
            sol2 = replace(sol2, values={**sol2.values, "gamma": np.array([[fixed.gamma]])},
                           message=sol2.message + note)
        return prog2, sol2, supply
    return prog, sol, supply


def result_from_solution(sol, program, r, supply, *, equations) -> DissipativityResult:
    """Map a :class:`~krasovskii.solve.Solution` to a verdict (certificate required)."""
    gamma = None
    if "gamma" in sol.values and np.all(np.isfinite(sol.values["gamma"])):
        gamma = float(sol.values["gamma"][0, 0])
    if sol.status == SolverStatus.INFEASIBLE:
        verdict, msg = Verdict.INFEASIBLE, "the solver proved the LMIs infeasible"
    elif sol.status in (SolverStatus.SOLVED, SolverStatus.INACCURATE) and sol.certified:
        verdict, msg = Verdict.FEASIBLE, "every block re-checked in float64"
    elif sol.status in (SolverStatus.SOLVED, SolverStatus.INACCURATE):
        verdict, msg = Verdict.INCONCLUSIVE, (
            f"solver answered but the float64 re-check failed (smallest margin "
            f"{sol.min_check():.2e}); "
            + ("an interior-point solver (CLARABEL) or tighter tolerances may decide it"
               if sol.solver != "CLARABEL" else
               "tighter solver tolerances or a rescaled state may decide it"))
    else:
        verdict, msg = Verdict.INCONCLUSIVE, f"solver status {sol.status.value}"
    if verdict != Verdict.FEASIBLE:
        gamma = None
    elif supply.kind == "l2" and supply.gamma is not None:
        gamma = supply.gamma
    return DissipativityResult(verdict=verdict, gamma=gamma,
                               certified=verdict == Verdict.FEASIBLE, r=r,
                               decision_variables=program.decision_variables,
                               solver=sol.solver, engine=sol.engine,
                               solve_time_s=sol.solve_time_s, wall_time_s=sol.wall_time_s,
                               supply=supply.describe(), checks=sol.checks,
                               variables=sol.values, message=f"{msg} ({sol.message})",
                               equations=equations, solver_status=sol.solver_status,
                               iterations=sol.iterations)


def _data_failure(exc, r) -> str:
    return (f"the LMI data at r = {r:g} could not be computed ({type(exc).__name__}: {exc}); "
            "the system's numbers are probably ill-scaled")


def _failure(program, r, supply, exc, equations):
    return DissipativityResult(verdict=Verdict.INCONCLUSIVE, gamma=None, certified=False, r=r,
                               decision_variables=program.decision_variables, solver="?",
                               engine="?", solve_time_s=float("nan"),
                               wall_time_s=float("nan"), supply=supply.describe(),
                               message=str(exc), equations=equations)


def _with_checks(res, system, r, robust=False):
    """Attach the independent judges: spectral abscissa and (L2) the true gain.

    Only *known* judges count (:mod:`.checks`): a certificate against a known abscissa
    >= 0, or a certified gamma below a known true gain, is a contradiction ("please
    report"); an unknown judge is said so, with its reason, and changes no verdict.  An
    uncertified answer for a system with a known abscissa >= 0 is the exact answer
    "unstable: no finite gamma": (33) with (49) implies stability (w = 0), so no supply
    rate can be certified for it.
    """
    from dataclasses import replace
    spec = spectral_check(system, r)
    gain = None
    notes = []
    if not spec.known:
        notes.append(spec.describe("spectrum"))
    elif spec.stable and system.m and system.q:
        g = gain_check(system, r, spec)
        if g.known:
            gain = g.gain
        else:
            notes.append(f"true L2 gain unknown: {g.reason}")
    res = replace(res, spectral_abscissa=spec.abscissa, l2_gain=gain)
    bad = None
    if res.feasible and spec.unstable:
        bad = "LMIs certified but the spectral abscissa is >= 0 (a verified root of a complete spectrum)"
    elif res.feasible and res.gamma is not None and gain is not None and gain > res.gamma * (1 + 1e-6):
        bad = f"certified gamma {res.gamma:.6g} is below the true L2 gain {gain:.6g}"
    if bad:
        return replace(res, verdict=Verdict.INCONCLUSIVE, certified=False, gamma=None,
                       message=f"{bad}: contradiction, please report")
    if not res.feasible and spec.unstable:
        what = "no finite gamma" if res.supply.startswith("L2") else "not dissipative"
        who = "the nominal closed loop" if robust else "the system"
        return replace(res, verdict=Verdict.INFEASIBLE, certified=False, gamma=None,
                       message=f"unstable: {what} ({who} has a verified characteristic root "
                               f"with Re s = {spec.abscissa:+.6g} >= 0, and the LMIs "
                               f"{res.equations} imply stability)")
    if notes:
        res = replace(res, message=f"{res.message}; " + "; ".join(notes))
    return res


def _proved(res, system, r, solved, supply, literals, **kw):
    """Attach the ball-arithmetic proof of the solved program of ``res``'s degree."""
    from .._proofs import GainProof, prove_dissipativity_solution
    if not res.feasible or solved is None:
        return replace(res, proof=GainProof(False, "no certificate", None,
                                            "the LMIs were not certified: nothing to prove",
                                            0.0))
    program, sol, data, T = solved
    return replace(res, proof=prove_dissipativity_solution(
        system, r, program, sol, supply, data=data, T=T, literals=literals, **kw))


def analyze_dissipativity(system, r: float = None, *, supply: Optional[SupplyRate] = None,
                          solver=None, degree=0, prove=False,
                          check: bool = True) -> DissipativityResult:
    """Dissipativity of ``system`` at delay ``r`` by (33) + (49) (Remark 3).

    Parameters
    ----------
    system : DelaySystem or Problem
        Open loop, or ``system.closed_loop(K)``; or a
        :class:`~krasovskii._tasks.options.Problem` (its supply, literals and delay fill
        in what is not given).
    r : float, optional
        The delay r > 0 (validated here, once); default the problem's delay.
    supply : SupplyRate, optional
        Default: the problem's, else L2 gain with gamma minimised.
    solver : SolverOptions or str, optional
        The solver and its settings (:class:`~krasovskii._tasks.options.SolverOptions`;
        a name: the defaults with that solver).
    check : bool
        Also compute the spectral abscissa and, for a stable system with an output, the
        true L2 gain sup_w sigma_max(G(iw)) (independent judges of the verdict).  A
        system whose abscissa is known to be >= 0 gets the verdict "infeasible" with the
        message "unstable: no finite gamma" (the LMIs imply stability); unknown judges are
        reported with their reason, never as a contradiction.
    degree : DegreePolicy, int or "auto"
        The Legendre degree of the functional (:mod:`krasovskii._lmi.augmented`; 0 is the
        paper's; :class:`~krasovskii._tasks.options.DegreePolicy`).  ``"auto"``: 0, 1,
        ... until gamma reaches its floor sigma_max(D2) within 0.1 %, stops improving,
        the policy's ``max_degree`` or ``time_budget`` seconds (for a fixed supply: until
        certified).
    prove : bool or ProofOptions
        Re-check the certificate of the degree used in ball arithmetic on the exact model
        (``result.proof``, a :class:`~krasovskii._proofs.GainProof`: "gamma is an upper
        bound on the L2 gain").  The exact model: the
        :class:`~krasovskii._tasks.options.ProofOptions`' ``literals`` (a system file's,
        or an exact closed loop), else the problem's.

    Returns
    -------
    DissipativityResult
        ``gamma`` is the smallest certified L2 gain bound (L2 supply), ``certified`` whether
        every block re-checked in float64; ``gamma_floor`` = sigma_max(D2) for L2 supplies.
    """
    system, r, supply, _, literals = unpack(system, r, supply=supply)
    opts, policy = SolverOptions.parse(solver), DegreePolicy.parse(degree)
    proof = ProofOptions.parse(prove, literals)
    supply = supply or SupplyRate.l2_gain()
    floor = gamma_floor(system, supply)
    solved = {}  # degree -> (program, solution, data, T), for the proof
    if not system.single_delay:
        res = _run_degrees(lambda d: _multi_run_at(system, r, supply, opts, d, solved), system,
                           policy, floor)
        res = replace(res, gamma_floor=floor)
        if proof.prove:  # the certificate per segment, re-checked in balls
            res = _proved(res, system, r, solved.get(res.degree), supply, proof.literals)
        return _with_checks(res, system, r) if check else res

    def run_at(d):
        lsys = augmented_system(system, d)
        program = dissipativity_program(lsys, supply)
        check_program_size(program, d)
        try:
            wd = window_data(system, r, degree=d)
            data = wd.as_dict()
        except (KrasovskiiError, KeyboardInterrupt, SystemExit):
            raise
        except Exception as exc:  # ill-scaled data: a status, not a crash
            return replace(_failure(program, r, supply, _data_failure(exc, r), "(33), (49)"),
                           degree=d)
        try:
            program, sol, _ = solve_certified(
                lambda sup, bound: dissipativity_program(lsys, sup, margin_bound=bound),
                supply, data, **opts.keywords)
        except SolverFailure as exc:
            return replace(_failure(program, r, supply, exc, "(33), (49)"), degree=d)
        solved[d] = (program, sol, data, wd.T)
        return replace(result_from_solution(sol, program, r, supply, equations="(33), (49)"),
                       degree=d, degrees_tried=(d,))

    res = _run_degrees(run_at, system, policy, floor)
    res = replace(res, gamma_floor=floor)
    if proof.prove:
        res = _proved(res, system, r, solved.get(res.degree), supply, proof.literals)
    return _with_checks(res, system, r) if check else res


def _multi_run_at(system, r, supply, opts, d, solved=None):
    """(33) + (49) per segment at degree ``d`` for a system with several delays
    (:mod:`krasovskii._lmi.multi_delay`); ``solved[d]`` gets what the proof needs."""
    from .._lmi.multi_delay import EQ_DISS, multi_dissipativity_program
    from .._lmi.segments import reference_signature, segment_data
    sig0 = reference_signature(system, d, with_w=True) or (1, (d + 1,), ())
    check_program_size(multi_dissipativity_program(system, supply, sig0), d)
    try:
        sd = segment_data(system, r, degree=d)
    except (KrasovskiiError, KeyboardInterrupt, SystemExit):
        raise
    except Exception as exc:  # ill-scaled data: a status, not a crash
        program = multi_dissipativity_program(system, supply, sig0)
        return replace(_failure(program, r, supply, _data_failure(exc, r), EQ_DISS), degree=d)
    sig, data = sd.signature(with_w=True), sd.as_dict()

    def factory(sup, bound):
        return multi_dissipativity_program(system, sup, sig, margin_bound=bound)
    program = factory(supply, None)
    try:
        program, sol, _ = solve_certified(factory, supply, data, **opts.keywords)
    except SolverFailure as exc:
        return replace(_failure(program, r, supply, exc, EQ_DISS), degree=d)
    if solved is not None:
        from .._proofs.segments import SegmentWindows
        solved[d] = (program, sol, data, SegmentWindows(system, sd))
    return replace(result_from_solution(sol, program, r, supply, equations=EQ_DISS),
                   degree=d, degrees_tried=(d,))


def _multi_robust_run_at(system, r, supply, uncertainty, K, multipliers, opts, d):
    """(67) per segment with Lemma 6 at degree ``d`` for a system with several delays
    (:mod:`krasovskii._lmi.multi_delay_robust`): the closed loop under K of the model
    whose history has the uncertainty's slots."""
    from .._lmi.multi_delay_robust import (EQ_ROBUST_ANALYSIS, analysis_rows,
                                           multi_robust_analysis_program, robust_model)
    from .._lmi.segments import reference_signature, segment_data
    model = robust_model(system, uncertainty, r)
    cl = model.closed_loop(K)

    def factory(sup, bound, sig):
        return multi_robust_analysis_program(cl, sup, uncertainty, sig, margin_bound=bound,
                                             multipliers=multipliers)
    sig0 = reference_signature(cl, d, with_w=True) or (1, (d + 1,), ())
    check_program_size(factory(supply, None, sig0), d)
    try:
        sd = segment_data(cl, r, degree=d)
        data = {**sd.as_dict(), **analysis_rows(uncertainty, sd, model, r, K, base=system)}
    except (KrasovskiiError, KeyboardInterrupt, SystemExit):
        raise
    except Exception as exc:  # ill-scaled data: a status, not a crash
        return replace(_failure(factory(supply, None, sig0), r, supply, _data_failure(exc, r),
                                EQ_ROBUST_ANALYSIS), degree=d)
    sig = sd.signature(with_w=True)
    program = factory(supply, None, sig)
    try:
        program, sol, _ = solve_certified(lambda sup, bound: factory(sup, bound, sig), supply,
                                          data, **opts.keywords)
    except SolverFailure as exc:
        return replace(_failure(program, r, supply, exc, EQ_ROBUST_ANALYSIS), degree=d)
    return replace(result_from_solution(sol, program, r, supply, equations=EQ_ROBUST_ANALYSIS),
                   degree=d, degrees_tried=(d,))


def analyze_robust_dissipativity(system, r: float = None, uncertainty=None, *, K=None,
                                 supply: Optional[SupplyRate] = None, solver=None, degree=0,
                                 multipliers: str = "block", prove=False,
                                 check: bool = True) -> DissipativityResult:
    """Robust dissipativity of the closed loop under u = K x for every Delta in (56):
    Remark 9, (67)-(68) with Lemma 6 (59).

    Parameters
    ----------
    system : DelaySystem or Problem
        The open loop, or a :class:`~krasovskii._tasks.options.Problem` (its uncertainty,
        supply, literals and delay fill in what is not given).  With further delays or
        kernel segments: (67) per segment of the history
        (:mod:`krasovskii._lmi.multi_delay_robust`; the blocks perturb A1 ... D2 as on one
        delay, the further delays and segment kernels are nominal).
    r : float, optional
        The delay (validated here, once); default the problem's delay.
    uncertainty : Uncertainty, optional
        The admissible set (56); default the problem's (required).
    K : array_like, optional
        The gain, p x n (default zero).
    supply : SupplyRate, optional
        Default: the problem's, else L2 gain with gamma minimised.
    solver, degree, prove, check
        As in :func:`analyze_dissipativity`; the floor of ``degree="auto"`` is the worst
        admissible feedthrough as omega -> infinity
        (:func:`~krasovskii._tasks.floors.robust_feedthrough_floor`); the exact closed loop
        of ``prove`` is closed with the binary value of K.
    multipliers : {"block", "single"}
        ``"block"`` (default) one kappa_i per uncertainty block (Lemma 6 block by block),
        ``"single"`` the paper's one kappa.

    Returns
    -------
    DissipativityResult
        As :func:`analyze_dissipativity`, for every admissible Delta; the judges check
        the nominal closed loop.
    """
    system, r, supply, uncertainty, literals = unpack(system, r, supply=supply,
                                                      uncertainty=uncertainty)
    if uncertainty is None:
        from .._errors import ValidationError
        raise ValidationError("uncertainty: expected an Uncertainty (the problem has none)")
    opts, policy = SolverOptions.parse(solver), DegreePolicy.parse(degree)
    proof = ProofOptions.parse(prove, literals)
    supply = supply or SupplyRate.l2_gain()
    if K is None:
        K = np.zeros((system.p, system.n))
    K = as_matrix(K, "K", (system.p, system.n))
    floor = gamma_floor(system, supply, uncertainty)
    solved = {}  # degree -> (program, solution, data, T), for the proof
    if not system.single_delay:
        if proof.prove:
            system.require_single_delay("the proofs")
        res = _run_degrees(lambda d: _multi_robust_run_at(system, r, supply, uncertainty, K,
                                                          multipliers, opts, d),
                           system, policy, floor)
        res = replace(res, gamma_floor=floor)
        return _with_checks(res, system.closed_loop(K), r, robust=True) if check else res

    def run_at(d):
        lsys = augmented_system(system, d)
        program = robust_analysis_program(lsys, supply, uncertainty, K, multipliers=multipliers)
        check_program_size(program, d)
        try:
            wd = window_data(system, r, degree=d)
        except (KrasovskiiError, KeyboardInterrupt, SystemExit):
            raise
        except Exception as exc:  # ill-scaled data: a status, not a crash
            return replace(_failure(program, r, supply, _data_failure(exc, r),
                                    "(49), (67), (59)"), degree=d)
        data = {**wd.as_dict(),
                "unc_H": uncertainty_H_rows(program.constant_data["unc_blocks"], wd.T,
                                            system.n, added=wd.added)}
        try:
            program, sol, _ = solve_certified(
                lambda sup, bound: robust_analysis_program(lsys, sup, uncertainty, K,
                                                           margin_bound=bound,
                                                           multipliers=multipliers),
                supply, data, **opts.keywords)
        except SolverFailure as exc:
            return replace(_failure(program, r, supply, exc, "(49), (67), (59)"), degree=d)
        solved[d] = (program, sol, data, wd.T)
        return replace(result_from_solution(sol, program, r, supply,
                                            equations="(49), (67), (59)"),
                       degree=d, degrees_tried=(d,))

    res = _run_degrees(run_at, system, policy, floor)
    res = replace(res, gamma_floor=floor)
    if proof.prove:
        res = _proved(res, system, r, solved.get(res.degree), supply, proof.literals, K=K,
                      uncertainty=uncertainty)
    # the nominal closed loop is one member of the set: its roots and gain must comply
    return _with_checks(res, system.closed_loop(K), r, robust=True) if check else res


def _run_degrees(run_at, system, policy: DegreePolicy, floor):
    """One degree, or ``"auto"`` through :func:`~krasovskii._tasks.degree.auto_gamma`."""
    if not policy.auto:
        return run_at(policy.degree)
    from .degree import auto_gamma, policy_degrees
    degrees = policy_degrees(policy, system)
    best, tried, history = auto_gamma(run_at, degrees, floor=floor,
                                      time_budget=policy.time_budget)
    msg = best.message
    if not best.certified:
        msg = (f"not certified up to degree {tried[-1]} (degrees tried {tried}); the LMIs can "
               f"only prove, this is not a refutation. Last: {msg}")
    return replace(best, degrees_tried=tuple(tried), degree_history=tuple(history), message=msg)
