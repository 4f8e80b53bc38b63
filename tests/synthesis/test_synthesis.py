"""Theorem 1 / Theorem 2 synthesis, re-certification, tuning (Examples 4.2.1, 4.2.2)."""

import numpy as np
import pytest
from dataclasses import replace

from krasovskii._tasks.dissipativity import analyze_dissipativity
from krasovskii._judges.frequency import l2_gain, transfer_function
from krasovskii._interface.files import example_path, read_system_file
from krasovskii._paper import EXAMPLE_4_2_1, EXAMPLE_4_2_2
from krasovskii._tasks.results import Verdict
from krasovskii._judges.spectrum import spectral_abscissa
from krasovskii._model.supply import SupplyRate
from krasovskii._tasks.options import Problem, TuningOptions
from krasovskii._tasks.synthesis import synthesize


@pytest.fixture(scope="module")
def s421():
    return read_system_file(example_path("example_4_2_1")).system


@pytest.fixture(scope="module")
def f422():
    return read_system_file(example_path("example_4_2_2"))


@pytest.fixture(scope="module")
def design421(s421):
    return synthesize(s421, 1.0)


@pytest.fixture(scope="module")
def design422(f422):  # the paper's Theorem 2: one multiplier kappa_2 for all blocks
    return synthesize(f422.system, 1.0, uncertainty=f422.uncertainty,
                      tune=TuningOptions(search=False, multipliers="single"))


def test_theorem1_reproduces_example_4_2_1(s421, design421):
    res = design421
    assert spectral_abscissa(s421, 1.0) > 0.5  # open loop unstable (about +0.7128)
    assert res.verdict == Verdict.FEASIBLE and res.certified
    assert abs(res.gamma_design - EXAMPLE_4_2_1["gamma_independent"]) < 1e-3
    assert res.closed_loop_abscissa < -0.15
    assert res.closed_loop_l2_gain < res.gamma <= res.gamma_design
    assert res.decision_variables == 49
    assert all(c.holds for c in res.checks)
    # K = V X^{-1} is close to the paper's, but the optimum is flat: compare loosely
    assert np.allclose(res.K, EXAMPLE_4_2_1["K_paper"], rtol=0.05)


def test_theorem2_reproduces_example_4_2_2(f422, design422):
    res = design422
    assert res.certified and res.robust
    assert abs(res.gamma_design - EXAMPLE_4_2_2["gamma_independent"]) < 5e-3
    assert res.closed_loop_abscissa < -0.15


def test_robust_design_holds_for_sampled_boundary_uncertainty(f422, design422):
    s, unc, K, gamma = f422.system, f422.uncertainty, design422.K, design422.gamma
    rng = np.random.default_rng(12345)
    worst = 0.0
    for _ in range(50):
        sp = unc.perturbed(s, unc.sample(rng, boundary=True)).closed_loop(K)
        assert spectral_abscissa(sp, 1.0) < 0
        g = l2_gain(sp, 1.0).gain
        worst = max(worst, g)
        assert g < gamma
    assert worst > 0.2  # the samples do move the gain


def test_l2_gain_floor_and_tuning_beyond_the_paper(s421):
    # no controller can beat sigma_max(D2): the closed loop tends to D2 as w -> infinity
    floor = np.linalg.norm(s421.D2, 2)
    assert floor == pytest.approx(EXAMPLE_4_2_1["sigma_max_D2"], abs=1e-4)
    res = synthesize(s421, 1.0, tune=TuningOptions(budget=20, rounds=2))
    assert res.certified
    assert res.closed_loop_l2_gain >= floor - 1e-9
    assert res.gamma >= res.closed_loop_l2_gain
    assert res.gamma <= 1.02 * res.closed_loop_l2_gain  # within 2% of the true gain
    assert res.gamma < 0.271 < EXAMPLE_4_2_1["gamma_paper"]


def test_explicit_tuning_factors_and_eps_validation(s421):
    res = synthesize(s421, 1.0, tune=TuningOptions(False, 1.0, 0.1, [0.0, 0.0, 0.0]),
                     check=False)
    assert res.verdict == Verdict.FEASIBLE
    from krasovskii._errors import ValidationError
    with pytest.raises(ValidationError, match="eps: expected 3 values"):
        synthesize(s421, 1.0, tune=TuningOptions(False, eps=[0.1, 0.2]))


@pytest.fixture(scope="module")
def square_system(s421):
    # m = q = 2 with D2 = I, so that passivity is attainable
    return replace(s421, D2=np.eye(2))


def _passive_on_grid(system, K, r):
    cl = system.closed_loop(K)
    w = np.concatenate([[0.0], np.logspace(-3, 3, 400)])
    G = transfer_function(cl, r, 1j * w)
    return min(np.linalg.eigvalsh(g + g.conj().T)[0] for g in G)


def test_passivity_design_is_rechecked(square_system):
    res = synthesize(Problem(square_system, supply=SupplyRate.passivity()), 1.0)
    assert res.verdict == Verdict.FEASIBLE and res.certified and res.gamma is None
    assert res.closed_loop_abscissa < 0
    a = analyze_dissipativity(square_system.closed_loop(res.K), 1.0, supply=SupplyRate.passivity())
    assert a.certified
    # independent: G(iw) + G(iw)^H >= 0 on a frequency grid (positive real)
    assert _passive_on_grid(square_system, res.K, 1.0) > 0


def test_sector_design_and_infeasible_status(s421, square_system):
    res = synthesize(Problem(square_system, supply=SupplyRate.sector(0.0, 5.0)), 1.0)
    assert res.certified
    assert analyze_dissipativity(square_system.closed_loop(res.K), 1.0,
                                 supply=SupplyRate.sector(0.0, 5.0)).certified
    # sector [-1, 1] means gain <= 1: attainable for 4.2.1
    res = synthesize(Problem(s421, supply=SupplyRate.sector(-1.0, 1.0)), 1.0)
    assert res.certified and l2_gain(s421.closed_loop(res.K), 1.0).gain <= 1.0
    # sector [-0.2, 0.2] means gain <= 0.2 < sigma_max(D2): impossible -> a status, no exception
    bad = synthesize(Problem(s421, supply=SupplyRate.sector(-0.2, 0.2)), 1.0)
    assert bad.verdict == Verdict.INFEASIBLE and bad.K is None and not bad.certified
    assert bad.to_dict()["certified"] is False
