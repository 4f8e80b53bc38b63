"""The integrator's options: :class:`IntegratorOptions` (tolerances and re-synchronisation).

Like diffrax's step-size controller, the tolerances travel as one object, validated once
at construction (one-line errors naming the field), and :func:`~.integrator.simulate`
takes it as ``integrator=``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from ..._errors import ValidationError

__all__ = ["IntegratorOptions"]


@dataclass(frozen=True)
class IntegratorOptions:
    """Tolerances of the simulation (DOP853 by the method of steps, eq 27).

    Parameters
    ----------
    rtol, atol : float
        Tolerances of the integrator (and of the quadrature for zeta(0)), > 0.  With the
        defaults the closed loop of Example 4.2.1 on [0, 30] agrees with a run at
        rtol = 1e-13 to 4e-13 relative in x and 1e-10 in zeta (``benchmarks/simulate.py``);
        rtol = 1e-6 already gives 1e-9.
    resync : bool, optional
        Recompute zeta at each segment start by Gauss-Legendre quadrature of the previous
        segment's dense output.  Default (None): only when -M has an eigenvalue with
        positive real part, where eq (27) amplifies rounding errors.

    Examples
    --------
    >>> kr.IntegratorOptions(rtol=1e-8).atol
    1e-12
    """

    rtol: float = 1e-10
    atol: float = 1e-12
    resync: Optional[bool] = None

    def __post_init__(self):
        from ..._validate import as_positive
        object.__setattr__(self, "rtol", as_positive(self.rtol, "rtol"))
        object.__setattr__(self, "atol", as_positive(self.atol, "atol"))
        if self.resync is not None and not isinstance(self.resync, bool):
            raise ValidationError(f"resync: expected True, False or None, got "
                                  f"{self.resync!r}")

    @classmethod
    def parse(cls, value) -> "IntegratorOptions":
        """An :class:`IntegratorOptions` from itself or None (the defaults).

        Parameters
        ----------
        value : IntegratorOptions or None

        Returns
        -------
        IntegratorOptions
        """
        if value is None:
            return cls()
        if not isinstance(value, cls):
            raise ValidationError(f"integrator: expected IntegratorOptions, got "
                                  f"{type(value).__name__}")
        return value
