"""Certify the stability windows of a system: the roots find them, the LMIs prove them.

The spectral sweep finds the windows in [a, b] (the imaginary-axis crossings of the roots,
:mod:`.crossing_sweep`: no window narrower than a grid is missed); then each window is
sampled by the LMIs (49) + (52) with the smallest Legendre degree whose feasible window,
checked at a seed and by bisection towards the ends, agrees with the spectral one within
``tol`` at both ends (or the best reached up to ``max_degree``): that is the ``sampled``
window, certified at the delays evaluated only.  The feasible sets are nested in the
degree, so each degree starts from the window sampled by the one before and only moves its
ends outwards.  What is *certified* is what the ball-arithmetic interval proofs cover
(:func:`krasovskii._proofs.prove_windows`, at the window's degree): every delay of it is
proved stable.  An LMI can only prove: a window the proofs do not reach is reported as such
("certified": null), never as unstable.  Where the LMIs or the proofs refuse the system
(several delays, issue 17, not yet generalised there) the windows still come from the
roots; each says why it has no LMI sample (``lmi_message``) or no proof
(``proof_refused``), and the result is never CERTIFIED or PROVED.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from .._threads import with_single_threaded_blas
from .._validate import as_positive
from .._lmi.augmented import MAX_AUTO_DEGREE, as_degree
from .._model.delays import UnsupportedModelError
from .._model.system import DelaySystem
from .._serial import JsonLayout, Serialised
from .._status import Status, raise_unless
from .degree import fit_largest, policy_degrees, search_degrees
from .options import DegreePolicy
from .sweep import LMIJudge, SpectralJudge, stability_intervals

__all__ = ["CertifyResult", "certify_windows"]

#: trial points (fractions of the window) for a first certified delay at a degree
SEEDS = (0.5, 0.25, 0.75, 0.125, 0.875, 0.0625, 0.9375)


@dataclass(frozen=True, eq=False)
class CertifyResult(Serialised):
    """The stability windows of a sweep, each with its LMI certificate.

    Attributes
    ----------
    windows : list of dict
        Per spectral window: ``spectral`` [a, b]; ``sampled`` [a, b] or None (the
        largest window around an LMI-certified delay whose ends were certified, at
        ``degree``: checked at points only); ``certified`` (the spectral window when the
        proofs cover all of it, else the largest proved piece, or None); ``proven`` (the
        proved pieces), ``proven_fraction`` (of the spectral window), ``proof_verdict``,
        ``solves``, ``proof``, ``proof_message``; ``degree``, ``decision_variables``,
        ``time_s``, ``agrees`` (both sampled ends within ``tol`` of the spectral ones)
        and ``degrees_tried``.
    crossings : tuple
        The imaginary-axis crossings of the spectral sweep.
    """

    windows: list
    a: float
    b: float
    tol: float
    max_degree: int
    wall_time_s: float
    spectral_evaluations: int = 0
    lmi_evaluations: int = 0
    crossings: tuple = ()
    unknown_reason: str = ""

    _json = JsonLayout(keys={"a": "from", "b": "to", "unknown_reason": "spectral_unknown_reason"})

    @property
    def status(self) -> Status:
        """UNKNOWN (the spectral sweep left delays undecided); else, with windows, PROVED
        (every window proved), CERTIFIED (every window has an LMI-certified sample) or
        STABLE (the windows stand by counted roots only); with none, UNSTABLE."""
        if self.unknown_reason:
            return Status.UNKNOWN
        if not self.windows:
            return Status.UNSTABLE
        if all(w.get("proven_fraction", 0.0) >= 1.0 for w in self.windows):
            return Status.PROVED
        if all(w.get("sampled") is not None for w in self.windows) \
                and not self._refused():
            return Status.CERTIFIED
        return Status.STABLE

    def _refused(self) -> str:
        """Why the LMIs or the proofs refused this system (several delays), or ""."""
        return next((w.get("proof_refused") or w.get("lmi_message") for w in self.windows
                     if w.get("proof_refused") or w.get("lmi_message")), "")

    @property
    def why(self) -> str:
        """:attr:`unknown_reason`, or what is missing from a full proof."""
        s = self.status
        if s == Status.UNKNOWN:
            return self.unknown_reason
        if s == Status.UNSTABLE:
            return f"no stability window in [{self.a:g}, {self.b:g}]"
        if s == Status.CERTIFIED:
            return "not every window is proved for every delay"
        if s == Status.STABLE:
            if self._refused():
                return ("the windows stand by counted roots only, sampled by the LMIs where "
                        f"they run and not proved: {self._refused()}")
            return "not every window has an LMI-certified delay"
        return ""

    def raise_for_status(self):
        """Return self when PROVED, CERTIFIED or STABLE, else raise
        :class:`~krasovskii._errors.ResultError`."""
        return raise_unless(self, (Status.PROVED, Status.CERTIFIED, Status.STABLE))

    def __str__(self):
        def fmt(w, none="-"):
            return none if w is None else f"({w[0]:.6f}, {w[1]:.6f})"

        lines = [f"Stability windows over [{self.a:g}, {self.b:g}]: roots, then LMIs "
                 f"(tol {self.tol:g}, degree <= {self.max_degree})",
                 f"{'spectral':>24}  {'sampled (LMI at points)':>24}  "
                 f"{'certified (proved)':>24}  {'degree':>6}  {'NDV':>5}  {'time':>7}",
                 "-" * 100]
        if not self.windows:
            lines.append("  no stability window")
        for w in self.windows:
            mark = "" if w["agrees"] else "  (best reached)"
            lines.append(f"{fmt(w['spectral']):>24}  {fmt(w['sampled'], 'no LMI point'):>24}  "
                         f"{fmt(w['certified'], 'not certified'):>24}  {w['degree']:>6}  "
                         f"{w['decision_variables']:>5}  {w['time_s']:>6.2f}s{mark}")
            lines.append(f"{'':>24}  {w['proof_verdict']}: {100 * w['proven_fraction']:.2f} % "
                         f"of the window proved in {len(w['proven'])} piece(s)"
                         + "".join(f"\n{'':>26}[{a!r}, {b!r}]" for a, b in w["proven"]))
            for key, what in (("lmi_message", "no LMI sample"), ("proof_refused", "not proved")):
                if w.get(key):
                    lines.append(f"{'':>24}  {what}: {w[key]}")
        lines.append("sampled: the LMIs certified at the delays evaluated only; certified: "
                     "every delay proved stable (ball arithmetic)")
        if self.crossings:
            lines.append("imaginary-axis crossings: " + ", ".join(
                f"r = {c.delay:.6f} ({'+' if c.direction > 0 else '-' if c.direction < 0 else '0'}"
                f"{c.roots})" for c in self.crossings))
        if self.unknown_reason:
            lines.append(f"spectral sweep: some delays unknown: {self.unknown_reason}")
        lines.append(f"wall time {self.wall_time_s:.2f} s; evaluations: roots "
                     f"{self.spectral_evaluations}, LMIs {self.lmi_evaluations}")
        return "\n".join(lines)


class _Counted:
    def __init__(self, judge):
        self.judge, self.calls = judge, 0

    def __call__(self, r):
        self.calls += 1
        return self.judge(r)[0]


def _edge(ok, inside, outside, tol):
    """The last certified point between ``inside`` (certified) and ``outside``."""
    while abs(outside - inside) > tol:
        mid = 0.5 * (inside + outside)
        if ok(mid):
            inside = mid
        else:
            outside = mid
    return inside


def _certify_window(ok, lo, hi, tol, previous):
    """The certified window around a certified delay in [lo, hi] (None if none found)."""
    if previous is not None:
        c_lo, c_hi = previous
    else:
        seed = next((lo + f * (hi - lo) for f in SEEDS if ok(lo + f * (hi - lo))), None)
        if seed is None:
            return None
        c_lo = c_hi = seed
    left = lo if ok(lo) else _edge(ok, c_lo, lo, tol)
    right = hi if ok(hi) else _edge(ok, c_hi, hi, tol)
    return [float(left), float(right)]


@with_single_threaded_blas
def certify_windows(system: DelaySystem, a: float, b: float, *, tol: float = 1e-5,
                    max_degree: int = MAX_AUTO_DEGREE, grid=None, solver: str = "CLARABEL",
                    progress: bool = False, prove: bool = False,
                    literals=None) -> CertifyResult:
    """Find the stability windows of ``system`` in [a, b] and certify each by the LMIs.

    Parameters
    ----------
    a, b : float
        The sweep 0 < a < b.
    tol : float
        The ends of the spectral windows are found to tol / 4, the certified ends too;
        a degree is enough when both certified ends are within ``tol`` of the spectral.
    max_degree : int
        The highest Legendre degree tried (:mod:`krasovskii._lmi.augmented`).
    prove : bool
        Kept for compatibility: every window is proved (``certified`` is what the proofs
        cover), with or without it.
    literals : dict or ExactSystem, optional
        The exact model for ``prove`` (``SystemFile.literals``).

    Returns
    -------
    CertifyResult
    """
    t0 = time.perf_counter()
    tol = as_positive(tol, "tol")
    max_degree = as_degree(max_degree, "max_degree", allow_auto=False)
    policy = DegreePolicy("auto", max_degree)
    degrees = policy_degrees(policy, system)
    judges = {}
    refused = {}  # degree -> why the LMIs refuse this system (several delays, issue 17)

    def judge(d):
        if d not in judges:
            judges[d] = _Counted(LMIJudge(system, solver=solver, degree=d, reuse=True))
        return judges[d]

    try:
        fit_largest(degrees, judge)  # before the spectral sweep: once for every window
    except UnsupportedModelError as exc:  # the windows are found by the roots all the same
        refused.update({d: str(exc) for d in degrees})
    spec = stability_intervals(SpectralJudge(system), a, b, tol=tol / 4, grid=grid,
                               progress=progress)
    windows = []
    for lo, hi in spec.intervals:
        t1 = time.perf_counter()
        best = {"cert": None}  # the last window certified: the next degree's seed

        def attempt(d, lo=lo, hi=hi, best=best):
            if d in refused:
                return d, None
            try:
                got = _certify_window(judge(d), lo, hi, tol / 4, best["cert"])
            except UnsupportedModelError as exc:
                refused[d] = str(exc)
                return d, None
            if got is not None:
                best["cert"] = got
            return d, got

        def close(found, lo=lo, hi=hi):
            return found[1] is not None and found[1][0] - lo <= tol and hi - found[1][1] <= tol

        found = search_degrees(policy, system, attempt, done=close, degrees=degrees,
                               improved=lambda found, _: found[1] is not None)
        cert = found.best[1] if found.found else None
        used = found.best[0] if found.found else degrees[0]
        tried, agrees = list(found.tried), close(found.last)
        try:
            ndv = 0 if used in refused else int(judge(used).judge.info()["decision_variables"])
        except UnsupportedModelError as exc:
            refused[used], ndv = str(exc), 0
        windows.append({"spectral": [float(lo), float(hi)], "sampled": cert,
                        "degree": int(used), "decision_variables": ndv,
                        "time_s": time.perf_counter() - t1, "agrees": agrees,
                        "degrees_tried": tried})
        if cert is None and refused:
            windows[-1]["lmi_message"] = refused.get(used) or next(iter(refused.values()))
    if windows:
        from .._proofs import IntervalProof, prove_windows
        t1 = time.perf_counter()
        try:
            proofs = prove_windows(system, [tuple(w["spectral"]) for w in windows],
                                   literals=literals, solver=solver,
                                   degree=[w["degree"] for w in windows])
        except UnsupportedModelError as exc:  # several delays: not proved, and says why
            why = f"the interval proofs do not handle this system yet ({exc})"
            proofs = [IntervalProof(*w["spectral"], message=f"not proved: {why}")
                      for w in windows]
            for w in windows:
                w["proof_refused"] = why
        share = (time.perf_counter() - t1) / len(windows)
        for w, p in zip(windows, proofs):
            w.update({k: v for k, v in p.to_dict().items() if k != "interval"})
            w["certified"] = _proved_part(w["spectral"], p)
            w["time_s"] += share
    return CertifyResult(windows=windows, a=spec.a, b=spec.b, tol=tol, max_degree=max_degree,
                         wall_time_s=time.perf_counter() - t0,
                         spectral_evaluations=spec.evaluations,
                         lmi_evaluations=sum(j.calls for j in judges.values()),
                         crossings=spec.crossings or (), unknown_reason=spec.unknown_reason)


def _proved_part(window, proof):
    """The window when the proofs cover all of it, else the longest proved piece (None)."""
    if proof.proven_fraction >= 1.0:
        return [float(window[0]), float(window[1])]
    if not proof.proven:
        return None
    lo, hi = max(proof.proven, key=lambda p: p[1] - p[0])
    return [float(lo), float(hi)]
