"""Crossings and sweeps in r for systems with several delays (issue 17).

References computed here, independently of the scan: closed forms of the crossings of
scalar systems, x' = a x + b x(t - r) + c x(t - 2r) (a polynomial in z = e^{-s r}: on
s = i w the real part is a quadratic in cos(w r)) and x' = a x + b x(t - r) + c x(t - 1)
(|i w - a - c e^{-i w}| = |b|, a scalar equation in w), their directions by implicit
differentiation of the scalar characteristic function, and the root count from r -> 0;
the shipped examples' windows from :mod:`krasovskii._paper` (closed forms and mpmath).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from krasovskii import DelaySystem, DelayTerm, KernelBasis, KernelSegment, Status, paper
from krasovskii._judges.spectrum.axis_delta import SeveralAxisDelta
from krasovskii._judges.spectrum.crossings import imaginary_axis_crossings
from krasovskii._tasks.certify import certify_windows
from krasovskii._tasks.sweep import LMIJudge, SpectralJudge, stability_intervals

TOL = 1e-5
#: the sweep's window ends are zone edges: zones are about TOL wide around each crossing
#: (two_delays: 1.9e-5 at TOL = 1e-5), and always on the stable side
ENDS = 3 * TOL


def _direction(f_s, f_r):
    return int(np.sign((-f_r / f_s).real))


def _windows(crossings, lo, hi, n0=0):
    """Stable pieces of [lo, hi] from N(lo) = n0 and the crossings (r, w, direction)."""
    N, start, out = n0, lo, []
    for r, w, d in sorted(crossings):
        if r < lo:
            N += (1 if w == 0 else 2) * d
            continue
        if N == 0:
            out.append((start, r))
        N += (1 if w == 0 else 2) * d
        start = r
    if N == 0:
        out.append((start, hi))
    return out


# ---------------------------------------------------------------------- r and 2r
def crossings_r_2r(a, b, c, r_max):
    """x' = a x + b x(t - r) + c x(t - 2r): with theta = w r, i w = a + b e^{-i theta} +
    c e^{-2 i theta}: 0 = a + b cos(theta) + c cos(2 theta) (a quadratic in cos theta),
    w = -sin(theta) (b + 2 c cos theta) > 0, r = (theta mod 2 pi + 2 pi j) / w."""
    out = []
    disc = b * b - 8 * c * (a - c)
    for u in ((-b + math.sqrt(disc)) / (4 * c), (-b - math.sqrt(disc)) / (4 * c)):
        if abs(u) > 1:
            continue
        for th in (math.acos(u), -math.acos(u)):
            w = -math.sin(th) * (b + 2 * c * u)
            if w <= 0:
                continue
            j = 0
            while (th % (2 * math.pi) + 2 * math.pi * j) / w <= r_max:
                r = (th % (2 * math.pi) + 2 * math.pi * j) / w
                s = 1j * w
                e1, e2 = np.exp(-s * r), np.exp(-2 * s * r)
                out.append((r, w, _direction(1 + b * r * e1 + 2 * c * r * e2,
                                             b * s * e1 + 2 * c * s * e2)))
                j += 1
    return sorted(out)


A_, B_, C_ = -2.0, -3.0, -1.5  # two crossing frequencies: a stabilising crossing near 6.36
R_LO, R_HI = 0.01, 8.0


@pytest.fixture(scope="module")
def r_2r():
    return DelaySystem(A1=[[A_]], A2=[[B_]], delays=[DelayTerm("2*r", A=[[C_]])])


def test_crossings_of_r_and_2r_match_the_closed_form(r_2r):
    exact = crossings_r_2r(A_, B_, C_, R_HI)
    assert len(exact) == 4 and [d for _, _, d in exact] == [1, 1, 1, -1]
    scan = imaginary_axis_crossings(r_2r, R_LO, R_HI, tol=TOL / 2)
    got = sorted(scan.crossings, key=lambda c: c.delay)
    assert not scan.unknown
    assert len(got) == len(exact)
    for c, (r, w, d) in zip(got, exact):
        assert c.delay == pytest.approx(r, abs=1e-9)
        assert c.frequency == pytest.approx(w, abs=1e-9)
        assert c.direction == d and c.roots == 2


def test_spectral_sweep_of_r_and_2r_gives_the_closed_form_windows(r_2r):
    exact = crossings_r_2r(A_, B_, C_, R_HI)
    assert A_ + B_ + C_ < 0  # stable as r -> 0 (x' = (a + b + c) x)
    windows = _windows(exact, R_LO, R_HI)
    assert len(windows) == 1
    res = stability_intervals(SpectralJudge(r_2r), R_LO, R_HI, tol=TOL)
    assert res.status == Status.STABLE and not res.unknown
    assert len(res.intervals) == len(windows)
    for (lo, hi), (elo, ehi) in zip(res.intervals, windows):
        assert abs(lo - elo) <= ENDS and abs(hi - ehi) <= ENDS
        assert elo - 1e-12 <= lo and hi <= ehi + 1e-12  # ends rounded inwards
    counts = [p["roots_rhp"] for p in res.extra["pieces"]]
    N, expect = 0, [0]
    for _, _, d in exact:
        N += 2 * d
        expect.append(N)
    assert counts == expect


# ---------------------------------------------------------------------- a fixed delay and r
def crossings_r_fixed(a, b, c, r_max, w_max):
    """x' = a x + b x(t - r) + c x(t - 1): e^{-i w r} = (i w - a - c e^{-i w}) / b has
    modulus 1 where g(w) = (w + c sin w)^2 + (a + c cos w)^2 - b^2 = 0 (brentq on a fine
    grid of w); r = (-arg(...) mod 2 pi + 2 pi j) / w."""
    def g(w):
        return (w + c * math.sin(w)) ** 2 + (a + c * math.cos(w)) ** 2 - b * b
    ws = np.linspace(1e-9, w_max, 200001)
    gv = np.array([g(w) for w in ws])
    roots = [brentq(g, ws[i], ws[i + 1], xtol=1e-15, rtol=1e-15)
             for i in np.nonzero(np.sign(gv[:-1]) * np.sign(gv[1:]) < 0)[0]]
    out = []
    for w in roots:
        z = (1j * w - a - c * np.exp(-1j * w)) / b
        th = (-np.angle(z)) % (2 * math.pi)
        j = 0
        while (th + 2 * math.pi * j) / w <= r_max:
            r = (th + 2 * math.pi * j) / w
            s = 1j * w
            e = np.exp(-s * r)
            out.append((r, w, _direction(1 + b * r * e + c * np.exp(-s), b * s * e)))
            j += 1
    return sorted(out)


def test_one_fixed_and_one_moving_delay():
    a, b, c = -1.0, -2.0, 0.5  # a + b = -3 < -|c|: stable for every fixed delay at r -> 0
    sys_ = DelaySystem(A1=[[a]], A2=[[b]], delays=[DelayTerm("1", A=[[c]])])
    exact = crossings_r_fixed(a, b, c, 15.0, abs(a) + abs(b) + abs(c) + 1.0)
    assert len(exact) == 3
    scan = imaginary_axis_crossings(sys_, 0.01, 15.0, tol=TOL / 2)
    got = sorted(scan.crossings, key=lambda x: x.delay)
    assert [round(x.delay, 7) for x in got] == [round(r, 7) for r, _, _ in exact]
    assert [x.direction for x in got] == [d for _, _, d in exact]
    windows = _windows(exact, 0.01, 15.0)
    res = stability_intervals(SpectralJudge(sys_), 0.01, 15.0, tol=TOL)
    assert len(res.intervals) == len(windows) >= 1
    for (lo, hi), (elo, ehi) in zip(res.intervals, windows):
        assert abs(lo - elo) <= ENDS and abs(hi - ehi) <= ENDS
        assert elo - 1e-12 <= lo and hi <= ehi + 1e-12
    # the fixed delay does not move with r: without the r-dependent term the system is
    # the same at every r (stable: a = -1 < -|c|), no crossing and one window
    frozen = DelaySystem(A1=[[a]], delays=[DelayTerm("1", A=[[c]])])
    assert imaginary_axis_crossings(frozen, 0.01, 15.0).crossings == ()
    assert stability_intervals(SpectralJudge(frozen), 0.01, 15.0).intervals == [(0.01, 15.0)]


# ---------------------------------------------------------------------- shipped examples
@pytest.mark.parametrize("ref", [paper.TWO_DELAYS, paper.TWO_SEGMENTS])
def test_shipped_examples_windows(ref):
    from krasovskii import example_path, read_system_file
    sys_ = read_system_file(example_path(ref["file"])).system
    lo, hi = ref["sweep"]
    res = stability_intervals(SpectralJudge(sys_), lo, hi, tol=TOL)
    exact = [(max(x, lo), min(y, hi)) for x, y in ref["windows"]]
    assert len(res.intervals) == len(exact) and not res.unknown
    for (a, b), (ea, eb) in zip(res.intervals, exact):
        assert abs(a - ea) <= ENDS and abs(b - eb) <= ENDS
        assert ea - 1e-12 <= a and b <= eb + 1e-12  # never beyond the true window


def test_delayed_input_closed_loop_margin():
    from krasovskii import example_path, read_system_file
    ref = paper.DELAYED_INPUT
    sys_ = read_system_file(example_path(ref["file"])).system.closed_loop(ref["K"])
    res = stability_intervals(SpectralJudge(sys_), 0.01, 3.0, tol=TOL)
    assert len(res.intervals) == 1
    assert res.intervals[0][1] == pytest.approx(ref["margin"], abs=ENDS)
    (c,) = res.crossings
    assert c.frequency == pytest.approx(ref["crossing_frequency"], rel=1e-9)


# ---------------------------------------------------------------------- the bounds
def test_the_bounds_hold_on_moving_windows_and_delays():
    """|dDelta/dr| <= slope_r and ||dDelta/domega|| <= Lw by central differences of Delta
    at random points (Delta itself against the public characteristic matrix), and no
    singular Delta beyond the frequency bound W."""
    from krasovskii._judges.spectrum import characteristic_matrix
    B1 = KernelBasis.from_expressions(["1", "sin(3*tau)", "cos(3*tau)"])
    sys_ = DelaySystem(
        A1=[[-1.0, 0.3], [0.2, -0.5]], A2=[[0.1, 0.0], [0.0, -0.2]],
        delays=[DelayTerm("0.7", A=[[0.0, 0.4], [0.1, 0.0]]),
                DelayTerm("r/2 + 0.1", A=[[0.3, 0.0], [0.0, 0.1]])],
        segments=[KernelSegment(("-r", "-r/2"), B1, A3=np.arange(12).reshape(2, 6) / 20.0),
                  KernelSegment(("-r/3", "-0.05"), KernelBasis.monomials(2),
                                A3=np.arange(12).reshape(2, 6) / 30.0 - 0.2)])
    ev = SeveralAxisDelta(sys_)
    ev.check(2.5)
    W, Lw, _, _ = ev.bounds(0.5, 2.5)
    rng = np.random.default_rng(1)
    h = 1e-6
    for _ in range(60):
        w, r = rng.uniform(0, W), rng.uniform(0.5 + h, 2.5 - h)
        D = ev.delta(np.array([w, w + h, w - h, w, w]), np.array([r, r, r, r + h, r - h]))
        ref = characteristic_matrix(sys_, r, 1j * w)
        assert np.max(np.abs(D[0] - ref)) <= 1e-12 * (1 + w)
        dw = np.linalg.norm((D[1] - D[2]) / (2 * h), 2)
        dr = np.linalg.norm((D[3] - D[4]) / (2 * h), 2)
        assert dw <= Lw * (1 + 1e-6)
        assert dr <= ev.slope_r(np.array([w]), np.array([r - h]), np.array([r + h]), 0.0)[0] \
            * (1 + 1e-6) + 1e-8
    for w in (1.01 * W, 2 * W, 10 * W):
        for r in (0.5, 1.5, 2.5):
            assert np.linalg.svd(ev.delta(np.array([w]), np.array([r]))[0],
                                 compute_uv=False)[-1] > 0


# ---------------------------------------------------------------------- certify and the LMIs
def test_certify_on_several_delays_samples_and_never_says_certified(r_2r):
    """While the proofs refuse systems with several delays, the windows come from the
    roots, are sampled by the LMIs where they run, and are reported not proved, with the
    reason; never CERTIFIED or PROVED.  (Once the proofs handle them, what they prove must
    lie inside the true window.)"""
    exact = _windows(crossings_r_2r(A_, B_, C_, 1.0), 0.01, 1.0)
    res = certify_windows(r_2r, 0.01, 1.0, max_degree=1)
    assert len(res.windows) == len(exact) == 1
    w = res.windows[0]
    assert w["spectral"][1] == pytest.approx(exact[0][1], abs=ENDS)
    if w["sampled"] is not None:  # an LMI sample is inside the true window
        assert exact[0][0] - TOL <= w["sampled"][0] <= w["sampled"][1] <= exact[0][1] + TOL
    if w.get("proof_refused"):
        assert res.status == Status.STABLE and "not proved" in res.why
        assert w["certified"] is None and w["proven_fraction"] == 0.0
        assert "not proved" in w["proof_message"]
        d = res.to_dict()
        assert d["status"] == "stable" and d["windows"][0]["certified"] is None
        assert "not proved" in str(res)
    else:  # pragma: no cover - the proofs generalised
        for lo, hi in w["proven"]:
            assert exact[0][0] - TOL <= lo <= hi <= exact[0][1] + TOL


def test_lmi_sweep_on_several_delays_stays_inside_the_roots(r_2r):
    """The LMI sweep (sampled) never claims a delay the crossing scan shows unstable."""
    exact = _windows(crossings_r_2r(A_, B_, C_, 2.0), 0.01, 2.0)
    res = stability_intervals(LMIJudge(r_2r), 0.01, 2.0, tol=TOL, grid=21)
    assert res.crossings is not None
    for lo, hi in res.intervals:
        assert any(elo - TOL <= lo and hi <= ehi + TOL for elo, ehi in exact)
