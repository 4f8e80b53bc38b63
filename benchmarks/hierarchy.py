"""Benchmark: the Legendre hierarchy of the LMIs (issue 8), run by hand.

    python benchmarks/hierarchy.py             # the table, the re-solve ratio, the sweep
    python benchmarks/hierarchy.py --scaling   # also time and memory against NDV

1. Our Table 2: the classic benchmark of Gu, Kharitonov & Chen (exact margin 6.1725814),
   degree, decision variables, certified margin, gap to the exact margin, ms per solve.
2. A degree-4 re-solve inside a sweep (compiled program, data updated per r) against the
   same LMIs as a cvxpy problem with Parameters compiled once (``engine="cvxpy"``), median
   CPU time of interleaved solves, and the whole degree-4 sweep of the issue.
3. ``--scaling``: stability LMIs of random systems (n, rho, degree): wall time and peak
   Python memory (tracemalloc: numpy data, not the solver's own allocations) against the
   number of decision variables, with the fitted exponents time ~ NDV^a.
"""

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402

import numpy as np  # noqa: E402

from krasovskii import (DelaySystem, KernelBasis, LMIJudge, StabilityTest, example_path,
                        margin_hierarchy, paper, read_system_file, stability_intervals)  # noqa: E402


def table(system):
    exact = paper.exact_margin_gkc()
    rows = margin_hierarchy(system, range(7), lo=1.0, hi=7.0, tol=1e-7)
    print(f"{'degree':>6} {'NDV':>5} {'certified margin':>17} {'gap to exact':>13} {'ms/solve':>9}")
    print("-" * 56)
    for r in rows:
        print(f"{r.degree:6d} {r.decision_variables:5d} {r.margin:17.7f} {exact - r.margin:13.1e} "
              f"{r.ms_per_solve:9.1f}")
    print(f"exact margin {exact:.7f}\n")


def ratio(system, degree=4, count=25):
    tests = {e: StabilityTest(system, degree=degree, engine=e) for e in ("direct", "cvxpy")}
    for t in tests.values():  # compile, and one data update
        t(3.0)
        t(3.01)
    cpu = {e: [] for e in tests}
    for k in range(count):  # interleaved, so that machine load hits both alike
        for e, t in tests.items():
            c0 = time.process_time()
            t(3.0 + 1e-3 * k)
            cpu[e].append(time.process_time() - c0)
    d, c = (1e3 * statistics.median(cpu[e]) for e in ("direct", "cvxpy"))
    print(f"degree-{degree} re-solve (median CPU): ours {d:.1f} ms, cvxpy with Parameters "
          f"compiled once {c:.1f} ms, ratio {d / c:.2f}")
    return c


def sweep(system, cvxpy_ms=None):
    judge = LMIJudge(system, degree=4, reuse=True)  # as the serial command-line sweep
    t0, c0 = time.perf_counter(), time.process_time()
    res = stability_intervals(judge, 0.1, 7.0, tol=1e-6)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    end = res.intervals[-1][1]
    print(f"sweep --from 0.1 --to 7 --degree 4 --tol 1e-6: {res.intervals}, right end "
          f"{end:.7f} (exact - end = {paper.exact_margin_gkc() - end:.1e}), "
          f"{res.evaluations} evaluations ({res.evaluations - judge.reused} SDP solves, "
          f"{judge.reused} certificates re-checked at the next delay), {wall:.1f} s wall, "
          f"{cpu:.1f} s CPU = {1e3 * cpu / res.evaluations:.1f} ms CPU per evaluation")
    if cvxpy_ms:
        print(f"a degree-4 evaluation inside the sweep against the cvxpy re-solve: ratio "
              f"{1e3 * cpu / res.evaluations / cvxpy_ms:.2f}")
    print()


def scaling():
    rng = np.random.default_rng(0)
    rows = []
    for n, rho, d in ((2, 1, 2), (2, 3, 4), (3, 3, 3), (4, 3, 3), (4, 3, 5), (5, 3, 4), (6, 3, 4)):
        exprs = ["1", "sin(2*tau)", "cos(2*tau)"][:rho]
        A1 = -3.0 * np.eye(n) + 0.3 * rng.standard_normal((n, n))
        s = DelaySystem(A1=A1, A2=0.3 * rng.standard_normal((n, n)),
                        A3=0.1 * rng.standard_normal((n, n * rho)),
                        basis=KernelBasis.from_expressions(exprs))
        tracemalloc.start()
        t = StabilityTest(s, degree=d)
        t(0.5)
        walls = []
        for k in range(3):
            t0 = time.perf_counter()
            t(0.5 + 0.01 * k)
            walls.append(time.perf_counter() - t0)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        rows.append((n, rho, d, t.decision_variables, statistics.median(walls), peak))
    print(f"{'n':>3} {'rho':>4} {'deg':>4} {'NDV':>6} {'s/solve':>9} {'peak MB':>8}")
    for r in rows:
        print(f"{r[0]:3d} {r[1]:4d} {r[2]:4d} {r[3]:6d} {r[4]:9.3f} {r[5] / 1e6:8.1f}")
    x = np.log([r[3] for r in rows])
    for label, col in (("time", 4), ("memory", 5)):
        a = np.polyfit(x, np.log([r[col] for r in rows]), 1)[0]
        print(f"fitted exponent: {label} ~ NDV^{a:.2f}")


def main():
    s = read_system_file(example_path(paper.CLASSIC_GKC["file"])).system
    table(s)
    c = ratio(s)
    sweep(s, c)
    if "--scaling" in sys.argv:
        scaling()


if __name__ == "__main__":
    main()
