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
