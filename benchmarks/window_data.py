"""Benchmark (issue 20): the LMI window data at high degree, python-flint's exponential
against mpmath's, side by side (run by hand).

    python benchmarks/window_data.py [--repeat 6]

At degree >= 4 the orthonormalisation of [m; Legendre] on [-r, 0] needs the Van Loan block
exponential in extended precision (``krasovskii._model.windows.van_loan_mp``).  It is
computed by ``expm_mp`` (python-flint's ``arb_mat.exp``); the "mpmath" column puts
``mpmath.expm`` back in its place for the same call.  Each row: the median wall time of
``window_data`` at fresh delays near 0.3 (Example 4.1, basis 1, sin 12 tau, cos 12 tau),
the two ways alternating so that machine load hits both alike.
"""

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import mpmath  # noqa: E402

import krasovskii as kr  # noqa: E402
import krasovskii._model.windows as windows  # noqa: E402
from krasovskii._lmi.data import window_data  # noqa: E402


def timed(system, r, degree, use_mpmath):
    orig = windows.expm_mp
    if use_mpmath:
        windows.expm_mp = mpmath.expm
    try:
        t0 = time.perf_counter()
        window_data(system, r, degree=degree)
        return time.perf_counter() - t0
    finally:
        windows.expm_mp = orig


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=6)
    args = ap.parse_args()
    system = kr.read_system_file(kr.example_path("example_4_1")).system
    print(f"{'degree':>6} {'flint ms':>9} {'mpmath ms':>10} {'ratio':>6}")
    for d in (4, 5, 6, 8, 10):
        fl, mp = [], []
        for k in range(args.repeat):
            r = 0.3 + 0.0137 * k
            for use in ((False, True) if k % 2 else (True, False)):
                (mp if use else fl).append(timed(system, r + (1e-4 if use else 0.0), d, use))
        f, m = statistics.median(fl), statistics.median(mp)
        print(f"{d:6d} {1e3 * f:9.1f} {1e3 * m:10.1f} {m / f:6.1f}", flush=True)


if __name__ == "__main__":
    main()
