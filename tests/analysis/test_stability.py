"""Stability by the LMIs (49) + (52) (Remark 3), margin formulation, both engines.

Reference verdicts: PAPER-NOTES (Example 4.1 is stable at r = 0.13, unstable at r = 0.3)
and the exact stability intervals of (69), krasovskii._paper.exact_intervals_4_1.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from krasovskii import DelaySystem, KernelBasis, paper
from krasovskii._errors import KrasovskiiError, ValidationError
from krasovskii._tasks.results import Verdict
from krasovskii._judges.spectrum import spectral_abscissa
from krasovskii._tasks.options import SolverOptions
from krasovskii._tasks.stability import DEFAULT_MARGIN_TOL, StabilityTest, analyze_stability

EXACT = paper.exact_intervals_4_1(5)
# midpoints of the exact stable intervals and of the gaps between them
STABLE_R = [0.5 * (a + b) for a, b in EXACT]
UNSTABLE_R = [0.5 * (EXACT[k][1] + EXACT[k + 1][0]) for k in range(4)] + [0.05]


@pytest.fixture(scope="module")
def test41(ex41_system):
    return StabilityTest(ex41_system, engine="direct")


@pytest.fixture(scope="module")
def test41_cvxpy(ex41_system):
    return StabilityTest(ex41_system, engine="cvxpy", solver="CLARABEL")


def test_reference_values_are_consistent():
    # the check points sit where the exact intervals say (guards the fixtures above)
    assert EXACT[0][0] < 0.13 < EXACT[0][1] < 0.3 < EXACT[1][0]
    assert paper.EXAMPLE_4_1["abscissa"][0.13] < 0 < paper.EXAMPLE_4_1["abscissa"][0.3]


def test_feasible_at_0_13(test41):
    res = test41(0.13)
    assert res.verdict == Verdict.FEASIBLE
    assert res.feasible is True and res.certified is True
    assert res.margin > res.margin_tol >= DEFAULT_MARGIN_TOL  # relative: x the data scale >= 1
    assert res.r == 0.13
    assert res.checks and all(c.holds for c in res.checks)
    assert all(c.min_eigenvalue > 0 for c in res.checks)
    assert {c.equation for c in res.checks} == {"(49)", "(52)"}
    res.raise_for_status()  # does not raise


def test_infeasible_at_0_3(test41):
    res = test41(0.3)
    assert res.verdict == Verdict.INFEASIBLE
    assert res.feasible is False and res.certified is False
    assert res.margin <= res.margin_tol
    with pytest.raises(KrasovskiiError, match=r"not certified at r=0\.3"):
        res.raise_for_status()


def test_decision_variables_match_the_paper(test41):
    assert test41.decision_variables == paper.EXAMPLE_4_1["decision_variables_paper"] == 12
    assert test41(0.13).decision_variables == 12


@pytest.mark.parametrize("r", STABLE_R)
def test_feasible_inside_every_exact_interval(test41, r):
    assert test41(r).feasible


@pytest.mark.parametrize("r", UNSTABLE_R)
def test_infeasible_between_the_exact_intervals(test41, r):
    assert not test41(r).feasible


@pytest.mark.parametrize("r", [0.105, 0.12, 0.15, 0.2, 0.3, 0.63, 0.68, 0.9])
def test_feasible_implies_certified_and_every_block_holds(test41, r):
    res = test41(r)
    if res.feasible:
        assert res.certified
        assert res.checks and all(c.holds and c.min_eigenvalue > 0 for c in res.checks)
        assert res.margin > res.margin_tol
    else:
        assert not res.certified
    # the LMI verdict is never "stable" where the system is not (Theorem: sufficient)
    exact_stable = any(a < r < b for a, b in EXACT)
    assert not res.feasible or exact_stable


def test_to_dict(test41):
    d = test41(0.13).to_dict()
    assert d["feasible"] is True and d["certified"] is True
    assert isinstance(d["margin"], float) and d["margin"] > 0
    assert d["decision_variables"] == 12
    assert d["solver"] == "CLARABEL" and d["engine"] == "direct"
    assert d["verdict"] == "feasible" and d["delay"] == 0.13
    assert d["min_eigenvalue"] > 0


# ------------------------------------------------------------------ engines and solvers
@pytest.mark.parametrize("r", [0.11, 0.13, 0.16, 0.3, 0.65, 1.0])
def test_direct_and_cvxpy_engines_agree(test41, test41_cvxpy, r):
    a, b = test41(r), test41_cvxpy(r)
    assert a.engine == "direct" and b.engine == "cvxpy"
    assert a.feasible == b.feasible
    assert a.certified == b.certified
    assert b.margin == pytest.approx(a.margin, abs=1e-6)


def test_analyze_stability_one_shot(ex41_system):
    res = analyze_stability(ex41_system, 0.13)
    assert res.feasible and res.engine == "direct" and res.solver == "CLARABEL"
    assert not analyze_stability(ex41_system, 0.3,
                                 solver=SolverOptions(engine="cvxpy")).feasible


@pytest.mark.parametrize("r, expected", [(0.13, True), (0.3, False)])
def test_scs_through_cvxpy_decides_with_the_margin_formulation(ex41_system, r, expected):
    # PAPER-NOTES: SCS cannot decide the plain strict LMIs; maximising the margin t*
    # against a tolerance makes its verdict right here.
    res = analyze_stability(ex41_system, r, solver="SCS")
    assert res.engine == "cvxpy" and res.solver == "SCS"
    assert res.feasible is expected
    if expected:
        assert res.certified


@pytest.mark.parametrize("r", [0, -1, -0.5, float("nan"), float("inf"), "abc", None])
def test_bad_delay(test41, ex41_system, r):
    with pytest.raises(ValidationError, match=r"^r: expected"):
        test41(r)
    with pytest.raises(ValidationError, match=r"^r: expected"):
        analyze_stability(ex41_system, r)


def test_bad_arguments(ex41_system):
    with pytest.raises(ValidationError, match=r"system: expected a DelaySystem, got dict"):
        StabilityTest({"A1": [[1.0]]})
    with pytest.raises(ValidationError, match=r"engine: expected 'auto', 'direct' or 'cvxpy'"):
        StabilityTest(ex41_system, engine="fast")
    with pytest.raises(ValidationError, match=r"engine 'direct' is only available with solver CLARABEL"):
        StabilityTest(ex41_system, engine="direct", solver="SCS")
    with pytest.raises(ValidationError, match=r"solver 'NOSUCHSOLVER': not installed"):
        StabilityTest(ex41_system, solver="nosuchsolver")


def test_input_and_output_matrices_are_ignored(ex421_system):
    # stability of the open loop depends on A1, A2, A3 and the basis only
    a = analyze_stability(ex421_system, 1.0)
    b = analyze_stability(ex421_system.without_output(), 1.0)
    assert a.feasible == b.feasible is False  # open loop unstable for r in (0, 10] (paper)
    assert a.margin == pytest.approx(b.margin, abs=1e-9)


# ------------------------------------------------------------------ soundness property
def _system(n, a, A1, A2, A3):
    if a is None:
        basis = KernelBasis.from_expressions(["1"])
    else:
        basis = KernelBasis.from_expressions(["1", f"sin({a!r}*tau)", f"cos({a!r}*tau)"])
    rho = basis.rho
    return DelaySystem(A1=np.reshape(A1[:n * n], (n, n)), A2=np.reshape(A2[:n * n], (n, n)),
                       A3=np.reshape(A3[:n * n * rho], (n, n * rho)), basis=basis)


entries = st.lists(st.floats(-2.0, 2.0, allow_nan=False), min_size=12, max_size=12)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.sampled_from([1, 2]),
       a=st.none() | st.floats(0.5, 20.0).map(lambda x: round(x, 3)),
       A1=entries, A2=entries, A3=entries, r=st.floats(0.05, 2.0))
# a few cases where the LMIs are feasible, so that the property is exercised every run
@example(n=1, a=None, A1=[-2.0] * 12, A2=[0.5] * 12, A3=[0.3] * 12, r=1.0)
@example(n=1, a=12.0, A1=[-1.5] * 12, A2=[0.4] * 12, A3=[0.2, 1.0, -1.0] * 4, r=0.5)
@example(n=2, a=3.0, A1=[-2.0, 0.5, -0.3, -1.8] * 3, A2=[0.2, 0.0, 0.1, 0.3] * 3,
         A3=[0.1, -0.2, 0.3, 0.0, 0.2, 0.1] * 2, r=0.8)
def test_lmi_feasible_implies_negative_spectral_abscissa(n, a, A1, A2, A3, r):
    system = _system(n, a, A1, A2, A3)
    res = StabilityTest(system)(r)
    if res.feasible:
        alpha = spectral_abscissa(system, r)
        assert math.isfinite(alpha)
        assert alpha < 0, f"LMIs feasible (t* = {res.margin:.3g}) but abscissa {alpha:.6g}"


def test_property_examples_are_feasible():
    """The explicit examples above really exercise the implication."""
    cases = [(1, None, [-2.0] * 12, [0.5] * 12, [0.3] * 12, 1.0),
             (1, 12.0, [-1.5] * 12, [0.4] * 12, [0.2, 1.0, -1.0] * 4, 0.5),
             (2, 3.0, [-2.0, 0.5, -0.3, -1.8] * 3, [0.2, 0.0, 0.1, 0.3] * 3,
              [0.1, -0.2, 0.3, 0.0, 0.2, 0.1] * 2, 0.8)]
    for n, a, A1, A2, A3, r in cases:
        assert StabilityTest(_system(n, a, A1, A2, A3))(r).feasible


@pytest.mark.parametrize("margin_tol", [float("nan"), "abc"])
def test_bad_margin_tol(ex41_system, margin_tol):
    with pytest.raises(ValidationError, match=r"margin_tol"):
        StabilityTest(ex41_system, margin_tol=margin_tol)
