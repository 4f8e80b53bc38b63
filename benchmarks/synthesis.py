"""Benchmark: Theorem 1 / Theorem 2 solves and the tuning search (run by hand).

    python benchmarks/synthesis.py
"""

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import statistics  # noqa: E402
import time  # noqa: E402

from krasovskii import example_path, read_system_file  # noqa: E402
from krasovskii._tasks.synthesis import Designer, synthesize  # noqa: E402


def main():
    f1 = read_system_file(example_path("example_4_2_1"))
    f2 = read_system_file(example_path("example_4_2_2"))
    rows = []
    for label, sf, unc in (("Theorem 1 (Ex 4.2.1)", f1, None), ("Theorem 2 (Ex 4.2.2)", f2, f2.uncertainty)):
        d = Designer(sf.system, 1.0, uncertainty=unc)
        walls, solver = [], []
        for _ in range(5):
            t0 = time.perf_counter()
            sol = d.design()
            walls.append(time.perf_counter() - t0)
            solver.append(sol.solve_time_s)
        g = float(sol.values["gamma"][0, 0])
        rows.append((label, d.design_program.decision_variables,
                     1e3 * statistics.median(walls), 1e3 * statistics.median(solver), g, "-"))
    for label, sf, unc in (("tuned Theorem 1 (Ex 4.2.1)", f1, None), ("tuned Theorem 2 (Ex 4.2.2)", f2, f2.uncertainty)):
        base = synthesize(sf.system, 1.0, uncertainty=unc)
        t0 = time.perf_counter()
        res = synthesize(sf.system, 1.0, uncertainty=unc, tune=True)
        wall = time.perf_counter() - t0
        rows.append((label, res.decision_variables, 1e3 * wall, 1e3 * res.solve_time_s, res.gamma,
                     f"{base.gamma:.5f} -> {res.gamma:.5f} ({res.tuning.get('solves')} SDPs; "
                     f"true gain {res.closed_loop_l2_gain:.5f})"))
    print(f"{'program':28s} {'NDV':>4s} {'wall ms':>10s} {'solver ms':>10s} {'gamma':>9s}  tuning gain")
    print("-" * 110)
    for r in rows:
        print(f"{r[0]:28s} {r[1]:4d} {r[2]:10.1f} {r[3]:10.1f} {r[4]:9.5f}  {r[5]}")


if __name__ == "__main__":
    main()
