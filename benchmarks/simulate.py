"""Benchmark: simulate the closed loop of Example 4.2.1 (K = [1.7839, -6.3792], r = 1,
history [1, -1]) to T = 30 at several tolerances.

For each tolerance it prints the best wall time of a few runs, the work (segments, steps,
right-hand-side evaluations) and the error against a reference at rtol = 1e-13:
max_t ||x(t) - x_ref(t)|| / max_t ||x_ref(t)|| on a grid of 3001 points.

    /work/venv/bin/python benchmarks/simulate.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from krasovskii import IntegratorOptions, example_path, read_system_file, simulate

K = [[1.7839, -6.3792]]
R, T = 1.0, 30.0
TOLERANCES = [(1e-6, 1e-9), (1e-8, 1e-10), (1e-10, 1e-12), (1e-12, 1e-14)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per tolerance (best is kept)")
    args = ap.parse_args(argv)
    system = read_system_file(example_path("example_4_2_1")).system
    grid = np.linspace(0.0, T, 3001)
    simulate(system, R, 2.0, K=K, history=[1.0, -1.0])  # warm-up (imports, caches)
    ref = simulate(system, R, T, K=K, history=[1.0, -1.0], t_eval=grid,
                   integrator=IntegratorOptions(rtol=1e-13, atol=1e-15))
    scale = np.max(np.linalg.norm(ref.x, axis=1))
    print(f"Example 4.2.1 closed loop, r = {R:g}, T = {T:g}, history [1, -1]; "
          f"reference rtol = 1e-13 ({ref.stats['steps']} steps)")
    print(f"{'rtol':>8} {'atol':>8} {'time [s]':>9} {'segments':>8} {'steps':>6} "
          f"{'nfev':>7} {'rel. error':>11}")
    for rtol, atol in TOLERANCES:
        best = np.inf
        for _ in range(max(1, args.repeat)):
            t0 = time.perf_counter()
            res = simulate(system, R, T, K=K, history=[1.0, -1.0], t_eval=grid,
                           integrator=IntegratorOptions(rtol=rtol, atol=atol))
            best = min(best, time.perf_counter() - t0)
        err = np.max(np.linalg.norm(res.x - ref.x, axis=1)) / scale
        st = res.stats
        print(f"{rtol:8.0e} {atol:8.0e} {best:9.3f} {st['segments']:8d} {st['steps']:6d} "
              f"{st['nfev']:7d} {err:11.2e}")
    print("accuracy target 1e-8 relative: met by every row whose error is below 1e-8")


if __name__ == "__main__":
    main()
