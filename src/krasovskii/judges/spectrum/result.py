"""The result type of :func:`krasovskii.judges.spectrum.spectrum`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SpectrumResult"]


@dataclass(frozen=True, eq=False)
class SpectrumResult:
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
        True when the root bound R(alpha) certifies that no root to the right of the last
        reported one was missed by the discretisation; False when N hit its cap or was
        fixed too small by the caller.
    """

    roots: np.ndarray
    abscissa: float
    dropped_spurious: int
    residuals: np.ndarray
    N: int
    r: float
    complete: bool = True

    def to_dict(self) -> dict:
        """JSON-ready: {"abscissa", "roots": [[re, im], ...], "dropped_spurious", ...}."""
        return {
            "abscissa": float(self.abscissa),
            "roots": [[float(z.real), float(z.imag)] for z in self.roots],
            "dropped_spurious": int(self.dropped_spurious),
            "residuals": [float(e) for e in self.residuals],
            "N": int(self.N),
            "r": float(self.r),
            "complete": bool(self.complete),
            "stable": bool(self.abscissa < 0),
        }

    def __str__(self) -> str:
        lines = [f"characteristic roots at r = {self.r:g} (N = {self.N}, "
                 f"{self.dropped_spurious} spurious dropped"
                 + ("" if self.complete else ", NOT certified complete") + ")",
                 f"  spectral abscissa {self.abscissa:+.10g} "
                 f"({'stable' if self.abscissa < 0 else 'unstable'})"]
        for z, e in zip(self.roots, self.residuals):
            im = f"{z.imag:+.10g}i" if z.imag != 0 else ""
            lines.append(f"  {z.real:+18.10g} {im:<19s} residual {e:.1e}")
        return "\n".join(lines)
