"""Further discrete delays and kernel segments of a system (issue 17).

The paper's system has one discrete delay r and one distributed term on [-r, 0].  A
:class:`~krasovskii.DelaySystem` may carry more:

    x'(t) = ... + sum_k A_k x(t - h_k) + sum_j int_{a_j}^{b_j} A3_j (m_j(tau) (x) I) x(t + tau) dtau
                + sum_k B1_k u(t - h_k) + sum_k B2_k w(t - h_k)
    z(t)  = ... + sum_k C_k x(t - h_k) + sum_j int C3_j (m_j(tau) (x) I) x(t + tau) dtau
                + sum_k D1_k u(t - h_k)

Each delay h_k and each window edge a_j < b_j <= 0 is a :class:`Lag`: a number, or an
affine expression of the analysis delay r ("r/2", "0.5*r", "r + 0.2", "-r"), so that a
sweep in r moves the r-dependent delays together and leaves the fixed ones fixed.

This module holds the data objects (:class:`Lag`, :class:`DelayTerm`,
:class:`KernelSegment`) and the terms of a system evaluated at one r
(:class:`DiscreteTerm`, :class:`DistributedTerm`), which is what every judge reads.
Shapes are checked by :class:`~krasovskii.DelaySystem`, which knows n, p, q and m.
"""

from __future__ import annotations

import ast
import math
from dataclasses import dataclass
from numbers import Real
from typing import Optional, Tuple

import numpy as np

from .._errors import ValidationError
from .._validate import short_repr

__all__ = ["Lag", "DelayTerm", "KernelSegment", "DiscreteTerm", "DistributedTerm",
           "UnsupportedModelError"]


class UnsupportedModelError(ValidationError):
    """A system with further delays or kernel segments given to a method that handles only
    the paper's single delay (its message names the method)."""


# ------------------------------------------------------------------ affine expressions of r
@dataclass(frozen=True)
class Lag:
    """An affine function of the analysis delay r: ``scale * r + offset``.

    Parameters
    ----------
    scale : float
        The coefficient of r (0 for a fixed number).
    offset : float
        The constant part.
    text : str
        How it was written (for messages and for writing the system file back).

    Examples
    --------
    >>> Lag.parse("r/2").at(3.0)
    1.5
    >>> Lag.parse("-r + 0.25", "kernel[0].window").scale
    -1.0
    """

    scale: float
    offset: float
    text: str = ""

    @classmethod
    def parse(cls, value, field: str = "at") -> "Lag":
        """A number, or a string with numbers, ``r``, ``+ - * /`` and parentheses, affine
        in r; anything else is a :class:`~krasovskii.ValidationError` naming ``field``."""
        if isinstance(value, Lag):
            return value
        if isinstance(value, bool):
            raise ValidationError(f"{field}: expected a number or an affine expression of r, "
                                  f"got {value!r}")
        if isinstance(value, Real):
            v = float(value)
            if not math.isfinite(v):
                raise ValidationError(f"{field}: expected a finite number, got {value!r}")
            return cls(0.0, v, repr(v) if v != int(v) else str(int(v)))
        if not isinstance(value, str):
            raise ValidationError(f"{field}: expected a number or an affine expression of r "
                                  f"such as \"r/2\", got {short_repr(value)}")
        text = value.strip()
        if not text or len(text) > 200:
            raise ValidationError(f"{field}: expected an affine expression of r such as "
                                  f"\"r/2\", got {short_repr(value)}")
        try:
            tree = ast.parse(text, mode="eval")
        except SyntaxError:
            raise ValidationError(f"{field}: {short_repr(value)} is not an expression "
                                  "(numbers, r, + - * / and parentheses)") from None
        scale, offset = _affine(tree.body, field, text)
        if not (math.isfinite(scale) and math.isfinite(offset)):
            raise ValidationError(f"{field}: {text!r} is not finite")
        return cls(float(scale), float(offset), text)

    def at(self, r: float) -> float:
        """The value at the analysis delay r."""
        return self.scale * float(r) + self.offset

    @property
    def fixed(self) -> bool:
        """True when the value does not depend on r."""
        return self.scale == 0.0

    def same_as(self, other: "Lag") -> bool:
        """The same affine function (written perhaps differently)."""
        return self.scale == other.scale and self.offset == other.offset

    def __str__(self):
        return self.text or f"{self.scale:g}*r + {self.offset:g}"


def _affine(node, field, text):
    """(scale, offset) of an expression tree, or a one-line error."""
    def bad(why):
        return ValidationError(f"{field}: {text!r} {why}; expected a number or an affine "
                               "expression of r (numbers, r, + - * / and parentheses)")
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) \
            and not isinstance(node.value, bool):
        return 0.0, float(node.value)
    if isinstance(node, ast.Name):
        if node.id == "r":
            return 1.0, 0.0
        raise bad(f"names {node.id!r}")
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        s, o = _affine(node.operand, field, text)
        return (-s, -o) if isinstance(node.op, ast.USub) else (s, o)
    if isinstance(node, ast.BinOp):
        ls, lo = _affine(node.left, field, text)
        rs, ro = _affine(node.right, field, text)
        if isinstance(node.op, ast.Add):
            return ls + rs, lo + ro
        if isinstance(node.op, ast.Sub):
            return ls - rs, lo - ro
        if isinstance(node.op, ast.Mult):
            if ls != 0 and rs != 0:
                raise bad("is not affine in r")
            return (ls * ro + rs * lo, lo * ro)
        if isinstance(node.op, ast.Div):
            if rs != 0:
                raise bad("divides by r (not affine in r)")
            if ro == 0:
                raise bad("divides by zero")
            return ls / ro, lo / ro
        raise bad("uses an operator other than + - * /")
    raise bad("holds something other than numbers and r")


# ------------------------------------------------------------------ the data objects
@dataclass(frozen=True, eq=False)
class DelayTerm:
    """One further discrete delay h = ``at`` and the matrices acting on the delayed signals.

    Parameters
    ----------
    at : Lag or str or float
        The delay, a number or an affine expression of r (``"r/2"``); must be > 0 at every
        analysed r.
    A : (n, n) array_like, optional
        x(t - h) in x'.
    C : (m, n) array_like, optional
        x(t - h) in z.
    B1 : (n, p) array_like, optional
        u(t - h) in x' (an input delay).
    B2 : (n, q) array_like, optional
        w(t - h) in x'.
    D1 : (m, p) array_like, optional
        u(t - h) in z.

    Notes
    -----
    The matrices are coerced and their shapes checked by :class:`~krasovskii.DelaySystem`
    (field names ``delay[k].A`` and so on); absent ones are zero.
    """

    at: Lag
    A: Optional[np.ndarray] = None
    C: Optional[np.ndarray] = None
    B1: Optional[np.ndarray] = None
    B2: Optional[np.ndarray] = None
    D1: Optional[np.ndarray] = None

    MATRICES = ("A", "C", "B1", "B2", "D1")

    def __post_init__(self):
        object.__setattr__(self, "at", Lag.parse(self.at, "delay.at"))


@dataclass(frozen=True, eq=False)
class KernelSegment:
    """A distributed term on its own window [a, b] of the history, a < b <= 0.

    Parameters
    ----------
    window : pair of Lag or str or float
        The window edges (a, b), e.g. ``("-r", "-r/2")``.
    basis : KernelBasis
        The functions m(tau) of this segment, of the supported class (Assumption 1), as
        functions of tau itself (not shifted to the window).
    A3 : (n, n*rho) array_like, optional
        A3~(tau) = A3 (m(tau) (x) I_n) on the window.
    C3 : (m, n*rho) array_like, optional
        C3~(tau) likewise in z.
    """

    window: Tuple[Lag, Lag]
    basis: object
    A3: Optional[np.ndarray] = None
    C3: Optional[np.ndarray] = None

    def __post_init__(self):
        w = self.window
        if isinstance(w, (str, bytes)) or not hasattr(w, "__len__") or len(w) != 2:
            raise ValidationError(f"kernel.window: expected two edges [a, b], got "
                                  f"{short_repr(w)}")
        object.__setattr__(self, "window", (Lag.parse(w[0], "kernel.window[0]"),
                                            Lag.parse(w[1], "kernel.window[1]")))


# ------------------------------------------------------------------ terms at one r
@dataclass(frozen=True, eq=False)
class DiscreteTerm:
    """A discrete delay at one r: h > 0 and its matrices (zeros where absent).

    Attributes
    ----------
    h : float
    A, C, B1, B2, D1 : ndarray
    source : str
        Where it comes from (``"A2/C2"`` for the paper's x(t - r), else ``"delay[k]"``).
    """

    h: float
    A: np.ndarray
    C: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    D1: np.ndarray
    source: str = ""


@dataclass(frozen=True, eq=False)
class DistributedTerm:
    """A distributed term at one r: the window [a, b], the basis and the coefficients.

    Attributes
    ----------
    a, b : float
        The window, a < b <= 0.
    basis : KernelBasis
    A3, C3 : ndarray
    source : str
        ``"A3/C3"`` for the paper's term on [-r, 0], else ``"kernel[j]"``.
    """

    a: float
    b: float
    basis: object
    A3: np.ndarray
    C3: np.ndarray
    source: str = ""

    @property
    def length(self) -> float:
        return self.b - self.a

    def m_at(self, tau) -> np.ndarray:
        """m(tau) of this segment's basis (tau absolute)."""
        return self.basis(tau)
