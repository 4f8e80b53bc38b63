"""Solve an :class:`~krasovskii.lmi.program.LMIProgram` and check its certificate.

Two engines share one description of the program:

* ``direct`` (default with Clarabel): the builders are evaluated once per solve on the
  stacked unit vectors of the decision variables (:data:`~krasovskii.lmi.blocks.BATCH`),
  which yields the conic data A x + s = b, s in K directly; Clarabel is called without a
  modelling layer.  The variable layout, index maps and cones are compiled once.
* ``cvxpy``: the program becomes a cvxpy problem whose data are cvxpy Parameters, compiled
  once and re-solved for new data; any solver cvxpy knows (SCS, CVXOPT, MOSEK, ...).

After every solve the blocks are rebuilt in float64 from the returned variables with the
very builders that defined them, symmetrised, and their eigenvalues checked: only a
program whose every strict block holds with a positive margin is *certified*.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from enum import Enum
from typing import Optional

import numpy as np
import scipy.sparse as sps

from .errors import SolverFailure, ValidationError
from .lmi.blocks import BATCH, CVXPY, NUMPY
from .lmi.program import LMIProgram

__all__ = ["SolverStatus", "Solution", "BlockCheck", "Solver", "solve_program",
           "check_certificate", "DEFAULT_SOLVER"]

DEFAULT_SOLVER = "CLARABEL"


class SolverStatus(str, Enum):
    """What the solver said, in our words."""

    SOLVED = "solved"
    INACCURATE = "inaccurate"
    INFEASIBLE = "infeasible"
    UNBOUNDED = "unbounded"
    ERROR = "error"


@dataclass(frozen=True)
class BlockCheck:
    """The float64 re-check of one matrix inequality."""

    name: str
    equation: str
    sign: int
    min_eigenvalue: float  # of sign * B (must be > 0 for a strict block)
    asymmetry: float
    size: int

    @property
    def holds(self) -> bool:
        return self.min_eigenvalue > 0


@dataclass(frozen=True, eq=False)
class Solution:
    """The raw answer of one solve."""

    status: SolverStatus
    values: dict  # name -> float ndarray
    objective: float
    margin: float  # t* for margin problems, the strict margin used otherwise
    solver: str
    engine: str
    solve_time_s: float  # the solver's own reported time
    wall_time_s: float  # our call, data building included
    message: str = ""
    checks: tuple = field(default=())

    @property
    def certified(self) -> bool:
        return bool(self.checks) and all(c.holds for c in self.checks)

    def min_check(self) -> float:
        return min((c.min_eigenvalue for c in self.checks), default=float("nan"))


def check_certificate(program: LMIProgram, values: dict, data: dict, *,
                      rel_tol: float = 1e-10) -> tuple:
    """Rebuild every block from ``values`` in float64 and return its eigenvalue check.

    The returned ``min_eigenvalue`` is that of ``sign * B`` minus ``rel_tol * max(1, |B|)``,
    so a block *holds* only with that margin.
    """
    dd = {**program.constant_data, **data}
    out = []
    for blk in program.blocks:
        B = np.asarray(blk.builder(values, dd, NUMPY), dtype=float)
        asym = float(np.max(np.abs(B - B.T), initial=0.0))
        Bs = 0.5 * (B + B.T) * blk.sign
        scale = max(1.0, float(np.max(np.abs(Bs), initial=0.0)))
        ev = float(np.linalg.eigvalsh(Bs)[0]) if Bs.size else np.inf
        if asym > 1e-8 * scale:
            ev = -np.inf  # a builder that is not symmetric is a bug, never a certificate
        out.append(BlockCheck(blk.name, blk.equation, blk.sign,
                              ev - (rel_tol * scale if blk.strict else 0.0), asym, B.shape[0]))
    return tuple(out)


# ---------------------------------------------------------------------- engines
def _svec_indices(k):
    iu, ju = [], []
    for j in range(k):
        for i in range(j + 1):
            iu.append(i)
            ju.append(j)
    iu, ju = np.array(iu), np.array(ju)
    scale = np.where(iu == ju, 1.0, np.sqrt(2.0))
    return iu, ju, scale


class _DirectClarabel:
    engine = "direct"

    def __init__(self, program: LMIProgram):
        self.program = program
        self.offsets = {}
        off = 0
        for v in program.variables:
            self.offsets[v.name] = off
            off += v.size
        self.nvar = off
        self.margin_index = off if program.objective == "margin" else None
        self.nx = off + (1 if self.margin_index is not None else 0)
        N = self.nvar
        self.units = {}
        for v in program.variables:
            arr = np.zeros((N + 1,) + tuple(v.shape))
            base = self.offsets[v.name]
            for k, (i, j) in enumerate(v.coordinates()):
                arr[1 + base + k, i, j] = 1.0
                if v.symmetric:
                    arr[1 + base + k, j, i] = 1.0
            self.units[v.name] = arr
        self._svec = {}

    def _coeffs(self, fn, dd):
        B = np.asarray(fn(self.units, dd, BATCH), dtype=float)
        if B.ndim == 2 or (B.ndim == 1 and B.shape[0] != self.nvar + 1):
            B = np.broadcast_to(B, (self.nvar + 1,) + B.shape)
        return B[0], B[1:] - B[0]

    def build(self, data, strict_margin):
        import clarabel
        prog = self.program
        dd = {**prog.constant_data, **data}
        rows_A, rows_b, cones = [], [], []
        for blk in prog.blocks:
            B0, Bk = self._coeffs(blk.builder, dd)
            k = B0.shape[0]
            if k not in self._svec:
                self._svec[k] = _svec_indices(k)
            iu, ju, sc = self._svec[k]
            sgn = float(blk.sign)
            b = sgn * 0.5 * (B0[iu, ju] + B0[ju, iu]) * sc
            A = -sgn * 0.5 * (Bk[:, iu, ju] + Bk[:, ju, iu]).T * sc[:, None]
            eye = (iu == ju).astype(float)
            Afull = np.zeros((A.shape[0], self.nx))
            Afull[:, :self.nvar] = A
            if blk.strict:
                if self.margin_index is not None:
                    Afull[:, self.margin_index] = eye
                else:
                    b = b - strict_margin * eye
            rows_A.append(Afull)
            rows_b.append(b)
            cones.append(clarabel.PSDTriangleConeT(k) if k > 1 else clarabel.NonnegativeConeT(1))
        q = np.zeros(self.nx)
        if self.margin_index is not None:
            n0, nk = self._coeffs(lambda v, d, xp: np.reshape(prog.normalization(v, d, xp), (-1, 1, 1)), dd)
            row = np.zeros((1, self.nx))
            row[0, :self.nvar] = nk[:, 0, 0]
            rows_A.append(row)
            rows_b.append(np.array([1.0 - n0[0, 0]]))
            cones.append(clarabel.NonnegativeConeT(1))
            q[self.margin_index] = -1.0
        else:
            c0, ck = self._coeffs(lambda v, d, xp: np.reshape(prog.cost(v, d, xp), (-1, 1, 1)), dd)
            q[:self.nvar] = ck[:, 0, 0]
        A = sps.csc_matrix(np.vstack(rows_A))
        b = np.concatenate(rows_b)
        return q, A, b, cones

    def solve(self, data, *, strict_margin, options):
        import clarabel
        t0 = time.perf_counter()
        q, A, b, cones = self.build(data, strict_margin)
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        for key, val in (options or {}).items():
            if not hasattr(settings, key):
                raise ValidationError(f"solver option {key!r}: not a Clarabel setting")
            setattr(settings, key, val)
        P = sps.csc_matrix((self.nx, self.nx))
        try:
            solver = clarabel.DefaultSolver(P, q, A, b, cones, settings)
            sol = solver.solve()
        except Exception as exc:  # a crash, not an answer
            raise SolverFailure(f"Clarabel failed: {exc}") from exc
        wall = time.perf_counter() - t0
        st = str(sol.status)
        status = {"Solved": SolverStatus.SOLVED, "AlmostSolved": SolverStatus.INACCURATE,
                  "PrimalInfeasible": SolverStatus.INFEASIBLE,
                  "AlmostPrimalInfeasible": SolverStatus.INFEASIBLE,
                  "DualInfeasible": SolverStatus.UNBOUNDED,
                  "AlmostDualInfeasible": SolverStatus.UNBOUNDED}.get(st, SolverStatus.ERROR)
        x = np.asarray(sol.x, dtype=float)
        values = self.unpack(x)
        t = float(x[self.margin_index]) if self.margin_index is not None else strict_margin
        obj = -t if self.margin_index is not None else float(sol.obj_val)
        return Solution(status=status, values=values, objective=obj, margin=t,
                        solver="CLARABEL", engine=self.engine,
                        solve_time_s=float(sol.solve_time), wall_time_s=wall,
                        message=f"Clarabel: {st}")

    def unpack(self, x):
        values = {}
        for v in self.program.variables:
            base = self.offsets[v.name]
            X = np.zeros(v.shape)
            for k, (i, j) in enumerate(v.coordinates()):
                X[i, j] = x[base + k]
                if v.symmetric:
                    X[j, i] = x[base + k]
            values[v.name] = X
        return values


class _Cvxpy:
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
            cons.append(program.normalization(self.vars, dd, CVXPY) <= 1)
            obj = cp.Maximize(self.t)
        else:
            obj = cp.Minimize(program.cost(self.vars, dd, CVXPY))
        self.problem = cp.Problem(obj, cons)
        self.strict_margin = strict_margin

    def solve(self, data, *, solver, options):
        import cvxpy as cp
        t0 = time.perf_counter()
        for key, p in self.params.items():
            p.value = data[key]
        try:
            self.problem.solve(solver=solver, **(options or {}))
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
                        solve_time_s=solve_time, wall_time_s=wall, message=f"cvxpy: {st}")


class Solver:
    """A compiled program: solve it for new data without rebuilding.

    Parameters
    ----------
    program : LMIProgram
    solver : str
        ``"CLARABEL"`` (default), ``"SCS"``, or any solver name cvxpy knows.
    engine : {"auto", "direct", "cvxpy"}
        ``"auto"``: the direct conic path for Clarabel, cvxpy otherwise.
    strict_margin : float
        For "minimize" programs, strict blocks are imposed as >= strict_margin I.
    options : dict
        Passed to the solver.
    """

    def __init__(self, program: LMIProgram, *, solver: str = DEFAULT_SOLVER,
                 engine: str = "auto", strict_margin: float = 1e-6, options=None):
        solver = (solver or DEFAULT_SOLVER).upper()
        if engine not in ("auto", "direct", "cvxpy"):
            raise ValidationError(f"engine: expected 'auto', 'direct' or 'cvxpy', got {engine!r}")
        if engine == "direct" and solver != "CLARABEL":
            raise ValidationError("engine 'direct' is only available with solver CLARABEL")
        if solver != "CLARABEL" or engine == "cvxpy":
            _check_solver_available(solver)
        self.program = program
        self.solver = solver
        self.engine = "direct" if (engine == "auto" and solver == "CLARABEL") else (
            "cvxpy" if engine == "auto" else engine)
        self.strict_margin = float(strict_margin)
        self.options = dict(options or {})
        self._impl = _DirectClarabel(program) if self.engine == "direct" else None

    def solve(self, data: dict) -> Solution:
        """Solve for ``data`` and attach the certificate check."""
        if self.engine == "direct":
            sol = self._impl.solve(data, strict_margin=self.strict_margin, options=self.options)
        else:
            if self._impl is None or not _same_data(self._impl.fixed, data):
                self._impl = _Cvxpy(self.program, data, self.strict_margin)
            sol = self._impl.solve(data, solver=self.solver, options=self.options)
        ok_values = all(np.all(np.isfinite(v)) for v in sol.values.values())
        checks = check_certificate(self.program, sol.values, data) if ok_values else ()
        return Solution(**{**sol.__dict__, "checks": checks})


def _same_data(fixed, data):
    for k, v in fixed.items():
        w = data.get(k)
        if isinstance(v, np.ndarray) or isinstance(w, np.ndarray):
            if not (isinstance(v, np.ndarray) and isinstance(w, np.ndarray)
                    and v.shape == w.shape and np.array_equal(v, w)):
                return False
        elif isinstance(v, tuple) and isinstance(w, tuple):
            if len(v) != len(w) or not all(
                    a[0] == b[0] and np.array_equal(a[1], b[1]) for a, b in zip(v, w)):
                return False
        elif v != w:
            return False
    return True


def solve_program(program: LMIProgram, data: dict, **kwargs) -> Solution:
    """One-shot solve (builds a :class:`Solver`)."""
    return Solver(program, **kwargs).solve(data)


def _check_solver_available(name):
    import cvxpy as cp
    if name not in cp.installed_solvers():
        raise ValidationError(
            f"solver {name!r}: not installed; available: {', '.join(sorted(cp.installed_solvers()))}")
