"""Delay-dependent stability by the LMIs (49) + (52) (Remark 3)."""

from __future__ import annotations

import threading
import time
import weakref
from dataclasses import replace

from ..errors import KrasovskiiError
from ..lmi.analysis import stability_program
from ..lmi.augmented import MAX_AUTO_DEGREE, as_degree, augmented_system
from ..lmi.data import window_data
from .checks import check_delay, spectral_check
from .degree import auto_degrees, check_program_size
from .results import AnalysisResult, Verdict
from ..lmi.solve import DEFAULT_SOLVER, MARGIN_REL_TOL, SolverStatus, Solver
from ..model.system import DelaySystem
from .._validate import as_positive

__all__ = ["StabilityTest", "analyze_stability", "DEFAULT_MARGIN_TOL"]

DEFAULT_MARGIN_TOL = MARGIN_REL_TOL  # relative: t* > 1e-9 x the data scale (see StabilityTest)


class StabilityTest:
    """The stability LMIs of one system, compiled once and solved for any delay r.

    Parameters
    ----------
    system : DelaySystem
        The open-loop system (inputs and outputs are ignored).
    solver : str
        SDP solver name (default Clarabel).
    engine : {"auto", "direct", "cvxpy"}
        See :class:`~krasovskii.solve.Solver`.
    margin_tol : float
        The relative margin tolerance: a result is feasible only when
        t* > margin_tol x s (and the certificate checks), s the scale of the program's data
        (the largest coefficient of its strict blocks, :meth:`Solution.margin_threshold
        <krasovskii.lmi.solve.Solution.margin_threshold>`; s >= 1 here, since S > 0 and
        U > 0 are blocks with unit coefficients).  A first-order solver (SCS) is held to
        its own tolerance when that is larger.  The threshold used is the result's
        ``margin_tol``.  Relative, because t* is in the units of the blocks: at clearly
        unstable delays Clarabel's t* reaches 1e-10..1.4e-9 (data scale 4..25, degrees
        0..20 of the classic benchmark), and multiplying every block by c multiplies t*
        and the threshold by c alike.
    degree : int
        The Legendre degree of the functional (0, the default, is the paper's (20)); the
        LMIs use the basis [m; 1 if absent; l_1 ... l_d] with zero kernel coefficients
        (:mod:`krasovskii.lmi.augmented`).  The feasible set grows with the degree.

    Examples
    --------
    >>> from krasovskii import read_system_file, example_path
    >>> test = StabilityTest(read_system_file(example_path("example_4_1")).system)
    >>> test(0.13).feasible, test(0.3).feasible
    (True, False)
    """

    def __init__(self, system: DelaySystem, *, solver: str = DEFAULT_SOLVER,
                 engine: str = "auto", margin_tol: float = DEFAULT_MARGIN_TOL, options=None,
                 degree: int = 0):
        if not isinstance(system, DelaySystem):
            from ..errors import ValidationError
            raise ValidationError(f"system: expected a DelaySystem, got {type(system).__name__}")
        self.system = system
        self.degree = as_degree(degree, allow_auto=False)
        self.program = stability_program(augmented_system(system, self.degree))
        check_program_size(self.program, self.degree)
        self.solver = Solver(self.program, solver=solver, engine=engine, options=options,
                             reuse=True)
        self.margin_tol = as_positive(margin_tol, "margin_tol")
        self._args = {"solver": self.solver.solver, "engine": engine, "margin_tol": margin_tol,
                      "options": options, "degree": self.degree}

    # Thread-safe: the only state is the Solver, whose compiled engines are per thread.
    # Pickled as its system and arguments (the program's builders are closures): the copy
    # rebuilds the program once and compiles on its first solve.
    def __getstate__(self):
        return {"system": self.system, "args": self._args}

    def __setstate__(self, st):
        self.__init__(st["system"], **st["args"])

    @property
    def decision_variables(self) -> int:
        return self.program.decision_variables

    def __call__(self, r: float, *, data: dict = None) -> AnalysisResult:
        """The LMIs (49), (52) at ``r``; ``data``: the window data of ``r`` at this degree
        when the caller has them already (a sweep's certificate re-check)."""
        r = check_delay(r)
        try:
            if data is None:
                data = window_data(self.system, r, degree=self.degree).as_dict()
        except (KeyboardInterrupt, SystemExit):
            raise
        except KrasovskiiError:
            raise
        except Exception as exc:  # ill-scaled data: a status, not a crash
            return self._unsolved(r, f"the LMI data at r = {r:g} could not be computed "
                                     f"({type(exc).__name__}: {exc})")
        sol = self.solver.solve(data)  # solver trouble is a status (error), never a raise
        if sol.status == SolverStatus.ERROR and not sol.checks:
            return self._unsolved(r, f"solver status error ({sol.message})", sol)
        certified = sol.certified
        tol = sol.margin_threshold(self.margin_tol)  # relative to the data (see margin_tol)
        if sol.status not in (SolverStatus.SOLVED, SolverStatus.INACCURATE):
            verdict, msg = Verdict.INCONCLUSIVE, f"solver status {sol.status.value} ({sol.message})"
        elif sol.margin > tol and certified:
            verdict, msg = Verdict.FEASIBLE, "t* > tolerance and every block re-checked in float64"
        elif sol.margin > tol:
            verdict, msg = Verdict.INCONCLUSIVE, (
                f"t* > tolerance but the float64 re-check failed (smallest margin "
                f"{sol.min_check():.2e}); try an interior-point solver (CLARABEL)")
        else:
            verdict, msg = Verdict.INFEASIBLE, (
                f"no margin: t* <= tolerance ({_tolerance_words(sol, self.margin_tol)})")
        return AnalysisResult(verdict=verdict, feasible=verdict == Verdict.FEASIBLE,
                              certified=certified and verdict == Verdict.FEASIBLE,
                              margin=sol.margin, margin_tol=tol, r=r,
                              decision_variables=self.decision_variables,
                              solver=sol.solver, engine=sol.engine,
                              solve_time_s=sol.solve_time_s, wall_time_s=sol.wall_time_s,
                              checks=sol.checks, variables=sol.values, message=msg,
                              degree=self.degree, degrees_tried=(self.degree,))

    def _unsolved(self, r, message, sol=None):
        return AnalysisResult(verdict=Verdict.INCONCLUSIVE, feasible=False, certified=False,
                              margin=float("nan"), margin_tol=self.margin_tol, r=r,
                              decision_variables=self.decision_variables,
                              solver=self.solver.solver, engine=self.solver.engine,
                              solve_time_s=float("nan"),
                              wall_time_s=sol.wall_time_s if sol is not None else float("nan"),
                              message=message, degree=self.degree, degrees_tried=(self.degree,))


def _tolerance_words(sol, rel_tol) -> str:
    """'1e-09 x data scale 41.1 = 4.11e-08' (or the solver's accuracy in place of 1e-09)."""
    rel = max(float(rel_tol), float(sol.accuracy))
    who = "" if rel == float(rel_tol) else f" ({sol.solver}'s accuracy)"
    return (f"{rel:.0e}{who} x data scale {sol.data_scale:.3g} = "
            f"{sol.margin_threshold(rel_tol):.3g}")


def analyze_stability(system: DelaySystem, r: float, *, solver: str = DEFAULT_SOLVER,
                      engine: str = "auto", margin_tol: float = DEFAULT_MARGIN_TOL,
                      options=None, check: bool = True, degree=0,
                      max_degree: int = MAX_AUTO_DEGREE,
                      time_budget: float = None, prove: bool = False,
                      literals=None) -> AnalysisResult:
    """Decide the stability LMIs (49) + (52) of ``system`` at delay ``r``.

    Parameters
    ----------
    solver : str
        An installed solver with the PSD cone (checked first: see
        :func:`~krasovskii.lmi.solve.check_solver`).
    check : bool
        Also compute the spectral abscissa (the independent judge,
        :func:`~krasovskii.tasks.checks.spectral_check`).  A feasible LMI with a *known*
        non-negative abscissa (a verified root of a spectrum certified complete) would
        contradict the theorem: the verdict is then "inconclusive" and the message says
        so.  An unknown spectrum (NaN) is never a contradiction; the message says why it
        is unknown.
    degree : int or "auto"
        The Legendre degree of the functional (see :class:`StabilityTest`).  ``"auto"``:
        d = 0, 1, 2, ... until the certificate holds, up to ``max_degree`` or until
        ``time_budget`` seconds are spent; the result reports the degree used and the
        degrees tried.  An LMI can only prove: at the cap the answer is "not certified
        up to degree d", never "unstable".
    prove : bool
        Also give a proved verdict (``result.proof``, a
        :class:`~krasovskii.proofs.StabilityProof`): "proved stable" (the certificate
        re-checked in ball arithmetic on the exact model), "proved unstable" (a validated
        root with a positive real part; with ``degree="auto"`` it is looked for first and
        settles the question before any LMI of higher degree is tried) or "undecided".
    literals : dict or ExactSystem, optional
        The exact model for ``prove``: a system file's ``SystemFile.literals`` (by
        default every float is read as the decimal it spells).

    Returns
    -------
    AnalysisResult
        ``feasible`` is True only when the margin t* > ``margin_tol`` and every block,
        rebuilt in float64 from the solver's variables, holds (its eigenvalues checked).
    """
    kw = dict(solver=solver, engine=engine, margin_tol=margin_tol, options=options)
    degree = as_degree(degree)
    early = None
    if prove and degree == "auto":  # a validated unstable root settles it at once
        from ..proofs import prove_instability
        early = prove_instability(system, r, literals=literals)
    if early is not None:
        res = replace(compiled_test(system, 0, **kw)(r), degrees_tried=(0,), proof=early)
    elif degree == "auto":
        res = _auto_degree(system, r, as_degree(max_degree, "max_degree", allow_auto=False),
                           time_budget, kw)
    else:
        res = compiled_test(system, degree, **kw)(r)
    if prove and early is None:
        from ..proofs import prove_stability
        res = replace(res, proof=prove_stability(system, res.r, res, literals=literals))
    if not check:
        return res
    spec = spectral_check(system, res.r)
    if res.feasible and spec.unstable:
        # a real contradiction: a complete spectrum with a verified root Re s >= 0 against
        # a float64-checked certificate
        return replace(res, verdict=Verdict.INCONCLUSIVE, feasible=False, certified=False,
                       spectral_abscissa=spec.abscissa,
                       message="LMIs certified but the spectral abscissa is >= 0 (a verified "
                               "root of a complete spectrum): contradiction, please report")
    if not spec.known:
        return replace(res, spectral_abscissa=spec.abscissa,
                       message=f"{res.message}; {spec.describe()}")
    return replace(res, spectral_abscissa=spec.abscissa)


def _auto_degree(system, r, max_degree, time_budget, kw):
    r = check_delay(r)
    degrees = auto_degrees(system, max_degree)
    # the largest program must fit the documented limits before any work starts
    compiled_test(system, degrees[-1], **kw)
    t0 = time.perf_counter()
    tried, res = [], None
    for d in degrees:
        res = compiled_test(system, d, **kw)(r)
        tried.append(d)
        if res.feasible:  # wall time: every degree tried, not only the last
            return replace(res, degrees_tried=tuple(tried),
                           wall_time_s=time.perf_counter() - t0)
        if time_budget is not None and time.perf_counter() - t0 > time_budget:
            break
    note = (f"not certified up to degree {tried[-1]} (degrees tried {tried}"
            + ("" if tried[-1] == degrees[-1] else f"; time budget {time_budget:g} s spent")
            + "); the LMIs can only prove stability, this is not a proof of instability. "
            f"Last: {res.message}")
    return replace(res, degrees_tried=tuple(tried), message=note,
                   wall_time_s=time.perf_counter() - t0)


_COMPILED = threading.local()


def compiled_test(system: DelaySystem, degree: int, **kw) -> StabilityTest:
    """The :class:`StabilityTest` of ``system`` at ``degree``, compiled once per thread.

    :func:`analyze_stability` called in a loop (a delay at a time, or degree after degree)
    reuses the compiled program and its data-update path instead of recompiling.  The
    cache is local to the calling thread (a compiled solver is not shared between
    threads) and holds the system weakly; options that are not hashable bypass it.
    """
    try:
        key = (int(degree), tuple(sorted(kw.items(), key=lambda kv: kv[0])))
        hash(key)
    except TypeError:
        return StabilityTest(system, degree=degree, **kw)
    cache = getattr(_COMPILED, "tests", None)
    if cache is None:
        cache = _COMPILED.tests = weakref.WeakKeyDictionary()
    per_system = cache.setdefault(system, {})
    test = per_system.get(key)
    if test is None:
        if len(per_system) > 16:
            per_system.clear()
        test = per_system[key] = StabilityTest(system, degree=degree, **kw)
    return test
