"""The LMI judge of the delay sweeps: the verdict of (49) + (52) at a delay, at a given
Legendre degree or the smallest one that certifies (``degree="auto"``), optionally
re-checking the last certificate before solving.  Used by :mod:`.sweep` and
:mod:`.certify`."""

from __future__ import annotations

import threading
import uuid
from typing import Optional

from .._lmi.solve.cache import COMPILED
from .._model.system import DelaySystem
from .degree import fit_largest, policy_degrees, search_degrees
from .options import DegreePolicy

__all__ = ["LMIJudge"]

#: the screen of a certificate's re-check: a block whose smallest eigenvalue, from the
#: direct engine's affine form, is below the threshold by this times the size of the
#: sum forming it (>= 1e6 times its rounding) fails the builder's check as well
_SCREEN_GAP = 1e-8


#: compiled stability tests of this process (the one cache), by judge token (and degree
#: for "auto"): a judge pickled to a worker compiles its program once per worker
#: process, not once per point
_COMPILED = COMPILED


class LMIJudge:
    """Verdict of the LMIs (49) + (52): stable iff feasible and certified.

    ``degree``: the Legendre degree of the functional (see
    :class:`~krasovskii._tasks.stability.StabilityTest`), or ``"auto"``: certified at the
    smallest degree 0, 1, ... ``max_degree`` that holds (the feasible sets are nested, so
    this is "certified at ``max_degree``", reached as cheaply as possible).

    Thread-safe: one :class:`~krasovskii._tasks.stability.StabilityTest` per degree shared
    by every thread, whose solver compiles one engine per thread.  Cheap to pickle: the
    compiled tests are dropped (``__getstate__``); in a worker process the copies of one
    judge share the compiled tests (a per-process cache keyed by the judge's token and
    the degree), so each program compiles once per worker.

    ``reuse`` (default False; serial sweeps of the command line turn it on): before
    solving at r, the last certificate found is re-checked with the data at r (every
    block rebuilt in float64 and its eigenvalues checked, as after a solve); if it holds
    with the margin it is a certificate at r and no SDP is solved.  Neighbouring points of
    a sweep share most certificates, so only the points near a boundary and the
    uncertified ones cost a solve.  Sound either way (a verdict "stable" always rests on a
    certificate checked at that very r), but the value returned is then the re-checked
    smallest eigenvalue rather than t*, and it depends on the order of the calls: leave it
    off where several threads or processes must give the serial answer bit for bit.

    The value returned beside the verdict is t*, or NaN when the LMIs could not be decided
    (solver trouble, a failed float64 re-check): unknown, read as not stable.

    Parameters
    ----------
    system : DelaySystem
        The system judged (a closed loop: apply ``closed_loop`` first).
    solver : str
        The SDP solver (checked at construction).
    engine : str
        The solve engine (``"auto"``: the direct engine where it applies).
    margin_tol : float, optional
        The threshold t* must exceed (default: the program's own, relative to its data).
    degree : int or "auto"
        The Legendre degree of the functional.
    max_degree : int, optional
        The cap of ``degree="auto"`` (default the library's cap).
    reuse : bool
        Re-check the last certificate before solving (see above).

    Attributes
    ----------
    name : str
        ``"lmi"``.
    system : DelaySystem
    degree : int or "auto"
    max_degree : int
    reuse : bool
    """

    name = "lmi"

    def __init__(self, system: DelaySystem, *, solver: str = "CLARABEL", engine: str = "auto",
                 margin_tol: Optional[float] = None, degree=0, max_degree: int = None,
                 reuse: bool = False):
        from .._lmi.augmented import MAX_AUTO_DEGREE, as_degree
        from .._lmi.solve import check_solver
        self.system, self.solver_name, self.engine = system, check_solver(solver), engine
        self.margin_tol = margin_tol
        self.degree = as_degree(degree)
        self.max_degree = as_degree(MAX_AUTO_DEGREE if max_degree is None else max_degree,
                                    "max_degree", allow_auto=False)
        self.reuse = bool(reuse)
        self._policy = DegreePolicy(self.degree, self.max_degree)
        self._token = uuid.uuid4().hex
        self._tests = {}
        self._lock = threading.Lock()
        self._last = {}  # degree -> the variables of the last certificate (reuse)
        self._failed = {}  # degree -> the block whose re-check failed last (reuse)
        self._packed = {}  # degree -> (certificate, engine, its decision vector) (reuse)
        self._fits = {}  # degree -> (program, certificate, its variables fit) (reuse)
        self.reused = 0
        self.degrees_used = {}
        fit_largest(self._degrees(), self._compiled)  # before any solve

    def __getstate__(self):
        st = dict(self.__dict__)
        st["_tests"] = {}
        st["_last"] = {}
        st["_failed"] = {}
        st["_packed"] = {}
        st["_fits"] = {}
        st.pop("_lock", None)
        return st

    def __setstate__(self, st):
        self.__dict__.update(st)
        self._lock = threading.Lock()
        self._shared = True  # a copy: share the compiled tests of this process

    def _degrees(self):
        return policy_degrees(self._policy, self.system)

    def _search(self, attempt, done):
        """The one degree search over this judge's degrees (no time budget: a point)."""
        return search_degrees(self._policy, self.system, attempt, done=done)

    def _compiled(self, d=None):
        d = self._degrees()[0] if d is None else d
        test = self._tests.get(d)
        if test is not None:
            return test
        with self._lock:
            if self._tests.get(d) is None:
                from .stability import DEFAULT_MARGIN_TOL, StabilityTest

                def build():
                    return StabilityTest(self.system, solver=self.solver_name,
                                         engine=self.engine,
                                         margin_tol=self.margin_tol or DEFAULT_MARGIN_TOL,
                                         degree=d)
                if getattr(self, "_shared", False):
                    key = self._token if self.degree != "auto" else (self._token, d)
                    test = COMPILED.get(key, build)
                else:
                    test = build()
                self._tests[d] = test
            return self._tests[d]

    @property
    def _test(self):
        """The compiled test of the (first) degree, None before the first use."""
        return self._tests.get(self._degrees()[0])

    def info(self) -> dict:
        """What the sweep result reports about this judge (degree, program size)."""
        out = {"degree": self.degree,
               "decision_variables": self._compiled(self._degrees()[-1]).decision_variables}
        if self.reuse:
            out["certificates_reused"] = self.reused
        if self.degree == "auto":
            out["max_degree"] = self.max_degree
            out["degrees_used"] = {str(k): v for k, v in sorted(self.degrees_used.items())}
        return out

    def result(self, r: float):
        """The full :class:`~krasovskii._tasks.results.AnalysisResult` at ``r`` (of the
        smallest degree that certifies, for ``degree="auto"``; of the last one tried
        when none does)."""
        return self._search(lambda d: self._compiled(d)(r), lambda res: res.feasible).best

    def _reused(self, d, r):
        """The last certificate of degree ``d`` re-checked at ``r``: ``(margin or None,
        the window data of r)`` — the data are handed on to the solve when it fails."""
        values = self._last.get(d)
        if values is None:
            return None, None
        import numpy as np

        from .._lmi.blocks import NUMPY
        from .._lmi.solve.certificate import block_check
        test = self._compiled(d)
        data = test.lmi_data(r)
        program = test.program_for(data)
        fits = self._fits.get(d)
        if fits is None or fits[0] is not program or fits[1] is not values:
            # (whether the certificate has the program's variables: once per pair)
            ok = {v.name for v in program.variables} == set(values) and all(
                tuple(v.shape) == tuple(values[v.name].shape) for v in program.variables)
            fits = self._fits[d] = (program, values, ok)
        if not fits[2]:
            return None, data  # another structure of the cut history (several delays)
        # the blocks of check_certificate one at a time, the one that failed last first:
        # the first block without the margin settles "not reused" (most re-checks of a
        # sweep fail), the smallest margin over all of them is the value when it holds
        dd = {**program.constant_data, **data}
        blocks = list(program.blocks)
        first = self._failed.get(d, 0)
        order = [first] + [i for i in range(len(blocks)) if i != first] \
            if first < len(blocks) else range(len(blocks))
        # a screen first: the block from the direct engine's table (a contraction, no
        # builder call); far below the threshold -- by a million times the rounding of
        # either way of forming it -- the builder's block fails too, and is not built
        engine = getattr(test.solver, "direct_engine", None) if test.solver is not None \
            else None
        x = None
        if engine is not None:  # (the certificate packed once)
            hit = self._packed.get(d)
            if hit is None or hit[0] is not values or hit[1] is not engine:
                hit = self._packed[d] = (values, engine, engine.pack(values))
            x = hit[2]
        margin = np.inf
        for i in order:
            blk = blocks[i]
            if engine is not None and i == first:
                got = engine.affine_check(i, x, data)
                if got is not None and got[0] + _SCREEN_GAP * got[1] <= test.margin_tol:
                    return None, data
            chk = block_check(blk, np.asarray(blk.builder(values, dd, NUMPY), dtype=float),
                              1e-10)
            if not chk.min_eigenvalue > test.margin_tol:
                self._failed[d] = i
                return None, data
            margin = min(margin, chk.min_eigenvalue)
        return margin, data

    def __call__(self, r: float):
        from .results import Verdict

        def attempt(d):  # (margin of a re-checked certificate or None, the result)
            data = None
            if self.reuse:
                margin, data = self._reused(d, r)
                if margin is not None:
                    self.reused += 1
                    self.degrees_used[d] = self.degrees_used.get(d, 0) + 1
                    return margin, None
            res = self._compiled(d)(r, data=data)
            if res.feasible:
                if self.reuse:
                    self._last[d] = res.variables
                self.degrees_used[d] = self.degrees_used.get(d, 0) + 1
            return None, res

        margin, res = self._search(attempt, lambda got: got[0] is not None
                                   or got[1].feasible).best
        if margin is not None:
            return True, float(margin)
        if res.verdict == Verdict.INCONCLUSIVE:
            return False, float("nan")
        return bool(res.feasible), float(res.margin)

    def explain(self, r: float) -> str:
        """Why the verdict at ``r`` is what it is (the result's message)."""
        return self.result(r).message
