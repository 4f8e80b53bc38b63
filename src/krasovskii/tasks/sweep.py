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

    Picklable: the compiled program is rebuilt lazily in each process.
    """

    name = "lmi"

    def __init__(self, system: DelaySystem, *, solver: str = "CLARABEL", engine: str = "auto",
                 margin_tol: Optional[float] = None):
        self.system, self.solver_name, self.engine = system, solver, engine
        self.margin_tol = margin_tol
        self._test = None

    def __getstate__(self):
        st = dict(self.__dict__)
        st["_test"] = None
        return st

    def __call__(self, r: float):
        if self._test is None:
            from .stability import DEFAULT_MARGIN_TOL, StabilityTest
            self._test = StabilityTest(self.system, solver=self.solver_name, engine=self.engine,
                                       margin_tol=self.margin_tol or DEFAULT_MARGIN_TOL)
        res = self._test(r)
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


def make_judge(system: DelaySystem, judge: str, *, solver: str = "CLARABEL"):
    """``"lmi"`` or ``"spectral"`` -> a judge object."""
    if judge == "lmi":
        return LMIJudge(system, solver=solver)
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
    #: per interval, its proof (:class:`~krasovskii.proofs.IntervalProof`) when asked
    proofs: Optional[tuple] = None

    def to_dict(self) -> dict:
        out = {"intervals": [[float(lo), float(hi)] for lo, hi in self.intervals],
               "judge": self.judge, "evaluations": int(self.evaluations),
               "wall_time_s": float(self.wall_time_s), "from": self.a, "to": self.b,
               "tol": self.tol,
               "brackets": [[float(x), float(y)] for x, y in self.boundaries]}
        if self.proofs is not None:
            out["proofs"] = [p.to_dict() for p in self.proofs]
        return out

    def __str__(self):
        lines = [f"Stability intervals in r over [{self.a:g}, {self.b:g}] "
                 f"(judge: {self.judge}, tol {self.tol:g})", "-" * 50]
        if not self.intervals:
            lines.append("  none found")
        for k, (lo, hi) in enumerate(self.intervals, 1):
            lines.append(f"  {k}: ({lo:.6f}, {hi:.6f})")
            if self.proofs is not None:
                p = self.proofs[k - 1]
                lines.append(f"     {p.verdict}: {100 * p.proven_fraction:.2f} % proved in "
                             f"{len(p.proven)} piece(s), {p.solves} solves, {p.time_s:.2f} s"
                             + "".join(f"\n       [{a!r}, {b!r}]" for a, b in p.proven))
        lines.append(f"evaluations: {self.evaluations}   wall time: {self.wall_time_s:.3f} s")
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
                        progress: bool = False, prove: bool = False,
                        literals=None) -> SweepResult:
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
    prove : bool
        Prove each interval found stable for every delay in it, as far as possible
        (:func:`krasovskii.proofs.prove_windows`): ``result.proofs`` gives per interval the
        proved pieces and the proved fraction.  Needs a judge with a ``system``.
    literals : dict or ExactSystem, optional
        The exact model for ``prove`` (``SystemFile.literals``).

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
    proofs = None
    if prove:
        from ..proofs import IntervalProof, prove_windows
        system = getattr(judge, "system", None)
        if system is None:
            raise ValidationError("prove: the judge has no system to prove the intervals of")
        wide = [(lo, hi) for lo, hi in intervals if hi > lo]
        got = iter(prove_windows(system, wide, literals=literals,
                                 solver=getattr(judge, "solver_name", "CLARABEL")))
        proofs = tuple(next(got) if hi > lo else
                       IntervalProof(lo, hi, message="a single delay: no interval to prove")
                       for lo, hi in intervals)
    wall = time.perf_counter() - t0
    return SweepResult(intervals=intervals, judge=name, evaluations=evaluations,
                       wall_time_s=wall, a=a, b=b, tol=tol, grid=rs, verdicts=verdicts,
                       values=values,
                       boundaries=[(float(lo), float(hi)) for lo, hi, _ in brackets],
                       proofs=proofs)
