"""The exact H2 norm (krasovskii._judges.frequency.h2, ``kr.h2_norm``) against independent
computations: the closed form of x' = -x(t - r) + b w, z = c x, the energy of simulated
impulse responses (a kernel), mpmath quadrature (several delays)."""

import json
import math

import mpmath as mp
import numpy as np
import pytest
from scipy.integrate import quad

import krasovskii as kr
from krasovskii._errors import ResultError, ValidationError

K_PAPER = [[1.7839, -6.3792]]


def closed_form(b, c, r):
    """||G||_2 of x' = -x(t - r) + b w, z = c x (Gumussoy & Michiels; PIETOOLS: 3.6724
    for b = c = 2, r = 0.5)."""
    return abs(b * c) * math.sqrt((1.0 + math.sin(r)) / (2.0 * math.cos(r)))


def scalar(b=2.0, c=2.0):
    return kr.DelaySystem(A1=[[0.0]], A2=[[-1.0]], B2=[[b]], C1=[[c]])


@pytest.mark.parametrize("r", [0.5, 0.1, 1.0, 1.5])
def test_scalar_delay_against_the_closed_form(r):
    res = kr.h2_norm(scalar(), r)
    exact = closed_form(2.0, 2.0, r)
    assert res.outcome == "ok" and res.status == kr.Status.COMPUTED and res.stable is True
    assert abs(res.h2_norm - exact) <= 1e-7 * exact
    # the estimate is honest (at least the true error) and within the requested accuracy
    assert abs(res.h2_norm - exact) <= res.h2_error_estimate <= 1e-8 * exact
    if r == 0.5:
        assert round(res.h2_norm, 4) == 3.6724  # the number PIETOOLS quotes


def test_scaling_and_the_result_protocol():
    a, b = kr.h2_norm(scalar(1.0, 1.0), 0.5), kr.h2_norm(scalar(3.0, -0.5), 0.5)
    assert b.h2_norm == pytest.approx(1.5 * a.h2_norm, rel=1e-9)
    d = a.to_dict()
    assert {"h2_norm", "h2_error_estimate", "stable", "status", "why"} <= set(d)
    assert d["status"] == "computed" and d["why"] == "" and d["delay"] == 0.5
    json.loads(kr.to_json(d))
    assert a.raise_for_status() is a
    assert "H2 norm at r = 0.5" in str(a)


@pytest.fixture(scope="module")
def plant():
    """Example 4.2.1's plant with D2 = 0 (its D2 != 0 makes every H2 norm infinite)."""
    s = kr.read_system_file(kr.example_path("example_4_2_1")).system
    return kr.DelaySystem(A1=s.A1, A2=s.A2, A3=s.A3, B1=s.B1, B2=s.B2, C1=s.C1, C2=s.C2,
                          C3=s.C3, D1=s.D1, basis=s.basis)


def impulse_energy(system, r, T):
    """sum_j int_0^T ||z||^2 dt of the responses to w = delta(t) e_j: x(0) = B2 e_j with
    a zero history, simulated (kr.simulate) and integrated by Gauss-Legendre on pieces of
    length r / 8 (z jumps at t = r, where x(t - r) leaves the history)."""
    xg, wg = np.polynomial.legendre.leggauss(40)
    total = 0.0
    for j in range(system.q):
        b = np.asarray(system.B2)[:, j].copy()
        sim = kr.simulate(system, r, T, history=lambda tau, b=b: b if tau >= 0 else 0 * b)
        h = r / 16.0
        mid = (2 * np.arange(int(round(T / (2 * h)))) + 1) * h
        t = (mid[:, None] + h * xg[None, :]).ravel()
        z2 = np.sum(np.asarray(sim.output_at(t)) ** 2, axis=1).reshape(mid.size, xg.size)
        total += h * float(np.sum(z2 @ wg))
    return total


def test_distributed_kernel_against_simulated_impulse_responses(plant):
    cl = plant.closed_loop(K_PAPER)
    res = kr.h2_norm(cl, 1.0)
    assert res.outcome == "ok" and res.stable and res.abscissa == pytest.approx(-0.1606, abs=1e-3)
    ref = math.sqrt(impulse_energy(cl, 1.0, 150.0))  # abscissa -0.16: e^{-0.32 T} negligible
    assert abs(res.h2_norm - ref) <= 1e-8 * ref
    assert res.h2_error_estimate <= 1e-8 * res.h2_norm
    # K= closes the same loop
    assert kr.h2_norm(plant, 1.0, K=K_PAPER).h2_norm == res.h2_norm


def test_several_delays_against_mpmath_quadrature():
    """x' = -x + 0.5 x(t-1) - 0.8 x(t-1.7) + w + 0.3 w(t-0.4), z = x + 0.2 x(t-0.4):
    G(s) = (1 + 0.3 e^{-0.4 s})(1 + 0.2 e^{-0.4 s}) / (s + 1 - 0.5 e^{-s} + 0.8 e^{-1.7 s})."""
    s = kr.DelaySystem(A1=[[-1.0]], B2=[[1.0]], C1=[[1.0]],
                       delays=(kr.DelayTerm(at="1", A=[[0.5]]),
                               kr.DelayTerm(at="1.7", A=[[-0.8]]),
                               kr.DelayTerm(at="0.4", B2=[[0.3]], C=[[0.2]])))
    res = kr.h2_norm(s, 1.0)
    assert res.outcome == "ok" and res.stable
    mp.mp.dps = 20

    def g2(w):
        sv = mp.mpc(0, w)
        num = (1 + 0.3 * mp.exp(-0.4 * sv)) * (1 + 0.2 * mp.exp(-0.4 * sv))
        return abs(num / (sv + 1 - 0.5 * mp.exp(-sv) + 0.8 * mp.exp(-1.7 * sv))) ** 2
    Wp = 400.0
    head = mp.quad(g2, list(np.linspace(0.0, Wp, 801)))
    # beyond Wp: |G|^2 = |N(w)|^2 / w^2 + O(w^-3) with N = 1 + 0.5 z + 0.06 z^2,
    # z = e^{-0.4 i w}; the w^-3 term has zero mean (products of sines and cosines), so
    # the rest is O(Wp^-3) ~ 1e-8: |N|^2 = c0 + 2 c1 cos(0.4 w) + 2 c2 cos(0.8 w) by QAWF
    a = np.array([1.0, 0.5, 0.06])
    c = [float(a @ a), a[0] * a[1] + a[1] * a[2], a[0] * a[2]]
    tail = c[0] / Wp + sum(2 * c[k] * quad(lambda w: w ** -2.0, Wp, np.inf, weight="cos",
                                            wvar=0.4 * k)[0] for k in (1, 2))
    ref = float(mp.sqrt((head + tail) / mp.pi))
    assert abs(res.h2_norm - ref) <= 1e-7 * ref


def test_shipped_two_delay_file():
    f = kr.read_system_file(kr.example_path("two_delays"))
    res = kr.h2_norm(f.system, 0.5)
    assert res.outcome == "ok" and res.h2_error_estimate <= 1e-8 * res.h2_norm
    # C1 B2 = 0: G = O(1/w^2), nothing left for the closed-form tail
    assert res.tail == 0.0
    # an independent quadrature of the same G (QUADPACK on pieces, tail O(1/W^3))
    G = lambda w: float(np.sum(np.abs(kr.transfer_function(f.system, 0.5, 1j * w)) ** 2))  # noqa: E731
    edges = np.linspace(0.0, 400.0, 401)
    I = sum(quad(G, a, b, epsabs=0, epsrel=1e-11)[0] for a, b in zip(edges[:-1], edges[1:]))
    assert math.sqrt(I / math.pi) == pytest.approx(res.h2_norm, rel=1e-6)


def test_feedthrough_makes_the_norm_infinite():
    s = kr.read_system_file(kr.example_path("example_4_2_1")).system  # D2 != 0
    res = kr.h2_norm(s.closed_loop(K_PAPER), 1.0)
    assert res.h2_norm == math.inf and res.outcome == "infinite" and res.stable is True
    assert res.status == kr.Status.COMPUTED and "D2 != 0" in res.why
    assert "infinite" in res.why and kr.to_json(res.to_dict())  # inf -> null


def test_unstable_is_undefined_and_says_why(plant):
    res = kr.h2_norm(plant, 1.0)  # the open loop: a real root near +0.71
    assert math.isnan(res.h2_norm) and res.stable is False and res.outcome == "unstable"
    assert res.status == kr.Status.UNSTABLE and "undefined" in res.why
    assert "Re s >= 0" in res.why and res.abscissa == pytest.approx(0.7128, abs=1e-3)
    with pytest.raises(ResultError):
        res.raise_for_status()
    assert "undefined" in str(res)


def test_no_channel_is_zero_and_bad_input_is_one_line():
    s = kr.DelaySystem(A1=[[0.0]], A2=[[-1.0]], C1=[[1.0]])  # no w
    res = kr.h2_norm(s, 0.5)
    assert res.h2_norm == 0.0 and res.outcome == "no channel"
    with pytest.raises(ValidationError, match="rtol"):
        kr.h2_norm(scalar(), 0.5, rtol=-1)
    with pytest.raises(ValidationError, match="^r"):
        kr.h2_norm(scalar(), -0.5)
    with pytest.raises(kr.KrasovskiiError, match="K"):
        kr.h2_norm(scalar(), 0.5, K=[[1.0, 2.0]])


def _cli(capsys, *args):
    from krasovskii._interface.cli import main
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_h2norm_json(capsys):
    code, out, err = _cli(capsys, "h2norm", "h2_scalar", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert {"h2_norm", "h2_error_estimate", "stable"} <= set(d) and "h2_bound" not in d
    assert abs(d["h2_norm"] - closed_form(2, 2, 0.5)) <= 1e-7 * d["h2_norm"]
    assert d["stable"] is True and d["delay"] == 0.5 and d["status"] == "computed"
    code, out, err = _cli(capsys, "h2norm", "h2_scalar", "--lmi", "--degree", "auto", "--json")
    d = json.loads(out)
    assert code == 0 and d["certified"] is True and d["lmi_status"] == "certified"
    assert d["h2_norm"] <= d["h2_bound"] <= 1.05 * d["h2_norm"]
    assert d["degrees_tried"][0] == 0 and d["degree"] == d["degrees_tried"][-1]
    code, out, err = _cli(capsys, "h2norm", "h2_scalar", "--delay", "1")
    assert code == 0 and "H2 norm at r = 1" in out


def test_cli_h2norm_infinite_undefined_and_refused(capsys):
    code, out, err = _cli(capsys, "h2norm", "example_4_2_1", "--gain", json.dumps(K_PAPER),
                          "--json")
    d = json.loads(out)
    assert code == 0 and d["h2_norm"] is None and d["outcome"] == "infinite"
    assert "D2 != 0" in d["why"] and d["stable"] is True and d["K"] == K_PAPER
    code, out, err = _cli(capsys, "h2norm", "example_4_2_1_h2", "--json")  # open loop
    d = json.loads(out)
    assert code == 0 and d["h2_norm"] is None and d["stable"] is False
    assert d["status"] == "unstable" and "undefined" in d["why"]
    code, out, err = _cli(capsys, "h2norm", "example_4_1", "--delay", "0.13")  # no w, no z
    assert code == 2 and out == "" and err.count("\n") == 1 and "no channel w -> z" in err


def test_a_short_budget_is_inaccurate_with_an_honest_estimate(plant, monkeypatch):
    from krasovskii._judges.frequency import h2 as module
    exact = kr.h2_norm(plant, 1.0, K=K_PAPER)
    monkeypatch.setattr(module.limits, "value", lambda name: 3000)
    res = kr.h2_norm(plant, 1.0, K=K_PAPER)
    assert res.outcome == "inaccurate" and res.status == kr.Status.UNKNOWN
    assert "frequency_points" in res.why and res.h2_error_estimate > 1e-8 * res.h2_norm
    assert abs(res.h2_norm - exact.h2_norm) <= res.h2_error_estimate  # the estimate holds
