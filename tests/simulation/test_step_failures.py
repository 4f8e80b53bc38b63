"""A simulation that cannot go on fails with a clear SolverFailure carrying the partial
result, for one delay and several (trajectory.integrate_step, shared by both)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import krasovskii as kr


@pytest.mark.parametrize("system", [
    kr.DelaySystem(A1=[[800.0]], A2=[[0.1]]),
    kr.DelaySystem(A1=[[800.0]], delays=(kr.DelayTerm(at=0.3, A=[[0.1]]),)),
], ids=["one delay", "several delays"])
def test_an_overflowing_solution_fails_with_its_partial_result(system):
    with pytest.raises(kr.SolverFailure, match=r"integrator failed on \[") as info:
        kr.simulate(system, 0.5, 3.0, history=1.0)
    part = info.value.result
    assert part is not None and 0 < part.t[-1] < 3.0
    # the partial trajectory is the true one, x = e^{800 t} for t <= r (history 1, and the
    # delayed term 0.1 x(t - h) = 0.1 on [0, min(h, r)]): checked at its first output times
    t = np.asarray(part.t)
    early = t <= 0.01
    exact = (1 + 0.1 / 800) * np.exp(800 * t[early]) - 0.1 / 800
    assert np.allclose(np.asarray(part.x)[early, 0], exact, rtol=1e-6)


def test_a_disturbance_that_is_not_finite_is_named():
    s = kr.DelaySystem(A1=[[-1.0]], A2=[[0.1]], B2=[[1.0]])
    with pytest.raises(kr.SolverFailure, match=r"w\(t\) is not finite on this interval"):
        kr.simulate(s, 0.5, 3.0, history=1.0,
                    w=lambda t: np.array([math.nan if t > 1.2 else 0.0]))
