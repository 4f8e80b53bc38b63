"""Observer-based output feedback (issue 18): u = K x^, with K the state-feedback design
(Theorem 1) and x^ the H-infinity estimator (E2) of gain L.

The loop of plant and observer is a system of the paper's form with 2n states [x; x^]
and the plant's kernel basis m(tau) (E9):

    A1_o = [[A1, B1 K], [L Cy1, A1 + B1 K - L Cy1]],   A2_o = [[A2, 0], [L Cy2, A2 - L Cy2]],
    A3_o,i = [[A3_i, 0], [L Cy3_i, A3_i - L Cy3_i]]   (one 2n x 2n block per function m_i),
    B2_o = [B2; L Dy],   C1_o = [C1, D1 K],   C2_o = [C2, 0],   C3_o,i = [C3_i, 0],   D2_o = D2,

with A3_o = [A3_o,1, ..., A3_o,rho] in the (m (x) I_2n) layout of Assumption 1.  In the
coordinates [x; e], e = x - x^ (an involution T = [[I, 0], [I, -I]]), every matrix is block
upper triangular with the closed loop (3) under u = K x and the error system (E3) on the
diagonal, so det Delta_o(s) = det Delta_K(s) det Delta_L(s) (E10): the spectrum of the
loop is the union of the two designs' spectra (the separation principle, exact for this
delay structure because the observer copies it).  What is *not* inherited: neither
design's gamma bounds the loop's L2 gain from w to z; the loop gets its own certificate,
(33)+(49) on the 2n states (:func:`design_output_feedback`, ``gamma``), and its true
gain is computed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .._errors import ValidationError
from .._model.system import DelaySystem
from .._serial import JsonLayout, Serialised
from .._status import Status, raise_unless
from .._threads import with_single_threaded_blas
from .checks import gain_check, spectral_check
from .estimator import EstimatorResult, design_estimator, measurement_of
from .options import DegreePolicy, SolverOptions, TuningOptions, unpack
from .results import SynthesisResult, format_table

__all__ = ["observer_loop", "design_output_feedback", "OutputFeedbackResult"]


def observer_loop(system: DelaySystem, measurement, K, L) -> DelaySystem:
    """The 2n-state loop (E9) of the plant and the observer (E2) under u = K x^.

    Parameters
    ----------
    system : DelaySystem
        The plant (single delay) with a control input B1.
    measurement : Measurement
    K : (p, n) array_like
        The state-feedback gain (applied to the estimate).
    L : (n, ny) array_like
        The estimator gain.

    Returns
    -------
    DelaySystem
        States [x; x^] (2n), the plant's basis, disturbance w and output z; no input.
    """
    from .._validate import as_matrix
    system.require_single_delay("the observer-based loop")
    meas = measurement.for_system(system)
    n, rho, m, ny = system.n, system.rho, system.m, meas.ny
    K = as_matrix(K, "K", (system.p, n))
    L = as_matrix(L, "L", (n, ny))
    Z = np.zeros((n, n))
    BK = system.B1 @ K
    A1 = np.block([[system.A1, BK], [L @ meas.C1, system.A1 + BK - L @ meas.C1]])
    A2 = np.block([[system.A2, Z], [L @ meas.C2, system.A2 - L @ meas.C2]])
    A3, C3 = [], []
    for i in range(rho):
        cols = slice(i * n, (i + 1) * n)
        Ai, Ci, Yi = system.A3[:, cols], system.C3[:, cols], meas.C3[:, cols]
        A3.append(np.block([[Ai, Z], [L @ Yi, Ai - L @ Yi]]))
        C3.append(np.hstack([Ci, np.zeros((m, n))]))
    return DelaySystem(A1=A1, A2=A2, A3=np.hstack(A3), B1=np.zeros((2 * n, 0)),
                       B2=np.vstack([system.B2, L @ meas.D2]),
                       C1=np.hstack([system.C1, system.D1 @ K]),
                       C2=np.hstack([system.C2, np.zeros((m, n))]), C3=np.hstack(C3),
                       D1=np.zeros((m, 0)), D2=system.D2, basis=system.basis)


@dataclass(frozen=True, eq=False)
class OutputFeedbackResult(Serialised):
    """An observer-based output feedback u = K x^ and the judges of its 2n-state loop.

    Attributes
    ----------
    K : ndarray or None
        The state-feedback gain (Theorem 1), applied to the estimate.
    L : ndarray or None
        The estimator gain (E5).
    closed_loop_abscissa : float or None
        The spectral abscissa of the 2n-state loop (E9), by its characteristic roots.
    l2_gain : float or None
        Its true L2 gain from w to z, sup_w sigma_max(G_o(i w)).
    gamma : float or None
        A certified bound on that gain: (33)+(49) on the 2n-state loop (None when not
        asked or not certified).  Neither design's gamma is one.
    certified : bool
        Both designs are certified, the loop is stable by its roots, the separation (E10)
        checks, and gamma (when found) is not below the true gain.  A loop whose gamma
        could not be certified can still be certified (the note says so): gamma is an
        extra certificate, not part of the design.
    state_feedback_abscissa, error_abscissa : float or None
        The abscissae of the two designs' systems (closed loop under u = K x, error (E3)).
    separation_error : float or None
        |closed_loop_abscissa - max(state_feedback_abscissa, error_abscissa)| (E10).
    state_feedback : SynthesisResult
        The design of K (JSON: its gamma as ``state_feedback_gamma``).
    estimator : EstimatorResult
        The design of L (JSON: its gamma as ``estimator_gamma``).
    degree : int
    r : float
        The delay (JSON key "delay").
    wall_time_s : float
    message : str
    loop : DelaySystem or None
        The 2n-state loop (not in ``to_dict``); :meth:`simulate` integrates it.
    status : Status
        CERTIFIED, INFEASIBLE or UNKNOWN.
    why : str
        The message.
    """

    K: Optional[np.ndarray]
    L: Optional[np.ndarray]
    closed_loop_abscissa: Optional[float]
    l2_gain: Optional[float]
    gamma: Optional[float]
    certified: bool
    state_feedback_abscissa: Optional[float]
    error_abscissa: Optional[float]
    separation_error: Optional[float]
    state_feedback: Optional[SynthesisResult]
    estimator: Optional[EstimatorResult]
    degree: int
    r: float
    wall_time_s: float
    message: str = ""
    infeasible: bool = False
    loop: Optional[DelaySystem] = field(default=None, repr=False)

    _json = JsonLayout(keys={"r": "delay"},
                       omit=("loop", "state_feedback", "estimator", "infeasible"),
                       extra={"state_feedback_gamma": lambda res: None if res.state_feedback
                              is None else res.state_feedback.gamma,
                              "estimator_gamma": lambda res: None if res.estimator is None
                              else res.estimator.gamma})

    @property
    def status(self) -> Status:
        """CERTIFIED (every check of :attr:`certified` holds), INFEASIBLE (a design found
        no gain because its LMIs are infeasible) or UNKNOWN."""
        if self.certified:
            return Status.CERTIFIED
        return Status.INFEASIBLE if self.infeasible else Status.UNKNOWN

    @property
    def why(self) -> str:
        """The message."""
        return self.message

    def raise_for_status(self):
        """Return self when the status is CERTIFIED, else raise
        :class:`~krasovskii._errors.ResultError` carrying self."""
        return raise_unless(self, (Status.CERTIFIED,))

    def simulate(self, T, *, w=None, history=1.0, estimate_history=0.0, integrator=None):
        """Simulate the loop: the plant's state x, the estimate x^ and the output z.

        Parameters
        ----------
        T : float
            The final time.
        w : callable, optional
            The disturbance t -> (q,) (default zero).
        history : float or (n,) array_like
            The plant's initial history on [-r, 0] (constant; default 1 in every component).
        estimate_history : float or (n,) array_like
            The observer's initial history (constant; default 0: it knows nothing).
        integrator : IntegratorOptions, optional

        Returns
        -------
        SimulationResult
            Of the 2n states (a row per time): ``x[:, :n]`` the plant's state,
            ``x[:, n:]`` the estimate.
        """
        if self.loop is None:
            raise ValidationError("K, L: no loop to simulate (a design gave no gain)")
        from .._judges.simulation import simulate
        n = self.loop.n // 2
        h = np.concatenate([np.broadcast_to(np.asarray(history, float), (n,)),
                            np.broadcast_to(np.asarray(estimate_history, float), (n,))])
        return simulate(self.loop, self.r, T, w=w, history=h, integrator=integrator)

    def __str__(self):
        f = lambda x: "-" if x is None else f"{x:.6g}"  # noqa: E731
        from .._display import format_matrix
        mat = lambda X: "-" if X is None else format_matrix(X)  # noqa: E731
        rows = [("K (state feedback)", mat(self.K)), ("L (estimator)", mat(self.L)),
                ("loop abscissa (2n roots)", f(self.closed_loop_abscissa)),
                ("  state-feedback abscissa", f(self.state_feedback_abscissa)),
                ("  error abscissa", f(self.error_abscissa)),
                ("  separation error", f(self.separation_error)),
                ("loop L2 gain (true)", f(self.l2_gain)),
                ("loop gamma (certified, 2n)", f(self.gamma)),
                ("state-feedback gamma", f(None if self.state_feedback is None
                                           else self.state_feedback.gamma)),
                ("estimator gamma", f(None if self.estimator is None else self.estimator.gamma)),
                ("certified", str(self.certified)), ("degree", str(self.degree)),
                ("delay r", f"{self.r:g}"), ("note", self.message)]
        return format_table("Observer-based output feedback u = K x^", rows)


#: two abscissae closer than this (relative to 1 + |a|) agree: the separation (E10) holds
SEPARATION_TOL = 1e-8


@with_single_threaded_blas
def design_output_feedback(problem_or_system, r: float = None, *, measurement=None,
                           solver=None, degree=0, tune=False, gain_bound=None,
                           certify: bool = True) -> OutputFeedbackResult:
    """Design u = K x^: K by Theorem 1, L by the estimator (E5), and judge the 2n loop.

    Parameters
    ----------
    problem_or_system : Problem or DelaySystem
        The plant (single delay) with a control input, an output z and a disturbance w,
        or a :class:`~krasovskii._tasks.options.Problem` (its measurement, supply and
        delay fill in what is not given).
    r : float, optional
        The delay; default the problem's.
    measurement : Measurement, optional
        The measured output y (default the problem's; required).
    solver : SolverOptions or str, optional
    degree : int or "auto"
        The Legendre degree of both designs (and of the loop's certificate: the degree the
        estimator used).
    tune : bool or TuningOptions
        Passed to both designs.
    gain_bound : float, optional
        kappa: the estimator keeps ||L||_2 < kappa (E8).
    certify : bool
        Certify the loop's L2 gain by (33)+(49) on its 2n states (``gamma``).

    Returns
    -------
    OutputFeedbackResult
    """
    from .dissipativity import analyze_dissipativity
    from .options import Problem
    from .synthesis import synthesize
    t0 = time.perf_counter()
    pm = problem_or_system.measurement if isinstance(problem_or_system, Problem) else None
    system, r, _, _, _ = unpack(problem_or_system, r)
    system.require_single_delay("observer-based output feedback")
    meas = measurement_of(system, measurement, pm)
    if system.p == 0:
        raise ValidationError("B1: output feedback needs a control input (B1 has no columns)")
    opts, policy = SolverOptions.parse(solver), DegreePolicy.parse(degree)
    tuning = TuningOptions.parse(tune)
    problem = problem_or_system if isinstance(problem_or_system, Problem) else Problem(system)
    from dataclasses import replace
    problem = replace(problem, uncertainty=None, measurement=meas)
    sf = synthesize(problem, r, tune=tuning, solver=opts, degree=policy)
    est = design_estimator(problem, r, solver=opts, degree=policy, tune=tuning,
                           gain_bound=gain_bound)
    deg = int(est.degree)
    if sf.K is None or est.L is None:
        who = [w for w, res in (("state feedback", sf.K), ("estimator", est.L)) if res is None]
        infeasible = (sf.K is None and sf.status == Status.INFEASIBLE) or \
            (est.L is None and est.status == Status.INFEASIBLE)
        msg = "; ".join(f"{w}: {res.why}" for w, res in (("state feedback", sf),
                                                          ("estimator", est))
                        if (res.K if w == "state feedback" else res.L) is None)
        return OutputFeedbackResult(K=sf.K, L=est.L, closed_loop_abscissa=None, l2_gain=None,
                                    gamma=None, certified=False,
                                    state_feedback_abscissa=sf.closed_loop_abscissa,
                                    error_abscissa=est.error_abscissa, separation_error=None,
                                    state_feedback=sf, estimator=est, degree=deg, r=r,
                                    wall_time_s=time.perf_counter() - t0,
                                    message=f"no {' and no '.join(who)} gain ({msg})",
                                    infeasible=infeasible)
    loop = observer_loop(system, meas, sf.K, est.L)
    spec = spectral_check(loop, r)
    notes, ok = [], bool(sf.certified and est.certified)
    if not sf.certified:
        notes.append(f"state feedback not certified ({sf.why})")
    if not est.certified:
        notes.append(f"estimator not certified ({est.why})")
    a_loop = spec.abscissa if spec.known else None
    a_k, a_e = sf.closed_loop_abscissa, est.error_abscissa
    sep = None
    if a_loop is not None and a_k is not None and a_e is not None:
        sep = abs(a_loop - max(a_k, a_e))
        if sep > SEPARATION_TOL * (1 + abs(a_loop)):
            ok = False
            notes.append(f"WARNING: the loop's abscissa {a_loop:.12g} is not the larger of "
                         f"the designs' {a_k:.12g}, {a_e:.12g} (separation (E10) violated, "
                         "please report)")
    if not spec.known:
        ok = False
        notes.append(spec.describe("loop spectrum"))
    elif not spec.stable:
        ok = False
        notes.append(f"loop not stable by its roots (abscissa {spec.abscissa:+.6g})")
    l2 = None
    if spec.stable:
        g = gain_check(loop, r, spec)
        if g.known:
            l2 = g.gain
        else:
            notes.append(f"loop L2 gain unknown: {g.reason}")
    gamma = None
    if certify:
        a = analyze_dissipativity(loop, r, solver=opts, degree=deg, check=False)
        if a.certified and a.gamma is not None:
            gamma = float(a.gamma)
            if l2 is not None and l2 > gamma * (1 + 1e-6):
                ok = False
                notes.append(f"WARNING: loop L2 gain {l2:.6g} above its certified gamma "
                             f"{gamma:.6g} (please report)")
        else:  # not a failure of the design: the loop's bound is an extra certificate
            notes.append(f"the loop's L2 gain was not certified by (33)+(49) at degree {deg} "
                         f"({a.why}); its true gain is computed")
    msg = (f"K from Theorem 1 (gamma {sf.gamma:.6g} for u = K x), L from (E5) (gamma "
           f"{est.gamma:.6g} for w -> z - z^); the loop's spectrum is their union (E10)")
    if notes:
        msg += "; " + "; ".join(notes)
    return OutputFeedbackResult(K=np.asarray(sf.K), L=np.asarray(est.L),
                                closed_loop_abscissa=a_loop, l2_gain=l2, gamma=gamma,
                                certified=ok, state_feedback_abscissa=a_k, error_abscissa=a_e,
                                separation_error=sep, state_feedback=sf, estimator=est,
                                degree=deg, r=r, wall_time_s=time.perf_counter() - t0,
                                message=msg, loop=loop)
