"""Characteristic roots: collocation + Newton (krasovskii._judges.spectrum)."""

import dataclasses
import json
import math

import mpmath as mp
import numpy as np
import pytest
import sympy as sp
from scipy import integrate
from scipy.special import lambertw

from krasovskii import DelaySystem, KernelBasis
from krasovskii._errors import ValidationError
from krasovskii._model.expressions import TAU
from krasovskii._interface.files import example_path, read_system_file
from krasovskii._judges.spectrum import (SpectrumResult, characteristic_matrix, spectral_abscissa,
                                 spectrum)

K_PAPER = [[1.7839, -6.3792]]


def load(name):
    return read_system_file(example_path(name)).system


@pytest.fixture(scope="module")
def ex41():
    return load("example_4_1")


@pytest.fixture(scope="module")
def ex421():
    return load("example_4_2_1")


# ---------------------------------------------------------------- Example 4.1
def _ex41_root_mp(r, s0):
    """The real root of s - 0.395 + 5 int_{-r}^0 cos(12 tau) e^{s tau} dtau near s0 (mpmath)."""
    mp.mp.dps = 40
    r = mp.mpf(r)

    def f(s):
        i12 = 12j
        I = ((1 - mp.exp(-(s + i12) * r)) / (s + i12)
             + (1 - mp.exp(-(s - i12) * r)) / (s - i12)) / 2
        return s - mp.mpf("0.395") + 5 * I
    return float(mp.re(mp.findroot(f, mp.mpf(s0))))


@pytest.mark.parametrize("r, paper", [(0.13, -0.02208026), (0.3, 0.52054906)])
def test_example_4_1_abscissa(ex41, r, paper):
    a = spectral_abscissa(ex41, r)
    assert abs(a - paper) < 5.1e-9  # the reference is rounded to 8 decimals
    assert abs(a - _ex41_root_mp(r, paper)) < 1e-10  # high-precision root of the same equation
    res = spectrum(ex41, r)
    assert res.abscissa == pytest.approx(a, abs=1e-12)
    assert res.roots[0].imag == 0.0
    assert res.complete


def _boundaries():
    a = math.asin(0.948)
    return [a / 12, (math.pi - a) / 12, a / 12 + math.pi / 6, (math.pi - a) / 12 + math.pi / 6,
            a / 12 + 4 * math.pi / 6]


@pytest.mark.parametrize("r", _boundaries())
def test_example_4_1_root_at_zero_on_the_boundaries(ex41, r):
    # -0.395 + 5 sin(12 r)/12 = 0: a real root sits exactly at s = 0
    assert abs(spectral_abscissa(ex41, r)) < 1e-9


def test_example_4_1_stable_exactly_inside_the_first_interval(ex41):
    lo, hi = _boundaries()[:2]
    assert spectral_abscissa(ex41, 0.5 * (lo + hi)) < 0
    assert spectral_abscissa(ex41, lo - 1e-4) > 0
    assert spectral_abscissa(ex41, hi + 1e-4) > 0
    assert spectral_abscissa(ex41, lo + 1e-4) < 0
    assert spectral_abscissa(ex41, hi - 1e-4) < 0


# ---------------------------------------------------------------- analytic roots
def test_scalar_discrete_delay_matches_lambert_w():
    # x' = a x + b x(t - r): the roots are a + W_k(b r e^{-a r}) / r
    a, b, r = -1.0, -2.0, 1.0
    sys = DelaySystem(A1=[[a]], A2=[[b]])
    res = spectrum(sys, r, count=10)
    exact = np.array([a + lambertw(b * r * np.exp(-a * r), k) / r for k in range(-20, 21)])
    exact = exact[np.lexsort((-exact.imag, -exact.real))][:10]
    assert res.roots.shape == (10,)
    for z in exact:
        assert np.min(np.abs(res.roots - z)) < 1e-10 * (1 + abs(z))
    assert res.abscissa == pytest.approx(exact[0].real, abs=1e-12)
    assert np.all(res.residuals < 1e-12)


def test_scalar_constructed_real_root():
    # pick the root s0 and solve for b: s0 - a - b e^{-s0 r} = 0
    a, r, s0 = 0.5, 1.3, -0.7
    b = (s0 - a) * np.exp(s0 * r)
    res = spectrum(DelaySystem(A1=[[a]], A2=[[b]]), r, count=12)
    assert np.min(np.abs(res.roots - s0)) < 1e-10
    # the principal branch is the rightmost root
    w0 = a + lambertw(b * r * np.exp(-a * r), 0).real / r
    assert res.abscissa == pytest.approx(w0, abs=1e-10)


def test_constant_distributed_kernel_constructed_root():
    # s - a - c (1 - e^{-s r}) / s = 0 with the root s0 (and s = 0 is NOT a root)
    a, r, s0 = 0.5, 1.3, -0.7
    c = (s0 - a) * s0 / (1 - np.exp(-s0 * r))
    sys = DelaySystem(A1=[[a]], A3=[[c]], basis=KernelBasis.from_expressions(["1"]))
    res = spectrum(sys, r, count=8)
    assert res.abscissa == pytest.approx(s0, abs=1e-10)
    assert np.min(np.abs(res.roots)) > 0.1  # no spurious root at s = -eig(M) = 0
    # a second real root of s^2 - a s - c + c e^{-s r} = 0, checked in high precision
    mp.mp.dps = 30
    f = lambda s: s * s - a * s - c + c * mp.exp(-s * r)
    s1 = res.roots[1]
    assert s1.imag == 0
    assert abs(float(mp.findroot(f, mp.mpf(s1.real))) - s1.real) < 1e-10


def test_no_delay_is_the_matrix_spectrum():
    A = np.array([[0.0, 1.0], [-2.0, -0.3]])
    res = spectrum(DelaySystem(A1=A), 1.0)
    ev = np.linalg.eigvals(A)
    assert res.roots.size == 2
    assert np.allclose(np.sort_complex(res.roots), np.sort_complex(ev), atol=1e-13)


# ---------------------------------------------------------------- Example 4.2.1
def test_example_4_2_1_open_loop(ex421):
    res = spectrum(ex421, 1.0)
    assert res.abscissa > 0
    assert res.roots[0].imag == 0.0
    assert res.abscissa == pytest.approx(0.7128, abs=5e-5)


def test_example_4_2_1_closed_loop(ex421):
    cl = ex421.closed_loop(K_PAPER)
    res = spectrum(cl, 1.0)
    z = res.roots[0]
    assert z.real == pytest.approx(-0.1606, abs=5e-5)
    assert z.imag == pytest.approx(1.559, abs=5e-4)
    assert res.roots[1] == pytest.approx(np.conj(z), abs=1e-14)
    assert spectral_abscissa(cl, 1.0) == pytest.approx(z.real, abs=1e-12)


def test_no_spurious_roots_at_minus_eig_M(ex421):
    # m = [1, 10 e^tau sin 20 tau, 10 e^tau cos 20 tau]: -eig(M) = 0, -1 +- 20i
    mu = np.linalg.eigvals(ex421.basis.M)
    for system in (ex421, ex421.closed_loop(K_PAPER)):
        res = spectrum(system, 1.0, count=30)
        for p in -mu:
            assert np.min(np.abs(res.roots - p)) > 1e-3
        assert np.all(res.residuals < 1e-9)
        # and Delta is far from singular there: these points are not roots
        D = characteristic_matrix(system, 1.0, -mu)
        assert np.all(np.abs(np.linalg.det(D)) > 1e-2)


def test_characteristic_matrix_against_quadrature(ex421):
    """Delta(s) with the kernel integral computed independently by scipy.integrate.quad."""
    r = 1.0
    A3b = ex421.kernel_blocks("A3")
    for s in [0.0, 0.3 + 2j, -1 + 20j, -1 - 20j, 2.0 - 7j]:
        def part(f):
            re = integrate.quad(lambda t: (np.exp(s * t) * f(t)).real, -r, 0, limit=200,
                                epsabs=1e-13, epsrel=1e-12)[0]
            im = integrate.quad(lambda t: (np.exp(s * t) * f(t)).imag, -r, 0, limit=200,
                                epsabs=1e-13, epsrel=1e-12)[0]
            return re + 1j * im
        fs = [sp.lambdify(TAU, e, "math") for e in ex421.basis.expressions]
        J = np.array([part(lambda t, f=f: float(f(t))) for f in fs])
        ref = (s * np.eye(2) - ex421.A1 - ex421.A2 * np.exp(-s * r)
               - np.tensordot(J, A3b, axes=(0, 0)))
        D, dD = characteristic_matrix(ex421, r, s, derivative=True)
        assert np.allclose(D, ref, rtol=0, atol=1e-11)
        h = 1e-6
        fd = (characteristic_matrix(ex421, r, s + h)
              - characteristic_matrix(ex421, r, s - h)) / (2 * h)
        assert np.allclose(dD, fd, atol=1e-7)


def test_polynomial_basis_takes_the_general_path():
    # Legendre / monomial bases have a defective M: J comes from the block exponential
    basis = KernelBasis.monomials(2)
    sys = DelaySystem(A1=[[-0.5]], A2=[[0.3]], A3=[[-1.0, 2.0, 0.5]], basis=basis)
    res = spectrum(sys, 0.8, count=6)
    assert np.all(res.residuals < 1e-12)
    # independent check of every root: the integral by quadrature
    for z in res.roots:
        k = lambda t: (-1.0 + 2.0 * t + 0.5 * t * t) * np.exp(z * t)
        I = (integrate.quad(lambda t: k(t).real, -0.8, 0)[0]
             + 1j * integrate.quad(lambda t: k(t).imag, -0.8, 0)[0])
        assert abs(z + 0.5 - 0.3 * np.exp(-0.8 * z) - I) < 1e-10 * (1 + abs(z))
    # the same kernel in an equivalent basis has the same roots
    T = np.array([[1.0, 0.5, 0.0], [0.0, 2.0, 0.0], [0.3, 0.0, 1.0]])
    res2 = spectrum(sys.with_basis(T), 0.8, count=6)
    assert np.allclose(res.roots, res2.roots, atol=1e-10)


def test_fixed_N_agrees_with_automatic(ex41, ex421):
    for system, r in ((ex41, 0.3), (ex41, 1.7), (ex421.closed_loop(K_PAPER), 1.0)):
        auto = spectrum(system, r, count=4)
        fixed = spectrum(system, r, count=4, N=auto.N + 30)
        assert np.allclose(auto.roots, fixed.roots, atol=1e-10)


def test_many_roots_are_found_and_sorted(ex41):
    res = spectrum(ex41, 2.6, count=20)
    assert res.roots.size == 20
    re = res.roots.real
    assert np.all(np.diff(re) <= 1e-12)
    assert np.all(res.residuals < 1e-9)
    assert res.complete
    # conjugate pairs are both present
    for z in res.roots[:-1]:
        if z.imag != 0:
            assert np.min(np.abs(res.roots - np.conj(z))) < 1e-12


# ---------------------------------------------------------------- results and checks
def test_result_is_frozen_and_json_ready(ex41):
    res = spectrum(ex41, 0.3)
    assert isinstance(res, SpectrumResult)
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.abscissa = 0.0
    with pytest.raises(ValueError):
        res.roots[0] = 0.0
    d = json.loads(json.dumps(res.to_dict()))
    assert d["abscissa"] == pytest.approx(0.52054906, abs=1e-8)
    assert d["roots"][0] == [pytest.approx(res.abscissa), 0.0]
    assert d["dropped_spurious"] == res.dropped_spurious
    assert "abscissa" in str(res) and "0.52054905" in str(res)


@pytest.mark.parametrize("r", [0, -1.0, float("nan"), float("inf"), "abc", None])
def test_bad_delay_is_rejected(ex41, r):
    with pytest.raises(ValidationError, match="r:"):
        spectrum(ex41, r)
    with pytest.raises(ValidationError, match="r:"):
        spectral_abscissa(ex41, r)


def test_bad_arguments_are_rejected(ex41):
    with pytest.raises(ValidationError, match="count"):
        spectrum(ex41, 0.3, count=0)
    with pytest.raises(ValidationError, match="N"):
        spectrum(ex41, 0.3, N=1)
    with pytest.raises(ValidationError, match="system"):
        spectrum("not a system", 0.3)


def test_too_few_nodes_drops_spurious_and_says_incomplete(ex41):
    # N fixed far too small: the reported roots are still genuine (exact residuals), the
    # artefacts are counted, and the list is not certified
    res = spectrum(ex41, 2.6, count=6, N=3)
    assert res.dropped_spurious > 0
    assert not res.complete
    assert np.all(res.residuals < 1e-9)
    assert res.abscissa == pytest.approx(spectral_abscissa(ex41, 2.6), abs=1e-10)
