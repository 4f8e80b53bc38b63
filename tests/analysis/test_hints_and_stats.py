"""Hints computed in the library and carried in the result (the CLI only renders them), and
the solver facts of an LMI answer in one :class:`krasovskii.SolverStats` (issue 16, "one
result family")."""

from __future__ import annotations

import dataclasses
import inspect
import json
import math

import pytest

import krasovskii as kr
from krasovskii import example_path, read_system_file
from krasovskii._interface.cli import main
from krasovskii._tasks.stability import analyze_stability
from krasovskii._tasks.sweep import make_judge, stability_intervals

#: the delay margin of the classic benchmark, independently of the code: its
#: characteristic equation factors, s + 0.9 + exp(-s r) = 0 has the roots +-i w,
#: w = sqrt(1 - 0.81), at r* = arccos(-0.9) / w (Gu, Kharitonov & Chen 2003: 6.1725814)
CLASSIC_MARGIN = math.acos(-0.9) / math.sqrt(1 - 0.81)
#: the closed loop of Example 4.2.1 with the paper's gain (stable at r = 1.1 by its roots,
#: the LMIs (49)+(52) infeasible there: see tests/test_cli_usability.py)
K_PAPER = "[[1.7839, -6.3792]]"


def _classic():
    return read_system_file(example_path("classic_gkc")).system


def _cli(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    assert code == 0, err
    return out


def test_the_reference_margin():
    assert CLASSIC_MARGIN == pytest.approx(6.1725814, abs=1e-7)


def test_sufficient_only_hint_in_the_result_where_the_roots_say_stable():
    # r = 5.0 < r* = 6.1726 (stable, closed form) but above 4.4712, where degree 0 stops
    r = 5.0
    assert r < CLASSIC_MARGIN
    res = analyze_stability(_classic(), r)
    assert not res.feasible and res.status != kr.Status.CERTIFIED
    assert res.spectral_abscissa < 0
    assert len(res.hints) == 1
    (hint,) = res.hints
    assert "sufficient only" in hint and "r = 5 " in hint and "--degree" in hint
    assert res.to_dict()["hint"] == hint
    # not part of the table: the CLI renders it, once
    assert "sufficient only" not in str(res)


def test_no_hint_where_the_lmis_certify():
    # Example 4.1 at r = 0.13, inside the paper's window (0.103908, 0.157891)
    res = analyze_stability(read_system_file(example_path("example_4_1")).system, 0.13)
    assert res.status == kr.Status.CERTIFIED
    assert res.hints == () and "hint" not in res.to_dict()


def test_no_hint_where_the_roots_say_unstable_too():
    r = 7.0  # beyond r* = 6.1726: unstable, the LMIs rightly fail
    assert r > CLASSIC_MARGIN
    res = analyze_stability(_classic(), r)
    assert not res.feasible and res.spectral_abscissa > 0
    assert res.hints == () and "hint" not in res.to_dict()


def test_the_cli_renders_the_hint_once(capsys):
    f = example_path("classic_gkc")
    out = _cli(capsys, "stability", f, "--delay", "5.0")
    assert out.count("sufficient only") == 1
    lines = out.rstrip("\n").splitlines()
    assert lines[-1].startswith("note: the characteristic roots say stable at r = 5 ")
    d = json.loads(_cli(capsys, "stability", f, "--delay", "5.0", "--json"))
    res = analyze_stability(_classic(), 5.0)
    assert d["hint"] == res.hints[0]
    assert list(d)[-1] == "hint"  # where the CLI has always put it
    out = _cli(capsys, "stability", example_path("example_4_1"), "--delay", "0.13")
    assert "note: the characteristic" not in out and "sufficient only" not in out


def test_the_sweep_hint_is_the_library_s_and_costs_no_root_computation(monkeypatch, capsys):
    from krasovskii._judges import spectrum
    sf = read_system_file(example_path("example_4_2_1"))
    K = json.loads(K_PAPER)
    import numpy as np
    closed = sf.system.closed_loop(np.array(K))
    calls = []
    real = spectrum.spectral_abscissa
    monkeypatch.setattr(spectrum, "spectral_abscissa",
                        lambda *a, **k: calls.append(a[1]) or real(*a, **k))
    res = stability_intervals(make_judge(closed, "lmi"), 1.0, 1.2, grid=11, tol=1e-3)
    failed = [float(r) for r, v in zip(res.grid, res.verdicts) if not v]
    # the hint reads the crossing sweep's counted pieces: no root computation of its own
    assert failed and calls == []
    stable = res.to_dict()["spectral_intervals"]
    inside = [r for r in failed if any(lo <= r <= hi for lo, hi in stable)]
    assert inside  # and each such delay is stable by a root computation of its own:
    assert all(real(closed, r) < 0 for r in inside)
    assert len(res.hints) == 1 and "sufficient only" in res.hints[0]
    assert res.to_dict()["hint"] == res.hints[0]
    monkeypatch.undo()
    out = _cli(capsys, "sweep", "example_4_2_1", "--gain", K_PAPER, "--from", "1.0", "--to",
               "1.2", "--grid", "11", "--tol", "1e-3", "--no-progress")
    assert out.count("sufficient only") == 1 and ("note: " + res.hints[0]) in out
    # the spectral judge gives none
    spec = stability_intervals(make_judge(closed, "spectral"), 1.0, 1.2, tol=1e-3)
    assert spec.hints == () and "hint" not in spec.to_dict()


# ------------------------------------------------------------------ SolverStats
def _agrees(res, stats):
    assert isinstance(stats, kr.SolverStats)
    assert stats.solver == res.solver and stats.engine == res.engine
    assert stats.solve_time_s == res.solve_time_s
    assert stats.decision_variables == res.decision_variables
    d = res.to_dict()
    assert d["solver_stats"] == stats.to_dict()
    for key in ("solver", "solve_time_s", "decision_variables"):
        assert d["solver_stats"][key] == d[key]


@pytest.mark.parametrize("r", [0.13, 0.3])
def test_stability_stats_agree_with_the_flat_fields(r):
    res = analyze_stability(read_system_file(example_path("example_4_1")).system, r)
    st = res.stats
    _agrees(res, st)
    assert st.margin_tol == res.margin_tol
    assert res.to_dict()["engine"] == st.engine
    # Clarabel says "Solved" for the margin program whether or not t* is a margin, and
    # counts its interior-point iterations
    assert st.solver == "CLARABEL" and st.status == "Solved"
    assert isinstance(st.iterations, int) and 0 < st.iterations < 200
    with pytest.raises(dataclasses.FrozenInstanceError):
        st.solver = "SCS"


def test_dissipativity_and_synthesis_carry_stats():
    import numpy as np
    sf = read_system_file(example_path("example_4_2_1"))
    # the closed loop of the paper's gain: a certified L2 bound
    d = kr.analyze_dissipativity(sf.system.closed_loop(np.array(json.loads(K_PAPER))), 1.0)
    _agrees(d, d.stats)
    assert d.status == kr.Status.CERTIFIED and d.stats.margin_tol is None
    assert d.stats.status == "Solved" and f"Clarabel: {d.stats.status}" in d.message
    assert d.stats.iterations > 0
    # the open loop is unstable: the solver's own word says it could not solve it
    u = kr.analyze_dissipativity(sf.system, 1.0)
    _agrees(u, u.stats)
    assert u.status != kr.Status.CERTIFIED and u.stats.status != "Solved"
    assert d.hints == () and "hint" not in d.to_dict()
    s = kr.synthesize(sf.system, 1.0, check=False)
    _agrees(s, s.stats)
    assert s.stats.engine == "direct" and s.stats.status in ("Solved", "AlmostSolved")


def test_solver_stats_is_public_and_documented():
    assert "SolverStats" in kr.__all__
    doc = inspect.getdoc(kr.SolverStats)
    assert "Attributes" in doc and "Examples" in doc
    assert {f.name for f in dataclasses.fields(kr.SolverStats)} == {
        "solver", "engine", "status", "solve_time_s", "iterations", "decision_variables",
        "margin_tol"}


def test_stats_of_the_cvxpy_engine():
    # SCS through cvxpy: cvxpy's own status word and SCS's iteration count
    res = analyze_stability(read_system_file(example_path("example_4_1")).system, 0.13,
                            solver="SCS")
    _agrees(res, res.stats)
    assert res.stats.engine == "cvxpy" and res.stats.status == "optimal"
    assert isinstance(res.stats.iterations, int) and res.stats.iterations > 0
    assert res.stats.margin_tol == res.margin_tol
