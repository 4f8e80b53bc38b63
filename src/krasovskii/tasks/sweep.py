"""Stability intervals in the delay r, by either judge.

A coarse grid over [a, b] first, then bisection of every change of verdict down to a
tolerance.  Intervals that do not contain 0 are found like any other (Example 4.1 has
five).  Points may be evaluated in parallel by any executor with a ``map`` method
(``concurrent.futures.ProcessPoolExecutor``, a Dask client's executor, ...); the default
is serial, which is the fastest for small problems because every worker process must
import the solver and compile the LMIs once.
"""

from __future__ import annotations

from .._threads import with_single_threaded_blas  # noqa: I001

import math
import sys
import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .._validate import as_positive, as_real
from ..errors import ValidationError
from ..model.system import DelaySystem

__all__ = ["LMIJudge", "SpectralJudge", "SweepResult", "stability_intervals", "make_judge"]


class LMIJudge:
    """Verdict of the LMIs (49) + (52): stable iff feasible and certified.

    ``degree``: the Legendre degree of the functional (see
    :class:`~krasovskii.tasks.stability.StabilityTest`), or ``"auto"``: certified at the
    smallest degree 0, 1, ... ``max_degree`` that holds (the feasible sets are nested, so
    this is "certified at ``max_degree``", reached as cheaply as possible).

    ``reuse`` (default True): before solving at r, the last certificate found is
    re-checked with the data at r (every block rebuilt in float64 and its eigenvalues
    checked, as after a solve); if it holds with the margin it is a certificate at r and
    no SDP is solved.  Neighbouring points of a sweep share most certificates, so only
    the points near a boundary and the uncertified ones cost a solve.  Sound either way
    (a verdict "stable" always rests on a checked certificate at that very r); the value
    returned is then the re-checked smallest eigenvalue instead of t*.

    Picklable: the compiled programs are rebuilt lazily in each process.
    """

    name = "lmi"

    def __init__(self, system: DelaySystem, *, solver: str = "CLARABEL", engine: str = "auto",
                 margin_tol: Optional[float] = None, degree=0, max_degree: int = None,
                 reuse: bool = True):
        from ..lmi.augmented import MAX_AUTO_DEGREE, as_degree
        self.system, self.solver_name, self.engine = system, solver, engine
        self.margin_tol = margin_tol
        self.reuse = bool(reuse)
        self._last = {}  # degree -> the variables of the last certificate
        self.reused = 0
        self.degree = as_degree(degree)
        self.max_degree = as_degree(MAX_AUTO_DEGREE if max_degree is None else max_degree,
                                    "max_degree", allow_auto=False)
        self._tests = {}
        self.degrees_used = {}
        for d in self._degrees()[-1:]:
            self._get(d)  # the largest program must fit the documented limits

    def _degrees(self):
        if self.degree == "auto":
            from .degree import auto_degrees
            return auto_degrees(self.system, self.max_degree)
        return [self.degree]

    def _get(self, d):
        test = self._tests.get(d)
        if test is None:
            from .stability import DEFAULT_MARGIN_TOL, StabilityTest
            test = StabilityTest(self.system, solver=self.solver_name, engine=self.engine,
                                 margin_tol=self.margin_tol or DEFAULT_MARGIN_TOL, degree=d)
            self._tests[d] = test
        return test

    def __getstate__(self):
        st = dict(self.__dict__)
        st["_tests"] = {}
        st["_last"] = {}
        return st

    def _reused(self, d, test, r):
        """The last certificate of degree ``d`` re-checked at ``r``: its margin, or None."""
        values = self._last.get(d)
        if values is None:
            return None
        from ..lmi.data import window_data
        from ..lmi.solve import check_certificate
        data = window_data(self.system, r, degree=d).as_dict()
        checks = check_certificate(test.program, values, data)
        margin = min(c.min_eigenvalue for c in checks)
        return margin if margin > test.margin_tol else None

    def info(self) -> dict:
        """What the sweep result reports about this judge (degree, program size)."""
        degs = self._degrees()
        out = {"degree": self.degree,
               "decision_variables": self._get(degs[-1]).decision_variables,
               "certificates_reused": self.reused}
        if self.degree == "auto":
            out["max_degree"] = self.max_degree
            out["degrees_used"] = {str(k): v for k, v in sorted(self.degrees_used.items())}
        return out

    def __call__(self, r: float):
        res = None
        for d in self._degrees():
            test = self._get(d)
            if self.reuse:
                margin = self._reused(d, test, r)
                if margin is not None:
                    self.reused += 1
                    self.degrees_used[d] = self.degrees_used.get(d, 0) + 1
                    return True, float(margin)
            res = test(r)
            if res.feasible:
                if self.reuse:
                    self._last[d] = res.variables
                self.degrees_used[d] = self.degrees_used.get(d, 0) + 1
                break
        return bool(res.feasible), float(res.margin)


class SpectralJudge:
    """Verdict of the characteristic roots: stable iff the spectral abscissa is < 0."""

    name = "spectral"

    def __init__(self, system: DelaySystem):
        self.system = system

    def __call__(self, r: float):
        from ..judges.spectrum import spectral_abscissa
        a = float(spectral_abscissa(self.system, r))
        return a < 0.0, a


def make_judge(system: DelaySystem, judge: str, *, solver: str = "CLARABEL", degree=0,
               max_degree: int = None):
    """``"lmi"`` or ``"spectral"`` -> a judge object (``degree``: of the LMIs)."""
    if judge == "lmi":
        return LMIJudge(system, solver=solver, degree=degree, max_degree=max_degree)
    if judge == "spectral":
        return SpectralJudge(system)
    raise ValidationError(f"judge: expected 'lmi' or 'spectral', got {judge!r}")


@dataclass(frozen=True, eq=False)
class SweepResult:
    """Stability intervals of a sweep.

    Attributes
    ----------
    intervals : list of (float, float)
        Each end is the last point on the stable side of a bisection bracket of width
        <= ``tol`` (ends are rounded inwards), or the sweep's own end.
    grid, verdicts, values : ndarray
        The coarse grid, its verdicts, and the judge's value there (t* for the LMIs,
        the spectral abscissa for the roots).
    evaluations : int
        Judge calls in all (grid and bisection).
    wall_time_s : float
        The sweep's own computation time (no start-up, no import).
    """

    intervals: list
    judge: str
    evaluations: int
    wall_time_s: float
    a: float
    b: float
    tol: float
    grid: np.ndarray = field(repr=False)
    verdicts: np.ndarray = field(repr=False)
    values: np.ndarray = field(repr=False)
    boundaries: list = field(default_factory=list, repr=False)
    #: what the judge reports about itself (LMI judge: degree, decision variables)
    judge_info: dict = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict:
        return {"intervals": [[float(lo), float(hi)] for lo, hi in self.intervals],
                "judge": self.judge, "evaluations": int(self.evaluations),
                "wall_time_s": float(self.wall_time_s), "from": self.a, "to": self.b,
                "tol": self.tol,
                "brackets": [[float(x), float(y)] for x, y in self.boundaries],
                **self.judge_info}

    def __str__(self):
        lines = [f"Stability intervals in r over [{self.a:g}, {self.b:g}] "
                 f"(judge: {self.judge}, tol {self.tol:g})", "-" * 50]
        if not self.intervals:
            lines.append("  none found")
        for k, (lo, hi) in enumerate(self.intervals, 1):
            lines.append(f"  {k}: ({lo:.6f}, {hi:.6f})")
        lines.append(f"evaluations: {self.evaluations}   wall time: {self.wall_time_s:.3f} s")
        if "degree" in self.judge_info:
            info = self.judge_info
            lines.append(f"degree: {info['degree']}"
                         + (f" (max {info['max_degree']}, used {info.get('degrees_used')})"
                            if info["degree"] == "auto" else "")
                         + f"   decision variables: {info['decision_variables']}")
        return "\n".join(lines)


class _Progress:
    def __init__(self, total, enabled):
        self.total, self.done = total, 0
        self.enabled = enabled and sys.stderr.isatty()
        self.t0 = time.perf_counter()

    def step(self, k=1):
        self.done += k
        if self.enabled:
            frac = self.done / max(1, self.total)
            bar = "#" * int(30 * frac)
            sys.stderr.write(f"\rsweep [{bar:<30}] {self.done}/{self.total} "
                             f"{time.perf_counter() - self.t0:5.1f}s")
            sys.stderr.flush()

    def close(self):
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _bisect(args):
    judge, lo, hi, v_lo, tol = args
    n = 0
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        v, _ = judge(mid)
        n += 1
        if v == v_lo:
            lo = mid
        else:
            hi = mid
    return lo, hi, n


@with_single_threaded_blas
def stability_intervals(judge, a: float, b: float, *, tol: float = 1e-5,
                        grid: Optional[int] = None, executor=None,
                        progress: bool = False) -> SweepResult:
    """Find the delays in [a, b] where ``judge`` says stable.

    Parameters
    ----------
    judge : callable
        ``judge(r) -> (stable: bool, value: float)``; :class:`LMIJudge` or
        :class:`SpectralJudge`.
    a, b : float
        0 < a < b.
    tol : float
        Width of the final bisection brackets.
    grid : int, optional
        Number of coarse grid points (default: spacing 0.01, at least 101 points).  Stable
        intervals narrower than the spacing may be missed; refine the grid if in doubt.
    executor : object with ``map``, optional
        Evaluates grid points and bisections in parallel (e.g. a ProcessPoolExecutor).
    progress : bool
        Show a progress bar on a terminal (stderr).

    Returns
    -------
    SweepResult
    """
    a = as_positive(a, "from")
    b = as_real(b, "to")
    if not b > a:
        raise ValidationError(f"to: expected a number greater than from={a:g}, got {b:g}")
    tol = as_positive(tol, "tol")
    if grid is None:
        grid = max(101, int(math.ceil((b - a) / 0.01)) + 1)
    if isinstance(grid, bool) or not isinstance(grid, (int, np.integer)) or grid < 2:
        raise ValidationError(f"grid: expected an integer >= 2, got {grid!r}")
    name = getattr(judge, "name", "custom")
    t0 = time.perf_counter()
    rs = np.linspace(a, b, int(grid))
    bar = _Progress(len(rs), progress)
    mapper = executor.map if executor is not None else map
    out = []
    for res in mapper(judge, rs):
        out.append(res)
        bar.step()
    verdicts = np.array([v for v, _ in out], dtype=bool)
    values = np.array([x for _, x in out], dtype=float)
    evaluations = len(rs)
    jobs = [(judge, rs[i], rs[i + 1], bool(verdicts[i]), tol)
            for i in range(len(rs) - 1) if verdicts[i] != verdicts[i + 1]]
    brackets = []
    for (lo, hi, n), job in zip(mapper(_bisect, jobs), jobs):
        evaluations += n
        brackets.append((lo, hi, job[3]))
    bar.close()
    # assemble intervals: the stable end of each bracket
    intervals, start = [], (a if verdicts[0] else None)
    for lo, hi, v_lo in brackets:
        if v_lo:  # stable -> unstable: interval ends at lo
            intervals.append((start, lo))
            start = None
        else:  # unstable -> stable: interval starts at hi
            start = hi
    if start is not None:
        intervals.append((start, b))
    intervals = [(float(lo), float(hi)) for lo, hi in intervals]
    wall = time.perf_counter() - t0
    return SweepResult(intervals=intervals, judge=name, evaluations=evaluations,
                       wall_time_s=wall, a=a, b=b, tol=tol, grid=rs, verdicts=verdicts,
                       values=values,
                       boundaries=[(float(lo), float(hi)) for lo, hi, _ in brackets],
                       judge_info=judge.info() if hasattr(judge, "info") else {})
