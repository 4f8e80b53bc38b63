"""Simulation of systems with several delays (issue 17) against an independent integrator.

The reference, written here, is a fixed-step classical Runge-Kutta method of order 4 for
a delay equation with discrete delays only: every lag is a multiple of the step, the
delayed values between grid points come from the cubic Hermite interpolant of the stored
values and slopes (order 4), the history is the given function.  A distributed term is
not integrated as the library does (an augmented state zeta_j on its window): it is
rewritten with antiderivatives X(t) = int_0^t x, Y(t) = int_0^t X, e.g.

    int_a^b (P0 + P1 tau) x(t + tau) dtau = P0 (X(t+b) - X(t+a))
        + P1 (b X(t+b) - a X(t+a) - Y(t+b) + Y(t+a)),

so that the reference state (x, X, Y) obeys a delay equation with the discrete lags -a, -b
only.  Delayed inputs are zero before t = h (the library's documented convention).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from krasovskii import DelaySystem, DelayTerm, KernelBasis, KernelSegment
from krasovskii._judges.simulation import l2_gain_estimate, simulate, worst_case_sinusoid
from krasovskii._judges.simulation.several import breakpoints


# ---------------------------------------------------------------------- the reference
def rk4_dde(rhs, lags, hist, T, dt):
    """y' = rhs(t, y, past, mid) on [0, T] with past(s) = y(s) for s <= t - min(lags).

    Fixed-step RK4; every lag a multiple of dt (so every breakpoint is a grid point);
    ``mid`` is the middle of the step an evaluation belongs to (a delayed input switches
    on at a grid point: each step sees one side of it); past(s) is hist(s) for s <= 0 and
    the cubic Hermite interpolant of the grid values and one-sided slopes after.  Returns
    the grid, the values and the dense evaluator.
    """
    for h in lags:
        assert abs(h / dt - round(h / dt)) < 1e-9 and h >= dt - 1e-12
    N = int(round(T / dt))
    ts = dt * np.arange(N + 1)
    y0 = np.asarray(hist(0.0), float)
    Y = np.zeros((N + 1, y0.size))
    FR, FL = np.zeros_like(Y), np.zeros_like(Y)  # slopes to the right / left of t_k
    Y[0] = y0

    def past(s):
        if s <= 0.0:
            return np.asarray(hist(s), float)
        k = min(int(math.floor(s / dt)), N - 1)
        th = s / dt - k
        h00 = (1 + 2 * th) * (1 - th) ** 2
        h10 = th * (1 - th) ** 2
        h01 = th * th * (3 - 2 * th)
        h11 = th * th * (th - 1)
        return h00 * Y[k] + h01 * Y[k + 1] + dt * (h10 * FR[k] + h11 * FL[k + 1])

    FR[0] = rhs(0.0, Y[0], past, 0.5 * dt)
    for k in range(N):
        t, y, mid = ts[k], Y[k], ts[k] + 0.5 * dt
        k1 = FR[k]
        k2 = rhs(t + dt / 2, y + dt / 2 * k1, past, mid)
        k3 = rhs(t + dt / 2, y + dt / 2 * k2, past, mid)
        k4 = rhs(t + dt, y + dt * k3, past, mid)
        Y[k + 1] = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        FL[k + 1] = rhs(t + dt, Y[k + 1], past, mid)
        FR[k + 1] = rhs(t + dt, Y[k + 1], past, mid + dt)
    return ts, Y, past


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# ---------------------------------------------------------------------- the mesh
def test_breakpoints_hold_every_sum_of_lags_and_no_longer_step():
    mesh = breakpoints([0.7, 1.0], 3.0, 0.7)
    for p in (0.7, 1.0, 1.4, 1.7, 2.0, 2.1, 2.4, 2.7):
        assert min(abs(np.array(mesh) - p)) < 1e-12
    assert mesh[0] == 0.0 and mesh[-1] == 3.0
    assert max(np.diff(mesh)) <= 0.7 * (1 + 1e-12)


# ---------------------------------------------------------------------- two discrete delays
def test_two_discrete_delays_one_fixed_against_rk4():
    """x' = A1 x + A2 x(t - r) + A_k x(t - 0.7) + A_j x(t - 2r), n = 2, r = 0.5, a smooth
    non-constant history on [-1, 0]."""
    A1 = np.array([[-1.0, 0.4], [-0.3, -0.6]])
    A2 = np.array([[0.2, -0.5], [0.1, 0.3]])
    Ak = np.array([[-0.4, 0.0], [0.6, -0.2]])
    Aj = np.array([[0.1, 0.3], [-0.2, -0.35]])
    r, T = 0.5, 12.0
    sys_ = DelaySystem(A1=A1, A2=A2, delays=[DelayTerm("0.7", A=Ak), DelayTerm("2*r", A=Aj)])
    assert sys_.history_length(r) == 1.0

    def phi(tau):
        return np.array([np.cos(2 * tau), 1.0 + 0.5 * tau])

    res = simulate(sys_, r, T, history=phi, t_eval=np.linspace(0, T, 241))
    ts, Y, _ = rk4_dde(lambda t, y, past, mid: A1 @ y + A2 @ past(t - r) + Ak @ past(t - 0.7)
                       + Aj @ past(t - 2 * r), [r, 0.7, 2 * r], phi, T, 0.0025)
    ref = Y[::20]
    err = _rel(res.x, ref)
    assert err < 1e-8, err
    # the history is the state on [-H, 0], H = 1
    np.testing.assert_allclose(res.state_at([-1.0, -0.25]), [phi(-1.0), phi(-0.25)])
    assert res.history_length == 1.0
    assert res.stats["lags"] == [0.5, 0.7, 1.0]


def test_a_single_delay_written_as_several_gives_the_single_delay_result(ex421_system):
    """Example 4.2.1 with A2 as a DelayTerm at r and the kernel as a segment on [-r, 0]:
    the same trajectory as the paper's model through the single-delay code."""
    s = ex421_system
    K = [[1.7839, -6.3792]]
    multi = DelaySystem(A1=s.A1, B1=s.B1, B2=s.B2, C1=s.C1, D1=s.D1, D2=s.D2,
                        delays=[DelayTerm("r", A=s.A2, C=s.C2)],
                        segments=[KernelSegment(("-r", "0"), s.basis, A3=s.A3, C3=s.C3)])
    assert not multi.single_delay
    a = simulate(s, 1.0, 6.0, K=K, history=[1.0, -1.0])
    b = simulate(multi, 1.0, 6.0, K=K, history=[1.0, -1.0])
    assert _rel(b.x, a.x) < 1e-12 and _rel(b.z, a.z) < 1e-12


# ---------------------------------------------------------------------- a delayed input
def test_delayed_input_closed_loop_double_integrator_against_rk4():
    """x1' = x2, x2' = u(t - r) + w(t - r/2) and u = K x: the closed loop puts B1_k K at
    x(t - r); w(t - r/2) = 0 before t = r/2; z = x1 + 0.5 u(t - r) (D1_k, u = K x)."""
    r, T = 0.4, 10.0
    K = np.array([[-0.5, -0.9]])
    B1k = np.array([[0.0], [1.0]])
    B2k = np.array([[0.0], [1.0]])
    sys_ = DelaySystem(A1=[[0.0, 1.0], [0.0, 0.0]], B1=np.zeros((2, 1)), C1=[[1.0, 0.0]],
                       delays=[DelayTerm("r", B1=B1k, D1=[[0.5]]),
                               DelayTerm("r/2", B2=B2k)], B2=np.zeros((2, 1)))

    def w(t):
        return np.array([np.sin(3.0 * t) + 1.0])

    phi = np.array([1.0, 0.0])
    res = simulate(sys_, r, T, K=K, w=w, history=phi, t_eval=np.linspace(0, T, 201))
    A = np.array([[0.0, 1.0], [0.0, 0.0]])

    def rhs(t, y, past, mid):
        wd = w(t - r / 2) if mid - r / 2 > 0 else np.zeros(1)
        return A @ y + B1k @ (K @ past(t - r)) + B2k @ wd

    ts, Y, past = rk4_dde(rhs, [r, r / 2], lambda s: phi, T, 0.002)
    err = _rel(res.x, Y[::25])
    assert err < 1e-8, err
    z_ref = np.array([Y[k, 0] + 0.5 * (K @ past(ts[k] - r))[0] for k in range(0, Y.shape[0], 25)])
    assert _rel(res.z[:, 0], z_ref) < 1e-8


def test_open_loop_delayed_input_is_zero_before_its_delay():
    """x' = -x + u(t - 1) with u = 1: x = 0 on [0, 1] from zero history, then 1 - e^{-(t-1)}."""
    sys_ = DelaySystem(A1=[[-1.0]], B1=[[0.0]], delays=[DelayTerm("1", B1=[[1.0]])])
    t = np.linspace(0.0, 4.0, 41)
    res = simulate(sys_, 0.5, 4.0, u=lambda t: np.array([1.0]), t_eval=t)
    exact = np.where(t < 1.0, 0.0, 1.0 - np.exp(-(t - 1.0)))
    assert np.max(np.abs(res.x[:, 0] - exact)) < 1e-10


# ---------------------------------------------------------------------- a kernel in two segments
def _two_segment_system():
    """n = 2: x' = A1 x + int_{-r}^{-r/2} (P0 + P1 tau) x(t + tau) dtau
    + int_{-r/2}^0 Q0 x(t + tau) dtau + B2 w, z = C1 x + int_{-r/2}^0 G0 x dtau."""
    A1 = np.array([[-2.0, 0.5], [0.3, -1.5]])
    P0 = np.array([[0.4, -0.2], [0.1, 0.3]])
    P1 = np.array([[-0.5, 0.2], [0.3, 0.1]])
    Q0 = np.array([[-0.8, 0.3], [0.2, -0.4]])
    G0 = np.array([[0.5, -1.0]])
    seg1 = KernelSegment(("-r", "-r/2"), KernelBasis.monomials(1), A3=np.hstack([P0, P1]))
    seg2 = KernelSegment(("-r/2", "0"), KernelBasis.monomials(0), A3=Q0, C3=G0)
    sys_ = DelaySystem(A1=A1, B2=[[1.0], [0.5]], C1=[[1.0, 0.0]], segments=[seg1, seg2])
    return sys_, (A1, P0, P1, Q0, G0)


def _two_segment_reference(mats, r, T, phi0, w, dt):
    A1, P0, P1, Q0, G0 = mats
    n = 2
    B2 = np.array([1.0, 0.5])
    a, b = -r, -r / 2

    def hist(s):  # constant history phi0: X = phi0 s, Y = phi0 s^2 / 2 for s <= 0
        return np.concatenate([phi0, phi0 * s, phi0 * s * s / 2])

    def rhs(t, y, past, mid):
        x, X = y[:n], y[n:2 * n]
        pa, pb = past(t + a), past(t + b)
        Xa, Xb, Ya, Yb = pa[n:2 * n], pb[n:2 * n], pa[2 * n:], pb[2 * n:]
        k1 = P0 @ (Xb - Xa) + P1 @ (b * Xb - a * Xa - Yb + Ya)
        k2 = Q0 @ (X - Xb)
        dx = A1 @ x + k1 + k2 + (B2 * w(t) if w is not None else 0.0)
        return np.concatenate([dx, x, X])

    ts, Yr, past = rk4_dde(rhs, [-a, -b], hist, T, dt)
    z = np.array([Yr[k, 0] + G0[0] @ (Yr[k, n:2 * n] - past(ts[k] + b)[n:2 * n])
                  for k in range(Yr.shape[0])])
    return ts, Yr[:, :n], z


def test_kernel_in_two_segments_against_rk4_on_antiderivatives():
    sys_, mats = _two_segment_system()
    r, T = 1.0, 10.0
    phi0 = np.array([1.0, -0.5])
    w = (lambda t: np.exp(-0.3 * t) * np.cos(2 * t))
    res = simulate(sys_, r, T, history=phi0, w=lambda t: np.array([w(t)]),
                   t_eval=np.linspace(0, T, 101))
    ts, xr, zr = _two_segment_reference(mats, r, T, phi0, w, 0.0025)
    assert _rel(res.x, xr[::40]) < 1e-8, _rel(res.x, xr[::40])
    assert _rel(res.z[:, 0], zr[::40]) < 1e-8
    # zeta_j of both segments side by side
    assert res.zeta.shape == (101, 2 * 2 + 2)


def test_l2_gain_estimate_and_worst_case_sinusoid_read_the_segments():
    """Both measure ||z||_2 / ||w||_2 through the simulator: the ratio of a sinusoid equals
    the one of the independent integration, and the candidate gain is |G(i omega)| of the
    model with both segments (closed form of the constant and linear kernels)."""
    sys_, mats = _two_segment_system()
    r, T = 1.0, 12.0
    om = 1.3
    got = l2_gain_estimate(sys_, r, lambda t: np.array([np.sin(om * t)]), T)
    ts, _, zr = _two_segment_reference(mats, r, T, np.zeros(2), lambda t: np.sin(om * t),
                                       0.0025)
    wr = np.sin(om * ts)
    simpson = np.ones(ts.size)
    simpson[1:-1:2], simpson[2:-1:2] = 4.0, 2.0
    simpson *= (ts[1] - ts[0]) / 3.0
    ref = math.sqrt(simpson @ zr ** 2) / math.sqrt(simpson @ wr ** 2)
    assert got == pytest.approx(ref, rel=1e-7)

    A1, P0, P1, Q0, G0 = mats
    B2 = np.array([[1.0], [0.5]])

    def G(omega):  # closed form: int_a^b e^{s tau} dtau and int_a^b tau e^{s tau} dtau
        s = 1j * omega
        a, b = -r, -r / 2
        I0 = (np.exp(s * b) - np.exp(s * a)) / s
        I1 = (b * np.exp(s * b) - a * np.exp(s * a)) / s - I0 / s
        J0 = (1.0 - np.exp(s * b)) / s
        D = s * np.eye(2) - A1 - P0 * I0 - P1 * I1 - Q0 * J0
        C = np.array([[1.0, 0.0]]) + G0 * J0
        return (C @ np.linalg.solve(D, B2))[0, 0]

    found = worst_case_sinusoid(sys_, r, T=20.0, candidates=1)
    assert found.peak_gain == pytest.approx(abs(G(found.frequency)), rel=1e-9)
    grid = np.linspace(1e-3, 60.0, 6001)  # the refined peak is at least the grid's best
    assert found.peak_gain >= max(abs(G(o)) for o in grid) * (1 - 1e-12)
    assert 0.0 < found.ratio <= found.peak_gain * (1 + 1e-9)


def test_bad_windows_and_delays_are_one_line_errors():
    from krasovskii._errors import ValidationError
    sys_ = DelaySystem(A1=[[-1.0]], delays=[DelayTerm("r - 1", A=[[0.5]])])
    with pytest.raises(ValidationError, match=r"delay\[0\]\.at"):
        simulate(sys_, 0.5, 2.0)
    with pytest.raises(ValidationError, match="history_grid: expected times from -H"):
        simulate(DelaySystem(A1=[[-1.0]], delays=[DelayTerm("2*r", A=[[0.5]])]), 0.5, 2.0,
                 history=[0.0, 1.0], history_grid=[-0.5, 0.0])
