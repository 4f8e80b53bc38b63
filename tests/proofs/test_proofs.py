"""Verdicts that are proofs (issue 11): point proofs, gamma proofs, undecided, the exact
model from the file's literals, and the ARB back end against the float one."""

from __future__ import annotations

import json
import threading
from fractions import Fraction

import numpy as np
import pytest

from krasovskii import paper
from krasovskii._interface import cli
from krasovskii._interface.files import example_path, parse_system, read_system_file
from krasovskii._lmi.analysis import stability_program
from krasovskii._lmi.blocks import ARB, NUMPY
from krasovskii._lmi.data import window_data
from krasovskii._proofs import (PROVED_STABLE, PROVED_UNSTABLE, UNDECIDED, exact_system,
                               prove_stability)
from krasovskii._proofs.balls import arb_array, decimal_fraction, ldl_pivots
from krasovskii._tasks.options import ProofOptions
from krasovskii._tasks.stability import analyze_stability

pytestmark = pytest.mark.proofs

VERDICTS = {PROVED_STABLE, PROVED_UNSTABLE, UNDECIDED}
EX41 = str(example_path("example_4_1"))


def run_json(argv, capsys):
    code = cli.main(argv + ["--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


# ----------------------------------------------------------------------------- point proofs
def test_example_4_1_is_proved_stable_at_0_13(capsys):
    d = run_json(["stability", EX41, "--delay", "0.13", "--prove"], capsys)
    assert d["proof_verdict"] == PROVED_STABLE and d["proved"] is True
    proof = d["proof"]
    assert set(proof) >= {"min_pivot_lower_bound", "precision_bits", "time_s"}
    assert proof["min_pivot_lower_bound"] > 0
    assert proof["precision_bits"] >= 128 and proof["time_s"] > 0
    # the pivots of the exact blocks sit where the float eigenvalue check put the margin
    assert proof["min_pivot_lower_bound"] == pytest.approx(d["margin"], rel=1e-2)


def test_example_4_1_is_proved_unstable_at_0_3(capsys):
    d = run_json(["stability", EX41, "--delay", "0.3", "--prove"], capsys)
    assert d["proof_verdict"] == PROVED_UNSTABLE and d["proved"] is False
    root = d["proof"]["unstable_root"]
    # the independent abscissa of PAPER-NOTES, 0.52054906, lies in the proved enclosure
    ref = paper.EXAMPLE_4_1["abscissa"][0.3]
    assert abs(root["center"][0] - ref) <= root["enclosure_radius"] + 5e-9
    assert root["enclosure_radius"] < 1e-12
    assert 0.5205490 < root["real_part_lower_bound"] <= root["real_part_upper_bound"] < 0.5205491


def test_prove_off_adds_no_proof_keys(capsys):
    d = run_json(["stability", EX41, "--delay", "0.13"], capsys)
    assert not {"proved", "proof", "proof_verdict"} & set(d)


def test_a_basis_written_with_pi_is_proved_with_pi_as_a_ball():
    # M of [1, sin(pi tau), cos(pi tau)] holds pi: kept exact (sympy pi), a ball in the
    # proof.  Truth, independently: the kernel 0.1 cos(pi tau) has L1 norm <= 0.05 on
    # [-0.5, 0] < 1 = |s + 1| on Re s >= 0, so no root there (small gain): stable.
    sf = parse_system({"system": {"A1": [[-1.0]]},
                       "kernel": {"basis": ["1", "sin(pi*tau)", "cos(pi*tau)"],
                                  "A3": [[0, 0, 0.1]]}})
    res = analyze_stability(sf.problem, 0.5, prove=True)
    assert res.feasible
    assert res.proof.verdict == PROVED_STABLE and res.proof.proved


def test_a_model_that_cannot_be_made_exact_is_undecided_never_stable():
    # a literal table whose basis is not the model's (sin(pi tau) against the model's
    # sin(3.14159 tau)): no exact model, so no proof; the floats say stable, the proof says
    # undecided (never "proved stable")
    sf = parse_system({"system": {"A1": [[-1.0]]},
                       "kernel": {"basis": ["1", "sin(3.14159*tau)", "cos(3.14159*tau)"],
                                  "A3": [[0, 0, 0.1]]}})
    lit = {"system": {"A1": [[Fraction(-1)]]},
           "kernel": {"basis": ["1", "sin(pi*tau)", "cos(pi*tau)"],
                      "A3": [[0, 0, Fraction(1, 10)]]}}
    res = analyze_stability(sf.system, 0.5, prove=ProofOptions(True, lit))
    assert res.feasible
    assert res.proof.verdict == UNDECIDED and not res.proof.proved
    assert "not exact" in res.proof.message


def test_a_stable_point_the_lmis_miss_is_undecided_with_reasons():
    # x' = -x(t - r) is stable for r < pi/2; the LMIs (49)+(52) with the constant basis
    # stop short of it: at r = 1.5 nothing is proved either way
    from krasovskii._model.system import DelaySystem
    s = DelaySystem(A1=[[0.0]], A2=[[-1.0]])
    res = analyze_stability(s, 1.5, prove=True)
    assert not res.feasible and res.spectral_abscissa < 0
    assert res.proof.verdict == UNDECIDED
    assert "not certified" in res.proof.message and "no validated root in Re s > 0" in \
        res.proof.message
    assert analyze_stability(s, 1.4, prove=True).proof.verdict == PROVED_STABLE
    # the Legendre-augmented functional reaches it: its certificate is proved too
    res = analyze_stability(s, 1.5, prove=True, degree="auto")
    assert res.degree >= 1 and res.proof.verdict == PROVED_STABLE
    assert res.proof.certificate.min_pivot_lower_bound > 0


def test_a_validated_unstable_root_settles_before_any_higher_degree():
    sf = read_system_file(example_path("example_4_1"))
    res = analyze_stability(sf.problem, 0.3, prove=True, degree="auto")
    assert res.proof.verdict == PROVED_UNSTABLE and res.degrees_tried == (0,)


def test_just_outside_a_window_is_proved_unstable():
    sf = read_system_file(example_path("example_4_1"))
    a, b = paper.exact_intervals_4_1(1)[0]
    for r in (a - 1e-4, b + 1e-4):
        res = analyze_stability(sf.problem, r, prove=True)
        assert res.proof.verdict == PROVED_UNSTABLE
        assert res.proof.root.real_lower > 0 and res.proof.root.center.imag == 0


# ----------------------------------------------------------------------------- gamma proofs
@pytest.mark.parametrize("name, robust", [("example_4_2_1", False), ("example_4_2_2", True)])
def test_the_designed_gamma_is_proved_an_upper_bound(name, robust, capsys):
    argv = ["synthesize", str(example_path(name)), "--prove"] + (["--robust"] if robust else [])
    d = run_json(argv, capsys)
    assert d["proved"] is True, d["proof_message"]
    assert d["proof"]["min_pivot_lower_bound"] > 0
    assert d["proof"]["gamma"] <= d["gamma"] <= d["gamma_design"]
    assert "upper bound" in d["proof"]["statement"]
    # the proved bound is not below the true L2 gain of the closed loop (independent)
    assert d["gamma"] >= d["closed_loop_l2_gain"] * (1 - 1e-6)


def test_dissipativity_of_the_papers_gain_is_proved(capsys):
    d = run_json(["dissipativity", str(example_path("example_4_2_1")), "--gain",
                  json.dumps(paper.EXAMPLE_4_2_1["K_paper"]), "--prove"], capsys)
    assert d["proved"] is True and d["proof"]["min_pivot_lower_bound"] > 0
    assert d["gamma"] >= paper.EXAMPLE_4_2_1["closed_loop_l2_gain_independent"] * (1 - 1e-4)


# ----------------------------------------------------------------------------- exact model
def test_literals_are_the_rationals_the_decimals_spell(tmp_path):
    p = tmp_path / "s.toml"
    # 20 significant digits: not the float's shortest decimal, the literal must win
    p.write_text('[system]\nA1 = [[0.39500000000000000001]]\n'
                 '[kernel]\nbasis = ["1", "sin(12*tau)", "cos(12*tau)"]\nA3 = [[0, 0, -5.0]]\n')
    sf = read_system_file(p)
    assert sf.literals["system"]["A1"][0][0] == Fraction("0.39500000000000000001")
    ex = exact_system(sf.system, sf.literals)
    assert ex["A1"][0, 0] == Fraction("0.39500000000000000001")
    assert ex["A3"][0, 2] == -5 and ex.sources["A1"] == "file literal"
    assert ex.M[1, 2] == 12 and ex.M[2, 1] == -12 and list(ex.m0) == [1, 0, 1]
    # without the literals every float is read as the decimal it spells
    assert exact_system(sf.system)["A1"][0, 0] == Fraction("0.395")
    assert decimal_fraction(0.1) == Fraction(1, 10)


def test_kernels_given_as_expressions_are_verified_exactly():
    sf = read_system_file(example_path("example_4_2_1_expr"))
    ex = exact_system(sf.system, sf.literals)
    assert "verified symbolically" in ex.sources["A3"]
    lit = read_system_file(example_path("example_4_2_1"))
    # the same model: eq (71) written in the derived basis, exactly
    assert ex["A3"][0, 0] == Fraction("-0.4") and ex["C3"][1, 1] == Fraction("-0.2")
    assert lit.system.rho == sf.system.rho


def test_the_arb_back_end_is_the_float_back_end_on_the_same_numbers():
    from flint import ctx
    sf = read_system_file(example_path("example_4_2_1"))
    from krasovskii._lmi.dissipative import dissipativity_program
    from krasovskii._model.supply import SupplyRate
    rng = np.random.default_rng(1)
    for prog in (stability_program(sf.system),
                 dissipativity_program(sf.system, SupplyRate.l2_gain())):
        d = {**prog.constant_data, **window_data(sf.system, 0.7).as_dict()}
        v = {var.name: rng.standard_normal(var.shape) for var in prog.variables}
        v = {k: (x + x.T) / 2 if prog.var(k).symmetric else x for k, x in v.items()}
        old = ctx.prec
        ctx.prec = 128
        try:
            da = {k: (arb_array(x) if isinstance(x, np.ndarray) and x.dtype.kind == "f"
                      else x) for k, x in d.items()}
            va = {k: arb_array(x) for k, x in v.items()}
            for blk in prog.blocks:
                Bf = np.asarray(blk.builder(v, d, NUMPY), float)
                Ba = np.asarray(blk.builder(va, da, ARB), dtype=object)
                mid = np.array([[float(x) for x in row] for row in Ba.reshape(Bf.shape)])
                assert np.allclose(mid, Bf, rtol=1e-12, atol=1e-12), blk.name
        finally:
            ctx.prec = old


def test_ldl_pivots_decide_definiteness():
    from flint import arb
    A = np.array([[2.0, 1.0], [1.0, 2.0]])
    ok, piv = ldl_pivots(arb_array(A))
    assert ok and float(piv[0].mid()) == 2.0 and abs(float(piv[1].mid()) - 1.5) < 1e-30
    assert not ldl_pivots(arb_array(np.array([[1.0, 2.0], [2.0, 1.0]])))[0]
    # a ball matrix that contains an indefinite one is never proved definite
    B = arb_array(A)
    B[0, 1] = B[1, 0] = arb(1.5, 0.6)  # contains 2.1: det < 0
    assert not ldl_pivots(B)[0]


def test_proofs_from_several_threads_give_the_serial_answer():
    sf = read_system_file(example_path("example_4_1"))
    res = analyze_stability(sf.system, 0.13, check=False)
    serial = prove_stability(sf.system, 0.13, res).certificate.min_pivot_lower_bound
    out = []

    def work():
        out.append(prove_stability(sf.system, 0.13, res).certificate.min_pivot_lower_bound)

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert out == [serial] * 4


def test_a_legendre_augmented_dissipativity_certificate_is_proved():
    from krasovskii._tasks.dissipativity import analyze_dissipativity
    sf = read_system_file(example_path("example_4_2_1"))
    cl = sf.system.closed_loop(paper.EXAMPLE_4_2_1["K_paper"])
    res = analyze_dissipativity(cl, 1.0, degree=1, prove=True)
    assert res.degree == 1 and res.proof.proved
    assert res.proof.gamma == res.gamma >= paper.EXAMPLE_4_2_1["closed_loop_l2_gain_independent"]
