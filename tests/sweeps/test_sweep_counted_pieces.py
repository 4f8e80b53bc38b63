"""A piece of the spectral sweep is stable when its root count says so, even where the
list of roots is not complete further left (issue 20, found on ring_of_agents: n = 8)."""

from __future__ import annotations

import numpy as np
import pytest

import krasovskii as kr


def _mode_margin(lam):
    """The first crossing of one Laplacian mode of ring_of_agents (a two-state system built
    by hand from the file's agent matrices; independent of the 8-state sweep)."""
    a1 = np.array([[0.0, 1.0], [-1.0, -1.0]])
    b1 = np.array([[0.0, 0.0], [-0.3, -0.1]])
    a2 = np.array([[0.0, 0.0], [-0.6, -0.6]])
    c1 = np.array([[0.0, 0.0], [0.1, 0.0]])
    c2 = np.array([[0.0, 0.0], [0.2, 0.05]])
    mode = kr.DelaySystem(A1=a1 + lam * b1, A2=a2, A3=np.hstack([lam * c1, c2, np.zeros((2, 2))]),
                          basis=kr.KernelBasis.from_expressions(["1", "sin(2*tau)", "cos(2*tau)"]))
    sw = kr.stability_intervals(kr.SpectralJudge(mode), 0.01, 12.0, tol=1e-7)
    return sw.intervals[0][1] if sw.intervals else np.inf


def test_the_ring_is_stable_up_to_its_first_mode_crossing():
    sf = kr.read_system_file(kr.example_path("ring_of_agents"))
    exact = min(_mode_margin(lam) for lam in (0.0, 2.0, 4.0))
    sw = kr.stability_intervals(kr.SpectralJudge(sf.system), 0.1, 12.0, tol=1e-6)
    assert len(sw.intervals) == 1
    lo, hi = sw.intervals[0]
    assert lo == pytest.approx(0.1) and hi == pytest.approx(exact, abs=1e-5)
    assert hi <= exact + 1e-6  # never past the crossing
