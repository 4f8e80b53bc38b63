"""H-infinity estimators (issue 18): design L of

    x^' = A1 x^ + A2 x^(t-r) + int A3~ x^ + B1 u + L (y - y^),
    z^  = C1 x^ + C2 x^(t-r) + int C3~ x^ + D1 u                                    (E2)

minimising the certified L2 gain from w to the estimation error z - z^, by the LMI (E5)
of :mod:`krasovskii._lmi.estimator` (the dual of Theorem 1: the slack W of (41) on the
left, Y = W L), and judge the error system (E3) like every closed loop: its spectral
abscissa by the characteristic roots, its true L2 gain sup_w sigma_max(G_e(i w)) (never
above the certified gamma, else the design is not certified), and a simulation
(:meth:`EstimatorResult.simulate`).  The derivation is in ``docs/pages/estimators.md``.

Every design is re-certified as a synthesis is: the returned L is re-analysed by the
slack-free (33)+(49) of its error system, and the reported gamma is the smaller certified
bound.  ``tune=True`` searches the scalar factors (eta1, eta2, eps) of (23) and then
alternates: the full slack (40) of the current error system gives matrix factors (E7)
with which (E5) holds at the same gamma, so each redesign can only improve.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Optional

import numpy as np

from .._errors import KrasovskiiError, SolverFailure, ValidationError
from .._lmi.augmented import as_degree, augmented_system
from .._lmi.data import window_data
from .._lmi.dissipative import slack_program
from .._lmi.estimator import ESTIMATOR_EQUATIONS, estimator_program, factors_from_slack
from .._lmi.solve import MARGIN_REL_TOL, Solver, SolverStatus
from .._model.measurement import Measurement
from .._model.supply import SupplyRate
from .._model.system import DelaySystem
from .._serial import JsonLayout, Serialised
from .._threads import with_single_threaded_blas
from .checks import gain_check, spectral_check
from .degree import check_program_size
from .dissipativity import analyze_dissipativity, solve_certified
from .floors import gamma_floor
from .options import DegreePolicy, SolverOptions, TuningOptions, unpack
from .results import CertifiedAnswer, Verdict, format_table
from .tuning import WindowFactors, factor_data, kernel_integrals

__all__ = ["design_estimator", "EstimatorResult", "error_system", "EstimatorDesigner",
           "measurement_of"]

#: the other starts of eta1 (eta2 = eps = 0) when the first design gives no certified L
OTHER_ETA1 = (0.2, 5.0)
#: relative back-offs of gamma and trace bounds of the functional tried by
#: :meth:`EstimatorDesigner._ladder` (the smallest gamma first)
BACKOFF = (1e-3, 1e-2, 3e-2, 1e-1)
BOUNDS = (1.0, 10.0, 100.0, 1000.0)


# ----------------------------------------------------------------------------- the model
def measurement_of(system, measurement, problem_measurement=None) -> Measurement:
    """The measurement to use: the explicit one, else the problem's; checked against
    ``system`` (one-line errors naming ``measurement.<field>``)."""
    m = measurement if measurement is not None else problem_measurement
    if m is None:
        raise ValidationError("measurement: expected a Measurement (y = Cy1 x + Cy2 x(t-r) "
                              "+ int Cy3~ x + Dy w; a system file's [measurement] table), "
                              "got none")
    if isinstance(m, dict):
        return Measurement.from_dict(m, system)
    if not isinstance(m, Measurement):
        raise ValidationError(f"measurement: expected a Measurement, got {type(m).__name__}")
    return m.for_system(system)


def error_system(system: DelaySystem, measurement: Measurement, L) -> DelaySystem:
    """The estimation error system (E3) of the estimator (E2) with gain L.

    e' = (A1 - L Cy1) e + (A2 - L Cy2) e(t-r) + int (A3 - L Cy3)(m (x) I) e + (B2 - L Dy) w,
    z - z^ = C1 e + C2 e(t-r) + int C3 (m (x) I) e + D2 w.

    Parameters
    ----------
    system : DelaySystem
        The plant (the paper's single-delay model).
    measurement : Measurement
    L : (n, ny) array_like

    Returns
    -------
    DelaySystem
        Without a control input (the input u cancels in the error).
    """
    from .._validate import as_matrix
    system.require_single_delay("the estimation error system")
    meas = measurement.for_system(system)
    L = as_matrix(L, "L", (system.n, meas.ny))
    n = system.n
    return DelaySystem(A1=system.A1 - L @ meas.C1, A2=system.A2 - L @ meas.C2,
                       A3=system.A3 - L @ meas.C3, B1=np.zeros((n, 0)),
                       B2=system.B2 - L @ meas.D2, C1=system.C1, C2=system.C2,
                       C3=system.C3, D1=np.zeros((system.m, 0)), D2=system.D2,
                       basis=system.basis)


def _stacked(system, meas) -> DelaySystem:
    """The plant with the output [z; y] (no input): its window data carry C3 and Cy3 in
    the very basis (and rounding) of A3."""
    return DelaySystem(A1=system.A1, A2=system.A2, A3=system.A3, B2=system.B2,
                       C1=np.vstack([system.C1, meas.C1]), C2=np.vstack([system.C2, meas.C2]),
                       C3=np.vstack([system.C3, meas.C3]), D2=np.vstack([system.D2, meas.D2]),
                       basis=system.basis)


def _plant(system) -> DelaySystem:
    """The plant without its control input (the error does not see u)."""
    return DelaySystem(A1=system.A1, A2=system.A2, A3=system.A3, B2=system.B2,
                       C1=system.C1, C2=system.C2, C3=system.C3, D2=system.D2,
                       basis=system.basis)


# ----------------------------------------------------------------------------- result
def degree_text(degree, tried) -> str:
    """"2" or "2 (tried 0, 1, 2)" for the degree row of a table."""
    tried = tuple(tried or ())
    if len(tried) > 1:
        return f"{degree} (tried {', '.join(str(d) for d in tried)})"
    return str(degree)


@dataclass(frozen=True, eq=False)
class EstimatorResult(CertifiedAnswer, Serialised):
    """An H-infinity estimator (E2) with gain L and the judges of its error system (E3).

    Attributes
    ----------
    verdict : Verdict
        FEASIBLE when an L was found whose LMI certificate holds.
    L : ndarray or None
        The gain (n x ny).
    gamma : float or None
        The smallest certified bound on the L2 gain from w to z - z^ for this L:
        min(gamma_design, gamma_analysis).
    gamma_design : float or None
        The bound of the design LMIs (49)+(E5) that produced L.
    gamma_analysis : float or None
        The bound of the slack-free re-analysis (33)+(49) of the error system.
    certified : bool
        An LMI certificate holds, the error system's spectral abscissa is known and
        negative, and gamma is not below its true L2 gain.
    error_abscissa : float or None
        The spectral abscissa of the error system (E3) (characteristic roots).
    error_l2_gain : float or None
        Its true L2 gain sup_w sigma_max(G_e(i w)) (an independent judge of gamma).
    degree, degrees_tried, degree_history :
        The Legendre degree of the LMIs used, those tried (``degree="auto"``), one
        record per degree tried.
    gamma_floor : float or None
        sigma_max(D2): no estimator has a smaller error gain (L cannot act on D2).
    decision_variables : int
    solve_time_s, wall_time_s : float
    r : float
        The delay (JSON key "delay").
    solver : str
    tuning : dict
        The tuning factors used, the source of L and the search's history.
    message : str
    equations : str
    error_system : DelaySystem or None
        The error system (E3) of L (not in ``to_dict``); :meth:`simulate` integrates it.
    status : Status
        CERTIFIED, INFEASIBLE or UNKNOWN.
    why : str
        The message.
    """

    verdict: Verdict
    L: Optional[np.ndarray]
    gamma: Optional[float]
    gamma_design: Optional[float]
    gamma_analysis: Optional[float]
    certified: bool
    error_abscissa: Optional[float]
    error_l2_gain: Optional[float]
    degree: int
    decision_variables: int
    solve_time_s: float
    wall_time_s: float
    r: float
    solver: str
    degrees_tried: tuple = ()
    degree_history: tuple = ()
    gamma_floor: Optional[float] = None
    tuning: dict = field(default_factory=dict)
    message: str = ""
    equations: str = ESTIMATOR_EQUATIONS
    error_system: Optional[DelaySystem] = field(default=None, repr=False)

    _json = JsonLayout(keys={"r": "delay"}, omit=("error_system",),
                       convert={"degrees_tried": lambda v, res: [int(d) for d in (
                           v or (res.degree,))]})

    @property
    def why(self) -> str:
        """The message (``status``: CERTIFIED for an L whose certificate and judges all
        hold, see :attr:`certified`, INFEASIBLE or UNKNOWN)."""
        return self.message

    def simulate(self, T, *, w=None, history=1.0, integrator=None):
        """Simulate the error system (E3) from an initial error history.

        Parameters
        ----------
        T : float
            The final time.
        w : callable, optional
            The disturbance t -> (q,) (default zero).
        history : float, array_like or callable
            The initial error e = x - x^ on [-r, 0] (default 1 in every component), as in
            :func:`~krasovskii._judges.simulation.simulate`.
        integrator : IntegratorOptions, optional

        Returns
        -------
        SimulationResult
            The trajectory of e; ``z`` of its output is z - z^.
        """
        if self.error_system is None:
            raise ValidationError("L: no estimator gain to simulate (the design gave none)")
        from .._judges.simulation import simulate
        return simulate(self.error_system, self.r, T, w=w, history=history,
                        integrator=integrator)

    def __str__(self):
        f = lambda x: "-" if x is None else f"{x:.6g}"  # noqa: E731
        from .._display import format_matrix
        rows = [("verdict", self.verdict.value), ("design", self.equations),
                ("L", "-" if self.L is None else format_matrix(self.L)),
                ("gamma (certified)", f(self.gamma)), ("gamma design", f(self.gamma_design)),
                ("gamma re-analysis", f(self.gamma_analysis)),
                ("gamma floor (w -> inf)", f(self.gamma_floor)),
                ("certified", str(self.certified)),
                ("degree", degree_text(self.degree, self.degrees_tried)),
                ("error abscissa", f(self.error_abscissa)),
                ("error L2 gain", f(self.error_l2_gain)),
                ("decision variables", str(self.decision_variables)),
                ("solve time", f"{self.solve_time_s * 1e3:.1f} ms"), ("delay r", f"{self.r:g}"),
                ("note", self.message)]
        return format_table("H-infinity estimator", rows)


# ----------------------------------------------------------------------------- designer
class EstimatorDesigner(WindowFactors):
    """The estimator programs of one plant and measurement at one delay and degree.

    Parameters
    ----------
    system : DelaySystem
        The plant (single delay), with an output z and a disturbance w.
    measurement : Measurement
        Checked against ``system``.
    r : float
        A validated delay.
    solver : SolverOptions
    degree : int
    gain_bound : float, optional
        kappa: the design keeps ||L||_2 < kappa by (E8).
    """

    def __init__(self, system, measurement, r, solver: SolverOptions, degree: int,
                 gain_bound=None):
        self.system, self.meas, self.r = system, measurement, float(r)
        self.gain_bound = gain_bound
        self.degree = as_degree(degree, allow_auto=False)
        self.supply = SupplyRate.l2_gain()
        self.opts = solver
        self.kw = solver.keywords
        plant = _plant(system)
        self.lsys = augmented_system(plant, self.degree)
        self.lmeas = Measurement(C1=measurement.C1, C2=measurement.C2, D2=measurement.D2,
                                 C3=augmented_system(_stacked(system, measurement),
                                                     self.degree).C3[system.m:])
        self.wd = window_data(_stacked(system, measurement), self.r, degree=self.degree)
        base = self.wd.as_dict()
        m = system.m
        base["C3"], base["Cy3"] = self.wd.C3[:m], self.wd.C3[m:]
        self.base = base
        self.program = self._factory(self.supply, None)
        check_program_size(self.program, self.degree)
        self._solver = Solver(self.program, **self.kw)
        self.solves, self.solve_time = 0, 0.0

    def _factory(self, supply, bound):
        return estimator_program(self.lsys, self.lmeas, supply, margin_bound=bound,
                                 gain_bound=self.gain_bound)

    def design(self, *, eta1=1.0, eta2=0.0, eps=None, N=None):
        """Solve (49)+(E5) at scalar factors (``eps`` in the orthonormal basis) or matrix
        factors ``N``; the certified back-off of :func:`solve_certified` when needed."""
        data = dict(self.base)
        if N is not None:
            data.update(N)
        else:
            data.update(factor_data(eta1, eta2, eps, self.lsys.rho))
        try:
            sol = self._solver.solve(data)
            self.solves += 1
            self.solve_time += sol.solve_time_s
            if not sol.certified:
                first = sol
                _, sol, _ = solve_certified(self._factory, self.supply, data,
                                            first=(self.program, sol), **self.kw)
                self.solves += 1
                self.solve_time += sol.solve_time_s
                if not sol.certified:
                    sol = self._ladder(first, data) or sol
        except SolverFailure:
            return None
        return sol

    def _ladder(self, first, data):
        """Certify near the minimiser's gamma* when the back-off of :func:`solve_certified`
        did not: the margin problem at gamma* (1 + f) with the functional's trace bounded by
        ``bound``, f in :data:`BACKOFF` (outer) and ``bound`` in :data:`BOUNDS` (inner).

        Without measurement noise (Dy = 0) the infimum of gamma is often approached only as
        L -> infinity (a high-gain observer): the minimiser's variables are then ~1e4-1e5
        and its point cannot be certified; a bounded functional keeps L moderate at a gamma
        a few per mille above gamma*.  The first certified answer (the smallest gamma)
        wins; None when none is.
        """
        if first.status not in (SolverStatus.SOLVED, SolverStatus.INACCURATE) or \
                "gamma" not in first.values:
            return None
        g0 = float(first.values["gamma"][0, 0])
        if not (np.isfinite(g0) and g0 > 0):
            return None
        for f in BACKOFF:
            g = g0 * (1 + f)
            for bound in BOUNDS:
                prog = self._factory(SupplyRate.l2_gain(g), bound)
                sol = Solver(prog, **self.kw).solve(data)
                self.solves += 1
                self.solve_time += sol.solve_time_s
                if sol.certified and sol.margin > sol.margin_threshold(MARGIN_REL_TOL):
                    return replace(sol, values={**sol.values, "gamma": np.array([[g]])},
                                   message=f"{sol.message}; certified at gamma = {g:.9g} "
                                           f"(functional trace <= {bound:g}), backed off "
                                           f"from the minimiser's {g0:.9g}")
        return None

    @staticmethod
    def gain(sol):
        """L = W^{-1} Y (E6)."""
        return np.linalg.solve(sol.values["W"], sol.values["Y"])

    def error_system(self, L):
        return error_system(self.system, self.meas, L)

    def analyze(self, L):
        """The slack-free re-analysis (33)+(49) of the error system at this degree."""
        try:
            return analyze_dissipativity(self.error_system(L), self.r, supply=self.supply,
                                         solver=self.opts, degree=self.degree, check=False)
        except (SolverFailure, np.linalg.LinAlgError):
            return None

    def slack_factors(self, L):
        """The matrix factors (E7) from the full slack (40) of the error system of L."""
        err = self.error_system(L)
        lerr = augmented_system(err, self.degree)
        data = {**window_data(err, self.r, degree=self.degree).as_dict(),
                "X": np.eye(self.system.n), "V": np.zeros((0, self.system.n))}
        try:
            _, sol, _ = solve_certified(
                lambda sup, b: slack_program(lerr, sup, margin_bound=b), self.supply, data,
                **self.kw)
        except SolverFailure:
            return None
        self.solves += 1
        self.solve_time += sol.solve_time_s
        if sol.status not in (SolverStatus.SOLVED, SolverStatus.INACCURATE) or not sol.certified:
            return None
        try:
            N = factors_from_slack(sol.values, lerr.rho)
        except np.linalg.LinAlgError:
            return None
        return N if all(np.all(np.isfinite(v)) for v in N.values()) else None


def _certified_gamma(sol):
    if sol is None or sol.status not in (SolverStatus.SOLVED, SolverStatus.INACCURATE) \
            or not sol.certified:
        return None
    return float(sol.values["gamma"][0, 0])


def _check_factors(system, r, eta1, eta2, eps):
    """The necessary condition of the factors (as for Theorem 1): on the vectors with
    x' = -(eta1 x + eta2 x(t-r) + sum eps_i (int M x)_i) the slack term of (E5) vanishes and
    (E5) is (52) for y' = -eta1 y - eta2 y(t-r) - sum eps_i int m_i y, which must then be
    stable: eta1 + eta2 + sum_i eps_i int m_i > 0 (see
    :func:`~krasovskii._tasks.tuning.check_tuning_factors`)."""
    J0 = kernel_integrals(system, r)
    val = float(eta1) + float(eta2) + float(np.dot(np.asarray(eps, float), J0))
    if val > 0:
        return
    raise ValidationError(
        f"eta1, eta2, eps: eta1 + eta2 + sum_i eps_i int_-r^0 m_i = {val:.6g} <= 0 can never "
        f"be feasible: the estimator LMI (E5) implies that y' = -eta1 y - eta2 y(t-r) - "
        f"sum_i eps_i int m_i(tau) y(t+tau) dtau is stable, which needs that sum > 0")


# ----------------------------------------------------------------------------- the task
@with_single_threaded_blas
def design_estimator(problem_or_system, r: float = None, *, measurement=None, solver=None,
                     degree=0, tune=False, gain_bound=None,
                     check: bool = True) -> EstimatorResult:
    """Design an H-infinity estimator (E2): L minimising the certified L2 gain w -> z - z^.

    Parameters
    ----------
    problem_or_system : Problem or DelaySystem
        The plant (the paper's single-delay model, with an output z and a disturbance w),
        or a :class:`~krasovskii._tasks.options.Problem` (a system file's ``.problem``,
        whose ``[measurement]`` and delay fill in what is not given).
    r : float, optional
        The delay (validated here); default the problem's.
    measurement : Measurement, optional
        The measured output y (default the problem's; required).
    solver : SolverOptions or str, optional
    degree : DegreePolicy, int or "auto"
        The Legendre degree of every LMI of the design (0: the paper's functional);
        ``"auto"``: 0, 1, ... until gamma reaches the floor sigma_max(D2), stops improving,
        the cap or the time budget.
    tune : bool or TuningOptions
        ``True``: Nelder-Mead over the scalar factors (eta1, eta2, eps) of (23) within the
        budget of SDP solves, then alternating analysis and redesign with the matrix
        factors (E7); ``False``: one design at eta1 = 1, eta2 = eps = 0 (other starts
        eta1 = 0.2, 5 only when it gives no certified L).
    gain_bound : float, optional
        kappa > 0: only gains with ||L||_2 < kappa (the LMI (E8), a sufficient condition).
        Without measurement noise (Dy = 0) the infimum of gamma is often approached only
        as ||L|| -> infinity (a high-gain observer); a bound keeps L usable and the judges
        within their limits, at a higher gamma.
    check : bool
        Judge the error system: spectral abscissa and true L2 gain.

    Returns
    -------
    EstimatorResult
        An infeasible design is a status, not an exception.

    Raises
    ------
    ValidationError
        No measurement, no output z or no disturbance w (no L2 gain to minimise), a
        measurement of the wrong shape (one line naming ``measurement.<field>``).
    UnsupportedModelError
        A system with further delays or kernel segments.
    """
    from .options import Problem
    pm = problem_or_system.measurement if isinstance(problem_or_system, Problem) else None
    system, r, _, _, _ = unpack(problem_or_system, r)
    system.require_single_delay("the estimator design")
    meas = measurement_of(system, measurement, pm)
    if system.m == 0:
        raise ValidationError("C1: the estimator minimises the L2 gain from w to z - z^, "
                              "and the system has no output z")
    if system.q == 0:
        raise ValidationError("B2: the estimator minimises the L2 gain from w to z - z^, "
                              "and the system has no disturbance w")
    opts, policy = SolverOptions.parse(solver), DegreePolicy.parse(degree)
    tuning = TuningOptions.parse(tune)
    rho = system.rho
    eps = np.zeros(rho) if tuning.eps is None else np.asarray(tuning.eps, float)
    if eps.shape != (rho,):
        raise ValidationError(f"eps: expected {rho} values (one per basis function), got "
                              f"{eps.size}")
    _check_factors(system, r, tuning.eta1, tuning.eta2, eps)
    if gain_bound is not None:
        from .._validate import as_positive
        gain_bound = as_positive(gain_bound, "gain_bound")
    floor = gamma_floor(system, SupplyRate.l2_gain())

    def at(d):
        return _design_at(system, meas, r, opts, d, tuning, eps, check, floor, gain_bound)

    if not policy.auto:
        return at(policy.degree)
    from .degree import auto_degrees, auto_gamma
    degrees = auto_degrees(system, policy.max_degree)
    best, tried, history = auto_gamma(at, degrees, floor=floor, time_budget=policy.time_budget)
    return replace(best, degrees_tried=tuple(tried), degree_history=tuple(history))


def _failed(system, r, opts, degree, floor, t0, message, verdict=Verdict.INCONCLUSIVE,
            dv=0, des=None):
    return EstimatorResult(verdict=verdict, L=None, gamma=None, gamma_design=None,
                           gamma_analysis=None, certified=False, error_abscissa=None,
                           error_l2_gain=None, degree=degree, decision_variables=dv,
                           solve_time_s=des.solve_time if des else 0.0,
                           wall_time_s=time.perf_counter() - t0, r=r, solver=opts.name,
                           degrees_tried=(degree,), gamma_floor=floor, message=message)


def _design_at(system, meas, r, opts, degree, tuning, eps, check, floor,
               gain_bound=None) -> EstimatorResult:
    t0 = time.perf_counter()
    try:
        des = EstimatorDesigner(system, meas, r, opts, degree, gain_bound)
    except (KrasovskiiError, KeyboardInterrupt, SystemExit):
        raise
    except Exception as exc:  # the LMI data cannot be computed (ill-scaled): a status
        return _failed(system, r, opts, degree, floor, t0, f"the LMI data at r = {r:g} "
                       f"could not be computed ({type(exc).__name__}: {exc})")
    dv = des.program.decision_variables
    history, rec = [], {}  # rec: id(L) -> {"L", "design", "analysis"}
    best = None  # (gamma, L, source)

    def consider(gamma, L, source, kind):
        nonlocal best
        if gamma is None or L is None:
            return
        history.append({"source": source, "gamma": gamma})
        r_ = rec.setdefault(id(L), {"L": L})
        r_[kind] = min(gamma, r_.get(kind, np.inf))
        if best is None or gamma < best[0] - 1e-12:
            best = (gamma, L, source)

    eps_int = des.eps_internal(eps)
    factors = {"eta1": tuning.eta1, "eta2": tuning.eta2, "eps": eps.tolist(),
               "gain_bound": gain_bound}
    starts = [(tuning.eta1, tuning.eta2, eps_int, "design (given factors)")]
    starts += [(e, 0.0, np.zeros_like(eps_int), f"design (eta1 = {e:g})") for e in OTHER_ETA1
               if not (e == tuning.eta1 and tuning.eta2 == 0 and not np.any(eps))]
    first_msg = None
    for e1, e2, ep, label in starts:
        sol = des.design(eta1=e1, eta2=e2, eps=ep)
        g = _certified_gamma(sol)
        if g is not None:
            L0 = des.gain(sol)
            consider(g, L0, label, "design")
            factors.update(eta1=float(e1), eta2=float(e2), eps=des.eps_user(ep).tolist())
            break
        if first_msg is None:
            first_msg = ("solver error" if sol is None else
                         f"{sol.status.value}" + ("" if sol.certified else
                                                  ", float64 re-check failed"))
    if best is None:
        verdict = Verdict.INFEASIBLE if first_msg == "infeasible" else Verdict.INCONCLUSIVE
        return _failed(system, r, opts, degree, floor, t0,
                       f"no certified estimator gain: the design LMIs (49)+(E5) gave "
                       f"{first_msg} at eta1 = {tuning.eta1:g}, and the other starts eta1 = "
                       f"{', '.join(f'{e:g}' for e in OTHER_ETA1)} none either", verdict, dv,
                       des)
    if tuning.search:
        _scalar_search(des, tuning, factors, consider, best)
    # re-analysis of the best design, then alternation from it
    L = best[1]
    a = des.analyze(L)
    if a is not None and a.certified and a.gamma is not None:
        consider(a.gamma, L, "re-analysis (33)+(49) of the design", "analysis")
    if tuning.search:
        rounds = (3 if degree == 0 else 6) if tuning.rounds is None else tuning.rounds
        done = 0
        for j in range(int(rounds)):
            N = des.slack_factors(best[1])
            if N is None:
                break
            sol = des.design(N=N)
            g = _certified_gamma(sol)
            if sol is None or not np.all(np.isfinite(sol.values.get("W", np.nan))):
                break
            try:
                Ln = des.gain(sol)
            except np.linalg.LinAlgError:
                break
            consider(g, Ln, f"redesign round {j + 1} (matrix factors (E7))", "design")
            a = des.analyze(Ln)
            ga = a.gamma if a is not None and a.certified else None
            consider(ga, Ln, f"re-analysis round {j + 1}", "analysis")
            done += 1
            if g is None and ga is None:
                break
        factors["rounds"] = done
    gamma, L, source = best
    bounds = rec.get(id(L), {})
    factors.update(source=source, history=history, solves=des.solves)
    err = des.error_system(L)
    msg = f"L from {source}"
    abscissa = l2 = None
    ok = True
    if check:
        spec = spectral_check(err, r)
        abscissa = spec.abscissa if spec.known else None
        ok = spec.stable
        if not spec.known:
            msg += f"; {spec.describe('error-system spectrum')}"
        elif spec.unstable:
            msg += ("; WARNING: error system not stable by its characteristic roots "
                    "(contradicts the certificate, please report)")
        else:
            g = gain_check(err, r, spec)
            if not g.known:
                ok = False
                msg += f"; error-system L2 gain unknown: {g.reason}"
            else:
                l2 = g.gain
                if l2 > gamma * (1 + 1e-6):
                    ok = False
                    msg += (f"; WARNING: true L2 gain {l2:.6g} exceeds the certified gamma "
                            f"{gamma:.6g} (please report)")
    return EstimatorResult(verdict=Verdict.FEASIBLE, L=np.asarray(L), gamma=float(gamma),
                           gamma_design=bounds.get("design"),
                           gamma_analysis=bounds.get("analysis"), certified=bool(ok),
                           error_abscissa=abscissa, error_l2_gain=l2, degree=des.degree,
                           decision_variables=dv, solve_time_s=des.solve_time,
                           wall_time_s=time.perf_counter() - t0, r=r, solver=opts.name,
                           degrees_tried=(des.degree,), gamma_floor=floor, tuning=factors,
                           message=msg, equations=des.program.equations, error_system=err)


def _scalar_search(des, tuning, factors, consider, best):
    """Nelder-Mead over (eta1, eta2, eps~) within the budget (infeasible factors skipped)."""
    from scipy.optimize import minimize
    rho = des.system.rho
    x0 = np.concatenate([[factors["eta1"], factors["eta2"]],
                         des.eps_internal(factors["eps"])[:rho]])
    J0 = kernel_integrals(des.system, des.r, internal=des)
    cache = {}

    def f(x):
        key = tuple(np.round(x, 12))
        if key not in cache:
            if not x[0] + x[1] + float(np.dot(x[2:], J0)) > 0:
                cache[key] = (np.inf, None)
            else:
                sol = des.design(eta1=x[0], eta2=x[1], eps=x[2:])
                g = _certified_gamma(sol)
                cache[key] = (np.inf if g is None else g, sol)
        return cache[key][0]

    step = np.full(x0.size, 0.25)
    simplex = np.vstack([x0] + [x0 + np.diag(step)[i] for i in range(x0.size)])
    minimize(f, x0, method="Nelder-Mead", options={"maxfev": int(tuning.budget),
                                                   "initial_simplex": simplex,
                                                   "xatol": 1e-4, "fatol": 1e-6})
    xb = min(cache, key=lambda k: cache[k][0])
    gb, sb = cache[xb]
    if np.isfinite(gb) and gb < best[0]:
        xb = np.asarray(xb)
        factors.update(eta1=float(xb[0]), eta2=float(xb[1]), eps=des.eps_user(xb[2:]).tolist())
        consider(gb, des.gain(sb), "design (tuned scalar factors)", "design")
    factors["scalar_search_solves"] = len(cache)
