"""Cost of the collocation eigenvalue problem against its order m = n (N + 1).

Run by hand: ``PYTHONPATH=src python benchmarks/spectrum_collocation.py [m ...]``.
Prints wall and CPU seconds of one :meth:`CharacteristicProblem.collocation_eigenvalues` (dense LAPACK
geev, ~25 m^3 flops) for a 2 x 2 system with a discrete delay and a kernel; the sizes
behind the automatic cap (``MAX_MATRIX_SIZE``) and the documented limit
``collocation_size``.
"""

import sys
import time

from krasovskii import DelaySystem, KernelBasis
from krasovskii._judges.spectrum.characteristic import CharacteristicProblem


def main(sizes):
    basis = KernelBasis.from_expressions(["1", "exp(tau)*sin(3*tau)", "exp(tau)*cos(3*tau)"])
    system = DelaySystem(A1=[[0.0, 1.0], [-2.0, -0.3]], A2=[[0.1, 0.0], [0.0, 0.2]],
                         A3=[[0.1, 0, 0.2, 0, 0, 0.1], [0, 0.1, 0, 0.3, 0.1, 0]], basis=basis)
    P = CharacteristicProblem(system, 1.0)
    print(f"{'m = n (N + 1)':>14} {'wall s':>8} {'cpu s':>8}")
    for m in sizes:
        N = m // system.n - 1
        w, c = time.perf_counter(), time.process_time()
        P.collocation_eigenvalues(N)
        print(f"{m:>14} {time.perf_counter() - w:8.2f} {time.process_time() - c:8.2f}",
              flush=True)


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [400, 800, 1600, 2400, 4000])
