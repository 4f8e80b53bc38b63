"""Benchmark: stability LMIs of structured systems solved block by block (issue 20), by hand.

    python benchmarks/structure.py            # the scaling table and the margins
    python benchmarks/structure.py --quick    # n <= 6, degrees 0..2

A fixed test family: rings of p identical two-state agents (n = 2p = 2..10), each agent
x_i = (position, velocity) with its own delayed and distributed feedback, coupled to its
two neighbours through the graph Laplacian L (current, delayed and distributed terms):

    A1 = I (x) a1 + L (x) b1,   A2 = I (x) a2,   A3 = [L (x) c1, I (x) c2, 0]  on 1, sin 2tau, cos 2tau.

The eigenvectors of L split it into p decoupled two-state modes: ``structure="auto"``
solves p small programs, ``"full"`` the whole one.  Printed:

1. per (n, degree): decision variables of the whole program and of the largest block,
   wall time of one re-solve at r = 1 (compiled by a solve at r = 0.95, as in a sweep)
   and the peak Python memory of that re-solve (tracemalloc: numpy data, not Clarabel's
   own allocations) each way, and
   the ratio whole / split, measured side by side in one run (the whole program is not
   run when it would exceed NDV_FULL_MAX decision variables: "-");
2. the certified delay margin of every family member at degree 1, by bisection to 1e-4,
   each way (the price in conservatism: none, the feasible sets agree exactly), and the
   exact margin from the roots of the Laplacian modes (two-state systems built by hand,
   each swept by the spectral judge) for comparison;
3. generic dense systems (no structure) for contrast: the split is not found; the cost
   of looking (the commutant) and one re-solve each way.
"""

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import sys  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402

import numpy as np  # noqa: E402

import krasovskii as kr  # noqa: E402

NDV_FULL_MAX = 2600
BASIS = ["1", "sin(2*tau)", "cos(2*tau)"]


A1_AGENT = np.array([[0.0, 1.0], [-1.0, -1.0]])
B1_AGENT = np.array([[0.0, 0.0], [-0.3, -0.1]])
A2_AGENT = np.array([[0.0, 0.0], [-0.6, -0.6]])
C1_AGENT = np.array([[0.0, 0.0], [0.1, 0.0]])
C2_AGENT = np.array([[0.0, 0.0], [0.2, 0.05]])


def laplacian(p: int) -> np.ndarray:
    if p == 1:
        return np.zeros((1, 1))
    if p == 2:
        return np.array([[1.0, -1.0], [-1.0, 1.0]])
    return 2 * np.eye(p) - np.roll(np.eye(p), 1, 0) - np.roll(np.eye(p), -1, 0)


def ring(p: int) -> kr.DelaySystem:
    """The test family: p identical agents on a ring (p = 1: one agent)."""
    L, I = laplacian(p), np.eye(p)
    A3 = np.hstack([np.kron(L, C1_AGENT), np.kron(I, C2_AGENT), np.zeros((2 * p, 2 * p))])
    return kr.DelaySystem(A1=np.kron(I, A1_AGENT) + np.kron(L, B1_AGENT),
                          A2=np.kron(I, A2_AGENT), A3=A3,
                          basis=kr.KernelBasis.from_expressions(BASIS))


def exact_margin(p: int, hi: float = 12.0) -> float:
    """The delay margin of ring(p) from the roots of its Laplacian modes a1 + lam b1, ...
    (two-state systems built by hand: independent of the block split), by the spectral
    sweep of each."""
    ends = []
    for lam in sorted(set(np.round(np.linalg.eigvalsh(laplacian(p)), 12))):
        mode = kr.DelaySystem(A1=A1_AGENT + lam * B1_AGENT, A2=A2_AGENT,
                              A3=np.hstack([lam * C1_AGENT, C2_AGENT, np.zeros((2, 2))]),
                              basis=kr.KernelBasis.from_expressions(BASIS))
        sw = kr.stability_intervals(kr.SpectralJudge(mode), 0.01, hi, tol=1e-7)
        ends.append(sw.intervals[0][1] if sw.intervals else float("nan"))
    return min(ends)


def generic(n: int, seed: int = 0) -> kr.DelaySystem:
    rng = np.random.default_rng(seed)
    return kr.DelaySystem(A1=-3.0 * np.eye(n) + 0.3 * rng.standard_normal((n, n)),
                          A2=0.3 * rng.standard_normal((n, n)),
                          A3=0.1 * rng.standard_normal((n, 3 * n)),
                          basis=kr.KernelBasis.from_expressions(BASIS))


def one_solve(system, degree, structure, r=1.0):
    """A re-solve at r (after a first solve at 0.95 r: compiled, as in a sweep)."""
    test = kr.StabilityTest(system, degree=degree, solver=kr.SolverOptions(structure=structure))
    test(0.95 * r)
    tracemalloc.start()
    t0 = time.perf_counter()
    res = test(r)
    wall = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1] / 1e6
    tracemalloc.stop()
    largest = (test.split.largest_program.decision_variables if test.split is not None
               else test.decision_variables)
    return test, res, wall, peak, largest


def table(ps, degrees):
    print(f"{'n':>3} {'deg':>3} {'NDV whole':>9} {'NDV block':>9} {'blocks':>10} "
          f"{'whole s':>8} {'split s':>8} {'ratio':>7} {'whole MB':>8} {'split MB':>8}  verdicts")
    for p in ps:
        s = ring(p)
        for d in degrees:
            ts, rs, ws, ms, nb = one_solve(s, d, "auto")
            ndv = ts.decision_variables
            if ndv <= NDV_FULL_MAX:
                _, rf, wf, mf, _ = one_solve(s, d, "full")
                whole = f"{wf:8.3f}"
                ratio = f"{wf / ws:7.1f}"
                mem = f"{mf:8.1f}"
                verdicts = f"{rf.status.value} / {rs.status.value}"
            else:
                whole, ratio, mem, verdicts = f"{'-':>8}", f"{'-':>7}", f"{'-':>8}", \
                    f"(not run) / {rs.status.value}"
            blocks = "x".join(map(str, rs.blocks)) if rs.blocks else "1"
            print(f"{s.n:3d} {d:3d} {ndv:9d} {nb:9d} {blocks:>10} {whole} {ws:8.3f} {ratio} "
                  f"{mem} {ms:8.1f}  {verdicts}", flush=True)


def lmi_margin(system, degree, structure, lo=0.01, hi=12.0, tol=1e-4):
    test = kr.StabilityTest(system, degree=degree, solver=kr.SolverOptions(structure=structure))
    if not test(lo).feasible:
        return float("nan"), 0.0
    t0 = time.perf_counter()
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if test(mid).feasible:
            lo = mid
        else:
            hi = mid
    return lo, time.perf_counter() - t0


def margins(ps, degree=1):
    print(f"\ncertified delay margin at degree {degree} (bisection on [0.01, 12] to 1e-4; "
          "the exact one from the roots)")
    print(f"{'n':>3} {'whole':>9} {'split':>9} {'difference':>10} {'exact (roots)':>14} "
          f"{'whole s':>8} {'split s':>8}")
    for p in ps:
        s = ring(p)
        ms, ts = lmi_margin(s, degree, "auto")
        mf, tf = lmi_margin(s, degree, "full") if p <= 5 else (float("nan"), float("nan"))
        exact = exact_margin(p)
        print(f"{s.n:3d} {mf:9.5f} {ms:9.5f} {abs(mf - ms):10.1e} {exact:14.6f} {tf:8.2f} "
              f"{ts:8.2f}", flush=True)


def contrast(ns=(4, 6, 8, 10), degree=2):
    from krasovskii._lmi.structure import find_blocks
    print(f"\ngeneric dense systems (no structure) at degree {degree}: nothing splits, so "
          "auto solves the whole program; the cost of looking")
    print(f"{'n':>3} {'NDV':>6} {'blocks':>7} {'looking ms':>10} {'auto s':>8} {'full s':>8} "
          f"{'auto MB':>8} {'full MB':>8}")
    for n in ns:
        s = generic(n)
        t0 = time.perf_counter()
        sb = find_blocks([s.A1, s.A2] + [s.A3[:, k * n:(k + 1) * n] for k in range(3)])
        look = 1e3 * (time.perf_counter() - t0)
        ta, _, wa, ma, _ = one_solve(s, degree, "auto", r=0.5)
        _, _, wf, mf, _ = one_solve(s, degree, "full", r=0.5)
        print(f"{n:3d} {ta.decision_variables:6d} {'none' if sb is None else len(sb.sizes):>7} "
              f"{look:10.1f} {wa:8.3f} {wf:8.3f} {ma:8.1f} {mf:8.1f}", flush=True)


def main():
    quick = "--quick" in sys.argv
    ps = (1, 2, 3) if quick else (1, 2, 3, 4, 5)
    table(ps, range(3) if quick else range(7))
    margins(ps)
    contrast((4, 6) if quick else (4, 6, 8, 10))


if __name__ == "__main__":
    main()
