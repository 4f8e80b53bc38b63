"""Honest limits of the judges (issue 12): incomplete is never stable, bounded work for every
input, no LAPACK text or numpy warning escapes, unsettled L2 gains say why.

Reference values come from the Lambert W function (scalar discrete delays: the roots of
s = a + b e^{-s r} are a + W_k(b r e^{-a r}) / r, the principal branch the rightmost) and
from decoupled systems whose characteristic determinant factors.
"""

import contextlib
import json
import math
import warnings
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.special import lambertw

from krasovskii import DelaySystem, KernelBasis, limits
from krasovskii._errors import KrasovskiiError, ValidationError
from krasovskii._interface.files import example_path, read_system_file
from krasovskii._judges.frequency import l2_gain
from krasovskii._judges.simulation import simulate, worst_case_sinusoid
from krasovskii._judges.spectrum import spectral_abscissa, spectral_verdict, spectrum
from krasovskii._judges.spectrum import collocation
from krasovskii._judges.spectrum import roots as roots_module
from krasovskii._judges.spectrum.caches import gauss
from krasovskii._limits import LimitError


def _lambert_abscissa(a, b, r):
    """Rightmost root of s = a + b e^{-s r} (b != 0), or None if it overflows."""
    with np.errstate(all="ignore"):
        z = b * r * np.exp(-a * r)
        if not np.isfinite(z):
            return None
        return float(a + lambertw(z, 0).real / r)


@pytest.fixture(autouse=True)
def _runtime_warnings_are_errors():
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        yield


# ---------------------------------------------------------------- issue 12 reproducers
def lifted_system(**kwargs):
    """A DelaySystem with entries beyond the (soft) entry-magnitude limit of the model: the
    judges must stay honest on data the model door would refuse by default."""
    with limits.lifted():
        return DelaySystem(**kwargs)


def huge_kernel():
    basis = KernelBasis.from_expressions(["1", "tau"])
    return lifted_system(A1=[[1.175]], A2=[[1.111]], A3=[[1e100, 1e100]], basis=basis,
                       B2=[[1.0]], C1=[[1.0]])


def test_huge_kernel_is_not_stable():
    # a real root lies near 1e50: the roots found (-2.09 +- 7.46i) are genuine but the list
    # cannot be complete -- "unknown", never "(stable)"
    # (issue 15: the count may find that root -- then "unstable", with a residual check)
    res = spectrum(huge_kernel(), 1.0)
    assert res.verdict != "stable" and res.to_dict()["stable"] is not True
    if res.verdict == "unstable":
        assert res.roots[0].real == pytest.approx(1e50, rel=1e-6) and res.residuals[0] <= 1e-9
    else:
        assert res.verdict == "unknown" and not res.complete
        assert res.reason
        d = json.loads(json.dumps(res.to_dict()))
        assert d["stable"] is None and d["verdict"] == "unknown" and d["reason"] == res.reason
        assert d["complete"] is False
        assert "(stable)" not in str(res) and "unknown" in str(res)
    v = spectral_verdict(huge_kernel(), 1.0)
    assert v.verdict != "stable" and (v.verdict == "unstable" or math.isnan(v.abscissa))
    assert not spectral_abscissa(huge_kernel(), 1.0) < 0


def test_huge_delayed_gain_gives_the_true_abscissa_or_unknown():
    # x' = 1e308 x(t - 1): the rightmost root is W0(1e308) = 702.64 (was 27.29 "final")
    ref = float(lambertw(1e308).real)
    res = spectrum(lifted_system(A1=[[0.0]], A2=[[1e308]]), 1.0)
    assert res.verdict in ("unstable", "unknown")
    if res.verdict == "unstable":
        assert res.abscissa == pytest.approx(ref, rel=1e-9)
        assert res.residuals[0] <= 1e-9
    assert res.to_dict()["stable"] is not True


def test_incomplete_fixed_N_is_never_stable():
    ex41 = read_system_file(example_path("example_4_1")).system
    res = spectrum(ex41, 2.6, count=6, N=3)
    assert not res.complete
    assert res.verdict != "stable" and res.to_dict()["stable"] is not True
    if res.verdict == "unknown":
        assert "N = 3 (given)" in res.reason


def test_settled_verdicts_have_no_reason():
    ex41 = read_system_file(example_path("example_4_1")).system
    stable = spectrum(ex41, 0.13)
    assert stable.verdict == "stable" and stable.reason == "" and stable.to_dict()["stable"]
    unstable = spectrum(ex41, 0.3)
    assert unstable.verdict == "unstable" and unstable.to_dict()["stable"] is False
    assert spectral_verdict(ex41, 0.13) == (pytest.approx(-0.02208026, abs=1e-8), "stable", "")


# ---------------------------------------------------------------- large gains
@pytest.mark.parametrize("k", [1e3, 1e5, 1e7])
def test_large_stable_gain_is_certified_by_the_eigenvalue_bound(k):
    # det Delta = (s + k)(s + 1 - 0.5 e^{-s r}) (triangular): the norm bound |s| <= k
    # would need N ~ k r nodes; the Bauer-Fike discs around eig A1 confine the roots
    # with Re s >= alpha near -1
    r = 2.0
    A1 = [[-k, 0.01 * k], [0.0, -1.0]]
    A2 = [[0.0, 0.0], [0.0, 0.5]]
    res = spectrum(DelaySystem(A1=A1, A2=A2), r, count=3)
    ref = _lambert_abscissa(-1.0, 0.5, r)
    assert res.verdict == "stable" and res.complete
    assert res.abscissa == pytest.approx(ref, abs=1e-10)


def test_large_scalar_delayed_gain_within_the_entry_limit():
    # x' = 1e8 x(t - 1): (||A1|| + ||A2||) r = 1e8, yet the abscissa W0(1e8) needs a modest
    # N (so no limit on that product: the collocation size and memory limits bound the work)
    res = spectrum(DelaySystem(A1=[[0.0]], A2=[[1e8]]), 1.0, count=1)
    assert res.verdict == "unstable" and res.complete
    assert res.abscissa == pytest.approx(float(lambertw(1e8).real), rel=1e-10)


def test_unreachable_completeness_says_why():
    # x' = -1e5 x + x(t - 1): the rightmost root is -ln(1e5) ~ -11.51, but the root bound
    # there is ~2e5: beyond any collocation within the cap, which said "unknown"
    # there; issue 15: a count of the roots right of the one found settles it
    v = spectral_verdict(DelaySystem(A1=[[-1e5]], A2=[[1.0]]), 1.0)
    assert v.verdict == "stable"
    import mpmath
    ref = float(mpmath.findroot(lambda s: s + 10 ** 5 - mpmath.exp(-s), -11.5))
    assert v.abscissa == pytest.approx(ref, abs=1e-9)


# ---------------------------------------------------------------- bounded work
def small():
    return DelaySystem(A1=[[-1.0]], A2=[[0.5]], B2=[[1.0]], C1=[[1.0]])


@pytest.mark.parametrize("r", [1e6, 1e12])
def test_delay_beyond_the_limit(r):
    for call in (lambda: spectrum(small(), r), lambda: spectral_verdict(small(), r),
                 lambda: l2_gain(small(), r), lambda: simulate(small(), r, 2 * r)):
        with pytest.raises(LimitError, match=r"^r: .* exceeds the limit 10000 \(the delay r\)"):
            call()


def test_root_count_and_collocation_size():
    with pytest.raises(LimitError, match="^count: 1000 exceeds the limit 200"):
        spectrum(small(), 1.0, count=1000)
    with pytest.raises(LimitError, match=r"^N: n \(N \+ 1\) = 100001 exceeds the limit 4000"):
        spectrum(small(), 1.0, N=100000)
    with limits.lifted():  # the soft size limit lifted, the memory limit holds
        with pytest.raises(LimitError, match="^N: .* bytes exceeds the limit .*memory"):
            spectrum(small(), 1.0, N=100000)


def test_quadrature_size_is_bounded():
    # a kernel oscillating 1e5 times over the window: the quadrature would need ~1e6 nodes
    basis = KernelBasis.from_expressions(["sin(100*tau)", "cos(100*tau)"])
    S = DelaySystem(A1=[[-1.0]], A3=[[0.1, 0.1]], basis=basis)
    with pytest.raises(LimitError, match="quadrature .* exceeds the limit 200000"):
        spectrum(S, 5000.0)


def test_clenshaw_curtis_rule_for_large_quadratures():
    # above 1024 nodes the Gauss rule is replaced by Clenshaw-Curtis with 2 Q intervals
    x, w = gauss(3000)
    assert x.size == 6001
    assert np.sum(w) == pytest.approx(2.0, abs=1e-13)
    assert np.sum(w * x ** 5000) == pytest.approx(2.0 / 5001, rel=1e-11)
    exact = 2 * (40 * np.sin(40) * np.cosh(3) + 3 * np.cos(40) * np.sinh(3)) / (9 + 1600)
    assert np.sum(w * np.exp(3 * x) * np.cos(40 * x)) == pytest.approx(exact, abs=1e-13)


def test_frequency_search_is_bounded():
    # a fast mode and a long delay: the dense band would have ~4e6 frequencies
    S = DelaySystem(A1=[[-1000.0]], B2=[[1.0]], C1=[[1.0]])
    with pytest.raises(LimitError, match="frequencies .* exceeds the limit 2000000"):
        l2_gain(S, 100.0)


def test_simulation_work_is_bounded():
    with pytest.raises(LimitError, match="^T: 1e\\+09 exceeds the limit 100000"):
        simulate(small(), 1.0, 1e9)
    with pytest.raises(LimitError, match="^T / r: 1e\\+06 exceeds the limit 20000"):
        simulate(small(), 0.001, 1000.0)
    with pytest.raises(LimitError, match="^T: .* steps exceeds the limit"):
        simulate(DelaySystem(A1=[[-1e8]], A2=[[1.0]]), 1.0, 10.0)
    with pytest.raises(LimitError, match="^T: 1e\\+09"):
        worst_case_sinusoid(small(), 1.0, T=1e9)


# ---------------------------------------------------------------- LAPACK failures
def test_eigenvalue_failure_is_a_verdict_not_a_lapack_message(monkeypatch):
    def fail(*a, **k):
        raise np.linalg.LinAlgError("Eigenvalues did not converge")
    S = DelaySystem(A1=[[0.0, 1.0], [-2.0, -0.3]], A2=[[0.1, 0.0], [0.0, 0.2]])
    S_io = DelaySystem(A1=S.A1, A2=S.A2, B2=np.eye(2), C1=np.eye(2))
    monkeypatch.setattr(np.linalg, "eigvals", fail)
    res = spectrum(S, 1.0)
    assert res.verdict == "unknown"
    assert "collocation matrix" in res.reason and "did not converge" in res.reason
    assert "Eigenvalues did not converge" not in res.reason
    g = l2_gain(S_io, 1.0)
    assert g.status == "stability unknown" and math.isnan(g.gain) and g.reason


def test_svd_failure_is_not_a_root(monkeypatch):
    def fail(*a, **k):
        raise np.linalg.LinAlgError("SVD did not converge")
    S = DelaySystem(A1=[[0.0, 1.0], [-2.0, -0.3]], A2=[[0.1, 0.0], [0.0, 0.2]])
    monkeypatch.setattr(np.linalg, "svd", fail)
    res = spectrum(S, 1.0)  # no residual can be checked: nothing verified
    assert res.verdict == "unknown" and res.roots.size == 0 and res.reason


# ---------------------------------------------------------------- L2 gain statuses
def test_l2_gain_of_an_unstable_system_is_inf_with_the_root():
    g = l2_gain(DelaySystem(A1=[[0.5]], A2=[[0.1]], B2=[[1.0]], C1=[[1.0]]), 1.0)
    assert g.gain == np.inf and g.status == "unstable"
    assert "Re s >= 0" in g.reason and "no finite L2 gain" in g.reason
    assert g.to_dict()["reason"] == g.reason


def test_l2_gain_of_an_unknown_system_is_nan_with_why():
    g = l2_gain(huge_kernel(), 1.0)
    if g.status == "unstable":  # issue 15: the real root near 1e50 found and checked
        assert g.gain == math.inf
        return
    assert g.status == "stability unknown" and math.isnan(g.gain) and math.isnan(g.abscissa)
    assert g.reason and "unknown" in str(g)


# ---------------------------------------------------------------- properties
_MAG = st.one_of(st.floats(-3.0, 3.0), st.sampled_from([1e8, -1e8, 1e50, -1e100, 1e300,
                                                        -1e307, 1e-300, 0.0]),
                 st.floats(-1e4, 1e4))
_BASES = [None, ["1"], ["1", "tau"], ["exp(tau)*sin(3*tau)", "exp(tau)*cos(3*tau)"]]


@st.composite
def systems(draw):
    """Small systems: half with moderate entries and a stable-leaning A1 (many "stable"
    verdicts to check), half with extreme magnitudes (1e-300 ... 1e307)."""
    n = draw(st.integers(1, 2))
    moderate = draw(st.booleans())
    entry = st.floats(-2.0, 2.0) if moderate else _MAG
    mat = lambda cols: [[draw(entry) for _ in range(cols)] for _ in range(n)]
    basis = draw(st.sampled_from(_BASES))
    A1 = np.array(mat(n)) - (3.0 * np.eye(n) if moderate else 0.0)
    kw = {"A1": A1, "A2": mat(n)}
    if basis is not None:
        kw["basis"] = KernelBasis.from_expressions(basis)
        kw["A3"] = mat(n * len(basis))
    return lifted_system(**kw)


_PROPERTY = settings(max_examples=30, deadline=None, derandomize=True,
                     suppress_health_check=[HealthCheck.too_slow])


@contextlib.contextmanager
def small_caps():
    """Smaller collocation caps (the invariants hold for any cap): quick examples."""
    with mock.patch.object(collocation, "MAX_MATRIX_SIZE", 400), \
            mock.patch.object(roots_module, "FIRST_MATRIX_SIZE", 200), \
            mock.patch.object(roots_module, "SEARCH_MATRIX_SIZE", 100), \
            warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        yield


@_PROPERTY
@given(systems(), st.sampled_from([0.05, 0.5, 1.0, 3.0]), st.integers(1, 6))
def test_stable_only_when_complete_and_no_runtime_warning(system, r, count):
    with small_caps():
        try:
            res = spectrum(system, r, count=count)
            v = spectral_verdict(system, r)
        except KrasovskiiError as exc:  # a documented limit, one line
            assert isinstance(exc, ValidationError) and "\n" not in str(exc)
            return
    assert res.verdict in ("stable", "unstable", "unknown")
    if res.verdict == "stable":  # (issue 15: or no root counted in Re s >= count_alpha < 0)
        assert (res.complete or res.count_alpha < 0) and res.abscissa < 0 and res.reason == ""
    if res.verdict == "unstable":
        assert res.abscissa >= 0 and res.residuals[0] <= 1e-9 and res.reason == ""
    if res.verdict == "unknown":
        assert res.reason and res.to_dict()["stable"] is None
    assert v.verdict != "stable" or (v.abscissa < 0 and res.verdict != "unstable")
    json.dumps(res.to_dict())


@_PROPERTY
@given(st.one_of(st.floats(-50, 50), st.sampled_from([-1e8, -1e4, 1e4, 1e8])),
       st.one_of(st.floats(-50, 50).filter(lambda b: b != 0),
                 st.sampled_from([-1e8, -1e5, 1e5, 1e8, 1e-8])),
       st.sampled_from([0.01, 0.3, 1.0, 4.0]))
def test_scalar_verdicts_agree_with_lambert_w(a, b, r):
    ref = _lambert_abscissa(a, b, r)
    with small_caps():
        res = spectrum(DelaySystem(A1=[[a]], A2=[[b]]), r, count=1)
    if ref is None:
        assert res.verdict != "stable" or res.complete or res.count_alpha < 0
        return
    if res.verdict == "stable":
        assert ref < 0
    if res.verdict == "unstable":
        assert ref >= res.abscissa - 1e-9 * (1 + abs(ref))  # a found root: at most the abscissa
    if res.complete and res.verdict != "unknown":
        assert res.abscissa == pytest.approx(ref, abs=1e-8 * (1 + abs(ref)))


# ---------------------------------------------------------------- independent count
def _det_delta(A1, A2, A3, r, s):
    """det Delta(s) for a constant kernel A3 (J(s) = (1 - e^{-s r}) / s), written out here."""
    s = np.asarray(s, dtype=complex)
    with np.errstate(all="ignore"):
        J = np.where(np.abs(s * r) < 1e-8, r, -np.expm1(-s * r) / np.where(s == 0, 1, s))
    D = (s[:, None, None] * np.eye(A1.shape[0]) - A1 - np.exp(-s * r)[:, None, None] * A2
         - J[:, None, None] * A3)
    return np.linalg.det(D)


def _winding(f, path, t0=0.0, t1=1.0, depth=0):
    """Change of arg f(path(t)) over [t0, t1] / (2 pi), subdividing where it turns fast;
    None if a zero sits (nearly) on the path."""
    ts = np.linspace(t0, t1, 65)
    v = f(path(ts))
    if not np.all(np.isfinite(v)) or np.min(np.abs(v)) == 0:
        return None
    d = np.angle(v[1:] / v[:-1])
    if np.max(np.abs(d)) < 0.3:
        return float(np.sum(d)) / (2 * np.pi)
    if depth > 12:
        return None
    total = 0.0
    for a, b in zip(ts[:-1], ts[1:]):
        w = _winding(f, path, a, b, depth + 1)
        if w is None:
            return None
        total += w
    return total


def _rhp_roots(A1, A2, A3, r, R):
    """Number of roots in {Re s >= 0, |s| <= R}: the argument principle on its boundary."""
    f = lambda s: _det_delta(A1, A2, A3, r, s)
    arc = _winding(f, lambda t: R * np.exp(1j * np.pi * (t - 0.5)))
    axis = _winding(f, lambda t: 1j * R * (1 - 2 * t))
    if arc is None or axis is None:
        return None
    return round(arc + axis)


@settings(max_examples=25, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.floats(-2.0, 2.0), min_size=12, max_size=12),
       st.sampled_from([0.2, 0.7, 1.5]))
def test_verdicts_agree_with_the_argument_principle(entries, r):
    # an independent count of the roots with Re s >= 0 (every one has |s| <= R below)
    A1 = np.reshape(entries[:4], (2, 2)) - 1.5 * np.eye(2)
    A2 = np.reshape(entries[4:8], (2, 2))
    A3 = np.reshape(entries[8:], (2, 2))
    S = DelaySystem(A1=A1, A2=A2, A3=A3, basis=KernelBasis.from_expressions(["1"]))
    with small_caps():
        res = spectrum(S, r, count=1)
    if res.roots.size and abs(res.abscissa) < 1e-6:
        return  # a root on the axis: the count is ill-posed
    R = 1.0 + np.linalg.norm(A1, 2) + np.linalg.norm(A2, 2) + r * np.linalg.norm(A3, 2)
    count = _rhp_roots(A1, A2, A3, r, R)
    if count is None:
        return
    if res.verdict == "stable":
        assert count == 0
    if res.verdict == "unstable":
        assert count >= 1
