"""The solve front: solver choice, compiled-program caching, the size check, the
certificate check attached to every answer, and solver trouble as a status;
:func:`solve_program` for one-off solves.

Threads and processes.  A :class:`Solver` may be called from several threads at once:
each thread compiles its own engine (``threading.local``) the first time it solves, so
no compiled state (Clarabel's persistent solver, cvxpy's Parameters, the bilinear tables)
is ever shared; measured on Example 4.1 (``benchmarks/bench_threads.py``), per-thread
engines were as fast as or faster than one engine behind a lock.  Pickling drops every
compiled engine (``__getstate__``); the copy compiles again on its first solve.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from ..._errors import ValidationError
from ..program import LMIProgram
from .cache import same_data
from .certificate import check_certificate
from .choice import DEFAULT_SOLVER, check_solver
from .clarabel_direct import DirectClarabel
from .counter import record_solve
from .cvxpy_engine import CvxpyEngine
from .failures import error_solution, passes_through, where
from .size import check_sdp_size, check_variables
from .solution import Solution, SolverStatus

__all__ = ["Solver", "solve_program", "DEFAULT_SOLVER"]

#: what a solver's stop reason means, for the messages of unsolved programs
_STATUS_WORDS = {
    "NumericalError": "numerical trouble (often ill-scaled data, or a problem on the "
                      "edge of feasibility)",
    "InsufficientProgress": "insufficient progress (numerical trouble)",
    "MaxIterations": "the iteration limit was reached",
    "MaxTime": "the time limit was reached",
    "solver_error": "the solver reported an error",
    "user_limit": "a user limit was reached",
}


class Solver:
    """A compiled program: solve it for new data without rebuilding.

    Parameters
    ----------
    program : LMIProgram
    solver : str
        ``"CLARABEL"`` (default), ``"SCS"``, or any installed solver with the PSD cone
        (checked here: a non-string, a solver without semidefinite cones such as OSQP, or
        one not installed is a one-line :class:`~krasovskii._errors.ValidationError`).
    engine : {"auto", "direct", "cvxpy"}
        ``"auto"``: the direct conic path for Clarabel, cvxpy otherwise.
    strict_margin : float
        For "minimize" programs, strict blocks are imposed as >= strict_margin I.
    options : dict
        Passed to the solver.
    reuse : bool
        The program will be solved for many data (sweeps, searches): the direct engine
        tabulates its bilinear blocks at the first solve and contracts the tables after
        (faster from the second solve on).  Either way every solve takes the same
        arithmetic path, so the answer depends on the data only, not on the order of the
        solves or the thread.

    Notes
    -----
    :meth:`solve` never raises because of the solver: a crash (any exception of the
    solver call or of the certificate check, including a Rust panic) is a
    :class:`Solution` with status ``error`` and a message saying what happened to which
    program.  It raises only for the caller's own errors (an unknown option) and for the
    documented size limits ``sdp_variables`` and ``sdp_memory``, checked before the
    program is built.
    """

    def __init__(self, program: LMIProgram, *, solver: str = DEFAULT_SOLVER,
                 engine: str = "auto", strict_margin: float = 1e-6, options=None,
                 reuse: bool = False):
        solver = check_solver(solver)
        if engine not in ("auto", "direct", "cvxpy"):
            raise ValidationError(f"engine: expected 'auto', 'direct' or 'cvxpy', got {engine!r}")
        if engine == "direct" and solver != "CLARABEL":
            raise ValidationError("engine 'direct' is only available with solver CLARABEL")
        if options is not None and not isinstance(options, dict):
            raise ValidationError(f"options: expected a dict of solver settings, got "
                                  f"{type(options).__name__}")
        check_variables(program)
        self.program = program
        self.solver = solver
        self.engine = "direct" if (engine == "auto" and solver == "CLARABEL") else (
            "cvxpy" if engine == "auto" else engine)
        self.strict_margin = float(strict_margin)
        self.options = dict(options or {})
        self.reuse = bool(reuse)
        self._local = threading.local()
        self._size_lock = threading.Lock()
        self._sized = None  # block orders whose size passed the check

    # ------------------------------------------------------------ threads and pickling
    def __getstate__(self):
        st = dict(self.__dict__)
        st.pop("_local", None)
        st.pop("_size_lock", None)
        return st

    def __setstate__(self, st):
        self.__dict__.update(st)
        self._local = threading.local()
        self._size_lock = threading.Lock()

    @property
    def _impl(self):
        """This thread's compiled engine (None before its first solve with cvxpy)."""
        impl = getattr(self._local, "impl", None)
        if impl is None and self.engine == "direct":
            impl = self._local.impl = DirectClarabel(self.program, tabulate=self.reuse)
        return impl

    @property
    def direct_engine(self):
        """This thread's compiled direct engine (made as by a solve), None with cvxpy."""
        return self._impl if self.engine == "direct" else None

    def _check_size(self, data):
        if self._sized is not None:  # (checked once; set under the lock, never unset)
            return
        with self._size_lock:
            if self._sized is None:
                self._sized = check_sdp_size(self.program, data).block_orders

    # ------------------------------------------------------------------------ solving
    def solve(self, data: dict) -> Solution:
        """Solve for ``data`` and attach the certificate check (a status, never a crash).
        Each call is one solve for the counters of :mod:`.counter`."""
        t0 = time.perf_counter()
        self._check_size(data)
        try:
            return self._solve(data, t0)
        finally:
            record_solve(time.perf_counter() - t0)

    def _solve(self, data: dict, t0: float) -> Solution:
        try:
            if self.engine == "direct":
                impl = self._impl
                sol = impl.solve(data, strict_margin=self.strict_margin, options=self.options)
            else:
                impl = self._impl
                if impl is None or not same_data(impl.fixed, data):
                    impl = self._local.impl = CvxpyEngine(self.program, data, self.strict_margin)
                sol = impl.solve(data, solver=self.solver, options=self.options)
        except BaseException as exc:
            if passes_through(exc):
                raise
            self._local.impl = None  # compile afresh next time
            return error_solution(self.program, data, exc, solver=self.solver,
                                  engine=self.engine, wall=time.perf_counter() - t0)
        try:
            if self.engine == "direct":
                # (the values are the decision vector's entries, each at least once, and
                # zeros: finite exactly when the vector's first nvar entries are)
                xv = impl.last_x[:impl.nvar]
                ok_values = np.count_nonzero(np.isfinite(xv)) == xv.size
            else:
                ok_values = all(np.all(np.isfinite(v)) for v in sol.values.values())
            if not ok_values:
                checks = ()
            elif self.engine == "direct":
                checks = impl.affine_checks(impl.last_x)
            else:  # rebuilt by the builders themselves, independently of cvxpy's compilation
                checks = check_certificate(self.program, sol.values, data)
        except BaseException as exc:
            if passes_through(exc):
                raise
            return error_solution(self.program, data, exc, solver=self.solver,
                                  engine=self.engine, stage="answered, but the float64 "
                                  "re-check failed for", wall=time.perf_counter() - t0)
        message = sol.message
        if sol.status == SolverStatus.ERROR:
            raw = message.split(": ", 1)[-1]
            words = _STATUS_WORDS.get(raw)
            message = (f"{message} on {where(self.program, data)}"
                       + (f": {words}" if words else ""))
        return Solution(**{**sol.__dict__, "checks": checks, "message": message})


def solve_program(program: LMIProgram, data: dict, **kwargs) -> Solution:
    """One-shot solve (builds a :class:`Solver`)."""
    return Solver(program, **kwargs).solve(data)


def _check_solver_available(name):
    """Deprecated: :func:`~krasovskii._lmi.solve.choice.check_solver` checks more."""
    check_solver(name)
