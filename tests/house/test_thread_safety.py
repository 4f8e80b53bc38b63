"""Judges, compiled tests and solvers shared between threads give the serial answer bit
for bit, and ship cheaply to worker processes (issue 10, item 0)."""

from __future__ import annotations

import pickle
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

from krasovskii._threads import single_threaded_blas
from krasovskii._interface.files import example_path, read_system_file
from krasovskii._lmi.analysis import stability_program
from krasovskii._lmi.data import window_data
from krasovskii._lmi.dissipative import theorem1_program
from krasovskii._lmi.robust import theorem2_program
from krasovskii._lmi.solve import Solver
from krasovskii._model.supply import SupplyRate
from krasovskii._tasks import lmi_judge as lmi_judge_mod
from krasovskii._tasks.stability import StabilityTest
from krasovskii._tasks.sweep import LMIJudge, SpectralJudge, stability_intervals


@pytest.fixture(scope="module")
def s41():
    return read_system_file(example_path("example_4_1")).system


def _same(a, b):
    """Equal answers, NaN equal to NaN (unknown on both sides)."""
    return a[0] == b[0] and (a[1] == b[1] or (a[1] != a[1] and b[1] != b[1]))


def test_2000_lmi_verdicts_on_four_threads_equal_the_serial_ones(s41):
    rs = np.linspace(0.01, 2.6, 2000)
    with single_threaded_blas():
        judge = LMIJudge(s41)
        serial = [judge(r) for r in rs]
        shared = LMIJudge(s41)  # a fresh judge: its one compiled test shared by 4 threads
        with ThreadPoolExecutor(4) as pool:
            threaded = list(pool.map(shared, rs))
    assert sum(v for v, _ in serial) > 150  # the five windows of Example 4.1 are there
    bad = [r for r, a, b in zip(rs, serial, threaded) if not _same(a, b)]
    assert bad == [], f"{len(bad)} of 2000 answers differ, first at r = {bad[:3]}"


@pytest.mark.parametrize("which", ["lmi", "spectral"])
def test_a_sweep_on_a_thread_pool_returns_exactly_the_serial_windows(s41, which):
    make = (lambda: LMIJudge(s41)) if which == "lmi" else (lambda: SpectralJudge(s41))
    serial = stability_intervals(make(), 0.05, 0.7, tol=1e-5)
    with ThreadPoolExecutor(4) as pool:
        threaded = stability_intervals(make(), 0.05, 0.7, tol=1e-5, executor=pool)
    assert len(serial.intervals) == 2  # (0.1039, 0.1579) and (0.6275, 0.6815)
    assert threaded.intervals == serial.intervals
    assert threaded.boundaries == serial.boundaries
    assert threaded.evaluations == serial.evaluations
    np.testing.assert_array_equal(threaded.verdicts, serial.verdicts)
    np.testing.assert_array_equal(threaded.values, serial.values)


def test_a_sweep_on_a_process_pool_returns_exactly_the_serial_windows(s41):
    judge = LMIJudge(s41)
    serial = stability_intervals(judge, 0.05, 0.7, tol=1e-5, grid=40)
    with ProcessPoolExecutor(2) as pool:
        parallel = stability_intervals(judge, 0.05, 0.7, tol=1e-5, grid=40, executor=pool)
    assert parallel.intervals == serial.intervals and len(serial.intervals) == 2
    np.testing.assert_array_equal(parallel.values, serial.values)


def test_one_solver_of_theorem_1_shared_by_threads(ex421_system):
    """Different data (delays) solved concurrently on one Solver: the serial answers."""
    prog = theorem1_program(ex421_system, SupplyRate.l2_gain())
    solver = Solver(prog)
    extra = {"eta1": 1.0, "eta2": 0.0, "eps": np.zeros(ex421_system.rho)}
    datas = [{**window_data(ex421_system, r).as_dict(), **extra}
             for r in np.linspace(0.6, 1.2, 12)]
    with single_threaded_blas():
        serial = [solver.solve(d) for d in datas]
        with ThreadPoolExecutor(4) as pool:
            threaded = list(pool.map(Solver(prog).solve, datas))
    for a, b in zip(serial, threaded):
        assert a.status == b.status and a.certified == b.certified
        np.testing.assert_array_equal(a.values["gamma"], b.values["gamma"])
        np.testing.assert_array_equal(a.values["X"], b.values["X"])


def test_the_answer_does_not_depend_on_the_order_of_the_solves(s41):
    rs = [0.13, 0.65, 0.3, 1.2, 0.13]
    a = StabilityTest(s41)
    first = [a(r).margin for r in rs]
    b = StabilityTest(s41)
    second = [b(r).margin for r in reversed(rs)][::-1]
    assert first == second and first[0] == first[-1]


def test_judges_pickle_small_and_compile_once_per_process(s41):
    judge = LMIJudge(s41)
    ref = judge(0.13)  # compiled in this process
    blob = pickle.dumps(judge)
    assert len(blob) < 20000 and b"StabilityTest" not in blob  # system + settings only
    a, b = pickle.loads(blob), pickle.loads(blob)
    assert a._test is None and b._test is None
    assert a(0.13) == ref == b(0.13)
    assert a._test is b._test  # the copies share one compiled test in this process
    assert a._test is not judge._test
    assert lmi_judge_mod._COMPILED[judge._token] is a._test
    assert pickle.loads(pickle.dumps(SpectralJudge(s41)))(0.3) == SpectralJudge(s41)(0.3)


def test_stability_test_and_solver_pickle_without_compiled_state(s41, ex422_file):
    test = StabilityTest(s41)
    ref = test(0.13)
    copy = pickle.loads(pickle.dumps(test))
    assert copy(0.13).margin == ref.margin and copy.solver.solver == "CLARABEL"
    solver = test.solver
    assert solver._impl is not None  # this thread's compiled engine
    blob = pickle.dumps(solver)
    assert b"DirectClarabel" not in blob and len(blob) < 20000
    again = pickle.loads(blob)
    assert again.solve(window_data(s41, 0.13).as_dict()).margin == ref.margin
    # every program of the paper pickles (builders are module-level functions)
    prog = theorem2_program(ex422_file.system, SupplyRate.l2_gain(), ex422_file.uncertainty)
    assert pickle.loads(pickle.dumps(prog)).decision_variables == prog.decision_variables
    assert pickle.loads(pickle.dumps(stability_program(s41))).decision_variables == 12
