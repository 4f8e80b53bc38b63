"""Soundness of the spectral judge (issue 15, "complete means complete").

Whenever ``spectrum`` says "stable", ``complete`` or ``abscissa_validated``, an independent
reference must agree:

* the kernel transform J(s) against mpmath (exact polynomial / exponential integrals in
  60 digits), near s = 0 and far from it, up to r = 200;
* the sign of det Delta(0) in mpmath: Delta(0) < 0 for a scalar system means a real root
  s > 0 (Delta(s) -> +inf as s -> +inf), which no "stable" may hide;
* the rightmost roots from a collocation with twice the nodes, each refined by
  ``mpmath.findroot`` on det Delta in mpmath (not the library's Newton, not its J): a
  root to the right of a complete list, or a different validated abscissa, is a failure.

Hypothesis families (bounded, derandomised): polynomial kernels 1..tau^4 at r in
[50, 200] with det Delta(0) placed near 0 by construction, exponential and trigonometric
kernels, and random small systems.  The honest "unknown" answers are counted and printed
(``pytest -s``).
"""

from __future__ import annotations

import collections
import math

import mpmath as mp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from krasovskii._judges.spectrum import spectrum
from krasovskii._judges.spectrum.characteristic import CharacteristicProblem
from krasovskii._judges.spectrum.collocation import resolved_rho
from krasovskii._judges.spectrum.transform import kernel_transform
from krasovskii._model.basis import KernelBasis
from krasovskii._model.system import DelaySystem

SETTINGS = dict(max_examples=8, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
TALLY: "collections.Counter[str]" = collections.Counter()
REASONS: list = []


@pytest.fixture(scope="module", autouse=True)
def _report():
    yield
    print("\nsoundness (spectrum): " + ", ".join(f"{k}: {v}" for k, v in sorted(TALLY.items())))
    for why in REASONS:
        print("  unknown --", why)


# ------------------------------------------------------------------ mpmath references
def _F(k, z):
    """int_0^1 u^k e^{-z u} du in mpmath (series for small |z|, closed form otherwise)."""
    if abs(z) < 0.5:
        return mp.nsum(lambda j: (-z) ** j / (mp.factorial(j) * (k + j + 1)), [0, mp.inf])
    return mp.factorial(k) / z ** (k + 1) * (
        1 - mp.exp(-z) * mp.fsum(z ** j / mp.factorial(j) for j in range(k + 1)))


def _J_poly(s, r, degree):
    """[int_{-r}^0 tau^k e^{s tau} dtau, k = 0..degree] exactly, in mpmath."""
    z = s * r
    return [(-1) ** k * r ** (k + 1) * _F(k, z) for k in range(degree + 1)]


def _J_exp(s, r, mu):
    """int_{-r}^0 e^{(s + mu) tau} dtau exactly."""
    w = s + mu
    if abs(w * r) < 1e-30:
        return r
    return (1 - mp.exp(-w * r)) / w


class MpDelta:
    """det Delta(s) of a system whose kernel components have exact transforms."""

    def __init__(self, A1, A2, A3b, r, transforms):
        self.A1 = mp.matrix(np.asarray(A1).tolist())
        self.A2 = mp.matrix(np.asarray(A2).tolist())
        self.A3b = [mp.matrix(np.asarray(B).tolist()) for B in A3b]
        self.r = mp.mpf(r)
        self.transforms = transforms  # s -> list of J_i(s)
        self.n = self.A1.rows

    def __call__(self, s):
        s = mp.mpc(s)
        D = s * mp.eye(self.n) - self.A1 - self.A2 * mp.exp(-s * self.r)
        for Ji, B in zip(self.transforms(s), self.A3b):
            D -= Ji * B
        return mp.det(D) if self.n > 1 else D[0, 0]


def _reference_roots(system, r, mpdelta, N, k=10):
    """The rightmost roots: a collocation with N intervals, each candidate refined by
    mpmath.findroot on the exact det Delta (kept when it converges near it)."""
    P = CharacteristicProblem(system, r)
    ev = P.collocation_eigenvalues(N)
    ev = ev[(np.abs(ev) * r <= resolved_rho(N)) & (ev.imag >= -1e-12)]
    ev = ev[np.argsort(-ev.real)][:k]
    out = []
    with mp.workdps(40):
        for lam in ev:
            try:
                z = complex(mp.findroot(mpdelta, mp.mpc(lam), tol=1e-24, maxsteps=60))
            except (ValueError, ZeroDivisionError):
                continue
            if abs(z - lam) <= 0.2 * (1 + abs(lam)):
                out.append(z)
    return out


def _check(res, mpdelta, ref_roots, *, delta0=None, tag):
    """Assert the library's claims against the references; tally the outcome."""
    ref_abs = max((z.real for z in ref_roots), default=-math.inf)
    if res.verdict == "stable":
        if delta0 is not None:  # a real root s > 0 exists iff ... (scalar: Delta(0) < 0)
            assert delta0 > 0, f"{tag}: 'stable' but det Delta(0) = {delta0} < 0"
        assert ref_abs < 0, f"{tag}: 'stable' but a reference root has Re {ref_abs}"
        TALLY[f"{tag} stable"] += 1
    elif res.verdict == "unstable":
        z = res.roots[0]
        with mp.workdps(40):
            val = abs(mpdelta(z))
            scale = 1 + abs(z)
        assert z.real >= 0 and val <= 1e-6 * scale ** max(mpdelta.n, 1), tag
        TALLY[f"{tag} unstable"] += 1
    else:
        TALLY[f"{tag} unknown"] += 1
        REASONS.append(f"{tag}: {res.reason}")
    if (res.complete or res.abscissa_known) and res.verdict != "unknown":
        # no reference root lies right of the list: the rightmost agrees
        assert ref_abs <= res.abscissa + 1e-6 * (1 + abs(res.abscissa)), \
            f"{tag}: abscissa {res.abscissa} claimed, a reference root has Re {ref_abs}"
    if res.complete and res.roots.size:
        last = res.roots[-1].real
        for z in ref_roots:
            if z.real > last + 1e-6 * (1 + abs(last)):
                assert np.min(np.abs(res.roots - z)) <= 1e-6 * (1 + abs(z)), \
                    f"{tag}: complete list misses the root {z}"


# ------------------------------------------------------------------ J(s) against mpmath
@pytest.mark.parametrize("r", [1.0, 50.0, 100.0, 200.0])
def test_polynomial_transform_matches_mpmath(r):
    tr = kernel_transform(KernelBasis.monomials(4), r)
    pts = [0, 1e-7, 1e-4, 3e-3, -0.01, 0.004, 0.05 + 0.3j, 0.2j, 1j, -0.02 + 2j, 3 + 1j,
           -0.05 + 0.01j, 10j, -0.1 + 5j]
    J = tr.J(np.array(pts, complex))
    with mp.workdps(60):
        for s, Js in zip(pts, J):
            ref = [complex(x) for x in _J_poly(mp.mpc(s), mp.mpf(r), 4)]
            for a, b in zip(Js, ref):
                assert abs(a - b) <= 1e-11 * abs(b), (r, s, a, b)


@pytest.mark.parametrize("r", [0.5, 5.0, 50.0])
def test_quasi_polynomial_transform_matches_mpmath(r):
    # tau e^{-tau / r}: a defective M (the closed-form / quadrature route)
    b = KernelBasis.from_expressions([f"exp(-tau/{r})", f"tau*exp(-tau/{r})"])
    tr = kernel_transform(b, r)
    pts = [0, 1e-6, 1.0 / r, -1.0 / r + 1e-9, 0.3j / r, (2 + 7j) / r, 40j / r, 200 / r]
    J = tr.J(np.array(pts, complex))
    with mp.workdps(50):
        mu = mp.mpf(-1) / r
        for s, Js in zip(pts, J):
            for i, f in enumerate([lambda t: mp.exp(mu * t), lambda t: t * mp.exp(mu * t)]):
                ref = complex(mp.quad(lambda t: mp.exp(mp.mpc(s) * t) * f(t),
                                      mp.linspace(-r, 0, 9)))
                # the basis may be any equivalent one: compare the transform of m
                got = Js @ np.linalg.lstsq(b(np.linspace(-r, 0, 7)),
                                           np.array([complex(f(t)) for t in
                                                     np.linspace(-r, 0, 7)]).real,
                                           rcond=None)[0]
                assert abs(got - ref) <= 1e-10 * (abs(ref) + r * 1e-3), (r, s, i, got, ref)


# ------------------------------------------------------------------ the issue's case
def _poly_system(c, r, delta0):
    """x' = a1 x + int sum c_k tau^k x(t + tau) dtau with det Delta(0) = delta0 exactly
    (in mpmath: a1 = -delta0 - sum c_k J_k(0))."""
    with mp.workdps(60):
        J0 = _J_poly(mp.mpf(0), mp.mpf(r), 4)
        a1 = -mp.mpf(delta0) - mp.fsum(mp.mpf(ck) * Jk for ck, Jk in zip(c, J0))
        a1 = float(a1)
    system = DelaySystem(A1=[[a1]], A3=[list(c)], basis=KernelBasis.monomials(4))
    mpd = MpDelta([[a1]], [[0.0]], [[[ck]] for ck in c], r,
                  lambda s: _J_poly(s, mp.mpf(r), 4))
    with mp.workdps(60):
        d0 = float(mpd(0).real)
    return system, mpd, d0


def test_issue_case_real_root_near_zero_is_not_stable():
    # basis 1..tau^4 at r = 200 with a real root at +0.004: the closed-form J lost it,
    # and the old judge said "stable" with a "validated" abscissa -0.007
    c = [0.0, 0.0, 0.0, 0.0, 1e-10]
    r = 200.0
    with mp.workdps(60):
        Jr = _J_poly(mp.mpf("0.004"), mp.mpf(r), 4)
        a1 = float(mp.mpf("0.004") - mp.fsum(mp.mpf(ck) * Jk for ck, Jk in zip(c, Jr)))
    system = DelaySystem(A1=[[a1]], A3=[c], basis=KernelBasis.monomials(4))
    res = spectrum(system, r, count=4, validate=True)
    assert res.verdict == "unstable"
    assert res.abscissa == pytest.approx(0.004, abs=1e-9)
    assert res.abscissa_validated and res.complete


@given(c=st.lists(st.floats(-1.0, 1.0), min_size=5, max_size=5),
       r=st.floats(50.0, 200.0), d0=st.sampled_from([-1e-3, -1e-6, 1e-6, 1e-3, 0.05]))
@settings(**SETTINGS)
def test_polynomial_kernels_at_large_delays(c, r, d0):
    # small coefficients scaled to the window (the kernel is O(1e-3) over [-r, 0])
    c = [ck * 1e-3 / r ** k for k, ck in enumerate(c)]
    system, mpd, delta0 = _poly_system(c, r, d0)
    res = spectrum(system, r, count=2)
    refs = _reference_roots(system, r, mpd, max(2 * res.N, 80))
    _check(res, mpd, refs, delta0=delta0, tag="polynomial")


# ------------------------------------------------------------------ exp / trig kernels
@given(a1=st.floats(-3.0, 1.0), a2=st.floats(-2.0, 2.0), c=st.floats(-6.0, 6.0),
       w=st.floats(0.5, 15.0), r=st.floats(0.05, 3.0), kind=st.sampled_from(["cos", "exp"]))
@settings(**SETTINGS)
def test_exp_and_trig_kernels(a1, a2, c, w, r, kind):
    if kind == "cos":
        basis = KernelBasis.from_expressions([f"sin({w}*tau)", f"cos({w}*tau)"])
        mus = [complex(0, w), complex(0, -w)]
        # cos(w tau) = (e^{i w tau} + e^{-i w tau}) / 2 in the basis' coordinates
        coef = np.linalg.lstsq(basis(np.linspace(-1, 0, 9)),
                               np.cos(w * np.linspace(-1, 0, 9)), rcond=None)[0]
        trans = lambda s: [0.5 * (_J_exp(s, mp.mpf(r), mp.mpc(mus[0]))
                                  + _J_exp(s, mp.mpf(r), mp.mpc(mus[1])))]
    else:
        basis = KernelBasis.from_expressions([f"exp({-w / 5}*tau)"])
        coef = np.linalg.lstsq(basis(np.linspace(-1, 0, 9)),
                               np.exp(-w / 5 * np.linspace(-1, 0, 9)), rcond=None)[0]
        trans = lambda s: [_J_exp(s, mp.mpf(r), mp.mpf(-w / 5))]
    system = DelaySystem(A1=[[a1]], A2=[[a2]], A3=[list(c * coef)], basis=basis)
    mpd = MpDelta([[a1]], [[a2]], [[[c]]], r, trans)
    with mp.workdps(40):
        d0 = float(mpd(0).real)
    res = spectrum(system, r, count=2)
    refs = _reference_roots(system, r, mpd, max(2 * res.N, 80))
    _check(res, mpd, refs, delta0=d0, tag=f"{kind} kernel")


@given(d0=st.sampled_from([-1e-4, -1e-7, 1e-7, 1e-4]), c=st.floats(-6.0, 6.0),
       r=st.floats(0.1, 2.0))
@settings(**SETTINGS)
def test_root_placed_near_zero(d0, c, r):
    # x' = a1 x + c int cos(12 tau) x: a1 chosen so that Delta(0) = d0 (a real root
    # crosses 0 with the sign of -d0)
    basis = KernelBasis.from_expressions(["sin(12*tau)", "cos(12*tau)"])
    coef = np.linalg.lstsq(basis(np.linspace(-1, 0, 9)), np.cos(12 * np.linspace(-1, 0, 9)),
                           rcond=None)[0]
    trans = lambda s: [0.5 * (_J_exp(s, mp.mpf(r), mp.mpc(0, 12))
                              + _J_exp(s, mp.mpf(r), mp.mpc(0, -12)))]
    with mp.workdps(40):
        a1 = float(-mp.mpf(d0) - mp.mpf(c) * trans(mp.mpf(0))[0].real)
    system = DelaySystem(A1=[[a1]], A3=[list(c * coef)], basis=basis)
    mpd = MpDelta([[a1]], [[0.0]], [[[c]]], r, trans)
    with mp.workdps(40):
        delta0 = float(mpd(0).real)
    res = spectrum(system, r, count=2)
    refs = _reference_roots(system, r, mpd, max(2 * res.N, 80))
    _check(res, mpd, refs, delta0=delta0, tag="root near 0")


# ------------------------------------------------------------------ random small systems
@given(seed=st.integers(0, 10_000), r=st.floats(0.1, 3.0), damp=st.sampled_from([0.0, 30.0]))
@settings(**SETTINGS)
def test_random_small_systems(seed, r, damp):
    rng = np.random.default_rng(seed)
    n = 2
    A1 = rng.normal(size=(n, n)) - damp * np.eye(n)
    A2 = 0.8 * rng.normal(size=(n, n))
    A3 = 2.0 * rng.normal(size=(n, n))
    basis = KernelBasis.from_expressions(["1"])
    system = DelaySystem(A1=A1, A2=A2, A3=A3, basis=basis)
    mpd = MpDelta(A1, A2, [A3], r, lambda s: [_J_exp(s, mp.mpf(r), mp.mpf(0))])
    res = spectrum(system, r, count=2)
    refs = _reference_roots(system, r, mpd, max(2 * res.N, 80))
    _check(res, mpd, refs, tag="random n=2" + (" damped" if damp else ""))


def test_strongly_damped_loop_gets_its_abscissa():
    # x' = -1e4 x + x(t - 1) (n = 2, decoupled): the root bound asked for N ~ 1.5e4 and
    # the abscissa was NaN; the rightmost root is real, s = -1e4 + e^{-s}
    system = DelaySystem(A1=np.diag([-1e4, -2e4]), A2=np.eye(2))
    res = spectrum(system, 1.0, count=1)
    with mp.workdps(30):
        ref = float(mp.findroot(lambda s: s + 10 ** 4 - mp.exp(-s), -9.2))
    assert res.verdict == "stable" and res.complete
    assert res.abscissa == pytest.approx(ref, abs=1e-9)
