"""Timings of the characteristic-root and L2-gain computations (run by hand).

    /work/venv/bin/python benchmarks/spectrum.py [--repeat 7] [--single-thread]

Prints, per case, the milliseconds of one spectral-abscissa computation
(``spectral_abscissa``: collocation + Newton) -- "warm" when the quadrature and
differentiation matrices for (basis, r, N) are cached (repeated calls at the same delay, e.g.
re-analysing closed loops under different gains), "sweep" for a fresh delay at every call
(cache misses, as in a stability sweep) -- the milliseconds of a full ``spectrum`` (6
roots) and of ``l2_gain``, with the values found.  Times are the best of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import contextlib
import time
import timeit

import numpy as np

from krasovskii import example_path, l2_gain, read_system_file, spectral_abscissa, spectrum

K_PAPER = [[1.7839, -6.3792]]
REFERENCE = {("4.1", 0.13): -0.02208026, ("4.1", 0.3): 0.52054906,
             ("4.2.1 open", 1.0): 0.7128, ("4.2.1 closed", 1.0): -0.1606}


def best_ms(fn, repeat: int, number: int) -> float:
    return 1e3 * min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def sweep_ms(system, r0: float, repeat: int, k: int = 40) -> float:
    """Mean time per call over k distinct delays near r0 (cold caches), best of repeats."""
    best = np.inf
    for j in range(repeat):
        rs = r0 * (1.0 + 1e-3 * (np.arange(k) + 1 + k * (j + 1)) / k)
        t = time.perf_counter()
        for r in rs:
            spectral_abscissa(system, float(r))
        best = min(best, (time.perf_counter() - t) / k)
    return 1e3 * best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--single-thread", action="store_true",
                    help="limit BLAS to one thread (threadpoolctl) around the timings")
    args = ap.parse_args(argv)

    ex41 = read_system_file(example_path("example_4_1")).system
    ex421 = read_system_file(example_path("example_4_2_1")).system
    cl = ex421.closed_loop(K_PAPER)
    cases = [("4.1", ex41, 0.13), ("4.1", ex41, 0.3), ("4.1", ex41, 1.0), ("4.1", ex41, 2.6),
             ("4.2.1 open", ex421, 1.0), ("4.2.1 closed", cl, 1.0)]

    ctx = contextlib.nullcontext()
    if args.single_thread:
        from krasovskii._threads import single_threaded_blas
        ctx = single_threaded_blas()
    with ctx:
        print(f"{'case':<14}{'r':>6}{'abscissa':>18}{'ref':>13}{'N':>5}"
              f"{'warm ms':>10}{'sweep ms':>10}{'spectrum ms':>13}")
        for name, system, r in cases:
            a = spectral_abscissa(system, r)  # fills the caches
            res = spectrum(system, r)
            warm = best_ms(lambda: spectral_abscissa(system, r), args.repeat, 50)
            sweep = sweep_ms(system, r, args.repeat)
            full = best_ms(lambda: spectrum(system, r), args.repeat, 3)
            ref = REFERENCE.get((name, r))
            print(f"{name:<14}{r:>6g}{a:>18.10f}{'' if ref is None else f'{ref:.8f}':>13}"
                  f"{res.N:>5}{warm:>10.3f}{sweep:>10.3f}{full:>13.2f}")

        print()
        print(f"{'L2 gain':<22}{'r':>6}{'gain':>16}{'peak w':>12}{'status':>8}"
              f"{'evals':>8}{'ms':>9}")
        gcases = [("4.2.1 closed, K paper", cl, 1.0),
                  ("4.2.1 closed, K paper", cl, 0.6),
                  ("4.2.2 K on 4.2.1", ex421.closed_loop([[3.2847, -16.7739]]), 1.0)]
        for name, system, r in gcases:
            res = l2_gain(system, r)
            ms = best_ms(lambda: l2_gain(system, r), max(2, args.repeat // 2), 1)
            print(f"{name:<22}{r:>6g}{res.gain:>16.10f}{res.peak_frequency:>12.4f}"
                  f"{res.status:>8}{res.evaluations:>8}{ms:>9.1f}")


if __name__ == "__main__":
    main()
