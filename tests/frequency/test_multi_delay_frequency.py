"""Transfer function and L2 gain of systems with several delays (issue 17).

The references are written out by hand with mpmath (the kernel integrals by mpmath
quadrature) and the gains compared with the maximum over a dense frequency grid.
"""

import mpmath as mp
import numpy as np
import pytest

import krasovskii as kr

POLY = kr.KernelBasis.monomials(1)

A1 = [[-2.0, 0.5], [-0.3, -1.5]]
B1, B2 = [[0.0], [1.0]], [[1.0], [0.2]]
C1, D1 = [[1.0, -0.5]], [[0.1]]
# delay "r": A, C, B1, B2, D1; delay h2: A, B2, C; kernel on [-r, -r/2]: A3, C3
AR, CR, B1R, B2R, D1R = ([[0.3, 0], [0.1, -0.4]], [[0.2, 0.1]], [[0.3], [0.0]],
                         [[-0.4], [0.5]], [[0.25]])
AH, B2H, CH = [[-0.2, 0.1], [0, 0.3]], [[0.0], [0.7]], [[0.0, 0.3]]
A3 = [[0.2, 0.0, 0.1, 0.0], [0.0, -0.3, 0.0, 0.2]]
C3 = [[0.1, 0.2, -0.1, 0.0]]


def plant(h2=0.6, D2=0.2):
    return kr.DelaySystem(
        A1=A1, B1=B1, B2=B2, C1=C1, D1=D1, D2=[[D2]],
        delays=(kr.DelayTerm("r", A=AR, C=CR, B1=B1R, B2=B2R, D1=D1R),
                kr.DelayTerm(h2, A=AH, B2=B2H, C=CH)),
        segments=(kr.KernelSegment(("-r", "-r/2"), POLY, A3=A3, C3=C3),))


def H_mp(s, r, h2=0.6, D2=0.2):
    """[G_u(s), G_w(s)] written out: C(s) Delta(s)^{-1} B(s) + D(s)."""
    M = lambda X: mp.matrix(X)
    s = mp.mpc(s)
    er, eh = mp.exp(-s * r), mp.exp(-s * h2)
    a, b = -r, -r / 2
    pts = mp.linspace(a, b, 8)
    J = [mp.quad(lambda t: mp.exp(s * t), pts), mp.quad(lambda t: t * mp.exp(s * t), pts)]
    A3m, C3m = np.array(A3), np.array(C3)
    K = J[0] * M(A3m[:, :2].tolist()) + J[1] * M(A3m[:, 2:].tolist())
    KC = J[0] * M(C3m[:, :2].tolist()) + J[1] * M(C3m[:, 2:].tolist())
    Delta = s * mp.eye(2) - M(A1) - er * M(AR) - eh * M(AH) - K
    C = M(C1) + er * M(CR) + eh * M(CH) + KC
    Bu = M(B1) + er * M(B1R)
    Bw = M(B2) + er * M(B2R) + eh * M(B2H)
    Gu = C * mp.inverse(Delta) * Bu + M(D1) + er * M(D1R)
    Gw = C * mp.inverse(Delta) * Bw + mp.matrix([[D2]])
    return complex(Gu[0, 0]), complex(Gw[0, 0])


@pytest.mark.parametrize("s", [0.0, 0.7j, 3 + 2j, -0.5 + 12j, 150j])
def test_transfer_function_against_mpmath(s):
    r = 1.3
    with mp.workdps(30):
        gu, gw = H_mp(s, r)
    got = kr.transfer_function(plant(), r, s)
    assert got.shape == (1, 1)
    assert abs(got[0, 0] - gw) <= 1e-13 * (1 + abs(gw))
    if s.imag and not s.real:  # the frequency response of both inputs
        H = kr.frequency_response(plant(), r, [s.imag])
        assert H.shape == (1, 1, 2)
        assert abs(H[0, 0, 0] - gu) <= 1e-13 * (1 + abs(gu))
        assert abs(H[0, 0, 1] - gw) <= 1e-13 * (1 + abs(gw))


def test_frequency_response_of_the_closed_loop():
    # u = K x: the input delay B1_r K x(t - r) becomes a state delay, D1 K a C term
    K = [[-0.5, -1.0]]
    r = 1.3
    w = np.array([0.0, 0.4, 2.5, 9.0])
    got = kr.frequency_response(plant(), r, w, K=K)[:, 0, 0]
    with mp.workdps(30):
        ref = []
        for x in w:
            s = mp.mpc(0, x)
            # the closed loop written out: Delta_K = Delta - B1(s) K, C_K = C + D1(s) K
            er, eh = mp.exp(-s * r), mp.exp(-s * 0.6)
            pts = mp.linspace(-r, -r / 2, 8)
            J = [mp.quad(lambda t: mp.exp(s * t), pts), mp.quad(lambda t: t * mp.exp(s * t), pts)]
            M = mp.matrix
            A3m, C3m = np.array(A3), np.array(C3)
            Kk = J[0] * M(A3m[:, :2].tolist()) + J[1] * M(A3m[:, 2:].tolist())
            KC = J[0] * M(C3m[:, :2].tolist()) + J[1] * M(C3m[:, 2:].tolist())
            Bu = M(B1) + er * M(B1R)
            Du = M(D1) + er * M(D1R)
            Delta = s * mp.eye(2) - M(A1) - er * M(AR) - eh * M(AH) - Kk - Bu * M(K)
            C = M(C1) + er * M(CR) + eh * M(CH) + KC + Du * M(K)
            Bw = M(B2) + er * M(B2R) + eh * M(B2H)
            ref.append(complex((C * mp.inverse(Delta) * Bw)[0, 0] + 0.2))
    np.testing.assert_allclose(got, ref, rtol=1e-12)


def _grid_max(system, r, w_max, points):
    w = np.linspace(0.0, w_max, points)
    g = np.abs(kr.transfer_function(system, r, 1j * w)[:, 0, 0])
    return float(np.max(g)), float(w[np.argmax(g)])


@pytest.mark.parametrize("h2", [0.6, np.sqrt(2.0)])  # commensurate with r, or not
def test_l2_gain_against_a_dense_grid(h2):
    r = 2.0
    sys_ = plant(h2)
    res = kr.l2_gain(sys_, r)
    assert res.status == "ok" and res.abscissa < 0
    best, w_best = _grid_max(sys_, r, 60.0, 200001)
    # the gain is a maximum of |G(i w)|: never below a grid value, and the grid (step
    # 3e-4) comes within ~1e-7 of the peak
    assert res.gain >= best - 1e-12
    assert res.gain <= best * (1 + 1e-6)
    g_at = np.abs(kr.transfer_function(sys_, r, 1j * res.peak_frequency)[0, 0]) \
        if np.isfinite(res.peak_frequency) else 0.2
    assert g_at == pytest.approx(res.gain, rel=1e-12)


def test_l2_gain_of_example_c_is_the_dc_gain():
    # x' = -2 x + b x(t - 1) - x(t - 2) + w, z = x: G(s) = 1 / Delta(s), and the peak is
    # at w = 0 here: 1 / (3 - b) (checked on a grid)
    b = 2.5
    sys_ = kr.DelaySystem(A1=[[-2.0]], B2=[[1.0]], C1=[[1.0]],
                          delays=(kr.DelayTerm(1.0, A=[[b]]), kr.DelayTerm(2.0, A=[[-1.0]])))
    res = kr.l2_gain(sys_, 1.0)
    w = np.linspace(0, 50, 100001)
    g = np.abs(1.0 / (1j * w + 2 - b * np.exp(-1j * w) + np.exp(-2j * w)))
    assert res.status == "ok"
    assert res.gain == pytest.approx(1.0 / (3.0 - b), rel=1e-12)
    assert res.gain >= np.max(g) - 1e-12
    unstable = kr.DelaySystem(A1=[[-2.0]], B2=[[1.0]], C1=[[1.0]],
                              delays=(kr.DelayTerm(1.0, A=[[3.01]]),
                                      kr.DelayTerm(2.0, A=[[-1.0]])))
    u = kr.l2_gain(unstable, 1.0)
    assert u.status == "unstable" and u.gain == np.inf


def test_delayed_disturbance_goes_through_delta_the_limit_is_D2():
    # x' = -x + w(t - 1), z = x + 2 w: G(s) = e^{-s} / (s + 1) + 2 -> 2 = sigma_max(D2)
    # as w -> inf (the delayed input acts through (s + 1)^{-1}); sup |G| = 3 at w = 0
    sys_ = kr.DelaySystem(A1=[[-1.0]], B2=[[0.0]], C1=[[1.0]], D2=[[2.0]],
                          delays=(kr.DelayTerm(1.0, B2=[[1.0]]),))
    res = kr.l2_gain(sys_, 0.5)
    assert res.status == "ok"
    assert res.limit == 2.0
    assert res.gain == pytest.approx(3.0, rel=1e-12)
    for w in (1e3, 1e5):
        G = kr.transfer_function(sys_, 0.5, 1j * w)[0, 0]
        assert abs(G - 2.0) <= 1.0 / w


def test_paper_and_multi_delay_forms_have_the_same_gain():
    basis = kr.KernelBasis.from_expressions(["1", "sin(3*tau)", "cos(3*tau)"])
    A2 = np.array([[0.4, 0], [0.2, -0.3]])
    A3b = np.array([[0.2, 0, 0.1, 0.05, -0.1, 0], [0, 0.1, 0, 0.2, 0.1, -0.1]])
    C3b = [[0.1, 0, 0, 0.1, 0.2, 0]]
    common = dict(A1=[[-3, 1], [0.5, -2]], B2=[[1], [0.5]], C1=[[1, 0]], D2=[[0.1]])
    paper = kr.DelaySystem(A2=A2, A3=A3b, basis=basis, C2=[[0.2, 0.1]], C3=C3b, **common)
    split = kr.DelaySystem(
        delays=(kr.DelayTerm("r", A=A2, C=[[0.2, 0.1]]),),
        segments=(kr.KernelSegment(("-r", "-r/2"), basis, A3=A3b, C3=C3b),
                  kr.KernelSegment(("-r/2", "0"), basis, A3=A3b, C3=C3b)), **common)
    for r in (0.5, 3.0):
        a, b = kr.l2_gain(paper, r), kr.l2_gain(split, r)
        assert a.status == b.status == "ok"
        assert b.gain == pytest.approx(a.gain, rel=1e-10)
        w = np.array([0.0, 0.3, 4.0, 77.0])
        np.testing.assert_allclose(kr.transfer_function(split, r, 1j * w),
                                   kr.transfer_function(paper, r, 1j * w), rtol=1e-10)


def test_envelope_bounds_the_gain_with_several_lags():
    from krasovskii._judges.frequency.transfer import Channel
    for h2 in (0.6, np.sqrt(2.0)):
        ch = Channel(plant(h2), 2.0)
        w = np.linspace(300.0, 330.0, 301)
        f, _ = ch.envelope(w)
        g = ch.gain_at(w)
        assert np.all(f >= g - 1e-15)
