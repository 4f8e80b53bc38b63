"""Characteristic roots of systems with several delays and kernel segments (issue 17).

Every reference is computed independently of the library: mpmath's findroot on the
scalar characteristic function written out by hand, Lambert-W closed forms of factors,
mpmath quadrature of the kernel integrals, and sign arguments on the real axis.
"""

import mpmath as mp
import numpy as np
import pytest
from scipy.special import lambertw

import krasovskii as kr
from krasovskii._judges.spectrum.validate import validate_roots


# ---------------------------------------------------------------- PIETOOLS Example C
def example_c(b):
    """x' = -2 x + b x(t - 1) - x(t - 2): the delays are fixed numbers."""
    return kr.DelaySystem(A1=[[-2.0]], delays=(kr.DelayTerm(1.0, A=[[b]]),
                                               kr.DelayTerm(2.0, A=[[-1.0]])))


def delta_c(b):
    return lambda s: s + 2 - b * mp.exp(-s) + mp.exp(-2 * s)


def real_root(f, lo, hi):
    """A real zero of f in [lo, hi] where f changes sign (bisection, then Newton)."""
    with mp.workdps(40):
        assert mp.sign(f(mp.mpf(lo))) != mp.sign(f(mp.mpf(hi)))
        return float(mp.findroot(f, (mp.mpf(lo), mp.mpf(hi)), solver="anderson"))


def test_example_c_unstable_at_3_01_has_the_positive_real_root():
    b = 3.01
    # Delta(0) = 3 - b < 0 and Delta(s) -> +inf as s -> +inf: a positive real root
    f = delta_c(b)
    assert f(0) < 0 and f(5) > 0
    ref = real_root(f, 0.0, 5.0)
    sp = kr.spectrum(example_c(b), 1.0, count=6)
    assert sp.verdict == "unstable"
    assert sp.roots[0].imag == 0 and sp.roots[0].real > 0
    assert sp.roots[0].real == pytest.approx(ref, rel=1e-12)
    # the list is complete, and every root is a zero of the hand-written Delta
    assert sp.complete
    for z in sp.roots:
        with mp.workdps(30):
            zz = mp.findroot(f, mp.mpc(z))
        assert abs(complex(zz) - z) <= 1e-12 * (1 + abs(z))
    # proved on the exact equation: an enclosure strictly right of the axis
    v = kr.spectrum(example_c(b), 1.0, count=2, validate=True)
    assert v.verdict == "unstable" and v.enclosures[0].real_lower > 0


def test_example_c_stable_at_2_99_complete_negative_abscissa():
    b = 2.99
    f = delta_c(b)
    # Delta(0) = 0.01 > 0, Delta(-1/2) < 0: a real root in (-1/2, 0)
    ref = real_root(f, -0.5, 0.0)
    sp = kr.spectrum(example_c(b), 1.0, count=8)
    assert sp.verdict == "stable" and sp.complete
    assert sp.abscissa < 0
    assert sp.abscissa == pytest.approx(ref, rel=1e-12)
    # the complex roots are zeros of the hand-written Delta too
    for z in sp.roots:
        with mp.workdps(30):
            assert abs(complex(mp.findroot(f, mp.mpc(z))) - z) <= 1e-12 * (1 + abs(z))
    v = kr.spectral_verdict(example_c(b), 1.0)
    assert v.verdict == "stable" and v.abscissa == pytest.approx(ref, rel=1e-12)
    val = kr.spectrum(example_c(b), 1.0, count=4, validate=True)
    assert val.verdict == "stable" and all(val.validated)


def test_example_c_margin_is_exactly_3():
    # Delta(0) = 3 - b: the real root crosses the axis at b = 3, with Delta'(0) = b - 1,
    # so near b = 3 it is (b - 3) / 2 to first order
    for eps in (1e-3, 1e-6):
        lo, hi = kr.spectrum(example_c(3 - eps), 1.0, count=2), \
            kr.spectrum(example_c(3 + eps), 1.0, count=2)
        assert lo.verdict == "stable" and hi.verdict == "unstable"
        for sp, sign in ((lo, -1), (hi, 1)):
            assert sp.roots[0].imag == 0
            assert sp.roots[0].real == pytest.approx(sign * eps / 2, rel=2 * eps)


def test_fixed_delays_do_not_move_with_r():
    a = kr.spectrum(example_c(2.5), 0.3, count=6)
    b = kr.spectrum(example_c(2.5), 7.0, count=6)
    assert a.complete and b.complete
    np.testing.assert_allclose(a.roots, b.roots, rtol=1e-12)


# ---------------------------------------------------------------- the same system twice
BASIS = kr.KernelBasis.from_expressions(["1", "sin(3*tau)", "cos(3*tau)"])
A2 = np.array([[0.4, 0.0], [0.2, -0.3]])
A3 = np.array([[0.2, 0, 0.1, 0.05, -0.1, 0], [0, 0.1, 0, 0.2, 0.1, -0.1]])
C3 = [[0.1, 0, 0, 0.1, 0.2, 0]]
COMMON = dict(A1=[[-3, 1], [0.5, -2]], B2=[[1], [0.5]], C1=[[1, 0]], D2=[[0.1]])


def paper_form():
    return kr.DelaySystem(A2=A2, A3=A3, basis=BASIS, C2=[[0.2, 0.1]], C3=C3, **COMMON)


def split_form():
    """A2 as a DelayTerm at "r", the kernel on [-r, 0] cut into two segments."""
    return kr.DelaySystem(
        delays=(kr.DelayTerm("r", A=A2, C=[[0.2, 0.1]]),),
        segments=(kr.KernelSegment(("-r", "-r/2"), BASIS, A3=A3, C3=C3),
                  kr.KernelSegment(("-r/2", "0"), BASIS, A3=A3, C3=C3)), **COMMON)


@pytest.mark.parametrize("r", [0.5, 1.0, 3.0])
def test_paper_and_multi_delay_forms_have_the_same_roots(r):
    a = kr.spectrum(paper_form(), r, count=10)
    b = kr.spectrum(split_form(), r, count=10)
    assert a.verdict == b.verdict and a.complete and b.complete
    np.testing.assert_allclose(b.roots, a.roots, rtol=1e-10)
    s = np.array([0.3 + 1j, -2 + 5j, 10j, 0.0, 200j])
    for x, y in zip(kr.characteristic_matrix(paper_form(), r, s, derivative=True),
                    kr.characteristic_matrix(split_form(), r, s, derivative=True)):
        np.testing.assert_allclose(y, x, rtol=1e-10, atol=1e-12)


def test_split_form_roots_are_validated():
    sp = kr.spectrum(split_form(), 1.0, count=4, validate=True)
    assert all(sp.validated) and sp.verdict == "stable"
    ref = kr.spectrum(paper_form(), 1.0, count=4)
    for e, z in zip(sp.enclosures, ref.roots):
        assert abs(e.center - z) <= e.radius + 1e-12 * (1 + abs(z))


# ---------------------------------------------------------------- a factoring system
def lambert_roots(a, c, h, branches=range(-6, 7)):
    """The roots of s + a - c e^{-s h} = 0: s = -a + W_k(c h e^{a h}) / h."""
    return np.array([-a + complex(lambertw(c * h * np.exp(a * h), k)) / h for k in branches])


def test_two_delays_diagonal_system_against_lambert_w():
    # x1' = -x1 + 0.5 x1(t - r),  x2' = -2 x2 - 1.5 x2(t - r/2): Delta is diagonal
    r = 1.3
    sys_ = kr.DelaySystem(A1=[[-1.0, 0], [0, -2.0]],
                          delays=(kr.DelayTerm("r", A=[[0.5, 0], [0, 0]]),
                                  kr.DelayTerm("r/2", A=[[0, 0], [0, -1.5]])))
    ref = np.concatenate([lambert_roots(1.0, 0.5, r), lambert_roots(2.0, -1.5, r / 2)])
    sp = kr.spectrum(sys_, r, count=12)
    assert sp.complete and sp.verdict == "stable"
    for z in sp.roots:
        assert np.min(np.abs(ref - z)) <= 1e-10 * (1 + abs(z))
    # the rightmost root is from the principal branch of one factor (real coefficients)
    rightmost = max(lambert_roots(1.0, 0.5, r, [0])[0].real,
                    lambert_roots(2.0, -1.5, r / 2, [0])[0].real)
    assert sp.abscissa == pytest.approx(rightmost, rel=1e-12)


# ---------------------------------------------------------------- kernel segments
SEG_POLY = kr.KernelBasis.monomials(1)
SEG_TRIG = kr.KernelBasis.from_expressions(["sin(2*tau)", "cos(2*tau)"])


def segment_system():
    """A fixed delay, a polynomial kernel on [-r, -r/2] and a trigonometric one on
    [-r/2, -0.1] (a window ending before 0)."""
    return kr.DelaySystem(
        A1=[[-2.0, 1.0], [0.0, -1.0]],
        delays=(kr.DelayTerm(0.7, A=[[0.3, 0.0], [0.2, -0.5]]),),
        segments=(kr.KernelSegment(("-r", "-r/2"), SEG_POLY,
                                   A3=[[0.4, 0.0, -0.3, 0.1], [0.0, 0.2, 0.1, 0.0]]),
                  kr.KernelSegment(("-r/2", -0.1), SEG_TRIG,
                                   A3=[[0.5, 0.0, 0.2, 0.1], [0.0, -0.3, 0.0, 0.4]])))


def delta_mp(s, r, panels=30):
    """Delta(s) and Delta'(s) written out, the kernel integrals by mpmath quadrature."""
    s = mp.mpc(s)
    A1 = mp.matrix([[-2, 1], [0, -1]])
    Ad = mp.matrix([[0.3, 0], [0.2, -0.5]])
    P = np.array([[0.4, 0.0, -0.3, 0.1], [0.0, 0.2, 0.1, 0.0]])
    T = np.array([[0.5, 0.0, 0.2, 0.1], [0.0, -0.3, 0.0, 0.4]])
    D = s * mp.eye(2) - A1 - Ad * mp.exp(-s * 0.7)
    Dp = mp.eye(2) + 0.7 * Ad * mp.exp(-s * 0.7)
    for X, funcs, (a, b) in ((P, [lambda t: 1, lambda t: t], (-r, -r / 2)),
                             (T, [lambda t: mp.sin(2 * t), lambda t: mp.cos(2 * t)],
                              (-r / 2, -0.1))):
        pts = mp.linspace(a, b, panels)
        for i, fi in enumerate(funcs):
            Bi = mp.matrix(X[:, 2 * i:2 * i + 2].tolist())
            D -= Bi * mp.quad(lambda t: fi(t) * mp.exp(s * t), pts)
            Dp -= Bi * mp.quad(lambda t: t * fi(t) * mp.exp(s * t), pts)
    return D, Dp


@pytest.mark.parametrize("s", [0.0, 1e-3, 0.5 + 2j, -3 + 10j, 40j, -20 + 300j])
def test_segment_kernel_delta_against_mpmath_quadrature(s):
    r = 2.0
    with mp.workdps(30):
        D, Dp = delta_mp(s, r)
        D, Dp = np.array(D.tolist(), complex), np.array(Dp.tolist(), complex)
    got, gotp = kr.characteristic_matrix(segment_system(), r, s, derivative=True)
    scale = abs(s) + 5 * np.exp(-min(np.real(s), 0) * r)
    assert np.max(np.abs(got - D)) <= 1e-13 * scale
    assert np.max(np.abs(gotp - Dp)) <= 1e-13 * scale * (1 + r)


def test_segment_kernel_roots_against_mpmath():
    r = 2.0
    sp = kr.spectrum(segment_system(), r, count=5)
    assert sp.complete and sp.verdict in ("stable", "unstable")
    with mp.workdps(20):
        det = lambda z: mp.det(delta_mp(z, r, panels=6)[0])
        for z in sp.roots[:2]:
            ref = complex(mp.findroot(det, mp.mpc(z)))
            assert abs(ref - z) <= 1e-10 * (1 + abs(z))
    assert all(kr.spectrum(segment_system(), r, count=3, validate=True).validated)


def test_root_bound_holds_for_every_term():
    # a large delayed gain in a further delay and a strong kernel segment: the bound
    # R(alpha) must hold for every root found with Re s >= alpha
    from krasovskii._judges.spectrum.characteristic import CharacteristicProblem
    sys_ = kr.DelaySystem(A1=[[-1.0]], delays=(kr.DelayTerm("r/3", A=[[-4.0]]),),
                          segments=(kr.KernelSegment(("-r", "-r/2"), SEG_POLY,
                                                     A3=[[3.0, -2.0]]),))
    r = 1.5
    sp = kr.spectrum(sys_, r, count=20)
    assert sp.complete
    P = CharacteristicProblem(sys_, r)
    for alpha in (-3.0, -1.0, float(sp.roots[-1].real)):
        R = P.bound(alpha)
        assert all(abs(z) <= R for z in sp.roots if z.real >= alpha)


def test_large_gain_on_a_short_further_delay_against_lambert_w():
    # x' = -20 x(t - r/20): s = W_k(-20 h) / h, h = r/20; the roots reach |s| ~ 100 and
    # only the further delay's term in the root bound makes the list complete
    r = 1.0
    h = r / 20
    sys_ = kr.DelaySystem(A1=[[0.0]], delays=(kr.DelayTerm("r/20", A=[[-20.0]]),))
    ref = lambert_roots(0.0, -20.0, h, range(-8, 9))
    sp = kr.spectrum(sys_, r, count=12)
    assert sp.complete and sp.verdict == "stable"
    for z in sp.roots:
        assert np.min(np.abs(ref - z)) <= 1e-10 * (1 + abs(z))
    # the twelve rightmost of the closed forms, conjugates included
    want = np.sort_complex(ref[np.argsort(-ref.real, kind="stable")][:12])
    np.testing.assert_allclose(np.sort_complex(sp.roots), want, rtol=1e-10)


def test_validation_rejects_roots_of_another_system():
    # the candidates of the two-segment system are not roots of the one-segment system:
    # any enclosure the validation gives must hold a root of that other system
    one = kr.DelaySystem(delays=split_form().delays, segments=split_form().segments[:1],
                         **COMMON)
    cand = kr.spectrum(split_form(), 1.0, count=4).roots
    true = kr.spectrum(one, 1.0, count=8).roots
    for e in validate_roots(one, 1.0, cand):
        if e.validated:
            assert np.min(np.abs(true - e.center)) <= e.radius + 1e-9
