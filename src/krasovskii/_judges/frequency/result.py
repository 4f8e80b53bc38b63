"""The outcome of :func:`~krasovskii._judges.frequency.l2_gain`: :class:`L2GainResult`."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..._serial import JsonLayout, Serialised
from ..._status import Status, raise_unless

__all__ = ["L2GainResult"]


@dataclass(frozen=True, eq=False)
class L2GainResult(Serialised):
    """The L2 gain (H-infinity norm) of w -> z.

    Attributes
    ----------
    gain : float
        sup_w sigma_max(G(i w)); inf if the system is not exponentially stable (there is
        no finite L2 gain); NaN if its stability is unknown.
    peak_frequency : float
        Where the supremum is reached; inf when it is the limit sigma_max(D2) at
        w -> infinity; nan when unstable or unknown.
    status : str
        ``"ok"``; ``"unstable"`` (a characteristic root with Re s >= 0, gain inf);
        ``"stability unknown"`` (the roots could not be certified complete, gain NaN);
        ``"no channel"`` (no disturbance or no output: gain 0); ``"tail uncertain"`` (the
        envelope above the searched band could not be brought below gain (1 + rtol)
        within the frequency budget: ``gain`` is a lower bound, ``tail_bound`` an upper
        estimate).
    abscissa : float
        The spectral abscissa (NaN when unknown; for an unstable system whose root list
        is incomplete, the real part of a verified root with Re s >= 0).
    limit : float
        sigma_max(D2), the limit of sigma_max G(i w) as w -> infinity.
    tail_bound : float
        An upper bound of sigma_max G(i w) above the searched band (the envelope).
    band : float
        The upper end of the densely searched band.
    evaluations : int
        Number of evaluations of G (and of the envelope).
    r : float
    reason : str
        Why the status is not "ok" (empty when it is): the unstable root, why stability
        is unknown, or why the tail is uncertain.
    """

    gain: float
    peak_frequency: float
    status: str
    abscissa: float
    limit: float
    tail_bound: float
    band: float
    evaluations: int
    r: float
    reason: str = ""

    #: ``status`` is the older field (its own words): the Status is "answer_status"
    _json = JsonLayout(status="answer_status")

    @property
    def answer_status(self) -> Status:
        """:attr:`status` in the library's vocabulary (named so because ``status`` is the
        older field): COMPUTED ("ok", "no channel"), UNSTABLE ("unstable"), UNKNOWN
        (anything else: "stability unknown", "tail uncertain", ...)."""
        return {"ok": Status.COMPUTED, "no channel": Status.COMPUTED,
                "unstable": Status.UNSTABLE}.get(self.status, Status.UNKNOWN)

    @property
    def why(self) -> str:
        """:attr:`reason` (empty when the status is "ok")."""
        return self.reason

    def raise_for_status(self):
        """Return self when COMPUTED, else raise :class:`~krasovskii._errors.ResultError`."""
        return raise_unless(self, (Status.COMPUTED,))

    def to_dict(self) -> dict:
        """The fields as a dict of plain floats/ints/strings.

        Non-finite values (an infinite gain or peak frequency) stay floats;
        :func:`krasovskii.to_json` writes them as null.
        """
        return super().to_dict()

    def __str__(self) -> str:
        if self.status == "unstable":
            return (f"L2 gain at r = {self.r:g}: inf (unstable, spectral abscissa "
                    f"{self.abscissa:+.6g}: {self.reason})")
        if self.status == "stability unknown":
            return f"L2 gain at r = {self.r:g}: unknown ({self.reason})"
        where = ("as w -> inf" if math.isinf(self.peak_frequency)
                 else f"at w = {self.peak_frequency:.8g}")
        status = self.status + (f": {self.reason}" if self.reason else "")
        return (f"L2 gain at r = {self.r:g}: {self.gain:.10g} {where} [{status}]\n"
                f"  sigma_max(D2) = {self.limit:.10g}, envelope above w = {self.band:.4g}: "
                f"<= {self.tail_bound:.10g}; spectral abscissa {self.abscissa:+.6g}; "
                f"{self.evaluations} evaluations")
