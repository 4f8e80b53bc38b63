"""``degree="auto"``: the one degree search of every task.

:func:`search_degrees` runs an attempt at the distinct degrees 0, 1, ... of a
:class:`~krasovskii._tasks.options.DegreePolicy` (:func:`auto_degrees`) until the caller's
``done`` says so, the cap is reached or the time budget is spent, with the largest program
checked against the documented limits first; stability (the first degree that
certifies), the gamma problems (:func:`auto_gamma`: until gamma reaches its floor or stops
improving), synthesis (:func:`synthesize_auto`), the sweeps' LMI judge and the windows of
``certify`` all call it.

The feasible sets are nested (degree d contains d - 1), so the certified gamma can only
improve with the degree; an LMI can only prove, so the answer at the cap is the best
certified one ("not certified up to degree d" when none holds), never a refutation.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Optional

if TYPE_CHECKING:
    from .._model.system import DelaySystem
    from .options import DegreePolicy

__all__ = ["FLOOR_REL", "STALL_REL", "auto_degrees", "policy_degrees", "fit_largest",
           "search_degrees",
           "DegreeSearch", "auto_gamma", "synthesize_auto", "check_program_size"]

#: gamma within this relative distance of its floor is taken as the floor (0.1 %)
FLOOR_REL = 1e-3
#: a degree improving gamma by less than this (relative) ends the search: converged
STALL_REL = 1e-3


def auto_degrees(system: DelaySystem, max_degree: int) -> list:
    """The degrees 0 ... max_degree that give different LMIs (a degree adding no new
    function, e.g. below the order of a polynomial kernel basis, is the same as the last)."""
    from .._lmi.augmented import added_functions
    if not getattr(system, "single_delay", True):
        # several delays: a segment without kernel gains l_d at every degree d
        return list(range(int(max_degree) + 1))
    out, seen = [], set()
    for d in range(int(max_degree) + 1):
        key = len(added_functions(system.basis, d))
        if key not in seen:
            seen.add(key)
            out.append(d)
    return out


def policy_degrees(policy: DegreePolicy, system: DelaySystem) -> list:
    """The degrees a policy tries, in order: ``[d]`` for a fixed degree d, the distinct
    degrees up to the cap (:func:`auto_degrees`) for ``"auto"``."""
    if not policy.auto:
        return [int(policy.degree)]
    return auto_degrees(system, policy.max_degree)


def fit_largest(degrees, fit: Callable[[int], Any]):
    """The largest program must fit the documented limits before any work starts:
    ``fit(max(degrees))`` (it raises :class:`~krasovskii._limits.LimitError` when not),
    returned.  Used by :func:`search_degrees` and by the callers that fit once before
    many searches (the sweeps' judge, ``certify``, the chart)."""
    return fit(max(degrees))


@dataclass(frozen=True)
class DegreeSearch:
    """What :func:`search_degrees` found.

    Attributes
    ----------
    best : object
        The best attempt (the last ``improved`` one), the last attempt when none was.
    last : object
        The last attempt made.
    tried : tuple of int
        The degrees tried, in order.
    degrees : tuple of int
        The degrees the policy allowed (``tried`` is a prefix of it).
    wall_time_s : float
        Seconds of the whole search (every degree tried, not only the best).
    budget_spent : bool
        True when the time budget ended the search before ``done`` or the cap.
    found : bool
        True when some attempt was ``improved`` (``best`` is not just the last).
    """

    best: Any
    last: Any
    tried: tuple
    degrees: tuple
    wall_time_s: float
    budget_spent: bool
    found: bool


def search_degrees(policy: Optional[DegreePolicy], system: DelaySystem, attempt: Callable[[int], Any],
                   *, done: Callable[[Any], bool],
                   improved: Optional[Callable[[Any, Any], bool]] = None,
                   fit: Optional[Callable[[int], Any]] = None,
                   degrees=None, time_budget: Optional[float] = None) -> DegreeSearch:
    """The one degree search: ``attempt(d)`` at the policy's degrees in turn.

    Parameters
    ----------
    policy : DegreePolicy or None
        A fixed degree (one attempt) or ``"auto"`` (its cap and time budget); None with
        ``degrees`` given: those (no time budget unless ``time_budget``).
    system : DelaySystem
        Whose basis says which degrees are distinct (:func:`auto_degrees`).
    attempt : callable
        ``attempt(d)`` -> the answer at degree d.
    done : callable
        ``done(answer)`` -> True ends the search (after ``improved`` is consulted).
    improved : callable, optional
        ``improved(answer, best)`` -> True makes the answer the new best (``best`` None
        before the first); default: ``done(answer)``.
    fit : callable, optional
        ``fit(d)`` raises :class:`~krasovskii._limits.LimitError` when the program of degree
        d exceeds the documented limits; called on the largest degree before any attempt
        (the largest program must fit first), and its result may be cached by the caller.
    degrees : sequence of int, optional
        The degrees to try when the caller has them already (default
        :func:`policy_degrees`).
    time_budget : float, optional
        Seconds, in place of the policy's (callers holding a bare budget).

    Returns
    -------
    DegreeSearch
        No new degree is started once the time budget is spent.
    """
    degrees = tuple(policy_degrees(policy, system) if degrees is None else degrees)
    if fit is not None:
        fit_largest(degrees, fit)
    improved = (lambda res, best: done(res)) if improved is None else improved
    if time_budget is None and policy is not None and policy.auto:
        time_budget = policy.time_budget
    t0 = time.perf_counter()
    best = last = None
    found = spent = False
    tried = []
    for d in degrees:
        last = attempt(d)
        tried.append(d)
        if improved(last, best if found else None):
            best, found = last, True
        if done(last):
            break
        if time_budget is not None and time.perf_counter() - t0 > time_budget:
            spent = tried[-1] != degrees[-1]
            break
    return DegreeSearch(best if found else last, last, tuple(tried), degrees,
                        time.perf_counter() - t0, spent, found)


def check_program_size(program, degree) -> None:
    """The documented ``sdp_variables`` limit on a program of the given degree (the
    message of :func:`~krasovskii._lmi.solve.size.check_variables`, with the degree)."""
    from .. import _limits as limits
    from .._lmi.solve.size import check_variables
    try:
        check_variables(program)
    except limits.LimitError as exc:
        if not degree:
            raise
        raise limits.LimitError(f"{exc} (at Legendre degree {degree}: try a lower --degree)",
                                limit=exc.limit, observed=exc.observed) from None


def auto_gamma(run_at, degrees, *, floor=None, time_budget=None, fit=None):
    """Run ``run_at(d)`` for d in ``degrees`` in turn and keep the best certified answer.

    Parameters
    ----------
    run_at : callable
        ``run_at(d)`` -> a result with ``certified`` and ``gamma`` (None unless an L2
        bound was certified).
    degrees : sequence of int
    floor : float, optional
        No certified gamma can be below it (:mod:`.floors`); reaching it within
        :data:`FLOOR_REL` ends the search.
    time_budget : float, optional
        Seconds; no new degree is started once they are spent.
    fit : callable, optional
        ``fit(d)`` checks the program of the largest degree against the documented limits
        before any work (:func:`search_degrees`).

    Returns
    -------
    (best, tried, history)
        The best certified result (the last one when none is certified) with its
        ``wall_time_s`` the time of the whole search, the degrees tried, and one
        ``{"degree", "gamma", "certified", "decision_variables", "time_s",
        "solver_calls"}`` per degree (``solver_calls``: the SDP solves of that degree).
    """
    from .._lmi.solve import count_solves
    history = []
    state = {"prev": None}

    def run(d):
        t1 = time.perf_counter()
        with count_solves() as counter:
            res = run_at(d)
        history.append({"degree": d, "gamma": res.gamma if res.certified else None,
                        "certified": bool(res.certified),
                        "decision_variables": int(res.decision_variables),
                        "time_s": time.perf_counter() - t1,
                        "solver_calls": int(counter.calls)})
        return res

    def improved(res, best):
        g = res.gamma if res.certified else None
        return bool(res.certified) and (best is None or (
            g is not None and best.gamma is not None and g < best.gamma))

    def done(res):
        if not res.certified:
            return False
        g, prev = res.gamma, state["prev"]
        if g is None:  # a feasibility question: the first certificate answers it
            return True
        if floor is not None and g <= floor * (1 + FLOOR_REL):
            return True
        if prev is not None and g > prev * (1 - STALL_REL):
            return True
        state["prev"] = g if prev is None else min(prev, g)
        return False

    found = search_degrees(None, None, run, done=done, improved=improved, fit=fit,
                           degrees=degrees, time_budget=time_budget)
    out = found.best
    if hasattr(out, "wall_time_s"):
        from dataclasses import replace
        out = replace(out, wall_time_s=found.wall_time_s)
    return out, list(found.tried), history


def synthesize_auto(design_at, designer_at, system, supply, uncertainty, policy):
    """``synthesize(..., degree="auto")``: the design at 0, 1, ... through
    :func:`auto_gamma`, with the design's floor.

    ``design_at(d)`` is the design at degree d (with ``tune``, the synthesis warm-starts
    each degree from the best gain of the degrees before, see
    :func:`~krasovskii._tasks.synthesis.synthesize`), ``designer_at(d)`` builds its programs
    (passed in: this module sits below the synthesis); ``policy`` the
    :class:`~krasovskii._tasks.options.DegreePolicy` (its cap and time budget)."""
    from dataclasses import replace

    from .._model.supply import SupplyRate
    from .floors import gamma_floor
    degrees = auto_degrees(system, policy.max_degree)
    floor = gamma_floor(system, supply or SupplyRate.l2_gain(), uncertainty)
    # the largest design must fit the documented limits before any work starts
    best, tried, history = auto_gamma(design_at, degrees, floor=floor,
                                      time_budget=policy.time_budget, fit=designer_at)
    return replace(best, degrees_tried=tuple(tried), degree_history=tuple(history))
