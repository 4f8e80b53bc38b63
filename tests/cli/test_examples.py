"""The shipped examples: explicit bases and kernels-as-expressions give the same answers."""

import numpy as np
import pytest

from krasovskii._interface.files import example_path, read_system_file
from krasovskii._paper import exact_intervals_4_1
from krasovskii._tasks.stability import analyze_stability
from krasovskii._tasks.sweep import LMIJudge, SpectralJudge, stability_intervals
from krasovskii._tasks.synthesis import synthesize


def load(name):
    return read_system_file(example_path(name))


def test_example_4_1_forms_agree():
    a, b = load("example_4_1").system, load("example_4_1_expr").system
    assert b.rho == 3  # derived [1, sin 12 tau, cos 12 tau], the paper's (70)
    taus = np.linspace(-2.6, 0, 97)
    assert np.allclose(a.A3_tilde(taus), b.A3_tilde(taus), atol=1e-12)
    for r in (0.13, 0.3, 0.65, 1.0):
        ra, rb = analyze_stability(a, r), analyze_stability(b, r)
        assert ra.feasible == rb.feasible
        assert ra.decision_variables == rb.decision_variables == 12
    exact = exact_intervals_4_1(2)
    for judge in (LMIJudge, SpectralJudge):
        ia = stability_intervals(judge(a), 0.05, 0.7, tol=1e-5).intervals
        ib = stability_intervals(judge(b), 0.05, 0.7, tol=1e-5).intervals
        assert len(ia) == len(ib) == 2
        assert np.allclose(ia, ib, atol=2e-5)
        assert np.allclose(ia, exact, atol=1e-4)


@pytest.mark.parametrize("name", ["example_4_2_1", "example_4_2_2"])
def test_example_4_2_forms_agree(name):
    fa, fb = load(name), load(name + "_expr")
    taus = np.linspace(-1, 0, 101)
    assert np.allclose(fa.system.A3_tilde(taus), fb.system.A3_tilde(taus), atol=1e-12)
    assert np.allclose(fa.system.C3_tilde(taus), fb.system.C3_tilde(taus), atol=1e-12)
    robust = fa.uncertainty is not None
    ga = synthesize(fa.system, 1.0, uncertainty=fa.uncertainty, check=False)
    gb = synthesize(fb.system, 1.0, uncertainty=fb.uncertainty, check=False)
    assert ga.gamma_design == pytest.approx(gb.gamma_design, rel=1e-5)
    assert ga.gamma == pytest.approx(gb.gamma, rel=1e-5)
    assert ga.verdict == gb.verdict
    assert robust == (name == "example_4_2_2")
