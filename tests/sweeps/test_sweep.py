"""Stability intervals in the delay (Example 4.1: five intervals in (0, 2.6])."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from krasovskii import paper
from krasovskii._errors import ValidationError
from krasovskii._judges.spectrum import spectral_abscissa
from krasovskii._tasks.sweep import LMIJudge, SpectralJudge, make_judge, stability_intervals

A, B = paper.EXAMPLE_4_1["sweep"]
TOL = 1e-5
EXACT = paper.exact_intervals_4_1(5)
PRINTED = paper.EXAMPLE_4_1["intervals_paper"]


@pytest.fixture(scope="module")
def lmi_sweep(ex41_system):
    return stability_intervals(LMIJudge(ex41_system), A, B, tol=TOL)


@pytest.fixture(scope="module")
def spectral_sweep(ex41_system):
    return stability_intervals(SpectralJudge(ex41_system), A, B, tol=TOL)


def test_sweep_range_is_the_papers():
    assert (A, B) == (0.01, 2.6)


@pytest.mark.parametrize("which", ["lmi", "spectral"])
def test_five_intervals(which, lmi_sweep, spectral_sweep):
    res = lmi_sweep if which == "lmi" else spectral_sweep
    assert res.judge == which
    assert len(res.intervals) == 5
    for lo, hi in res.intervals:
        assert A < lo < hi < B


def test_spectral_ends_match_the_exact_ones(spectral_sweep):
    for (lo, hi), (elo, ehi) in zip(spectral_sweep.intervals, EXACT):
        assert abs(lo - elo) <= 1e-5
        assert abs(hi - ehi) <= 1e-5


def test_lmi_ends_match_the_exact_ones(lmi_sweep):
    # PAPER-NOTES: (49)+(52) with (70) are essentially non-conservative on (69)
    for (lo, hi), (elo, ehi) in zip(lmi_sweep.intervals, EXACT):
        assert abs(lo - elo) <= 1e-4
        assert abs(hi - ehi) <= 1e-4
        # the LMIs are sufficient: never stable outside the exact interval (up to tol)
        assert lo >= elo - TOL and hi <= ehi + TOL


@pytest.mark.parametrize("which", ["lmi", "spectral"])
def test_printed_intervals_lie_inside_ours(which, lmi_sweep, spectral_sweep):
    res = lmi_sweep if which == "lmi" else spectral_sweep
    assert len(PRINTED) == 5
    for (lo, hi), (plo, phi) in zip(res.intervals, PRINTED):
        assert lo <= plo + 1e-4
        assert phi - 1e-4 <= hi


@pytest.mark.parametrize("which", ["lmi", "spectral"])
def test_bookkeeping(which, lmi_sweep, spectral_sweep):
    res = lmi_sweep if which == "lmi" else spectral_sweep
    assert res.evaluations > len(res.grid)
    if which == "lmi":
        assert len(res.grid) >= 101 and res.grid[0] == A and res.grid[-1] == B
    else:  # no grid: one root count per piece between the crossing zones (5 + 6 pieces)
        assert len(res.grid) == 11 and A < res.grid[0] < res.grid[-1] < B
    assert len(res.verdicts) == len(res.values) == len(res.grid)
    assert len(res.boundaries) == 10  # two ends per interval, none at the sweep's ends
    for lo, hi in res.boundaries:
        assert 0 < hi - lo <= TOL
    # the interval ends are the stable ends of the brackets
    ends = sorted(x for iv in res.intervals for x in iv)
    brackets = sorted(res.boundaries)
    for k, end in enumerate(ends):
        assert end == (brackets[k][1] if k % 2 == 0 else brackets[k][0])
    d = res.to_dict()
    assert d["judge"] == which and d["evaluations"] == res.evaluations
    assert d["intervals"] == [[lo, hi] for lo, hi in res.intervals]
    assert "evaluations" in str(res) and str(res).count("\n") >= 7


def test_spectral_verdicts_at_the_interval_ends(ex41_system, spectral_sweep):
    """Independent re-check: each end is on the stable side, a tolerance further is not."""
    for lo, hi in spectral_sweep.intervals:
        assert spectral_abscissa(ex41_system, lo) < 0
        assert spectral_abscissa(ex41_system, hi) < 0
        assert spectral_abscissa(ex41_system, lo - TOL) > 0
        assert spectral_abscissa(ex41_system, hi + TOL) > 0


def test_parallel_sweep_matches_serial(ex41_system):
    judge = LMIJudge(ex41_system)
    serial = stability_intervals(judge, 0.05, 0.7, tol=TOL)
    with ProcessPoolExecutor(2) as pool:
        parallel = stability_intervals(judge, 0.05, 0.7, tol=TOL, executor=pool)
    assert len(serial.intervals) == 2  # (0.1039, 0.1579) and (0.6275, 0.6815)
    assert len(parallel.intervals) == len(serial.intervals)
    for (a1, b1), (a2, b2) in zip(serial.intervals, parallel.intervals):
        assert a2 == pytest.approx(a1, abs=TOL)
        assert b2 == pytest.approx(b1, abs=TOL)
    np.testing.assert_array_equal(parallel.grid, serial.grid)
    np.testing.assert_array_equal(parallel.verdicts, serial.verdicts)


# ------------------------------------------------------------------ the algorithm itself
class _Window:
    """A judge that is stable exactly on the given open intervals."""

    name = "window"

    def __init__(self, *intervals):
        self.intervals = intervals
        self.calls = 0

    def __call__(self, r):
        self.calls += 1
        inside = any(a < r < b for a, b in self.intervals)
        return inside, -1.0 if inside else 1.0


def test_bisection_on_a_known_judge():
    judge = _Window((0.2345, 0.4567), (0.81234, 1.5))
    res = stability_intervals(judge, 0.1, 1.0, tol=1e-6)
    assert res.judge == "window"
    assert len(res.intervals) == 2
    (a1, b1), (a2, b2) = res.intervals
    assert 0.2345 < a1 <= 0.2345 + 1e-6 and 0.4567 - 1e-6 <= b1 < 0.4567
    assert 0.81234 < a2 <= 0.81234 + 1e-6
    assert b2 == 1.0  # stable at the sweep's end: the interval ends there
    assert res.evaluations == judge.calls


def test_stable_at_the_start_of_the_sweep():
    res = stability_intervals(_Window((0.0, 0.3)), 0.1, 1.0, tol=1e-4, grid=11)
    assert len(res.intervals) == 1
    assert res.intervals[0][0] == 0.1
    assert 0.3 - 1e-4 <= res.intervals[0][1] < 0.3


def test_nothing_stable():
    res = stability_intervals(_Window(), 0.1, 1.0, grid=5)
    assert res.intervals == [] and res.evaluations == 5
    assert "none found" in str(res)


@pytest.mark.parametrize("a, b, tol, grid, message", [
    (0.5, 0.5, 1e-5, None, r"^to: expected a number greater than from"),
    (0.5, 0.1, 1e-5, None, r"^to: expected a number greater than from"),
    (0.0, 1.0, 1e-5, None, r"^from: expected a positive number"),
    (-1.0, 1.0, 1e-5, None, r"^from: expected a positive number"),
    (float("nan"), 1.0, 1e-5, None, r"^from: expected a finite number"),
    (0.1, float("inf"), 1e-5, None, r"^to: expected a finite number"),
    (0.1, 1.0, 0.0, None, r"^tol: expected a positive number"),
    (0.1, 1.0, -1e-5, None, r"^tol: expected a positive number"),
    (0.1, 1.0, float("nan"), None, r"^tol: expected a finite number"),
    (0.1, 1.0, 1e-5, 1, r"^grid: expected an integer >= 2"),
    (0.1, 1.0, 1e-5, 2.5, r"^grid: expected an integer >= 2"),
])
def test_bad_arguments(a, b, tol, grid, message):
    judge = _Window((0.2, 0.3))
    with pytest.raises(ValidationError, match=message):
        stability_intervals(judge, a, b, tol=tol, grid=grid)
    assert judge.calls == 0  # rejected before any evaluation


def test_make_judge(ex41_system):
    assert isinstance(make_judge(ex41_system, "lmi"), LMIJudge)
    assert isinstance(make_judge(ex41_system, "spectral"), SpectralJudge)
    with pytest.raises(ValidationError, match=r"judge: expected 'lmi' or 'spectral', got 'roots'"):
        make_judge(ex41_system, "roots")


def test_judges_give_verdict_and_value(ex41_system):
    stable, t = LMIJudge(ex41_system)(0.13)
    assert stable is True and t > 0
    stable, alpha = SpectralJudge(ex41_system)(0.3)
    assert stable is False
    assert alpha == pytest.approx(paper.EXAMPLE_4_1["abscissa"][0.3], abs=1e-8)
