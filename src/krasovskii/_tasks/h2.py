"""H2 certificates and H2 state feedback: :func:`analyze_h2` and :func:`synthesize_h2`.

The bound is trace(B2^T P B2) of the x(0)-block P of a Liapunov-Krasovskii functional
with v_dot + z^T z < 0 (:mod:`krasovskii._lmi.h2`; derivation in docs/pages/h2.md).
Every bound is the float64 value computed from a solution whose every block re-checked
in float64 (the solve/certificate machinery of :mod:`krasovskii._lmi.solve`), and is
compared with the exact norm of :func:`~krasovskii._judges.frequency.h2.h2_norm`: a
certified bound below the exact norm is a contradiction ("please report") and is never
reported as certified.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Optional

import numpy as np

from .._errors import KrasovskiiError, SolverFailure, ValidationError
from .._serial import JsonLayout, Serialised
from .._validate import as_matrix
from .._judges.frequency.h2 import h2_norm
from .._lmi.augmented import augmented_system
from .._lmi.blocks import NUMPY
from .._lmi.data import window_data
from .._lmi.h2 import (EQ_H2, EQ_H2_MULTI, EQ_H2_SYN, h2_analysis_program, h2_bound_squared,
                       h2_multi_program, h2_slack_program, h2_synthesis_program,
                       h2_tuning_from_slack)
from .._lmi.solve import MARGIN_REL_TOL, Solver, SolverStatus
from .degree import auto_gamma, check_program_size, policy_degrees
from .options import DegreePolicy, SolverOptions, TuningOptions, unpack
from .results import CertifiedAnswer, Verdict
from .tuning import WindowFactors, check_tuning_factors, factor_data, kernel_integrals

__all__ = ["analyze_h2", "synthesize_h2", "H2BoundResult", "H2SynthesisResult"]

#: relative back-offs of the level tried when the minimiser's point fails the re-check
LEVEL_BACKOFF = (1e-4, 1e-3, 1e-2)
#: a certified bound may exceed the exact norm; one below it by more than this (plus the
#: norm's error estimate) is a contradiction
CONTRADICTION_REL = 1e-6
#: convex-concave rounds of one design (L = X P~^{-1} in (H9)) and the relative
#: improvement below which they stop
CCP_ROUNDS = 6
CCP_REL = 1e-3


def _plain_checks(value, res):
    return [{"name": c.name, "equation": c.equation, "min_eigenvalue": c.min_eigenvalue}
            for c in value]


# ----------------------------------------------------------------------------- results
class _H2Answer(CertifiedAnswer):
    """What the two H2 results share: ``gamma`` (:attr:`h2_bound`, the name the degree
    search reads) and ``why`` (empty when certified, else the message)."""

    @property
    def gamma(self) -> Optional[float]:
        """:attr:`h2_bound`."""
        return self.h2_bound

    @property
    def why(self) -> str:
        """Empty when certified, else the message."""
        return "" if self.certified else self.message


@dataclass(frozen=True, eq=False)
class H2BoundResult(_H2Answer, Serialised):
    """A certified upper bound on the H2 norm of w -> z (:func:`analyze_h2`).

    Attributes
    ----------
    h2_bound : float or None
        The certified bound sqrt(trace(B2^T P B2)) (None when not certified).
    certified : bool
        Every block of (49), (H4), (H6) re-checked in float64 and no judge contradicts it.
    verdict : Verdict
        FEASIBLE, INFEASIBLE (the solver's infeasibility, an unstable system, or D2 != 0:
        no finite bound) or INCONCLUSIVE.
    r : float
        The delay.
    degree : int
        The Legendre degree of the functional used.
    decision_variables : int
    solver : str
    solve_time_s, wall_time_s : float
    equations : str
    message : str
        What was solved and what the judges said.
    h2_norm : float or None
        The exact norm (:func:`~krasovskii._judges.frequency.h2.h2_norm`; None when not
        checked; inf for D2 != 0, NaN when undefined).
    h2_error_estimate : float or None
        Its error estimate.
    spectral_abscissa : float or None
    degrees_tried : tuple of int
    degree_history : tuple of dict
        One ``{"degree", "h2_bound", "certified", "decision_variables", "time_s"}`` per
        degree of ``degree="auto"``.
    checks : tuple
        The float64 re-check of every block (name, equation, smallest eigenvalue).
    status : Status
        CERTIFIED, INFEASIBLE or UNKNOWN.
    why : str
        Empty when certified, else :attr:`message`.
    """

    h2_bound: Optional[float]
    certified: bool
    verdict: Verdict
    r: float
    degree: int
    decision_variables: int
    solver: str
    solve_time_s: float
    wall_time_s: float
    equations: str
    message: str
    h2_norm: Optional[float] = None
    h2_error_estimate: Optional[float] = None
    spectral_abscissa: Optional[float] = None
    degrees_tried: tuple = ()
    degree_history: tuple = ()
    checks: tuple = ()
    variables: dict = field(default_factory=dict)

    _json = JsonLayout(keys={"r": "delay"}, omit=("variables",),
                       convert={"checks": _plain_checks})

    def __str__(self) -> str:
        head = f"H2 bound at r = {self.r:g} (degree {self.degree}, {self.equations}): "
        if self.certified:
            text = head + f"||G||_2 <= {self.h2_bound:.10g} [certified]"
        else:
            text = head + f"{self.verdict.value} ({self.message})"
        if self.h2_norm is not None:
            text += f"\n  exact ||G||_2 = {self.h2_norm:.10g}"
            if self.h2_error_estimate is not None and math.isfinite(self.h2_norm):
                text += f" +- {self.h2_error_estimate:.2g}"
        for row in self.degree_history:
            g = row["h2_bound"]
            text += (f"\n  degree {row['degree']}: "
                     + (f"{g:.10g}" if g is not None else "not certified")
                     + f" ({row['decision_variables']} variables, {row['time_s']:.2f} s)")
        return text


@dataclass(frozen=True, eq=False)
class H2SynthesisResult(_H2Answer, Serialised):
    """An H2 state-feedback design u = K x (:func:`synthesize_h2`).

    Attributes
    ----------
    K : ndarray or None
        The gain (p x n); None when no design was certified.
    h2_bound : float or None
        The certified bound on the closed loop's H2 norm: the smallest re-analysis bound
        (49), (H4), (H6) of the returned K.
    h2_bound_design : float or None
        The design's own bound sqrt(trace(B2^T P B2)) (P = X^{-T} P~ X^{-1}).
    certified : bool
        K's bound re-checked in float64 and not contradicted by the closed loop's roots
        or its exact H2 norm.
    verdict : Verdict
    closed_loop_abscissa : float or None
    closed_loop_h2_norm : float or None
        The exact H2 norm of the closed loop (must be <= h2_bound).
    closed_loop_h2_error_estimate : float or None
    r : float
    degree : int
    decision_variables : int
        Of the design program.
    solver : str
    solve_time_s, wall_time_s : float
    equations : str
    message : str
    tuning : dict
        The factors used, the source of K and every candidate's bound.
    degrees_tried, degree_history : tuple
        As in :class:`H2BoundResult`.
    status : Status
        CERTIFIED, INFEASIBLE or UNKNOWN.
    why : str
        Empty when certified, else the message.
    """

    K: Optional[np.ndarray]
    h2_bound: Optional[float]
    h2_bound_design: Optional[float]
    certified: bool
    verdict: Verdict
    closed_loop_abscissa: Optional[float]
    closed_loop_h2_norm: Optional[float]
    closed_loop_h2_error_estimate: Optional[float]
    r: float
    degree: int
    decision_variables: int
    solver: str
    solve_time_s: float
    wall_time_s: float
    equations: str
    message: str
    tuning: dict = field(default_factory=dict)
    degrees_tried: tuple = ()
    degree_history: tuple = ()

    _json = JsonLayout(keys={"r": "delay"})

    def __str__(self) -> str:
        from .._display import format_matrix
        head = f"H2 state feedback at r = {self.r:g} (degree {self.degree}, {self.equations}): "
        if self.K is None:
            return head + f"{self.verdict.value} ({self.message})"
        text = head + ("certified" if self.certified else "NOT certified")
        text += f"\n  K = {format_matrix(self.K)}"
        text += f"\n  certified H2 bound {self.h2_bound:.8g}" if self.h2_bound is not None \
            else "\n  no certified H2 bound"
        if self.h2_bound_design is not None:
            text += f" (design's own bound {self.h2_bound_design:.8g})"
        if self.closed_loop_h2_norm is not None:
            text += f"\n  closed loop: exact ||G||_2 = {self.closed_loop_h2_norm:.10g}"
        if self.closed_loop_abscissa is not None:
            text += f", spectral abscissa {self.closed_loop_abscissa:+.6g}"
        text += f"\n  {self.message}"
        return text


# ----------------------------------------------------------------------------- solving
def _certified_solve(factory, data, opts: SolverOptions, level_of):
    """Solve ``factory(None, None)`` (minimise the level) and, when its point fails the
    float64 re-check, the margin problems ``factory(level (1 + f), bound)`` for the
    back-offs f of :data:`LEVEL_BACKOFF` (as
    :func:`~krasovskii._tasks.dissipativity.solve_certified` does for gamma).

    Returns (program, solution)."""
    kw = opts.keywords
    prog = factory(None, None)
    sol = Solver(prog, **kw).solve(data)
    finite = sol.values and all(np.all(np.isfinite(v)) for v in sol.values.values())
    if sol.certified or sol.status not in (SolverStatus.SOLVED, SolverStatus.INACCURATE) \
            or not finite:
        return prog, sol
    level = float(level_of(sol.values))
    if not (math.isfinite(level) and level > 0):
        return prog, sol
    probe = factory(level, 1.0)  # the margin problem's normalisation, at the first answer
    dd = {**probe.constant_data, **data}
    bound = max(1.0, 10.0 * float(probe.normalization(sol.values, dd, NUMPY)))
    for f in LEVEL_BACKOFF:
        prog2 = factory(level * (1.0 + f) + 1e-12, bound)
        try:
            sol2 = Solver(prog2, **kw).solve(data)
        except SolverFailure:
            continue
        if sol2.certified and sol2.margin > sol2.margin_threshold(MARGIN_REL_TOL):
            return prog2, sol2
    return prog, sol


def _gamma_of(values):
    return float(values["gamma"][0, 0])


def _outcome(sol):
    """(verdict, message) of a solve (certificate required)."""
    if sol.status == SolverStatus.INFEASIBLE:
        return Verdict.INFEASIBLE, "the solver proved the LMIs infeasible"
    if sol.status in (SolverStatus.SOLVED, SolverStatus.INACCURATE) and sol.certified:
        return Verdict.FEASIBLE, "every block re-checked in float64"
    if sol.status in (SolverStatus.SOLVED, SolverStatus.INACCURATE):
        return Verdict.INCONCLUSIVE, (f"the solver answered but the float64 re-check failed "
                                      f"(smallest margin {sol.min_check():.2e})")
    return Verdict.INCONCLUSIVE, f"solver status {sol.status.value} ({sol.message})"


def _bound_from(sol, B2) -> Optional[float]:
    """sqrt(trace(B2^T P B2)) of a certified solution, rounded up by 1e-12 relative."""
    if not sol.certified:
        return None
    b2 = h2_bound_squared(sol.values["P"], B2)
    return math.sqrt(max(b2, 0.0) * (1.0 + 1e-12)) if math.isfinite(b2) else None


def _no_channel(system):
    from .._errors import DimensionError
    if system.q == 0 or system.m == 0:
        raise DimensionError("B2, C1: the H2 norm needs a disturbance w (B2) and an output z "
                             "(C1): there is no channel w -> z")


def _data_failure(exc, r) -> str:
    return (f"the LMI data at r = {r:g} could not be computed ({type(exc).__name__}: {exc}); "
            "the system's numbers are probably ill-scaled")


class _Analysis:
    """The H2 bound programs of one system at one delay, per degree."""

    def __init__(self, system, r, opts: SolverOptions):
        self.system, self.r, self.opts = system, r, opts
        self.multi = not system.single_delay

    def fit(self, d):
        """The program of degree d against the documented size limits."""
        if self.multi:
            from .._lmi.segments import reference_signature
            sig = reference_signature(self.system, d) or (1, (d + 1,))
            check_program_size(h2_multi_program(self.system, sig), d)
        else:
            check_program_size(h2_analysis_program(augmented_system(self.system, d)), d)

    def at(self, d) -> H2BoundResult:
        t0 = time.perf_counter()
        system, r = self.system, self.r
        try:
            if self.multi:
                from .._lmi.segments import segment_data
                sd = segment_data(system, r, degree=d)
                if sd.delayed_w:
                    from .._model.delays import UnsupportedModelError
                    raise UnsupportedModelError(
                        "the H2 bound: a delayed disturbance B2_k w(t - h_k) enters again "
                        "after the impulse (the bound trace(B2^T P B2) covers w entering "
                        "at t = 0 only)")
                sig, data = sd.signature(), sd.as_dict()
                factory = lambda lev, b: h2_multi_program(system, sig, level=lev,  # noqa: E731
                                                          margin_bound=b)
                eq = EQ_H2_MULTI
            else:
                lsys = augmented_system(system, d)
                data = window_data(system, r, degree=d).as_dict()
                factory = lambda lev, b: h2_analysis_program(lsys, level=lev,  # noqa: E731
                                                             margin_bound=b)
                eq = EQ_H2
        except (KrasovskiiError, KeyboardInterrupt, SystemExit):
            raise
        except Exception as exc:  # ill-scaled data: a status, not a crash
            return H2BoundResult(None, False, Verdict.INCONCLUSIVE, r, d, 0, self.opts.name,
                                 0.0, time.perf_counter() - t0, EQ_H2, _data_failure(exc, r),
                                 degrees_tried=(d,))
        first = factory(None, None)
        check_program_size(first, d)
        try:
            prog, sol = _certified_solve(factory, data, self.opts, _gamma_of)
        except SolverFailure as exc:
            return H2BoundResult(None, False, Verdict.INCONCLUSIVE, r, d,
                                 first.decision_variables, self.opts.name, 0.0,
                                 time.perf_counter() - t0, eq, str(exc), degrees_tried=(d,))
        verdict, msg = _outcome(sol)
        bound = _bound_from(sol, system.B2)
        if verdict == Verdict.FEASIBLE and bound is None:
            verdict, msg = Verdict.INCONCLUSIVE, "the bound is not finite in float64"
        return H2BoundResult(bound, verdict == Verdict.FEASIBLE, verdict, r, d,
                             first.decision_variables, sol.solver, sol.solve_time_s,
                             time.perf_counter() - t0, eq, f"{msg} ({sol.message})" if
                             sol.message else msg, checks=sol.checks, variables=sol.values,
                             degrees_tried=(d,))


def _judged(res, exact):
    """``res`` with the exact norm attached and checked against the bound."""
    if exact is None:
        return res
    res = replace(res, h2_norm=float(exact.h2_norm),
                  h2_error_estimate=float(exact.h2_error_estimate),
                  spectral_abscissa=float(exact.abscissa) if exact.stable is not None
                  else None)
    bad = None
    if res.certified and exact.stable is False:
        bad = ("LMIs certified but the system has a verified characteristic root with "
               "Re s >= 0")
    elif res.certified and exact.outcome == "ok" and exact.h2_norm > (
            res.h2_bound * (1 + CONTRADICTION_REL) + exact.h2_error_estimate):
        bad = (f"certified bound {res.h2_bound:.8g} is below the exact H2 norm "
               f"{exact.h2_norm:.8g}")
    if bad:
        return replace(res, certified=False, h2_bound=None, verdict=Verdict.INCONCLUSIVE,
                       message=f"{bad}: contradiction, please report")
    if not res.certified and exact.stable is False:
        return replace(res, verdict=Verdict.INFEASIBLE,
                       message=f"unstable: no finite H2 norm ({exact.reason}; the LMIs "
                               f"imply stability)")
    if exact.outcome in ("stability unknown", "inaccurate"):
        res = replace(res, message=f"{res.message}; exact norm unknown: {exact.reason}")
    return res


def analyze_h2(system, r: float = None, *, solver=None, degree=0, K=None,
               check: bool = True) -> H2BoundResult:
    """A certified upper bound on the H2 norm of w -> z by the Liapunov-Krasovskii
    functional: (49), (H4) v_dot + z^T z < 0 and the bound trace(B2^T P B2) (H5)-(H6),
    minimised (docs/pages/h2.md).

    Parameters
    ----------
    system : DelaySystem or Problem
        The open loop, or a :class:`~krasovskii._tasks.options.Problem` (its delay is the
        default r).  Several delays and kernel segments: the functional with one block
        per segment (a delayed disturbance B2_k w(t - h_k) is refused).
    r : float, optional
        The delay (default the problem's).
    solver : SolverOptions or str, optional
        The SDP solver (default Clarabel).
    degree : DegreePolicy, int or "auto"
        The Legendre degree of the functional (0: the paper's (20)); ``"auto"``: 0, 1, ...
        until the bound is within 0.1 % of the exact norm (when ``check``), stops
        improving by 0.1 %, or the policy's cap or time budget.
    K : array_like, optional
        A state-feedback gain (p x n): the bound of the closed loop u = K x.
    check : bool
        Compute the exact H2 norm (:func:`~krasovskii._judges.frequency.h2.h2_norm`) and
        the spectral abscissa, and judge the bound with them.

    Returns
    -------
    H2BoundResult
        ``h2_bound`` (certified), ``certified``, ``degree``; D2 != 0 gives the verdict
        INFEASIBLE (the norm is infinite) without a solve.

    Raises
    ------
    ValidationError, DimensionError, UnsupportedModelError, LimitError
        Invalid arguments, no channel w -> z, a delayed disturbance with several delays,
        or a program beyond the documented limits.
    """
    system, r, _, _, _ = unpack(system, r)
    opts, policy = SolverOptions.parse(solver), DegreePolicy.parse(degree)
    if K is not None:
        system = system.closed_loop(as_matrix(K, "K", (system.p, system.n)))
    _no_channel(system)
    exact = h2_norm(system, r) if check else None
    if np.any(np.asarray(system.D2) != 0):
        res = H2BoundResult(None, False, Verdict.INFEASIBLE, r, 0, 0, opts.name, 0.0, 0.0,
                            EQ_H2, "D2 != 0: the H2 norm is infinite (the impulse reaches z "
                                   "directly), no finite bound exists; nothing was solved")
        return res if exact is None else replace(
            res, h2_norm=float(exact.h2_norm), h2_error_estimate=float(exact.h2_error_estimate),
            spectral_abscissa=float(exact.abscissa) if exact.stable is not None else None)
    job = _Analysis(system, r, opts)
    if not policy.auto:
        job.fit(policy.degree)
        return _judged(job.at(policy.degree), exact)
    floor = exact.h2_norm if exact is not None and exact.outcome == "ok" else None
    degrees = policy_degrees(policy, system)
    best, tried, history = auto_gamma(job.at, degrees, floor=floor,
                                      time_budget=policy.time_budget, fit=job.fit)
    msg = best.message
    if not best.certified:
        msg = (f"not certified up to degree {tried[-1]} (degrees tried {tried}); the LMIs "
               f"can only prove, this is not a refutation. Last: {msg}")
    best = replace(best, degrees_tried=tuple(tried), degree_history=_bound_rows(history),
                   message=msg)
    return _judged(best, exact)


def _bound_rows(history) -> tuple:
    """The degree search's rows with its ``gamma`` named ``h2_bound``."""
    return tuple({("h2_bound" if k == "gamma" else k): v for k, v in row.items()}
                 for row in history)


# ----------------------------------------------------------------------------- synthesis
class _Design(WindowFactors):
    """The H2 design programs of one system at one delay and degree."""

    def __init__(self, system, r, opts: SolverOptions, degree: int):
        self.system, self.r, self.opts, self.degree = system, r, opts, degree
        self.lsys = augmented_system(system, degree)
        self.wd = window_data(system, r, degree=degree)
        self.base = self.wd.as_dict()
        self.program = h2_synthesis_program(self.lsys)
        check_program_size(self.program, degree)
        self.solves = 0
        self.solve_time = 0.0

    def _solve(self, factory, data, level_of):
        try:
            prog, sol = _certified_solve(factory, data, self.opts, level_of)
        except SolverFailure:
            return None
        self.solves += 1
        self.solve_time += sol.solve_time_s
        return sol

    def design(self, *, eta1=1.0, eta2=0.0, eps=None, N=None, rounds=None):
        """(iterates, first solution) of (21), (H8), (H9) with the given tuning factors:
        every certified design [(design bound, K), ...] in order (empty when none).

        The first solve uses L = I in (H9); when it fails, the margin problem of (21),
        (H8) alone gives a start (X0, P~0).  Then up to ``rounds`` (default
        :data:`CCP_ROUNDS`) convex-concave rounds with L = X P~^{-1} of the last point,
        where (H9) is exact: the design bound cannot increase from round to round."""
        data = dict(self.base)
        if N is not None:
            data.update(N)
        else:
            data.update(factor_data(eta1, eta2, eps, self.lsys.rho))
        lsys = self.lsys

        def factory(lev, b):
            return h2_synthesis_program(lsys, level=lev, margin_bound=b)

        def trace_w(v):
            return float(np.trace(v["W"]))
        first = self._solve(factory, data, trace_w)
        best = self._design_point(first)  # (bound, K, X, P~)
        point = best
        iterates = [] if best is None else [best[:2]]
        if point is None:  # a stabilising start without the bound
            try:
                start = Solver(h2_synthesis_program(lsys, bound=False),
                               **self.opts.keywords).solve(data)
            except SolverFailure:
                start = None
            if start is not None:
                self.solves += 1
                self.solve_time += start.solve_time_s
                if start.certified and start.margin > start.margin_threshold(MARGIN_REL_TOL):
                    point = (np.inf, None, start.values["X"], start.values["P"])
        for _ in range(CCP_ROUNDS if rounds is None else rounds):
            if point is None:
                break
            try:
                L = point[2] @ np.linalg.inv(point[3])
            except np.linalg.LinAlgError:
                break
            nxt = self._design_point(self._solve(factory, {**data, "L": L}, trace_w))
            if nxt is None:
                break
            iterates.append(nxt[:2])
            improved = best is None or nxt[0] < best[0] * (1.0 - CCP_REL)
            if best is None or nxt[0] < best[0]:
                best = nxt
            if not improved:
                break
            point = nxt
        return iterates, first

    def _design_point(self, sol):
        """(design bound, K, X, P~) of a certified design solution, or None."""
        if sol is None or not sol.certified:
            return None
        X = sol.values["X"]
        try:
            Xi = np.linalg.inv(X)
        except np.linalg.LinAlgError:
            return None
        K = sol.values["V"] @ Xi
        b2 = h2_bound_squared(Xi.T @ sol.values["P"] @ Xi, self.system.B2)
        if not (math.isfinite(b2) and b2 >= 0 and np.all(np.isfinite(K))):
            return None
        return math.sqrt(b2), K, X, sol.values["P"]

    def analyze(self, K) -> Optional[float]:
        """The certified bound (49), (H4), (H6) of the closed loop under K (None if none)."""
        cl = self.lsys.closed_loop(K)
        sol = self._solve(lambda lev, b: h2_analysis_program(cl, level=lev, margin_bound=b),
                          dict(self.base), _gamma_of)
        return None if sol is None else _bound_from(sol, self.system.B2)

    def slack_tuning(self, K):
        """Matrix tuning factors from the full slack at K (None when not certified)."""
        data = {**self.base, "X": np.eye(self.system.n), "V": np.asarray(K, float)}
        lsys = self.lsys
        sol = self._solve(lambda lev, b: h2_slack_program(lsys, level=lev, margin_bound=b),
                          data, _gamma_of)
        if sol is None or not sol.certified:
            return None
        try:
            return h2_tuning_from_slack(sol.values, lsys.rho)
        except np.linalg.LinAlgError:
            return None


def synthesize_h2(system, r: float = None, *, tune=False, solver=None, degree=0,
                  check: bool = True) -> H2SynthesisResult:
    """Design u = K x minimising the certified H2 bound of the closed loop.

    Theorem 1's Projection Lemma and change of variables on the H2 conditions: (21),
    (H8) and the bound (H9) [[W, B2^T], [B2, X + X^T - P~]] > 0, trace(W) minimised;
    K = V X^{-1}.  Every candidate K is re-analysed with the slack-free (49), (H4), (H6)
    (less conservative) and the smallest certified bound is reported; the closed loop's
    roots and exact H2 norm judge it (docs/pages/h2.md).

    Parameters
    ----------
    system : DelaySystem or Problem
        The open loop with a control input B1, D2 = 0 (the paper's single delay).
    r : float, optional
        The delay (default the problem's).
    tune : bool or TuningOptions
        The tuning factors eta1, eta2, eps of (23) (default the paper's 1, 0, 0) and, with
        ``search``, a Nelder-Mead search over (eta1, eta2) within ``budget`` solves, then
        ``rounds`` rounds (default 3) of alternating slack analysis (matrix factors) and
        redesign.
    solver : SolverOptions or str, optional
    degree : DegreePolicy, int or "auto"
        The Legendre degree of every program; ``"auto"``: the best certified bound of
        degrees 0, 1, ... (until it stops improving by 0.1 %, the cap or time budget).
    check : bool
        Compute the closed loop's spectral abscissa and exact H2 norm.

    Returns
    -------
    H2SynthesisResult
        An infeasible design is a status, not an exception.

    Raises
    ------
    ValidationError, DimensionError, UnsupportedModelError, LimitError
        Invalid arguments, no B1 or no channel, D2 != 0 (the H2 norm of every closed loop
        is infinite), several delays, or a program beyond the limits.
    """
    system, r, _, _, _ = unpack(system, r)
    opts, policy = SolverOptions.parse(solver), DegreePolicy.parse(degree)
    tuning = TuningOptions.parse(tune)
    system.require_single_delay("H2 synthesis")
    _no_channel(system)
    if system.p == 0:
        from .._errors import DimensionError
        raise DimensionError("B1: synthesis needs a control input (B1 has no columns)")
    if np.any(np.asarray(system.D2) != 0):
        raise ValidationError("D2: H2 synthesis needs D2 = 0 (with D2 != 0 the H2 norm of "
                              "every closed loop is infinite: state feedback does not "
                              "change D2)")
    rho = system.rho
    eps = np.zeros(rho) if tuning.eps is None else np.asarray(tuning.eps, float)
    if eps.shape != (rho,):
        raise ValidationError(f"eps: expected {rho} values (one per basis function), got "
                              f"{eps.size}")
    check_tuning_factors(system, r, tuning.eta1, tuning.eta2, eps)

    def at(d):
        return _synthesize_at(system, r, opts, d, tuning, eps, check)
    if not policy.auto:
        return at(policy.degree)

    def fit(d):
        check_program_size(h2_synthesis_program(augmented_system(system, d)), d)
    best, tried, history = auto_gamma(at, policy_degrees(policy, system),
                                      time_budget=policy.time_budget, fit=fit)
    return replace(best, degrees_tried=tuple(tried), degree_history=_bound_rows(history))


def _labelled(label, iterates):
    """[(source, K, design bound)] of a design's iterates (the first, then its rounds)."""
    return [(label if k == 0 else f"{label}, convex-concave round {k}", K, b)
            for k, (b, K) in enumerate(iterates)]


def _synthesize_at(system, r, opts, degree, tuning: TuningOptions, eps, check):
    t0 = time.perf_counter()
    try:
        des = _Design(system, r, opts, degree)
    except (KrasovskiiError, KeyboardInterrupt, SystemExit):
        raise
    except Exception as exc:  # ill-scaled data: a status
        return H2SynthesisResult(None, None, None, False, Verdict.INCONCLUSIVE, None, None,
                                 None, r, degree, 0, opts.name, 0.0,
                                 time.perf_counter() - t0, EQ_H2_SYN, _data_failure(exc, r),
                                 degrees_tried=(degree,))
    candidates = []  # (source, K, design bound)
    eps_int = des.eps_internal(eps)
    its0, sol0 = des.design(eta1=tuning.eta1, eta2=tuning.eta2, eps=eps_int)
    factors = {"eta1": tuning.eta1, "eta2": tuning.eta2, "eps": eps.tolist()}
    label = "design (paper's factors)" if not tuning.search else "design (initial factors)"
    candidates += _labelled(label, its0)
    if tuning.search:
        from scipy.optimize import minimize
        J0 = kernel_integrals(system, r, internal=des)
        cache = {}

        def f(x):
            key = tuple(np.round(x, 12))
            if key not in cache:
                if not x[0] + x[1] + float(np.dot(eps_int[:J0.size], J0)) > 0:
                    cache[key] = (np.inf, None, None)  # cannot work (check_tuning_factors)
                else:
                    its, _ = des.design(eta1=x[0], eta2=x[1], eps=eps_int)
                    cache[key] = (min((b for b, _ in its), default=np.inf), its)
            return cache[key][0]
        x0 = np.array([tuning.eta1, tuning.eta2])
        minimize(f, x0, method="Nelder-Mead",
                 options={"maxfev": int(tuning.budget), "xatol": 1e-4, "fatol": 1e-6,
                          "initial_simplex": np.vstack([x0, x0 + [0.25, 0], x0 + [0, 0.25]])})
        xb = min(cache, key=lambda k: cache[k][0])
        if np.isfinite(cache[xb][0]):
            candidates += _labelled("design (tuned eta1, eta2)", cache[xb][1])
            factors.update(eta1=float(xb[0]), eta2=float(xb[1]))
        factors["scalar_search_solves"] = len(cache)
    if not candidates:
        verdict = Verdict.INFEASIBLE if sol0 is not None and \
            sol0.status == SolverStatus.INFEASIBLE else Verdict.INCONCLUSIVE
        msg = "the design LMIs (21), (H8), (H9) " + (
            "are infeasible" if verdict == Verdict.INFEASIBLE else
            f"gave no certified K ({_outcome(sol0)[1] if sol0 is not None else 'solver crash'})")
        return H2SynthesisResult(None, None, None, False, verdict, None, None, None, r,
                                 degree, des.program.decision_variables, opts.name,
                                 des.solve_time, time.perf_counter() - t0, EQ_H2_SYN, msg,
                                 tuning=factors, degrees_tried=(degree,))
    # re-analysis of every candidate, then alternation from the best
    history = []
    best = None  # (analysis bound, K, source, design bound)
    for source, Kc, bc in candidates:
        a = des.analyze(Kc)
        history.append({"source": source, "design_bound": bc, "analysis_bound": a})
        if a is not None and (best is None or a < best[0]):
            best = (a, Kc, source, bc)
    if tuning.search and best is not None:
        K = best[1]
        rounds = 3 if tuning.rounds is None else tuning.rounds
        for j in range(int(rounds)):
            N = des.slack_tuning(K)
            if N is None:
                break
            its, _ = des.design(N=N)
            if not its:
                break
            got = None
            for source, Kn, bn in _labelled(f"redesign round {j + 1} (matrix factors)", its):
                a = des.analyze(Kn)
                history.append({"source": source, "design_bound": bn, "analysis_bound": a})
                if a is not None and (got is None or a < got[0]):
                    got = (a, Kn, source, bn)
            if got is None:
                break
            if got[0] < best[0]:
                best = got
            K = got[1]
    factors["history"] = history
    factors["solves"] = des.solves
    if best is None:  # designs certified, but no re-analysis: keep the design's K, uncertified
        source, Kc, bc = candidates[0]
        return H2SynthesisResult(np.asarray(Kc), None, bc, False, Verdict.INCONCLUSIVE,
                                 None, None, None, r, degree, des.program.decision_variables,
                                 opts.name, des.solve_time, time.perf_counter() - t0,
                                 EQ_H2_SYN, "the re-analysis (49), (H4), (H6) of the "
                                 "designed K was not certified", tuning=factors,
                                 degrees_tried=(degree,))
    bound, K, source, bdes = best
    factors["source"] = source
    certified, msg = True, f"K from {source}; bound certified by the re-analysis (49), (H4), (H6)"
    abscissa = norm = err = None
    if check:
        exact = h2_norm(system.closed_loop(K), r)
        abscissa = float(exact.abscissa) if exact.stable is not None else None
        if exact.stable is False:
            certified = False
            msg += "; WARNING: the closed loop is not stable by its characteristic roots"
        elif exact.outcome == "ok":
            norm, err = float(exact.h2_norm), float(exact.h2_error_estimate)
            if norm > bound * (1 + CONTRADICTION_REL) + err:
                certified = False
                msg += (f"; WARNING: exact H2 norm {norm:.8g} exceeds the certified bound: "
                        "contradiction, please report")
        else:
            msg += f"; closed-loop H2 norm unknown: {exact.reason}"
    return H2SynthesisResult(np.asarray(K), bound if certified else None, bdes, certified,
                             Verdict.FEASIBLE if certified else Verdict.INCONCLUSIVE,
                             abscissa, norm, err, r, degree, des.program.decision_variables,
                             opts.name, des.solve_time, time.perf_counter() - t0, EQ_H2_SYN,
                             msg, tuning=factors, degrees_tried=(degree,))
