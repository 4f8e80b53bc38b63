"""H2 certificates and H2 state feedback (krasovskii._lmi.h2, krasovskii._tasks.h2):
every certified bound is at least the exact norm (closed forms, the exact judge) and
close to it at degree auto; the design's closed loop stays below its certified bound."""

import math

import pytest

import krasovskii as kr
from krasovskii._lmi.h2 import h2_bound_squared

K_PAPER = [[1.7839, -6.3792]]


def closed_form(b, c, r):
    """||G||_2 of x' = -x(t - r) + b w, z = c x (Gumussoy & Michiels)."""
    return abs(b * c) * math.sqrt((1.0 + math.sin(r)) / (2.0 * math.cos(r)))


@pytest.fixture(scope="module")
def scalar():
    return kr.DelaySystem(A1=[[0.0]], A2=[[-1.0]], B2=[[2.0]], C1=[[2.0]])


@pytest.fixture(scope="module")
def plant():
    """Example 4.2.1's plant with D2 = 0 (its own D2 != 0 makes every H2 norm infinite)."""
    s = kr.read_system_file(kr.example_path("example_4_2_1")).system
    return kr.DelaySystem(A1=s.A1, A2=s.A2, A3=s.A3, B1=s.B1, B2=s.B2, C1=s.C1, C2=s.C2,
                          C3=s.C3, D1=s.D1, basis=s.basis)


def test_bound_per_degree_against_the_closed_form(scalar):
    exact = closed_form(2.0, 2.0, 0.5)  # 3.6724 (PIETOOLS)
    bounds = []
    for d in range(0, 5):
        res = kr.analyze_h2(scalar, 0.5, degree=d)
        assert res.certified and res.status == kr.Status.CERTIFIED and res.degree == d
        assert res.h2_bound >= exact  # an upper bound, at every degree
        assert res.h2_norm == pytest.approx(exact, rel=1e-8)  # the judge beside it
        # the bound is trace(B2^T P B2) of the returned P (the x(0)-block)
        assert res.h2_bound == pytest.approx(
            math.sqrt(h2_bound_squared(res.variables["P"], scalar.B2)), rel=1e-10)
        assert all(c.min_eigenvalue > 0 for c in res.checks)
        bounds.append(res.h2_bound)
    # nested feasible sets: the bound does not grow with the degree
    assert all(b2 <= b1 * (1 + 1e-6) for b1, b2 in zip(bounds, bounds[1:]))
    assert bounds[0] / exact - 1 < 0.05 and bounds[-1] / exact - 1 < 2e-4


def test_degree_auto_within_five_percent(scalar):
    exact = closed_form(2.0, 2.0, 0.5)
    res = kr.analyze_h2(scalar, 0.5, degree="auto")
    assert res.certified and exact <= res.h2_bound <= 1.05 * exact
    assert res.h2_bound <= 1.001 * exact  # it stops at the exact norm's 0.1 %
    assert res.degrees_tried[0] == 0 and len(res.degree_history) == len(res.degrees_tried)
    d = res.to_dict()
    assert d["h2_bound"] == res.h2_bound and d["status"] == "certified" and d["why"] == ""
    assert kr.to_json(d)
    assert "certified" in str(res) and res.raise_for_status() is res


def test_kernel_closed_loop_bound_and_exact(plant):
    cl = plant.closed_loop(K_PAPER)
    exact = kr.h2_norm(cl, 1.0).h2_norm
    prev = math.inf
    for d in (0, 1, 2):
        res = kr.analyze_h2(plant, 1.0, degree=d, K=K_PAPER, check=False)  # K: the loop
        assert res.certified and res.h2_norm is None and res.h2_bound >= exact and res.h2_bound <= prev * (1 + 1e-6)
        prev = res.h2_bound
    auto = kr.analyze_h2(cl, 1.0, degree="auto")
    assert auto.certified and exact <= auto.h2_bound <= 1.05 * exact


def test_several_delays_bound():
    s = kr.DelaySystem(A1=[[-1.0]], B2=[[1.0]], C1=[[1.0]],
                       delays=(kr.DelayTerm(at="1", A=[[0.5]]),
                               kr.DelayTerm(at="1.7", A=[[-0.8]]),
                               kr.DelayTerm(at="0.4", C=[[0.2]])))
    exact = kr.h2_norm(s, 1.0)
    res = kr.analyze_h2(s, 1.0, degree="auto")
    assert res.certified and "several delays" in res.equations
    assert exact.h2_norm <= res.h2_bound <= 1.05 * exact.h2_norm
    with pytest.raises(kr.UnsupportedModelError, match="delayed disturbance"):
        kr.analyze_h2(kr.DelaySystem(A1=[[-1.0]], B2=[[1.0]], C1=[[1.0]],
                                     delays=(kr.DelayTerm(at="0.4", B2=[[0.3]]),)), 1.0)


def test_feedthrough_and_instability_are_no_finite_bound(plant):
    s = kr.read_system_file(kr.example_path("example_4_2_1")).system  # D2 != 0
    res = kr.analyze_h2(s, 1.0, K=K_PAPER)
    assert not res.certified and res.status == kr.Status.INFEASIBLE
    assert "D2 != 0" in res.why and res.h2_norm == math.inf and res.decision_variables == 0
    res = kr.analyze_h2(plant, 1.0)  # unstable open loop
    assert not res.certified and res.h2_bound is None and res.status == kr.Status.INFEASIBLE
    assert "unstable" in res.why and math.isnan(res.h2_norm)
    with pytest.raises(kr.ResultError):
        res.raise_for_status()
    with pytest.raises(kr.DimensionError, match="B2"):
        kr.analyze_h2(kr.DelaySystem(A1=[[0.0]], A2=[[-1.0]], C1=[[1.0]]), 0.5)


def test_h2_design_is_below_its_certified_bound(plant):
    res = kr.synthesize_h2(plant, 1.0, degree=2)
    assert res.certified and res.status == kr.Status.CERTIFIED and res.K.shape == (1, 2)
    # the judges, recomputed here: roots and the exact norm of the closed loop
    cl = plant.closed_loop(res.K)
    exact = kr.h2_norm(cl, 1.0)
    assert exact.stable and exact.abscissa < 0
    assert exact.h2_norm <= res.h2_bound and res.closed_loop_h2_norm == exact.h2_norm
    assert res.h2_bound <= res.h2_bound_design * (1 + 1e-9)  # the re-analysis is tighter
    # the bound of the returned K re-analysed on its own
    again = kr.analyze_h2(plant, 1.0, degree=2, K=res.K)
    assert again.certified and again.h2_bound == pytest.approx(res.h2_bound, rel=1e-3)
    # an H2 design beats the paper's L2 design on H2 (0.1413 with K = [1.7839, -6.3792])
    paper = kr.h2_norm(plant.closed_loop(K_PAPER), 1.0).h2_norm
    assert exact.h2_norm < 0.7 * paper
    d = res.to_dict()
    assert {"K", "h2_bound", "closed_loop_h2_norm", "certified", "status", "why"} <= set(d)
    assert kr.to_json(d)


def test_h2_design_with_tuning_at_degree_0(plant):
    plain = kr.synthesize_h2(plant, 1.0)
    tuned = kr.synthesize_h2(plant, 1.0, tune=True)
    for res in (plain, tuned):
        assert res.certified and res.closed_loop_h2_norm <= res.h2_bound
    assert tuned.h2_bound <= plain.h2_bound * (1 + 1e-9)  # the start is a candidate
    assert tuned.tuning["scalar_search_solves"] >= 3


def test_h2_design_refusals(plant):
    s = kr.read_system_file(kr.example_path("example_4_2_1")).system
    with pytest.raises(kr.ValidationError, match="D2"):
        kr.synthesize_h2(s, 1.0)
    f = kr.read_system_file(kr.example_path("two_delays"))
    with pytest.raises(kr.UnsupportedModelError, match="H2 synthesis"):
        kr.synthesize_h2(f.system, 0.5)
    with pytest.raises(kr.DimensionError, match="B1"):
        kr.synthesize_h2(kr.DelaySystem(A1=[[0.0]], A2=[[-1.0]], B2=[[2.0]], C1=[[2.0]]), 0.5)


def test_cli_synthesize_h2_save_and_judge(tmp_path, capsys):
    import json

    from krasovskii._interface.cli import main
    path = tmp_path / "k.json"
    code = main(["synthesize", "example_4_2_1_h2", "--h2", "--degree", "1", "--save",
                 str(path), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    d = json.loads(out)
    assert d["certified"] is True and d["closed_loop_h2_norm"] <= d["h2_bound"]
    saved = json.loads(path.read_text())
    assert saved["K"] == d["K"] and saved["gamma"] is None and saved["h2_bound"] == d["h2_bound"]
    code = main(["h2norm", "example_4_2_1_h2", "--gain-file", str(path), "--lmi", "--degree",
                 "1", "--json"])
    out, err = capsys.readouterr()
    e = json.loads(out)
    assert code == 0 and e["h2_norm"] == pytest.approx(d["closed_loop_h2_norm"], rel=1e-9)
    assert e["h2_norm"] <= e["h2_bound"] == pytest.approx(d["h2_bound"], rel=1e-3)
    for bad in (["--robust"], ["--prove"]):
        code = main(["synthesize", "example_4_2_1_h2", "--h2"] + bad)
        out, err = capsys.readouterr()
        assert code == 2 and f"{bad[0]}: not available with --h2" in err
