"""Benchmark: LMI verdicts of Example 4.1 from several threads, per-thread engines
against one engine behind a lock, and a process pool (median of the runs).

The same N delays on a grid of [0.01, 2.6] are judged serially, on a ThreadPoolExecutor
with per-thread compiled engines (what :class:`krasovskii._lmi.solve.Solver` does), on
the same pool with one shared engine behind a lock, and on a ProcessPoolExecutor (the
judge pickled per point, compiled once per worker).  Every run must give the serial
verdicts and margins bit for bit; the table shows the wall times.

    PYTHONPATH=src python benchmarks/threads.py [--points 2000] [--threads 4] [--repeat 3]
"""

from __future__ import annotations

import argparse
import statistics
import threading
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np

from krasovskii._threads import single_threaded_blas
from krasovskii import LMIJudge, example_path, read_system_file
from krasovskii._lmi.solve import Solver
from krasovskii._lmi.solve.clarabel_direct import DirectClarabel


class _LockedSolver(Solver):
    """One engine for every thread, each solve behind a lock (the alternative measured)."""

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self._shared = None
        self._lock = threading.Lock()

    @property
    def _impl(self):
        if self._shared is None:
            self._shared = DirectClarabel(self.program, tabulate=self.reuse)
        return self._shared

    def solve(self, data):
        with self._lock:
            return super().solve(data)


def _locked_judge(system):
    judge = LMIJudge(system)
    test = judge._compiled()
    s = test.solver
    test.solver = _LockedSolver(s.program, solver=s.solver, engine=s.engine,
                                options=s.options, reuse=s.reuse)
    return judge


def _run(kind, system, rs, threads):
    t0 = time.perf_counter()
    if kind == "serial":
        judge = LMIJudge(system)
        out = [judge(r) for r in rs]
    elif kind == "threads, per-thread engines":
        judge = LMIJudge(system)
        with ThreadPoolExecutor(threads) as ex:
            out = list(ex.map(judge, rs))
    elif kind == "threads, one engine + lock":
        judge = _locked_judge(system)
        with ThreadPoolExecutor(threads) as ex:
            out = list(ex.map(judge, rs))
    else:
        judge = LMIJudge(system)
        with ProcessPoolExecutor(threads) as ex:
            out = list(ex.map(judge, rs, chunksize=max(1, len(rs) // (8 * threads))))
    return time.perf_counter() - t0, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=2000)
    ap.add_argument("--threads", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    system = read_system_file(example_path("example_4_1")).system
    rs = np.linspace(0.01, 2.6, args.points)
    kinds = ["serial", "threads, per-thread engines", "threads, one engine + lock",
             "process pool"]
    times = {k: [] for k in kinds}
    ref = None
    with single_threaded_blas():
        for rep in range(args.repeat):
            for k in kinds[rep % len(kinds):] + kinds[:rep % len(kinds)]:  # rotate the order
                wall, out = _run(k, system, rs, args.threads)
                ref = out if ref is None else ref
                same = [a == b or (a[1] != a[1] and b[1] != b[1] and a[0] == b[0])
                        for a, b in zip(out, ref)]
                if not all(same):
                    raise SystemExit(f"{k}: {len(same) - sum(same)} answers differ from serial")
                times[k].append(wall)
    print(f"{args.points} LMI verdicts of Example 4.1, {args.threads} workers, "
          f"median of {args.repeat} (all equal to the serial answers bit for bit)")
    print(f"{'':32s} {'wall s':>8s} {'ms/verdict':>11s}")
    for k in kinds:
        med = statistics.median(times[k])
        print(f"{k:32s} {med:8.2f} {1e3 * med / args.points:11.3f}")


if __name__ == "__main__":
    main()
