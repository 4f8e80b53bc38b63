"""The verdict of a list of refined roots, settled by counting (:mod:`.counting`).

A list of roots is *complete* only when the argument principle counts, in Re s >= alpha
with alpha just left of the last reported root, exactly the roots found there; the
abscissa is *known* when the count matches at alpha just left of the rightmost root.
"stable" needs one of the two with a negative abscissa, or a count of zero roots in
Re s >= alpha for some alpha in (abscissa, 0) (then stability is proved but the abscissa
is only a lower bound: the rightmost root found); "unstable" needs a root with
Re s >= 0 that passed the residual check (true even when the list is incomplete).
Everything else is "unknown", with the reason -- in particular a true root that the
refinement dropped (a count larger than the roots found) never leaves a "stable" or a
complete list behind.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .characteristic import CharacteristicProblem
from .counting import count_roots
from .refine import roots_at


class Evidence(NamedTuple):
    """What the counts say about the roots ``z`` (rightmost first, conjugates included)."""

    complete: bool        # every root right of the last reported one is listed
    known: bool           # every root with Re s >= count_alpha (<= the abscissa) is listed
    stable: bool          # no root with Re s >= some alpha < 0 is missing (and none found)
    count_alpha: float    # the alpha of the matching count (NaN if none matched)
    counted: int          # the roots counted there (-1 if none matched)
    missing: int          # how many more roots a count found than the list (0 if none)
    reason: str           # why the list is not complete / the abscissa not known


def _gap_alpha(z: np.ndarray, k: int, r: float, f: float = 1.0) -> float:
    """alpha just left of z[k].real and right of the next distinct real part (``f``
    scales the distance)."""
    b = float(z[k].real)
    tiny = 1e-9 * (1.0 + abs(b))
    left = z.real[z.real < b - tiny]
    gap = b - float(left.max()) if left.size else math.inf
    delta = min(0.5 * gap, f * 0.01 / r, f * 1e-3 * (1.0 + abs(b)))
    return b - max(delta, 1e-7 * (1.0 + abs(b)))


def _count_at(P: CharacteristicProblem, z: np.ndarray, k: int):
    """(count, matched, found) just left of z[k].real; when a root lies next to the
    contour, retried further from z[k] (within the gap) and then closer."""
    for f in (1.0, 8.0, 0.125):
        c = count_roots(P, _gap_alpha(z, k, P.H, f), hints=z)
        if c.number is not None or "next to the counting contour" not in c.reason:
            break
    found = int(np.count_nonzero(z.real >= c.alpha))
    return c, c.number is not None and c.number == found, found


def _why(c, found: int) -> str:
    if c.number is None:
        return f"roots not counted in Re s >= {c.alpha:.6g} ({c.reason})"
    return (f"the argument principle counts {c.number} roots with Re s >= {c.alpha:.6g}, "
            f"{found} were found there")


def gather(P: CharacteristicProblem, z: np.ndarray, count: int) -> Evidence:
    """Count the roots of ``P`` right of the reported ones (``z``: every refined root,
    rightmost first with conjugates; the first ``count`` are reported)."""
    nan = float("nan")
    if z.size == 0:
        return Evidence(False, False, False, nan, -1, 0, "")
    last = min(count, z.size) - 1
    c, ok, found = _count_at(P, z, last)
    if ok:
        return Evidence(True, True, float(z[0].real) < 0, c.alpha, c.number, 0, "")
    missing = max(0, (c.number or 0) - found)
    reason = _why(c, found)
    if last > 0:  # the rightmost roots alone: the abscissa
        c, ok, found = _count_at(P, z, 0)
        if ok:
            return Evidence(False, True, float(z[0].real) < 0, c.alpha, c.number, missing,
                            reason)
        missing = max(missing, (c.number or 0) - found)
        reason = _why(c, found)
    a0 = float(z[0].real)
    if a0 < 0:  # no root at all right of a point between the abscissa and 0
        c = count_roots(P, -min(0.5 * abs(a0), 1.0 / P.H), hints=z)
        if c.number == 0:
            return Evidence(False, False, True, c.alpha, 0, missing, reason)
        if c.number is not None:
            missing = max(missing, c.number)
            reason = (f"the argument principle counts {c.number} roots with Re s >= "
                      f"{c.alpha:.6g}, none were found there")
    return Evidence(False, False, False, nan, -1, missing, reason)


class Outcome(NamedTuple):
    roots: np.ndarray
    residuals: np.ndarray
    dropped: int
    N: int
    r: float
    complete: bool
    verdict: str
    reason: str
    count_alpha: float = float("nan")
    counted: int = -1
    missing: bool = False


def verdict_of(z, complete, reason):
    """"stable" only when complete with abscissa < 0; "unstable" when a verified root has
    Re s >= 0 (found roots are real even when the list is incomplete); else "unknown"."""
    if z.size == 0:
        return "unknown", reason or ("no collocation eigenvalue refined to a root of the "
                                     "exact characteristic equation (ill-scaled data?)")
    if z[0].real >= 0:
        return "unstable", ""
    if complete:
        return "stable", ""
    return "unknown", reason


def settle(P, z, e, dropped, N, count, hint="") -> Outcome:
    """The outcome of the refined roots z (all found, conjugates included), by counting.

    When a count finds more roots than the list, more candidates of the same collocation
    (N > 0) are refined first (the list stops at ``count`` roots; the count may include
    neighbours with nearly the same real part)."""
    ev = gather(P, z, count)
    for _ in range(2):
        if not (ev.missing and N):
            break
        z2, e2, d2, _ = roots_at(P, N, z.size + ev.missing + 1, trusted_only=True)
        if z2.size <= z.size:
            break
        z, e, dropped = z2, e2, d2
        ev = gather(P, z, count)
    z, e = z[:count], e[:count]
    if z.size and z[0].real >= 0:
        verdict, reason = "unstable", ""
    elif z.size and (ev.known or ev.stable):
        verdict, reason = "stable", ""
    else:
        verdict, reason = verdict_of(z, False, "; ".join(x for x in (ev.reason, hint) if x))
    return Outcome(z, e, dropped, N, P.r, ev.complete, verdict, reason, ev.count_alpha,
                    ev.counted, ev.missing)
