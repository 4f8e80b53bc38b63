"""The problem object and the option objects (issue 16): validated once, at construction,
with one-line errors naming the field; the plain forms (``degree=2``, ``"auto"``,
``solver="SCS"``, ``prove=True``) mean the same as the objects; a system file's problem
carries its exact literals and delay to the tasks."""

from __future__ import annotations

import pickle

import pytest

import krasovskii as kr
from krasovskii._lmi.augmented import MAX_AUTO_DEGREE
from krasovskii._lmi.solve import DEFAULT_SOLVER


def _one_line(exc) -> str:
    text = str(exc)
    assert "\n" not in text
    return text


@pytest.mark.parametrize("build, start", [
    (lambda: kr.SolverOptions(3), "solver: expected a solver name"),
    (lambda: kr.SolverOptions("OSQP"), "solver: OSQP cannot solve these LMIs"),
    (lambda: kr.SolverOptions(engine="fast"), "engine: expected 'auto', 'direct' or 'cvxpy'"),
    (lambda: kr.SolverOptions(margin_tol=float("nan")), "margin_tol: expected"),
    (lambda: kr.SolverOptions(settings=[1]), "solver settings: expected a dict"),
    (lambda: kr.DegreePolicy(-1), "degree: expected a non-negative integer or 'auto'"),
    (lambda: kr.DegreePolicy("high"), "degree: expected"),
    (lambda: kr.DegreePolicy("auto", max_degree="auto"), "max_degree: expected"),
    (lambda: kr.DegreePolicy("auto", time_budget=0), "time_budget: expected"),
    (lambda: kr.ProofOptions("yes"), "prove: expected True or False"),
    (lambda: kr.ProofOptions(True, literals=3), "literals: expected"),
    (lambda: kr.TuningOptions(eta1="a"), "eta1: expected"),
    (lambda: kr.TuningOptions(budget=0), "tune_budget: expected an integer >= 1"),
    (lambda: kr.TuningOptions(multipliers="all"), "multipliers: expected 'block' or 'single'"),
    (lambda: kr.StudyOptions(client="threads"), "client: expected"),
    (lambda: kr.StudyOptions(chunks=(0, 1)), "chunks: expected"),
    (lambda: kr.IntegratorOptions(atol=-1.0), "atol: expected a positive number"),
    (lambda: kr.Problem({"A1": [[1.0]]}), "system: expected a DelaySystem, got dict"),
])
def test_options_refuse_bad_fields_at_construction_in_one_line(build, start):
    with pytest.raises(kr.ValidationError) as info:
        build()
    assert _one_line(info.value).startswith(start), str(info.value)


def test_the_plain_forms_parse_to_the_objects():
    assert kr.SolverOptions.parse(None).name == DEFAULT_SOLVER
    assert kr.SolverOptions.parse("clarabel") == kr.SolverOptions()
    opts = kr.SolverOptions(settings={"max_iter": 50})
    assert kr.SolverOptions.parse(opts) is opts and hash(opts) == hash(
        kr.SolverOptions(settings={"max_iter": 50}))
    assert kr.DegreePolicy.parse(2) == kr.DegreePolicy(2)
    auto = kr.DegreePolicy.parse("AUTO")
    assert auto.auto and auto.max_degree == MAX_AUTO_DEGREE and auto.time_budget is None
    assert kr.DegreePolicy.parse(None).degree == 0
    assert not kr.ProofOptions.parse(False).prove
    lit = {"system": {"A1": [[1]]}}
    assert kr.ProofOptions.parse(True, lit).literals is lit          # the problem's fills in
    mine = kr.ProofOptions(True, {"other": 1})
    assert kr.ProofOptions.parse(mine, lit) is mine                  # the caller's wins
    assert kr.TuningOptions.parse(False).search is False
    assert kr.TuningOptions(eps=[0, 1]).eps == (0.0, 1.0)


def test_a_system_file_problem_carries_the_file():
    f = kr.read_system_file(kr.example_path("example_4_2_2"))
    p = f.problem
    assert isinstance(p, kr.Problem)
    assert p.system is f.system and p.uncertainty is f.uncertainty and p.supply is f.supply
    assert p.literals is f.literals and p.literals is not None and p.delay == f.delay


def test_the_problem_fills_in_the_delay_and_an_explicit_one_wins():
    s = kr.read_system_file(kr.example_path("example_4_1")).system
    with_delay = kr.Problem(s, delay=0.13)
    a = kr.analyze_stability(with_delay, check=False)
    b = kr.analyze_stability(with_delay, 0.3, check=False)
    assert a.r == 0.13 and a.feasible          # the paper: stable window around 0.13
    assert b.r == 0.3 and not b.feasible       # and not at 0.3 (PAPER-NOTES)
    with pytest.raises(kr.ValidationError, match=r"^r: expected a delay r > 0 \(the problem"):
        kr.analyze_stability(kr.Problem(s), check=False)
    with pytest.raises(kr.ValidationError, match=r"^delay: expected a positive number"):
        kr.Problem(s, delay=-1.0)


def test_objects_and_plain_forms_give_the_same_answer(ex41_system):
    plain = kr.analyze_stability(ex41_system, 0.13, solver="CLARABEL", degree=1, check=False)
    objs = kr.analyze_stability(ex41_system, 0.13, solver=kr.SolverOptions(),
                                degree=kr.DegreePolicy(1), check=False)
    assert plain.feasible and objs.feasible and plain.degree == objs.degree == 1
    assert plain.margin == objs.margin         # the same compiled program (one cache key)


def test_the_problem_literals_serve_the_proof():
    f = kr.read_system_file(kr.example_path("example_4_1"))
    res = kr.analyze_stability(f.problem, 0.13, prove=True, check=False)
    assert res.proof.proved
    assert "exact model" in res.proof.message or res.proof.certificate is not None


def test_a_compiled_test_pickles_with_its_options(ex41_system):
    test = kr.StabilityTest(ex41_system, solver=kr.SolverOptions(margin_tol=1e-8))
    again = pickle.loads(pickle.dumps(test))
    assert again.options == test.options and again.margin_tol == 1e-8
    assert again(0.13).feasible == test(0.13).feasible is True


def test_no_public_function_keeps_the_removed_loose_options():
    import inspect
    gone = {"max_degree", "time_budget", "engine", "options", "literals", "margin_tol",
            "tune_budget", "rounds", "eta1", "eta2", "eps", "rtol", "atol", "resync",
            "client", "store", "chunk", "chunks", "scheduler", "dashboard",
            "connect_options", "fields"}
    for name in ("analyze_stability", "analyze_dissipativity", "analyze_robust_dissipativity",
                 "synthesize", "monte_carlo", "stability_chart", "simulate"):
        params = set(inspect.signature(getattr(kr, name)).parameters)
        assert not params & gone, (name, params & gone)
