"""The Legendre hierarchy of a delay margin: certified margin against degree.

Our version of the paper's Table 2: for each degree d, the largest delay up to which
the LMIs (49) + (52) of degree d certify stability (found by bisection from a certified
delay), the program size and the time of one re-solve.  The margins grow with d (the
feasible sets are nested) and never exceed the exact margin (soundness).
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass

from .._threads import with_single_threaded_blas
from .._model.system import DelaySystem
from .._serial import Serialised
from .._status import Status, raise_unless
from .stability import StabilityTest

__all__ = ["HierarchyRow", "margin_hierarchy"]


@dataclass(frozen=True)
class HierarchyRow(Serialised):
    """One degree of the hierarchy.

    Attributes
    ----------
    degree : int
        The Legendre degree of the functional (0: the paper's (20)).
    decision_variables : int
        Scalar decision variables of the LMI program of that degree.
    margin : float
        The last delay the bisection certified (NaN when the LMIs do not hold at ``lo``).
    ms_per_solve : float
        Median wall time of one re-solve of the compiled program, in milliseconds.
    solves : int
        LMI solves of the bisection.
    status : Status
        CERTIFIED (a margin) or INFEASIBLE (none).
    why : str
        Empty, or why there is no margin.
    """

    degree: int
    decision_variables: int
    margin: float  # the last certified delay of the bisection (nan if none in (lo, hi))
    ms_per_solve: float  # median wall time of a re-solve of the compiled program
    solves: int

    @property
    def status(self) -> Status:
        """CERTIFIED (``margin`` is an LMI-certified delay) or INFEASIBLE (NaN: the LMIs
        did not hold at ``lo``)."""
        return Status.INFEASIBLE if self.margin != self.margin else Status.CERTIFIED

    @property
    def why(self) -> str:
        """Empty, or why there is no margin."""
        return ("the LMIs are not certified at the lower end lo"
                if self.status == Status.INFEASIBLE else "")

    def raise_for_status(self):
        """Return self when CERTIFIED, else raise :class:`~krasovskii._errors.ResultError`."""
        return raise_unless(self, (Status.CERTIFIED,))


@with_single_threaded_blas
def margin_hierarchy(system: DelaySystem, degrees, *, lo: float, hi: float,
                     tol: float = 1e-6) -> list:
    """Certified delay margins of ``system`` for each of ``degrees``.

    Parameters
    ----------
    system : DelaySystem
    degrees : iterable of int
        The Legendre degrees of the functional, one row each.
    lo : float
        A delay certified at every degree (e.g. a small delay of a system stable for small
        delays); where it is not, that row's margin is NaN.
    hi : float
        A delay beyond the exact margin.
    tol : float
        The width of the final bisection bracket.

    Returns
    -------
    list of HierarchyRow
        One per degree, in the order given: the margins grow with the degree (the
        feasible sets are nested) and never exceed the exact margin.
    """
    rows = []
    for d in degrees:
        test = StabilityTest(system, degree=d)
        times = []

        def ok(r):
            t0 = time.perf_counter()
            res = test(r)
            times.append(time.perf_counter() - t0)
            return res.feasible

        a, b = float(lo), float(hi)
        if not ok(a):
            rows.append(HierarchyRow(d, test.decision_variables, float("nan"),
                                     1e3 * times[0], 1))
            continue
        while b - a > tol:
            mid = 0.5 * (a + b)
            a, b = (mid, b) if ok(mid) else (a, mid)
        rows.append(HierarchyRow(d, test.decision_variables, a,
                                 1e3 * statistics.median(times[1:] or times), len(times)))
    return rows
