"""The budget of the design searches (issue 20): SDP solves counted where they happen
(a context-variable counter: threads count their own), the degree search warm-started
from the best gain so far, the floors memoised and their optimiser's analytic gradient.

References are independent of the code under test: the solves are also counted one layer
down (the Clarabel engine's own ``solve``), the floor of Example 4.2.2 is recomputed by a
grid over the two unit circles from the block data written out here, the gradient by
central differences, and the floor bounds are sigma_max(D2) by numpy."""

import contextvars
import json
import threading

import numpy as np
import pytest
import scipy.linalg as sla

import krasovskii as kr
from krasovskii._interface.cli import main
from krasovskii._interface.files import example_path
from krasovskii._lmi.solve import Solver, count_solves
from krasovskii._lmi.solve import clarabel_direct
from krasovskii._tasks import floors
from krasovskii._tasks.designer import Designer
from krasovskii._tasks.meter import metered, phase, span

#: issue 20: the robust 4.2.2 design with --tune --degree auto (before: 0.34073, ~340 solves)
GAMMA_422_MAX, CALLS_422_MAX = 0.3410, 80
#: the 4.2.1 design (before: gamma 0.267881 with 195 solves, benchmarks/synthesis_search.py)
GAMMA_421_MAX, CALLS_421_MAX = 0.26789, 60


def _cli(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


@pytest.fixture
def engine_calls(monkeypatch):
    """Solves counted one layer below the counter: the direct Clarabel engine's calls."""
    calls = {"n": 0}
    orig = clarabel_direct.DirectClarabel.solve

    def counting(self, *a, **k):
        calls["n"] += 1
        return orig(self, *a, **k)
    monkeypatch.setattr(clarabel_direct.DirectClarabel, "solve", counting)
    return calls


def _check_phases(d):
    ph = d["phase_times_s"]
    assert {"design", "analysis", "judges", "other", "total"} <= set(ph)
    assert all(v >= 0 for v in ph.values())
    exclusive = sum(v for k, v in ph.items() if k not in ("total", "degree_search"))
    assert exclusive == pytest.approx(ph["total"], abs=5e-3)  # the phases add up


def test_cli_reports_the_solves_it_made(capsys, engine_calls):
    d = _cli(capsys, "synthesize", str(example_path("example_4_2_1")), "--delay", "1",
             "--json")
    assert d["solver_calls"] == engine_calls["n"] >= 2  # the design and its re-analysis
    _check_phases(d)
    # the old keys are all still there (a contract: add, rename none)
    for key in ("K", "gamma", "gamma_design", "gamma_analysis", "certified", "tuning",
                "degree_history", "gamma_floor", "wall_time_s"):
        assert key in d


def test_421_tuned_auto_within_budget(capsys, engine_calls, ex421_system):
    d = _cli(capsys, "synthesize", str(example_path("example_4_2_1")), "--delay", "1",
             "--tune", "--degree", "auto", "--json")
    assert d["solver_calls"] == engine_calls["n"] <= CALLS_421_MAX
    assert d["certified"] is True
    floor = np.linalg.norm(np.asarray(ex421_system.D2, float), 2)  # sigma_max(D2)
    assert floor <= d["gamma"] <= GAMMA_421_MAX
    assert d["closed_loop_l2_gain"] <= d["gamma"]
    rows = d["degree_history"]
    assert sum(r["solver_calls"] for r in rows) <= d["solver_calls"]
    assert [r["degree"] for r in rows] == d["degrees_tried"]
    _check_phases(d)
    assert d["phase_times_s"]["degree_search"] <= d["phase_times_s"]["total"] + 1e-9


def test_422_robust_tuned_auto_within_budget(capsys, engine_calls):
    d = _cli(capsys, "synthesize", str(example_path("example_4_2_2")), "--delay", "1",
             "--robust", "--tune", "--degree", "auto", "--json")
    assert d["solver_calls"] == engine_calls["n"] <= CALLS_422_MAX
    assert d["certified"] is True and d["robust"] is True
    assert d["gamma"] <= GAMMA_422_MAX
    assert d["gamma"] >= d["gamma_floor"] >= _grid_floor_422() - 1e-4
    gammas = [r["gamma"] for r in d["degree_history"]]
    assert all(b <= a * (1 + 1e-9) for a, b in zip(gammas, gammas[1:]))  # warm: never worse
    _check_phases(d)


# ------------------------------------------------------------------------- floors
def _d2_data_422():
    """D2' and the rank-one factors of the blocks on D2 of Example 4.2.2 (Lambda = F =
    0: centre 0, W = Xi^-1), written out from the set (55)."""
    sf = kr.read_system_file(kr.example_path("example_4_2_2"))
    D = np.asarray(sf.system.D2, float)
    As, Bs = [], []
    for b in sf.problem.uncertainty.blocks:
        if b.on != "D2":
            continue
        assert not np.any(b.F) and not np.any(b.Lambda)
        As.append(b.G @ np.real(sla.sqrtm(np.linalg.inv(-np.asarray(b.Gamma, float)))))
        Bs.append(np.real(sla.sqrtm(np.linalg.inv(np.asarray(b.Xi, float)))) @ b.H)
    return sf, D, As, Bs


def _grid_floor_422(n=1500):
    """max over unit u, v (both in R^2: angles on a grid) of u^T D v + sum |A^T u||B v|."""
    _, D, As, Bs = _d2_data_422()
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    U = np.stack([np.cos(t), np.sin(t)])  # columns: unit vectors
    val = U.T @ D @ U
    for A, B in zip(As, Bs):
        val = val + np.linalg.norm(A.T @ U, axis=0)[:, None] * np.linalg.norm(B @ U, axis=0)
    return float(val.max())


def test_memoised_floor_equals_the_computation_and_a_grid():
    sf, D, As, Bs = _d2_data_422()
    unc = sf.problem.uncertainty
    floors.clear_floor_cache()
    fresh = floors.robust_feedthrough_floor(sf.system, unc, memo=False)
    first = floors.robust_feedthrough_floor(sf.system, unc)
    again = floors.gamma_floor(sf.system, kr.SupplyRate.l2_gain(), unc)
    assert first == fresh == again
    # an independent algorithm: a grid over the circles (error O(h^2) ~ 1e-6 here)
    grid = _grid_floor_422()
    assert grid <= fresh + 1e-9 and fresh - grid < 1e-4
    assert fresh > np.linalg.norm(D, 2)  # the uncertainty raises the floor
    # attained: the rank-one Delta at the grid's maximiser is admissible, its
    # sigma_max(D2(Delta)) >= u^T D2(Delta) v = the grid value, and no admissible Delta
    # exceeds the floor
    t = np.linspace(0, 2 * np.pi, 1500, endpoint=False)
    U = np.stack([np.cos(t), np.sin(t)])
    val = U.T @ D @ U
    for A, B in zip(As, Bs):
        val = val + np.linalg.norm(A.T @ U, axis=0)[:, None] * np.linalg.norm(B @ U, axis=0)
    i, j = np.unravel_index(np.argmax(val), val.shape)
    u, v = U[:, i], U[:, j]
    D2 = D.copy()
    for A, B, b in zip(As, Bs, [b for b in unc.blocks if b.on == "D2"]):
        a_, c_ = A.T @ u, B @ v
        Q = np.outer(a_, c_) / (np.linalg.norm(a_) * np.linalg.norm(c_))
        delta = np.real(sla.sqrtm(np.linalg.inv(-b.Gamma))) @ Q @ \
            np.real(sla.sqrtm(np.linalg.inv(b.Xi)))
        D2 = D2 + b.G @ delta @ b.H
    assert grid - 1e-12 <= np.linalg.norm(D2, 2) <= fresh + 1e-9


def test_floor_cache_is_keyed_on_the_numbers_and_thread_safe():
    sf, *_ = _d2_data_422()
    unc = sf.problem.uncertainty
    floors.clear_floor_cache()
    want = floors.robust_feedthrough_floor(sf.system, unc, memo=False)
    got = []
    threads = [threading.Thread(target=lambda: got.append(
        floors.robust_feedthrough_floor(sf.system, unc))) for _ in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert got == [want] * 4
    # other D2: another entry (never the stale one)
    from dataclasses import replace
    other = replace(sf.system, D2=2 * np.asarray(sf.system.D2, float))
    assert floors.robust_feedthrough_floor(other, unc) == \
        floors.robust_feedthrough_floor(other, unc, memo=False) != want


def test_rank_one_gradient_matches_central_differences():
    rng = np.random.default_rng(7)
    for m, q, k in ((2, 2, 1), (3, 2, 2), (2, 4, 3)):
        D = rng.standard_normal((m, q))
        As = [rng.standard_normal((m, 2)) for _ in range(k)]
        Bs = [rng.standard_normal((3, q)) for _ in range(k)]
        for _ in range(5):
            z = rng.standard_normal(m + q)
            f, g = floors.rank_one_objective(z, D, As, Bs)
            h = 1e-6
            fd = np.array([(floors.rank_one_objective(z + h * e, D, As, Bs)[0]
                            - floors.rank_one_objective(z - h * e, D, As, Bs)[0]) / (2 * h)
                           for e in np.eye(m + q)])
            assert np.allclose(g, fd, rtol=1e-6, atol=1e-8)
            # the value is u^T D2(Delta) v at the rank-one Delta: below its sigma_max
            u, v = z[:m] / np.linalg.norm(z[:m]), z[m:] / np.linalg.norm(z[m:])
            Dd = D + sum(np.outer(A @ (A.T @ u), B.T @ (B @ v)) /
                         (np.linalg.norm(A.T @ u) * np.linalg.norm(B @ v))
                         for A, B in zip(As, Bs))
            assert f == pytest.approx(u @ Dd @ v, rel=1e-12)
            assert f <= np.linalg.norm(Dd, 2) + 1e-12


def test_gradient_ascent_finds_what_bfgs_with_finite_differences_finds():
    """The floor's local search (analytic gradient, monotone ascent) against scipy's BFGS
    with finite-difference gradients (the algorithm before issue 20) from the same
    starts, on random data."""
    from scipy.optimize import minimize
    rng = np.random.default_rng(11)
    for m, q, k in ((2, 2, 1), (3, 2, 2), (1, 3, 2)):
        D = rng.standard_normal((m, q))
        As = [rng.standard_normal((m, 2)) for _ in range(k)]
        Bs = [rng.standard_normal((2, q)) for _ in range(k)]
        ours = floors._worst_rank_one(D, As, Bs, 0)
        r2 = np.random.default_rng(0)
        U, s, Vt = np.linalg.svd(D)
        starts = [np.concatenate([U[:, 0], Vt[0]])] + [r2.standard_normal(m + q)
                                                      for _ in range(40)]
        ref = max(floors.rank_one_objective(minimize(
            lambda z: -floors.rank_one_objective(z, D, As, Bs)[0], z0, method="BFGS").x,
            D, As, Bs)[0] for z0 in starts)
        assert ours == pytest.approx(ref, rel=1e-9)
        assert ours >= np.linalg.norm(D, 2) - 1e-12  # no worse than the nominal floor


# ------------------------------------------------------------------------ counter
def _small_solver(ex421_system):
    des = Designer(ex421_system, 1.0, degree=0)
    data = {**des.base, "eta1": 1.0, "eta2": 0.0, "eps": np.zeros(des.lmi_system.rho)}
    return Solver(des.design_program), data


def test_two_threads_count_their_own_solves(ex421_system):
    solver, data = _small_solver(ex421_system)
    barrier = threading.Barrier(2)
    counts = {}

    def work(name, k):
        with count_solves() as c:
            barrier.wait()  # both count at the same time
            for _ in range(k):
                solver.solve(data)
        counts[name] = c.calls

    with count_solves() as outer:
        threads = [threading.Thread(target=work, args=("a", 3)),
                   threading.Thread(target=work, args=("b", 5))]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
    assert counts == {"a": 3, "b": 5}
    assert outer.calls == 0  # a thread starts with its own context


def test_nested_and_copied_contexts_add_up(ex421_system):
    solver, data = _small_solver(ex421_system)
    with count_solves() as outer:
        solver.solve(data)
        with count_solves() as inner:
            solver.solve(data)
        # work handed to threads in copies of this context counts here (locked)
        ctxs = [contextvars.copy_context() for _ in range(3)]
        threads = [threading.Thread(target=ctx.run, args=(solver.solve, data))
                   for ctx in ctxs]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
    assert inner.calls == 1 and outer.calls == 5
    solver.solve(data)  # nothing counting: no error, no count
    assert outer.calls == 5


def test_phases_are_exclusive_and_spans_inclusive():
    import time
    with metered() as m:
        with span("search"):
            with phase("a"):
                time.sleep(0.02)
                with phase("b"):
                    time.sleep(0.03)
                time.sleep(0.01)
    t = m.phase_times_s
    assert t["b"] == pytest.approx(0.03, abs=0.02)
    assert t["a"] == pytest.approx(0.03, abs=0.02)  # b's time is not a's
    assert m.span_times_s["search"] >= t["a"] + t["b"] - 1e-6
    d = m.to_dict()
    assert d["solver_calls"] == 0 and d["phase_times_s"]["total"] >= 0.06
