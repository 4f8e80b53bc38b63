"""The results typed into docs/pages/performance.md are a fresh run's (issue 20).

The page is benchmark tables measured by hand (timings, memory, and the "before" columns
of old commits: measurements, not re-computable).  Its *results* are checked here: the
certified margins of the ring family, split and whole, against a fresh split bisection,
the exact margins against the roots of the Laplacian modes (two-state systems built
here), and the gamma of the tuned designs ("after") against fresh commands.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import krasovskii as kr

PAGE = Path(__file__).resolve().parents[2] / "docs" / "pages" / "performance.md"
BASIS = ["1", "sin(2*tau)", "cos(2*tau)"]
A1, B1 = np.array([[0.0, 1.0], [-1.0, -1.0]]), np.array([[0.0, 0.0], [-0.3, -0.1]])
A2 = np.array([[0.0, 0.0], [-0.6, -0.6]])
C1, C2 = np.array([[0.0, 0.0], [0.1, 0.0]]), np.array([[0.0, 0.0], [0.2, 0.05]])


def laplacian(p):
    if p == 1:
        return np.zeros((1, 1))
    if p == 2:
        return np.array([[1.0, -1.0], [-1.0, 1.0]])
    return 2 * np.eye(p) - np.roll(np.eye(p), 1, 0) - np.roll(np.eye(p), -1, 0)


def ring(p):
    L, I = laplacian(p), np.eye(p)
    A3 = np.hstack([np.kron(L, C1), np.kron(I, C2), np.zeros((2 * p, 2 * p))])
    return kr.DelaySystem(A1=np.kron(I, A1) + np.kron(L, B1), A2=np.kron(I, A2), A3=A3,
                          basis=kr.KernelBasis.from_expressions(BASIS))


def margin_rows():
    """The margin table: n -> (whole, split, exact or None for '> 12')."""
    text = PAGE.read_text(encoding="utf-8")
    text = text[text.index("| n | whole | split |"):]
    text = text[:text.index("\n\n")]
    rows = {}
    for m in re.finditer(r"^\| (\d+) \| ([\d.]+) \| ([\d.]+) \| [^|]+ \| ([^|]+) \|", text, re.M):
        exact = m.group(4).strip()
        rows[int(m.group(1))] = (float(m.group(2)), float(m.group(3)),
                                 None if exact.startswith(">") else float(exact))
    return rows


def test_the_margin_table_is_there():
    assert sorted(margin_rows()) == [2, 4, 6, 8, 10]


@pytest.mark.parametrize("n", [2, 4, 6, 8, 10])
def test_typed_margins_are_a_fresh_runs(n):
    whole, split, exact = margin_rows()[n]
    assert whole == split  # the claim of the page: no price in conservatism
    test = kr.StabilityTest(ring(n // 2), degree=1)
    lo, hi = 0.01, 12.0
    while hi - lo > 1e-4:  # the page's bisection
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if test(mid).feasible else (lo, mid)
    assert abs(lo - split) <= 2e-5
    ends = []
    for lam in sorted(set(np.round(np.linalg.eigvalsh(laplacian(n // 2)), 12))):
        mode = kr.DelaySystem(A1=A1 + lam * B1, A2=A2,
                              A3=np.hstack([lam * C1, C2, np.zeros((2, 2))]),
                              basis=kr.KernelBasis.from_expressions(BASIS))
        sw = kr.stability_intervals(kr.SpectralJudge(mode), 0.01, 12.0, tol=1e-7)
        ends.append(sw.intervals[0][1] if sw.intervals else np.inf)
    if exact is None:
        assert min(ends) > 12.0 - 1e-6
    else:
        assert abs(min(ends) - exact) <= 1e-6
        assert split <= exact  # the LMI certifies below the true margin


def _after_gammas():
    text = PAGE.read_text(encoding="utf-8")
    rows = {}
    for m in re.finditer(r"^\| ([\w. ()]+?) \| \d+ \| (\d+) \| [\d.]+ \| [\d.]+ \| [\d.]+ \| "
                         r"[\d.]+ \| [\d.]+ \| ([\d.]+) \|", text, re.M):
        rows[m.group(1).strip()] = (int(m.group(2)), float(m.group(3)))
    return rows


COMMANDS = {
    "4.2.1": ["synthesize", "example_4_2_1", "--delay", "1", "--tune", "--degree", "auto"],
    "4.2.2 (robust)": ["synthesize", "example_4_2_2", "--delay", "1", "--robust", "--tune",
                       "--degree", "auto"],
    "delayed_input_plant": ["synthesize", "delayed_input_plant", "--tune", "--degree", "auto"],
    "two_delays": ["synthesize", "two_delays", "--tune", "--degree", "auto"],
    "two_segments": ["synthesize", "two_segments", "--tune", "--degree", "auto"],
}


def test_the_search_table_is_there():
    assert sorted(_after_gammas()) == sorted(COMMANDS)


@pytest.mark.parametrize("case", sorted(COMMANDS))
def test_typed_design_gammas_are_a_fresh_runs(case, capsys):
    from krasovskii._interface.cli import main
    solves, gamma = _after_gammas()[case]
    assert main(COMMANDS[case] + ["--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["status"] in ("certified", "proved")
    assert d["gamma"] == pytest.approx(gamma, rel=5e-6, abs=0)
    assert d["solver_calls"] == solves
