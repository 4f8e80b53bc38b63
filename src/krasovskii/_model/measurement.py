"""The measured output of a plant (issue 18): what an estimator sees.

    y(t) = Cy1 x(t) + Cy2 x(t-r) + int_{-r}^0 Cy3 (m(tau) (x) I_n) x(t+tau) dtau + Dy w(t)

with the kernel basis m(tau) of the system (Assumption 1): the same shape rules as the
regulated output z of eq (1) (C1, C2: ny x n; C3: ny x n rho; D2: ny x q), the number of
measured outputs ny read off the first matrix given.  The system file's ``[measurement]``
table holds the four fields ``C1``, ``C2``, ``C3``, ``D2``; every error names the field as
``measurement.C1`` etc.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from .._errors import ValidationError
from .._validate import as_matrix, check_magnitude, frozen

__all__ = ["Measurement", "MEASUREMENT_FIELDS"]

#: the fields of a measurement, in the order of the output equation
MEASUREMENT_FIELDS = ("C1", "C2", "C3", "D2")


@dataclass(frozen=True, eq=False)
class Measurement:
    """A measured output y = Cy1 x + Cy2 x(t-r) + int Cy3 (m (x) I) x + Dy w.

    At least one field is required; ny is read off the first one given, and the others
    must have ny rows.  The columns are checked against a system by :meth:`for_system`
    (every task does so), which also fills the absent fields with zeros.  Errors are one
    line naming the field (``measurement.C2: expected shape (1, 2), got (1, 3)``).

    Parameters
    ----------
    C1 : (ny, n) array_like, optional
        On x(t).
    C2 : (ny, n) array_like, optional
        On x(t - r).
    C3 : (ny, n rho) array_like, optional
        The kernel coefficients in the system's basis m(tau): C~y3(tau) = C3 (m(tau) (x) I_n).
    D2 : (ny, q) array_like, optional
        On the disturbance w (measurement noise when w has components of its own).

    Attributes
    ----------
    ny : int
        The number of measured outputs.

    Examples
    --------
    >>> kr.Measurement(C1=[[1.0, 0.0]]).ny
    1
    """

    C1: Optional[np.ndarray] = None
    C2: Optional[np.ndarray] = None
    C3: Optional[np.ndarray] = None
    D2: Optional[np.ndarray] = None

    def __post_init__(self):
        given = [name for name in MEASUREMENT_FIELDS if getattr(self, name) is not None]
        if not given:
            raise ValidationError("measurement: expected at least one of C1, C2, C3, D2 "
                                  "(the measured output y)")
        ny = None
        for name in given:
            field = f"measurement.{name}"
            arr = as_matrix(getattr(self, name), field, (ny, None))
            if ny is None:
                ny = arr.shape[0]
                if ny == 0:
                    raise ValidationError(f"{field}: expected at least one row (one measured "
                                          "output), got none")
            check_magnitude(arr, field)
            object.__setattr__(self, name, frozen(arr))

    @property
    def ny(self) -> int:
        """The number of measured outputs."""
        for name in MEASUREMENT_FIELDS:
            v = getattr(self, name)
            if v is not None:
                return int(v.shape[0])
        return 0  # pragma: no cover - refused at construction

    def for_system(self, system) -> "Measurement":
        """This measurement checked against ``system`` (n, rho, q), absent fields zero.

        Parameters
        ----------
        system : DelaySystem

        Returns
        -------
        Measurement
            Every field present, shapes (ny, n), (ny, n), (ny, n rho), (ny, q).

        Raises
        ------
        DimensionError
            A field has the wrong number of columns; the message names it
            (``measurement.C3: expected shape (1, 6), got (1, 2)``).
        """
        n, rho, q, ny = system.n, system.rho, system.q, self.ny
        shapes = {"C1": (ny, n), "C2": (ny, n), "C3": (ny, n * rho), "D2": (ny, q)}
        mats = {}
        for name, shape in shapes.items():
            v = getattr(self, name)
            mats[name] = np.zeros(shape) if v is None else as_matrix(
                v, f"measurement.{name}", shape)
        return Measurement(**mats)

    @classmethod
    def from_dict(cls, table, system) -> "Measurement":
        """A measurement from a system file's ``[measurement]`` table, checked against
        ``system``.

        Parameters
        ----------
        table : dict
            Keys among ``C1``, ``C2``, ``C3``, ``D2`` (nested lists of numbers).
        system : DelaySystem

        Returns
        -------
        Measurement

        Raises
        ------
        ValidationError
            Not a table, an unknown key, or a field of the wrong shape or content (one
            line naming ``measurement.<field>``).
        """
        if not isinstance(table, dict):
            raise ValidationError(f"measurement: expected a table with some of "
                                  f"{', '.join(MEASUREMENT_FIELDS)}, got "
                                  f"{type(table).__name__}")
        bad = sorted(str(k) for k in table if k not in MEASUREMENT_FIELDS)
        if bad:
            from .._validate import short_repr
            key = bad[0] if bad[0].isprintable() and len(bad[0]) <= 40 else short_repr(bad[0], 40)
            more = f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""
            raise ValidationError(f"measurement.{key}: unknown field"
                                  f"{more}; expected some of {', '.join(MEASUREMENT_FIELDS)}")
        return cls(**{k: table[k] for k in MEASUREMENT_FIELDS if k in table}).for_system(
            system)
