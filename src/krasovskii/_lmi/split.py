"""The stability LMIs solved block by block, when the data split (exactly).

Used by the stability test (:class:`~krasovskii._tasks.stability.StabilityTest`) and by
the interval proofs (their program of (49), (52) at several delays with one certificate,
:func:`~krasovskii._proofs.interval.multi_delay_program`): any program whose variables
are those of (20) and whose blocks are (49) and (52) at given data.

:mod:`krasovskii._lmi.structure` finds a real T making A1, A2 and every n x n block of A3
block diagonal at once; the LMIs (49), (52) of the whole system then hold iff those of
every block hold (proved there).  :class:`BlockSplit` solves one small program per block,
assembles the certificate of the whole system from theirs, scales it to the whole
program's normalisation and re-checks *every block of the whole program* in float64 on
the original data, as after any solve.  Only that re-check certifies; when it fails (an
ill-conditioned T) the caller solves the whole program instead.  A block whose program
is not feasible settles the answer: the whole program is not feasible either.
"""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np

from .analysis import stability_program
from .blocks import NUMPY
from .solve import Solution, Solver, SolverStatus
from .solve.certificate import check_certificate
from .structure import assemble_certificate, block_data, find_blocks

__all__ = ["BlockSplit", "SplitSolver", "split_for"]

#: states below which a split is not worth its assembly (one small program is fast)
MIN_STATES = 3


def split_for(system, lmi_system, keywords: dict, program=stability_program):
    """A :class:`BlockSplit` of the single-delay ``system`` (``lmi_system``: its augmented
    form at the degree, whose basis the programs use; ``keywords``: the
    :class:`~krasovskii._lmi.solve.Solver` keywords; ``program``: the program of a system,
    called on each block), or None when the data do not split (or the system is too small
    to gain from it)."""
    n = system.n
    if n < MIN_STATES:
        return None
    rho_user = system.rho
    mats = [system.A1, system.A2] + [system.A3[:, k * n:(k + 1) * n] for k in range(rho_user)]
    sb = find_blocks(mats)
    if sb is None:
        return None
    return BlockSplit(sb, lmi_system, keywords, program)


class BlockSplit:
    """One stability program per diagonal block of a :class:`~krasovskii._lmi.structure.
    StateBlocks` (thread-safe: the Solvers are)."""

    def __init__(self, sb, lmi_system, keywords, program=stability_program):
        self.sb = sb
        self.rho = lmi_system.rho
        self.parts = []
        for i in range(len(sb.blocks)):
            sub = SimpleNamespace(n=len(sb.blocks[i]), rho=self.rho,
                                  A1=sb.block_matrix(lmi_system.A1, i),
                                  A2=sb.block_matrix(lmi_system.A2, i))
            prog = program(sub)
            self.parts.append((prog, Solver(prog, reuse=True, **keywords)))

    @property
    def sizes(self) -> tuple:
        return self.sb.sizes

    @property
    def largest_program(self):
        return max((p for p, _ in self.parts), key=lambda p: p.decision_variables)

    def solve(self, program, data: dict, margin_tol: float) -> Solution:
        """The whole ``program`` at ``data`` answered from its blocks' programs."""
        t0 = time.perf_counter()
        sols = []
        for i, (prog, solver) in enumerate(self.parts):
            sol = solver.solve(block_data(data, self.sb, i, self.rho))
            sols.append(sol)
            ok = (sol.status in (SolverStatus.SOLVED, SolverStatus.INACCURATE)
                  and sol.margin > sol.margin_threshold(margin_tol) and sol.certified)
            if not ok:  # this block decides: the whole program is not feasible either
                return Solution(**{**sol.__dict__, "values": {},
                                   "message": f"{sol.message} (block {i + 1} of "
                                              f"{len(self.parts)}, states "
                                              f"{len(self.sb.blocks[i])}, decides)",
                                   "wall_time_s": time.perf_counter() - t0,
                                   "solve_time_s": sum(s.solve_time_s for s in sols),
                                   "iterations": _iterations(sols)})
        values = assemble_certificate([s.values for s in sols], self.sb, self.rho)
        dd = {**program.constant_data, **data}
        nu = float(program.normalization(values, dd, NUMPY))
        if np.isfinite(nu) and nu > 0:
            values = {k: v / nu for k, v in values.items()}
        checks = check_certificate(program, values, data)
        margin = min(c.min_eigenvalue for c in checks)
        status = (SolverStatus.INACCURATE if any(s.status == SolverStatus.INACCURATE
                                                 for s in sols) else SolverStatus.SOLVED)
        first = sols[0]
        return Solution(status=status, values=values, objective=-margin, margin=margin,
                        solver=first.solver, engine=first.engine,
                        solve_time_s=sum(s.solve_time_s for s in sols),
                        wall_time_s=time.perf_counter() - t0,
                        message=f"{first.message} (as {len(sols)} blocks of "
                                f"{', '.join(map(str, self.sizes))} states)",
                        checks=checks, data_scale=max(s.data_scale for s in sols),
                        accuracy=max(s.accuracy for s in sols),
                        solver_status=first.solver_status, iterations=_iterations(sols))


def _iterations(sols):
    its = [s.iterations for s in sols]
    return None if any(i is None for i in its) else int(sum(its))


class SplitSolver:
    """The ``solve(data)`` of a :class:`~krasovskii._lmi.solve.Solver` for the whole
    program, answered from the blocks when the assembled certificate re-checks (and by
    the whole program when it does not); a block that is not feasible answers for the
    whole (exact).  ``margin_tol``: the relative margin tolerance the caller holds t* to.
    """

    def __init__(self, split: BlockSplit, whole: Solver, margin_tol: float):
        self.split, self.whole, self.margin_tol = split, whole, float(margin_tol)

    @property
    def program(self):
        return self.whole.program

    def solve(self, data: dict) -> Solution:
        return self.solve_blocks(data)[0]

    def solve_blocks(self, data: dict):
        """(the Solution, the block sizes it was solved as; () when solved whole)."""
        sol = self.split.solve(self.whole.program, data, self.margin_tol)
        if sol.values and not (sol.certified and
                               sol.margin > sol.margin_threshold(self.margin_tol)):
            return self.whole.solve(data), ()  # the assembled certificate did not re-check
        return sol, self.split.sizes
