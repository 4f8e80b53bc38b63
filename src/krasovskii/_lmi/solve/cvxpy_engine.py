"""The ``cvxpy`` engine.

The program becomes a cvxpy problem whose data are cvxpy Parameters, compiled once and
re-solved for new data; any solver cvxpy knows (SCS, CVXOPT, MOSEK, ...).

Canonicalisation backend.  cvxpy picks its ``COO`` backend by itself once the parameters
of a problem have many entries (``DPP_PARAM_THRESHOLD``); with cvxpy 1.9 that backend
fails on the element-wise products of these programs ("The truth value of an array with
more than one element is ambiguous", already at n = 4, degree 2).  The ``SCIPY`` backend
is asked for instead (it handles every expression here; measured on that program: 4.2 s
to compile, 0.28 s a re-solve, against 2.1 s and 0.67 s with ``CPP``), unless the caller
passes ``canon_backend`` in the solver options.
"""

from __future__ import annotations

import time

import numpy as np

from ... import _limits as limits
from ..._errors import SolverFailure
from ..blocks import CVXPY
from ..program import LMIProgram
from .choice import solver_accuracy
from .solution import Solution, SolverStatus


class CvxpyEngine:
    engine = "cvxpy"

    def __init__(self, program: LMIProgram, data_template: dict, strict_margin: float):
        import cvxpy as cp
        self.program = program
        self.vars = {v.name: cp.Variable(v.shape, symmetric=v.symmetric, name=v.name)
                     if v.symmetric else cp.Variable(v.shape, name=v.name)
                     for v in program.variables}
        self.params = {}
        for key in program.parameters:
            if key not in data_template:
                continue
            val = data_template[key]
            if isinstance(val, np.ndarray):
                self.params[key] = cp.Parameter(val.shape, name=key)
            else:
                self.params[key] = cp.Parameter(name=key)
        self.fixed = {k: val for k, val in data_template.items() if k not in self.params}
        dd = {**program.constant_data, **data_template, **self.params}
        cons = []
        self.t = cp.Variable(name="margin") if program.objective == "margin" else None
        for blk in program.blocks:
            E = blk.builder(self.vars, dd, CVXPY)
            k = E.shape[0]
            Es = blk.sign * (E + E.T) / 2
            if blk.strict:
                bound = self.t if self.t is not None else strict_margin
                cons.append(Es >> bound * np.eye(k) if k > 1 else Es >= bound)
            else:
                cons.append(Es >> 0 if k > 1 else Es >= 0)
        if self.t is not None:
            cons.append(program.normalization(self.vars, dd, CVXPY) <= program.normalization_bound)
            obj = cp.Maximize(self.t)
        else:
            obj = cp.Minimize(program.cost(self.vars, dd, CVXPY))
        self.problem = cp.Problem(obj, cons)
        self.strict_margin = strict_margin
        self._coeff_engine = None

    def solve(self, data, *, solver, options):
        import cvxpy as cp
        t0 = time.perf_counter()
        for key, p in self.params.items():
            p.value = data[key]
        opts = dict(options or {})
        opts.setdefault("canon_backend", cp.SCIPY_CANON_BACKEND)
        if str(solver).upper() == "SCS" and "time_limit_secs" not in opts \
                and not limits.is_lifted():
            # a first-order method may run 1e5 iterations on a hard or infeasible program
            # (fuzz: 8 s a solve, 35 s a synthesis); its answer at the cap is re-checked
            opts["time_limit_secs"] = float(limits.value("scs_solve_time"))
        try:
            self.problem.solve(solver=solver, **opts)
        except cp.error.SolverError as exc:
            raise SolverFailure(f"{solver} failed: {exc}") from exc
        wall = time.perf_counter() - t0
        st = self.problem.status
        status = {"optimal": SolverStatus.SOLVED, "optimal_inaccurate": SolverStatus.INACCURATE,
                  "infeasible": SolverStatus.INFEASIBLE,
                  "infeasible_inaccurate": SolverStatus.INFEASIBLE,
                  "unbounded": SolverStatus.UNBOUNDED,
                  "unbounded_inaccurate": SolverStatus.UNBOUNDED}.get(st, SolverStatus.ERROR)
        values = {k: (np.array(v.value, dtype=float) if v.value is not None
                      else np.full(v.shape, np.nan)) for k, v in self.vars.items()}
        stats = self.problem.solver_stats
        solve_time = float(stats.solve_time) if stats is not None and stats.solve_time is not None else wall
        if self.t is not None:
            t = float(self.t.value) if self.t.value is not None else float("nan")
        else:
            t = self.strict_margin
        obj = float(self.problem.value) if self.problem.value is not None else float("nan")
        return Solution(status=status, values=values, objective=obj, margin=t,
                        solver=str(solver).upper(), engine=self.engine,
                        solve_time_s=solve_time, wall_time_s=wall, message=f"cvxpy: {st}",
                        data_scale=self.data_scale(data),
                        accuracy=solver_accuracy(solver, options), solver_status=str(st),
                        iterations=getattr(stats, "num_iters", None))

    def data_scale(self, data) -> float:
        """The largest coefficient of the strict blocks' affine maps, from the builders on
        the stacked unit vectors (as the direct engine sees them; independent of cvxpy)."""
        from .clarabel_direct import DirectClarabel, data_scale
        if self._coeff_engine is None:
            self._coeff_engine = DirectClarabel(self.program, tabulate=False)
        eng = self._coeff_engine
        dd = {**self.program.constant_data, **data}
        return data_scale(self.program, [(blk, *eng._coeffs(blk.builder, dd))
                                         for blk in self.program.blocks if blk.strict])
