"""The abscissa bound's bisection skips u(mid) where the bracket's ends settle the step
(issue 20): the same float as the plain bisection that evaluates u at every step
(written out here), on the bundled examples and on random systems with kernels."""

import math

import numpy as np
import pytest

from krasovskii import DelaySystem, example_path, read_system_file
from krasovskii._judges.spectrum.characteristic import CharacteristicProblem
from krasovskii._judges.spectrum.caches import quiet_numpy


def _plain_abscissa(P):
    """alpha* by bisection in asinh with u(mid) evaluated at every step."""
    H = P.H
    u = lambda a: P._bounds(a)[1]  # noqa: E731
    hi = max(P.bound(0.0), 0.0) + 1.0
    if not math.isfinite(hi):
        return math.inf
    lo = -1.0 / H
    while lo > u(lo):
        if lo < -700.0 / H:
            return lo
        lo *= 2.0
    for _ in range(200):
        mid = math.sinh(0.5 * (math.asinh(lo) + math.asinh(hi)))
        if not lo < mid < hi:
            break
        if mid <= u(mid):
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-6 * (1.0 + abs(lo)):
            break
    return hi


def _same(system, r):
    """The two bisections agree; returns how many alphas each evaluated u at."""
    with quiet_numpy():
        P, Q = CharacteristicProblem(system, r), CharacteristicProblem(system, r)
        got, want = P.abscissa_bound(), _plain_abscissa(Q)
    assert np.array(got).tobytes() == np.array(want).tobytes(), (r, got, want)
    return len(P._bounds_memo), len(Q._bounds_memo)


@pytest.mark.parametrize("name", ["example_4_1", "example_4_2_1", "two_delays",
                                  "two_segments", "pietools_c", "classic_gkc"])
def test_examples(name):
    s = read_system_file(example_path(name)).system
    counts = [_same(s, r) for r in (0.05, 0.13, 0.3, 1.0, 1.7, 2.6)]
    assert sum(c[0] for c in counts) < sum(c[1] for c in counts)  # steps were skipped


def test_random_systems_with_kernels():
    rng = np.random.default_rng(20)
    basis = read_system_file(example_path("example_4_1")).system.basis
    rho = basis.rho
    for k in range(40):
        n = int(rng.integers(1, 4))
        A1 = rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-1, 2)
        A2 = rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-1, 2)
        kw = {}
        if k % 2:
            kw = {"A3": rng.normal(size=(n, rho * n)) * 10.0 ** rng.uniform(-1, 1),
                  "basis": basis}
        s = DelaySystem(A1=A1, A2=A2, **kw)
        _same(s, float(rng.uniform(0.05, 3.0)))
