"""The first design of a synthesis, with fallbacks before giving up.

Theorem 1 minimises gamma over strict LMIs; on hard data the interior-point solver may
stop with numerical trouble (Clarabel ``NumericalError`` / ``InsufficientProgress``) or
answer "solved" at a point whose float64 re-check fails (measured on 100 random designs,
n = 2..3, p = 1..2, r in [0.1, 2]: 42 gave no K, 27 of them "solved" with variables
~1e7 whose gain K = V X^{-1} was nevertheless perfectly good).  Before the answer "no K",
these attempts are made in turn, and each is recorded (:attr:`FirstDesign.attempts`, the
``attempts`` of the result):

1. the design with the caller's tuning factors (the paper's eta1 = 1, eta2 = eps = 0 by
   default) -- if its certificate holds, done, as before;
2. the gain of that answer, when its X is invertible, re-analysed with the slack-free
   conditions (33)+(49) (or (67) when robust): a certified re-analysis certifies K
   whatever the design's own re-check said;
3. the same design on rescaled data (nominal designs): state coordinates x = D x~ with D
   from :func:`scipy.linalg.matrix_balance` of |A1| + |A2| + sum_i |A3_i| and inputs
   u = S u~ normalising the columns of D^{-1} B1, both diagonal with powers of two (so the
   rescaled system is the same system exactly, in floating point too); K = S K~ D^{-1};
4. other starts: eta1 = 0.2 and 5 (eta2 = eps = 0), on the original and on the rescaled
   data;
5. a second solver: the first of ``SECOND_SOLVERS`` (interior-point: CLARABEL, MOSEK,
   CVXOPT, SDPA) that is installed and differs from the first, its K re-analysed with the
   first solver.  SCS is not among them: on the 12 of the 100 random designs that failed
   every other attempt it spent 6-9 s each (cvxpy's compilation and its time limit) and
   found no certifiable K.  With SCS as the first solver the second is CLARABEL.

From attempt 2 on, a K counts only when its re-analysis on the *original* system is
certified (float64 re-check of every block); its gamma is that of the re-analysis.
Nothing here raises for solver trouble: an attempt that crashes is recorded with the
reason, and the final failure is a status with the reasons of every attempt.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .._errors import ValidationError
from .._lmi.solve import SolverStatus, sdp_solvers

__all__ = ["FirstDesign", "first_design", "rescaled_system", "second_solver",
           "second_solver_options"]

#: the other starts (eta1 with eta2 = eps = 0), tried after the caller's factors
OTHER_ETA1 = (0.2, 5.0)
#: the second solvers, in order of preference (interior-point methods)
SECOND_SOLVERS = ("CLARABEL", "MOSEK", "CVXOPT", "SDPA")


def second_solver_options(name: str) -> Optional[dict]:
    """The options of the second solver (its defaults)."""
    return None


@dataclass
class FirstDesign:
    """What :func:`first_design` found.

    Attributes
    ----------
    K : ndarray or None
        The first certified gain (None: every attempt failed).
    solution : Solution or None
        The design LMIs' answer of attempt 1 (its checks are the result's ``checks``).
    gamma_design : float or None
        The design's own certified bound (attempt 1 only).
    analysis : DissipativityResult or None
        The certified re-analysis of K when it was found by attempt 2 or later.
    label : str
        Which attempt gave K.
    attempts : list of dict
        One record per attempt: ``attempt``, ``solver``, ``status``, ``certified``,
        ``gamma``, ``outcome``.
    """

    K: Optional[np.ndarray] = None
    solution: object = None
    gamma_design: Optional[float] = None
    analysis: object = None
    label: str = ""
    attempts: list = field(default_factory=list)


def second_solver(first: str) -> Optional[str]:
    """The first installed of :data:`SECOND_SOLVERS` that is not ``first`` (None if none)."""
    have = sdp_solvers()
    for name in SECOND_SOLVERS:
        if name != first and name in have:
            return name
    return None


def _pow2(v):
    v = np.asarray(v, float)
    out = np.ones_like(v)
    ok = np.isfinite(v) & (v > 0)
    out[ok] = 2.0 ** np.round(np.log2(v[ok]))
    return out


def rescaled_system(system):
    """(system~, D, S): the same system in state coordinates x = D x~ and inputs u = S u~
    (D, S diagonal, powers of two): A~ = D^-1 A D, A3~ = D^-1 A3 (I (x) D), B1~ = D^-1 B1 S,
    B2~ = D^-1 B2, C~ = C D, C3~ = C3 (I (x) D), D1~ = D1 S, and likewise every further
    delay's matrices and kernel segment's coefficients.  A gain K~ of system~ is
    K = S K~ D^-1 for the original."""
    import scipy.linalg as sla
    n, rho = system.n, system.rho
    blk = np.abs(system.A1) + np.abs(system.A2)
    for i in range(rho):
        blk = blk + np.abs(system.A3[:, i * n:(i + 1) * n])
    for dt in system.delays:
        blk = blk + np.abs(dt.A)
    for sg in system.segments:
        for i in range(sg.basis.rho):
            blk = blk + np.abs(sg.A3[:, i * n:(i + 1) * n])
    _, (d, _) = sla.matrix_balance(blk + 1e-300, permute=False, separate=True)
    d = _pow2(d)
    Dinv, Dk = np.diag(1.0 / d), np.kron(np.eye(rho), np.diag(d))
    B1 = Dinv @ system.B1
    s = _pow2(1.0 / np.maximum(np.linalg.norm(B1, axis=0), 1e-300))
    from dataclasses import replace

    from .._model.delays import DelayTerm, KernelSegment
    # the further delays and kernel segments (issue 17) in the same coordinates
    delays = tuple(DelayTerm(at=dt.at, A=Dinv @ dt.A * d, C=dt.C * d, B1=Dinv @ dt.B1 * s,
                             B2=Dinv @ dt.B2, D1=dt.D1 * s) for dt in system.delays)
    segments = []
    for sg in system.segments:
        Dj = np.kron(np.eye(sg.basis.rho), np.diag(d))
        segments.append(KernelSegment(window=sg.window, basis=sg.basis, A3=Dinv @ sg.A3 @ Dj,
                                      C3=sg.C3 @ Dj))
    out = replace(system, A1=Dinv @ system.A1 * d, A2=Dinv @ system.A2 * d,
                  A3=Dinv @ system.A3 @ Dk, B1=B1 * s, B2=Dinv @ system.B2,
                  C1=system.C1 * d, C2=system.C2 * d, C3=system.C3 @ Dk, D1=system.D1 * s,
                  delays=delays, segments=tuple(segments))
    return out, d, s


def _record(attempts, label, solver, sol, certified, gamma, outcome):
    status = "crashed" if sol is None else (
        sol.status.value if hasattr(sol.status, "value") else str(sol.status))
    attempts.append({"attempt": label, "solver": solver, "status": status,
                     "certified": bool(certified),
                     "gamma": None if gamma is None else float(gamma), "outcome": outcome})


def _why(sol) -> str:
    if sol is None:
        return "the solver crashed on the design LMIs"
    if sol.status == SolverStatus.INFEASIBLE:
        return "design LMIs infeasible"
    if sol.status in (SolverStatus.SOLVED, SolverStatus.INACCURATE):
        return (f"the solver answered ({sol.message}) but the float64 re-check of the "
                f"design LMIs failed (smallest margin {sol.min_check():.2e})")
    return f"design LMIs not solved ({sol.message})"


def _gain_of(sol, gain):
    if sol is None or not sol.values or not all(np.all(np.isfinite(v))
                                                for v in sol.values.values()):
        return None
    try:
        X = sol.values["X"]
        if np.linalg.cond(X) > 1e12:
            return None
        K = gain(sol)
    except (np.linalg.LinAlgError, KeyError, ValueError):
        return None
    return K if np.all(np.isfinite(K)) else None


def _analysed(des, K):
    """The certified re-analysis of K on the original system, or (None, reason)."""
    try:
        a = des.analyze(K)
    except ValidationError as exc:  # e.g. a closed loop beyond the entry limits
        return None, f"re-analysis refused: {exc}"
    if a is None:
        return None, "the re-analysis crashed"
    if not a.certified:
        return None, f"re-analysis not certified ({a.message[:160]})"
    return a, "certified by the re-analysis"


def first_design(des, *, eta1, eta2, eps_int, make_designer, gamma_of, fallback=True):
    """Attempts 1-5 of the module docstring, stopping at the first certified K.

    Parameters
    ----------
    des : Designer
        The design programs of the original system.
    eta1, eta2, eps_int : the caller's tuning factors (``eps_int`` in the LMIs' basis).
    make_designer : callable
        ``make_designer(system, solver)`` -> a Designer like ``des`` for another system
        (rescaled) or solver.
    gamma_of : callable
        The design's certified gamma of a solution (None when not certified).
    fallback : bool
        False: attempt 1 only (the behaviour before the fallbacks).

    Returns
    -------
    FirstDesign
    """
    out = FirstDesign()
    att = out.attempts
    first = des.solver_name
    sol = des.design(eta1=eta1, eta2=eta2, eps=eps_int)
    out.solution = sol
    g0 = gamma_of(sol)
    label = "design (caller's factors)"
    if g0 is not None:
        _record(att, label, first, sol, True, g0, "certified design")
        out.K, out.gamma_design, out.label = des.gain(sol), g0, label
        return out
    _record(att, label, first, sol, False, None, _why(sol))
    if not fallback:
        return out

    def try_gain(label, sol, K, solver):
        if K is None:
            _record(att, label, solver, sol, False, None, _why(sol) if sol is not None
                    and not sol.certified else "no usable gain (X singular or not finite)")
            return False
        a, why = _analysed(des, K)
        _record(att, label, solver, sol, a is not None,
                None if a is None else a.gamma, why)
        if a is None:
            return False
        out.K, out.analysis, out.label = K, a, label
        return True

    # 2. the gain of the uncertified answer
    if try_gain("re-analysis of the design's gain", sol, _gain_of(sol, des.gain), first):
        return out
    # 3. rescaled data (nominal designs: an uncertainty's blocks would need rescaling too)
    scaled = None
    if des.uncertainty is None:
        try:
            sys2, d, s = rescaled_system(des.system)
            scaled = (make_designer(sys2, first), d, s)
        except Exception as exc:  # noqa: BLE001 - recorded, never a crash
            _record(att, "rescaled data", first, None, False, None,
                    f"could not rescale ({type(exc).__name__}: {exc})")
    starts = [("rescaled data", scaled, eta1, eta2, eps_int)] if scaled else []
    starts += [(f"eta1 = {e:g}", None, e, 0.0, np.zeros_like(eps_int)) for e in OTHER_ETA1
               if e != eta1]
    if scaled:
        starts += [(f"rescaled data, eta1 = {e:g}", scaled, e, 0.0, np.zeros_like(eps_int))
                   for e in OTHER_ETA1 if e != eta1]
    for label, sc, e1, e2, ep in starts:
        try:
            d2 = des if sc is None else sc[0]
            s_ = d2.design(eta1=e1, eta2=e2, eps=ep)
            K = _gain_of(s_, d2.gain)
            if K is not None and sc is not None:
                K = (sc[2][:, None] * K) / sc[1][None, :]  # K = S K~ D^-1
        except Exception as exc:  # noqa: BLE001 - recorded, never a crash
            _record(att, label, first, None, False, None, f"{type(exc).__name__}: {exc}")
            continue
        if try_gain(label, s_, K, first):
            return out
    # 5. a second solver
    other = second_solver(first)
    if other is None:
        _record(att, "second solver", "-", None, False, None,
                "no second interior-point SDP solver installed (any of "
                + ", ".join(n for n in SECOND_SOLVERS if n != first) + ")")
        return out
    try:
        d3 = make_designer(des.system, other)
        s_ = d3.design(eta1=eta1, eta2=eta2, eps=eps_int)
        K = _gain_of(s_, d3.gain)
    except Exception as exc:  # noqa: BLE001 - recorded, never a crash
        _record(att, "second solver", other, None, False, None, f"{type(exc).__name__}: {exc}")
        return out
    try_gain(f"second solver {other}", s_, K, other)
    return out
