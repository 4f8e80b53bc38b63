"""Tests of krasovskii._judges.simulation: the method of steps with the exact distributed term (27)."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest
import scipy.integrate as si

from krasovskii import DelaySystem, IntegratorOptions, KernelBasis
from krasovskii._errors import ExpressionError, ValidationError
from krasovskii._judges.simulation import (SimulationResult, disturbance_from_expressions,
                                 l2_gain_estimate, simulate, worst_case_sinusoid)

K_PAPER = [[1.7839, -6.3792]]  # Example 4.2.1, Theorem 1
GAMMA_PAPER = 0.3468  # certified L2 gain bound of that design
TRUE_L2_GAIN = 0.26778  # PAPER-NOTES: sup sigma_max of the closed loop at r = 1
ABSCISSA_421 = -0.1606  # PAPER-NOTES: closed-loop rightmost pair -0.1606 +- 1.559i


@pytest.fixture(scope="module")
def cl421(ex421_system):
    """Closed loop of 4.2.1 from phi = [1, -1] at the default tolerances, T = 32."""
    return simulate(ex421_system, 1.0, 32.0, K=K_PAPER, history=[1.0, -1.0])


def _local_maxima(t, y):
    i = np.where((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:]))[0] + 1
    return t[i], y[i]


# ---------------------------------------------------------------------------- Example 4.2.1
def test_closed_loop_421_envelope_rate(cl421):
    t = np.linspace(10.0, 32.0, 22001)
    nx = np.linalg.norm(cl421.state_at(t), axis=1)
    tm, ym = _local_maxima(t, nx)
    assert tm.size >= 8
    rate = np.polyfit(tm, np.log(ym), 1)[0]
    assert rate == pytest.approx(ABSCISSA_421, abs=3e-3)
    assert cl421.final_norm < 1e-2 * np.linalg.norm([1.0, -1.0])


def test_closed_loop_421_tolerances_agree(ex421_system, cl421):
    ref = simulate(ex421_system, 1.0, 8.0, K=K_PAPER, history=[1.0, -1.0], t_eval=[8.0],
                   integrator=IntegratorOptions(rtol=1e-12, atol=1e-14))
    t = np.linspace(0.0, 8.0, 801)
    xa, xb = cl421.state_at(t), ref.state_at(t)
    assert np.max(np.abs(xa - xb)) <= 1e-8 * np.max(np.abs(xb))
    za, zb = cl421.zeta_at(t), ref.zeta_at(t)
    assert np.max(np.abs(za - zb)) <= 1e-8 * np.max(np.abs(zb))


def test_result_shapes_and_dict(cl421, ex421_system):
    n, rho, m = ex421_system.n, ex421_system.rho, ex421_system.m
    assert isinstance(cl421, SimulationResult)
    assert cl421.t[0] == 0.0 and cl421.t[-1] == 32.0
    assert cl421.x.shape == (cl421.t.size, n)
    assert cl421.zeta.shape == (cl421.t.size, n * rho)
    assert cl421.z.shape == (cl421.t.size, m)
    assert not cl421.x.flags.writeable
    np.testing.assert_allclose(cl421.x[0], [1.0, -1.0])
    d = cl421.to_dict()
    assert set(d) == {"t", "x", "z", "final_norm", "status", "why"}
    assert d["final_norm"] == pytest.approx(np.linalg.norm(cl421.x[-1]))
    json.dumps(d)
    assert cl421.state_at(1.5).shape == (n,)
    assert cl421.state_at([1.5, 2.5]).shape == (2, n)
    np.testing.assert_allclose(cl421.state_at([-1.0, -0.3]), [[1.0, -1.0]] * 2)
    assert "segments" in str(cl421)


def test_zeta_matches_quadrature_of_stored_x(cl421, ex421_system):
    """zeta(t), integrated with eq (27), equals int (m(tau) (x) I) x(t + tau) dtau."""
    basis, r = ex421_system.basis, 1.0
    for t in (0.0, 0.4, 1.0, 2.7, 13.3, 32.0):
        direct, err = si.quad_vec(lambda tau: np.kron(basis(tau), cl421.state_at(t + tau)),
                                  -r, 0.0, epsabs=1e-13, epsrel=1e-12,
                                  points=[-(t % r)] if 0 < t % r < r else None)
        np.testing.assert_allclose(cl421.zeta_at(t), direct, rtol=0, atol=1e-9)


def test_output_z_formula(ex421_system):
    s = ex421_system

    def w(t):
        return np.array([np.sin(2.0 * t), 0.5 * np.cos(t)])

    res = simulate(s, 1.0, 3.0, K=K_PAPER, w=w, history=[0.3, 0.2],
                   t_eval=np.linspace(0, 3, 31))
    cl = s.closed_loop(K_PAPER)
    x, zeta = res.x, res.zeta
    xd = res.state_at(res.t - 1.0)
    W = np.array([w(t) for t in res.t])
    z = x @ cl.C1.T + xd @ cl.C2.T + zeta @ cl.C3.T + W @ cl.D2.T
    np.testing.assert_allclose(res.z, z, atol=1e-13)
    np.testing.assert_allclose(res.output_at(res.t[7]), z[7], atol=1e-13)
    assert "z" in res.to_dict()


def test_no_output_gives_none(ex41_system):
    res = simulate(ex41_system, 0.13, 0.5, history=1.0)
    assert res.z is None and res.output_at(0.2) is None
    assert "z" not in res.to_dict()


# ---------------------------------------------------------------------------- analytic
def test_scalar_discrete_delay_first_segment():
    a, b, r, phi = -0.7, 0.45, 1.3, 2.0
    s = DelaySystem(A1=[[a]], A2=[[b]])
    t = np.linspace(0.0, r, 27)
    res = simulate(s, r, r, history=phi, t_eval=t)
    exact = (phi + b * phi / a) * np.exp(a * t) - b * phi / a
    np.testing.assert_allclose(res.x[:, 0], exact, rtol=1e-10, atol=1e-12)


def test_pure_delay_several_segments():
    """x' = -x(t - 1), phi = 1:  x(t) = sum_k (-1)^k (t - (k - 1))^k / k! (t > k - 1)."""
    s = DelaySystem(A1=[[0.0]], A2=[[-1.0]])
    t = np.linspace(0.0, 5.0, 101)
    res = simulate(s, 1.0, 5.0, history=1.0, t_eval=t)

    def exact(tt):
        return sum((-(tt - (k - 1))) ** k / math.factorial(k)
                   for k in range(int(np.floor(tt)) + 2) if tt - (k - 1) > 0)

    np.testing.assert_allclose(res.x[:, 0], [exact(tt) for tt in t], rtol=1e-10, atol=1e-11)


def test_distributed_term_first_segment():
    """x' = c int_{-r}^0 x(t + tau) dtau, phi = 1: on [0, r], x'' = c (x - 1),
    x(0) = 1, x'(0) = c r, so x = 1 + sqrt(c) r sinh(sqrt(c) t)."""
    c, r = 0.8, 0.9
    s = DelaySystem(A1=[[0.0]], A3=[[c]], basis=KernelBasis.from_expressions(["1"]))
    t = np.linspace(0.0, r, 19)
    res = simulate(s, r, r, history=1.0, t_eval=t)
    exact = 1.0 + math.sqrt(c) * r * np.sinh(math.sqrt(c) * t)
    np.testing.assert_allclose(res.x[:, 0], exact, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(res.zeta[0], [r])  # zeta(0) = int phi, exact


# ---------------------------------------------------------------------------- Example 4.1
@pytest.mark.parametrize("r, T, rate", [(0.13, 30.0, -0.02208026), (0.3, 15.0, 0.52054906)],
                         ids=["stable r=0.13", "unstable r=0.3"])
def test_example_41_decays_and_grows(ex41_system, r, T, rate):
    res = simulate(ex41_system, r, T, history=1.0,
                   integrator=IntegratorOptions(rtol=1e-9, atol=1e-12))
    t = np.linspace(T / 2, T, 500)
    x = np.abs(res.state_at(t)[:, 0])
    fitted = np.polyfit(t, np.log(x), 1)[0]
    assert fitted == pytest.approx(rate, abs=1e-4)
    if rate < 0:
        assert res.final_norm < 0.6
    else:
        assert res.final_norm > 100.0


# ---------------------------------------------------------------------------- histories
def test_history_forms_agree():
    """A cubic history given as a callable, and as samples (the spline reproduces it)."""
    s = DelaySystem(A1=[[-0.2, 0.3], [0.0, -0.5]], A2=[[0.1, 0.0], [0.2, -0.3]],
                    A3=[[0.2, 0.0, -0.1, 0.05], [0.0, 0.1, 0.0, 0.2]],
                    basis=KernelBasis.from_expressions(["1", "tau"]))
    r = 0.8

    def phi(tau):
        return np.array([1.0 + tau ** 3, 0.5 - tau])

    grid = np.linspace(-r, 0.0, 9)
    samples = np.array([phi(g) for g in grid])
    a = simulate(s, r, 3.0, history=phi)
    b = simulate(s, r, 3.0, history=samples)
    c = simulate(s, r, 3.0, history=samples, history_grid=grid)
    np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(c.x, a.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.state_at(-0.5), phi(-0.5))
    # zeta(0) by quadrature: int (m (x) I) phi with m = [1, tau]
    z0 = np.array([-r ** 4 / 4 + r, 0.5 * r + r ** 2 / 2,
                   -r ** 2 / 2 + r ** 5 / 5, -0.25 * r ** 2 - r ** 3 / 3])
    np.testing.assert_allclose(a.zeta[0], z0, rtol=1e-10)


def test_resync_for_decaying_basis():
    """m = exp(-3 tau): -M = 3 makes eq (27) amplify rounding; zeta is re-synchronised."""
    s = DelaySystem(A1=[[-1.0]], A3=[[0.05]], basis=KernelBasis.from_expressions(["exp(-3*tau)"]))
    r = 1.0
    res = simulate(s, r, 12.0, history=1.0)
    assert res.stats["resync"] is True
    t = 11.5
    direct, _ = si.quad_vec(lambda tau: np.exp(-3 * tau) * res.state_at(t + tau), -r, 0.0,
                            epsabs=1e-15, epsrel=1e-12, points=[-0.5])
    assert res.zeta_at(t)[0] == pytest.approx(direct[0], rel=1e-8)


# ---------------------------------------------------------------------------- validation
@pytest.mark.parametrize("kwargs, match", [
    ({"r": 0.0}, r"^r: expected a positive number"),
    ({"r": -1.0}, r"^r: expected a positive number"),
    ({"T": 0.0}, r"^T: expected a positive number"),
    ({"T": "long"}, r"^T: expected a real number"),
    ({"history": [1.0, 2.0, 3.0]}, r"^history: expected .* got shape \(3,\)"),
    ({"history": lambda tau: [1.0, 2.0, 3.0]},
     r"^history: expected phi\(tau\) to return shape \(2,\)"),
    ({"history": [[1, 2], [3, 4]], "history_grid": [-1.0, 0.5]},
     r"^history_grid: expected times from -r"),
    ({"history": "abc"}, r"^history: expected"),
    ({"w": lambda t: [1.0]}, r"^w: expected w\(t\) to return shape \(2,\)"),
    ({"w": 3.0}, r"^w: expected a callable"),
    ({"u": lambda t: [0.0], "K": K_PAPER}, r"^u: give either"),
    ({"u": lambda t: [0.0, 1.0]}, r"^u: expected u\(t\) to return shape \(1,\)"),
    ({"K": [[1.0, 2.0, 3.0]]}, r"^K: expected shape \(1, 2\)"),
    ({"t_eval": [0.0, 5.0]}, r"^t_eval: expected times in \[0, T\]"),
    ({"t_eval": [1.0, 0.5]}, r"^t_eval: expected non-decreasing"),
    ({"integrator": {"rtol": -1e-3}}, r"^rtol: expected a positive number"),
], ids=lambda v: None if isinstance(v, dict) else "")
def test_validation_errors(ex421_system, kwargs, match):
    args = {"r": 1.0, "T": 2.0}
    args.update(kwargs)
    r, T = args.pop("r"), args.pop("T")
    with pytest.raises(ValidationError, match=match):
        if isinstance(args.get("integrator"), dict):  # the options refuse it when built
            args["integrator"] = IntegratorOptions(**args["integrator"])
        simulate(ex421_system, r, T, **args)


def test_validation_system_and_missing_channels(ex41_system):
    with pytest.raises(ValidationError, match=r"^system: expected a DelaySystem"):
        simulate("not a system", 1.0, 1.0)
    with pytest.raises(ValidationError, match=r"^w: the system has no disturbance"):
        simulate(ex41_system, 0.13, 1.0, w=lambda t: [0.0])
    with pytest.raises(ValidationError, match=r"^K: the system has no control input"):
        simulate(ex41_system, 0.13, 1.0, K=[[1.0]])
    with pytest.raises(ValidationError, match=r"^system: no disturbance input"):
        l2_gain_estimate(ex41_system, 0.13, lambda t: [1.0], 1.0)


def test_wrong_shape_later_in_time_is_reported(ex421_system):
    def w(t):
        return np.zeros(2) if t < 0.5 else np.zeros(3)

    with pytest.raises(ValidationError, match=r"^w: expected w\(t\) to return shape \(2,\)"):
        simulate(ex421_system, 1.0, 1.0, K=K_PAPER, w=w)


# ---------------------------------------------------------------------------- L2 gain
def test_l2_gain_estimate_below_certified_gamma(ex421_system):
    w = disturbance_from_expressions(["sin(1.5*t)", "cos(1.5*t)"])
    g = l2_gain_estimate(ex421_system, 1.0, w, 15.0, K=K_PAPER, rtol=1e-6, atol=1e-10)
    assert 0.05 < g <= TRUE_L2_GAIN <= GAMMA_PAPER


def test_worst_case_sinusoid_approaches_true_gain(ex421_system):
    res = worst_case_sinusoid(ex421_system, 1.0, K=K_PAPER, T=5.0, candidates=1)
    assert res.ratio <= TRUE_L2_GAIN + 1e-6
    assert res.ratio >= 0.99 * TRUE_L2_GAIN
    assert res.ratio <= GAMMA_PAPER
    assert res.peak_gain == pytest.approx(TRUE_L2_GAIN, abs=2e-5)
    assert res.frequency > 0 and res.direction.shape == (2,)
    json.dumps(res.to_dict())


# ---------------------------------------------------------------------------- expressions
def test_disturbance_from_expressions_values():
    w = disturbance_from_expressions('["sin(2*t)", "0.5*exp(-t)", "3"]')
    np.testing.assert_allclose(w(0.7), [np.sin(1.4), 0.5 * np.exp(-0.7), 3.0])
    assert w(np.array([0.0, 1.0])).shape == (2, 3)
    w2 = disturbance_from_expressions(["t^2", 1.5], q=2)
    np.testing.assert_allclose(w2(2.0), [4.0, 1.5])
    with pytest.raises(ValidationError, match=r"^disturbance: expected 2 expressions"):
        disturbance_from_expressions(["t"], q=2)
    with pytest.raises(ValidationError, match=r"^disturbance: expected a JSON list"):
        disturbance_from_expressions("[sin(t)")
    with pytest.raises(ExpressionError, match=r"^disturbance\[0\]: the name 'tau'"):
        disturbance_from_expressions(["tau"])


@pytest.mark.parametrize("bad", [
    "__import__('os').system('touch pwned')",
    "t.__class__",
    "lambda: 0",
    "open('pwned', 'w')",
])
def test_disturbance_rejects_code(tmp_path, monkeypatch, bad):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ExpressionError, match=r"^disturbance\[1\]"):
        disturbance_from_expressions(json.dumps(["sin(t)", bad]))
    assert not os.path.exists(tmp_path / "pwned")


def test_disturbance_drives_simulation(ex421_system):
    w = disturbance_from_expressions(["sin(t)", "0"])
    res = simulate(ex421_system, 1.0, 2.0, K=K_PAPER, w=w)
    assert np.max(np.abs(res.x)) > 0


# ---------------------------------------------------------------------------- plot
@pytest.mark.plot
def test_plot_to_path(tmp_path, ex41_system):
    pytest.importorskip("matplotlib")
    res = simulate(ex41_system, 0.13, 1.0, history=1.0)
    out = tmp_path / "sim.png"
    ax = res.plot(path=out)
    assert out.exists() and out.stat().st_size > 0
    assert ax.get_xlabel() == "t"


def test_solver_failure_carries_partial_result(ex421_system):
    from krasovskii._errors import SolverFailure

    def w(t):
        return np.array([np.nan if t > 2.5 else 0.0, 0.0])

    with pytest.raises(SolverFailure, match=r"failed on \[2, 3\].*w\(t\) is not finite") as info:
        simulate(ex421_system, 1.0, 5.0, K=K_PAPER, w=w,
                 integrator=IntegratorOptions(rtol=1e-6, atol=1e-9))
    assert info.value.result is not None and info.value.result.T == 2.0
