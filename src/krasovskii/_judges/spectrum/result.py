"""The result type of :func:`krasovskii._judges.spectrum.spectrum`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..._serial import OMIT, JsonLayout, Serialised
from ..._status import Status, raise_unless

__all__ = ["SpectrumResult", "VERDICT_STATUS", "verdict_status"]

#: the spectral verdicts in the library's vocabulary: one map for :class:`SpectrumResult`
#: and :class:`~krasovskii._judges.spectrum.roots.SpectralVerdict`
VERDICT_STATUS = {"stable": Status.STABLE, "unstable": Status.UNSTABLE,
                  "unknown": Status.UNKNOWN}


def verdict_status(verdict: str) -> Status:
    """STABLE, UNSTABLE or UNKNOWN for a spectral verdict ("stable", "unstable",
    "unknown"; anything else: UNKNOWN).

    Parameters
    ----------
    verdict : str

    Returns
    -------
    Status
    """
    return VERDICT_STATUS.get(verdict, Status.UNKNOWN)


def _with_validation(attr):
    """A computed key present only when the roots were validated."""
    return lambda res: OMIT if res.validated is None else getattr(res, attr)


def _count_alpha(value, res):
    """The left edge of the counted region: null when not finite (-inf, NaN)."""
    return float(value) if np.isfinite(value) else None


@dataclass(frozen=True, eq=False)
class SpectrumResult(Serialised):
    """Rightmost characteristic roots of a delay system.

    Attributes
    ----------
    roots : ndarray of complex, read-only
        The roots, rightmost first (conjugate pairs: positive imaginary part first).
    abscissa : float
        The spectral abscissa max Re s (the system is exponentially stable iff < 0).
    dropped_spurious : int
        Collocation eigenvalues examined and rejected (Newton left them, or the exact
        residual was not small): discretisation artefacts.
    residuals : ndarray of float, read-only
        sigma_min(Delta(s)) / scale(s) at each root.
    N : int
        Number of Chebyshev collocation intervals used.
    r : float
        The delay.
    complete : bool
        True when the argument principle (:mod:`.counting`) counts, in Re s >= alpha with
        alpha just left of the last reported root, exactly the roots listed there: no root
        to the right of the last reported one was missed.
    verdict : str
        ``"stable"`` (a count backs it: every root with Re s >= ``count_alpha`` is listed,
        or none lies in Re s >= ``count_alpha`` < 0; abscissa < 0), ``"unstable"`` (a root
        with Re s >= 0 passed the residual check on the exact equation: true even when
        incomplete) or ``"unknown"``.
    reason : str
        Why the verdict is unknown (the collocation size cap, ill-scaled data, a failed
        eigenvalue problem); empty when it is settled.
    validated : tuple of bool, optional
        With validation (:mod:`.validate`): whether each root is proved (a zero of the exact
        det Delta lies in its enclosure).  A candidate that fails is also listed in
        ``unvalidated`` and never sets the abscissa (the abscissa is then that of the
        validated roots).
    enclosure_radius : tuple of float, optional
        The radius of each root's proved enclosure (inf when not validated).
    enclosures : tuple of RootEnclosure, optional
    count_alpha : float, optional
        The left edge of the counted region: every root with Re s >= count_alpha was found
        (-inf: every root, an ODE; NaN: no count matched; JSON null for both).  None for a
        result built by hand (then ``complete`` is taken on trust).
    counted : int, optional
        The number of roots the argument principle counted there (-1 when none matched).
    """

    roots: np.ndarray
    abscissa: float
    dropped_spurious: int
    residuals: np.ndarray
    N: int
    r: float
    complete: bool = True
    verdict: str = ""
    reason: str = ""
    validated: Optional[tuple] = None
    enclosure_radius: Optional[tuple] = None
    enclosures: Optional[tuple] = None
    count_alpha: Optional[float] = None
    counted: Optional[int] = None

    _json = JsonLayout(omit=("enclosures",),
                       omit_none=("validated", "enclosure_radius", "count_alpha", "counted"),
                       convert={"count_alpha": _count_alpha},
                       extra={"stable": "stable",
                              "abscissa_validated": _with_validation("abscissa_validated"),
                              "unvalidated": _with_validation("unvalidated")})

    def __post_init__(self):
        if not self.verdict:  # built by hand: derive it (never "stable" if incomplete)
            if self.roots.size and self.abscissa >= 0:
                v = "unstable"
            elif self.roots.size and self.complete and self.abscissa < 0:
                v = "stable"
            else:
                v = "unknown"
            object.__setattr__(self, "verdict", v)
        if self.verdict not in ("stable", "unstable", "unknown"):
            raise ValueError(f"verdict: expected 'stable', 'unstable' or 'unknown', got "
                             f"{self.verdict!r}")

    @property
    def stable(self):
        """True / False when settled, None when unknown."""
        return None if self.verdict == "unknown" else self.verdict == "stable"

    @property
    def status(self) -> Status:
        """STABLE, UNSTABLE or UNKNOWN: :attr:`verdict` in the library's vocabulary."""
        return verdict_status(self.verdict)

    @property
    def why(self) -> str:
        """:attr:`reason`: why the verdict is unknown (empty when settled)."""
        return self.reason

    def raise_for_status(self):
        """Return self when STABLE, else raise :class:`~krasovskii._errors.ResultError`."""
        return raise_unless(self, (Status.STABLE,))

    @property
    def abscissa_known(self) -> bool:
        """A count shows that no root lies right of the rightmost one listed."""
        if self.count_alpha is None:  # built by hand
            return bool(self.complete)
        return bool(self.roots.size) and self.count_alpha <= float(self.roots[0].real)

    @property
    def abscissa_validated(self) -> Optional[bool]:
        """The abscissa is the real part of a validated root, no candidate that failed
        lies to its right, and a count shows that no root lies right of the roots listed
        (None without validation)."""
        if self.validated is None:
            return None
        if not any(self.validated) or not np.isfinite(self.abscissa):
            return False
        if not self.abscissa_known:
            return False
        return not any(z.real > self.abscissa for z, ok in zip(self.roots, self.validated)
                       if not ok)

    @property
    def unvalidated(self) -> tuple:
        """The candidates that failed validation."""
        if self.validated is None:
            return ()
        return tuple(z for z, ok in zip(self.roots, self.validated) if not ok)

    def to_dict(self) -> dict:
        """JSON-ready: {"abscissa", "roots": [[re, im], ...], "dropped_spurious", "residuals",
        "N", "r", "complete", "verdict", "reason", "stable" (true / false / null =
        unknown), "status", "why"}; "count_alpha" (null when no count matched) and
        "counted" when a count was made; with validation also "validated",
        "enclosure_radius", "abscissa_validated" and "unvalidated".
        """
        return super().to_dict()

    def __str__(self) -> str:
        head = (f"characteristic roots at r = {self.r:g} ("
                + (f"N = {self.N}, " if self.N else "")
                + f"{self.dropped_spurious} spurious dropped"
                + ("" if self.complete else ", NOT certified complete") + ")")
        if self.verdict == "unknown":
            found = ("no root verified" if not self.roots.size else
                     f"spectral abscissa of the roots found {self.abscissa:+.10g}")
            tail = f"  {found}: stability unknown ({self.reason})" if self.reason else \
                f"  {found}: stability unknown"
        elif self.complete or (self.verdict == "stable" and self.abscissa_known):
            tail = f"  spectral abscissa {self.abscissa:+.10g} ({self.verdict})"
        elif self.verdict == "stable":
            tail = (f"  spectral abscissa in [{self.abscissa:+.10g}, {self.count_alpha:+.6g}) "
                    f"(stable: no root counted with Re s >= {self.count_alpha:+.6g})")
        else:
            tail = (f"  spectral abscissa >= {self.abscissa:+.10g} (unstable: a verified "
                    f"root with Re s >= 0; the list is incomplete)")
        lines = [head, tail]
        marks = [""] * len(self.roots)
        if self.validated is not None:
            marks = [f"  validated +/- {rad:.1e}" if ok else "  NOT validated"
                     for ok, rad in zip(self.validated, self.enclosure_radius)]
            lines[1] += ("  [validated]" if self.abscissa_validated else "  [NOT validated]")
        for z, e, mk in zip(self.roots, self.residuals, marks):
            im = f"{z.imag:+.10g}i" if z.imag != 0 else ""
            lines.append(f"  {z.real:+18.10g} {im:<19s} residual {e:.1e}{mk}")
        return "\n".join(lines)
