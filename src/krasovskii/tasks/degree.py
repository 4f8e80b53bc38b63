"""``degree="auto"`` for the gamma problems: raise the Legendre degree of the LMIs until
the certified gamma reaches its floor, stops improving, or the budget is spent.

The feasible sets are nested (degree d contains d - 1), so the certified gamma can only
improve with the degree; an LMI can only prove, so the answer at the cap is the best
certified one ("not certified up to degree d" when none holds), never a refutation.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..model.system import DelaySystem

__all__ = ["FLOOR_REL", "STALL_REL", "auto_degrees", "auto_gamma", "synthesize_auto",
           "check_program_size"]

#: gamma within this relative distance of its floor is taken as the floor (0.1 %)
FLOOR_REL = 1e-3
#: a degree improving gamma by less than this (relative) ends the search: converged
STALL_REL = 1e-3


def auto_degrees(system: DelaySystem, max_degree: int) -> list:
    """The degrees 0 ... max_degree that give different LMIs (a degree adding no new
    function, e.g. below the order of a polynomial kernel basis, is the same as the last)."""
    from ..lmi.augmented import added_functions
    out, seen = [], set()
    for d in range(int(max_degree) + 1):
        key = len(added_functions(system.basis, d))
        if key not in seen:
            seen.add(key)
            out.append(d)
    return out


def check_program_size(program, degree) -> None:
    """The documented ``sdp_variables`` limit on a program of the given degree (the
    message of :func:`~krasovskii.lmi.solve.size.check_variables`, with the degree)."""
    from .. import limits
    from ..lmi.solve.size import check_variables
    try:
        check_variables(program)
    except limits.LimitError as exc:
        if not degree:
            raise
        raise limits.LimitError(f"{exc} (at Legendre degree {degree}: try a lower --degree)",
                                limit=exc.limit, observed=exc.observed) from None


def auto_gamma(run_at, degrees, *, floor=None, time_budget=None):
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

    Returns
    -------
    (best, tried, history)
        The best certified result (the last one when none is certified) with its
        ``wall_time_s`` the time of the whole search, the degrees tried, and one
        ``{"degree", "gamma", "certified", "decision_variables", "time_s"}`` per degree.
    """
    t0 = time.perf_counter()
    best = last = None
    tried, history = [], []
    prev = None
    for d in degrees:
        t1 = time.perf_counter()
        res = run_at(d)
        last = res
        tried.append(d)
        g = res.gamma if res.certified else None
        history.append({"degree": d, "gamma": g, "certified": bool(res.certified),
                        "decision_variables": int(res.decision_variables),
                        "time_s": time.perf_counter() - t1})
        if res.certified:
            if best is None or (g is not None and best.gamma is not None and g < best.gamma):
                best = res
            if g is None:  # a feasibility question: the first certificate answers it
                break
            if floor is not None and g <= floor * (1 + FLOOR_REL):
                break
            if prev is not None and g > prev * (1 - STALL_REL):
                break
            prev = g if prev is None else min(prev, g)
        if time_budget is not None and time.perf_counter() - t0 > time_budget:
            break
    out = best if best is not None else last
    if hasattr(out, "wall_time_s"):
        from dataclasses import replace
        out = replace(out, wall_time_s=time.perf_counter() - t0)
    return out, tried, history


def synthesize_auto(design_at, designer_at, system, supply, uncertainty, policy):
    """``synthesize(..., degree="auto")``: the whole design (tuning and alternation
    included) at 0, 1, ... through :func:`auto_gamma`, with the design's floor.

    ``design_at(d)`` is the design at degree d, ``designer_at(d)`` builds its programs
    (passed in: this module sits below the synthesis); ``policy`` the
    :class:`~krasovskii.tasks.options.DegreePolicy` (its cap and time budget)."""
    from dataclasses import replace

    from ..model.supply import SupplyRate
    from .floors import gamma_floor
    degrees = auto_degrees(system, policy.max_degree)
    # the largest design must fit the documented limits before any work starts
    designer_at(degrees[-1])
    floor = gamma_floor(system, supply or SupplyRate.l2_gain(), uncertainty)
    best, tried, history = auto_gamma(design_at, degrees, floor=floor,
                                      time_budget=policy.time_budget)
    return replace(best, degrees_tried=tuple(tried), degree_history=tuple(history))
