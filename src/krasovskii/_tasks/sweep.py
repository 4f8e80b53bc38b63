"""Stability intervals in the delay r, by either judge.

The spectral judge finds every change of stability directly: the imaginary-axis crossings
of the roots (:mod:`.crossing_sweep`), the number of roots in the right half-plane counted
once per piece between them; no grid, so no window narrower than a grid is missed.
The LMI judge: a coarse grid over [a, b] first, then bisection of every change of verdict
down to a tolerance; its intervals are certified at the sampled delays only (``evidence``
"sampled"; ``--prove`` proves them piece by piece), and they are cut where the crossing
scan finds a change of stability or counts roots in the right half-plane.  Intervals that do not contain 0 are found like any other (Example 4.1 has
five).  Points may be evaluated in parallel by any executor with a ``map`` method
(``concurrent.futures.ThreadPoolExecutor`` or ``ProcessPoolExecutor``, a Dask client's
executor, ...): the judges are thread-safe and cheap to pickle (a judge compiles its
LMIs once per worker process).  The default is serial, which is the fastest for small
problems because every worker process must import the solver and compile the LMIs once.
A judge that cannot decide a delay (value NaN) counts as "not stable" there, and the
result says so (``unknown``, ``unknown_reason``).
"""

from __future__ import annotations

from .._threads import with_single_threaded_blas  # noqa: I001

import math
import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .. import _limits as limits
from .._display import progress_bar
from .._validate import as_positive, as_real
from .._errors import ValidationError
from .._model.delays import UnsupportedModelError
from .._model.system import DelaySystem
from .._serial import OMIT, JsonLayout, Serialised
from .._status import Status, raise_unless
from .checks import spectral_check
from .lmi_judge import LMIJudge

__all__ = ["LMIJudge", "SpectralJudge", "SweepResult", "stability_intervals", "make_judge"]


class SpectralJudge:
    """Verdict of the characteristic roots: stable iff the spectral abscissa is known and
    < 0.  The value is the abscissa, NaN when unknown (the roots could not be certified
    complete, the data exceed a limit, ...): read as not stable.  Stateless, so safe to
    share between threads and cheap to pickle.

    Parameters
    ----------
    system : DelaySystem
        The system judged (a closed loop: apply ``closed_loop`` first).

    Attributes
    ----------
    name : str
        ``"spectral"``.
    system : DelaySystem

    Notes
    -----
    ``judge(r)`` returns ``(stable, abscissa)``; ``judge.explain(r)`` says why in one
    line (the :class:`~krasovskii._tasks.judge_protocol.Judge` protocol).
    """

    name = "spectral"

    def __init__(self, system: DelaySystem):
        self.system = system

    def __call__(self, r: float):
        chk = spectral_check(self.system, r)
        return chk.stable, chk.abscissa

    def explain(self, r: float) -> str:
        chk = spectral_check(self.system, r)
        return chk.describe() if not chk.known else f"spectral abscissa {chk.abscissa:+.6g}"


def make_judge(system: DelaySystem, judge: str, *, solver: str = "CLARABEL", degree=0,
               max_degree: int = None, reuse: bool = False):
    """``"lmi"`` or ``"spectral"`` -> a judge object (the solver is checked for both);
    ``degree``, ``max_degree`` and ``reuse`` of the LMI judge."""
    from .._lmi.solve import check_solver
    solver = check_solver(solver)
    if judge == "lmi":
        return LMIJudge(system, solver=solver, degree=degree, max_degree=max_degree,
                        reuse=reuse)
    if judge == "spectral":
        return SpectralJudge(system)
    raise ValidationError(f"judge: expected 'lmi' or 'spectral', got {judge!r}")


@dataclass(frozen=True, eq=False)
class SweepResult(Serialised):
    """Stability intervals of a sweep.

    Attributes
    ----------
    intervals : list of (float, float)
        Each end is the last point on the stable side of a bisection bracket of width
        <= ``tol`` (ends are rounded inwards), or the sweep's own end.  Spectral judge:
        the pieces between the crossing zones (``brackets``, about ``tol`` wide) where no
        root lies in the right half-plane.  LMI judge: certified at the evaluated delays
        (``evidence`` "sampled"), cut where the crossing scan finds a change of stability.
    grid, verdicts, values : ndarray
        The coarse grid, its verdicts, and the judge's value there (t* for the LMIs,
        the spectral abscissa for the roots; NaN where the judge could not decide).
    evaluations : int
        Judge calls in all (grid and bisection); for the spectral judge, the cell
        evaluations of the crossing scan plus the spectra counted.
    wall_time_s : float
        The sweep's own computation time (no start-up, no import).
    unknown : tuple of float
        The delays (grid and bisection) where the judge could not decide (value NaN);
        they count as not stable.
    unknown_reason : str
        Why, at the first of them (from the judge's ``explain``), or "".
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
    unknown: tuple = ()
    unknown_reason: str = ""
    #: what the judge reports about itself (LMI judge: degree, decision variables)
    judge_info: dict = field(default_factory=dict, repr=False)
    #: per interval, its proof (:class:`~krasovskii._proofs.IntervalProof`) when asked
    proofs: Optional[tuple] = None
    #: the imaginary-axis crossings found (:class:`~krasovskii._judges.spectrum.crossings.
    #: Crossing`), None when the crossing scan was not run
    crossings: Optional[tuple] = None
    #: what else the sweep reports: the spectral pieces and their root counts, the LMI
    #: judge's sampled intervals and evidence, the frequency bound of the scan
    extra: dict = field(default_factory=dict, repr=False)
    #: what the library suggests about this answer (:mod:`~krasovskii._tasks.hints`): with
    #: the LMI judge, that the test is sufficient only where the roots say stable at a
    #: grid delay the LMIs failed; JSON key "hint" (left out when there is none)
    hints: tuple = ()

    _json = JsonLayout(keys={"a": "from", "b": "to", "boundaries": "brackets",
                             "hints": "hint"},
                       omit=("grid", "verdicts", "values"), omit_none=("proofs", "crossings"),
                       convert={"unknown": lambda v, _: len(v),
                                "hints": lambda v, _: "; ".join(v) if v else OMIT},
                       extra={"evidence": "evidence"}, merge=("judge_info", "extra"))

    @property
    def evidence(self) -> str:
        """"crossings" (the spectral judge: every delay of an interval is covered by the
        crossing scan and a complete spectrum), "proved" (every LMI interval proved by
        ball arithmetic) or "sampled" (LMI certificates at the evaluated delays only)."""
        if self.judge != "lmi":
            return "crossings" if self.crossings is not None else "sampled"
        if self.proofs is not None and all(p.proven_fraction >= 1.0 for p in self.proofs):
            return "proved"
        return "sampled"

    @property
    def status(self) -> Status:
        """UNKNOWN when some delay was undecided (:attr:`unknown`); else, with intervals,
        PROVED (every LMI interval proved), STABLE (the spectral judge: counted roots) or
        CERTIFIED (the LMI judge, at the delays evaluated); with none, UNSTABLE (spectral
        judge) or INFEASIBLE (LMI judge)."""
        if self.unknown:
            return Status.UNKNOWN
        if not self.intervals:
            return Status.INFEASIBLE if self.judge == "lmi" else Status.UNSTABLE
        return {"proved": Status.PROVED, "crossings": Status.STABLE}.get(
            self.evidence, Status.CERTIFIED if self.judge == "lmi" else Status.STABLE)

    @property
    def why(self) -> str:
        """:attr:`unknown_reason` when delays were undecided; else what backs the answer
        when it is not a proof or a count ("sampled" LMI intervals, no interval)."""
        if self.unknown:
            return self.unknown_reason or f"{len(self.unknown)} delay(s) undecided"
        if not self.intervals:
            return (f"no delay of [{self.a:g}, {self.b:g}] certified by the LMIs"
                    if self.judge == "lmi" else f"no stable delay in [{self.a:g}, {self.b:g}]")
        if self.evidence == "sampled":
            return "the intervals are checked at the delays evaluated only"
        return ""

    def raise_for_status(self):
        """Return self when PROVED, CERTIFIED or STABLE (stability intervals found, no
        delay undecided), else raise :class:`~krasovskii._errors.ResultError`."""
        return raise_unless(self, (Status.PROVED, Status.CERTIFIED, Status.STABLE))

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
        lines += self._evidence_lines()
        if self.unknown:
            lines.append(f"  {len(self.unknown)} of the evaluated delays are unknown (read as "
                         f"not stable), first r = {min(self.unknown):g}: "
                         f"{self.unknown_reason or 'the judge could not decide'}")
        lines.append(f"evaluations: {self.evaluations}   wall time: {self.wall_time_s:.3f} s")
        if "degree" in self.judge_info:
            info = self.judge_info
            lines.append(f"degree: {info['degree']}"
                         + (f" (max {info['max_degree']}, used {info.get('degrees_used')})"
                            if info["degree"] == "auto" else "")
                         + f"   decision variables: {info['decision_variables']}")
        return "\n".join(lines)


    def _evidence_lines(self):
        lines = []
        if self.judge == "lmi":
            if self.evidence == "proved":
                lines.append("  evidence: every delay of every interval proved stable (ball "
                             "arithmetic)")
            else:
                lines.append(f"  evidence: sampled -- the LMIs are certified at the "
                             f"{self.evaluations} evaluated delays only, not between them"
                             + ("" if self.proofs is not None else " (--prove proves them)"))
            if self.extra.get("cut_at"):
                lines.append("  cut where the roots change stability: " + ", ".join(
                    f"[{x:.6f}, {y:.6f}]" for x, y in self.extra["cut_at"]))
        if self.crossings is not None:
            if self.judge != "lmi":
                lines.append("  evidence: every delay outside the brackets proved free of "
                             "imaginary-axis roots; the roots counted once per piece")
            lines.append(f"  imaginary-axis crossings: {len(self.crossings)}"
                         + (" (r, omega, roots entering + / leaving -)" if self.crossings
                            else ""))
            for c in self.crossings:
                sign = {1: "+", -1: "-", 0: "touching "}[c.direction]
                lines.append(f"    r = {c.delay:.9f}  omega = {c.frequency:.6g}  "
                             f"{sign}{c.roots if c.direction else ''}"
                             f"{' root' if c.roots == 1 else ' roots (pair)'}")
        for note in self.extra.get("notes", ()):
            lines.append(f"  note: {note}")
        return lines


def _bisect(args):
    """Bisect [lo, hi] (verdict ``v_lo`` at lo, the other at hi) down to ``tol``; stops
    also when the midpoint rounds to an end (a bracket one float step wide), so it ends
    for every tolerance.  Returns (lo, hi, evaluations, unknown delays)."""
    judge, lo, hi, v_lo, tol = args
    n = 0
    unknown = []
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi:
            break
        v, x = judge(mid)
        n += 1
        if x != x:  # NaN: the judge could not decide (not stable)
            unknown.append(float(mid))
        if v == v_lo:
            lo = mid
        else:
            hi = mid
    return lo, hi, n, unknown


def _grid_size(a, b, grid):
    """The number of coarse grid points, checked against the limit ``grid_points``."""
    if grid is None:
        npts = max(101, int(math.ceil((b - a) / 0.01)) + 1)
        shown = f"{npts:.6g} (the default spacing 0.01 over [{a:g}, {b:g}])"
        hint = "; or give fewer points with --grid N (Python: grid=N)"
    else:
        if isinstance(grid, bool) or not isinstance(grid, (int, np.integer)) or grid < 2:
            raise ValidationError(f"grid: expected an integer >= 2, got {grid!r}")
        npts, shown, hint = int(grid), None, ""
    try:
        limits.check("grid_points", npts, "grid", shown=shown)
    except limits.LimitError as exc:
        raise limits.LimitError(f"{exc}{hint}", limit=exc.limit, observed=exc.observed) from None
    return npts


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
        Width of the final bisection brackets; at least 1e-13 (|a| + |b|) (limit
        ``bisection_tol``: below it the brackets would be a few float steps wide).  The
        bisection also stops when a midpoint rounds to an end, so it always terminates.
    grid : int, optional
        Number of coarse grid points (default: spacing 0.01, at least 101 points), at most
        the limit ``grid_points`` (soft: lifted by ``--force`` / ``limits.lifted()``).
        Stable intervals narrower than the spacing may be missed; refine the grid if in
        doubt.
    executor : object with ``map``, optional
        Evaluates grid points and bisections in parallel (a ThreadPoolExecutor, a
        ProcessPoolExecutor, a Dask client's executor); the judges of this module give the
        serial answer exactly from any of them.
    progress : bool
        Show a progress bar on a terminal (stderr), for the grid and the bisection phase.
    prove : bool
        Prove each interval found stable for every delay in it, as far as possible
        (:func:`krasovskii._proofs.prove_windows`, at the judge's degree): ``result.proofs``
        gives per interval the proved pieces and the proved fraction.  Needs a judge with
        a ``system``.
    literals : dict or ExactSystem, optional
        The exact model for ``prove`` (``SystemFile.literals``).

    Returns
    -------
    SweepResult
        Delays where the judge could not decide count as not stable and are listed in
        ``unknown`` with the reason at the first of them.
    """
    a = as_positive(a, "from")
    b = as_real(b, "to")
    if not b > a:
        raise ValidationError(f"to: expected a number greater than from={a:g}, got {b:g}")
    limits.check("delay", b, "to")
    tol = as_positive(tol, "tol")
    limits.check_at_least("bisection_tol", tol / (abs(a) + abs(b)), "tol",
                          shown=f"{tol:g} / (|from| + |to|) = {tol / (abs(a) + abs(b)):.3g}")
    grid = _grid_size(a, b, grid)
    name = getattr(judge, "name", "custom")
    t0 = time.perf_counter()
    if isinstance(judge, SpectralJudge):
        return _spectral_sweep(judge, a, b, tol, t0, prove, literals, progress)
    rs = np.linspace(a, b, int(grid))
    bar = progress_bar(len(rs), f"sweep ({name}): grid", enabled=progress, unit="r")
    mapper = executor.map if executor is not None else map
    out = []
    for res in mapper(judge, rs):
        out.append(res)
        bar.update()
    verdicts = np.array([v for v, _ in out], dtype=bool)
    values = np.array([x for _, x in out], dtype=float)
    evaluations = len(rs)
    unknown = [float(r) for r, x in zip(rs, values) if x != x]
    jobs = [(judge, rs[i], rs[i + 1], bool(verdicts[i]), tol)
            for i in range(len(rs) - 1) if verdicts[i] != verdicts[i + 1]]
    brackets = []
    steps = max(1, math.ceil(math.log2(max(rs[1] - rs[0], tol) / tol))) if len(rs) > 1 else 1
    bar.total = len(rs) + len(jobs) * steps  # one bar, so a 1 s job shows it whole
    bar.set_description_str(f"sweep ({name}): bisection")
    for (lo, hi, n, unk), job in zip(mapper(_bisect, jobs), jobs):
        evaluations += n
        unknown.extend(unk)
        brackets.append((lo, hi, job[3]))
        bar.update(n)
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
    reason = ""
    if unknown and hasattr(judge, "explain"):
        try:
            reason = str(judge.explain(min(unknown)))
        except (KeyboardInterrupt, SystemExit):
            raise
        except Exception as exc:  # the explanation is a courtesy, never a crash
            reason = f"the judge could not say why ({type(exc).__name__}: {exc})"
    crossings, extra = None, {}
    if isinstance(judge, LMIJudge):
        from .crossing_sweep import cut_by_crossings
        intervals, crossings, extra = cut_by_crossings(judge.system, a, b, tol, intervals, progress)
    proofs = _prove_intervals(judge, intervals, literals) if prove else None
    wall = time.perf_counter() - t0
    hints = ()
    if isinstance(judge, LMIJudge):  # after the wall time, as the CLI computed it before
        from .hints import sweep_gap_hints
        hints = sweep_gap_hints(judge.system, rs, verdicts, extra.get("spectral_intervals"))
    return SweepResult(intervals=intervals, judge=name, evaluations=evaluations,
                       wall_time_s=wall, a=a, b=b, tol=tol, grid=rs, verdicts=verdicts,
                       values=values,
                       boundaries=[(float(lo), float(hi)) for lo, hi, _ in brackets],
                       unknown=tuple(sorted(unknown)), unknown_reason=reason,
                       judge_info=judge.info() if hasattr(judge, "info") else {},
                       proofs=proofs, crossings=crossings, extra=extra, hints=hints)


def _pieces_json(pieces):
    return [{k: (None if isinstance(v, float) and v != v else v) for k, v in p.items()}
            for p in pieces]


def _spectral_sweep(judge, a, b, tol, t0, prove, literals, progress=False) -> SweepResult:
    """The spectral judge's sweep: by the crossings (:mod:`.crossing_sweep`)."""
    from .crossing_sweep import crossing_sweep
    cs = crossing_sweep(judge.system, a, b, tol=tol, progress=progress)
    mids = np.array([0.5 * (p["from"] + p["to"]) for p in cs.pieces], float)
    proofs = _prove_intervals(judge, cs.intervals, literals) if prove else None
    return SweepResult(intervals=cs.intervals, judge="spectral", evaluations=cs.evaluations,
                       wall_time_s=time.perf_counter() - t0, a=a, b=b, tol=tol, grid=mids,
                       verdicts=np.array([p["status"] == "stable" for p in cs.pieces], bool),
                       values=np.array([p["abscissa"] for p in cs.pieces], float),
                       boundaries=cs.brackets, unknown=tuple(cs.unknown),
                       unknown_reason=cs.unknown_reason, proofs=proofs,
                       crossings=tuple(cs.crossings),
                       extra={"pieces": _pieces_json(cs.pieces),
                              "frequency_bound": float(cs.frequency_bound),
                              "notes": list(cs.notes)})


def _prove_intervals(judge, intervals, literals):
    """One :class:`~krasovskii._proofs.IntervalProof` per interval (a single delay: none)."""
    from .._proofs import IntervalProof, prove_windows
    system = getattr(judge, "system", None)
    if system is None:
        raise ValidationError("prove: the judge has no system to prove the intervals of")
    degree = getattr(judge, "degree", 0)
    if degree == "auto":  # the feasible sets are nested: the highest degree that certified
        # a delay of the sweep holds a certificate for every delay certified below it
        used = getattr(judge, "degrees_used", None) or {}
        degree = max(used) if used else getattr(judge, "max_degree", 0)
    degree = degree if isinstance(degree, int) else 0
    wide = [(lo, hi) for lo, hi in intervals if hi > lo]
    try:
        got = iter(prove_windows(system, wide, literals=literals, degree=degree,
                                 solver=getattr(judge, "solver_name", "CLARABEL")))
    except UnsupportedModelError as exc:  # several delays: the proofs refuse, say why
        why = f"not proved: the interval proofs do not handle this system yet ({exc})"
        got = iter([IntervalProof(lo, hi, message=why) for lo, hi in wide])
    return tuple(next(got) if hi > lo else
                 IntervalProof(lo, hi, message="a single delay: no interval to prove")
                 for lo, hi in intervals)
