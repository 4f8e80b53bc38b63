"""What a study varies: grids ``A:B:N`` and matrix entries ``A1[0,0]`` or ``K[0,1]``.

A *grid* is ``LO:HI:M``: M points from LO to HI, both included (``numpy.linspace``); M = 1
needs LO = HI.  A *parameter* is one entry of a system matrix (A1 A2 A3 B1 B2 C1 C2 C3 D1 D2)
or of the state-feedback gain K, indexed from 0 as ``NAME[i,j]`` (``NAME[i][j]`` is read
the same).  The command line joins both: ``--param 'A1[0,0]=0.195:0.595:101'``.

Every malformed spec raises a :class:`~krasovskii._errors.ValidationError` with one line
naming the flag, the text received and the form expected.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace

import numpy as np

from .. import _limits as limits
from .._validate import as_matrix
from .._errors import ValidationError
from .._model.system import DelaySystem

__all__ = ["ParamEntry", "parse_grid", "parse_entry", "parse_param", "parse_delays",
           "check_gain", "MATRICES"]

#: the matrices whose entries a chart may vary (K: the state-feedback gain)
MATRICES = ("A1", "A2", "A3", "B1", "B2", "C1", "C2", "C3", "D1", "D2", "K")

_ENTRY = re.compile(r"^\s*([A-Za-z][A-Za-z0-9]*)\s*\[\s*(-?\d+)\s*(?:,|\]\s*\[)\s*(-?\d+)\s*\]\s*$")


def parse_grid(text: str, field: str, *, positive: bool = False) -> np.ndarray:
    """``"LO:HI:M"`` -> ``numpy.linspace(LO, HI, M)``.

    Parameters
    ----------
    text : str
        The spec, e.g. ``"0.01:2.6:400"``.
    field : str
        The flag or argument named in error messages (``"--delay"``).
    positive : bool
        Require LO > 0 (delays).
    """
    example = "0.01:2.6:400" if positive else "0.195:0.595:101"
    parts = str(text).split(":")
    if len(parts) != 3:
        raise ValidationError(f"{field}: expected LO:HI:M such as {example}, got {text!r}")
    try:
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise ValidationError(f"{field}: expected numbers LO and HI in LO:HI:M such as "
                              f"{example}, got {text!r}") from None
    try:
        m = int(parts[2])
    except ValueError:
        raise ValidationError(f"{field}: expected an integer count M in LO:HI:M such as "
                              f"{example}, got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValidationError(f"{field}: expected finite LO and HI, got {text!r}")
    if m < 1:
        raise ValidationError(f"{field}: expected a count M >= 1, got {text!r}")
    if positive and lo <= 0:
        raise ValidationError(f"{field}: expected LO > 0 (a delay), got {text!r}")
    if m == 1 and lo != hi:
        raise ValidationError(f"{field}: one point (M = 1) needs LO = HI, got {text!r}")
    if m > 1 and not hi > lo:
        raise ValidationError(f"{field}: expected HI > LO, got {text!r}")
    return np.linspace(lo, hi, m)


def parse_delays(text: str, field: str = "--delay") -> np.ndarray:
    """The delay grid ``A:B:N`` (0 < A < B), checked against the ``delay`` limit."""
    rs = parse_grid(text, field, positive=True)
    limits.check("delay", float(rs[-1]), field)
    return rs


@dataclass(frozen=True)
class ParamEntry:
    """One entry ``matrix[i, j]`` of a system matrix or of the gain K.

    Attributes
    ----------
    matrix : str
        One of :data:`MATRICES`.
    i, j : int
        Row and column, from 0.
    """

    matrix: str
    i: int
    j: int

    @property
    def name(self) -> str:
        """The canonical spelling, ``"A1[0,0]"`` (also the chart's dimension name)."""
        return f"{self.matrix}[{self.i},{self.j}]"

    def check(self, system: DelaySystem, gain=None, field: str = "--param") -> None:
        """Raise ValidationError if the entry lies outside its matrix."""
        if self.matrix == "K":
            if system.p == 0:
                raise ValidationError(f"{field}: {self.name} needs a control input, but the "
                                      "system has no B1")
            shape = (system.p, system.n)
        else:
            shape = getattr(system, self.matrix).shape
        if not (0 <= self.i < shape[0] and 0 <= self.j < shape[1]):
            raise ValidationError(f"{field}: {self.name} is outside {self.matrix}, whose shape "
                                  f"is {shape[0]}x{shape[1]} (indices start at 0)")

    def system_at(self, system: DelaySystem, value: float, gain=None) -> DelaySystem:
        """The system with this entry set to ``value``; closed under u = K x when a gain is
        given or the entry is a gain entry (K defaults to 0 there)."""
        if self.matrix == "K":
            K = np.zeros((system.p, system.n)) if gain is None else np.array(gain, dtype=float)
            K[self.i, self.j] = value
            return system.closed_loop(K)
        X = np.array(getattr(system, self.matrix), dtype=float)
        X[self.i, self.j] = value
        out = replace(system, **{self.matrix: X})
        return out if gain is None else out.closed_loop(gain)


def parse_entry(text, field: str = "--param") -> ParamEntry:
    """``"A1[0,0]"`` (or ``"A1[0][0]"``) -> :class:`ParamEntry`."""
    if isinstance(text, ParamEntry):
        return text
    m = _ENTRY.match(str(text))
    if not m:
        raise ValidationError(f"{field}: expected an entry NAME[i,j] such as A1[0,0] or K[0,1] "
                              f"(NAME one of {', '.join(MATRICES)}), got {text!r}")
    name, i, j = m.group(1), int(m.group(2)), int(m.group(3))
    if name not in MATRICES:
        raise ValidationError(f"{field}: unknown matrix {name!r} in {text!r}; expected one of "
                              f"{', '.join(MATRICES)}")
    if i < 0 or j < 0:
        raise ValidationError(f"{field}: indices start at 0 and cannot be negative, got {text!r}")
    return ParamEntry(name, i, j)


def parse_param(text: str, field: str = "--param"):
    """``"A1[0,0]=0.195:0.595:101"`` -> (:class:`ParamEntry`, values)."""
    if "=" not in str(text):
        raise ValidationError(f"{field}: expected NAME[i,j]=LO:HI:M such as "
                              f"'A1[0,0]=0.195:0.595:101', got {text!r}")
    left, right = str(text).split("=", 1)
    entry = parse_entry(left, field)
    return entry, parse_grid(right, f"{field} {entry.name}")


def check_gain(system: DelaySystem, gain, field: str = "--gain"):
    """The gain as a (p, n) float array (None stays None)."""
    if gain is None:
        return None
    return as_matrix(gain, field, (system.p, system.n))
