"""The solve layer: one builder, three back ends, and the certificate check."""

import numpy as np
import pytest

from krasovskii._interface.files import example_path, read_system_file
from krasovskii._lmi.analysis import stability_program
from krasovskii._lmi.blocks import CVXPY, NUMPY
from krasovskii._lmi.data import window_data
from krasovskii._lmi.dissipative import dissipativity_program, slack_program, theorem1_program
from krasovskii._lmi.robust import (robust_analysis_program, robust_slack_program,
                                   theorem2_program, uncertainty_H_rows)
from krasovskii._lmi.solve import Solver, SolverStatus, check_certificate
from krasovskii._lmi.solve.clarabel_direct import DirectClarabel
from krasovskii._model.supply import SupplyRate


def programs():
    f41 = read_system_file(example_path("example_4_1"))
    f421 = read_system_file(example_path("example_4_2_1"))
    f422 = read_system_file(example_path("example_4_2_2"))
    s, unc, l2 = f421.system, f422.uncertainty, SupplyRate.l2_gain()
    K = np.array([[1.7839, -6.3792]])
    wd41 = window_data(f41.system, 0.13).as_dict()
    wd = window_data(s, 1.0)
    H = uncertainty_H_rows(tuple(unc.ordered()), wd.T, 2)
    base = wd.as_dict()
    tun = {"eta1": 1.0, "eta2": 0.3, "eps": np.array([0.1, -0.2, 0.05])}
    fixed = {"X": np.eye(2), "V": K}
    return {
        "stability": (stability_program(f41.system), wd41),
        "dissipativity": (dissipativity_program(s.closed_loop(K), l2), base),
        "sector": (dissipativity_program(s.closed_loop(K), SupplyRate.sector(-1, 1)), base),
        "theorem1": (theorem1_program(s, l2), {**base, **tun}),
        "theorem1 N": (theorem1_program(s, l2), {**base, "N1": np.ones((2, 2)),
                                                  "N2": np.eye(2), "N3": np.ones((2, 6))}),
        "theorem2": (theorem2_program(s, l2, unc), {**base, **tun, "unc_H": H}),
        "robust analysis": (robust_analysis_program(s, l2, unc, K), {**base, "unc_H": H}),
        "slack": (slack_program(s, l2), {**base, **fixed}),
        "robust slack": (robust_slack_program(s, l2, unc), {**base, **fixed, "unc_H": H}),
    }


@pytest.fixture(scope="module")
def progs():
    return programs()


@pytest.mark.parametrize("name", [
    "stability", "dissipativity", "sector", "theorem1", "theorem1 N", "theorem2",
    "robust analysis", "slack", "robust slack"])
def test_batch_coefficients_equal_the_numpy_builder(progs, name):
    prog, data = progs[name]
    eng = DirectClarabel(prog)
    eng.build(data, 1e-6)
    rng = np.random.default_rng(7)
    x = rng.standard_normal(eng.nx)
    vals = eng.unpack(x)
    dd = {**prog.constant_data, **data}
    for blk, B0, Bk in eng.last_coeffs:
        direct = np.asarray(blk.builder(vals, dd, NUMPY), float)
        k = B0.shape[0]
        affine = B0 + (x[:eng.nvar] @ Bk.reshape(eng.nvar, k * k)).reshape(k, k)
        np.testing.assert_allclose(affine, direct, rtol=1e-12, atol=1e-12 * max(1, np.abs(direct).max()))
        # every block is symmetric by construction (cvxpy #674: never rely on '>>' to symmetrise)
        np.testing.assert_allclose(direct, direct.T, atol=1e-12 * max(1, np.abs(direct).max()))


def test_cvxpy_expression_equals_numpy_builder(progs):
    import cvxpy as cp
    prog, data = progs["theorem1"]
    rng = np.random.default_rng(3)
    cvars = {}
    vals = {}
    for v in prog.variables:
        var = cp.Variable(v.shape, symmetric=v.symmetric) if v.symmetric else cp.Variable(v.shape)
        val = rng.standard_normal(v.shape)
        if v.symmetric:
            val = val + val.T
        var.value = val
        cvars[v.name], vals[v.name] = var, val
    dd = {**prog.constant_data, **data}
    for blk in prog.blocks:
        np.testing.assert_allclose(blk.builder(cvars, dd, CVXPY).value,
                                   blk.builder(vals, dd, NUMPY), atol=1e-10)


def test_certificate_rejects_a_perturbed_solution(progs):
    prog, data = progs["dissipativity"]
    sol = Solver(prog).solve(data)
    assert sol.status == SolverStatus.SOLVED and sol.certified
    bad = {k: v.copy() for k, v in sol.values.items()}
    bad["gamma"] = bad["gamma"] * 0.9  # below the optimum: the LMI cannot hold
    checks = check_certificate(prog, bad, data)
    assert not all(c.holds for c in checks)


def test_engines_agree_on_theorem1(progs):
    prog, data = progs["theorem1"]
    a = Solver(prog, engine="direct").solve(data)
    b = Solver(prog, engine="cvxpy").solve(data)
    assert a.certified and b.certified
    assert a.values["gamma"][0, 0] == pytest.approx(b.values["gamma"][0, 0], rel=1e-4)


def test_persistent_solver_gives_the_same_answer_as_a_fresh_one(progs):
    prog, _ = progs["stability"]
    f41 = read_system_file(example_path("example_4_1")).system
    persistent = Solver(prog)
    for r in (0.13, 0.3, 0.65, 0.13):
        d = window_data(f41, r).as_dict()
        t1 = persistent.solve(d).margin
        t2 = Solver(prog).solve(d).margin
        assert t1 == pytest.approx(t2, abs=1e-8)


def test_unknown_solver_and_option_are_clear_errors(progs):
    from krasovskii._errors import ValidationError
    prog, data = progs["stability"]
    with pytest.raises(ValidationError, match=r"^solver 'NOPE': not installed \(cvxpy knows no "
                                              r"such solver\); installed solvers with the PSD cone"):
        Solver(prog, solver="nope")
    with pytest.raises(ValidationError, match="not a Clarabel setting"):
        Solver(prog, options={"no_such_setting": 1}).solve(data)
    with pytest.raises(ValidationError, match="engine"):
        Solver(prog, engine="fast")


def test_tables_are_used_only_for_bilinear_blocks():
    from krasovskii._lmi.program import Block, LMIProgram, Var
    # r enters squared: not bilinear in the data -> the engine must notice and evaluate
    # the builder directly, with the same answers as fresh solves
    prog = LMIProgram(
        name="toy", variables=(Var("P", (1, 1), True),),
        blocks=(Block("P", lambda v, d, xp: v["P"], +1, True, static=True),
                Block("decay", lambda v, d, xp: (d["r"] ** 2 - 1.0) * v["P"], -1, True)),
        objective="margin", normalization=lambda v, d, xp: xp.trace(v["P"]),
        parameters=("r",))
    persistent = Solver(prog, reuse=True)
    for r in (0.5, 0.9, 1.5, 0.7, 2.0):
        t1 = persistent.solve({"r": r}).margin
        t2 = Solver(prog).solve({"r": r}).margin
        assert t1 == pytest.approx(t2, abs=1e-8)
        assert (t1 > 1e-7) == (r < 1.0)
    assert persistent._impl._tables[1] == "direct"


def test_tables_are_skipped_when_making_them_costs_more_than_they_save(ex41_system,
                                                                       monkeypatch):
    """A bilinear block is tabulated (one builder evaluation per data parameter) only when
    (parameters + 1) x NDV^2 is within TABLE_MAX_WORK: n = 8, rho = 3 spent 4.8 s on the
    table of the trace normalisation for a 1.5 s solve.  Both paths give the same answer."""
    from krasovskii._lmi.solve.clarabel_direct import DirectClarabel
    from krasovskii._tasks.stability import StabilityTest
    tab = StabilityTest(ex41_system)
    a = tab(0.13)
    assert not any(isinstance(v, str) for v in tab.solver._impl._tables.values())
    monkeypatch.setattr(DirectClarabel, "TABLE_MAX_WORK", 1000)  # Ex 4.1: 29 x 12^2 > 1000
    direct = StabilityTest(ex41_system)
    b = direct(0.13)
    assert all(v == "direct" for v in direct.solver._impl._tables.values())
    assert a.feasible and b.feasible and abs(a.margin - b.margin) < 1e-9
