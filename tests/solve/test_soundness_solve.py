"""Soundness of the solve layer (issue 15): every listed engine, the relative margin rule,
the powers of tau in a kernel basis, and random Theorem 1 designs against the judges.

Independent references: the characteristic roots (judges.spectrum, which shares no code
with the LMIs) decide stable / unstable; the true L2 gain sup_w sigma_max(G(iw))
(judges.frequency) bounds every certified gamma from below; the powers of tau are checked
by evaluating the basis functions with numpy at sample points.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from krasovskii import DelaySystem, KernelBasis
from krasovskii._errors import ValidationError
from krasovskii._judges.frequency import l2_gain, transfer_function
from krasovskii._judges.spectrum import spectral_abscissa
from krasovskii._lmi.augmented import added_functions, polynomial_chain
from krasovskii._lmi.data import window_data
from krasovskii._lmi.program import Block, LMIProgram
from krasovskii._lmi.solve import MARGIN_REL_TOL, Solver, check_solver, sdp_solvers
from krasovskii._tasks.results import Verdict
from krasovskii._tasks.stability import StabilityTest
from krasovskii._tasks.synthesis import synthesize

# a 4-state system with a distributed kernel: stable at r = 0.5 (abscissa -1.47), unstable
# at r = 3 (abscissa +0.095); the LMIs (49)+(52) at degree 2 certify r = 0.5
A1_4 = [[-0.5, 0.2, 0, 0.1], [0.1, -0.4, 0.2, 0], [0, 0.1, -0.6, 0.2], [0.1, 0, 0.1, -0.5]]
A2_4 = [[-1, 0.1, 0, 0], [0, -1.2, 0.1, 0], [0.1, 0, -0.8, 0], [0, 0.1, 0, -1.1]]
A3_4 = np.zeros((4, 12))
A3_4[0, [0, 2, 9]] = [0.1, 0.2, 0.1]
A3_4[1, [3, 6]] = [0.1, 0.2]
A3_4[2, [7, 10]] = [0.1, 0.2]
A3_4[3, 11] = -0.3
TOML_4 = """[system]
A1 = {A1}
A2 = {A2}

[kernel]
basis = ["1", "sin(2*tau)", "cos(2*tau)"]
A3 = {A3}
""".format(A1=A1_4, A2=A2_4, A3=A3_4.tolist())
STABLE_R, UNSTABLE_R = 0.5, 3.0


@pytest.fixture(scope="module")
def sys4():
    return DelaySystem(A1=A1_4, A2=A2_4, A3=A3_4,
                       basis=KernelBasis.from_expressions(["1", "sin(2*tau)", "cos(2*tau)"]))


@pytest.fixture(scope="module")
def default4(sys4):
    test = StabilityTest(sys4, degree=2)
    return {r: test(r) for r in (STABLE_R, UNSTABLE_R)}


def test_the_4_state_reference_is_what_it_claims(sys4, default4):
    # the independent judge: characteristic roots
    assert spectral_abscissa(sys4, STABLE_R) < -1.0
    assert spectral_abscissa(sys4, UNSTABLE_R) > 0.05
    assert default4[STABLE_R].verdict == Verdict.FEASIBLE and default4[STABLE_R].certified
    assert not default4[UNSTABLE_R].feasible


ENGINES = [(name, "auto") for name in sdp_solvers()] + [("CLARABEL", "cvxpy")]


@pytest.mark.parametrize("solver,engine", ENGINES)
def test_every_installed_engine_gives_the_default_verdict_at_n4_degree2(sys4, default4,
                                                                        solver, engine):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SCS: "Solution may be inaccurate"
        test = StabilityTest(sys4, degree=2, solver=solver, engine=engine)
        got = {r: test(r) for r in (STABLE_R, UNSTABLE_R)}
    for r, res in got.items():
        assert "truth value" not in res.message  # the cvxpy COO-backend failure
        assert res.verdict == default4[r].verdict, (solver, engine, r, res.message)
    assert got[STABLE_R].certified and got[STABLE_R].margin > got[STABLE_R].margin_tol
    assert not got[UNSTABLE_R].certified


@pytest.mark.parametrize("name", ["CVXOPT", "SDPA", "MOSEK", "COPT"])
def test_an_engine_that_is_not_installed_is_refused_in_one_line(tmp_path, capsys, name):
    if name in sdp_solvers():  # installed: it must then work like the others
        assert check_solver(name) == name
        return
    with pytest.raises(ValidationError) as exc:
        check_solver(name)
    assert "not installed" in str(exc.value) and "\n" not in str(exc.value)
    from krasovskii._interface.cli import main
    f = tmp_path / "sys4.toml"
    f.write_text(TOML_4)
    code = main(["stability", str(f), "--delay", "0.5", "--degree", "2", "--solver", name])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "not installed" in err
    assert "Traceback" not in err


@pytest.mark.parametrize("name", ["OSQP", "HIGHS", "SCIPY", "ECOS"])
def test_a_solver_without_the_psd_cone_is_refused_in_one_line(name):
    # cvxpy knows these (some are installed with it) but they have no semidefinite cone
    with pytest.raises(ValidationError) as exc:
        check_solver(name)
    msg = str(exc.value)
    assert "\n" not in msg and ("PSD" in msg or "not installed" in msg)


def test_the_cli_with_scs_at_n4_degree2_gives_the_default_verdicts(tmp_path, capsys,
                                                                  default4):
    import json

    from krasovskii._interface.cli import main
    f = tmp_path / "sys4.toml"
    f.write_text(TOML_4)
    for r in (STABLE_R, UNSTABLE_R):
        code = main(["stability", str(f), "--delay", str(r), "--degree", "2",
                     "--solver", "SCS", "--json", "--no-progress"])
        out = capsys.readouterr().out
        d = json.loads(out)
        assert code == 0 and d["solver"] == "SCS"
        assert d["verdict"] == default4[r].verdict.value, d["message"]
        assert (d["spectral_abscissa"] < 0) == (r == STABLE_R)


# ------------------------------------------------------------------ the relative margin
def _scaled(program: LMIProgram, cb: float, cn: float) -> LMIProgram:
    """The same program with every block multiplied by cb and the normalisation bound
    (the size of the variables) by cn: the same feasible set, t* times cb cn."""
    def wrap(fn):
        return lambda v, d, xp: cb * fn(v, d, xp)
    blocks = tuple(Block(b.name, wrap(b.builder), b.sign, b.strict, b.equation, b.static)
                   for b in program.blocks)
    from dataclasses import replace
    return replace(program, blocks=blocks,
                   normalization_bound=cn * program.normalization_bound)


def _verdict_scaled(system, r, degree, cb=1.0, cn=1.0):
    test = StabilityTest(system, degree=degree)
    if (cb, cn) != (1.0, 1.0):
        test.program = _scaled(test.program, cb, cn)
        test.solver = Solver(test.program)
    return test(r)


# Example 4.1 (PAPER-NOTES): stable at 0.13, unstable at 0.2 and 0.3.  At the unstable
# delays the solver's t* is ~1e-11 of either sign; scaled by 1e6 it is ~1e-7, which an
# absolute tolerance of 1e-9 would take for a margin (the verdict then "inconclusive",
# saved only by the float64 re-check)
SCALINGS = [(0, 1e6, 1.0), (0, 1.0, 1e6), (0, 1e3, 1e3), (8, 1.0, 1e6), (8, 1e3, 1e3)]


@pytest.mark.parametrize("degree,cb,cn", SCALINGS)
@pytest.mark.parametrize("r,expected", [(0.13, Verdict.FEASIBLE), (0.2, Verdict.INFEASIBLE),
                                        (0.3, Verdict.INFEASIBLE)])
def test_a_program_scaled_by_1e6_gets_the_same_verdict(ex41_system, r, expected, degree,
                                                       cb, cn):
    assert (spectral_abscissa(ex41_system, r) < 0) == (expected == Verdict.FEASIBLE)
    base = _verdict_scaled(ex41_system, r, degree)
    assert base.verdict == expected
    res = _verdict_scaled(ex41_system, r, degree, cb, cn)
    assert res.verdict == expected, (res.margin, res.margin_tol, res.message)
    assert res.margin_tol == pytest.approx(cb * cn * base.margin_tol, rel=1e-6)
    if expected == Verdict.FEASIBLE:
        assert res.margin == pytest.approx(cb * cn * base.margin, rel=1e-3)


@pytest.mark.parametrize("r,expected", [(0.13, Verdict.FEASIBLE), (0.3, Verdict.INFEASIBLE)])
def test_below_unit_data_the_threshold_keeps_the_solvers_absolute_floor(ex41_system, r,
                                                                        expected):
    # variables scaled by 1e-6: Clarabel's t* noise stays ~1e-11 (its tolerances are
    # absolute below unit data), so the threshold does not go below 1e-9
    res = _verdict_scaled(ex41_system, r, 8, 1.0, 1e-6)
    assert res.verdict == expected, (res.margin, res.margin_tol, res.message)
    assert res.margin_tol == pytest.approx(MARGIN_REL_TOL)


def test_the_margin_threshold_is_relative_and_held_to_the_solvers_accuracy(sys4):
    data = window_data(sys4, STABLE_R, degree=2).as_dict()
    test = StabilityTest(sys4, degree=2)
    sol = test.solver.solve(data)
    assert sol.data_scale >= 1.0  # S > 0, U > 0 have unit coefficients
    assert sol.margin_threshold(MARGIN_REL_TOL) == pytest.approx(MARGIN_REL_TOL * sol.data_scale)
    # the scale of the data: the largest coefficient of a strict block, bound 1
    assert sol.data_scale == pytest.approx(max(
        max(np.abs(B0).max(), np.abs(Bk).max())
        for blk, B0, Bk in test.solver._impl.last_coeffs if blk.strict))
    assert sol.accuracy == 0.0
    if "SCS" in sdp_solvers():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            s2 = StabilityTest(sys4, degree=2, solver="SCS").solver.solve(data)
        assert s2.accuracy == pytest.approx(1e-5)  # cvxpy's SCS default eps
        assert s2.data_scale == pytest.approx(sol.data_scale, rel=1e-12)
        assert s2.margin_threshold(MARGIN_REL_TOL) == pytest.approx(1e-5 * sol.data_scale)


# ------------------------------------------------------------------ powers of tau in span(m)
TAUS = np.linspace(-2.0, 0.0, 9)


def _power_holds(basis, c, p, funcs):
    vals = np.array([[f(t) for f in funcs] for t in TAUS])
    return np.allclose(vals @ c, TAUS ** p, rtol=0, atol=1e-9 * max(1, np.abs(c).max()))


@pytest.mark.parametrize("exprs", [["sin(1e5*tau)", "cos(1e5*tau)", "exp(1e-6*tau)"],
                                   ["exp(1e-6*tau)", "tau*exp(1e-6*tau)"],
                                   ["sin(2e5*tau)", "cos(2e5*tau)", "exp(1e-6*tau)",
                                    "tau*exp(1e-6*tau)"]])
def test_a_slow_exponential_next_to_a_fast_mode_is_not_the_constant(exprs):
    b = KernelBasis.from_expressions(exprs)
    # exp(1e-6 tau) differs from 1 by 2e-6 at tau = -2: no power of tau is in the span
    assert abs(np.exp(-2e-6) - 1) > 1e-6
    assert polynomial_chain(b) == ()
    assert added_functions(b, 2) == (0, 1, 2)  # the constant is added by the degree


def test_a_slow_mode_given_as_a_float_matrix_is_not_the_constant():
    b = KernelBasis(M=np.diag([-300.0, 1e-6]), m0=[1.0, 1.0])  # exp(-300 tau), exp(1e-6 tau)
    assert getattr(b, "exact", None) is None
    assert polynomial_chain(b) == ()


def test_true_powers_next_to_a_fast_mode_are_found():
    b = KernelBasis.from_expressions(["sin(1e3*tau)", "1", "cos(1e3*tau)", "tau"])
    chain = polynomial_chain(b)
    funcs = [lambda t: np.sin(1e3 * t), lambda t: 1.0, lambda t: np.cos(1e3 * t), lambda t: t]
    assert len(chain) == 2
    assert all(_power_holds(b, c, p, funcs) for p, c in enumerate(chain))
    assert added_functions(b, 3) == (2, 3)
    b2 = KernelBasis(M=[[0.0, 0.0], [1.0, 0.0]], m0=[1.0, 0.0])  # [1, tau] as floats
    assert len(polynomial_chain(b2)) == 2


# ------------------------------------------------------------------ random Theorem 1 designs
BASES = [["1"], ["1", "sin(3*tau)", "cos(3*tau)"], ["exp(0.5*tau)"], ["1", "tau"]]


@st.composite
def designs(draw):
    n = draw(st.integers(2, 3))
    p = draw(st.integers(1, 2))
    basis = BASES[draw(st.integers(0, len(BASES) - 1))]
    seed = draw(st.integers(0, 2 ** 31 - 1))
    r = draw(st.floats(0.1, 2.0))
    rng = np.random.default_rng(seed)
    sc = float(rng.choice([0.3, 1.0, 3.0]))
    rho = len(basis)
    s = DelaySystem(A1=sc * rng.standard_normal((n, n)),
                    A2=0.5 * sc * rng.standard_normal((n, n)),
                    A3=0.3 * sc * rng.standard_normal((n, n * rho)),
                    B1=rng.standard_normal((n, p)), B2=0.3 * rng.standard_normal((n, 1)),
                    C1=rng.standard_normal((1, n)), D1=0.3 * rng.standard_normal((1, p)),
                    D2=0.1 * rng.standard_normal((1, 1)),
                    basis=KernelBasis.from_expressions(basis))
    return s, r


@settings(max_examples=15, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(designs())
def test_every_certified_random_design_is_right_and_a_failure_is_a_status(case):
    s, r = case
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = synthesize(s, r)  # never raises for solver trouble
    assert res.attempts and all(a["outcome"] for a in res.attempts)
    if res.K is None:
        assert res.verdict in (Verdict.INFEASIBLE, Verdict.INCONCLUSIVE)
        assert not res.certified and res.message
        return
    if not res.certified:
        return  # honest: e.g. the closed-loop spectrum unknown (said in the message)
    # the judges (characteristic roots, sup_w sigma_max G(iw)) ran inside synthesize on
    # the returned K; recomputing them here costs up to 40 s for one closed loop, so the
    # test reads their values and adds an independent sampled lower bound of the gain
    assert res.closed_loop_abscissa < 0
    assert res.closed_loop_l2_gain <= res.gamma * (1 + 1e-6)
    cl = s.closed_loop(res.K)
    w = np.concatenate([[0.0], np.logspace(-2, 3, 400)])
    G = transfer_function(cl, r, 1j * w)
    sampled = max(float(np.linalg.norm(Gk, 2)) for Gk in G)
    assert sampled <= res.gamma * (1 + 1e-6), (sampled, res.gamma, res.message)
    assert sampled <= res.closed_loop_l2_gain * (1 + 1e-6)  # a supremum is never below


def _case(seed):
    """The generator of the measured 100 designs (seeds 1000 + i), for the regression."""
    bases = [["1"], ["1", "sin(3*tau)", "cos(3*tau)"], ["exp(0.5*tau)"], ["1", "tau"],
             ["1", "exp(-2*tau)"], ["exp(tau)*sin(5*tau)", "exp(tau)*cos(5*tau)"]]
    rng = np.random.default_rng(seed)
    n, p, q, m = (int(rng.integers(2, 4)), int(rng.integers(1, 3)), int(rng.integers(1, 3)),
                  int(rng.integers(1, 3)))
    basis = bases[int(rng.integers(len(bases)))]
    rho, sc = len(basis), float(rng.choice([0.3, 1.0, 3.0]))
    A1, A2 = sc * rng.standard_normal((n, n)), sc * 0.5 * rng.standard_normal((n, n))
    A3 = sc * 0.3 * rng.standard_normal((n, n * rho))
    B1, B2 = rng.standard_normal((n, p)), 0.3 * rng.standard_normal((n, q))
    C1, D1 = rng.standard_normal((m, n)), 0.3 * rng.standard_normal((m, p))
    D2 = 0.1 * rng.standard_normal((m, q))
    r = float(rng.uniform(0.1, 2.0))
    return DelaySystem(A1=A1, A2=A2, A3=A3, B1=B1, B2=B2, C1=C1, D1=D1, D2=D2,
                       basis=KernelBasis.from_expressions(basis)), r


def test_the_fallback_recovers_designs_the_first_attempt_loses():
    # seeds 1001, 1003, 1013: Clarabel "solved" the design LMIs at variables ~1e7 whose
    # float64 re-check fails; the gain K = V X^-1 of that answer passes the re-analysis
    recovered = 0
    for seed in (1001, 1003, 1013):
        s, r = _case(seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            before = synthesize(s, r, fallback=False)
            after = synthesize(s, r)
        assert len(before.attempts) == 1
        if before.K is None and after.certified:
            recovered += 1
            assert len(after.attempts) >= 2 and after.attempts[-1]["certified"]
            cl = s.closed_loop(after.K)
            assert spectral_abscissa(cl, r) < 0
            assert l2_gain(cl, r).gain <= after.gamma * (1 + 1e-6)
            assert after.gamma_design is None and after.gamma == after.gamma_analysis
    assert recovered >= 1
