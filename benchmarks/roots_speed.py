"""Benchmark: ``spectrum()`` per delay against a bare LAPACK eig of its collocation matrices.

    python benchmarks/roots_speed.py [--delays 10] [--no-startup]
    PYTHONPATH=<another tree>/src python benchmarks/roots_speed.py    # e.g. before a change

Side by side in one run, per case and at ``--delays`` fresh delays next to the case's delay
(nothing cached from one delay to the next, as in a sweep or a one-off ``roots``; the
delays one after the other, then again with validation):

* ``spectrum`` ms: the CPU time of ``spectrum(system, r)`` (six roots, counted);
* ``eig`` ms: ``numpy.linalg.eigvals`` of exactly the collocation matrices that call built
  (recorded during the call, re-solved right after it), the floor of the method;
* their ratio (goal <= 10), and the same with ``validate=True`` (each root proved in ball
  arithmetic on the model's floats).

Medians over the delays; CPU times (``time.process_time``) with one BLAS thread, so that
other load on the machine moves both columns alike.  With ``--startup`` (default on) also
the start-up of ``roots example_4_1 --json`` (validated on the file's exact numbers) against
``stability example_4_1 --json`` as fresh processes, alternated (goal: within 0.35 s).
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

from krasovskii import example_path, read_system_file, spectrum  # noqa: E402


def cases():
    ex41 = read_system_file(example_path("example_4_1")).system
    ex421 = read_system_file(example_path("example_4_2_1")).system
    out = [("example_4_1", ex41, 0.13), ("example_4_1", ex41, 0.3), ("example_4_1", ex41, 1.0),
           ("example_4_1", ex41, 2.6), ("example_4_2_1", ex421, 1.0),
           ("4.2.1 closed loop", ex421.closed_loop([[1.7839, -6.3792]]), 1.0)]
    for name in ("two_delays", "two_segments", "pietools_c"):
        out.append((name, read_system_file(example_path(name)).system, 1.0))
    return out


def recorded(system, r, **kw):
    """(CPU seconds of spectrum(system, r), the result, the collocation matrices it built)."""
    n = system.n
    mats = []
    eigvals = np.linalg.eigvals

    def rec(A):
        A = np.asarray(A)
        if A.ndim == 2 and A.shape[0] >= 21 * n and A.shape[0] % n == 0:
            mats.append(A.copy())
        return eigvals(A)

    np.linalg.eigvals = rec
    try:
        t0 = time.process_time()
        res = spectrum(system, r, **kw)
        dt = time.process_time() - t0
    finally:
        np.linalg.eigvals = eigvals
    return dt, res, mats


def eig_time(mats) -> float:
    t0 = time.process_time()
    for A in mats:
        np.linalg.eigvals(A)
    return time.process_time() - t0


def _startup(repeat: int):
    cmds = {"roots": ["roots", "example_4_1", "--delay", "0.3", "--json"],
            "stability": ["stability", "example_4_1", "--delay", "0.13", "--json"]}
    out = {k: [] for k in cmds}
    for k, c in cmds.items():  # warm the file cache
        subprocess.run([sys.executable, "-m", "krasovskii", *c], check=True, capture_output=True)
    for _ in range(repeat):
        for k, c in cmds.items():
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "krasovskii", *c], check=True,
                           capture_output=True)
            wall = time.perf_counter() - t0
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            out[k].append((wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--delays", type=int, default=10, help="fresh delays per case (default 10)")
    ap.add_argument("--no-startup", action="store_true", help="skip the start-up rows")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(20)
    print(f"{'case':<18}{'r':>5}{'N':>5} {'verdict':<9}{'spectrum':>9}{'eig':>7}{'ratio':>7}"
          f"{'validated':>11}{'eig':>7}{'ratio':>7}   (ms, CPU, medians)")
    worst = worst_v = 0.0
    for name, system, r0 in cases():
        spectrum(system, r0 * (1 - 1e-3))  # imports, per-system caches
        rs = [float(r0 * (1.0 + 1e-7 * (1 + k + args.delays * rng.integers(1, 1000))))
              for k in range(args.delays)]
        rows, rows_v = [], []
        for r in rs:  # one delay after the other, as in a sweep
            t_sp, res, mats = recorded(system, r)
            rows.append((t_sp, eig_time(mats), res))
        for r in rs:
            t_v, _, mats_v = recorded(system, r * (1 + 3e-9), validate=True)
            rows_v.append((t_v, eig_time(mats_v)))
        t_sp, e_sp = (statistics.median(x[i] for x in rows) for i in range(2))
        t_v, e_v = (statistics.median(x[i] for x in rows_v) for i in range(2))
        res = rows[0][2]
        ratio, ratio_v = t_sp / e_sp, t_v / e_v
        worst, worst_v = max(worst, ratio), max(worst_v, ratio_v)
        print(f"{name:<18}{r0:>5g}{res.N:>5} {res.verdict:<9}{1e3 * t_sp:9.2f}{1e3 * e_sp:7.2f}"
              f"{ratio:7.1f}{1e3 * t_v:11.2f}{1e3 * e_v:7.2f}{ratio_v:7.1f}")
    print(f"{'worst ratio':<37}{worst:>7.1f}{'':>18}{worst_v:>7.1f}   (goal: spectrum <= 10)")
    if not args.no_startup:
        st = _startup(5)
        print()
        print(f"{'start-up (5 runs, medians)':<40}{'wall s':>8}{'cpu s':>8}")
        med = {k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v))
               for k, v in st.items()}
        for k, (w, c) in med.items():
            print(f"{k + ' example_4_1 --json':<40}{w:8.3f}{c:8.3f}")
        print(f"{'roots - stability (goal <= 0.35)':<40}{med['roots'][0] - med['stability'][0]:+8.3f}"
              f"{med['roots'][1] - med['stability'][1]:+8.3f}")


if __name__ == "__main__":
    main()
