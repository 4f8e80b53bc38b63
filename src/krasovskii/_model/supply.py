"""Quadratic supply rates s(z, w) = -[z; w]^T J [z; w] (eqs 4-7).

    J = [[J1^{-1}, J2], [J2^T, J3]],  J1^{-1} >= 0.

* L2 gain gamma (6): J1 = gamma I, J2 = 0, J3 = -gamma I; gamma fixed or minimised.
* passivity: J1^{-1} = 0, J2 = -I, J3 = 0 (m = q); no Schur complement is needed.
* sector [alpha, beta] (7), m = q: J1^{-1} = I, J2 = -(alpha + beta)/2 I, J3 = alpha beta I,
  i.e. -s = (z - alpha w)^T (z - beta w).  The paper prints J3 = -alpha gamma I; that sign
  does not give the product (z - alpha w)^T (z - beta w) that a sector condition means, and
  we read it as a misprint.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from .. import _limits as limits
from .._validate import as_matrix, as_positive, as_real, check_magnitude, short_repr
from .._errors import DimensionError, ValidationError

__all__ = ["SupplyRate"]


@dataclass(frozen=True, eq=False)
class SupplyRate:
    """A supply rate (4)-(5), or an L2 gain whose gamma is to be minimised.

    Use the constructors :meth:`l2_gain`, :meth:`passivity`, :meth:`sector`, or
    :meth:`general`.

    Attributes
    ----------
    kind : {"l2", "passivity", "sector", "general"}
    gamma : float or None
        For ``kind == "l2"``: the fixed gain, or None when gamma is a decision variable.
    J1inv, J2, J3 : ndarray or None
        The matrices of (5) (None for "l2", which is handled with gamma linear).
    """

    kind: str
    gamma: Optional[float] = None
    J1inv: Optional[np.ndarray] = None
    J2: Optional[np.ndarray] = None
    J3: Optional[np.ndarray] = None
    alpha: Optional[float] = None
    beta: Optional[float] = None

    # ------------------------------------------------------------ constructors
    @classmethod
    def l2_gain(cls, gamma: Optional[float] = None) -> "SupplyRate":
        """L2 gain < gamma (eq 6); ``gamma=None`` minimises it."""
        if gamma is not None:
            gamma = as_positive(gamma, "supply.gamma")
        return cls(kind="l2", gamma=gamma)

    @classmethod
    def passivity(cls) -> "SupplyRate":
        """Strict passivity: J1^{-1} = 0, J2 = -I, J3 = 0 (needs m = q)."""
        return cls(kind="passivity")

    @classmethod
    def sector(cls, alpha: float, beta: float) -> "SupplyRate":
        """Sector [alpha, beta] (eq 7, with J3 = alpha beta I; needs m = q)."""
        alpha, beta = as_real(alpha, "supply.alpha"), as_real(beta, "supply.beta")
        limits.check("entry_magnitude", abs(alpha), "supply.alpha")
        limits.check("entry_magnitude", abs(beta), "supply.beta")
        if alpha > beta:
            raise ValidationError(f"supply: expected alpha <= beta, got alpha={alpha:g}, beta={beta:g}")
        return cls(kind="sector", alpha=alpha, beta=beta)

    @classmethod
    def general(cls, J1inv, J2, J3) -> "SupplyRate":
        """Explicit J1^{-1} (>= 0), J2, J3 (symmetric) of (5)."""
        J1inv = as_matrix(J1inv, "supply.J1inv", psd=True)
        m = J1inv.shape[0]
        J2 = as_matrix(J2, "supply.J2", (m, None))
        q = J2.shape[1]
        J3 = as_matrix(J3, "supply.J3", (q, q), symmetric=True)
        for label, X in (("supply.J1inv", J1inv), ("supply.J2", J2), ("supply.J3", J3)):
            check_magnitude(X, label)
        return cls(kind="general", J1inv=J1inv, J2=J2, J3=J3)

    @classmethod
    def from_dict(cls, d: dict, *, m: int, q: int) -> "SupplyRate":
        """The ``[supply]`` section of a system file."""
        if not isinstance(d, dict):
            raise ValidationError("[supply]: expected a table")
        allowed = {"type", "gamma", "alpha", "beta", "J1inv", "J2", "J3"}
        bad = set(d) - allowed
        if bad:
            raise ValidationError(f"[supply]: unknown field(s) {sorted(short_repr(str(b), 40) for b in bad)[:5]}; expected some of {sorted(allowed)}")
        kind = d.get("type")
        if kind is None and {"J1inv", "J2", "J3"} & set(d):
            kind = "general"
        if kind == "l2":
            s = cls.l2_gain(d.get("gamma"))
        elif kind == "passivity":
            s = cls.passivity()
        elif kind == "sector":
            if "alpha" not in d or "beta" not in d:
                raise ValidationError("[supply]: type 'sector' needs alpha and beta")
            s = cls.sector(d["alpha"], d["beta"])
        elif kind == "general":
            missing = [k for k in ("J1inv", "J2", "J3") if k not in d]
            if missing:
                raise ValidationError(f"[supply]: explicit supply rate needs {missing}")
            s = cls.general(d["J1inv"], d["J2"], d["J3"])
        else:
            raise ValidationError(
                f"[supply] type: expected 'l2', 'passivity' or 'sector' (or explicit J1inv, J2, J3), got {short_repr(kind)}")
        s.check_dimensions(m, q)
        return s

    # ------------------------------------------------------------ use
    def check_dimensions(self, m: int, q: int) -> "SupplyRate":
        """Raise unless the supply rate fits a system with m outputs and q disturbances."""
        if m == 0 or q == 0:
            raise DimensionError(
                f"supply: a supply rate needs an output z and a disturbance w; the system has "
                f"m={m} outputs and q={q} disturbances")
        if self.kind in ("passivity", "sector") and m != q:
            raise DimensionError(f"supply: {self.kind} needs m = q, got m={m}, q={q}")
        if self.kind == "general":
            if self.J1inv.shape != (m, m) or self.J2.shape != (m, q) or self.J3.shape != (q, q):
                raise DimensionError(
                    f"supply: expected J1inv ({m}, {m}), J2 ({m}, {q}), J3 ({q}, {q}); got "
                    f"{self.J1inv.shape}, {self.J2.shape}, {self.J3.shape}")
        return self

    @property
    def minimizes_gamma(self) -> bool:
        return self.kind == "l2" and self.gamma is None

    def matrices(self, m: int, q: int):
        """(J1inv, J2, J3) as arrays; for "l2" with a fixed gamma."""
        if self.kind == "l2":
            if self.gamma is None:
                raise ValidationError("supply: gamma is a decision variable here")
            return np.eye(m) / self.gamma, np.zeros((m, q)), -self.gamma * np.eye(q)
        if self.kind == "passivity":
            return np.zeros((m, m)), -np.eye(m), np.zeros((q, q))
        if self.kind == "sector":
            return (np.eye(m), -0.5 * (self.alpha + self.beta) * np.eye(m),
                    self.alpha * self.beta * np.eye(q))
        return self.J1inv, self.J2, self.J3

    def describe(self) -> str:
        if self.kind == "l2":
            return "L2 gain (gamma minimised)" if self.gamma is None else f"L2 gain < {self.gamma:g}"
        if self.kind == "sector":
            return f"sector [{self.alpha:g}, {self.beta:g}]"
        return self.kind
