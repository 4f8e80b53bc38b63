"""The ``direct`` engine (default with Clarabel).

The builders are evaluated once per solve on the stacked unit vectors of the decision
variables (:data:`~krasovskii.lmi.blocks.BATCH`), which yields the conic data
A x + s = b, s in K directly; Clarabel is called without a modelling layer.  The variable
layout, index maps and cones are compiled once.  The coefficient tensors of every block
are kept for the certificate check (:meth:`_DirectClarabel.affine_checks`).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sps

from ...errors import ValidationError
from ..blocks import BATCH
from ..program import LMIProgram
from .cache import _same_data
from .certificate import _block_check
from .solution import Solution, SolverStatus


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
        self._units = None  # built at the first solve, after the size check of Solver
        self._svec = {}
        self._objective = None
        self.last_coeffs = ()
        self._solver = None
        self._pattern = None
        self._options = None
        self._static = {}
        self._tables = {}

    @property
    def units(self):
        """The stacked unit vectors of the decision variables, per variable:
        (N + 1, rows, cols) with slice 0 all zeros (the constant term)."""
        if self._units is None:
            N = self.nvar
            units = {}
            for v in self.program.variables:
                arr = np.zeros((N + 1,) + tuple(v.shape))
                base = self.offsets[v.name]
                for k, (i, j) in enumerate(v.coordinates()):
                    arr[1 + base + k, i, j] = 1.0
                    if v.symmetric:
                        arr[1 + base + k, j, i] = 1.0
                units[v.name] = arr
            self._units = units
        return self._units

    def reset(self):
        """Forget the persistent solver (after a crash its state is not trusted)."""
        self._solver = None
        self._pattern = None
        self._options = None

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
        except BaseException:
            # a crash, not an answer (Solver.solve turns it into a status; a pyo3
            # PanicException is a BaseException): the persistent state is not trusted
            self.reset()
            raise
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
