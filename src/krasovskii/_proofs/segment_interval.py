"""Stability proved for every delay of an interval, for several delays and kernel segments.

The method of :mod:`.interval` carried over to the functional with one block per segment
of the history (:mod:`krasovskii._lmi.multi_delay`).  Over a piece [lo, hi] of delays the
history keeps its structure (no two delays or window edges cross: checked exactly, the
cut points are affine functions of r); each segment's basis is then fixed in absolute
time, u(tau) = f_c(tau - top(c)) with f_c the solver's basis at the centre c, and every
r-dependent datum of the LMIs is a function of the segment's edges, affine in r:

    f(top(r)), f(bottom(r)), F(r) = (int_{bottom(r)}^{top(r)} u u^T)^{-1}, L(r), r;

one certificate is solved for the data at both ends and the centre of the piece at once
(:func:`several_node_program`, these data in floats in the centre's basis,
:func:`node_data`), and proved in ball arithmetic with those data as first-order Taylor
models in r over the whole piece (:func:`~.window.rigorous_window` with the edges'
slopes), exactly as for one delay.  A piece across which two cut points cross is not
proved (the structure, and so the program, changes there).
"""

from __future__ import annotations

import numpy as np

from .certificate import ProofContext, prove_program
from .pieces import piece_certificate, record_piece_proof
from .exact import NotProvable
from .segments import SegmentWindows, exact_terms

__all__ = ["SeveralDelayPieces", "several_node_program", "node_data"]

#: the delays of a piece [lo, hi] at which one certificate is solved for (ends and centre)
NODES = (0.0, 0.5, 1.0)
#: a certificate goes to the ball check only above this margin, relative to the data
MARGIN_REL_TOL = 1e-9


def _node_keys(S: int) -> tuple:
    """The data that change with r within one structure of the history."""
    keys = ["r"]
    for i in range(1, S + 1):
        keys += [f"M0_{i}", f"Mr_{i}", f"Fk_{i}", f"L_{i}"]
    return tuple(keys)


def several_node_program(system, sig, count: int = len(NODES)):
    """(49) and (52) per segment at ``count`` delays at once, one set of variables: the
    several-delay counterpart of :func:`~.interval.multi_delay_program`.

    The r-dependent data of delay i (``r, M0_j, Mr_j, Fk_j, L_j``) carry the suffix
    ``@i``; the others (N_j, the kernel coefficients, the matrices at each cut) are the
    same at every delay of the piece.  The normalisation is that of the centre.
    """
    from .._lmi.multi_delay import (derivative_block, functional_block,
                                    multi_regular_cost, multi_stability_program)
    from .._lmi.program import Block, LMIProgram, variable
    base = multi_stability_program(system, sig)
    S = int(sig[0])
    keys = _node_keys(S)

    def at(i, builder):
        def build(v, d, xp):
            return builder(v, {**d, **{k: d[f"{k}@{i}"] for k in keys}}, xp)
        return build

    blocks = []
    for j in range(1, S + 1):
        blocks += [Block(f"S_{j}", variable(f"S_{j}"), +1, True, "(49)", static=True),
                   Block(f"U_{j}", variable(f"U_{j}"), +1, True, "(49)", static=True)]
    for i in range(count):
        blocks += [Block(f"functional@{i}", at(i, functional_block), +1, True, "(49)"),
                   Block(f"derivative@{i}", at(i, derivative_block), -1, True, "(52)")]
    others = tuple(k for k in base.parameters if k not in keys)
    return LMIProgram(name="stability at several delays (several delays)",
                      variables=base.variables, blocks=tuple(blocks), objective="margin",
                      normalization=at(count // 2, multi_regular_cost),
                      constant_data=dict(base.constant_data), equations=base.equations,
                      parameters=tuple(f"{k}@{i}" for i in range(count) for k in keys) + others,
                      objective_depends_on_data=True)


def _van_loan(N, f0, L):
    """Gram matrix int_{-L}^0 e^{N s} f0 f0^T e^{N^T s} ds and e^{-N L} f0 (floats)."""
    from scipy.linalg import expm
    rho = N.shape[0]
    blk = np.zeros((2 * rho, 2 * rho))
    blk[:rho, :rho] = N
    blk[:rho, rho:] = np.outer(f0, f0)
    blk[rho:, rho:] = -N.T
    E = expm(blk * L)
    E12, E22 = E[:rho, rho:], E[rho:, rho:]
    return E22.T @ E12, E22.T @ f0


def node_data(sd, slopes, n: int, r: float) -> dict:
    """The per-solve data of the segment data ``sd`` (solved at its delay c) carried to
    the delay ``r`` in the same bases (float; F then only close to I).

    ``slopes`` are the (top, bottom) slopes in r of each segment's edges: the segment at r
    is [bottom(c) + ab (r - c), top(c) + at (r - c)] and its basis u(tau) = f_c(tau - top(c))."""
    h = float(r) - float(sd.r)
    out = dict(sd.as_dict())
    out["r"] = float(r)
    I = np.eye(n)
    kron = (lambda X: np.asarray(X, float)) if n == 1 else (lambda X: np.kron(X, I))  # noqa: E731
    from scipy.linalg import expm
    for i, (seg, (at, ab)) in enumerate(zip(sd.segments, slopes), start=1):
        N = np.asarray(seg.Mhat, float)[::n, ::n]
        f0 = np.asarray(seg.M0, float)[::n, 0]
        L = seg.length + (at - ab) * h
        top = expm(N * (at * h)) @ f0
        G, bot = _van_loan(N, top, L)
        F = np.linalg.inv(G)
        F = 0.5 * (F + F.T)
        out[f"M0_{i}"] = kron(top.reshape(-1, 1))
        out[f"Mr_{i}"] = kron(bot.reshape(-1, 1))
        out[f"Fk_{i}"] = kron(F)
        out[f"L_{i}"] = float(L)
    return out


class SeveralDelayPieces:
    """The pieces of :func:`~.interval.prove_interval` for a system with several delays.

    Parameters
    ----------
    system : DelaySystem
    exact : ExactSystem
        Its exact model.
    degree : int
    solver : str
        The SDP solver of the certificates.
    precision : int
        Working precision of the balls, in bits.

    Notes
    -----
    One compiled program per structure (signature) of the history, reused over every
    piece and window of that structure.
    """

    def __init__(self, system, exact, degree: int, solver: str, precision: int):
        self.system, self.exact = system, exact
        self.degree, self.solver_name, self.precision = int(degree), solver, int(precision)
        self.ctx = ProofContext(exact)
        self._solvers = {}
        self._terms = exact_terms(system, exact)

    def _solver(self, sig):
        from .._lmi.multi_delay import multi_stability_program
        from .._lmi.solve import Solver
        sig = (int(sig[0]), tuple(int(x) for x in sig[1]))
        if sig not in self._solvers:
            self._solvers[sig] = (Solver(several_node_program(self.system, sig),
                                         solver=self.solver_name, reuse=True),
                                  multi_stability_program(self.system, sig))
        return self._solvers[sig]

    def crossings(self, a: float, b: float) -> list:
        """The delays strictly inside (a, b) where two delays or window edges of the exact
        model coincide or one reaches 0 (the structure of the history changes there),
        as floats, sorted."""
        disc, dist = self._terms
        funs = {(-h[0], -h[1]) for h, _, _ in disc} | {t[0] for t in dist} | {t[1] for t in dist}
        funs = sorted(funs | {(0, 0)})
        out = set()
        for i, (s1, o1) in enumerate(funs):
            for s2, o2 in funs[i + 1:]:
                if s1 != s2:
                    x = (o2 - o1) / (s1 - s2)
                    if a < x < b:
                        out.add(float(x))
        return sorted(out)

    def _slopes(self, sd, lo, hi):
        """(top, bottom) slopes in r of each segment's edges over [lo, hi] (floats), after
        the exact check that the history keeps its structure there (raises NotProvable)."""
        from fractions import Fraction
        from .segments import exact_cuts
        disc, dist = self._terms
        lo_q, hi_q = Fraction(float(lo)), Fraction(float(hi))
        _, funs = exact_cuts(disc, dist, (lo_q + hi_q) / 2, sd, (lo_q, hi_q))
        tops = [Fraction(0)] + [f[0] for f in funs[:-1]]
        return [(float(t), float(f[0])) for t, f in zip(tops, funs)]

    def attempt(self, lo: float, hi: float, state: dict) -> bool:
        """Solve one certificate for the ends and the centre of [lo, hi] and prove it on the
        whole piece; ``state`` collects the solves, the smallest pivot, the precision and
        the reasons of failures (as :func:`~.interval.prove_interval` does)."""
        from .._errors import KrasovskiiError
        from .._lmi.segments import segment_data
        c = 0.5 * (lo + hi)
        try:
            sd = segment_data(self.system, c, degree=self.degree)
            slopes = self._slopes(sd, lo, hi)
        except NotProvable:
            state["reasons"].add("delays or window edges cross inside a piece")
            return False
        except KrasovskiiError:
            state["reasons"].add("the segment data could not be computed")
            return False
        solver, point = self._solver(sd.signature())
        data = {}
        for i, t in enumerate(NODES):
            r_i = lo + t * (hi - lo)
            d_i = sd.as_dict() if t == 0.5 else node_data(sd, slopes, self.system.n, r_i)
            data.update({f"{k}@{i}": d_i[k] for k in _node_keys(sd.S)})
            if t == 0.5:
                data.update({k: v for k, v in d_i.items() if k not in _node_keys(sd.S)})
        sol = piece_certificate(solver, data, state, MARGIN_REL_TOL)
        if sol is None:
            return False
        names = {v.name for v in point.variables}
        values = {k: v for k, v in sol.values.items() if k in names}
        pr = prove_program(point, values, sd.as_dict(), self.ctx, (lo, hi),
                           SegmentWindows(self.system, sd), precision=self.precision)
        return record_piece_proof(state, pr)
