"""Benchmark: Example 4.1 sweeps, LMI solves and root computations (run by hand).

    python benchmarks/sweep.py

Prints one table; all rows are measured side by side in this run.
"""

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from krasovskii import (LMIJudge, SpectralJudge, StabilityTest, example_path, read_system_file,
                        spectral_abscissa, stability_intervals)  # noqa: E402
from krasovskii._lmi.data import window_data  # noqa: E402


def median_ms(f, rs):
    ts = []
    for r in rs:
        t0 = time.perf_counter()
        f(r)
        ts.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(ts)


def main():
    path = example_path("example_4_1")
    s = read_system_file(path).system
    rs = np.linspace(0.05, 2.5, 60)
    rows = []

    direct = StabilityTest(s, engine="direct")
    direct(0.13)
    solver_ms = []

    def run_direct(r):
        res = direct(r)
        solver_ms.append(res.solve_time_s * 1e3)
    rows.append(("LMI re-solve, direct Clarabel engine (compiled once), incl. window data",
                 median_ms(run_direct, rs), "ms"))
    rows.append(("  Clarabel's own reported solve time", statistics.median(solver_ms), "ms"))
    rows.append(("  window data alone (basis change, Gram, m(-r))",
                 median_ms(lambda r: window_data(s, r), rs), "ms"))
    cvx = StabilityTest(s, engine="cvxpy")
    cvx(0.13)
    cvx_solver = []

    def run_cvx(r):
        cvx_solver.append(cvx(r).solve_time_s * 1e3)
    rows.append(("LMI re-solve, cvxpy Parameters (compiled once)", median_ms(run_cvx, rs[:30]), "ms"))
    rows.append(("LMI rebuild every time, cvxpy", median_ms(
        lambda r: StabilityTest(s, engine="cvxpy")(r), rs[:10]), "ms"))
    rows.append(("LMI rebuild every time, direct engine", median_ms(
        lambda r: StabilityTest(s, engine="direct")(r), rs[:30]), "ms"))
    spectral_abscissa(s, 0.13)
    rows.append(("root computation (spectral abscissa, 1e-10)", median_ms(
        lambda r: spectral_abscissa(s, r), rs), "ms"))

    t0 = time.perf_counter()
    lmi = stability_intervals(LMIJudge(s), 0.01, 2.6, tol=1e-5)
    rows.append((f"full LMI sweep [0.01, 2.6], tol 1e-5 ({lmi.evaluations} solves, "
                 f"{len(lmi.intervals)} intervals)", lmi.wall_time_s, "s"))
    spec = stability_intervals(SpectralJudge(s), 0.01, 2.6, tol=1e-5)
    rows.append((f"full spectral sweep ({spec.evaluations} root computations, "
                 f"{len(spec.intervals)} intervals)", spec.wall_time_s, "s"))
    exe = os.path.join(os.path.dirname(sys.executable), "krasovskii")
    for judge in ("lmi", "spectral"):
        t0 = time.perf_counter()
        subprocess.run([exe, "sweep", str(path), "--from", "0.01", "--to", "2.6", "--judge", judge,
                        "--tol", "1e-5", "--json"], check=True, capture_output=True)
        rows.append((f"whole `krasovskii sweep --judge {judge}` command, start-up included",
                     time.perf_counter() - t0, "s"))

    w = max(len(r[0]) for r in rows)
    print(f"{'Example 4.1 benchmark'.ljust(w)}  {'value':>10}")
    print("-" * (w + 14))
    for name, val, unit in rows:
        print(f"{name.ljust(w)}  {val:10.3f} {unit}")


if __name__ == "__main__":
    main()
