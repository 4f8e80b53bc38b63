"""The ``direct`` engine (default with Clarabel).

The builders are evaluated once per solve on the stacked unit vectors of the decision
variables (:data:`~krasovskii._lmi.blocks.BATCH`), which yields the conic data
A x + s = b, s in K directly; Clarabel is called without a modelling layer.  The variable
layout, index maps and cones are compiled once.  The coefficient tensors of every block
are kept for the certificate check (:meth:`DirectClarabel.affine_checks`).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sps

from ..._errors import ValidationError
from ..blocks import BATCH
from ..program import Block, LMIProgram
from .cache import same_data
from .certificate import block_check
from .solution import Solution, SolverStatus


def _svec_indices(k):
    iu, ju = [], []
    for j in range(k):
        for i in range(j + 1):
            iu.append(i)
            ju.append(j)
    iu, ju = np.array(iu), np.array(ju)
    scale = np.where(iu == ju, 1.0, np.sqrt(2.0))
    return iu, ju, scale, (iu == ju).astype(float)  # (the diagonal's rows: the margin's)


def _contract(pvec, flat):
    """np.tensordot(pvec, table[1:], axes=1) for ``flat`` = (table[1:] as a (p, -1)
    matrix, the shape of table[0]): the very (1, p) by (p, -1) dot that tensordot forms,
    without its set-up on every solve."""
    mat, shape = flat
    return np.dot(pvec.reshape(1, -1), mat).reshape(shape)


def _coefficient_scale(B0, Bk, bound: float = 1.0) -> float:
    """The scale of the entries of B(x) = B0 + sum_k x_k B_k for variables of size
    ``bound``: max(max|B0|, bound max|B_k|)."""
    s0 = float(np.abs(B0).max()) if B0.size else 0.0
    sk = float(np.abs(Bk).max()) if Bk.size else 0.0
    return max(s0, bound * sk)


def data_scale(program, coeffs) -> float:
    """The data scale of a program from its blocks' coefficients ``(blk, B0, Bk)``: the
    largest :func:`_coefficient_scale` of a strict block, with the variables bounded by
    the normalisation bound of a margin program (1 otherwise)."""
    bound = float(program.normalization_bound) if program.objective == "margin" else 1.0
    return max((_coefficient_scale(B0, Bk, bound) for blk, B0, Bk in coeffs if blk.strict),
               default=0.0)


#: Clarabel's status words
_STATUS = {"Solved": SolverStatus.SOLVED, "AlmostSolved": SolverStatus.INACCURATE,
           "PrimalInfeasible": SolverStatus.INFEASIBLE,
           "AlmostPrimalInfeasible": SolverStatus.INFEASIBLE,
           "DualInfeasible": SolverStatus.UNBOUNDED,
           "AlmostDualInfeasible": SolverStatus.UNBOUNDED}


class DirectClarabel:
    engine = "direct"
    #: conic rows up to which the settings of small programs are used (see _solve_small)
    SMALL_MAX_ROWS = 400

    def __init__(self, program: LMIProgram, *, tabulate: bool = True):
        self.program = program
        self.tabulate = bool(tabulate)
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
        self._static = {}
        self._tables = {}
        self._pmemo = None  # (data, its items, _parameters(data)) of the last data
        self._cmemo = {}  # block -> (data, table state, (B0, Bk)): the screen's, for build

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
        """Forget the data-dependent state (after a crash it is not trusted)."""
        self._tables = {}
        self._objective = None
        self._patterns = {}
        self._pmemo = None
        self._cmemo = {}

    #: largest table (entries) kept for the bilinear evaluation of a block
    TABLE_MAX_ENTRIES = 2_000_000
    #: largest (parameters + 1) x (decision variables)^2: making a table costs one builder
    #: evaluation per parameter, which pays back only over many solves (n = 8, rho = 3: 1729
    #: parameters, 4.8 s to tabulate the trace normalisation against 14 ms a direct
    #: evaluation, while Clarabel takes 1.5 s); a size rule, not a timing, so that every run
    #: and every thread takes the same arithmetic path
    TABLE_MAX_WORK = 50_000_000

    def _parameters(self, data):
        """(keys, the other data, values, their stacked vector, layout) of ``data``: the
        same for every block of one build (and for the screen of a certificate's re-check
        before it: remembered for the last ``data``, the same dict with the same values)."""
        memo = self._pmemo
        if memo is not None and memo[0] is data and len(data) == len(memo[1]) and all(
                data.get(k, memo) is v for k, v in memo[1]):
            return memo[2]
        out = self._parameters_of(data)
        self._pmemo = (data, tuple(data.items()), out)
        return out

    def _parameters_of(self, data):
        pkeys = tuple(k for k in self.program.parameters if k in data)
        fixed = {k: v for k, v in data.items() if k not in pkeys}
        pvals = [np.asarray(data[k], dtype=float) for k in pkeys]
        pvec = np.concatenate([v.ravel() for v in pvals]) if pvals else np.zeros(0)
        layout = tuple((k, v.shape) for k, v in zip(pkeys, pvals))
        return pkeys, fixed, pvals, pvec, layout

    def _bilinear_coeffs(self, i, blk, dd, data, pinfo=None):
        """Coefficients of a data-dependent block by contraction of a table.

        The blocks are bilinear in (per-solve parameters, decision variables): the
        parameters only multiply variables or constants (as in cvxpy's DPP).  So B(x; p)
        is tabulated once at the unit vectors of p and contracted per solve, instead of
        re-running the builder.  The table is made at the first solve of an engine built
        with ``tabulate=True`` (programs solved many times: sweeps, tuning), checked against
        a direct evaluation, and rebuilt when the other data change; None when not
        applicable (``tabulate=False``, not bilinear, too large).
        """
        state = self._tables.get(i)
        if isinstance(state, str):  # "direct": not bilinear or too large to tabulate
            return None
        if pinfo is None:
            pinfo = self._parameters(data)
        pkeys, fixed, pvals, pvec, layout = pinfo
        if state is not None and state[2] == layout and same_data(state[0], fixed):
            table = state[1]
            B = table[0] + (_contract(pvec, state[3]) if state[3] is not None
                            else np.tensordot(pvec, table[1:], axes=1))
            return B[0], B[1:] - B[0]
        B = np.asarray(blk.builder(self.units, dd, BATCH), dtype=float)
        if not self.tabulate:
            # one-off programs: evaluate directly, always (no table to pay for)
            self._tables[i] = "direct"
            return B[0], B[1:] - B[0]
        if (B.ndim != 3 or B.size * (pvec.size + 1) > self.TABLE_MAX_ENTRIES
                or (pvec.size + 1) * self.nvar ** 2 > self.TABLE_MAX_WORK):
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
        # bilinear?  Checked at fixed pseudo-random parameters (seeded), not at the data
        # of this solve, so that the decision, like the table, never depends on which data
        # came first (or in which thread): every solve of a compiled program then takes the
        # same arithmetic path and its answer depends on its data only
        rng = np.random.default_rng(20240611)
        probe = [rng.uniform(0.5, 1.5, v.shape) if v.ndim else float(rng.uniform(0.5, 1.5))
                 for v in pvals]
        pprobe = np.concatenate([np.ravel(v) for v in probe]) if probe else np.zeros(0)
        Bp = np.asarray(blk.builder(self.units, {**dd, **dict(zip(pkeys, probe))}, BATCH),
                        dtype=float)
        approx = table[0] + np.tensordot(pprobe, table[1:], axes=1)
        scale = max(1.0, float(np.abs(Bp).max()))
        if Bp.shape == approx.shape and np.allclose(approx, Bp, rtol=0, atol=1e-12 * scale):
            # (with the parameter slices as one matrix: np.tensordot's own reshape, made once)
            self._tables[i] = (fixed, table, layout,
                               (table[1:].reshape(pvec.size, -1), table.shape[1:])
                               if pvec.size else None)
            B = table[0] + np.tensordot(pvec, table[1:], axes=1)  # the contraction, also now
            return B[0], B[1:] - B[0]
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
        prog = self.program
        dd = {**prog.constant_data, **data}
        pinfo = self._parameters(data)
        bound = float(prog.normalization_bound) if prog.objective == "margin" else 1.0
        parts, coeffs, scales = [], [], []
        for i, blk in enumerate(prog.blocks):
            key = (i, strict_margin)
            if blk.static and key in self._static:
                B0, Bk, Afull, b, cs = self._static[key]
            else:
                got = None
                if not blk.static:
                    got = self._screened(i, data, pinfo)
                    if got is None:
                        got = self._bilinear_coeffs(i, blk, dd, data, pinfo)
                B0, Bk = got if got is not None else self._coeffs(blk.builder, dd)
                k = B0.shape[0]
                if k not in self._svec:
                    self._svec[k] = _svec_indices(k)
                iu, ju, sc = self._svec[k][:3]
                sgn = float(blk.sign)
                b = sgn * 0.5 * (B0[iu, ju] + B0[ju, iu]) * sc
                Afull = (-sgn * 0.5 * sc[:, None]) * (Bk[:, iu, ju] + Bk[:, ju, iu]).T
                if blk.strict and self.margin_index is None:
                    b = b - strict_margin * self._svec[k][3]
                cs = _coefficient_scale(B0, Bk, bound) if blk.strict else None
                if blk.static:
                    self._static[key] = (B0, Bk, Afull, b, cs)
            coeffs.append((blk, B0, Bk))
            parts.append((Afull, b, blk.strict, blk.static))
            if cs is not None:
                scales.append(cs)
        self.last_coeffs = coeffs
        # (data_scale(prog, coeffs): the same scales in the same order, a static block's
        # made once)
        self.last_scale = max(scales, default=0.0)
        # recomputed for every solve (through its table: cheap), even when the program
        # says it does not depend on the data: the trace normalisation contains F (x) S,
        # and F = I only up to rounding, which differs from r to r
        q, extra_row, extra_b = self._objective_rows(dd, data, pinfo)
        # one dense A (the LMIs here are dense blocks), filled block by block: the
        # variables' columns, and the margin's (the identity's diagonal) of a strict
        # block; the static blocks' rows and every margin column come from a template
        # made at the first build of this layout
        layout = (strict_margin, extra_row is not None,
                  tuple((p[1].size, p[2], p[3]) for p in parts))
        templates = self.__dict__.setdefault("_templates", {})
        tpl = templates.get(layout)
        if tpl is None:
            tpl = templates[layout] = self._template(parts, coeffs, extra_row is not None)
        A = tpl[0].copy()
        bv = tpl[1].copy()
        for (Afull, b, strict, static), (r0, r1) in zip(parts, tpl[2]):
            if not static:
                A[r0:r1, :self.nvar] = Afull
                bv[r0:r1] = b
        if extra_row is not None:
            r0 = tpl[2][-1][1] if tpl[2] else 0
            A[r0] = extra_row[0]
            bv[r0] = extra_b[0]
        return q, A, bv, self._cones(coeffs, extra_row is not None)

    def _template(self, parts, coeffs, extra: bool):
        """(A, b, the row range of each block) with the static blocks' rows and the margin
        columns filled, the rest zero (A) or to be filled (b): the entries every build of
        this layout writes the same."""
        rows = sum(p[1].size for p in parts) + (1 if extra else 0)
        A = np.zeros((rows, self.nx))
        bv = np.zeros(rows)
        ranges = []
        r0 = 0
        for (Afull, b, strict, static), (blk, B0, _) in zip(parts, coeffs):
            r1 = r0 + b.size
            if static:
                A[r0:r1, :self.nvar] = Afull
                bv[r0:r1] = b
            if strict and self.margin_index is not None:
                A[r0:r1, self.margin_index] = self._svec[B0.shape[0]][3]
            ranges.append((r0, r1))
            r0 = r1
        A.setflags(write=False)
        bv.setflags(write=False)
        return A, bv, tuple(ranges)

    def _cones(self, coeffs, extra: bool):
        """The cones of the blocks (and of the normalisation row), made once per layout."""
        import clarabel
        key = (tuple(B0.shape[0] for _, B0, _ in coeffs), extra)
        hit = self.__dict__.setdefault("_cone_lists", {}).get(key)
        if hit is None:
            hit = [clarabel.PSDTriangleConeT(k) if k > 1 else clarabel.NonnegativeConeT(1)
                   for k in key[0]] + ([clarabel.NonnegativeConeT(1)] if extra else [])
            self._cone_lists[key] = hit
        return list(hit)

    def _objective_rows(self, dd, data, pinfo=None):
        prog = self.program
        if self._objective is None:
            fn = prog.normalization if self.margin_index is not None else prog.cost
            self._objective = Block("objective", lambda v, d, xp: np.reshape(fn(v, d, xp),
                                                                             (-1, 1, 1)))
        got = self._bilinear_coeffs("objective", self._objective, dd, data, pinfo)
        if got is None or got[1].shape[0] != self.nvar:
            got = self._coeffs(self._objective.builder, dd)
        c0, ck = got
        q = np.zeros(self.nx)
        if self.margin_index is not None:
            row = np.zeros((1, self.nx))
            row[0, :self.nvar] = ck[:, 0, 0]
            q[self.margin_index] = -1.0
            return q, row, np.array([prog.normalization_bound - c0[0, 0]])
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
            out.append(block_check(blk, B, rel_tol))
        return tuple(out)

    def pack(self, values) -> np.ndarray:
        """The decision vector of the variables ``values`` (name -> matrix), the inverse
        of :meth:`unpack` (without the margin variable)."""
        if not hasattr(self, "_unpack_maps"):
            self.unpack(np.zeros(self.nx))  # (makes the index maps)
        x = np.zeros(self.nvar)
        for v, idx, ii, jj in self._unpack_maps:
            x[idx] = np.asarray(values[v.name], dtype=float)[ii, jj]
        return x

    def affine_check(self, i, x, data, *, rel_tol: float = 1e-10):
        """Block ``i`` at the decision vector ``x`` from its affine form at ``data``,
        B = B0 + sum_k x_k B_k with B0, B_k the contraction of its table (no builder
        call): ``(min_eigenvalue, size)`` as :func:`~.certificate.block_check` reads it
        (its margin included) and a bound on the entries the sum adds up,
        max|B0| + sum_k |x_k| max|B_k| (the rounding of either way of forming B is a
        tiny multiple of it); None when the block has no table (not bilinear, static or
        too large: the caller builds it).  A screen for a certificate's re-check, never a
        certificate itself."""
        blk = self.program.blocks[i]
        if blk.static or not self.tabulate:
            return None
        dd = {**self.program.constant_data, **data}
        state = self._tables.get(i)
        pinfo = self._parameters(data)
        got = self._bilinear_coeffs(i, blk, dd, data, pinfo)
        if got is None:
            return None
        # a solve at the same data (the screen failed) takes them from here when they are
        # the contraction of a table that was there already: the very numbers it would
        # contract itself
        self._cmemo = ({i: (data, state, pinfo, got)}
                       if isinstance(state, tuple) and self._tables.get(i) is state else {})
        B0, Bk = got
        k = B0.shape[0]
        flat = Bk.reshape(self.nvar, k * k)
        B = B0 + (x @ flat).reshape(k, k)
        size = float(np.abs(B0).max(initial=0.0)) + float(np.abs(x) @ np.abs(flat).max(axis=1))
        return block_check(blk, B, rel_tol).min_eigenvalue, size

    def _screened(self, i, data, pinfo):
        """Block ``i``'s coefficients at ``data`` as :meth:`affine_check` contracted them
        (the same table, the same parameters: the same numbers), or None."""
        hit = self._cmemo.get(i)
        if hit is None or hit[0] is not data or hit[1] is not self._tables.get(i) \
                or hit[2] is not pinfo:
            return None
        return hit[3]

    def solve(self, data, *, strict_margin, options):
        import clarabel
        t0 = time.perf_counter()
        q, A, b, cones = self.build(data, strict_margin)
        small = A.shape[0] <= self.SMALL_MAX_ROWS
        settings = getattr(self, "_settings_small", None) if small and not options else None
        if settings is None:
            settings = clarabel.DefaultSettings()
            settings.verbose = False
            for key, val in (options or {}).items():
                if not hasattr(settings, key):
                    raise ValidationError(f"solver option {key!r}: not a Clarabel setting")
                setattr(settings, key, val)
        # Small programs solved many times (sweeps): presolve, zero-dropping and chordal
        # decomposition off (see _solve_small).  Large programs keep Clarabel's
        # defaults: chordal decomposition of the sparse LMI blocks (Lemma 6) is worth far
        # more there (measured 0.2 s against 6 s for Theorem 2's robust slack program).
        try:
            if small:
                sol = self._solve_small(q, A, b, cones, settings,
                                        threads_given="max_threads" in (options or {}))
                if not options:
                    # (without options the settings of every small solve are the same:
                    # made once per engine; Clarabel copies them into each solver)
                    self._settings_small = settings
            else:
                sol = clarabel.DefaultSolver(self._zero_P(), q, self._sparse(A), b, cones,
                                             settings).solve()
        except BaseException:
            # a crash, not an answer (Solver.solve turns it into a status; a pyo3
            # PanicException is a BaseException): the tables are not trusted
            self.reset()
            raise
        wall = time.perf_counter() - t0
        st = str(sol.status)
        status = _STATUS.get(st, SolverStatus.ERROR)
        x = np.asarray(sol.x, dtype=float)
        self.last_x = x
        values = self.unpack(x)
        t = float(x[self.margin_index]) if self.margin_index is not None else strict_margin
        obj = -t if self.margin_index is not None else float(sol.obj_val)
        return Solution(status=status, values=values, objective=obj, margin=t,
                        solver="CLARABEL", engine=self.engine,
                        solve_time_s=float(sol.solve_time), wall_time_s=wall,
                        message=f"Clarabel: {st}", data_scale=self.last_scale,
                        solver_status=st, iterations=getattr(sol, "iterations", None))

    def _solve_small(self, q, A, b, cones, settings, threads_given=False):
        """A fresh Clarabel solver with the settings of small programs (no presolve, no
        zero-dropping, no chordal decomposition) on the exact sparsity pattern of ``A``.

        Deliberately not Clarabel's data update of a persistent solver: that keeps the
        equilibration of the first data it saw, so its answers depend on the order of the
        solves (measured: up to 1e-2 in x, 5e-10 in t* on Example 4.1) and a sweep on a
        thread pool would not give the serial answer.  A fresh solver costs ~0.3-0.6 ms
        more per solve there (2.5-2.8 against 2.1-2.6 ms, all included)."""
        import clarabel
        Acsc = self._sparse(A)
        settings.presolve_enable = False
        settings.input_sparse_dropzeros = False
        if hasattr(settings, "chordal_decomposition_enable"):
            settings.chordal_decomposition_enable = False
        if hasattr(settings, "max_threads") and not threads_given:
            # one thread: Clarabel's automatic threading costs more than it gives on these
            # small programs (degree-4 classic benchmark: 17.2 -> 13.1 ms a solve on 2
            # cores, benchmarks/hierarchy.py), and Dask's thread workers need no more
            settings.max_threads = 1
        return clarabel.DefaultSolver(self._zero_P(), q, Acsc, b, cones, settings).solve()

    def _zero_P(self):
        """The zero quadratic term (nx x nx), made once (Clarabel copies its input)."""
        P = getattr(self, "_P", None)
        if P is None or P.shape != (self.nx, self.nx):
            P = self._P = sps.csc_matrix((self.nx, self.nx))
        return P

    #: sparsity patterns kept per engine (a value that cancels to exactly 0 at some data
    #: gives a second pattern: Example 4.1 alternates between two)
    PATTERNS_KEPT = 8

    def _sparse(self, A):
        """A (dense) as a CSC matrix on its exact sparsity pattern (the entries != 0).

        The patterns of a program's conic data recur from solve to solve (the zeros are
        structural: a variable absent from a block; and a value that cancels to exactly 0
        at some data), so each is kept with its index arrays and the matrix object, and
        only the values are filled in.  Either way the matrix handed to Clarabel is the
        one the mask A != 0 defines, entry for entry (Clarabel copies it when a solver is
        made)."""
        mask = A != 0
        key = (mask.shape, mask.tobytes())
        patterns = self.__dict__.setdefault("_patterns", {})
        hit = patterns.get(key)
        if hit is not None:
            rows, cols, Acsc = hit
            Acsc.data = A[rows, cols]
            return Acsc
        cols, rows = np.nonzero(mask.T)
        indptr = np.concatenate([[0], np.cumsum(mask.sum(axis=0))])
        Acsc = sps.csc_matrix((A[rows, cols], rows, indptr), shape=A.shape)
        if len(patterns) >= self.PATTERNS_KEPT:
            patterns.pop(next(iter(patterns)))
        patterns[key] = (rows, cols, Acsc)
        return Acsc

    def unpack(self, x):
        """The variables (name -> matrix) of the decision vector ``x``: each entry of x at
        its (i, j) and, for a symmetric variable, at (j, i), zeros elsewhere (one scatter
        into one buffer of which each matrix is a C-contiguous piece)."""
        if not hasattr(self, "_unpack_maps"):
            maps = []
            pos, src, pieces, off = [], [], [], 0
            for v in self.program.variables:
                base = self.offsets[v.name]
                coords = v.coordinates()
                ii = np.array([c[0] for c in coords], dtype=int)
                jj = np.array([c[1] for c in coords], dtype=int)
                idx = base + np.arange(len(coords))
                maps.append((v, idx, ii, jj))
                cols = v.shape[1]
                pos += [off + ii * cols + jj] + ([off + jj * cols + ii] if v.symmetric else [])
                src += [idx] + ([idx] if v.symmetric else [])
                pieces.append((v.name, off, off + v.shape[0] * cols, tuple(v.shape)))
                off += v.shape[0] * cols
            self._unpack_maps = maps
            self._unpack_flat = (off, np.concatenate(pos) if pos else np.zeros(0, int),
                                 np.concatenate(src) if src else np.zeros(0, int), pieces)
        size, pos, src, pieces = self._unpack_flat
        buf = np.zeros(size)
        buf[pos] = x[src]  # (a diagonal entry twice: the same value)
        return {name: buf[a:b].reshape(shape) for name, a, b, shape in pieces}
