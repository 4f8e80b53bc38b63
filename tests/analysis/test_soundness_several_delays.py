"""Attacks on "certified" for several delays (issue 17): inputs built to sit just beyond the
stability margin, judged against a closed-form fact, not against the library's roots.

x' = -2 x + x(t - r/2) + (1 + eps) x(t - 2 r): Delta(s) = s + 2 - e^{-s r/2} - (1 + eps) e^{-2 s r}
is real on the real axis, Delta(0) = -eps and Delta(s) -> +inf, so for eps > 0 there is a
real root s > 0 at every r (the system is unstable, whatever the LMIs say); for eps < 0 the
system is stable for every r (|1| + |1 + eps| < 2 bounds every delayed term: a classic
delay-independent condition).
"""

import pytest

import krasovskii as kr


def _system(eps):
    return kr.DelaySystem(A1=[[-2.0]], delays=(kr.DelayTerm(at="r/2", A=[[1.0]]),
                                               kr.DelayTerm(at="2*r", A=[[1.0 + eps]])))


@pytest.mark.parametrize("eps", [1e-3, 1e-5, 1e-7])
@pytest.mark.parametrize("r", [0.1, 1.0])
def test_never_certified_just_beyond_the_margin(eps, r):
    res = kr.analyze_stability(_system(eps), r, degree="auto")
    assert not res.certified and res.status != kr.Status.CERTIFIED


@pytest.mark.parametrize("eps", [-1e-5, -1e-3])
def test_certified_just_inside_the_margin(eps):
    res = kr.analyze_stability(_system(eps), 0.5, degree="auto")
    assert res.certified
