"""Proofs for systems with several delays and kernel segments (issue 17).

References are independent of the code under test: closed forms (Example C's margin
b = 3 from Delta(0) = 3 - b; the two-delay margin r* = 2 pi / (3 sqrt 3) from
Delta(i sqrt 3) = 0, re-checked with mpmath), the stability windows of ``two_segments``
and the roots of ``krasovskii._paper`` (mpmath on hand-written characteristic functions).
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from fractions import Fraction

import mpmath as mp
import numpy as np
import pytest

import krasovskii as kr
from krasovskii import _paper as paper
from krasovskii._interface import cli
from krasovskii._interface.files import example_path, parse_system_text, read_system_file
from krasovskii._model.delays import Lag
from krasovskii._proofs import (PROVED_STABLE, PROVED_UNSTABLE, UNDECIDED, exact_system,
                               prove_instability, prove_stability)
from krasovskii._proofs.exact import exact_lag
from krasovskii._tasks.options import ProofOptions
from krasovskii._tasks.stability import analyze_stability

pytestmark = pytest.mark.proofs

PIETOOLS_C = example_path("pietools_c")
#: the delay margin of x' = -x(t - r) - x(t - r/2): at s = i sqrt 3, e^{-s r*/2} = e^{-i pi/3}
R_STAR = 2 * math.pi / (3 * math.sqrt(3))


def run_json(argv, capsys):
    code = cli.main(argv + ["--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


def example_c_text(b: str) -> str:
    return PIETOOLS_C.read_text().replace("A = [[2.99]]", f"A = [[{b}]]")


def two_delay_scalar():
    return kr.DelaySystem(A1=[[0.0]], delays=(kr.DelayTerm("r", A=[[-1.0]]),
                                              kr.DelayTerm("r/2", A=[[-1.0]])))


def proved(system_or_problem, r, degree):
    return analyze_stability(system_or_problem, r, degree=degree, prove=True, check=False)


# ----------------------------------------------------------------------------- exact model
def test_lags_are_read_exactly_from_their_text():
    cases = {"r/2": (Fraction(1, 2), 0), "0.5*r": (Fraction(1, 2), 0),
             "r + 0.2": (1, Fraction(1, 5)), "2*r - 0.1": (2, Fraction(-1, 10)),
             "r/3": (Fraction(1, 3), 0), "(r + 0.3)/2": (Fraction(1, 2), Fraction(3, 20)),
             "-r": (-1, 0), "1.5": (0, Fraction(3, 2))}
    for text, (scale, offset) in cases.items():
        got = exact_lag(Lag.parse(text))
        assert got[:2] == (scale, offset), text
    # a TOML number literal is itself; a float Lag without text: the decimal it spells
    assert exact_lag(Lag.parse(0.1), Fraction(1, 10))[:2] == (0, Fraction(1, 10))
    assert exact_lag(Lag(0.0, 0.1, ""))[:2] == (0, Fraction(1, 10))


def test_exact_model_of_the_shipped_files_comes_from_their_literals():
    sf = read_system_file(PIETOOLS_C)
    ex = exact_system(sf.system, sf.literals)
    assert ex.multi and [(d.scale, d.offset) for d in ex.delays] == [(0, 1), (0, 2)]
    assert ex.delays[0].mats["A"][0, 0] == Fraction(299, 100)
    assert "file literal" in ex.sources["delay[0]"]
    sf = read_system_file(example_path("two_segments"))
    ex = exact_system(sf.system, sf.literals)
    (a0, b0), (a1, b1) = (s.window(Fraction(3, 10)) for s in ex.segments)
    assert (a0, b0, a1, b1) == (Fraction(-3, 10), Fraction(-3, 20), Fraction(-3, 20), 0)
    # -5 cos(12 tau) in the basis derived from it, verified symbolically
    k = ex.segments[1]
    assert "verified symbolically" in ex.sources["kernel[1]"]
    assert sum(1 for x in k.mats["A3"].flat if x != 0) == 1 and Fraction(-5) in k.mats["A3"]
    assert ex.segments[0].mats["A3"][0, 0] == -1


def test_merged_delay_tables_sum_their_literals_exactly():
    text = example_c_text("2.99") + '\n[[delay]]\nat = 1.0\nA = [[0.01]]\n'
    sf = parse_system_text(text)
    assert len(sf.system.delays) == 2  # at = 1 and at = 1.0 merged
    ex = exact_system(sf.system, sf.literals)
    assert ex.delays[0].mats["A"][0, 0] == Fraction(3)


def test_exact_closed_loop_moves_input_delays_to_the_state():
    sf = read_system_file(example_path("delayed_input_plant"))
    K = np.array(paper.DELAYED_INPUT["K"])
    ex = kr.closed_loop_model(sf.system, sf.literals, K)
    d = ex.delays[0]
    assert d.mats["A"].tolist() == [[0, 0], [Fraction(-1), Fraction(-3, 2)]]
    assert d.mats["B1"].shape == (2, 0)


# ----------------------------------------------------------------------------- Example C
def test_cli_example_c_is_proved_stable_at_2_99(capsys):
    d = run_json(["stability", str(PIETOOLS_C), "--degree", "auto", "--prove"], capsys)
    assert d["proof_verdict"] == PROVED_STABLE and d["proved"] is True
    assert d["proof"]["min_pivot_lower_bound"] > 0
    # the pivots sit where the float check put the margin t*
    assert d["proof"]["min_pivot_lower_bound"] == pytest.approx(d["margin"], rel=5e-2)
    cli.main(["stability", str(PIETOOLS_C), "--degree", "auto", "--prove"])
    out = capsys.readouterr().out
    assert "proved stable" in out


def test_example_c_at_3_01_is_proved_unstable_and_never_proved_stable():
    problem = parse_system_text(example_c_text("3.01")).problem
    ref = paper.PIETOOLS_C["rightmost_root"][3.01]  # mpmath, 30 digits
    res = proved(problem, 1.0, "auto")
    assert res.proof.verdict == PROVED_UNSTABLE
    e = res.proof.root
    assert e.real_lower > 0 and abs(e.center - ref) <= e.radius + 1e-12
    for degree in (0, 1, 2, 3):
        res = proved(problem, 1.0, degree)
        assert not res.feasible
        assert res.proof.verdict == PROVED_UNSTABLE
    # the margin is 3: just below it the LMIs prove stability again
    res = proved(parse_system_text(example_c_text("2.9")).problem, 1.0, "auto")
    assert res.proof.verdict == PROVED_STABLE


# ----------------------------------------------------------------------------- two delays r, r/2
def test_two_delay_margin_reference():
    with mp.workdps(30):
        r = 2 * mp.pi / (3 * mp.sqrt(3))
        s = 1j * mp.sqrt(3)
        assert abs(s + mp.exp(-s * r) + mp.exp(-s * r / 2)) < 1e-25
    assert R_STAR == pytest.approx(1.2091995761561452, rel=1e-15)


def test_two_delays_proved_stable_below_the_margin():
    system = two_delay_scalar()
    res = proved(system, 1.15, 2)
    assert res.feasible and res.proof.verdict == PROVED_STABLE
    cert = res.proof.certificate
    assert cert.proved and cert.min_pivot_lower_bound > 0
    # every block of the segment program is in the proof: 2 segments
    names = {b[0] for b in cert.blocks}
    assert names == {"functional", "derivative", "S_1", "U_1", "S_2", "U_2"}
    assert 1.15 < R_STAR < 1.25


def test_two_delays_never_proved_stable_beyond_the_margin():
    system = two_delay_scalar()
    for degree in (0, 1, 2, 3):
        res = proved(system, 1.25, degree)
        assert res.proof.verdict != PROVED_STABLE
        assert res.proof.verdict == PROVED_UNSTABLE
        assert res.proof.root.real_lower > 0


# ----------------------------------------------------------------------------- two segments
@pytest.mark.parametrize("k", [0, 1])
def test_two_segments_proved_inside_its_windows(k):
    lo, hi = paper.TWO_SEGMENTS["windows"][k]
    r = round(0.5 * (lo + hi), 2)
    problem = read_system_file(example_path("two_segments")).problem
    res = proved(problem, r, "auto")
    assert res.proof.verdict == PROVED_STABLE, res.proof.message
    assert res.proof.certificate.min_pivot_lower_bound > 0


def test_two_segments_unstable_below_its_first_window():
    problem = read_system_file(example_path("two_segments")).problem
    assert paper.TWO_SEGMENTS["windows"][0][0] > 0.1
    for degree in (0, 2):
        res = proved(problem, 0.1, degree)
        assert res.proof.verdict == PROVED_UNSTABLE


def test_delayed_input_loop_proved_inside_its_margin_only():
    sf = read_system_file(example_path("delayed_input_plant"))
    K = np.array(paper.DELAYED_INPUT["K"])
    loop = sf.system.closed_loop(K)
    lit = kr.closed_loop_model(sf.system, sf.literals, K)
    margin = paper.DELAYED_INPUT["margin"]
    res = analyze_stability(loop, 0.5, degree="auto", prove=ProofOptions(True, lit),
                            check=False)
    assert 0.5 < margin and res.proof.verdict == PROVED_STABLE
    res = analyze_stability(loop, 0.8, degree=2, prove=ProofOptions(True, lit), check=False)
    assert 0.8 > margin and res.proof.verdict == PROVED_UNSTABLE


# ----------------------------------------------------------------------------- soundness
def test_a_perturbed_certificate_is_not_proved():
    system = two_delay_scalar()
    res = proved(system, 1.15, 2)
    assert res.proof.verdict == PROVED_STABLE
    v = dict(res.variables)
    v["U_2"] = -np.asarray(v["U_2"])  # the block U_2 > 0 fails
    bad = prove_stability(system, 1.15, replace(res, variables=v))
    assert bad.verdict != PROVED_STABLE and not bad.certificate.proved
    assert "U_2" in bad.certificate.message
    # S_1 raised beyond what the derivative block allows: (52) indefinite
    v = dict(res.variables)
    v["S_1"] = np.asarray(v["S_1"]) * 50.0
    bad = prove_stability(system, 1.15, replace(res, variables=v))
    assert bad.verdict == UNDECIDED and not bad.certificate.proved
    assert "derivative" in bad.certificate.message


def test_cut_points_the_floats_merge_are_not_proved():
    # x' = -x(t - 1/2) - x(t - (1/2 + 1e-13)) at r = 1: the floats see one delay, the exact
    # model two distinct ones; nothing is proved on the float structure
    system = kr.DelaySystem(A1=[[0.0]], delays=(kr.DelayTerm("r/2", A=[[-0.5]]),
                                                kr.DelayTerm("r/2 + 0.0000000000001",
                                                             A=[[-0.5]])))
    res = proved(system, 1.0, 1)
    assert res.feasible
    assert res.proof.verdict == UNDECIDED
    assert "cut points" in res.proof.message


def test_the_exact_delays_are_those_the_proof_validates():
    # prove_instability reads the file's decimals: 3.01 is the rational 301/100
    problem = parse_system_text(example_c_text("3.01")).problem
    p = prove_instability(problem.system, 1.0, literals=problem.literals)
    assert p is not None and p.verdict == PROVED_UNSTABLE
    assert prove_instability(problem.system, 1.0, literals=problem.literals) is not None
    # stable at 2.99: no witness
    sf = read_system_file(PIETOOLS_C)
    assert prove_instability(sf.system, 1.0, literals=sf.literals) is None


# ----------------------------------------------------------------------------- intervals
def test_interval_proofs_stop_at_the_two_delay_margin():
    system = two_delay_scalar()
    (inside,) = kr.prove_windows(system, [(0.2, 1.15)], degree=1)
    assert inside.verdict == PROVED_STABLE and inside.proven == [(0.2, 1.15)]
    assert inside.min_pivot_lower_bound > 0
    (across,) = kr.prove_windows(system, [(1.0, 1.3)], degree=2, budget=60)
    assert across.proven and across.verdict == UNDECIDED
    assert all(hi <= R_STAR for _, hi in across.proven)  # never past the true margin
    assert across.proven[0][0] == 1.0 and across.proven[-1][1] > 1.2  # and close to it


def test_a_certificate_is_not_proved_over_delays_it_does_not_hold_for():
    from krasovskii._lmi.multi_delay import multi_stability_program
    from krasovskii._lmi.segments import segment_data
    from krasovskii._proofs import ProofContext, prove_program
    from krasovskii._proofs.segments import SegmentWindows
    system = two_delay_scalar()
    res = proved(system, 1.15, 2)
    assert res.proof.verdict == PROVED_STABLE
    sd = segment_data(system, 1.15, degree=2)
    program = multi_stability_program(system, sd.signature())
    names = {v.name for v in program.variables}
    values = {k: v for k, v in res.variables.items() if k in names}
    ctx = ProofContext(exact_system(system))
    # a tiny piece around the point is proved; across the margin (1.25 is unstable) never
    small = prove_program(program, values, sd.as_dict(), ctx, (1.1499, 1.1501),
                          SegmentWindows(system, sd))
    assert small.proved
    wide = prove_program(program, values, sd.as_dict(), ctx, (1.05, 1.25),
                         SegmentWindows(system, sd))
    assert not wide.proved


def test_interval_data_enclose_the_data_at_each_delay_of_the_piece():
    from krasovskii._lmi.segments import segment_data
    from krasovskii._proofs.balls import Taylor1
    from krasovskii._proofs.segment_interval import node_data
    from krasovskii._proofs.segments import rigorous_segments
    from flint import arb
    sf = read_system_file(example_path("two_segments"))
    lo, hi = Fraction(29, 100), Fraction(31, 100)
    c = (lo + hi) / 2
    sd = segment_data(sf.system, float(c), degree=1)
    ex = exact_system(sf.system, sf.literals)
    balls = rigorous_segments(sf.system, ex, c, sd, interval=(lo, hi))
    # both segments move with r: [-r, -r/2] and [-r/2, 0]; slopes (top, bottom)
    slopes = [(0.0, -0.5), (-0.5, -1.0)]
    for r in (lo, Fraction(297, 1000), c, hi):
        ref = node_data(sd, slopes, 1, float(r))  # scipy expm in the centre's basis
        h = arb(float(r - c))
        for key in ("M0_1", "Mr_1", "Fk_1", "L_1", "M0_2", "Mr_2", "Fk_2", "L_2"):
            got = np.asarray(balls[key], dtype=object)
            want = np.asarray(ref[key], dtype=float)
            for idx in np.ndindex(want.shape):
                x = got[idx] if got.ndim else got.item()
                assert isinstance(x, Taylor1)
                b = x.at(h)
                assert abs(float(b.mid()) - want[idx]) <= float(b.rad()) + 1e-8 * (
                    1 + abs(want[idx])), (key, float(r))


def test_interval_proofs_of_two_segments_inside_its_windows():
    sf = read_system_file(example_path("two_segments"))
    (lo0, hi0), (lo1, hi1) = paper.TWO_SEGMENTS["windows"]
    proofs = kr.prove_windows(sf.system, [(0.2, 0.4), (1.1, 1.8)], literals=sf.literals,
                              degree=1)
    for p, (lo, hi) in zip(proofs, [(lo0, hi0), (lo1, hi1)]):
        assert p.verdict == PROVED_STABLE, p.message
        assert all(lo <= a <= b <= hi for a, b in p.proven)


def test_interval_proofs_do_not_cross_a_crossing_of_two_delays():
    # x' = -x(t - r)/2 - x(t - 1)/2: at r = 1 the two delays cross (the structure of the
    # history changes), so no piece holds r = 1; stable around it (x' = -x(t - 1) at 1)
    system = kr.DelaySystem(A1=[[0.0]], delays=(kr.DelayTerm("r", A=[[-0.5]]),
                                                kr.DelayTerm(1.0, A=[[-0.5]])))
    assert proved(system, 1.0, 1).proof.verdict == PROVED_STABLE  # the point itself
    (p,) = kr.prove_windows(system, [(0.9, 1.1)], degree=1, budget=80)
    assert p.verdict == UNDECIDED and p.proven_fraction > 0.5
    assert all(not (a <= 1.0 <= b) for a, b in p.proven)
    assert "cross" in p.message


def test_certify_two_segments_proves_inside_the_true_windows(capsys):
    d = run_json(["certify", "two_segments", "--from", "0.01", "--to", "3",
                  "--max-degree", "2"], capsys)
    true = paper.TWO_SEGMENTS["windows"]
    assert len(d["windows"]) == 2
    for w, (lo, hi) in zip(d["windows"], true):
        assert w["certified"] is not None and "proof_refused" not in w
        assert lo <= w["certified"][0] <= w["certified"][1] <= hi
        assert w["proven_fraction"] > 0.99
        for a, b in w["proven"]:
            assert lo <= a <= b <= hi


# ----------------------------------------------------------------------------- gains
def _positive_kernel_system():
    """x' = -3x + 0.5 x(t - r) + int_{-r}^{-r/2} x + int_{-r/2}^0 e^tau x + w(t - 1) + w,
    z = x: non-negative coefficients and kernels, so the L2 gain is G(0) =
    2 / (3 - 0.5 - r/2 - (1 - e^{-r/2})) exactly (attained at w = 0)."""
    seg1 = kr.KernelSegment(window=("-r", "-r/2"), basis=kr.KernelBasis.from_expressions(["1"]),
                            A3=[[1.0]])
    seg2 = kr.KernelSegment(window=("-r/2", "0"),
                            basis=kr.KernelBasis.from_expressions(["exp(tau)"]), A3=[[1.0]])
    return kr.DelaySystem(A1=[[-3.0]], B2=[[1.0]], C1=[[1.0]],
                          delays=(kr.DelayTerm(at="r", A=[[0.5]]), kr.DelayTerm(at=1, B2=[[1.0]])),
                          segments=(seg1, seg2))


def test_gain_bound_of_two_segments_and_a_delayed_disturbance_is_proved():
    r = 1.0
    true = 2.0 / (3 - 0.5 - r / 2 - (1 - math.exp(-r / 2)))
    res = kr.analyze_dissipativity(_positive_kernel_system(), r, degree=1, prove=True,
                                   check=False)
    assert res.proof.proved and res.proof.certificate.min_pivot_lower_bound > 0
    assert res.proof.gamma == res.gamma and true <= res.gamma <= 1.01 * true
    # the shipped two_segments: the true gain 6.2200719 at r = 0.3 (krasovskii._paper)
    sf = read_system_file(example_path("two_segments"))
    res = kr.analyze_dissipativity(sf.problem, 0.3, degree=2, prove=True, check=False)
    assert res.proof.proved
    assert paper.TWO_SEGMENTS["l2_gain"] <= res.gamma <= 1.001 * paper.TWO_SEGMENTS["l2_gain"]


def test_a_gamma_below_the_true_gain_is_never_proved():
    sf = read_system_file(example_path("two_segments"))
    true = paper.TWO_SEGMENTS["l2_gain"]
    res = kr.analyze_dissipativity(sf.problem, 0.3, degree=2, supply=kr.SupplyRate.l2_gain(
        0.99 * true), prove=True, check=False)
    assert not res.proof.proved


def test_synthesized_gain_with_a_delayed_input_is_proved():
    plant = kr.DelaySystem(A1=[[0.0, 1.0], [0.0, 0.0]], B1=np.zeros((2, 1)), B2=[[0.0], [1.0]],
                           C1=[[1.0, 0.0], [0.0, 0.0]], D1=[[0.0], [0.1]],
                           delays=(kr.DelayTerm(at="r", B1=[[0.0], [1.0]]),))
    r = 2.0
    res = kr.synthesize(plant, r, degree=1, prove=True)
    assert res.proof.proved and res.proof.gamma <= res.gamma
    # independent: |G(i w)| of x' = A1 x + B K x(t - r) + B2 w, z = (C1 + D1 K) x on a grid
    K = np.asarray(res.K)
    A1, B = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    Cz = np.array([[1.0, 0.0], [0.0, 0.0]]) + np.array([[0.0], [0.1]]) @ K
    w = np.linspace(0.0, 5.0, 20001)
    peak = max(np.linalg.norm(Cz @ np.linalg.solve(1j * x * np.eye(2) - A1 - B @ K
                                                   * np.exp(-1j * x * r), B), 2) for x in w)
    assert peak <= res.proof.gamma
