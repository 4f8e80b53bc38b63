"""The Legendre degree of the LMIs (issue 8): data, hierarchy, auto, floors, soundness."""

import json

import mpmath
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from krasovskii._errors import ValidationError
from krasovskii._interface.cli import main
from krasovskii._interface.files import example_path, read_system_file
from krasovskii._judges.frequency import l2_gain, transfer_function
from krasovskii._judges.spectrum import spectral_abscissa
from krasovskii._lmi.augmented import (added_functions, augmented_system, polynomial_chain)
from krasovskii._lmi.data import window_data
from krasovskii._model.basis import KernelBasis
from krasovskii._model.system import DelaySystem
from krasovskii._paper import CLASSIC_GKC, EXAMPLE_4_2_1, EXAMPLE_4_2_2, exact_margin_gkc
from krasovskii._tasks.dissipativity import analyze_dissipativity, analyze_robust_dissipativity
from krasovskii._tasks.floors import feedthrough_floor, robust_feedthrough_floor
from krasovskii._tasks.stability import StabilityTest, analyze_stability
from krasovskii._tasks.synthesis import synthesize

CLASSIC = DelaySystem(A1=[[-2, 0], [0, -0.9]], A2=[[-1, 0], [-1, -1]])


def _exact_gram(wd, n, r):
    """Gram matrix and b(-r) of the functions e^{M tau} b(0) the data describe, at 50 digits."""
    M, b0 = wd.Mhat[::n, ::n], wd.M0[::n, 0]
    k = M.shape[0]
    with mpmath.workdps(50):
        R = mpmath.mpf(r)
        blk = mpmath.zeros(2 * k, 2 * k)
        for i in range(k):
            for j in range(k):
                blk[i, j] = mpmath.mpf(M[i, j]) * R
                blk[i, k + j] = mpmath.mpf(b0[i]) * mpmath.mpf(b0[j]) * R
                blk[k + i, k + j] = -mpmath.mpf(M[j, i]) * R
        E = mpmath.expm(blk)
        Em = E[k:, k:].T
        G = np.array((Em * E[:k, k:]).tolist(), dtype=float)
        br = np.array((Em * mpmath.matrix(b0.tolist())).tolist(), dtype=float).ravel()
    return G, br


CASES = [
    ("classic", CLASSIC, 0.1, 4), ("classic", CLASSIC, 6.17, 5),
    ("4.1", "example_4_1", 0.1, 2), ("4.1", "example_4_1", 1.2, 3),
    ("sin-cos", (["sin(3*tau)", "cos(3*tau)"], [[0.5, 0.2]]), 0.05, 2),
    ("exp", (["exp(tau)"], [[0.5]]), 3.0, 2),
    ("1, tau, exp", (["1", "tau", "exp(-tau)"], [[0.5, 0.1, 0.2]]), 0.3, 3),
]


def _system(spec):
    if isinstance(spec, DelaySystem):
        return spec
    if isinstance(spec, str):
        return read_system_file(example_path(spec)).system
    basis, A3 = spec
    return DelaySystem(A1=[[-1.0]], A3=A3, basis=KernelBasis.from_expressions(basis))


@pytest.mark.parametrize("name, spec, r, d", CASES, ids=[f"{c[0]}-r{c[2]}-d{c[3]}" for c in CASES])
def test_window_data_describe_the_basis_they_claim(name, spec, r, d):
    """F is the inverse Gram matrix and M(-r) the end value of the very functions
    e^{M tau} b(0) the data describe (checked at 50 digits); the first functions are
    T m, carrying the kernel; every Legendre polynomial up to d lies in their span."""
    s = _system(spec)
    wd = window_data(s, r, degree=d)
    n = s.n
    G, br = _exact_gram(wd, n, r)
    assert np.abs(G - np.linalg.inv(wd.F)).max() < 1e-11
    assert np.abs(br - wd.Mr[::n, 0]).max() < 1e-10 * max(1.0, np.abs(br).max())
    rho = s.rho
    assert wd.Mhat.shape[0] == n * (rho + wd.added) and wd.added == len(added_functions(s.basis, d))
    M, b0 = wd.Mhat[::n, ::n], wd.M0[::n, 0]
    x, w = np.polynomial.legendre.leggauss(60)
    tau = 0.5 * r * (x - 1)
    import scipy.linalg as sla
    B = np.array([sla.expm(M * t) @ b0 for t in tau])
    assert np.allclose(B[:, :rho], s.basis(tau) @ wd.T.T, atol=1e-9 * np.abs(B).max())
    leg = np.polynomial.legendre.legval(2 * (tau + r) / r - 1, np.eye(d + 1)).T
    coef, *_ = np.linalg.lstsq(B, leg, rcond=None)
    assert np.abs(B @ coef - leg).max() < 1e-8
    assert np.all(wd.A3[:, n * rho:] == 0)  # the added functions carry no kernel


def test_degree_zero_is_the_paper_and_augmented_system_is_the_same_system():
    s = read_system_file(example_path("example_4_1")).system
    a, b = window_data(s, 0.5), window_data(s, 0.5, degree=0)
    assert np.array_equal(a.Mhat, b.Mhat) and b.added == 0
    assert polynomial_chain(s.basis)[0] @ s.basis(0.3) == pytest.approx(1.0)  # 1 in span(m)
    aug = augmented_system(s, 3)
    assert aug.rho == 3 + 3 and added_functions(s.basis, 3) == (1, 2, 3)
    taus = np.linspace(-1, 0, 11)
    assert np.allclose(aug.A3_tilde(taus), s.A3_tilde(taus))
    assert np.allclose(aug.basis(-0.7)[3:], [-0.7, 0.49, -0.343])  # tau, tau^2, tau^3
    # no constant in span(m): it is added first
    sc = DelaySystem(A1=[[-1]], A3=[[1, 0]], basis=KernelBasis.from_expressions(["sin(tau)", "cos(tau)"]))
    assert added_functions(sc.basis, 2) == (0, 1, 2)


def test_classic_hierarchy_converges_from_below_to_the_exact_margin():
    """Certified margins grow with the degree (nested feasible sets) and never pass the
    exact margin; d = 0 is the classic 4.47, d >= 1 the prototype's numbers of issue 8."""
    exact = exact_margin_gkc()
    assert exact == pytest.approx(CLASSIC_GKC["exact_margin"], abs=1e-9)
    margins = []
    for d in range(4):
        t = StabilityTest(CLASSIC, degree=d)
        lo, hi = 4.0, 6.3
        while hi - lo > 2e-5:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if t(mid).feasible else (lo, mid)
        margins.append(lo)
    assert all(a < b for a, b in zip(margins, margins[1:]))
    assert margins[-1] < exact
    for d, m in enumerate(margins):
        assert m == pytest.approx(CLASSIC_GKC["margins_prototype"][d], abs=2e-3)
    assert StabilityTest(CLASSIC, degree=4).decision_variables == 84


def _cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_auto_certifies_the_classic_below_and_never_refutes_above(capsys):
    f = str(example_path("classic_gkc"))
    code, out, err = _cli(capsys, "stability", f, "--delay", "6.1725", "--degree", "auto", "--json")
    d = json.loads(out)
    assert code == 0 and d["certified"] and d["feasible"] and d["degree"] <= 5
    assert d["degrees_tried"] == list(range(d["degree"] + 1)) and d["spectral_abscissa"] < 0
    code, out, err = _cli(capsys, "stability", f, "--delay", "6.1727", "--degree", "auto",
                          "--max-degree", "3", "--json")
    d = json.loads(out)
    assert code == 0 and not d["certified"] and d["degrees_tried"] == [0, 1, 2, 3]
    assert "not certified up to degree 3" in d["message"] and d["verdict"] != "unstable"
    assert d["spectral_abscissa"] > 0  # the roots say unstable; the LMIs never claim it
    code, out, err = _cli(capsys, "stability", f, "--degree", "2")
    assert code == 0 and "degree" in out


@pytest.mark.parametrize("argv, match", [
    (["--degree", "-1"], "--degree: expected a non-negative integer or 'auto'"),
    (["--degree", "1.5"], "--degree: expected a non-negative integer or 'auto'"),
    (["--degree", "foo"], "--degree: expected a non-negative integer or 'auto'"),
    (["--degree", "auto", "--max-degree", "100"], "--max-degree: 100 exceeds the limit"),
    (["--degree", "100"], "--degree: 100 exceeds the limit"),
])
@pytest.mark.parametrize("command", ["stability", "dissipativity", "synthesize", "sweep"])
def test_cli_bad_degree_is_one_line_exit_2(capsys, command, argv, match):
    f = str(example_path("example_4_2_1"))
    extra = ["--from", "0.5", "--to", "1"] if command == "sweep" else ["--delay", "1"]
    code, out, err = _cli(capsys, command, f, *extra, *argv)
    assert code == 2 and match in err and err.count("\n") == 1


def test_program_over_the_size_limit_is_refused_before_solving(capsys, tmp_path):
    n = 25
    p = tmp_path / "big.toml"
    p.write_text("[system]\nA1 = " + json.dumps((-np.eye(n)).tolist()) + "\n")
    code, out, err = _cli(capsys, "stability", str(p), "--delay", "1", "--degree", "20")
    assert code == 2 and "sdp_variables" not in err and "exceeds the limit 20000" in err
    with pytest.raises(ValidationError, match="degree"):
        StabilityTest(CLASSIC, degree=-1)


def test_example_4_1_degree_2_keeps_the_windows():
    """A degree never loses a window: the first two windows of (69) at degree 2."""
    from krasovskii._paper import exact_intervals_4_1
    from krasovskii._tasks.sweep import LMIJudge, stability_intervals
    s = read_system_file(example_path("example_4_1")).system
    res = stability_intervals(LMIJudge(s, degree=2), 0.05, 0.7, tol=1e-5, grid=66)
    assert len(res.intervals) == 2
    assert np.allclose(res.intervals, exact_intervals_4_1(2), atol=1e-4)
    assert res.to_dict()["degree"] == 2 and res.to_dict()["decision_variables"] == 23


def test_floors_and_dissipativity_hierarchy_example_4_2_1():
    s = read_system_file(example_path("example_4_2_1")).system
    assert feedthrough_floor(s) == pytest.approx(np.linalg.norm(s.D2, 2), rel=1e-12)
    cl = s.closed_loop(EXAMPLE_4_2_1["K_paper"])
    g = [analyze_dissipativity(cl, 1.0, degree=d, check=False).gamma for d in (0, 1, 2)]
    assert g[0] > g[1] > g[2] > feedthrough_floor(s)
    proto = EXAMPLE_4_2_1["analysis_gamma_prototype"]
    assert all(g[d] == pytest.approx(proto[d], abs=2e-4) for d in (0, 1, 2))
    auto = analyze_dissipativity(cl, 1.0, degree="auto")
    assert auto.certified and auto.degree == 2 and auto.degrees_tried == (0, 1, 2)
    assert auto.gamma_floor == pytest.approx(feedthrough_floor(s)) and auto.l2_gain <= auto.gamma
    d = auto.to_dict()
    assert d["degree"] == 2 and len(d["degree_history"]) == 3


def test_design_at_degree_one_improves_theorem_1():
    s = read_system_file(example_path("example_4_2_1")).system
    d0, d1 = synthesize(s, 1.0), synthesize(s, 1.0, degree=1)
    assert d1.certified and d1.degree == 1 and d1.decision_variables == 68
    assert d1.gamma_design < d0.gamma_design
    assert d1.gamma_floor == pytest.approx(np.linalg.norm(s.D2, 2), rel=1e-12)
    assert d1.closed_loop_l2_gain <= d1.gamma


def test_block_multipliers_and_robust_floor_example_4_2_2():
    f = read_system_file(example_path("example_4_2_2"))
    K = [[3.2847, -16.7739]]
    single = analyze_robust_dissipativity(f.system, 1.0, f.uncertainty, K=K, check=False,
                                          multipliers="single")
    block0 = analyze_robust_dissipativity(f.system, 1.0, f.uncertainty, K=K, check=False)
    block = analyze_robust_dissipativity(f.system, 1.0, f.uncertainty, K=K, degree=1)
    # one multiplier per block contains the paper's single kappa: never a larger gamma
    assert block0.gamma <= single.gamma + 1e-7
    floor = robust_feedthrough_floor(f.system, f.uncertainty)
    assert floor == pytest.approx(EXAMPLE_4_2_2["robust_feedthrough_floor"], abs=1e-5)
    assert block.gamma_floor == pytest.approx(floor)
    assert floor < block.gamma < 0.345 < single.gamma
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(8):  # admissible Deltas on the boundary of (56): the bound holds
        sp = f.uncertainty.perturbed(f.system, f.uncertainty.sample(rng)).closed_loop(K)
        assert spectral_abscissa(sp, 1.0) < 0
        worst = max(worst, l2_gain(sp, 1.0).gain)
    assert worst < block.gamma
    # the floor is attained: some admissible feedthrough reaches it, none exceeds it
    b = [x for x in f.uncertainty.blocks if x.on == "D2"][0]
    vals = [np.linalg.norm(f.system.D2 + b.perturbation(b.sample_delta(rng)), 2) for _ in range(3000)]
    assert max(vals) <= floor + 1e-9 and max(vals) > floor - 2e-3


_mat = st.lists(st.floats(-1.5, 1.5, allow_nan=False), min_size=4, max_size=4)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(a1=_mat, a2=_mat, k=st.floats(-1, 1), r=st.floats(0.2, 3.0), d=st.integers(0, 4))
def test_certified_at_any_degree_implies_stable_and_gamma_above_the_gain(a1, a2, k, r, d):
    """Soundness: a certificate at degree d <= 4 implies a negative spectral abscissa,
    and a certified gamma is never below the true L2 gain, here below any sampled
    sigma_max(G(i w)) (random 2 x 2 systems with a kernel k e^{tau} on the first state)."""
    A1 = np.array(a1).reshape(2, 2) - 2.0 * np.eye(2)
    s = DelaySystem(A1=A1, A2=np.array(a2).reshape(2, 2) * 0.5, A3=[[k, 0], [0, 0]],
                    B2=[[1.0], [0.5]], C1=[[1.0, 0.0]], D2=[[0.1]],
                    basis=KernelBasis.from_expressions(["exp(tau)"]))
    res = analyze_stability(s, r, degree=d, check=False)
    if res.feasible:
        assert spectral_abscissa(s, r) < 0
        dis = analyze_dissipativity(s, r, degree=d, check=False)
        if dis.certified:
            w = np.concatenate([[0.0], np.logspace(-2, 2, 80)])
            sampled = np.linalg.norm(transfer_function(s, r, 1j * w), 2, axis=(-2, -1)).max()
            assert dis.gamma >= sampled * (1 - 1e-6)


def test_auto_reports_the_wall_time_of_every_degree_tried():
    """``wall_time_s`` of an ``auto`` answer covers the whole search, not its last degree."""
    from krasovskii._tasks.degree import auto_gamma
    import dataclasses
    import time as _t

    @dataclasses.dataclass(frozen=True)
    class R:
        certified: bool
        gamma: float
        decision_variables: int = 1
        wall_time_s: float = 0.0

    def run_at(d):
        _t.sleep(0.05)
        return R(certified=True, gamma=1.0 / (d + 1), wall_time_s=0.05)
    best, tried, hist = auto_gamma(run_at, [0, 1, 2])
    assert tried == [0, 1, 2] and best.gamma == 1 / 3
    assert best.wall_time_s >= 0.15 - 1e-3 and best.wall_time_s >= sum(h["time_s"] for h in hist)
