"""The one degree search (tasks.degree.search_degrees) and the one compiled-program cache
(lmi.solve.cache.ProgramCache / COMPILED) that every caller uses (issue 16)."""

from __future__ import annotations

import gc
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from krasovskii import limits
from krasovskii._threads import single_threaded_blas
from krasovskii._interface.files import example_path, read_system_file
from krasovskii._lmi.solve.cache import COMPILED, ProgramCache
from krasovskii._tasks.degree import auto_gamma, search_degrees
from krasovskii._tasks.lmi_judge import LMIJudge
from krasovskii._tasks.options import DegreePolicy, SolverOptions
from krasovskii._tasks.stability import StabilityTest, analyze_stability, compiled_test


@pytest.fixture(scope="module")
def gkc():
    return read_system_file(example_path("classic_gkc")).system


# ------------------------------------------------------------------ the search itself

def _search(policy, answers, *, degrees=(0, 1, 2, 3), sleep=0.0, **kw):
    calls = []

    def attempt(d):
        calls.append(("attempt", d))
        time.sleep(sleep)
        return answers[d]

    def fit(d):
        calls.append(("fit", d))

    found = search_degrees(policy, None, attempt, degrees=degrees, fit=fit, **kw)
    return found, calls


def test_the_largest_program_is_fitted_before_any_attempt_and_the_search_stops_at_done():
    found, calls = _search(DegreePolicy("auto"), {0: 5, 1: 3, 2: 1, 3: 0},
                           done=lambda v: v <= 1)
    assert calls == [("fit", 3), ("attempt", 0), ("attempt", 1), ("attempt", 2)]
    assert found.tried == (0, 1, 2) and found.degrees == (0, 1, 2, 3)
    assert found.best == 1 and found.found and not found.budget_spent


def test_without_an_improvement_the_best_is_the_last_attempt_and_found_is_false():
    found, _ = _search(DegreePolicy("auto"), {0: 5, 1: 4, 2: 3, 3: 2}, done=lambda v: False)
    assert found.tried == (0, 1, 2, 3) and found.best == 2 and not found.found


def test_improved_keeps_the_best_even_when_a_later_degree_is_worse():
    found, _ = _search(DegreePolicy("auto"), {0: 5, 1: 2, 2: 4, 3: 6}, done=lambda v: False,
                       improved=lambda v, best: best is None or v < best)
    assert found.best == 2 and found.last == 6 and found.found


def test_a_spent_time_budget_starts_no_new_degree():
    policy = DegreePolicy("auto", time_budget=0.01)
    found, calls = _search(policy, {0: 5, 1: 4, 2: 3, 3: 2}, done=lambda v: False, sleep=0.03)
    assert found.tried == (0,) and found.budget_spent
    assert found.wall_time_s >= 0.03
    # at the cap the budget is not what ended it
    found, _ = _search(policy, {0: 5}, degrees=(0,), done=lambda v: False, sleep=0.03)
    assert found.tried == (0,) and not found.budget_spent


def test_a_fixed_degree_is_one_attempt_and_ignores_the_budget():
    found, calls = _search(DegreePolicy(2, time_budget=1e-9), {2: 7}, degrees=None,
                           done=lambda v: False)
    assert calls == [("fit", 2), ("attempt", 2)] and found.tried == (2,)


def test_a_program_over_the_limits_stops_the_search_before_any_solve():
    attempts = []

    def fit(d):
        raise limits.LimitError("sdp_variables: too many", limit=1, observed=2)

    with pytest.raises(limits.LimitError):
        search_degrees(DegreePolicy("auto"), None, attempts.append, degrees=(0, 1),
                       fit=fit, done=bool)
    assert attempts == []


class _Gamma:
    def __init__(self, gamma, certified=True):
        self.gamma, self.certified, self.decision_variables = gamma, certified, 1


def test_auto_gamma_stops_at_the_floor_and_at_a_stall():
    seq = {0: _Gamma(None, False), 1: _Gamma(2.0), 2: _Gamma(1.0005), 3: _Gamma(0.5)}
    best, tried, history = auto_gamma(seq.__getitem__, [0, 1, 2, 3], floor=1.0)
    assert tried == [0, 1, 2] and best is seq[2]  # within 0.1 % of the floor
    assert [h["certified"] for h in history] == [False, True, True]
    seq = {0: _Gamma(2.0), 1: _Gamma(1.9999), 2: _Gamma(0.1)}
    best, tried, _ = auto_gamma(seq.__getitem__, [0, 1, 2])
    assert tried == [0, 1] and best is seq[1]  # improved by less than 0.1 %: converged


# ------------------------------------------------------------------ every caller's answer

def test_auto_stability_is_the_smallest_fixed_degree_that_certifies(gkc):
    r = 6.1725
    fixed = [analyze_stability(gkc, r, degree=d, check=False).feasible for d in range(5)]
    assert fixed == [False, False, False, False, True]  # independent fixed-degree solves
    res = analyze_stability(gkc, r, degree="auto", check=False)
    assert res.feasible and res.degree == 4 and res.degrees_tried == (0, 1, 2, 3, 4)
    capped = analyze_stability(gkc, r, degree=DegreePolicy("auto", max_degree=3),
                               check=False)
    assert not capped.feasible and capped.degrees_tried == (0, 1, 2, 3)
    assert "not certified up to degree 3" in capped.message
    judge = LMIJudge(gkc, degree="auto")
    assert judge(r)[0] and judge.degrees_used == {4: 1}
    assert judge.result(r).degree == 4


# ------------------------------------------------------------------ the one cache

def test_the_cache_builds_a_key_once_for_four_threads_at_once():
    cache, builds = ProgramCache(maxsize=4), []
    gate = threading.Barrier(4)

    def build():
        builds.append(1)
        time.sleep(0.05)  # the others arrive while it builds
        return object()

    def get(_):
        gate.wait()
        return cache.get("k", build)

    with ThreadPoolExecutor(4) as pool:
        got = list(pool.map(get, range(4)))
    assert len(builds) == 1 and all(g is got[0] for g in got) and cache.builds == 1


def test_the_cache_keeps_no_failed_build_evicts_the_oldest_and_drops_a_dead_owner():
    cache = ProgramCache(maxsize=2)
    with pytest.raises(ZeroDivisionError):
        cache.get("bad", lambda: 1 / 0)
    assert cache.peek("bad") is None and cache.get("bad", lambda: 3) == 3
    cache.get("a", lambda: 1)
    cache.get("b", lambda: 2)  # "bad" is the least recently used: out
    assert cache.peek("bad") is None and cache["a"] == 1 and len(cache) == 2

    class Owner:
        pass

    owner = Owner()
    value = cache.get("k", lambda: [1], owner=owner)
    assert cache.get("k", lambda: [2], owner=owner) is value and len(cache) == 3
    del owner
    gc.collect()
    assert len(cache) == 2


def test_four_threads_share_one_compiled_test_and_get_the_serial_answers():
    system = read_system_file(example_path("example_4_1")).system  # a fresh owner
    opts = SolverOptions.parse(None)
    rs = np.linspace(0.05, 0.7, 40)
    with single_threaded_blas():
        serial = [StabilityTest(system)(r).margin for r in rs]  # its own, uncached test
        before = COMPILED.builds
        gate = threading.Barrier(4)

        def first(_):
            gate.wait()
            return compiled_test(system, 0, opts)

        with ThreadPoolExecutor(4) as pool:
            tests = list(pool.map(first, range(4)))
            threaded = list(pool.map(lambda r: compiled_test(system, 0, opts)(r).margin, rs))
    assert COMPILED.builds == before + 1  # one compiled program for the key
    assert all(t is tests[0] for t in tests)
    assert threaded == serial  # bit for bit
    assert sum(m > 0 for m in serial) > 5  # the windows of Example 4.1 are in [0.05, 0.7]


# ------------------------------------------------------------------ the judge contract

def test_both_library_judges_keep_the_judge_contract(gkc):
    from krasovskii._errors import ValidationError
    from krasovskii._tasks.judge_protocol import Judge, check_judge_answer
    from krasovskii._tasks.sweep import SpectralJudge
    for judge in (LMIJudge(gkc, degree="auto"), SpectralJudge(gkc)):
        assert isinstance(judge, Judge) and isinstance(judge.name, str)
        for r in (1.0, 6.1725, 9.0):  # stable, stable at degree 4, unstable
            stable, value = check_judge_answer(judge(r))
            assert isinstance(judge.explain(r), str) and judge.explain(r)
    lmi, spec = LMIJudge(gkc, degree="auto"), SpectralJudge(gkc)
    # an LMI "stable" is backed by the roots: never stable where the spectrum is not
    for r in np.linspace(0.5, 9.0, 12):
        if lmi(r)[0]:
            assert spec(r)[0], r

    class NoExplain:
        name = "x"

        def __call__(self, r):
            return True, 1.0

    assert not isinstance(NoExplain(), Judge)
    for bad in ((1, 0.5), (True, float("nan")), (True,), (False, 1)):
        with pytest.raises(ValidationError):
            check_judge_answer(bad)


def test_a_bare_budget_stops_a_search_without_a_policy():
    found, _ = _search(None, {0: 5, 1: 4, 2: 3, 3: 2}, done=lambda v: False, sleep=0.03,
                       time_budget=0.01)
    assert found.tried == (0,) and found.budget_spent
    found, _ = _search(None, {0: 5, 1: 4, 2: 3, 3: 2}, done=lambda v: False, sleep=0.0)
    assert found.tried == (0, 1, 2, 3) and not found.budget_spent
