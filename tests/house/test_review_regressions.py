"""Regressions for defects found in review (each test failed before its fix)."""

import numpy as np
import pytest

from krasovskii import DelaySystem, KernelBasis
from krasovskii._errors import DimensionError
from krasovskii._judges.frequency import l2_gain
from krasovskii._interface.files import example_path, read_system_file
from krasovskii._lmi.data import window_data
from krasovskii._tasks.results import Verdict
from krasovskii._tasks.stability import analyze_stability
from krasovskii._model.supply import SupplyRate
from krasovskii._tasks.options import Problem
from krasovskii._tasks.synthesis import synthesize


def benign_system():
    return DelaySystem(
        A1=[[-0.202, -0.955], [-0.07, 0.055]], A2=[[-0.059, -0.08], [0.402, 0.427]],
        A3=[[-0.365, 0.352, -0.517, -0.22], [-0.052, 0.033, -0.314, -0.217]],
        B1=[[0.077], [-0.693]], B2=[[-0.641], [0.666]], C1=[[0.932, -0.06], [0.018, -0.02]],
        C3=[[-0.045, -0.051, -0.104, 0.065], [-0.008, -0.014, 0.02, 0.053]],
        D1=[[0.2], [0.0]], D2=[[0.1], [0.0]],
        basis=KernelBasis.from_expressions(["1", "exp(-5*tau)"]))


def test_gamma_minimisation_is_certified_after_back_off():
    # the minimiser's point failed the float64 re-check by ~1e-7; it used to return K = None
    s = benign_system()
    res = synthesize(s, 0.1)
    assert res.verdict == Verdict.FEASIBLE and res.certified
    assert res.closed_loop_l2_gain <= res.gamma
    # a fixed gamma slightly above is certified too, and the bound is not loose
    assert res.gamma < 0.105


def test_fixed_gamma_l2_design_reports_its_gamma_and_is_checked():
    s = read_system_file(example_path("example_4_2_1")).system
    res = synthesize(Problem(s, supply=SupplyRate.l2_gain(0.5)), 1.0)
    assert res.gamma == 0.5 and res.gamma_design == 0.5 and res.certified
    assert res.closed_loop_l2_gain < 0.5


def test_theorem2_without_input_is_a_clear_error():
    f = read_system_file(example_path("example_4_2_2"))
    from dataclasses import replace
    s = replace(f.system, B1=np.zeros((2, 0)), D1=np.zeros((2, 0)))
    with pytest.raises(DimensionError, match="B1: synthesis needs a control input"):
        synthesize(s, 1.0, uncertainty=None)


def test_no_certificate_rests_on_F_equal_identity_for_short_windows():
    # x' = -x + 0.3 int x, basis [1]: unstable at r = 5 (abscissa > 0), never certified
    s = DelaySystem(A1=[[-1.0]], A3=[[0.3]], basis=KernelBasis.from_expressions(["1"]))
    assert not analyze_stability(s, 5.0).feasible
    # nearly dependent functions on a tiny window: F is kept exact for the rounded basis
    b = KernelBasis.from_expressions(["1", "sin(12*tau)", "cos(12*tau)"])
    s41 = DelaySystem(A1=[[0.395]], A3=[[0, 0, -5]], basis=b)
    wd = window_data(s41, 1e-3)
    import mpmath
    with mpmath.workdps(50):  # independent: the Gram matrix of T m by quadrature
        fs = [lambda t: 1, lambda t: mpmath.sin(12 * t), lambda t: mpmath.cos(12 * t)]
        G = mpmath.matrix(3, 3)
        for i in range(3):
            for j in range(3):
                G[i, j] = mpmath.quad(lambda t: fs[i](t) * fs[j](t), [-1e-3, 0])
        T = mpmath.matrix(wd.T.tolist())
        Finv = np.array((T * G * T.T).tolist(), dtype=float)
    np.testing.assert_allclose(wd.F @ Finv, np.eye(3), atol=1e-9)
    # the analysis there agrees with the roots (stable near r = 0? no: 0.395 > 0)
    assert not analyze_stability(s41, 1e-3).feasible


def test_replaced_basis_has_its_own_cache():
    import dataclasses
    b1 = KernelBasis(M=[[-1.0]], m0=[1.0])
    b1.gram(1.0)
    b2 = dataclasses.replace(b1, M=[[-3.0]])
    # int_{-1}^0 e^{-6 tau} dtau = (e^6 - 1)/6 ; m(-1) = e^3  (closed forms)
    assert b2.gram(1.0)[0, 0] == pytest.approx((np.exp(6) - 1) / 6, rel=1e-12)
    assert b2.at_minus_r(1.0)[0] == pytest.approx(np.exp(3), rel=1e-12)


def test_short_entries_cannot_demand_huge_bases():
    import time
    from krasovskii._errors import ExpressionError, KernelError
    from krasovskii._model.kernels import derive_basis
    five = "(sin(tau)+sin(2.1*tau)+sin(3.3*tau)+sin(4.7*tau)+sin(5.9*tau))"
    t0 = time.perf_counter()
    for entry in (five + "**8", "((1+sin(tau))**64)**64", five + "**4"):
        with pytest.raises((ExpressionError, KernelError)):
            derive_basis([entry])
    assert time.perf_counter() - t0 < 10
    assert derive_basis(["tau**20"])[0].rho == 21  # powers of tau itself stay allowed


def test_abscissa_is_not_reported_stable_when_the_size_cap_is_hit():
    # an oscillator at 40 rad/s with a long delay, n = 4: N hits its cap before the result
    # is certified complete; the true abscissa is +0.0278 (unstable)
    from scipy.linalg import block_diag
    from krasovskii._judges.spectrum import spectral_abscissa
    w = 40.0
    r = 2 * np.pi * 64 / w
    A1 = block_diag([[-0.01, w], [-w, -0.01]], [[-1.0]], [[-1.0]])
    A2 = block_diag(0.05 * np.eye(2), [[0.1]], [[0.1]])
    s = DelaySystem(A1=A1, A2=A2, B2=np.ones((4, 1)), C1=np.ones((1, 4)))
    a = spectral_abscissa(s, r)
    assert not (a < 0)  # NaN ("unknown") or the true positive value, never "stable"
    g = l2_gain(s, r)
    assert g.gain == np.inf and g.status != "ok"
