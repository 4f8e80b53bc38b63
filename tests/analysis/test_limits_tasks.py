"""Honest limits in the LMI and task layer (issue 12): refused solvers, nothing escapes
from a solve, SDP sizes checked before building, bounded sweeps, unknown is never stable,
tuning factors that can never work, and the unstable plant's "no finite gamma"."""

from __future__ import annotations

import math
import re
import tracemalloc

import numpy as np
import pytest
from scipy.integrate import quad

from krasovskii import limits
from krasovskii._errors import ValidationError
from krasovskii._interface import cli
from krasovskii._interface.files import example_path, read_system_file
from krasovskii._judges import spectrum as spectrum_pkg
from krasovskii._judges.spectrum import SpectrumResult
from krasovskii._lmi.analysis import stability_program
from krasovskii._lmi.data import window_data
from krasovskii._lmi.program import Block, LMIProgram, Var
from krasovskii._lmi.solve import (Solver, SolverStatus, check_solver, sdp_size,
                                  sdp_solvers)
from krasovskii._model.basis import KernelBasis
from krasovskii._model.system import DelaySystem
from krasovskii._tasks import checks
from krasovskii._tasks.dissipativity import analyze_dissipativity
from krasovskii._tasks.results import Verdict
from krasovskii._tasks.stability import StabilityTest, analyze_stability
from krasovskii._tasks.sweep import (LMIJudge, SpectralJudge, _bisect, make_judge,
                                    stability_intervals)
from krasovskii._tasks.options import TuningOptions
from krasovskii._tasks.synthesis import Designer, certified_gamma, synthesize
from krasovskii._tasks.tuning import kernel_integrals

EX41 = str(example_path("example_4_1"))


@pytest.fixture(scope="module")
def s41():
    return read_system_file(example_path("example_4_1")).system


@pytest.fixture(scope="module")
def s421():
    return read_system_file(example_path("example_4_2_1")).system


def _one_line(exc):
    text = str(exc)
    assert "\n" not in text and text.strip() == text and len(text) < 400
    return text


# ------------------------------------------------------------------ 1. refused solvers
TASKS = {
    "analyze_stability": lambda s, solver: analyze_stability(s, 0.13, solver=solver),
    "analyze_dissipativity": lambda s, solver: analyze_dissipativity(s, 0.13, solver=solver),
    "synthesize": lambda s, solver: synthesize(s, 0.13, solver=solver),
    "make_judge": lambda s, solver: make_judge(s, "lmi", solver=solver),
    "make_judge spectral": lambda s, solver: make_judge(s, "spectral", solver=solver),
    "LMIJudge": lambda s, solver: LMIJudge(s, solver=solver),
    "StabilityTest": lambda s, solver: StabilityTest(s, solver=solver),
    "Solver": lambda s, solver: Solver(stability_program(s), solver=solver),
}


@pytest.mark.parametrize("task", sorted(TASKS))
def test_a_non_string_solver_is_a_one_line_error(task, s421):
    with pytest.raises(ValidationError) as e:
        TASKS[task](s421, 3)
    assert _one_line(e.value) == ("solver: expected a solver name such as 'CLARABEL' or "
                                  "'SCS', got 3")


@pytest.mark.parametrize("task", sorted(TASKS))
@pytest.mark.parametrize("name", ["OSQP", "SCIPY", "HIGHS", "ECOS", "osqp"])
def test_a_solver_without_the_psd_cone_is_refused_up_front(task, name, s421, monkeypatch):
    calls = []
    monkeypatch.setattr(spectrum_pkg, "spectrum", lambda *a, **k: calls.append(a))
    with pytest.raises(ValidationError) as e:
        TASKS[task](s421, name)
    msg = _one_line(e.value)
    assert msg.startswith(f"solver: {name.upper()} cannot solve these LMIs: they need the "
                          "PSD cone")
    assert msg.endswith("installed solvers with the PSD cone: " + ", ".join(sdp_solvers()))
    assert calls == []  # refused before any work


def test_the_sdp_solvers_are_read_from_cvxpy():
    from cvxpy.reductions.solvers.defines import SOLVER_MAP_CONIC
    import cvxpy as cp
    names = sdp_solvers()
    assert "CLARABEL" in names
    for n in names:
        assert check_solver(n) == n
        if n in SOLVER_MAP_CONIC:
            cones = {c.__name__ for c in SOLVER_MAP_CONIC[n].SUPPORTED_CONSTRAINTS}
            assert cones & {"PSD", "SvecPSD"}
    for n in cp.installed_solvers():  # every other installed solver lacks the PSD cone
        if n not in names:
            with pytest.raises(ValidationError, match="cannot solve these LMIs"):
                check_solver(n)


def test_an_unknown_or_missing_solver_lists_the_installed_sdp_solvers():
    from cvxpy.reductions.solvers.defines import SOLVER_MAP_CONIC
    have = ", ".join(sdp_solvers())
    with pytest.raises(ValidationError) as e:
        check_solver("nope")
    assert _one_line(e.value) == ("solver 'NOPE': not installed (cvxpy knows no such "
                                  "solver); installed solvers with the PSD cone "
                                  f"(semidefinite programs): {have}")
    missing = [n for n, s in SOLVER_MAP_CONIC.items()
               if {c.__name__ for c in s.SUPPORTED_CONSTRAINTS} & {"PSD", "SvecPSD"}
               and n not in sdp_solvers()]
    assert missing  # MOSEK, SDPA, ... are known to cvxpy but not installed here
    with pytest.raises(ValidationError, match=rf"^solver '{missing[0]}': not installed; "
                                              rf"installed solvers with the PSD cone"):
        check_solver(missing[0])


def test_sweep_with_osqp_exits_2_in_one_line(capsys):
    code = cli.main(["sweep", EX41, "--from", "0.05", "--to", "0.3", "--solver", "OSQP"])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "PSD cone" in err and "none found" not in err


# ------------------------------------------------------------------ 2. nothing escapes
class PanicException(BaseException):
    """Stands for pyo3's PanicException (a BaseException, not an Exception)."""


def _raising_clarabel(monkeypatch, exc):
    import clarabel

    class Boom:
        def __init__(self, *a, **k):
            raise exc

    monkeypatch.setattr(clarabel, "DefaultSolver", Boom)


def test_a_rust_panic_in_the_solver_is_a_status_with_context(s41, monkeypatch):
    _raising_clarabel(monkeypatch, PanicException("index out of bounds"))
    res = StabilityTest(s41)(0.13)
    assert res.verdict == Verdict.INCONCLUSIVE and not res.feasible
    assert "CLARABEL failed on the stability LMIs (49), (52) at r = 0.13" in res.message
    assert "panicked (index out of bounds)" in res.message
    sweep = stability_intervals(LMIJudge(s41), 0.1, 0.2, grid=3)
    assert sweep.intervals == [] and len(sweep.unknown) == 3
    assert "panicked" in sweep.unknown_reason


def test_interrupts_are_never_swallowed(s41, monkeypatch):
    _raising_clarabel(monkeypatch, KeyboardInterrupt())
    with pytest.raises(KeyboardInterrupt):
        StabilityTest(s41)(0.13)


def test_lapack_texts_are_translated(s41, monkeypatch):
    from krasovskii._lmi.solve import clarabel_direct

    def bad(self, x, rel_tol=1e-10):
        raise np.linalg.LinAlgError("Eigenvalues did not converge")

    monkeypatch.setattr(clarabel_direct.DirectClarabel, "affine_checks", bad)
    sol = Solver(stability_program(s41)).solve(window_data(s41, 0.13).as_dict())
    assert sol.status == SolverStatus.ERROR and not sol.certified
    assert sol.message.startswith("CLARABEL answered, but the float64 re-check failed for "
                                  "the stability LMIs (49), (52) at r = 0.13: a LAPACK")
    assert "did not converge" in sol.message


def test_data_of_1e100_give_a_status_not_a_crash():
    # the program level (independent of the model's entry limits): 1e100 coefficients
    prog = LMIProgram(name="toy", variables=(Var("P", (2, 2), True),),
                      blocks=(Block("P", lambda v, d, xp: v["P"], +1, True, static=True),
                              Block("decay", lambda v, d, xp: d["A"] @ v["P"] +
                                    v["P"] @ d["A"].T, -1, True)),
                      objective="margin", normalization=lambda v, d, xp: xp.trace(v["P"]),
                      parameters=("A",))
    for A in ([[1e100, 1e100], [0.0, -1.0]], [[-1e100, 1e-100], [1e100, 1.0]]):
        sol = Solver(prog).solve({"A": np.array(A)})
        assert isinstance(sol.status, SolverStatus)
        assert not (sol.certified and sol.margin > 1e-7)


# ------------------------------------------------------------------ 3. SDP size
def _random_system(n, rho=3, seed=0):
    rng = np.random.default_rng(seed)
    basis = KernelBasis.from_expressions(["1", "sin(3*tau)", "cos(3*tau)"][:rho])
    return DelaySystem(A1=-3 * np.eye(n) + 0.1 * rng.standard_normal((n, n)),
                       A2=0.1 * rng.standard_normal((n, n)),
                       A3=0.1 * rng.standard_normal((n, n * rho)), basis=basis)


def test_a_40_by_40_system_is_refused_in_a_line_before_building():
    with limits.lifted():  # the model's own soft limits (n <= 30) are not the point here
        big = _random_system(40)
    test = StabilityTest(big)
    tracemalloc.start()
    try:
        with pytest.raises(limits.LimitError) as e:
            test(1.0)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    msg = _one_line(e.value)
    assert msg.startswith("the stability LMIs (49), (52) (14520 decision variables, largest "
                          "block of order 200): estimated memory: ")
    assert "exceeds the limit 4e+09 bytes" in msg and "--force" in msg
    assert e.value.limit.name == "sdp_memory" and e.value.observed > 1e10
    assert peak < 200e6  # refused before the dense conic data (~GB) were allocated


def test_more_than_the_machine_has_is_refused_even_with_force():
    import os
    ram = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    with limits.lifted():
        for n in (40, 80, 160, 320):  # ~3.5e10 bytes at n = 40, x16 per doubling
            big = _random_system(n)
            if sdp_size(stability_program(big), window_data(big, 1.0).as_dict()) \
                    .memory_bytes > ram:
                break
        with pytest.raises(limits.LimitError) as e:
            StabilityTest(big)(1.0)
    assert e.value.observed > ram
    assert "exceeds this machine's memory" in _one_line(e.value)


def test_too_many_decision_variables_are_refused_at_construction():
    with limits.lifted():
        big = _random_system(48)  # 20880 decision variables
    # the degree layer sizes the program first (degree 0: the paper's functional)
    with pytest.raises(limits.LimitError, match=r"decision variables: 20880 exceeds the "
                                                r"limit 20000"):
        StabilityTest(big)


def test_the_memory_estimate_bounds_the_measured_peak():
    s = _random_system(6, seed=3)
    prog = stability_program(s)
    data = window_data(s, 0.5).as_dict()
    est = sdp_size(prog, data)
    assert est.variables == prog.decision_variables == 342
    assert est.block_orders == (24, 6, 6, 30)
    tracemalloc.start()
    try:
        sol = Solver(prog).solve(data)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert sol.status == SolverStatus.SOLVED
    assert peak <= est.memory_bytes <= 3 * peak


# ------------------------------------------------------------------ 4. bounded sweeps
class _Window:
    name = "window"

    def __init__(self, *intervals, unknown=()):
        self.intervals, self.unknown, self.calls = intervals, unknown, 0

    def __call__(self, r):
        self.calls += 1
        if any(a <= r <= b for a, b in self.unknown):
            return False, float("nan")
        inside = any(a < r < b for a, b in self.intervals)
        return inside, -1.0 if inside else 1.0

    def explain(self, r):
        return f"cannot tell at {r:g}"


def test_the_default_grid_of_a_huge_range_is_refused_and_suggests_grid():
    judge = _Window((0.2, 0.3))
    with pytest.raises(limits.LimitError) as e:
        stability_intervals(judge, 0.01, 2000.0)
    msg = _one_line(e.value)
    assert re.match(r"grid: 2000\d\d \(the default spacing 0.01 over \[0.01, 2000\]\) "
                    r"exceeds the limit 100000", msg), msg
    assert "--grid N" in msg and "--force" in msg and judge.calls == 0
    with pytest.raises(limits.LimitError,
                       match=r"^to: 1000000 exceeds the limit 10000 \(the delay r\)"):
        stability_intervals(judge, 0.01, 1e6)  # ~1e8 points, and beyond the delay limit
    with pytest.raises(limits.LimitError, match=r"^grid: 1000000 exceeds the limit 100000"):
        stability_intervals(judge, 0.01, 1.0, grid=10**6)
    assert judge.calls == 0


def test_the_tolerance_is_relative_to_the_interval():
    judge = _Window((0.2, 0.3))
    with pytest.raises(limits.LimitError) as e:
        stability_intervals(judge, 0.05, 0.3, tol=1e-17)
    assert _one_line(e.value).startswith("tol: 1e-17 / (|from| + |to|) = 2.86e-17 is below "
                                         "the limit 1e-13")
    with limits.lifted():  # a hard limit: not lifted
        with pytest.raises(limits.LimitError):
            stability_intervals(judge, 1.0, 1000.0, tol=1e-11)
    assert judge.calls == 0


def test_delays_beyond_the_limit_are_refused_before_any_work(s41, s421):
    for call in (lambda: analyze_stability(s41, 1e12), lambda: StabilityTest(s41)(1e5),
                 lambda: analyze_dissipativity(s421, 1e12), lambda: synthesize(s421, 1e12),
                 lambda: stability_intervals(SpectralJudge(s41), 0.1, 1e5, grid=5)):
        with pytest.raises(limits.LimitError) as e:
            call()
        assert "exceeds the limit 10000 (the delay r)" in _one_line(e.value)


def test_the_bisection_stops_at_one_float_step():
    lo, hi, n, unknown = _bisect((_Window((0.2345, 0.5)), 0.2, 0.3, False, 0.0))
    assert hi == np.nextafter(lo, 1.0) and lo <= 0.2345 <= hi
    assert n < 80 and unknown == []
    res = stability_intervals(_Window((0.2345, 0.5)), 0.1, 1.0, grid=11, tol=1.1e-13 * 1.1)
    (a, b), = res.intervals
    assert 0.2345 < a <= 0.2345 + 1.3e-13 and 0.5 - 1.3e-13 <= b < 0.5


def test_unknown_delays_are_not_stable_and_are_reported():
    judge = _Window((0.2, 0.6), unknown=[(0.35, 0.45)])
    res = stability_intervals(judge, 0.1, 1.0, grid=19, tol=1e-6)
    assert len(res.intervals) == 2  # the unknown stretch splits the stable interval
    (a1, b1), (a2, b2) = res.intervals
    assert b1 <= 0.35 and a2 >= 0.45
    assert res.unknown and all(0.35 <= r <= 0.45 for r in res.unknown)
    assert res.unknown_reason == f"cannot tell at {min(res.unknown):g}"
    assert "unknown (read as not stable)" in str(res)
    d = res.to_dict()
    assert d["unknown"] == len(res.unknown) and d["unknown_reason"] == res.unknown_reason


# ------------------------------------------------------------------ 5. unknown spectra
def _fake_spectrum(abscissa, complete, N=399):
    def fake(system, r, count=6, N_=None, **kw):
        roots = np.array([abscissa + 0j])
        return SpectrumResult(roots=roots, abscissa=abscissa, dropped_spurious=0,
                              residuals=np.array([1e-16]), N=N, r=float(r), complete=complete)
    return fake


def test_an_incomplete_spectrum_is_unknown_with_its_reason(s41, monkeypatch):
    monkeypatch.setattr(spectrum_pkg, "spectrum", _fake_spectrum(-2.09, complete=False))
    from krasovskii._tasks import crossing_sweep  # the spectral sweep counts roots there
    monkeypatch.setattr(crossing_sweep, "spectrum", _fake_spectrum(-2.09, complete=False))
    chk = checks.spectral_check(s41, 1.0)
    assert not chk.known and not chk.stable and math.isnan(chk.abscissa)
    assert "could not be certified complete" in chk.reason and "N = 399" in chk.reason
    stable, value = SpectralJudge(s41)(1.0)
    assert stable is False and math.isnan(value)
    res = stability_intervals(SpectralJudge(s41), 0.1, 0.2, grid=3)
    assert res.intervals == [] and len(res.unknown) == 3
    assert res.unknown_reason.startswith("the spectrum at r = ") \
        and "is not certified complete" in res.unknown_reason


def test_a_failing_or_limited_judge_is_unknown_not_a_crash(s41, monkeypatch):
    def boom(*a, **k):
        raise np.linalg.LinAlgError("Eigenvalues did not converge")
    monkeypatch.setattr(spectrum_pkg, "spectrum", boom)
    chk = checks.spectral_check(s41, 1.0)
    assert not chk.known and "LinAlgError: Eigenvalues did not converge" in chk.reason

    def limited(*a, **k):
        raise limits.LimitError("r: 1e+05 exceeds the limit 10000 (the delay r)")
    monkeypatch.setattr(spectrum_pkg, "spectrum", limited)
    assert checks.spectral_check(s41, 1.0).reason == "r: 1e+05 exceeds the limit 10000 (the delay r)"


def test_an_incomplete_spectrum_is_no_contradiction(s41, monkeypatch):
    monkeypatch.setattr(spectrum_pkg, "spectrum", _fake_spectrum(0.5, complete=False))
    res = analyze_stability(s41, 0.13)
    assert res.feasible and res.certified  # the certificate stands
    assert "contradiction" not in res.message
    assert "spectrum unknown: the roots could not be certified complete" in res.message
    assert math.isnan(res.spectral_abscissa)


def test_a_complete_spectrum_against_a_certificate_is_a_contradiction(s41, monkeypatch):
    # the one real contradiction (forced here: the genuine judge agrees with the LMIs)
    monkeypatch.setattr(spectrum_pkg, "spectrum", _fake_spectrum(0.5, complete=True))
    res = analyze_stability(s41, 0.13)
    assert not res.feasible and res.verdict == Verdict.INCONCLUSIVE
    assert res.message.endswith("contradiction, please report")


def test_an_unknown_gain_is_no_contradiction(s421, monkeypatch):
    # the mechanism of the false "contradiction" of issue 12: the gain search asks for more
    # roots than the abscissa, its spectrum can be incomplete while the abscissa's is not,
    # and it then returns gain = inf with status "stability unknown"
    from krasovskii._judges import frequency
    from krasovskii._judges.frequency import L2GainResult

    def unknown_gain(system, r, **k):
        return L2GainResult(gain=np.inf, peak_frequency=np.nan, status="stability unknown",
                            abscissa=float("nan"), limit=0.0, tail_bound=np.inf, band=0.0,
                            evaluations=0, r=r)
    monkeypatch.setattr(frequency, "l2_gain", unknown_gain)
    cl = s421.closed_loop([[1.7839, -6.3792]])
    res = analyze_dissipativity(cl, 1.0)
    assert res.feasible and res.certified and res.gamma is not None
    assert "contradiction" not in res.message and res.l2_gain is None
    assert "true L2 gain unknown: the roots needed by the frequency search" in res.message
    des = synthesize(s421, 1.0)
    assert des.gamma is not None and des.certified  # the LMI certificate of gamma stands
    assert "closed-loop L2 gain unknown" in des.message and "WARNING" not in des.message


def test_synthesis_with_an_unknown_closed_loop_spectrum_says_why(s421, monkeypatch):
    monkeypatch.setattr(spectrum_pkg, "spectrum", _fake_spectrum(-0.16, complete=False))
    res = synthesize(s421, 1.0)
    assert res.verdict == Verdict.FEASIBLE and res.K is not None
    assert not res.certified and math.isnan(res.closed_loop_abscissa)
    assert "closed-loop spectrum unknown: the roots could not be certified complete" \
        in res.message


# ------------------------------------------------------------------ 6. unstable plant
def test_dissipativity_of_an_unstable_plant_has_no_finite_gamma(s421):
    res = analyze_dissipativity(s421, 1.0)
    assert res.verdict == Verdict.INFEASIBLE and res.gamma is None and not res.certified
    assert res.message.startswith("unstable: no finite gamma (the system has a verified "
                                  "characteristic root with Re s = +0.71")
    assert "NumericalError" not in res.message
    assert res.spectral_abscissa == pytest.approx(0.7128, abs=1e-3)  # PAPER-NOTES


# ------------------------------------------------------------------ 7. tuning factors
@pytest.mark.parametrize("kw, start", [
    (dict(eta1=-1), "eta1: expected a positive number, got -1"),
    (dict(eta1=0), "eta1: expected a positive number, got 0"),
    (dict(eta1=0.5, eta2=-0.6), "eta1, eta2, eps: eta1 + eta2 + sum_i eps_i int_-r^0 m_i "
                                "= -0.1 <= 0"),
])
def test_tuning_factors_that_can_never_work_are_refused(s421, kw, start):
    with pytest.raises(ValidationError) as e:
        synthesize(s421, 1.0, tune=TuningOptions(search=False, **kw))
    assert _one_line(e.value).startswith(start)


def test_the_kernel_integrals_are_those_of_the_basis(s421):
    # independent quadrature of the basis functions of Example 4.2.1 (eq 72) on [-1, 0]
    J = kernel_integrals(s421, 1.0)
    for i in range(s421.rho):
        ref = quad(lambda t: float(np.real(s421.basis(t)[i])), -1.0, 0.0, epsabs=1e-13)[0]
        assert J[i] == pytest.approx(ref, abs=1e-10)
    des = Designer(s421, 1.0)
    eps = np.array([0.3, -0.2, 0.5])
    assert float(np.dot(des.eps_internal(eps), kernel_integrals(s421, 1.0, internal=des))) \
        == pytest.approx(float(np.dot(eps, J)), abs=1e-12)


def test_the_necessary_condition_agrees_with_the_solver(s421):
    """Below the bound the design LMIs are never solved; the paper's factors are."""
    des = Designer(s421, 1.0)
    J = kernel_integrals(s421, 1.0, internal=des)
    for eta1, eta2, eps in [(-1.0, 0.0, [0, 0, 0]), (0.0, 0.0, [0, 0, 0]),
                            (0.5, -0.6, [0, 0, 0]), (1.0, 0.0, [-3.0, 0, 0])]:
        e = des.eps_internal(np.array(eps, float))
        assert eta1 + eta2 + float(np.dot(e, J)) <= 0
        assert certified_gamma(des.design(eta1=eta1, eta2=eta2, eps=e)) is None
    assert certified_gamma(des.design(eta1=1.0, eta2=0.0, eps=np.zeros(3))) == \
        pytest.approx(0.3467, abs=2e-4)  # PAPER-NOTES: Theorem 1, eta1 = 1


def test_scs_solves_are_capped_in_time_unless_lifted(monkeypatch, ex41_system):
    """A first-order solver may run 1e5 iterations (fuzz: 35 s for one synthesis): each SCS
    solve stops at the documented ``scs_solve_time``; ``--force`` lifts the cap."""
    import cvxpy as cp

    from krasovskii import limits
    from krasovskii._tasks.stability import analyze_stability
    seen = []
    real = cp.Problem.solve

    def spy(self, *a, **kw):
        seen.append(kw.get("time_limit_secs"))
        return real(self, *a, **kw)
    monkeypatch.setattr(cp.Problem, "solve", spy)
    res = analyze_stability(ex41_system, 0.13, solver="SCS", check=False)
    assert res.feasible and seen and set(seen) == {limits.value("scs_solve_time")}
    seen.clear()
    with limits.lifted():
        analyze_stability(ex41_system, 0.13, solver="SCS", check=False)
    assert seen and set(seen) == {None}
