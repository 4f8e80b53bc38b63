"""krasovskii: linear time-delay systems with distributed delays.

Stability, dissipativity and robust state-feedback synthesis by Liapunov-Krasovskii LMIs
(Feng & Nguang), each verdict checked against the characteristic roots and a simulation.
"""

from .basis import KernelBasis
from .errors import (DimensionError, ExpressionError, KernelError, KrasovskiiError,
                     SolverFailure, SystemFileError, ValidationError)
from .system import DelaySystem

__version__ = "0.1.0"

__all__ = ["KernelBasis", "DelaySystem", "KrasovskiiError", "DimensionError",
           "ValidationError", "KernelError", "ExpressionError", "SystemFileError",
           "SolverFailure"]
