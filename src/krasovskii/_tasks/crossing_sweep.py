"""Stability intervals by the crossings of the characteristic roots (the spectral sweep).

The number N(r) of roots in the open right half-plane changes only where a root crosses
the imaginary axis.  :func:`~krasovskii._judges.spectrum.crossings.imaginary_axis_crossings`
proves every delay of [a, b] outside a few narrow zones free of such crossings and polishes
the crossings inside them; between two zones N is constant.  On each such piece N is
counted once, at its middle, by :func:`~krasovskii._judges.spectrum.spectrum` (a spectrum
certified complete), and checked against the N predicted from the piece before and the
directions of the crossings between them: a piece is stable when N = 0 there and the two
agree (or no prediction is possible: an unexplained zone before it); a disagreement, a
negative prediction or an incomplete spectrum make the piece unknown (not stable), with
the reason.  No grid: a stability change as narrow as the zones (about ``tol``) is found.
Systems with several delays (issue 17) are swept the same way: every delay and window edge
that depends on r moves with it, the fixed ones stay (the scan's bounds cover each term).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


from .._display import progress_bar
from .._judges.spectrum import spectrum
from .._judges.spectrum.crossings import DEFAULT_BUDGET, imaginary_axis_crossings

__all__ = ["CrossingSweep", "crossing_sweep", "rhp_count", "cut_by_crossings"]

#: the most roots counted in the right half-plane (the documented limit root_count)
_MAX_COUNT = 200


def rhp_count(system, r: float):
    """(N, reason, abscissa): the number of characteristic roots with Re s > 0 at r, from a spectrum
    certified complete to the right of its last root; N is None when it cannot be counted
    (incomplete spectrum, a root within rounding of the axis), with the reason."""
    count = 4
    while True:
        try:
            res = spectrum(system, r, count=count)
        except Exception as exc:  # a limit or a failure: not countable, never stable
            return None, f"the spectrum at r = {r:.9g} failed ({exc})", math.nan
        re = res.roots.real
        if res.verdict == "stable" and not (re >= 0).any():
            # the count backs it even when the list is not complete further left: every
            # root with Re s >= count_alpha (< 0) is listed, and none has Re s >= 0
            return 0, "", float(res.abscissa)
        if not res.complete or res.verdict == "unknown":
            return None, (f"the spectrum at r = {r:.9g} is not certified complete"
                          + (f": {res.reason}" if res.reason else "")), math.nan
        near = abs(res.roots) * 1e-12 + 1e-13
        if any(abs(x) <= e for x, e in zip(re, near)):
            return (None, f"a root at r = {r:.9g} lies within rounding of the imaginary axis",
                    math.nan)
        if re.size < count or re[-1] < 0:
            return int((re > 0).sum()), "", float(res.abscissa)
        if count >= _MAX_COUNT:
            return (None, f"more than {_MAX_COUNT} roots in the right half-plane at "
                          f"r = {r:.9g}", math.nan)
        count = min(2 * count, _MAX_COUNT)


@dataclass(frozen=True)
class CrossingSweep:
    """Pieces of [a, b] between the crossing zones, each with its root count.

    Attributes
    ----------
    intervals : list of (float, float)
        The stable pieces (N = 0, counted and consistent).
    pieces : list of dict
        ``from``, ``to``, ``roots_rhp`` (N counted at the middle, None if not countable),
        ``predicted`` (from the crossings, None if not predictable), ``status``
        ("stable", "unstable", "unknown"), ``reason`` and ``abscissa`` (of the spectrum
        at the middle, NaN if not countable).
    brackets : list of (float, float)
        The zones not proved free of crossings (each contains crossings or is unknown).
    crossings : list of Crossing
    evaluations : int
        Cell evaluations of the scan plus spectra.
    unknown : list of float
        Delays (piece middles, zone middles) that could not be decided.
    unknown_reason : str
    """

    intervals: list
    pieces: list
    brackets: list
    crossings: list
    evaluations: int
    unknown: list = field(default_factory=list)
    unknown_reason: str = ""
    frequency_bound: float = math.nan
    notes: tuple = ()
    #: the zones themselves (:class:`~krasovskii._judges.spectrum.crossings.CrossingZone`)
    zones: tuple = ()


def crossing_sweep(system, a: float, b: float, *, tol: float = 1e-5,
                   budget: int = DEFAULT_BUDGET, progress: bool = False) -> CrossingSweep:
    """The stable delays of [a, b] by the imaginary-axis crossings (module docstring).

    Parameters
    ----------
    system : DelaySystem
    a, b : float
        0 < a < b (checked by the caller).
    tol : float
        The zones around the crossings are at most about ``tol`` wide (strips of tol / 8).
    budget : int
        Cell evaluations of the crossing scan.
    progress : bool
        Progress bars (stderr, a terminal only) for the scan and for the root counts.

    Returns
    -------
    CrossingSweep
    """
    scan = imaginary_axis_crossings(system, a, b, tol=tol / 2, budget=budget,
                                    progress=progress)
    zones = [z for z in scan.zones if z.hi >= a and z.lo <= b]
    bar = progress_bar(len(zones) + 1, "sweep (spectral): root counts", enabled=progress,
                       unit="piece")
    pieces, unknown, reasons = [], [], []
    prev_n, prev_zone, spectra, lo = None, None, 0, a
    for z in zones + [None]:
        hi = b if z is None else max(a, z.lo)
        if hi > lo:
            mid = 0.5 * (lo + hi)
            n, why, absc = rhp_count(system, mid)
            spectra += 1
            bar.update()
            pred = None
            if prev_n is not None and prev_zone is not None and not prev_zone.unknown:
                pred = prev_n + sum(c.change for c in prev_zone.crossings)
            status = "unknown" if n is None else ("stable" if n == 0 else "unstable")
            if n is not None and pred is not None and pred != n:
                why = (f"the crossings predict {pred} root(s) in the right half-plane at "
                       f"r = {mid:.9g}, the spectrum counts {n}")
                status = "unknown"
                if pieces and pieces[-1]["status"] == "stable":  # either may be wrong
                    pieces[-1].update(status="unknown", reason=why)
                    unknown.append(0.5 * (pieces[-1]["from"] + pieces[-1]["to"]))
            elif n is not None and pred is not None and pred < 0:
                why, status = f"the crossings predict a negative count at r = {mid:.9g}", \
                    "unknown"
            pieces.append({"from": float(lo), "to": float(hi), "roots_rhp": n,
                           "predicted": pred, "status": status, "reason": why,
                           "abscissa": absc})
            if status == "unknown":
                unknown.append(mid)
                reasons.append(why)
            prev_n = n
        if z is not None:
            if z.unknown:
                unknown.append(0.5 * (z.lo + z.hi))
                reasons.append(z.unknown)
            lo = max(lo, min(b, z.hi))
            prev_zone = z
    bar.close()
    intervals = [(p["from"], p["to"]) for p in pieces if p["status"] == "stable"]
    return CrossingSweep(intervals=intervals, pieces=pieces,
                         brackets=[(float(z.lo), float(z.hi)) for z in zones],
                         crossings=list(scan.crossings),
                         evaluations=scan.evaluations + spectra, unknown=sorted(unknown),
                         unknown_reason=reasons[0] if reasons else "",
                         frequency_bound=scan.frequency_bound, notes=scan.notes,
                         zones=tuple(zones))


def _intersect(intervals, allowed):
    out = []
    for lo, hi in intervals:
        for x, y in allowed:
            p, q = max(lo, x), min(hi, y)
            if q > p or (q == p and lo == hi):
                out.append((float(p), float(q)))
    return out


def _admissible(cs, a, b):
    """The delays an LMI certificate may claim by the crossing scan: the stable and the
    unknown pieces, unknown zones, and the part of a zone before its first (after its last)
    crossing when the piece on that side is stable -- all but where a root is known in the
    closed right half-plane."""
    ok = [(p["from"], p["to"]) for p in cs.pieces if p["status"] != "unstable"]
    stable = {(p["from"], p["to"]) for p in cs.pieces if p["status"] == "stable"}
    for z in cs.zones:
        if z.unknown or not z.crossings:
            ok.append((z.lo, z.hi))
            continue
        first = min(c.delay for c in z.crossings)
        last = max(c.delay for c in z.crossings)
        # (a polished crossing is known to about 1e-14 r: keep well clear of it)
        first, last = first - 1e-9 * (1 + first), last + 1e-9 * (1 + last)
        if any(hi == max(a, z.lo) for lo, hi in stable) and first > z.lo:
            ok.append((z.lo, first))
        if any(lo == min(b, z.hi) for lo, hi in stable) and last < z.hi:
            ok.append((last, z.hi))
    merged = []
    for x, y in sorted(ok):
        if merged and x <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(merged[-1][1], y))
        else:
            merged.append((x, y))
    return merged


def cut_by_crossings(system, a, b, tol, intervals, progress=False):
    """The LMI intervals (certified at the sampled delays) cut to the delays the crossing
    scan admits (:func:`_admissible`: not where a root is known in the closed right
    half-plane).

    Returns
    -------
    (intervals, crossings, extra)
        The cut intervals, the crossings (None if the scan failed) and the keys the sweep
        adds: ``sampled_intervals`` (as sampled), ``spectral_intervals``, ``cut_at``.
    """
    try:
        cs = crossing_sweep(system, a, b, tol=tol, progress=progress)
    except (KeyboardInterrupt, SystemExit):
        raise
    except Exception as exc:  # the LMI answer stands; say that it was not cross-checked
        return intervals, None, {"sampled_intervals": [list(x) for x in intervals],
                                 "crossing_scan": f"failed ({type(exc).__name__}: {exc})"}
    allowed = _admissible(cs, a, b)
    cut = _intersect(intervals, allowed)
    gaps, prev = [], a
    for x, y in allowed:
        if x > prev:
            gaps.append((prev, x))
        prev = max(prev, y)
    if prev < b:
        gaps.append((prev, b))
    removed = [(max(x, lo), min(y, hi)) for x, y in gaps for lo, hi in intervals
               if min(y, hi) > max(x, lo)]
    removed = [[float(x), float(y)] for x, y in removed]
    return cut, tuple(cs.crossings), {"sampled_intervals": [list(x) for x in intervals],
                                      "spectral_intervals": [list(x) for x in cs.intervals],
                                      "cut_at": removed}
