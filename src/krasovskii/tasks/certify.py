"""Certify the stability windows of a system: the roots find them, the LMIs prove them.

The spectral judge finds the windows in [a, b] (a grid and bisection of the rightmost
root's real part); then each window is certified by the LMIs (49) + (52) with the
smallest Legendre degree whose certified window agrees with the spectral one within
``tol`` at both ends (or the best reached up to ``max_degree``).  The feasible sets are
nested in the degree, so each degree starts from the window certified by the one before
and only moves its ends outwards.  An LMI can only prove: a window the LMIs do not reach
is reported as such ("certified": null), never as unstable.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from .._threads import with_single_threaded_blas
from .._validate import as_positive
from ..lmi.augmented import MAX_AUTO_DEGREE, as_degree
from ..model.system import DelaySystem
from .degree import auto_degrees
from .sweep import LMIJudge, SpectralJudge, stability_intervals

__all__ = ["CertifyResult", "certify_windows"]

#: trial points (fractions of the window) for a first certified delay at a degree
SEEDS = (0.5, 0.25, 0.75, 0.125, 0.875, 0.0625, 0.9375)


@dataclass(frozen=True, eq=False)
class CertifyResult:
    """The stability windows of a sweep, each with its LMI certificate.

    Attributes
    ----------
    windows : list of dict
        Per spectral window: ``spectral`` [a, b], ``certified`` [a, b] or None (the
        largest window around a certified delay, at ``degree``), ``degree``,
        ``decision_variables``, ``time_s``, ``agrees`` (both ends within ``tol``) and
        ``degrees_tried``.
    """

    windows: list
    a: float
    b: float
    tol: float
    max_degree: int
    wall_time_s: float
    spectral_evaluations: int = 0
    lmi_evaluations: int = 0

    def to_dict(self) -> dict:
        return {"windows": self.windows, "from": self.a, "to": self.b, "tol": self.tol,
                "max_degree": self.max_degree, "wall_time_s": self.wall_time_s,
                "spectral_evaluations": self.spectral_evaluations,
                "lmi_evaluations": self.lmi_evaluations}

    def __str__(self):
        lines = [f"Stability windows over [{self.a:g}, {self.b:g}]: roots, then LMIs "
                 f"(tol {self.tol:g}, degree <= {self.max_degree})",
                 f"{'spectral':>25}  {'certified (LMI)':>25}  {'degree':>6}  {'NDV':>5}  "
                 f"{'time':>7}", "-" * 76]
        if not self.windows:
            lines.append("  no stability window")
        for w in self.windows:
            sp = f"({w['spectral'][0]:.6f}, {w['spectral'][1]:.6f})"
            ce = ("not certified" if w["certified"] is None
                  else f"({w['certified'][0]:.6f}, {w['certified'][1]:.6f})")
            mark = "" if w["agrees"] else "  (best reached)"
            lines.append(f"{sp:>25}  {ce:>25}  {w['degree']:>6}  {w['decision_variables']:>5}  "
                         f"{w['time_s']:>6.2f}s{mark}")
            if "proven" in w:
                lines.append(f"{'':>25}  {w['proof_verdict']}: {100 * w['proven_fraction']:.2f} % "
                             f"proved in {len(w['proven'])} piece(s)"
                             + "".join(f"\n{'':>27}[{a!r}, {b!r}]" for a, b in w["proven"]))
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
        The highest Legendre degree tried (:mod:`krasovskii.lmi.augmented`).
    prove : bool
        Prove each spectral window stable for every delay in it, as far as possible, at
        the window's degree (:func:`krasovskii.proofs.prove_windows`): each window gets
        ``proven`` (the proved [a, b] pieces), ``proven_fraction``, ``proof_verdict``
        ("proved stable" when all of it is) and ``proof``.
    literals : dict or ExactSystem, optional
        The exact model for ``prove`` (``SystemFile.literals``).

    Returns
    -------
    CertifyResult
    """
    t0 = time.perf_counter()
    tol = as_positive(tol, "tol")
    max_degree = as_degree(max_degree, "max_degree", allow_auto=False)
    degrees = auto_degrees(system, max_degree)
    judges = {}

    def judge(d):
        if d not in judges:
            judges[d] = _Counted(LMIJudge(system, solver=solver, degree=d, reuse=True))
        return judges[d]

    judge(degrees[-1])  # the largest program must fit the documented limits first
    spec = stability_intervals(SpectralJudge(system), a, b, tol=tol / 4, grid=grid,
                               progress=progress)
    windows = []
    for lo, hi in spec.intervals:
        t1 = time.perf_counter()
        cert, used, tried, agrees = None, degrees[0], [], False
        for d in degrees:
            tried.append(d)
            got = _certify_window(judge(d), lo, hi, tol / 4, cert)
            if got is not None:
                cert, used = got, d
                if got[0] - lo <= tol and hi - got[1] <= tol:
                    agrees = True
                    break
        windows.append({"spectral": [float(lo), float(hi)], "certified": cert,
                        "degree": int(used),
                        "decision_variables": int(judge(used).judge.info()["decision_variables"]),
                        "time_s": time.perf_counter() - t1, "agrees": agrees,
                        "degrees_tried": tried})
    if prove and windows:
        from ..proofs import prove_windows
        proofs = prove_windows(system, [tuple(w["spectral"]) for w in windows],
                               literals=literals, solver=solver,
                               degree=[w["degree"] for w in windows])
        for w, p in zip(windows, proofs):
            w.update({k: v for k, v in p.to_dict().items() if k != "interval"})
    return CertifyResult(windows=windows, a=spec.a, b=spec.b, tol=tol, max_degree=max_degree,
                         wall_time_s=time.perf_counter() - t0,
                         spectral_evaluations=spec.evaluations,
                         lmi_evaluations=sum(j.calls for j in judges.values()))
