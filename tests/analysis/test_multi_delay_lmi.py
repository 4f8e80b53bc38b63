"""The LMIs of a functional with one block per segment of the history (issue 17).

References are computed independently of the LMIs: closed forms of the characteristic
function and the argument principle on Delta(s) sampled with numpy.
"""

import numpy as np
import pytest

import krasovskii as kr
from krasovskii._lmi.multi_delay import multi_stability_program
from krasovskii._lmi.segments import segment_data
from krasovskii._lmi.solve import Solver
from krasovskii._tasks.lmi_judge import LMIJudge
from krasovskii._tasks.stability import StabilityTest


def example_c(b):
    """x' = -2x + b x(t-1) - x(t-2) (PIETOOLS' DDE library, Example C; fixed delays)."""
    return kr.DelaySystem(A1=[[-2.0]], delays=(kr.DelayTerm(at=1, A=[[b]]),
                                              kr.DelayTerm(at=2, A=[[-1.0]])))


def two_scaling_delays():
    """x' = -x(t - r) - x(t - r/2): Delta(i w) = 0 needs cos 2phi + cos phi = 0 and
    w = sin 2phi + sin phi (phi = w r / 2), i.e. cos phi = 1/2, w = sqrt(3): the first
    crossing is at r* = (2 pi / 3) / sqrt(3); Delta(s) = s + 2 near r = 0 is stable."""
    return kr.DelaySystem(A1=[[0.0]], delays=(kr.DelayTerm(at="r", A=[[-1.0]]),
                                             kr.DelayTerm(at="r/2", A=[[-1.0]])))


R_STAR = 2 * np.pi / (3 * np.sqrt(3))


def rhp_zeros(delta, radius, points=400_001):
    """Zeros of an analytic ``delta`` in {Re s > 0, |s| < radius} by the argument principle
    (the boundary: the imaginary axis from i R to -i R, then the arc through R)."""
    w = np.linspace(radius, -radius, points)
    th = np.linspace(-np.pi / 2, np.pi / 2, points)
    path = np.concatenate([1j * w, radius * np.exp(1j * th)])
    ph = np.unwrap(np.angle(delta(path)))
    return int(round((ph[-1] - ph[0]) / (2 * np.pi)))


def delta_c(b):
    return lambda s: s + 2 - b * np.exp(-s) + np.exp(-2 * s)


def delta_two(r):
    return lambda s: s + np.exp(-s * r) + np.exp(-s * r / 2)


# ------------------------------------------------------------------------ references
def test_references_are_what_the_tests_say():
    # Example C: stable at b = 2.99, a real root s > 0 at b = 3.01 (Delta(0) = 3 - b < 0,
    # Delta(+inf) = +inf); |Delta(s) - s| <= 2 + b + 1 in Re s >= 0 bounds the radius
    assert rhp_zeros(delta_c(2.99), 12.0) == 0
    assert rhp_zeros(delta_c(3.01), 12.0) == 1
    assert delta_c(3.01)(0.0) < 0
    # two delays: stable just below r*, a pair in the right half-plane just above
    assert abs(delta_two(R_STAR)(1j * np.sqrt(3))) < 1e-12
    assert rhp_zeros(delta_two(0.999 * R_STAR), 6.0) == 0
    assert rhp_zeros(delta_two(1.001 * R_STAR), 6.0) == 2


# ------------------------------------------------------------------------ Example C
def test_example_c_certified_below_the_margin_and_never_above():
    ok = kr.analyze_stability(example_c(2.99), 1.0, degree="auto")
    assert ok.feasible and ok.certified and ok.degree >= 1
    assert "several delays" in ok.equations
    assert all(c.holds for c in ok.checks)
    assert ok.spectral_abscissa < 0  # the multi-delay roots agree
    bad = kr.analyze_stability(example_c(3.01), 1.0, degree="auto")
    assert not bad.feasible and not bad.certified
    assert bad.degrees_tried[-1] == 6  # up to the cap, and then "not certified"
    assert "not a proof of instability" in bad.message


def test_fixed_delays_do_not_move_with_r():
    # r is only the analysis argument: the same verdict and the same data at any r
    a = segment_data(example_c(2.99), 0.3, degree=2)
    b = segment_data(example_c(2.99), 7.0, degree=2)
    assert a.cuts == b.cuts == (-1.0, -2.0)
    for x, y in zip(a.segments, b.segments):
        assert np.array_equal(x.Mhat, y.Mhat) and np.array_equal(x.Fk, y.Fk)


# ------------------------------------------------------------------------ one segment
@pytest.mark.parametrize("r, degree", [(0.13, 0), (0.13, 2), (0.3, 0), (0.3, 2)])
def test_one_segment_is_the_paper(r, degree):
    """The paper's system through the segment builders: the same program, the same t*."""
    system = kr.read_system_file(kr.example_path("example_4_1")).system
    sd = segment_data(system, r, degree=degree)
    assert sd.signature()[0] == 1
    prog = multi_stability_program(system, sd.signature())
    sol = Solver(prog).solve(sd.as_dict())
    ref = StabilityTest(system, degree=degree)(r)
    assert prog.decision_variables == ref.decision_variables
    assert sol.margin == pytest.approx(ref.margin, rel=1e-8, abs=1e-12)
    assert (sol.certified and sol.margin > 1e-6) == ref.feasible == (r == 0.13)


# ------------------------------------------------------------------------ convergence
def lmi_margin(test, lo=0.05, hi=2.0, tol=1e-5):
    assert test(lo).feasible and not test(hi).feasible
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if test(mid).feasible else (lo, mid)
    return lo


def test_two_delay_margin_converges_to_the_true_one():
    system = two_scaling_delays()
    margins = [lmi_margin(StabilityTest(system, degree=d)) for d in range(5)]
    assert all(m < R_STAR for m in margins)  # sound
    assert all(b >= a - 1e-5 for a, b in zip(margins, margins[1:]))  # nested
    assert margins[0] < 0.95 * R_STAR  # degree 0 is conservative here ...
    assert margins[4] > R_STAR * (1 - 1e-4)  # ... degree 4 is not


def test_never_certified_just_beyond_the_true_margin():
    system = two_scaling_delays()
    for d in range(7):
        assert not StabilityTest(system, degree=d)(R_STAR * 1.001).feasible


# ------------------------------------------------------------------------ the sweep judge
def test_judge_across_structures():
    """x' = -2x - 0.5 x(t - r) + 0.5 x(t - 1) is stable for every r (|-0.5| + |0.5| < 2);
    its history is cut at -r and -1, in either order, and at r = 1 once only."""
    system = kr.DelaySystem(A1=[[-2.0]], delays=(kr.DelayTerm(at="r", A=[[-0.5]]),
                                                kr.DelayTerm(at=1.0, A=[[0.5]])))
    assert segment_data(system, 1.0).signature() == (1, (1,))
    assert segment_data(system, 0.5).cuts == (-0.5, -1.0)
    assert segment_data(system, 1.5).cuts == (-1.0, -1.5)
    judge = LMIJudge(system, degree=2, reuse=True)
    got = [judge(r)[0] for r in np.linspace(0.1, 0.11, 4)]
    assert all(got) and judge.reused >= 2
    assert judge(1.0)[0] and judge(1.5)[0] and judge(0.5)[0]


# ------------------------------------------------------------------------ dissipativity
def positive_system(delayed_w=False):
    """x' = -3x + 0.5 x(t - r) + int_{-r}^{-r/2} x + int_{-r/2}^0 e^tau x (+ w(t - 1)) + w,
    z = x: every coefficient and kernel is >= 0, so |G(i w)| <= G(0) and the L2 gain is
    G(0) = (1 [+ 1]) / (3 - 0.5 - r/2 - (1 - e^{-r/2})) exactly (attained at w = 0)."""
    seg1 = kr.KernelSegment(window=("-r", "-r/2"), basis=kr.KernelBasis.from_expressions(["1"]),
                            A3=[[1.0]])
    seg2 = kr.KernelSegment(window=("-r/2", "0"),
                            basis=kr.KernelBasis.from_expressions(["exp(tau)"]), A3=[[1.0]])
    delays = [kr.DelayTerm(at="r", A=[[0.5]])]
    if delayed_w:
        delays.append(kr.DelayTerm(at=1, B2=[[1.0]]))
    return kr.DelaySystem(A1=[[-3.0]], B2=[[1.0]], C1=[[1.0]], delays=tuple(delays),
                          segments=(seg1, seg2))


def positive_gain(r, delayed_w=False):
    return (2.0 if delayed_w else 1.0) / (3 - 0.5 - r / 2 - (1 - np.exp(-r / 2)))


@pytest.mark.parametrize("delayed_w", [False, True])
def test_l2_gain_of_a_kernel_in_two_segments(delayed_w):
    system = positive_system(delayed_w)
    true = positive_gain(1.0, delayed_w)
    g = [kr.analyze_dissipativity(system, 1.0, degree=d, check=False) for d in (0, 2)]
    assert all(x.certified for x in g)
    assert all(x.gamma >= true for x in g)  # an upper bound, always
    assert g[1].gamma <= true * (1 + 1e-4)  # and tight at degree 2
    assert "several delays" in g[1].equations


def test_fixed_supply_is_certified_above_the_gain_only():
    system = positive_system()
    true = positive_gain(1.0)
    up = kr.analyze_dissipativity(system, 1.0, degree=1, check=False,
                                  supply=kr.SupplyRate.l2_gain(1.01 * true))
    down = kr.analyze_dissipativity(system, 1.0, degree=3, check=False,
                                    supply=kr.SupplyRate.l2_gain(0.99 * true))
    assert up.certified and not down.certified


def test_dissipativity_one_segment_is_the_paper():
    from krasovskii._lmi.multi_delay import multi_dissipativity_program
    from krasovskii._tasks.dissipativity import solve_certified
    s0 = kr.read_system_file(kr.example_path("example_4_1")).system
    system = kr.DelaySystem(A1=s0.A1, A2=s0.A2, A3=s0.A3, basis=s0.basis, B2=[[1.0]],
                            C1=[[1.0]])
    ref = kr.analyze_dissipativity(system, 0.13, degree=0, check=False)
    sd = segment_data(system, 0.13)
    sig = sd.signature(with_w=True)
    _, sol, _ = solve_certified(
        lambda sup, b: multi_dissipativity_program(system, sup, sig, margin_bound=b),
        kr.SupplyRate.l2_gain(), sd.as_dict())
    assert sol.certified
    assert float(sol.values["gamma"][0, 0]) == pytest.approx(ref.gamma, rel=1e-6)


def test_proofs_of_several_delays():
    # (the robust analysis of several delays: tests/analysis/test_multi_delay_robust.py;
    # the proofs: tests/proofs/test_multi_delay_proofs.py)
    res = kr.analyze_dissipativity(positive_system(), 1.0, prove=True)
    assert res.proof.proved and res.gamma >= positive_gain(1.0)


# ------------------------------------------------------------------------ synthesis
def delayed_double_integrator():
    """x1' = x2, x2' = u(t - r) + w, z = [x1; 0.1 u]: the only input is delayed."""
    return kr.DelaySystem(A1=[[0.0, 1.0], [0.0, 0.0]], B1=np.zeros((2, 1)), B2=[[0.0], [1.0]],
                          C1=[[1.0, 0.0], [0.0, 0.0]], D1=[[0.0], [0.1]],
                          delays=(kr.DelayTerm(at="r", B1=[[0.0], [1.0]]),))


def closed_loop_checks(K, r):
    """Independent of the library: the RHP zeros of Delta(s) = s^2 - (k2 s + k1) e^{-s r}
    (|k2 s + k1| < |s|^2 on |s| = 10) and the largest |G(i w)| on a grid, G the map w -> z
    of x' = A1 x + B K x(t - r) + B2 w, z = (C1 + D1 K) x."""
    k1, k2 = float(K[0, 0]), float(K[0, 1])
    zeros = rhp_zeros(lambda s: s ** 2 - (k2 * s + k1) * np.exp(-s * r), 10.0)
    A1, B = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    Cz = np.array([[1.0, 0.0], [0.0, 0.0]]) + np.array([[0.0], [0.1]]) @ K
    w = np.concatenate([np.linspace(0.0, 2.0, 20001), np.linspace(2.0, 50.0, 4801)])
    gains = [np.linalg.norm(Cz @ np.linalg.solve(1j * x * np.eye(2) - A1 - B @ K * np.exp(-1j * x * r),
                                                B), 2) for x in w]
    return zeros, max(gains)


def test_synthesis_with_a_delayed_input():
    res = kr.synthesize(delayed_double_integrator(), 2.0, degree=1)
    assert res.K is not None and res.gamma is not None
    assert res.verdict == kr.Verdict.FEASIBLE
    zeros, gain = closed_loop_checks(res.K, 2.0)
    assert zeros == 0  # the closed loop is stable
    assert gain <= res.gamma * (1 + 1e-6)  # the certified gamma bounds its true L2 gain
    assert gain >= 0.99 * res.gamma  # and is nearly tight here
    # the library's own judges (multi-delay roots and L2 gain) agree
    assert res.certified and res.closed_loop_abscissa < 0
    assert res.closed_loop_l2_gain == pytest.approx(gain, rel=1e-4)


def test_synthesis_tuning_improves_gamma():
    plain = kr.synthesize(delayed_double_integrator(), 2.0, degree=1)
    tuned = kr.synthesize(delayed_double_integrator(), 2.0, degree=1, tune=True)
    assert tuned.gamma < 0.9 * plain.gamma
    zeros, gain = closed_loop_checks(tuned.K, 2.0)
    assert zeros == 0 and gain <= tuned.gamma * (1 + 1e-6)


def test_synthesis_refuses_what_it_cannot_do():
    plant = delayed_double_integrator()
    with pytest.raises(kr.ValidationError, match="eps"):
        kr.synthesize(plant, 2.0, tune=kr.TuningOptions(eps=[0.5]))


# ------------------------------------------------------------------------ segment data
def test_segment_data_describe_the_kernel_on_its_segment():
    """Rebuilt with scipy from the data alone (f(sigma) = expm(N sigma) f(top)): the kernel
    0.3 - 0.5 sin 12 tau + 2 cos 12 tau on [-r, -r/2] (numpy's cos and sin), the Gram
    matrix (Gauss-Legendre, 40 nodes) and the bottom values."""
    import scipy.linalg as sla
    basis = kr.KernelBasis.from_expressions(["1", "sin(12*tau)", "cos(12*tau)"])
    seg = kr.KernelSegment(window=("-r", "-r/2"), basis=basis, A3=[[0.3, -0.5, 2.0]])
    system = kr.DelaySystem(A1=[[-1.0]], segments=(seg,))
    r = 0.8
    sd = segment_data(system, r, degree=2)
    assert sd.cuts == (-0.4, -0.8)
    free, kern = sd.segments
    assert free.kernel is None and free.rho == 3  # l_0, l_1, l_2
    assert kern.kernel == 0 and kern.rho == 3 + 2  # the constant is in span(m): l_1, l_2
    x, wq = np.polynomial.legendre.leggauss(40)
    for s in (free, kern):
        L = s.length
        N, f0 = s.Mhat, s.M0.ravel()
        sig = 0.5 * L * (x - 1.0)
        f = np.array([sla.expm(N * t) @ f0 for t in sig])
        gram = (f * (0.5 * L * wq)[:, None]).T @ f
        assert np.allclose(gram @ s.F, np.eye(s.rho), atol=1e-9)
        assert np.allclose(sla.expm(-N * L) @ f0, s.Mr.ravel(), atol=1e-9)
        tau = sig + s.top
        want = (0.3 - 0.5 * np.sin(12 * tau) + 2 * np.cos(12 * tau)) if s.kernel == 0 else 0 * tau
        assert np.allclose(f @ s.A3.ravel(), want, atol=1e-9)


def test_a_kernel_split_in_two_segments_certifies_at_least_the_paper():
    """Example 4.1 with its kernel written as two segments [-r, -r/2], [-r/2, 0]: the same
    system; the functional per segment contains the paper's, so it certifies where the
    paper's does (r = 0.13) and still not where the system is unstable (r = 0.3)."""
    s0 = kr.read_system_file(kr.example_path("example_4_1")).system
    split = kr.DelaySystem(A1=s0.A1, A2=s0.A2, segments=(
        kr.KernelSegment(window=("-r", "-r/2"), basis=s0.basis, A3=s0.A3),
        kr.KernelSegment(window=("-r/2", "0"), basis=s0.basis, A3=s0.A3)))
    assert segment_data(split, 0.13).signature() == (2, (3, 3))
    for d in (0, 1):
        assert StabilityTest(s0, degree=d)(0.13).feasible
        assert StabilityTest(split, degree=d)(0.13).feasible
        assert not StabilityTest(split, degree=d)(0.3).feasible
