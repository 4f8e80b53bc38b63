"""Hints the library gives with an answer (a result's ``hints``; the CLI only renders them).

One hint today: the LMIs (49)+(52) are a *sufficient* condition, so where they are
infeasible but the characteristic roots say stable, a richer Liapunov-Krasovskii
functional (a higher Legendre degree) may close the gap.
"""

from __future__ import annotations

import math

__all__ = ["lmi_sufficient_only", "lmi_gap_hints", "sweep_gap_hints"]


def lmi_sufficient_only(evidence: str) -> str:
    """The note given when the LMIs miss stability the roots see (``evidence``: what the
    roots say, where)."""
    return (f"{evidence} where the LMIs are infeasible: the LMI test is sufficient only; a "
            "richer Liapunov-Krasovskii functional (--degree N) may close the gap")


def lmi_gap_hints(feasible: bool, r: float, abscissa) -> tuple:
    """The hints of one stability answer: the "sufficient only" note when the LMIs are
    not feasible at ``r`` and the spectral ``abscissa`` (known, finite) is negative."""
    if feasible or abscissa is None or not abscissa < 0:
        return ()
    return (lmi_sufficient_only(f"the characteristic roots say stable at r = {r:g} "
                                f"(spectral abscissa {abscissa:+.4g})"),)


def sweep_gap_hints(system, grid, verdicts, stable_intervals=None) -> tuple:
    """The hints of an LMI sweep: the "sufficient only" note when the roots say stable at
    some coarse-grid delay where the LMIs failed.

    ``stable_intervals``: the stable pieces of the crossing sweep the LMI sweep already
    made (counted roots, no root on the axis inside): a failed grid point inside one of
    them is such a delay, at no extra cost.  Without them (the crossing scan failed), one
    root computation per failed grid point."""
    pts = [float(r) for r, v in zip(grid, verdicts) if not v]
    if stable_intervals is not None:
        gap = [r for r in pts if any(lo <= r <= hi for lo, hi in stable_intervals)]
    else:
        from .._judges.spectrum import spectral_abscissa
        gap = [r for r in pts if math.isfinite(a := spectral_abscissa(system, r)) and a < 0]
    if not gap:
        return ()
    return (lmi_sufficient_only(f"the characteristic roots say stable at {len(gap)} checked "
                                f"delays (e.g. r = {gap[0]:.6g})"),)
