"""Solve an :class:`~krasovskii._lmi.program.LMIProgram` and check its certificate.

Two engines share one description of the program:

* ``direct`` (default with Clarabel): the builders are evaluated once per solve on the
  stacked unit vectors of the decision variables (:data:`~krasovskii._lmi.blocks.BATCH`),
  which yields the conic data A x + s = b, s in K directly; Clarabel is called without a
  modelling layer.  The variable layout, index maps and cones are compiled once.
* ``cvxpy``: the program becomes a cvxpy problem whose data are cvxpy Parameters, compiled
  once and re-solved for new data; any solver cvxpy knows (SCS, CVXOPT, MOSEK, ...).

After every solve the blocks are rebuilt in float64 from the returned variables with the
very builders that defined them, symmetrised, and their eigenvalues checked: only a
program whose every strict block holds with a positive margin is *certified*.  Whether
a margin t* counts as one at all is relative to the program's data
(:meth:`Solution.margin_threshold`).

Modules:

* ``solution`` -- :class:`SolverStatus`, :class:`BlockCheck`, :class:`Solution`;
* ``stats`` -- :class:`SolverStats`, the solver facts of one answer;
* ``certificate`` -- the float64 re-check, :func:`check_certificate`;
* ``clarabel_direct`` -- the direct Clarabel engine (``DirectClarabel``);
* ``cvxpy_engine`` -- the cvxpy engine (``CvxpyEngine``);
* ``cache`` -- the data-equality test that decides when compiled state is reused;
* ``choice`` -- which solvers can solve an SDP: :func:`check_solver`, :func:`sdp_solvers`;
* ``size`` -- the size of a program before it is built: :func:`sdp_size`,
  :func:`check_sdp_size` (limits ``sdp_variables``, ``sdp_memory``);
* ``failures`` -- solver trouble as a status with a message;
* ``solver`` -- the :class:`Solver` front (thread-safe, picklable), :func:`solve_program`;
* ``counter`` -- :func:`count_solves`, the solves of a context (a context variable).

The public names are re-exported here; the engines' internals stay in their modules.
"""

from __future__ import annotations

from .certificate import check_certificate
from .counter import SolveCounter, count_solves
from .choice import check_solver, sdp_solvers, solver_accuracy
from .solution import MARGIN_REL_TOL, BlockCheck, Solution, SolverStatus
from .stats import SolverStats
from .size import SDPSize, check_sdp_size, sdp_size
from .solver import DEFAULT_SOLVER, Solver, solve_program

__all__ = ["SolverStatus", "Solution", "BlockCheck", "Solver", "solve_program",
           "check_certificate", "DEFAULT_SOLVER", "check_solver", "sdp_solvers",
           "SDPSize", "sdp_size", "check_sdp_size", "MARGIN_REL_TOL", "solver_accuracy",
           "SolverStats", "SolveCounter", "count_solves"]
