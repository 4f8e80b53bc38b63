"""Delay-dependent stability by the LMIs (49) + (52) (Remark 3)."""

from __future__ import annotations

from dataclasses import replace

from .._errors import KrasovskiiError
from .._lmi.analysis import stability_program
from .._lmi.augmented import as_degree, augmented_system
from .._lmi.data import window_data
from .._lmi.segments import segment_data, signature_of
from .._lmi.split import SplitSolver, split_for
from .multi import MultiDelayPrograms
from .checks import check_delay, spectral_check
from .degree import check_program_size, search_degrees
from .hints import lmi_gap_hints
from .options import DEFAULT_MARGIN_TOL, DegreePolicy, ProofOptions, SolverOptions, unpack
from .results import AnalysisResult, Verdict
from .._lmi.solve import SolverStatus, Solver
from .._lmi.solve.cache import COMPILED
from .._model.system import DelaySystem

__all__ = ["StabilityTest", "analyze_stability", "DEFAULT_MARGIN_TOL"]


class StabilityTest:
    """The stability LMIs of one system, compiled once and solved for any delay r.

    Parameters
    ----------
    system : DelaySystem
        The open-loop system (inputs and outputs are ignored).
    solver : SolverOptions or str
        The solver, its settings, engine and margin tolerance
        (:class:`~krasovskii._tasks.options.SolverOptions`; a name: the defaults with that
        solver).
    engine, margin_tol, options : optional
        Override the fields ``engine``, ``margin_tol`` and ``settings`` of ``solver``.
        ``margin_tol`` is the relative margin tolerance: a result is feasible only when
        t* > margin_tol x s (and the certificate checks), s the scale of the program's data
        (the largest coefficient of its strict blocks, :meth:`Solution.margin_threshold
        <krasovskii._lmi.solve.Solution.margin_threshold>`; s >= 1 here, since S > 0 and
        U > 0 are blocks with unit coefficients).  A first-order solver (SCS) is held to
        its own tolerance when that is larger.  The threshold used is the result's
        ``margin_tol``.  Relative, because t* is in the units of the blocks: at clearly
        unstable delays Clarabel's t* reaches 1e-10..1.4e-9 (data scale 4..25, degrees
        0..20 of the classic benchmark), and multiplying every block by c multiplies t*
        and the threshold by c alike.
    degree : int
        The Legendre degree of the functional (0, the default, is the paper's (20)); the
        LMIs use the basis [m; 1 if absent; l_1 ... l_d] with zero kernel coefficients
        (:mod:`krasovskii._lmi.augmented`).  The feasible set grows with the degree.

    Examples
    --------
    >>> from krasovskii import read_system_file, example_path
    >>> test = StabilityTest(read_system_file(example_path("example_4_1")).system)
    >>> test(0.13).feasible, test(0.3).feasible
    (True, False)
    """

    def __init__(self, system: DelaySystem, *, solver=None, engine: str = None,
                 margin_tol: float = None, options=None, degree: int = 0):
        if not isinstance(system, DelaySystem):
            from .._errors import ValidationError
            raise ValidationError(f"system: expected a DelaySystem, got {type(system).__name__}")
        opts = SolverOptions.parse(solver)
        if engine is not None or margin_tol is not None or options is not None:
            opts = SolverOptions(opts.name, opts.settings if options is None else options,
                                 opts.engine if engine is None else engine,
                                 opts.margin_tol if margin_tol is None else margin_tol,
                                 opts.structure)
        self.system = system
        self.degree = as_degree(degree, allow_auto=False)
        self.multi = not system.single_delay
        if self.multi:  # several delays: one program per structure of the cut history
            self._multi = MultiDelayPrograms(system, self.degree, opts)
            self.program = self._multi.reference_program()
            self.solver = None
        else:
            lmi_system = augmented_system(system, self.degree)
            self.program = stability_program(lmi_system)
        # exact block structure of the data (decoupled parts, symmetries): one small
        # program per block, the same feasible set (krasovskii._lmi.structure)
        self.split = (split_for(system, lmi_system, opts.keywords)
                      if not self.multi and opts.structure == "auto" else None)
        check_program_size(self.program if self.split is None
                           else self.split.largest_program, self.degree)
        if not self.multi:
            self.solver = Solver(self.program, reuse=True, **opts.keywords)
        self.options = opts
        self.margin_tol = opts.margin_tol
        if self.split is not None:
            self._split_solver = SplitSolver(self.split, self.solver, self.margin_tol)
        self._args = {"solver": opts, "degree": self.degree}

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

    def lmi_data(self, r: float) -> dict:
        """The per-solve data of the LMIs at ``r`` (window data; for several delays the
        segment data of :mod:`krasovskii._lmi.segments`)."""
        if self.multi:
            return segment_data(self.system, r, degree=self.degree).as_dict()
        return window_data(self.system, r, degree=self.degree).as_dict()

    def program_for(self, data: dict):
        """The program that ``data`` (of :meth:`lmi_data`) are solved with."""
        if self.multi:
            return self._multi.program(signature_of(data, self.system.n))
        return self.program

    def __call__(self, r: float, *, data: dict = None) -> AnalysisResult:
        """The LMIs (49), (52) at ``r``; ``data``: the window data of ``r`` at this degree
        when the caller has them already (a sweep's certificate re-check)."""
        return self._solve(check_delay(r), data)

    def _solve(self, r: float, data: dict = None) -> AnalysisResult:
        """:meth:`__call__` at a delay already validated (:func:`analyze_stability`)."""
        try:
            if data is None:
                data = self.lmi_data(r)
        except (KeyboardInterrupt, SystemExit):
            raise
        except KrasovskiiError:
            raise
        except Exception as exc:  # ill-scaled data: a status, not a crash
            return self._unsolved(r, f"the LMI data at r = {r:g} could not be computed "
                                     f"({type(exc).__name__}: {exc})")
        if self.multi:
            program, solver = self._multi.solver(signature_of(data, self.system.n))
        else:
            program, solver = self.program, self.solver
        if self.split is not None:  # block by block, else whole (krasovskii._lmi.split)
            sol, blocks = self._split_solver.solve_blocks(data)
        else:  # solver trouble is a status (error), never a raise
            sol, blocks = solver.solve(data), ()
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
                f"{sol.min_check():.2e}); "
                + ("try an interior-point solver (CLARABEL)" if sol.solver != "CLARABEL"
                   else "the data may be too ill-conditioned for a float64 certificate "
                        "(rescale the state, or try a lower degree)"))
        else:
            verdict, msg = Verdict.INFEASIBLE, (
                f"no margin: t* <= tolerance ({_tolerance_words(sol, self.margin_tol)})")
        return AnalysisResult(verdict=verdict, feasible=verdict == Verdict.FEASIBLE,
                              certified=certified and verdict == Verdict.FEASIBLE,
                              margin=sol.margin, margin_tol=tol, r=r,
                              decision_variables=program.decision_variables,
                              solver=sol.solver, engine=sol.engine,
                              solve_time_s=sol.solve_time_s, wall_time_s=sol.wall_time_s,
                              checks=sol.checks, variables=sol.values, message=msg,
                              equations=program.equations if self.multi else "(49), (52)",
                              degree=self.degree, degrees_tried=(self.degree,),
                              solver_status=sol.solver_status, iterations=sol.iterations,
                              blocks=blocks)

    def _unsolved(self, r, message, sol=None):
        return AnalysisResult(verdict=Verdict.INCONCLUSIVE, feasible=False, certified=False,
                              margin=float("nan"), margin_tol=self.margin_tol, r=r,
                              decision_variables=self.decision_variables,
                              solver=self.options.name,
                              engine=self.solver.engine if self.solver is not None else "",
                              solve_time_s=float("nan"),
                              wall_time_s=sol.wall_time_s if sol is not None else float("nan"),
                              message=message, degree=self.degree, degrees_tried=(self.degree,))


def _tolerance_words(sol, rel_tol) -> str:
    """'1e-09 x data scale 41.1 = 4.11e-08' (or the solver's accuracy in place of 1e-09)."""
    rel = max(float(rel_tol), float(sol.accuracy))
    who = "" if rel == float(rel_tol) else f" ({sol.solver}'s accuracy)"
    return (f"{rel:.0e}{who} x data scale {sol.data_scale:.3g} = "
            f"{sol.margin_threshold(rel_tol):.3g}")


def analyze_stability(system, r: float = None, *, solver=None, degree=0, prove=False,
                      check: bool = True) -> AnalysisResult:
    """Decide the stability LMIs (49) + (52) of ``system`` at delay ``r``.

    Parameters
    ----------
    system : DelaySystem or Problem
        The system, or a :class:`~krasovskii._tasks.options.Problem` (a system file's
        ``.problem``: its exact literals serve ``prove``, its delay a missing ``r``).
    r : float, optional
        The delay r > 0 (validated here, once); default the problem's delay.
    solver : SolverOptions or str, optional
        The solver, its settings, engine and relative margin tolerance
        (:class:`~krasovskii._tasks.options.SolverOptions`; a name such as ``"SCS"``: the
        defaults with that solver).  An installed solver with the PSD cone (checked first:
        see :func:`~krasovskii._lmi.solve.check_solver`).
    degree : DegreePolicy, int or "auto"
        The Legendre degree of the functional (see :class:`StabilityTest` and
        :class:`~krasovskii._tasks.options.DegreePolicy`).  ``"auto"``: d = 0, 1, 2, ...
        until the certificate holds, up to the policy's ``max_degree`` or until its
        ``time_budget`` seconds are spent; the result reports the degree used and the
        degrees tried.  An LMI can only prove: at the cap the answer is "not certified
        up to degree d", never "unstable".
    prove : bool or ProofOptions
        Also give a proved verdict (``result.proof``, a
        :class:`~krasovskii._proofs.StabilityProof`): "proved stable" (the certificate
        re-checked in ball arithmetic on the exact model), "proved unstable" (a validated
        root with a positive real part; with ``degree="auto"`` it is looked for first and
        settles the question before any LMI of higher degree is tried) or "undecided".
        The exact model is the :class:`~krasovskii._tasks.options.ProofOptions`'
        ``literals``, else the problem's, else every float read as the decimal it spells.
    check : bool
        Also compute the spectral abscissa (the independent judge,
        :func:`~krasovskii._tasks.checks.spectral_check`).  A feasible LMI with a *known*
        non-negative abscissa (a verified root of a spectrum certified complete) would
        contradict the theorem: the verdict is then "inconclusive" and the message says
        so.  An unknown spectrum (NaN) is never a contradiction; the message says why it
        is unknown.

    Returns
    -------
    AnalysisResult
        ``feasible`` is True only when the margin t* > the margin tolerance and every
        block, rebuilt in float64 from the solver's variables, holds (its eigenvalues
        checked).
    """
    system, r, _, _, literals = unpack(system, r)
    opts = SolverOptions.parse(solver)
    policy = DegreePolicy.parse(degree)
    proof = ProofOptions.parse(prove, literals)
    return _analyze(system, r, opts, policy, proof, check)


def _analyze(system, r, opts: SolverOptions, policy: DegreePolicy, proof: ProofOptions,
             check: bool) -> AnalysisResult:
    """:func:`analyze_stability` on validated arguments and option objects."""
    early = None
    if proof.prove and policy.auto:  # a validated unstable root settles it at once
        from .._proofs import prove_instability
        early = prove_instability(system, r, literals=proof.literals)
    if early is not None:
        res = replace(compiled_test(system, 0, opts)._solve(r), degrees_tried=(0,),
                      proof=early)
    elif policy.auto:
        res = _auto_degree(system, r, policy, opts)
    else:
        res = compiled_test(system, policy.degree, opts)._solve(r)
    if proof.prove and early is None:
        from .._proofs import prove_stability
        res = replace(res, proof=prove_stability(system, res.r, res, literals=proof.literals))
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
    return replace(res, spectral_abscissa=spec.abscissa,
                   hints=res.hints + lmi_gap_hints(res.feasible, res.r, spec.abscissa))


def _auto_degree(system, r, policy: DegreePolicy, opts: SolverOptions):
    # the largest program must fit the documented limits before any work starts
    found = search_degrees(policy, system, lambda d: compiled_test(system, d, opts)._solve(r),
                           done=lambda res: res.feasible,
                           fit=lambda d: compiled_test(system, d, opts))
    tried, res = list(found.tried), found.best
    if found.found:  # wall time: every degree tried, not only the last
        return replace(res, degrees_tried=found.tried, wall_time_s=found.wall_time_s)
    note = (f"not certified up to degree {tried[-1]} (degrees tried {tried}"
            + (f"; time budget {policy.time_budget:g} s spent" if found.budget_spent else "")
            + "); the LMIs can only prove stability, this is not a proof of instability. "
            f"Last: {res.message}")
    return replace(res, degrees_tried=found.tried, message=note,
                   wall_time_s=found.wall_time_s)


def compiled_test(system: DelaySystem, degree: int,
                  opts: SolverOptions = None) -> StabilityTest:
    """The :class:`StabilityTest` of ``system`` at ``degree``, compiled once per process.

    :func:`analyze_stability` called in a loop (a delay at a time, or degree after degree)
    reuses the compiled program and its data-update path instead of recompiling.  The
    cache is the process's one :data:`~krasovskii._lmi.solve.cache.COMPILED`, shared by
    every thread (a :class:`StabilityTest` is thread-safe: its solver compiles one engine
    per thread), holding the system weakly; keyed by the degree and the
    :class:`~krasovskii._tasks.options.SolverOptions`.
    """
    opts = SolverOptions.parse(opts)
    return COMPILED.get((int(degree), opts),
                        lambda: StabilityTest(system, degree=degree, solver=opts),
                        owner=system)
