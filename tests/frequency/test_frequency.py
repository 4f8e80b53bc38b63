"""Transfer function and L2 gain (krasovskii._judges.frequency)."""

import dataclasses
import json

import numpy as np
import pytest
import sympy as sp
from scipy import integrate

from krasovskii import DelaySystem, KernelBasis
from krasovskii._errors import ValidationError
from krasovskii._model.expressions import TAU
from krasovskii._judges.frequency import L2GainResult, l2_gain, transfer_function
from krasovskii._interface.files import example_path, read_system_file, to_json

K_PAPER = [[1.7839, -6.3792]]


@pytest.fixture(scope="module")
def ex421():
    return read_system_file(example_path("example_4_2_1")).system


@pytest.fixture(scope="module")
def closed(ex421):
    return ex421.closed_loop(K_PAPER)


def _kernel_functions(system):
    """m(t) from the basis' own expressions (sympy), independent of M and expm."""
    fs = [sp.lambdify(TAU, e, "math") for e in system.basis.expressions]
    return lambda t: np.array([float(f(t)) for f in fs])


def _G_quad(system, r, s):
    """G(s) with the kernel integrals by scipy.integrate.quad (independent of basis.laplace)."""
    s = complex(s)
    m = _kernel_functions(system)
    A3b, C3b = system.kernel_blocks("A3"), system.kernel_blocks("C3")

    def integral(f):
        # int e^{s t} f(t) dt for real f: the oscillation as a QAWO weight
        g = lambda t: np.exp(s.real * t) * f(t)
        opts = dict(limit=400, epsabs=1e-13, epsrel=1e-12)
        if s.imag == 0:
            return integrate.quad(g, -r, 0, **opts)[0]
        re = integrate.quad(g, -r, 0, weight="cos", wvar=s.imag, **opts)[0]
        im = integrate.quad(g, -r, 0, weight="sin", wvar=s.imag, **opts)[0]
        return re + 1j * im
    n = system.n
    A = (system.A1 + system.A2 * np.exp(-s * r)).astype(complex)
    C = (system.C1 + system.C2 * np.exp(-s * r)).astype(complex)
    for a in range(n):
        for b in range(n):
            A[a, b] += integral(lambda t: m(t) @ A3b[:, a, b])
    for c in range(system.m):
        for b in range(n):
            C[c, b] += integral(lambda t: m(t) @ C3b[:, c, b])
    return C @ np.linalg.solve(s * np.eye(n) - A, system.B2) + system.D2


# ---------------------------------------------------------------- transfer function
@pytest.mark.parametrize("s", [0.0, 2.5j, 0.2 + 17j, 20j, -1 + 20j, -1 - 20j, 1.0 - 3j, 170j])
def test_transfer_function_against_quadrature(closed, s):
    G = transfer_function(closed, 1.0, s)
    assert G.shape == (2, 2)
    assert np.allclose(G, _G_quad(closed, 1.0, s), rtol=0, atol=1e-10)


def test_transfer_function_is_vectorised(closed):
    s = np.array([[0.1j, 1j], [10j, 100j]])
    G = transfer_function(closed, 1.0, s)
    assert G.shape == (2, 2, 2, 2)
    for idx in np.ndindex(2, 2):
        assert np.allclose(G[idx], transfer_function(closed, 1.0, s[idx]), atol=1e-14)


def test_transfer_function_tends_to_D2(closed):
    G = transfer_function(closed, 1.0, 1e7j)
    assert np.allclose(G, closed.D2, atol=1e-6)


def test_transfer_function_polynomial_basis():
    basis = KernelBasis.legendre(2, 0.7)
    sys = DelaySystem(A1=[[-2.0]], A2=[[0.4]], A3=[[0.3, -0.2, 0.5]], B2=[[1.0]],
                      C1=[[1.0]], C3=[[0.1, 0.2, -0.3]], D2=[[0.05]], basis=basis)
    for s in [0.0, 1.5j, -0.5 + 4j]:
        assert np.allclose(transfer_function(sys, 0.7, s), _G_quad(sys, 0.7, s), atol=1e-10)


# ---------------------------------------------------------------- L2 gain
def test_example_4_2_1_closed_loop_gain_and_its_high_frequency_peak(closed):
    res = l2_gain(closed, 1.0)
    assert res.status == "ok"
    assert res.gain == pytest.approx(0.26778, abs=1e-5)
    assert 150 < res.peak_frequency < 190
    limit = np.linalg.svd(closed.D2, compute_uv=False)[0]
    assert res.limit == pytest.approx(limit, rel=1e-14)
    assert res.gain > limit + 5e-5  # the peak is above sigma_max(D2) = 0.26770
    # it is reached: sigma_max(G) at the reported frequency
    g = np.linalg.svd(transfer_function(closed, 1.0, 1j * res.peak_frequency), compute_uv=False)[0]
    assert g == pytest.approx(res.gain, abs=1e-14)


def test_example_4_2_1_gain_against_a_brute_force_grid(closed):
    res = l2_gain(closed, 1.0)
    w = np.linspace(0.0, 600.0, 120001)
    g = np.linalg.svd(transfer_function(closed, 1.0, 1j * w), compute_uv=False)[:, 0]
    assert res.gain >= g.max() - 1e-12
    assert res.gain <= g.max() + 1e-7


def test_first_order_delay_free_gain_at_zero_frequency():
    # G(s) = 1/(s + 1): H-infinity norm 1 at w = 0
    sys = DelaySystem(A1=[[-1.0]], B2=[[1.0]], C1=[[1.0]], D2=[[0.0]])
    res = l2_gain(sys, 1.0)
    assert res.status == "ok"
    assert res.gain == pytest.approx(1.0, abs=1e-12)
    assert res.peak_frequency == pytest.approx(0.0, abs=1e-6)


def test_lightly_damped_resonance_is_not_missed():
    # G(s) = 1/(s^2 + 2 zeta s + 1): peak 1/(2 zeta sqrt(1 - zeta^2)) at sqrt(1 - 2 zeta^2),
    # width ~ zeta = 1e-4, far narrower than the grid
    zeta = 1e-4
    sys = DelaySystem(A1=[[0.0, 1.0], [-1.0, -2 * zeta]], B2=[[0.0], [1.0]],
                      C1=[[1.0, 0.0]], D2=[[0.0]])
    res = l2_gain(sys, 0.5)
    assert res.gain == pytest.approx(1 / (2 * zeta * np.sqrt(1 - zeta ** 2)), rel=1e-9)
    assert res.peak_frequency == pytest.approx(np.sqrt(1 - 2 * zeta ** 2), abs=1e-6)


def test_supremum_at_infinity():
    # G(s) = s/(s + 1) = 1 - 1/(s + 1): |G(i w)| < 1 for every finite w, -> 1
    sys = DelaySystem(A1=[[-1.0]], B2=[[1.0]], C1=[[-1.0]], D2=[[1.0]])
    res = l2_gain(sys, 1.0)
    assert res.gain == pytest.approx(1.0, abs=1e-12)
    assert np.isinf(res.peak_frequency)
    assert res.status == "ok"


def test_delayed_output_has_the_undelayed_gain():
    # z = x(t - r), x' = -2 x + w: |G(i w)| = 1/|i w + 2|, sup 1/2 at w = 0
    sys = DelaySystem(A1=[[-2.0]], B2=[[1.0]], C2=[[1.0]])
    res = l2_gain(sys, 3.0)
    assert res.gain == pytest.approx(0.5, abs=1e-12)
    assert res.peak_frequency == pytest.approx(0.0, abs=1e-6)


def test_distributed_delay_gain_against_brute_force():
    basis = KernelBasis.from_expressions(["1", "sin(5*tau)", "cos(5*tau)"])
    sys = DelaySystem(A1=[[-1.5, 0.3], [0.0, -0.8]], A2=[[0.2, 0.0], [0.4, -0.3]],
                      A3=[[0.1, 0.0, 0.3, 0.1, -0.5, 0.0], [0.0, 0.2, 0.0, 0.4, 0.1, -0.2]],
                      B2=[[1.0], [0.5]], C1=[[1.0, -1.0]], C2=[[0.3, 0.0]],
                      C3=[[0.0, 0.1, 0.2, 0.0, 0.0, 0.1]], D2=[[0.1]], basis=basis)
    r = 1.2
    res = l2_gain(sys, r)
    assert res.status == "ok"
    w = np.linspace(0.0, 200.0, 80001)
    g = np.abs(transfer_function(sys, r, 1j * w)[:, 0, 0])
    assert g.max() - 1e-12 <= res.gain <= g.max() + 1e-6


def test_gain_is_at_least_sigma_max_D2(closed):
    rng = np.random.default_rng(1)
    for _ in range(3):
        sys = DelaySystem(A1=-3 * np.eye(2) + 0.3 * rng.standard_normal((2, 2)),
                          A2=0.3 * rng.standard_normal((2, 2)), B2=rng.standard_normal((2, 2)),
                          C1=rng.standard_normal((2, 2)), C2=rng.standard_normal((2, 2)),
                          D2=rng.standard_normal((2, 2)))
        res = l2_gain(sys, 0.7)
        assert res.gain >= np.linalg.svd(sys.D2, compute_uv=False)[0] - 1e-15
    res = l2_gain(closed, 1.0)
    assert res.gain >= res.limit


def test_unstable_system_has_infinite_gain(ex421):
    res = l2_gain(ex421, 1.0)  # open loop: real root +0.7128
    assert res.status == "unstable"
    assert np.isinf(res.gain)
    assert res.abscissa == pytest.approx(0.7128, abs=5e-5)
    assert json.loads(to_json(res.to_dict()))["gain"] is None


def test_result_is_frozen_and_json_ready(closed):
    res = l2_gain(closed, 1.0)
    assert isinstance(res, L2GainResult)
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.gain = 0.0
    d = json.loads(json.dumps(res.to_dict()))
    assert d["gain"] == pytest.approx(res.gain)
    assert d["status"] == "ok"
    assert "L2 gain" in str(res)


@pytest.mark.parametrize("r", [0, -1.0, float("nan"), float("inf"), "x"])
def test_bad_delay_is_rejected(closed, r):
    with pytest.raises(ValidationError, match="r:"):
        l2_gain(closed, r)
    with pytest.raises(ValidationError, match="r:"):
        transfer_function(closed, r, 1j)


def test_high_frequency_envelope_bounds_the_gain(closed):
    # F(w, z) with z free on the unit circle: max_z sigma_max F >= sigma_max G(i w)
    from krasovskii._judges.frequency.transfer import Channel
    ch = Channel(closed, 1.0)
    w = np.linspace(400.0, 460.0, 301)
    f, _ = ch.envelope(w)
    g = ch.gain_at(w)
    assert np.all(f >= g - 1e-15)
    # and the envelope is tight: within one period some frequency comes close to it
    assert np.max(g) > np.max(f) - 1e-6
