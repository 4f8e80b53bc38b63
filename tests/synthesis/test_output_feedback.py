"""Observer-based output feedback (issue 18): u = K x^ on Example 4.2.1's plant (eqs 71-73,
r = 1) measuring y = x2 (``example_4_2_1_output``).

The separation of the spectra is checked three ways, none of them through the design code:
det Delta_loop(s) = det Delta_K(s) det Delta_L(s) at arbitrary complex s (kr's public
characteristic matrices of the three systems), the rightmost roots of the 4-state loop
against the union of the closed loop's (u = K x) and the error system's to 1e-10, and the
kernel of the loop written out by hand at sample points tau (the (m (x) I_2n) layout of
A3).  The loop's true L2 gain is checked against a dense grid of its transfer function,
its certified gamma against that gain, and its simulation against the error system's.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

import krasovskii as kr
from krasovskii._interface.cli import main

R = 1.0


@pytest.fixture(scope="module")
def plant():
    return kr.read_system_file(kr.example_path("example_4_2_1_output"))


@pytest.fixture(scope="module")
def design(plant):
    return kr.design_output_feedback(plant.problem, R, gain_bound=100.0)


def test_the_design_is_certified_and_stable(plant, design):
    res = design
    assert res.status == kr.Status.CERTIFIED and res.certified, res.why
    assert res.K.shape == (1, 2) and res.L.shape == (2, 1) and np.linalg.norm(res.L) < 100
    assert res.closed_loop_abscissa < 0 and res.loop.n == 4 and res.loop.rho == 3
    # K is Theorem 1's design of the same plant (the paper's gamma 0.3468 or better)
    assert res.state_feedback.gamma <= kr.paper.EXAMPLE_4_2_1["gamma_paper"] * (1 + 1e-3)
    assert res.estimator.certified and res.estimator.error_abscissa < 0
    d = res.to_dict()
    for key in ("K", "L", "closed_loop_abscissa", "l2_gain"):
        assert key in d, key
    assert d["status"] == "certified"


def test_the_loop_spectrum_is_the_union_of_the_designs(plant, design):
    res = design
    cl = plant.system.closed_loop(res.K)
    err = kr.estimator_error_system(plant.system, plant.measurement, res.L)
    # the characteristic functions factor at arbitrary s (no root finding involved)
    rng = np.random.default_rng(18)
    s = rng.normal(size=12) * 3 + 1j * rng.normal(size=12) * 10
    d_loop = np.linalg.det(kr.characteristic_matrix(res.loop, R, s))
    d_k = np.linalg.det(kr.characteristic_matrix(cl, R, s))
    d_l = np.linalg.det(kr.characteristic_matrix(err, R, s))
    assert np.allclose(d_loop, d_k * d_l, rtol=1e-10, atol=0)
    # the rightmost roots: the loop's are the union of the two designs', to 1e-10
    count = 10
    loop = kr.spectrum(res.loop, R, count=count)
    k_roots = kr.spectrum(cl, R, count=count).roots
    l_roots = kr.spectrum(err, R, count=count).roots
    union = np.concatenate([k_roots, l_roots])
    assert loop.complete and loop.abscissa < 0
    for z in loop.roots:
        assert np.min(np.abs(union - z)) <= 1e-10, z
    # and the union's rightmost ones are all there (none of the loop's is missing)
    right = union[np.argsort(-union.real)][:count - 2]
    for z in right:
        assert np.min(np.abs(loop.roots - z)) <= 1e-10, z
    assert res.separation_error <= 1e-10
    assert res.closed_loop_abscissa == pytest.approx(max(k_roots.real.max(), l_roots.real.max()),
                                                     abs=1e-10)


def test_the_kernel_of_the_loop_is_laid_out_by_function(plant, design):
    """A3 of the loop in the (m (x) I_2n) layout: A3~_o(tau) = [[A3~, 0], [L C~y3, A3~ - L C~y3]]
    at sample points, with a measurement that reads the kernel too."""
    sys_ = plant.system
    meas = kr.Measurement(C1=[[0.0, 1.0]], C3=[[0.3, 0.0, -0.1, 0.2, 0.05, 0.0]])
    K, L = design.K, np.array([[2.0], [5.0]])
    loop = kr.observer_loop(sys_, meas, K, L)
    mf = meas.for_system(sys_)
    for tau in (-0.9, -0.37, -0.05, 0.0):
        A3t = sys_.A3_tilde(tau)
        Cy3t = np.einsum("i,aib->ab", sys_.basis(tau), mf.C3.reshape(1, 3, 2))
        want = np.block([[A3t, np.zeros((2, 2))], [L @ Cy3t, A3t - L @ Cy3t]])
        assert np.allclose(loop.A3_tilde(tau), want, atol=1e-13), tau
        assert np.allclose(loop.C3_tilde(tau), np.hstack([sys_.C3_tilde(tau),
                                                           np.zeros((2, 2))]), atol=1e-13)
    assert np.array_equal(loop.A1, np.block([[sys_.A1, sys_.B1 @ K],
                                             [L @ mf.C1, sys_.A1 + sys_.B1 @ K - L @ mf.C1]]))
    assert np.array_equal(loop.C1, np.hstack([sys_.C1, sys_.D1 @ K]))


def test_the_loop_gain_is_reported_and_certified(plant, design):
    res = design
    K, L = res.K, res.L
    # the loop's transfer function w -> z written out by hand on a grid (refined at its
    # best point): a lower bound of the true gain, which must reach the judge's value
    ws = np.concatenate([[0.0], np.logspace(-2, 2.7, 4000)])
    sig = np.array([_sigma(plant.system, plant.measurement, K, L, w) for w in ws])
    k = int(np.argmax(sig))
    ref = minimize_scalar(lambda w: -_sigma(plant.system, plant.measurement, K, L, w),
                          bounds=(ws[max(k - 1, 0)], ws[min(k + 1, ws.size - 1)]),
                          method="bounded", options={"xatol": 1e-10})
    top = max(sig[k], -ref.fun)
    assert top <= res.l2_gain * (1 + 1e-9)
    assert top >= res.l2_gain * (1 - 1e-6)
    assert res.gamma is not None and res.l2_gain <= res.gamma * (1 + 1e-9)
    # the loop is not the state feedback: its gain differs from u = K x's
    assert res.l2_gain != pytest.approx(res.state_feedback.closed_loop_l2_gain, rel=1e-6)


#: Gauss-Legendre nodes on [-r, 0] for the kernel integrals written by hand
_X, _W = np.polynomial.legendre.leggauss(1500)
_TAU, _WT = (_X - 1) * R / 2, _W * R / 2


def _m(tau):
    """The basis of (72) by hand: [1, 10 e^tau sin 20 tau, 10 e^tau cos 20 tau]."""
    return np.array([np.ones_like(tau), 10 * np.exp(tau) * np.sin(20 * tau),
                     10 * np.exp(tau) * np.cos(20 * tau)])


def _sigma(sys_, meas, K, L, w):
    """sigma_max of the loop's G(i w): plant + observer written out in [x; x^] by hand."""
    s = 1j * w
    J = (_m(_TAU) * np.exp(s * _TAU)) @ _WT  # int_{-r}^0 m(tau) e^{s tau} dtau
    n = 2
    blk = lambda X: sum(J[i] * X[:, i * n:(i + 1) * n] for i in range(3))  # noqa: E731
    ed = np.exp(-s * R)
    A = sys_.A1 + sys_.A2 * ed + blk(sys_.A3)
    Cy = meas.C1 + meas.C2 * ed + blk(meas.C3)
    BK = sys_.B1 @ K
    M = np.block([[A, BK], [L @ Cy, A + BK - L @ Cy]])
    B = np.vstack([sys_.B2, L @ meas.D2])
    C = np.hstack([sys_.C1 + sys_.C2 * ed + blk(sys_.C3), sys_.D1 @ K])
    G = C @ np.linalg.solve(s * np.eye(2 * n) - M, B) + sys_.D2
    return np.linalg.norm(G, 2)


def test_the_simulated_estimate_follows_the_state(plant, design):
    res = design
    T = 12.0
    sim = res.simulate(T, history=[1.0, -1.0], estimate_history=0.0)
    x, xh = sim.x[:, :2], sim.x[:, 2:]
    e = x - xh
    assert np.linalg.norm(e[-1]) < 0.05 * np.linalg.norm(e[0])
    assert np.linalg.norm(x[-1]) < 0.5 * np.linalg.norm(x[0])
    # x - x^ is the error system's own trajectory (w = 0; history e = x - 0)
    alone = res.estimator.simulate(T, history=[1.0, -1.0])
    assert np.abs(e - alone.x).max() <= 1e-6 * max(1.0, np.abs(sim.x).max())


def test_refusals(plant):
    with pytest.raises(kr.ValidationError, match=r"^B1: output feedback needs a control input"):
        kr.design_output_feedback(kr.read_system_file(kr.example_path("fattouh_estimator"))
                                  .problem, 0.3)
    with pytest.raises(kr.ValidationError, match=r"^measurement: expected a Measurement"):
        kr.design_output_feedback(kr.read_system_file(kr.example_path("example_4_2_1")).problem,
                                  R)


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_synthesize_output_feedback_on_the_command_line(capsys, design):
    code, out, err = _run(capsys, "synthesize", "example_4_2_1_output", "--output-feedback",
                          "--gain-bound", "100", "--json")
    assert code == 0, err
    d = json.loads(out)
    for key in ("K", "L", "closed_loop_abscissa", "l2_gain"):
        assert key in d, key
    assert d["closed_loop_abscissa"] == pytest.approx(design.closed_loop_abscissa, abs=1e-9)
    assert d["l2_gain"] == pytest.approx(design.l2_gain, rel=1e-6)
    assert d["certified"] is True and d["delay"] == R


@pytest.mark.parametrize("argv, pattern", [
    (["example_4_2_1", "--output-feedback"], "no [measurement] table"),
    (["example_4_2_1_output", "--output-feedback", "--robust"],
     "--robust: not available with --output-feedback"),
    (["example_4_2_1_output", "--output-feedback", "--save", "k.json"],
     "--save: not available with --output-feedback"),
    (["example_4_2_1_output", "--output-feedback", "--prove"],
     "--prove: not available with --output-feedback"),
    (["example_4_2_1_output", "--gain-bound", "10"], "--gain-bound: only with --output-feedback"),
])
def test_synthesize_output_feedback_refusals_exit_2(capsys, tmp_path, monkeypatch, argv,
                                                    pattern):
    monkeypatch.chdir(tmp_path)
    code, out, err = _run(capsys, "synthesize", *argv, "--delay", "1")
    assert code == 2 and out == "" and err.count("\n") == 1, (code, err)
    assert pattern in err, err
