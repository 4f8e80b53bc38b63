"""Benchmark: the LMI hierarchy on the shipped two-delay example (issue 17), run by hand.

    python benchmarks/several_delays.py                  # the degree table and the ratio
    python benchmarks/several_delays.py --max-degree 5   # one more row
    python benchmarks/several_delays.py --second-window  # also the window (2.874, 3.132)

1. ``two_delays.toml`` (x1' = x2, x2' = -4 x1 - 0.8 x2(t - r), x3' = x1 - x3 - 1.72 x3(t - r/2),
   two segments of the history): the end of the first stable window certified per Legendre
   degree (bisection to 1e-6, :func:`krasovskii.margin_hierarchy`), its gap to the exact end
   (closed form, :func:`krasovskii.paper.exact_windows_two_delays`), the decision
   variables and the CPU time of one re-solve of the compiled program at r = 0.5 (median).
2. One degree-4 re-solve against the single-delay system of the same n = 3: the same
   matrices with the r/2 term moved onto r (A2 + A_{r/2} at x(t - r), one segment),
   interleaved so that the machine's load hits both alike; the ratio side by side.
3. ``--second-window``: the LMI sweep of the second window (2.874, 3.132) at degrees 3 and
   up (degrees 0-2 certify no delay there), tol 1e-6.

Timings depend on the machine (they are not asserted by the tests; the margins are, in
tests/sweeps/test_several_delays_examples.py).
"""

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from krasovskii import (DelaySystem, LMIJudge, StabilityTest, example_path,  # noqa: E402
                        margin_hierarchy, paper, read_system_file, stability_intervals)

R_SOLVE = 0.5
COUNT = 15


def two_delays():
    return read_system_file(example_path(paper.TWO_DELAYS["file"])).system


def single_delay_counterpart(s):
    """The same matrices with the x(t - r/2) term moved onto x(t - r): one delay, same n."""
    (half,) = s.delays
    return DelaySystem(A1=s.A1, A2=np.asarray(s.A2) + np.asarray(half.A), B1=s.B1, B2=s.B2,
                       C1=s.C1, D1=s.D1)


def _median_cpu_ms(tests, count=COUNT):
    for t in tests.values():  # compile, and one data update
        t(R_SOLVE)
        t(R_SOLVE + 1e-4)
    cpu = {k: [] for k in tests}
    for j in range(count):  # interleaved
        for k, t in tests.items():
            c0 = time.process_time()
            t(R_SOLVE + 1e-4 * j)
            cpu[k].append(time.process_time() - c0)
    return {k: 1e3 * statistics.median(v) for k, v in cpu.items()}


def table(s, degrees):
    exact = paper.exact_windows_two_delays()[0][1]
    print("two_delays: end of the first stable window per degree (bisection in [0.3, 0.7] "
          "to 1e-6)")
    print(f"{'degree':>6} {'NDV':>5} {'LMI margin':>11} {'gap to exact':>13} "
          f"{'one re-solve':>13} {'bisection':>10}")
    print("-" * 64)
    for d in degrees:
        t0 = time.perf_counter()
        (row,) = margin_hierarchy(s, [d], lo=0.3, hi=0.7, tol=1e-6)
        wall = time.perf_counter() - t0
        ms = _median_cpu_ms({d: StabilityTest(s, degree=d)})[d]
        print(f"{d:6d} {row.decision_variables:5d} {row.margin:11.7f} {exact - row.margin:13.1e} "
              f"{ms:10.1f} ms {wall:8.1f} s")
    print(f"exact end {exact:.7f} (closed form)\n")


def ratio(s, degree=4):
    one = single_delay_counterpart(s)
    tests = {"two delays (r, r/2)": StabilityTest(s, degree=degree),
             "one delay (r/2 term on r)": StabilityTest(one, degree=degree)}
    ms = _median_cpu_ms(tests)
    print(f"one degree-{degree} re-solve at r = {R_SOLVE} (median CPU of {COUNT}, interleaved)")
    print(f"{'system':<28} {'n':>2} {'segments':>8} {'NDV':>5} {'ms':>8}")
    print("-" * 56)
    segs = {"two delays (r, r/2)": 2, "one delay (r/2 term on r)": 1}
    for k, t in tests.items():
        print(f"{k:<28} {s.n:2d} {segs[k]:8d} {t.decision_variables:5d} {ms[k]:8.1f}")
    a, b = ms.values()
    print(f"ratio two / one delay: {a / b:.2f} (decision variables "
          f"{list(tests.values())[0].decision_variables / list(tests.values())[1].decision_variables:.2f})\n")


def second_window(s, degrees):
    exact = paper.exact_windows_two_delays()[1]
    print(f"two_delays: the second window, exact ({exact[0]:.7f}, {exact[1]:.7f})")
    for d in degrees:
        t0 = time.perf_counter()
        res = stability_intervals(LMIJudge(s, degree=d), 2.85, 3.15, grid=7, tol=1e-6)
        print(f"  degree {d}: {[(round(a, 7), round(b, 7)) for a, b in res.intervals]}  "
              f"({res.evaluations} evaluations, {time.perf_counter() - t0:.1f} s)")
    print()


def main():
    top = 4
    if "--max-degree" in sys.argv:
        top = int(sys.argv[sys.argv.index("--max-degree") + 1])
    s = two_delays()
    table(s, range(top + 1))
    ratio(s)
    if "--second-window" in sys.argv:
        second_window(s, range(3, top + 1))


if __name__ == "__main__":
    main()
