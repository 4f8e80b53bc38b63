"""Time-domain simulation of the distributed-delay system (1) / closed loop (3).

Modules, lowest first (each imports only those above it):

* ``history`` -- the initial function phi on [-r, 0] and zeta(0);
* ``trajectory`` -- the dense solution, segment by segment, and its quadrature nodes;
* ``delayed_state`` -- x(t - r) from a finished segment, fast for scalar times;
* ``result`` -- :class:`SimulationResult`;
* ``options`` -- :class:`IntegratorOptions` (tolerances, re-synchronisation);
* ``several`` -- the method of steps for several delays and kernel segments (issue 17):
  one exact zeta_j per window, the mesh of every breakpoint, delayed inputs;
* ``integrator`` -- :func:`simulate`, the method of steps with the exact distributed
  term (eq 27);
* ``l2_estimate`` -- :func:`l2_gain_estimate`, ||z||_2 / ||w||_2 from zero history;
* ``sinusoid_search`` -- :func:`worst_case_sinusoid` and :class:`SinusoidSearch`;
* ``expression_signals`` -- :class:`ExpressionSignal` and
  :func:`disturbance_from_expressions`.
"""

from .expression_signals import ExpressionSignal, disturbance_from_expressions
from .integrator import simulate
from .l2_estimate import l2_gain_estimate
from .options import IntegratorOptions
from .result import SimulationResult
from .sinusoid_search import SinusoidSearch, worst_case_sinusoid

__all__ = [
    "SimulationResult",
    "IntegratorOptions",
    "SinusoidSearch",
    "ExpressionSignal",
    "simulate",
    "l2_gain_estimate",
    "worst_case_sinusoid",
    "disturbance_from_expressions",
]
