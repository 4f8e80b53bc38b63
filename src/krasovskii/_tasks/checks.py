"""The independent judges as the tasks read them: known or unknown, and why.

Every task that quotes a spectral abscissa or an L2 gain beside an LMI verdict gets it
from here, as a small record that says whether the number is *known*:

* the spectrum is known when the root computation finished and certified that no root
  lies to the right of the one reported (``complete``); otherwise the abscissa is NaN and
  ``reason`` says why (the collocation size cap was reached, no root could be verified,
  the data exceed a documented limit, a numerical routine failed);
* the L2 gain is known when the spectrum is known and stable and the frequency search
  finished (a "tail uncertain" search still gives a true lower bound of the gain: the
  largest value it evaluated).

An unknown judge is never read as "stable", and never as a contradiction of a certified
LMI: only a *known* abscissa >= 0 against a certificate is one (and is reported as such).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from .._errors import KrasovskiiError
from .._validate import check_delay

__all__ = ["SpectralCheck", "GainCheck", "spectral_check", "gain_check", "check_delay"]


@dataclass(frozen=True)
class SpectralCheck:
    """The spectral abscissa as a judge: ``abscissa`` is NaN when ``known`` is False."""

    abscissa: float
    known: bool
    reason: str = ""

    @property
    def stable(self) -> bool:
        return self.known and self.abscissa < 0

    @property
    def unstable(self) -> bool:
        """A known abscissa >= 0 (a verified root in the closed right half-plane)."""
        return self.known and self.abscissa >= 0

    def describe(self, what: str = "spectrum") -> str:
        """'spectrum unknown: <reason>' (empty when known)."""
        return "" if self.known else f"{what} unknown: {self.reason}"


@dataclass(frozen=True)
class GainCheck:
    """The true L2 gain as a judge: ``gain`` is None when ``known`` is False."""

    gain: Optional[float]
    known: bool
    reason: str = ""
    status: str = ""


def _failure_reason(exc: BaseException) -> str:
    if isinstance(exc, KrasovskiiError):
        return str(exc)
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return f"the root computation failed ({type(exc).__name__}{': ' + text if text else ''})"


def spectral_check(system, r: float) -> SpectralCheck:
    """The spectral abscissa of ``system`` at ``r`` as a judge that may be unknown.

    Uses :func:`krasovskii._judges.spectrum.spectrum` (rightmost root, with its
    completeness certificate) and, when the judge provides them, its ``verdict`` and
    ``reason``.  Nothing raises: a limit or a numerical failure of the judge makes the
    answer unknown, with the message as the reason.
    """
    from .._judges.spectrum import spectrum
    try:
        res = spectrum(system, r, count=1)
    except (KeyboardInterrupt, SystemExit):
        raise
    except Exception as exc:  # a judge that cannot answer: unknown, with the reason
        return SpectralCheck(float("nan"), False, _failure_reason(exc))
    a = float(res.abscissa)
    complete = bool(getattr(res, "complete", True))
    verdict = getattr(res, "verdict", None)
    reason = getattr(res, "reason", None)
    if verdict is not None and str(getattr(verdict, "value", verdict)).lower() == "unknown":
        complete = False
    if not math.isfinite(a):
        return SpectralCheck(float("nan"), False, reason or "no characteristic root could be "
                             "verified (Newton refinement rejected every candidate)")
    if not complete:
        return SpectralCheck(float("nan"), False, reason or (
            f"the roots could not be certified complete (the collocation reached "
            f"N = {res.N} intervals, its size cap, before the root bound certified that "
            f"no root lies right of {a:+.6g})"))
    return SpectralCheck(a, True, "")


def gain_check(system, r: float, spectral: Optional[SpectralCheck] = None) -> GainCheck:
    """The true L2 gain sup_w sigma_max G(i w) of a stable ``system``, or unknown.

    ``spectral``: the already computed :func:`spectral_check` (the gain is only sought when
    it is known and stable).
    """
    spectral = spectral if spectral is not None else spectral_check(system, r)
    if not spectral.known:
        return GainCheck(None, False, spectral.describe("spectrum"), "stability unknown")
    if not spectral.stable:
        return GainCheck(math.inf, True, "unstable", "unstable")
    from .._judges.frequency import l2_gain
    try:
        res = l2_gain(system, r)
    except (KeyboardInterrupt, SystemExit):
        raise
    except Exception as exc:
        return GainCheck(None, False, _failure_reason(exc).replace("root computation",
                                                                     "gain search"), "failed")
    status = str(res.status)
    if status in ("ok", "tail uncertain", "no channel") and math.isfinite(res.gain):
        return GainCheck(float(res.gain), True, "", status)
    why = {"stability unknown": "the roots needed by the frequency search could not be "
                                "certified complete",
           "no root verified": "no characteristic root could be verified",
           "unstable": "the frequency search found a root with Re s >= 0"}.get(status, status)
    return GainCheck(None, False, why, status)
