"""Soundness: no stable interval or certified window contains a delay that is unstable.

Two generated families, each against an independent closed-form reference:

* narrow real-root windows -- x' = a x + c int_{-r}^0 cos(w tau) x(t + tau) dtau with
  Delta(0; r) = -a - c sin(w r) / w dipping below 0 on a window of width 1e-3 .. 1e-2
  around w r = 3 pi / 2 (Delta(s) -> +inf for real s -> +inf, so Delta(0; r) < 0 means a
  real root s > 0); the window ends solve a + c sin(w r) / w = 0 (mpmath);
* complex crossings -- x' = a x + b x(t - r), |a| < -b: s = +-i omega, omega =
  sqrt(b^2 - a^2), at r_k = (acos(-a / b) + 2 pi k) / omega, every one destabilising;

and the reproducer of issue 15 (c3.toml: x' = -0.4165 x - 5 int cos(12 tau) x(t+tau)).
"""

from __future__ import annotations

import json
import math

import mpmath as mp
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from krasovskii._interface.cli import main
from krasovskii._interface.files import example_path, read_system_file
from krasovskii._judges.spectrum.crossings import imaginary_axis_crossings
from krasovskii._model.system import DelaySystem
from krasovskii._paper import exact_margin_gkc
from krasovskii._tasks.certify import certify_windows
from krasovskii._tasks.sweep import LMIJudge, SpectralJudge, stability_intervals

SETTINGS = dict(deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


# ------------------------------------------------------------------ family 1: real windows
def _window_case(w, c, width):
    """(toml text, a, (r1, r2)): Delta(0; r) < 0 exactly on (r1, r2), about ``width`` wide."""
    delta = width * w / 2  # w r = 3 pi / 2 +- delta at the ends
    a = round(-(abs(c) / w) * math.cos(delta), 9)  # min Delta(0) = -a - |c| / w < 0
    q = mp.mpf(repr(-a)) * w / c  # sin(w r) = q = -a w / c at the ends, q close to -1
    r1 = float((mp.pi - mp.asin(q)) / w)
    r2 = float((2 * mp.pi + mp.asin(q)) / w)
    text = (f"[system]\nA1 = [[{a!r}]]\n[kernel]\nbasis = [\"sin({w}*tau)\", \"cos({w}*tau)\"]\n"
            f"A3 = [[0, {c}]]\n")
    return text, a, (r1, r2)


windows = st.tuples(st.integers(7, 15), st.sampled_from([-3, -4, -5, -6]),
                    st.floats(1e-3, 1e-2))


def _load(tmp_path, text, name="case.toml"):
    path = tmp_path / name
    path.write_text(text)
    return read_system_file(str(path))


def _overlaps(iv, window):
    return iv[0] < window[1] and iv[1] > window[0]


@settings(max_examples=12, **SETTINGS)
@given(windows)
def test_spectral_sweep_finds_every_narrow_window(tmp_path_factory, case):
    text, a, (r1, r2) = _window_case(*case)
    assert 1e-3 * 0.9 < r2 - r1 < 1e-2 * 1.1  # the family is what it says
    sf = _load(tmp_path_factory.mktemp("w"), text)
    lo, hi = 0.05, r2 + 0.2
    res = stability_intervals(SpectralJudge(sf.system), lo, hi, tol=1e-6)
    for iv in res.intervals:
        assert not _overlaps(iv, (r1, r2)), (iv, r1, r2)
    real = {round(c.delay, 6): c for c in res.crossings if c.frequency == 0.0}
    found = [c.delay for c in res.crossings]
    for r_exact, direction in ((r1, +1), (r2, -1)):
        near = [c for c in res.crossings if abs(c.delay - r_exact) <= 1e-7]
        assert near, (r_exact, found)
        assert near[0].frequency == 0.0 and near[0].direction == direction
        assert near[0].roots == 1
    assert real
    # the unstable window itself is reported with one root in the right half-plane
    inside = [p for p in res.to_dict()["pieces"] if p["from"] < 0.5 * (r1 + r2) < p["to"]]
    assert inside and inside[0]["roots_rhp"] == 1 and inside[0]["status"] == "unstable"


@settings(max_examples=4, **SETTINGS)
@given(windows)
def test_lmi_sweep_intervals_never_span_a_window(tmp_path_factory, case):
    text, a, (r1, r2) = _window_case(*case)
    sf = _load(tmp_path_factory.mktemp("l"), text)
    res = stability_intervals(LMIJudge(sf.system), 0.05, r2 + 0.2, tol=1e-5)
    d = res.to_dict()
    assert d["evidence"] == "sampled" and "sampled_intervals" in d
    for iv in res.intervals:
        assert not _overlaps(iv, (r1, r2)), (iv, r1, r2)


@settings(max_examples=2, **SETTINGS)
@given(windows)
def test_certified_windows_never_contain_an_unstable_delay(tmp_path_factory, case):
    text, a, (r1, r2) = _window_case(*case)
    sf = _load(tmp_path_factory.mktemp("c"), text)
    res = certify_windows(sf.system, 0.05, r2 + 0.2, tol=1e-5, max_degree=0,
                          literals=sf.literals)
    for w in res.windows:
        assert not _overlaps(w["spectral"], (r1, r2))
        if w["certified"] is not None:
            assert not _overlaps(w["certified"], (r1, r2))
            lo, hi = w["certified"]
            # certified is what the proofs cover: inside the proved pieces
            assert any(p <= lo and hi <= q for p, q in w["proven"]) or w["proven_fraction"] >= 1


# ------------------------------------------------------------------ family 2: complex crossings
pairs = st.tuples(st.floats(-3.0, -0.5), st.floats(-0.8, 0.8))


@settings(max_examples=10, **SETTINGS)
@given(pairs)
def test_complex_crossings_match_the_closed_form(case):
    b, ratio = case
    a = ratio * abs(b)
    omega = math.sqrt(b * b - a * a)
    exact = [(math.acos(-a / b) + 2 * math.pi * k) / omega for k in range(3)]
    system = DelaySystem(A1=[[a]], A2=[[b]])
    hi = exact[2] + 0.05
    scan = imaginary_axis_crossings(system, 0.01, hi, tol=1e-7)
    assert not scan.unknown
    assert len(scan.crossings) == 3
    for c, r_k in zip(scan.crossings, exact):
        assert c.delay == pytest.approx(r_k, abs=1e-8)
        assert c.frequency == pytest.approx(omega, rel=1e-8)
        assert c.direction == +1 and c.roots == 2
    res = stability_intervals(SpectralJudge(system), 0.01, hi, tol=1e-6)
    assert len(res.intervals) == 1
    lo, up = res.intervals[0]
    assert lo == 0.01 and exact[0] - 1e-6 <= up < exact[0]
    counts = [p["roots_rhp"] for p in res.to_dict()["pieces"]]
    assert counts == [0, 2, 4, 6]


def test_a_matrix_system_crossing_is_the_exact_margin():
    # classic_gkc (n = 2): the pair of the second factor crosses at the exact margin
    s = read_system_file(example_path("classic_gkc")).system
    scan = imaginary_axis_crossings(s, 4.0, 6.3, tol=1e-7)
    (c,) = scan.crossings
    assert c.delay == pytest.approx(exact_margin_gkc(), abs=1e-8)
    assert c.frequency == pytest.approx(math.sqrt(0.19), rel=1e-8)
    assert c.direction == +1 and c.roots == 2


# ------------------------------------------------------------------ issue 15's reproducer
C3 = ("[system]\nA1 = [[-0.4165]]\n[kernel]\nbasis = [\"1\", \"sin(12*tau)\", \"cos(12*tau)\"]\n"
      "A3 = [[0, 0, -5]]\n")


def _c3_windows():
    """Delta(0; r) = 0.4165 + 5 sin(12 r) / 12 < 0 exactly on these two windows (mpmath)."""
    q = -mp.mpf("0.4165") * 12 / 5
    out = []
    for k in range(2):
        out.append((float((mp.pi - mp.asin(q) + 2 * mp.pi * k) / 12),
                    float((2 * mp.pi + mp.asin(q) + 2 * mp.pi * k) / 12)))
    return out


def _cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    assert code == 0, err
    return out


def test_c3_reference_windows_hold_pi_8_and_7pi_24():
    (w1, w2) = _c3_windows()
    assert w1[0] < math.pi / 8 < w1[1] and w2[0] < 7 * math.pi / 24 < w2[1]
    assert 0.4165 + 5 * math.sin(12 * math.pi / 8) / 12 < 0


def test_c3_certify_and_sweeps(tmp_path, capsys):
    path = tmp_path / "c3.toml"
    path.write_text(C3)
    bad = _c3_windows()
    d = json.loads(_cli(capsys, "certify", str(path), "--from", "0.01", "--to", "1.2",
                        "--json"))
    assert len(d["windows"]) == 3
    for w in d["windows"]:
        assert "sampled" in w and "proven" in w and "proven_fraction" in w
        for key in ("spectral", "sampled", "certified"):
            if w[key] is not None:
                assert not (w[key][0] <= math.pi / 8 <= w[key][1])
                assert not (w[key][0] <= 7 * math.pi / 24 <= w[key][1])
                assert not any(_overlaps(w[key], x) for x in bad)
    assert len(d["crossings"]) == 4
    s = json.loads(_cli(capsys, "sweep", str(path), "--from", "0.01", "--to", "1.2",
                        "--judge", "spectral", "--tol", "1e-6", "--json"))
    assert len(s["intervals"]) == 3 and s["unknown"] == 0
    for iv in s["intervals"]:
        assert not any(_overlaps(iv, x) for x in bad)
    ends = sorted(x for iv in s["intervals"] for x in iv)[1:-1]
    exact = sorted(x for w in bad for x in w)
    assert all(abs(e - x) <= 1e-6 for e, x in zip(ends, exact))
    assert [c["direction"] for c in s["crossings"]] == [1, -1, 1, -1]
    lmi = json.loads(_cli(capsys, "sweep", str(path), "--from", "0.01", "--to", "1.2",
                          "--json"))
    assert lmi["evidence"] == "sampled" and lmi["sampled_intervals"] == [[0.01, 1.2]]
    for iv in lmi["intervals"]:
        assert not any(_overlaps(iv, x) for x in bad)
    text = _cli(capsys, "sweep", str(path), "--from", "0.01", "--to", "1.2")
    assert "sampled" in text and "cut where the roots change stability" in text
    text = _cli(capsys, "certify", str(path), "--from", "0.01", "--to", "1.2")
    assert "sampled (LMI at points)" in text and "certified (proved)" in text
