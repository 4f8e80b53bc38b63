"""Benchmark: the Example 4.1 LMI sweep per evaluation against cvxpy, side by side (issue 20).

    python benchmarks/sweep_speed.py [--points 60] [--no-command]
    PYTHONPATH=<another tree>/src python benchmarks/sweep_speed.py    # e.g. before a change

One run, one table, every row measured here:

1. the sweep ``stability_intervals(LMIJudge(..., reuse=True), 0.01, 2.6, tol=1e-5)`` as the
   command runs it (serial, certificate re-use on), the judge's CPU time per evaluation at
   the sweep's own delays (grid and bisection);
2. the same LMI (49) + (52) in cvxpy with Parameters, compiled once
   (``StabilityTest(engine="cvxpy")``), CPU time per solve at every ``--every``-th delay
   of the sweep; (1) and (2) alternate in ``--rounds`` rounds, each on a fresh copy of
   the system (nothing cached from a round before), so that the load of the machine
   hits both alike; the ratio of (1) to (2) per round, its median, is the figure of
   merit (goal <= 0.4);
3. where (1)'s time goes: the window data, the sampled kernel-growth check (33 matrix
   exponentials, ``window_growth``) that a fresh delay used to pay, Clarabel's own solve;
4. the whole command ``krasovskii sweep example_4_1 --from 0.01 --to 2.6 --judge lmi``
   as a fresh process: wall and CPU (user + sys) seconds (goal: <= 3 s wall on an idle
   machine; the CPU time is the figure that a loaded machine does not inflate).

CPU times (``time.process_time``) with one BLAS thread.  The verdicts and intervals are
printed too: a faster sweep must find the same ones.
"""

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import resource  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from krasovskii import (LMIJudge, StabilityTest, example_path, read_system_file,  # noqa: E402
                        stability_intervals)
from krasovskii._lmi.data import window_data  # noqa: E402
from krasovskii._model.windows import window_growth  # noqa: E402

A, B, TOL = 0.01, 2.6, 1e-5


class _Timed:
    """A judge that forwards to ``inner`` and records the CPU time and delay of each call."""

    name = "lmi"

    def __init__(self, inner):
        self.inner = inner
        self.times, self.delays = [], []

    def __call__(self, r):
        t0 = time.process_time()
        out = self.inner(r)
        self.times.append(time.process_time() - t0)
        self.delays.append(float(r))
        return out


def _cpu_ms(f, rs):
    out = []
    for r in rs:
        t0 = time.process_time()
        f(r)
        out.append(1e3 * (time.process_time() - t0))
    return out


def _command():
    """(wall, cpu) seconds of the whole command in a fresh process."""
    cmd = [sys.executable, "-m", "krasovskii", "sweep", "example_4_1", "--from", str(A),
           "--to", str(B), "--judge", "lmi", "--json"]
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=60,
                    help="delays of the sweep for the breakdown rows (default: 60)")
    ap.add_argument("--no-command", action="store_true", help="skip the command rows")
    ap.add_argument("--rounds", type=int, default=3,
                    help="rounds of (sweep, cvxpy) alternated (default: 3)")
    ap.add_argument("--every", type=int, default=1,
                    help="cvxpy at every k-th delay of the sweep (default: 1, all)")
    args = ap.parse_args(argv)
    s = read_system_file(example_path("example_4_1")).system

    # 1. the sweep as the command runs it; 2. cvxpy at the same delays; alternated in
    # rounds, each on a fresh copy of the system (nothing cached from a round before)
    path = example_path("example_4_1")
    per_eval, cvx_ms, sweep_cpu = [], [], []
    for _ in range(args.rounds):
        judge = _Timed(LMIJudge(read_system_file(path).system, reuse=True))
        judge(0.13)  # compiles the program (not counted)
        judge.times.clear()
        judge.delays.clear()
        t0 = time.process_time()
        res = stability_intervals(judge, A, B, tol=TOL)
        sweep_cpu.append(time.process_time() - t0)
        per_eval.append(1e3 * sum(judge.times) / len(judge.times))
        cvx = StabilityTest(read_system_file(path).system, engine="cvxpy")
        cvx(0.13)  # compiled once (not counted)
        cvx_ms.append(statistics.mean(_cpu_ms(cvx, judge.delays[::args.every])))
    ratios = [a / b for a, b in zip(per_eval, cvx_ms)]
    rng = np.random.default_rng(7)
    rs = sorted(rng.choice(judge.delays, size=min(args.points, len(judge.delays)),
                           replace=False))

    # 3. where the time goes
    test = StabilityTest(s, engine="direct")
    test(0.13)
    solver_ms = []
    for r in rs:
        solver_ms.append(1e3 * test(r * (1 + 3e-9)).solve_time_s)
    wd = statistics.mean(_cpu_ms(lambda r: window_data(s, r * (1 + 4e-9)), rs))
    M, m0 = s.basis.M, s.basis.m0
    growth = statistics.mean(_cpu_ms(lambda r: window_growth(M, m0, r), rs))

    med = statistics.median
    rows = [
        (f"sweep [{A:g}, {B:g}] tol {TOL:g}: {len(judge.times)} evaluations, CPU",
         1e3 * med(sweep_cpu), "ms"),
        ("  judge per evaluation (mean over the sweep, CPU)", med(per_eval), "ms"),
        (f"cvxpy Parameters compiled once, per solve (every {args.every}th delay of the "
         f"sweep)", med(cvx_ms), "ms"),
        (f"RATIO sweep per evaluation / cvxpy per solve (median of {args.rounds} rounds; "
         f"goal <= 0.4)", med(ratios), "x"),
        ("  window data at a fresh delay", wd, "ms"),
        ("  sampled kernel-growth check (33 expm) at a fresh delay", growth, "ms"),
        ("  Clarabel's own solve time", statistics.mean(solver_ms), "ms"),
    ]
    if not args.no_command:
        _command()  # warm the file cache
        runs = [_command() for _ in range(3)]
        rows.append(("`krasovskii sweep example_4_1 --judge lmi`, wall (median of 3)",
                     statistics.median(w for w, _ in runs), "s"))
        rows.append(("  the same, CPU user + sys (median of 3)",
                     statistics.median(c for _, c in runs), "s"))
    w = max(len(r[0]) for r in rows)
    print(f"{'Example 4.1 LMI sweep'.ljust(w)}  {'value':>10}")
    print("-" * (w + 14))
    for name, val, unit in rows:
        print(f"{name.ljust(w)}  {val:10.3f} {unit}")
    print()
    print("intervals:", [(round(a, 9), round(b, 9)) for a, b in res.intervals])
    print("evaluations:", res.evaluations, " unknown:", len(res.unknown),
          " stable grid points:", int(np.count_nonzero(res.verdicts)))


if __name__ == "__main__":
    main()
