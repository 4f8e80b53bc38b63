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

import numpy as np
import scipy.sparse as sps

from ..errors import SolverFailure, ValidationError
from .blocks import BATCH, CVXPY, NUMPY
from .program import LMIProgram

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
    return tuple(_block_check(blk, np.asarray(blk.builder(values, dd, NUMPY), dtype=float), rel_tol)
                 for blk in program.blocks)


def _block_check(blk, B, rel_tol):
    D = B - B.T
    asym = float(np.abs(D).max()) if D.size else 0.0
    Bs = (0.5 * blk.sign) * (B + B.T)
    scale = max(1.0, float(np.abs(Bs).max())) if Bs.size else 1.0
    ev = float(np.linalg.eigvalsh(Bs)[0]) if Bs.size else np.inf
    if asym > 1e-8 * scale:
        ev = -np.inf  # a builder that is not symmetric is a bug, never a certificate
    return BlockCheck(blk.name, blk.equation, blk.sign,
                      ev - (rel_tol * scale if blk.strict else 0.0), asym, B.shape[0])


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
    #: conic rows up to which a persistent solver with data updates is used
    PERSISTENT_MAX_ROWS = 400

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
        self._objective = None
        self.last_coeffs = ()
        self._solver = None
        self._pattern = None
        self._options = None
        self._static = {}
        self._tables = {}

    #: largest table (entries) kept for the bilinear evaluation of a block
    TABLE_MAX_ENTRIES = 2_000_000

    def _bilinear_coeffs(self, i, blk, dd, data):
        """Coefficients of a data-dependent block by contraction of a table.

        The blocks are bilinear in (per-solve parameters, decision variables): the
        parameters only multiply variables or constants (as in cvxpy's DPP).  So B(x; p)
        is tabulated once at the unit vectors of p and contracted per solve, instead of
        re-running the builder.  The table is checked against a direct evaluation when it
        is made, and rebuilt when the other data change; None when not applicable.
        """
        pkeys = tuple(k for k in self.program.parameters if k in data)
        fixed = {k: v for k, v in data.items() if k not in pkeys}
        state = self._tables.get(i)
        if isinstance(state, str):  # "direct": not bilinear or too large to tabulate
            return None
        pvals = [np.asarray(data[k], dtype=float) for k in pkeys]
        pvec = np.concatenate([v.ravel() for v in pvals]) if pvals else np.zeros(0)
        same = state is not None and _same_data(state[0], fixed)
        if same and state[1] is not None:
            B = state[1][0] + np.tensordot(pvec, state[1][1:], axes=1)
            return B[0], B[1:] - B[0]
        B = np.asarray(blk.builder(self.units, dd, BATCH), dtype=float)
        if not same:
            # first solve with these data: evaluate directly; tabulate only when the
            # program is solved again (one-off solves do not pay for the table)
            self._tables[i] = (fixed, None)
            return B[0], B[1:] - B[0]
        if B.ndim != 3 or B.size * (pvec.size + 1) > self.TABLE_MAX_ENTRIES:
            self._tables[i] = "direct"
            return B[0], B[1:] - B[0]
        zero = {k: np.zeros_like(v) if v.ndim else 0.0 for k, v in zip(pkeys, pvals)}
        table = np.empty((pvec.size + 1,) + B.shape)
        table[0] = np.asarray(blk.builder(self.units, {**dd, **zero}, BATCH), dtype=float)
        j = 0
        for k, v in zip(pkeys, pvals):
            for idx in range(v.size):
                unit = np.zeros(v.size)
                unit[idx] = 1.0
                dj = {**dd, **zero, k: unit.reshape(v.shape) if v.ndim else 1.0}
                table[1 + j] = np.asarray(blk.builder(self.units, dj, BATCH), dtype=float) - table[0]
                j += 1
        approx = table[0] + np.tensordot(pvec, table[1:], axes=1)
        scale = max(1.0, float(np.abs(B).max()))
        if np.allclose(approx, B, rtol=0, atol=1e-12 * scale):
            self._tables[i] = (fixed, table)
        else:
            self._tables[i] = "direct"  # not bilinear: evaluate directly from now on
        return B[0], B[1:] - B[0]

    def _coeffs(self, fn, dd):
        B = np.asarray(fn(self.units, dd, BATCH), dtype=float)
        if B.ndim == 2 or (B.ndim == 1 and B.shape[0] != self.nvar + 1):
            B = np.broadcast_to(B, (self.nvar + 1,) + B.shape)
        return B[0], B[1:] - B[0]

    def build(self, data, strict_margin):
        """Conic data (q, A, b, cones) of the program for ``data``; keeps the coefficient
        tensors of every block for the certificate check."""
        import clarabel
        prog = self.program
        dd = {**prog.constant_data, **data}
        rows_A, rows_b, cones, coeffs = [], [], [], []
        for i, blk in enumerate(prog.blocks):
            key = (i, strict_margin)
            if blk.static and key in self._static:
                B0, Bk, Afull, b = self._static[key]
            else:
                got = None if blk.static else self._bilinear_coeffs(i, blk, dd, data)
                B0, Bk = got if got is not None else self._coeffs(blk.builder, dd)
                k = B0.shape[0]
                if k not in self._svec:
                    self._svec[k] = _svec_indices(k)
                iu, ju, sc = self._svec[k]
                sgn = float(blk.sign)
                b = sgn * 0.5 * (B0[iu, ju] + B0[ju, iu]) * sc
                Afull = np.zeros((iu.size, self.nx))
                Afull[:, :self.nvar] = (-sgn * 0.5 * sc[:, None]) * (Bk[:, iu, ju] + Bk[:, ju, iu]).T
                if blk.strict:
                    eye = (iu == ju).astype(float)
                    if self.margin_index is not None:
                        Afull[:, self.margin_index] = eye
                    else:
                        b = b - strict_margin * eye
                if blk.static:
                    self._static[key] = (B0, Bk, Afull, b)
            k = B0.shape[0]
            coeffs.append((blk, B0, Bk))
            rows_A.append(Afull)
            rows_b.append(b)
            cones.append(clarabel.PSDTriangleConeT(k) if k > 1 else clarabel.NonnegativeConeT(1))
        self.last_coeffs = coeffs
        if self._objective is None or prog.objective_depends_on_data:
            self._objective = self._objective_rows(dd)
        q, extra_row, extra_b = self._objective
        if extra_row is not None:
            rows_A.append(extra_row)
            rows_b.append(extra_b)
            cones.append(clarabel.NonnegativeConeT(1))
        A = np.vstack(rows_A)  # dense: the LMIs here are dense blocks
        b = np.concatenate(rows_b)
        return q, A, b, cones

    def _objective_rows(self, dd):
        prog = self.program
        q = np.zeros(self.nx)
        if self.margin_index is not None:
            n0, nk = self._coeffs(lambda v, d, xp: np.reshape(prog.normalization(v, d, xp), (-1, 1, 1)), dd)
            row = np.zeros((1, self.nx))
            row[0, :self.nvar] = nk[:, 0, 0]
            q[self.margin_index] = -1.0
            return q, row, np.array([prog.normalization_bound - n0[0, 0]])
        c0, ck = self._coeffs(lambda v, d, xp: np.reshape(prog.cost(v, d, xp), (-1, 1, 1)), dd)
        q[:self.nvar] = ck[:, 0, 0]
        return q, None, None

    def affine_checks(self, x, *, rel_tol: float = 1e-10) -> tuple:
        """The certificate check: every block rebuilt in float64 from the solver's variables
        as B(x) = B0 + sum_k x_k B_k (the exact affine map the block defines), symmetrised,
        its eigenvalues checked with a margin (see :func:`check_certificate`)."""
        out = []
        xv = np.asarray(x[:self.nvar], dtype=float)
        for blk, B0, Bk in self.last_coeffs:
            k = B0.shape[0]
            B = B0 + (xv @ Bk.reshape(self.nvar, k * k)).reshape(k, k)
            out.append(_block_check(blk, B, rel_tol))
        return tuple(out)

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
        # Small programs solved many times (sweeps): a persistent solver whose numbers are
        # overwritten (Clarabel's data update, which needs presolve, zero-dropping and
        # chordal decomposition off) skips the setup.  Large programs keep Clarabel's
        # defaults: chordal decomposition of the sparse LMI blocks (Lemma 6) is worth far
        # more there (measured 0.2 s against 6 s for Theorem 2's robust slack program).
        try:
            if A.shape[0] <= self.PERSISTENT_MAX_ROWS:
                sol = self._solve_persistent(q, A, b, cones, settings, options)
            else:
                P = sps.csc_matrix((self.nx, self.nx))
                sol = clarabel.DefaultSolver(P, q, sps.csc_matrix(A), b, cones, settings).solve()
        except Exception as exc:  # a crash, not an answer
            self._solver = None
            raise SolverFailure(f"Clarabel failed: {exc}") from exc
        wall = time.perf_counter() - t0
        st = str(sol.status)
        status = {"Solved": SolverStatus.SOLVED, "AlmostSolved": SolverStatus.INACCURATE,
                  "PrimalInfeasible": SolverStatus.INFEASIBLE,
                  "AlmostPrimalInfeasible": SolverStatus.INFEASIBLE,
                  "DualInfeasible": SolverStatus.UNBOUNDED,
                  "AlmostDualInfeasible": SolverStatus.UNBOUNDED}.get(st, SolverStatus.ERROR)
        x = np.asarray(sol.x, dtype=float)
        self.last_x = x
        values = self.unpack(x)
        t = float(x[self.margin_index]) if self.margin_index is not None else strict_margin
        obj = -t if self.margin_index is not None else float(sol.obj_val)
        return Solution(status=status, values=values, objective=obj, margin=t,
                        solver="CLARABEL", engine=self.engine,
                        solve_time_s=float(sol.solve_time), wall_time_s=wall,
                        message=f"Clarabel: {st}")

    def _solve_persistent(self, q, A, b, cones, settings, options):
        import clarabel
        mask = A != 0
        if (self._solver is not None and self._options == options
                and self._pattern.shape == mask.shape and not np.any(mask & ~self._pattern)):
            cols, rows = np.nonzero(self._pattern.T)
            self._solver.update(q=q, A=A[rows, cols], b=b)
        else:
            pattern = mask if self._pattern is None or self._pattern.shape != mask.shape \
                else (mask | self._pattern)
            cols, rows = np.nonzero(pattern.T)
            indptr = np.concatenate([[0], np.cumsum(pattern.sum(axis=0))])
            Acsc = sps.csc_matrix((A[rows, cols], rows, indptr), shape=A.shape)
            settings.presolve_enable = False
            settings.input_sparse_dropzeros = False
            if hasattr(settings, "chordal_decomposition_enable"):
                settings.chordal_decomposition_enable = False
            P = sps.csc_matrix((self.nx, self.nx))
            self._solver = clarabel.DefaultSolver(P, q, Acsc, b, cones, settings)
            self._pattern, self._options = pattern, dict(options or {})
        return self._solver.solve()

    def unpack(self, x):
        if not hasattr(self, "_unpack_maps"):
            maps = []
            for v in self.program.variables:
                base = self.offsets[v.name]
                coords = v.coordinates()
                ii = np.array([c[0] for c in coords], dtype=int)
                jj = np.array([c[1] for c in coords], dtype=int)
                maps.append((v, base + np.arange(len(coords)), ii, jj))
            self._unpack_maps = maps
        values = {}
        for v, idx, ii, jj in self._unpack_maps:
            X = np.zeros(v.shape)
            X[ii, jj] = x[idx]
            if v.symmetric:
                X[jj, ii] = x[idx]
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
            cons.append(program.normalization(self.vars, dd, CVXPY) <= program.normalization_bound)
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
        if not ok_values:
            checks = ()
        elif self.engine == "direct":
            checks = self._impl.affine_checks(self._impl.last_x)
        else:  # rebuilt by the builders themselves, independently of cvxpy's compilation
            checks = check_certificate(self.program, sol.values, data)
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
