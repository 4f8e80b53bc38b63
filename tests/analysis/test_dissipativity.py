"""Dissipativity analysis (33)+(49) and robust analysis (67)+(59)."""

import numpy as np
import pytest
from dataclasses import replace

from krasovskii import DelaySystem
from krasovskii._tasks.dissipativity import analyze_dissipativity, analyze_robust_dissipativity
from krasovskii._tasks.options import SolverOptions
from krasovskii._interface.files import example_path, read_system_file
from krasovskii._paper import EXAMPLE_4_2_1
from krasovskii._tasks.results import Verdict
from krasovskii._model.supply import SupplyRate


@pytest.fixture(scope="module")
def s421():
    return read_system_file(example_path("example_4_2_1")).system


def test_delay_free_first_order_gain_is_exact():
    # x' = -x + w, z = x: H-infinity norm 1 at w = 0 (analytic); the LMI is the bounded-real
    # lemma here and non-conservative.
    d = DelaySystem(A1=[[-1.0]], B2=[[1.0]], C1=[[1.0]], D2=[[0.0]])
    res = analyze_dissipativity(d, 0.5)
    assert res.certified and res.verdict == Verdict.FEASIBLE
    assert res.gamma == pytest.approx(1.0, abs=1e-4)
    assert res.gamma >= 1.0 - 1e-7


def test_discrete_delay_gain_bound_is_valid():
    # x' = -2x + x(t-r) + w, z = x: |G(iw)| <= |G(0)| = 1 for this system (analytic peak at 0)
    d = DelaySystem(A1=[[-2.0]], A2=[[1.0]], B2=[[1.0]], C1=[[1.0]], D2=[[0.0]])
    res = analyze_dissipativity(d, 0.3)
    assert res.certified
    assert 1.0 - 1e-7 <= res.gamma < 1.05


def test_paper_gain_is_recertified_below_paper_gamma(s421):
    cl = s421.closed_loop(EXAMPLE_4_2_1["K_paper"])
    res = analyze_dissipativity(cl, 1.0)
    assert res.certified
    # above the true gain (independent, PAPER-NOTES), below the paper's design bound
    assert EXAMPLE_4_2_1["closed_loop_l2_gain_independent"] <= res.gamma < EXAMPLE_4_2_1["gamma_paper"]
    assert res.gamma == pytest.approx(0.2708, abs=5e-4)
    assert all(c.holds for c in res.checks)


def test_open_loop_of_4_2_1_is_not_dissipative(s421):
    res = analyze_dissipativity(s421, 1.0)
    assert res.verdict != Verdict.FEASIBLE and res.gamma is None and not res.certified


def test_fixed_gamma_and_passivity_verdicts():
    d = DelaySystem(A1=[[-1.0]], B2=[[1.0]], C1=[[1.0]], D2=[[0.0]])
    assert analyze_dissipativity(d, 0.5, supply=SupplyRate.l2_gain(1.1)).feasible
    assert not analyze_dissipativity(d, 0.5, supply=SupplyRate.l2_gain(0.9)).feasible
    # z = x + 0.1 w with x' = -x + w is positive real; z = -x + 0.1 w is not
    p = DelaySystem(A1=[[-1.0]], B2=[[1.0]], C1=[[1.0]], D2=[[0.1]])
    assert analyze_dissipativity(p, 0.5, supply=SupplyRate.passivity()).feasible
    assert not analyze_dissipativity(replace(p, C1=np.array([[-1.0]])), 0.5,
                                     supply=SupplyRate.passivity()).feasible


def test_engines_agree_on_gamma(s421):
    cl = s421.closed_loop(EXAMPLE_4_2_1["K_paper"])
    g1 = analyze_dissipativity(cl, 1.0, solver=SolverOptions(engine="direct")).gamma
    g2 = analyze_dissipativity(cl, 1.0, solver=SolverOptions(engine="cvxpy")).gamma
    assert g1 == pytest.approx(g2, rel=1e-4)


def test_robust_analysis_bounds_the_nominal_one():
    f = read_system_file(example_path("example_4_2_2"))
    K = [[3.2847, -16.7739]]
    rob = analyze_robust_dissipativity(f.system, 1.0, f.uncertainty, K=K)
    nom = analyze_dissipativity(f.system.closed_loop(K), 1.0)
    assert rob.certified and nom.certified
    assert rob.gamma > nom.gamma
    assert rob.gamma < 0.621  # the slack-free robust analysis beats the Theorem 2 bound
