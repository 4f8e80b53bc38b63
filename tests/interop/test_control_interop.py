"""python-control interop: DelaySystem <-> control.StateSpace, frequency responses, gains.

The frequency response of the whole delay system is compared with an independent
evaluation: python-control evaluates the delay-free part (augmented with the state as an
output and an extra state input), and the delay terms A2 e^{-s r} + int A3~(tau) e^{s tau}
dtau (likewise for C) are computed here by adaptive quadrature of the kernels, not by the
library's closed-form J(s).  The loop is then closed by hand (an LFT).
"""

import control
import numpy as np
import pytest
import scipy.integrate as si

#: the tests that compare the delay-free part with the whole system ask for it by name
pytestmark = pytest.mark.filterwarnings("ignore::krasovskii.ApproximationWarning")

from krasovskii import DelaySystem, frequency_response
from krasovskii._errors import DimensionError, ValidationError
from krasovskii._interface.control import gain_as_statespace
from krasovskii._interface.files import example_path, read_system_file
from krasovskii._paper import EXAMPLE_4_2_1

R = 1.0
# (not 0: A1 is singular, so the delay-free part alone has a pole at s = 0)
OMEGAS = np.array([0.01, 0.05, 0.3, 1.0, 1.559, 3.0, 7.5, 20.0, 55.0])


@pytest.fixture(scope="module")
def ex421():
    return read_system_file(example_path("example_4_2_1")).system


def _delay_terms(system, r, s):
    """(A(s) - A1, C(s) - C1) by quadrature of the kernels (independent of J(s))."""
    def kernel(which):
        f = lambda tau: (system.A3_tilde(tau) if which == "A" else system.C3_tilde(tau)) \
            * np.exp(s * tau)  # noqa: E731
        re = si.quad_vec(lambda t: f(t).real, -r, 0.0, epsabs=1e-13, epsrel=1e-12)[0]
        im = si.quad_vec(lambda t: f(t).imag, -r, 0.0, epsabs=1e-13, epsrel=1e-12)[0]
        return re + 1j * im
    e = np.exp(-s * r)
    return system.A2 * e + kernel("A"), system.C2 * e + kernel("C")


def _independent_response(system, r, omegas):
    """H(i w) from python-control's delay-free part and the delay terms, closed by hand."""
    ss = system.to_statespace(delay_free=True)
    n, nin, nout = ss.nstates, ss.ninputs, ss.noutputs
    # P: inputs [v; d], outputs [z; x], with x' = A1 x + B v + d
    aug = control.ss(ss.A, np.hstack([ss.B, np.eye(n)]), np.vstack([ss.C, np.eye(n)]),
                     np.block([[ss.D, np.zeros((nout, n))], [np.zeros((n, nin + n))]]))
    out = np.empty((len(omegas), nout, nin), complex)
    for k, w in enumerate(omegas):
        s = 1j * w
        P = np.asarray(aug(s))
        Pzv, Pzd = P[:nout, :nin], P[:nout, nin:]
        Pxv, Pxd = P[nout:, :nin], P[nout:, nin:]
        dA, dC = _delay_terms(system, r, s)
        x = np.linalg.solve(np.eye(n) - Pxd @ dA, Pxv)  # x = Pxv v + Pxd dA x
        out[k] = Pzv + (Pzd @ dA + dC) @ x
    return out


def test_round_trip_example_4_2_1(ex421):
    ss = ex421.to_statespace(delay_free=True)
    assert isinstance(ss, control.StateSpace) and ss.isctime() and ss.dt == 0
    assert ss.input_labels == ["u[0]", "w[0]", "w[1]"]
    assert ss.output_labels == ["z[0]", "z[1]"]
    np.testing.assert_array_equal(ss.A, ex421.A1)
    np.testing.assert_array_equal(ss.B, np.hstack([ex421.B1, ex421.B2]))
    np.testing.assert_array_equal(ss.C, ex421.C1)
    np.testing.assert_array_equal(ss.D, np.hstack([ex421.D1, ex421.D2]))
    back = DelaySystem.from_statespace(ss, inputs=1, A2=ex421.A2, A3=ex421.A3, C2=ex421.C2,
                                       C3=ex421.C3, basis=ex421.basis)
    for name in ("A1", "A2", "A3", "B1", "B2", "C1", "C2", "C3", "D1", "D2"):
        np.testing.assert_array_equal(getattr(back, name), getattr(ex421, name), err_msg=name)
    assert back.basis is ex421.basis


def test_frequency_response_matches_python_control_plus_delay_terms(ex421):
    H = frequency_response(ex421, R, OMEGAS)
    assert H.shape == (len(OMEGAS), 2, 3)
    ref = _independent_response(ex421, R, OMEGAS)
    np.testing.assert_allclose(H, ref, rtol=1e-9, atol=1e-12)
    # the delay terms matter: the delay-free part alone is far off
    free = np.stack([np.asarray(ex421.to_statespace(delay_free=True)(1j * w)) for w in OMEGAS])
    assert np.max(np.abs(free - H)) > 0.1


def test_closed_loop_response_and_frequency_response_data(ex421):
    K = np.array(EXAMPLE_4_2_1["K_paper"])
    H = frequency_response(ex421, R, OMEGAS, K=K)
    assert H.shape == (len(OMEGAS), 2, 2)  # only w is left as an input
    # the closed loop (3) built by hand: Pi1 = A1 + B1 K, Omega1 = C1 + D1 K
    cl = DelaySystem(A1=ex421.A1 + ex421.B1 @ K, A2=ex421.A2, A3=ex421.A3, B2=ex421.B2,
                     C1=ex421.C1 + ex421.D1 @ K, C2=ex421.C2, C3=ex421.C3, D2=ex421.D2,
                     basis=ex421.basis)
    np.testing.assert_allclose(H, _independent_response(cl, R, OMEGAS), rtol=1e-9, atol=1e-12)
    frd = frequency_response(ex421, R, OMEGAS, K=K, as_control=True)
    assert isinstance(frd, control.FrequencyResponseData)
    assert frd.input_labels == ["w[0]", "w[1]"] and frd.output_labels == ["z[0]", "z[1]"]
    np.testing.assert_array_equal(frd.omega, OMEGAS)
    np.testing.assert_allclose(np.transpose(frd.frdata, (2, 0, 1)), H)
    # no frequency beats the closed loop's L2 gain (searched by another judge)
    from krasovskii import l2_gain
    sig = np.linalg.svd(H, compute_uv=False)[:, 0]
    assert np.max(sig) <= l2_gain(cl, R).gain * (1 + 1e-9)


def test_gain_as_statespace_closes_the_loop(ex421):
    K = np.array(EXAMPLE_4_2_1["K_paper"])
    g = gain_as_statespace(K)
    assert g.nstates == 0 and g.isctime() and g.dt == 0
    np.testing.assert_array_equal(g.D, K)
    assert g.input_labels == ["x[0]", "x[1]"] and g.output_labels == ["u[0]"]
    plant = control.ss(ex421.A1, ex421.B1, np.eye(2), np.zeros((2, 1)))
    cl = control.feedback(plant, g, sign=1)
    np.testing.assert_allclose(cl.A, ex421.A1 + ex421.B1 @ K, atol=1e-15)

    class Design:  # anything carrying a gain, like a SynthesisResult
        pass
    d = Design()
    d.K = K
    np.testing.assert_array_equal(gain_as_statespace(d).D, K)


def test_bad_input_is_one_line():
    ss = control.ss([[-1.0]], [[1.0, 2.0]], [[1.0]], [[0.0, 0.0]])
    with pytest.raises(ValidationError, match=r"inputs: expected an integer in \[0, 2\]"):
        DelaySystem.from_statespace(ss, inputs=3)
    with pytest.raises(ValidationError, match="inputs"):
        DelaySystem.from_statespace(ss, inputs=1.5)
    with pytest.raises(ValidationError, match="continuous-time"):
        DelaySystem.from_statespace(control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.1),
                                    inputs=1)
    with pytest.raises(ValidationError, match="without A"):
        DelaySystem.from_statespace(object(), inputs=0)
    with pytest.raises(DimensionError, match="A2"):
        DelaySystem.from_statespace(ss, inputs=1, A2=[[1.0, 2.0]])
    with pytest.raises(ValidationError, match="omegas"):
        frequency_response(DelaySystem.from_statespace(ss, inputs=1), 1.0, [1.0, np.nan])
    with pytest.raises(DimensionError, match="K"):
        frequency_response(DelaySystem.from_statespace(ss, inputs=1), 1.0, [1.0], K=[[1, 2]])
    with pytest.raises(ValidationError, match="K: expected a gain"):
        gain_as_statespace(None)


def test_a_system_without_output_has_an_empty_response():
    s = DelaySystem(A1=[[0.395]])
    H = frequency_response(s, 0.13, [0.0, 1.0])
    assert H.shape == (2, 0, 0)
    with pytest.raises(ValidationError, match="as_control"):
        frequency_response(s, 0.13, [1.0], as_control=True)


def test_to_statespace_refuses_delay_terms_unless_an_approximation_is_named(ex421):
    """Issue 19: the closed loop of Example 4.2.1 has A2, A3, C2, C3; a StateSpace of it
    without a named approximation would silently drop them."""
    import krasovskii as kr
    closed = ex421.closed_loop([[1.7839, -6.3792]])
    with pytest.raises(kr.ValidationError, match=r"delay terms \(A2, A3, C2, C3\)"):
        closed.to_statespace()
    with pytest.warns(kr.ApproximationWarning, match="A2, A3, C2, C3"):
        ss = closed.to_statespace(delay_free=True)
    np.testing.assert_array_equal(ss.A, closed.A1)
    with pytest.raises(kr.ValidationError, match="not both"):
        closed.to_statespace(delay_free=True, pade=(1.0, 2))
    # a delay-free system converts exactly, with no warning
    import warnings
    free = kr.DelaySystem(A1=[[-1.0]], B1=[[1.0]], C1=[[1.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert free.to_statespace().nstates == 1
