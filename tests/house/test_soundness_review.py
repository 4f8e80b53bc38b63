"""Regressions found by the adversarial review of issue 15 (each against an independent
reference computed here in mpmath)."""

import mpmath as mp
import pytest

import krasovskii as kr

pytestmark = pytest.mark.proofs


def _touching():
    # x' = -x/2 - 6 int cos(12 tau) x(t + tau) dtau: det Delta(0; r) = (1 + sin 12 r) / 2 >= 0,
    # a double zero at r = pi/8 (a real root touches s = 0 there without crossing)
    basis = kr.KernelBasis.from_expressions(["1", "sin(12*tau)", "cos(12*tau)"])
    return kr.DelaySystem(A1=[[-0.5]], A3=[[0, 0, -6]], basis=basis)


def _rightmost_real_root(r):
    with mp.workdps(60):
        r = mp.mpf(r)
        D = lambda s: s + mp.mpf(1) / 2 + 6 * mp.quad(  # noqa: E731
            lambda t: mp.cos(12 * t) * mp.exp(s * t), [-r, 0])
        return mp.findroot(D, mp.mpf(0))


def test_touching_real_root_is_not_validated_unstable():
    """At the float nearest pi/8 (below it) the real root is at -6.3e-33: Newton's candidate
    +4e-17 had been reported as a validated abscissa with the verdict "unstable", while the
    Krawczyk disc (radius ~1e-25) held the exact root, not the candidate."""
    r = 0.39269908169872414
    truth = _rightmost_real_root(r)
    assert -1e-31 < truth < 0  # stable, by a hair
    res = kr.spectrum(_touching(), r, count=3, validate=True)
    assert res.verdict != "unstable"
    assert res.verdict in ("stable", "unknown")
    # the validated abscissa is within rounding of the disc that holds the exact root
    assert abs(res.abscissa - float(truth)) <= 1e-14


def test_validated_unstable_needs_a_proved_root():
    """A clearly unstable delay stays "unstable" (the root proved right of the axis)."""
    r = 0.3927  # det Delta(0; r) < 0 nowhere here: take the c3 system instead
    basis = kr.KernelBasis.from_expressions(["1", "sin(12*tau)", "cos(12*tau)"])
    sys = kr.DelaySystem(A1=[[-0.4165]], A3=[[0, 0, -5]], basis=basis)
    with mp.workdps(40):  # det Delta(0; r) = 0.4165 + (5/12) sin(12 r) < 0: a real root > 0
        assert mp.mpf("0.4165") + mp.mpf(5) / 12 * mp.sin(12 * mp.mpf(r)) < 0
    res = kr.spectrum(sys, r, count=3, validate=True)
    assert res.verdict == "unstable"
    assert res.abscissa > 0


def test_a_root_exactly_at_zero_is_not_validated_unstable():
    """x' = -x + x(t - 1): s = 0 is a root exactly (det Delta(0) = 1 - 1 = 0, checked in
    mpmath, and the simple root's derivative 1 + r = 2 != 0); neither "stable" nor
    "unstable" is true, the float candidate (~ +4e-17) had been called validated-unstable."""
    with mp.workdps(40):
        assert mp.mpf(0) + 1 - mp.exp(0) == 0
    res = kr.spectrum(kr.DelaySystem(A1=[[-1.0]], A2=[[1.0]]), 1.0, count=2, validate=True)
    assert res.verdict == "unknown"
    assert abs(res.abscissa) <= 1e-14
