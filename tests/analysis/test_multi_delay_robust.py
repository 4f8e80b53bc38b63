"""Robust analysis (67) and Theorem 2 (62) per segment of the history (issue 17).

References, independent of the LMIs: the paper's numbers (krasovskii._paper), the true L2
gains and roots of sampled admissible closed loops, the argument principle on closed-form
characteristic functions, and the frequency-domain form of Lemma 6: with multipliers
kappa_i, an LMI certificate of gamma implies

    int kappa_i |q_i|^2 + |z|^2 / gamma  <=  int kappa_i |p_i|^2 + gamma |w|^2

for the system from [p; w] to [q; z] (p_i = Delta_i q_i), i.e. sup_w || Dl M(iw) Dr || <= 1
with Dl = diag(sqrt(kappa_i), 1/sqrt(gamma)), Dr = diag(1/sqrt(kappa_i), 1/sqrt(gamma)).
M(iw) is computed here with numpy from the raw matrices (closed-form kernel integrals), so
the smallest such gamma at the certificate's own kappa_i (on a grid: a lower bound) must not
exceed the certified gamma, and at degree >= 1 it is within rounding of it (the functional
is then essentially lossless on these systems).
"""

import json
from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import brentq

import krasovskii as kr
from krasovskii._interface.cli import main
from krasovskii._lmi.multi_delay_robust import robust_model, synthesis_rows
from krasovskii._lmi.segments import segment_data
from krasovskii._paper import EXAMPLE_4_2_2


# ------------------------------------------------------------------------ independent tools
def frequency_response(mats, r, delays, kint, K, blocks, omegas):
    """M(i w) from [p_1..p_k; w] to [q_1..q_k; z] of the closed loop u = K x(t) (numpy).

    mats: A1 A2 A3 B1 B2 C1 C2 C3 D1 D2 (A3, C3: n x n rho); delays: [(h, A_h)];
    kint(s): int_{-r}^0 m(tau) e^{s tau} dtau (closed form); blocks: [(on, G, H)]."""
    n = mats["A1"].shape[0]
    m, q = mats["C1"].shape[0], mats["B2"].shape[1]
    out = []
    for w in omegas:
        s = 1j * w
        E = np.kron(kint(s).reshape(-1, 1), np.eye(n))
        er = np.exp(-s * r)
        slot = {"A1": np.eye(n), "C1": np.eye(n), "B1": K, "D1": K,
                "A2": er * np.eye(n), "C2": er * np.eye(n), "A3": E, "C3": E}
        A = (mats["A1"] + mats["B1"] @ K + mats["A2"] * er + mats["A3"] @ E
             + sum(Ah * np.exp(-s * h) for h, Ah in delays))
        C = mats["C1"] + mats["D1"] @ K + mats["C2"] * er + mats["C3"] @ E
        Bin = np.hstack([G if on[0] in "AB" else np.zeros((n, G.shape[1]))
                         for on, G, H in blocks] + [mats["B2"]])
        Din = np.hstack([G if on[0] in "CD" else np.zeros((m, G.shape[1]))
                         for on, G, H in blocks] + [mats["D2"]])
        X = np.linalg.solve(s * np.eye(n) - A, Bin)
        rows = []
        for on, G, H in blocks:
            if on in ("B2", "D2"):
                row = np.zeros((H.shape[0], Bin.shape[1]), complex)
                row[:, -q:] = H
            else:
                row = H @ slot[on] @ X
            rows.append(row)
        rows.append(C @ X + Din)
        out.append(np.vstack(rows))
    return np.array(out)


def lemma6_gamma(M, kappas, blocks, m, q):
    """The smallest gamma with max over the grid of || Dl M Dr || <= 1 (see the module)."""
    def excess(g):
        dl = np.concatenate([np.full(np.shape(H)[0], np.sqrt(k)) for k, (_, _, H)
                             in zip(kappas, blocks)] + [np.full(m, 1 / np.sqrt(g))])
        dr = np.concatenate([np.full(np.shape(G)[1], 1 / np.sqrt(k)) for k, (_, G, _)
                             in zip(kappas, blocks)] + [np.full(q, 1 / np.sqrt(g))])
        return np.max(np.linalg.norm(dl[None, :, None] * M * dr[None, None, :], 2,
                                     axis=(1, 2))) - 1
    assert excess(1e6) < 0
    return brentq(excess, 1e-6, 1e6, xtol=1e-14, rtol=1e-13)


def kappas_of(res, count):
    """The Lemma 6 multipliers of a robust analysis certificate ("block": kappa1..)."""
    if count == 1:
        return [float(res.variables["kappa"][0, 0])]
    return [float(res.variables[f"kappa{i + 1}"][0, 0]) for i in range(count)]


OMEGAS = np.concatenate([np.linspace(1e-6, 5.0, 2501), np.geomspace(5.0, 1e3, 600)])


def rhp_zeros(delta, radius, points=200_001):
    """Zeros of an analytic ``delta`` in {Re s > 0, |s| < radius} (argument principle)."""
    w = np.linspace(radius, -radius, points)
    th = np.linspace(-np.pi / 2, np.pi / 2, points)
    path = np.concatenate([1j * w, radius * np.exp(1j * th)])
    ph = np.unwrap(np.angle(delta(path)))
    return int(round((ph[-1] - ph[0]) / (2 * np.pi)))


def norm_bounded(system, spec):
    return kr.Uncertainty(tuple(kr.Uncertainty.block(system, on=on, G=G, H=H, norm_bound=True)
                                for on, (G, H) in spec.items()))


# ------------------------------------------------------------------------ (1) one segment
@pytest.fixture(scope="module")
def f422():
    return kr.read_system_file(kr.example_path("example_4_2_2"))


@pytest.fixture(scope="module")
def moved422(f422):
    """Example 4.2.2 with A2, C2 moved into a [[delay]] at "r": the same system, which takes
    the segment path (one segment [-r, 0]); the uncertainty on A2/C2 acts at that cut."""
    s = f422.system
    ms = replace(s, A2=np.zeros((2, 2)), C2=np.zeros((2, 2)),
                 delays=(kr.DelayTerm(at="r", A=s.A2, C=s.C2),))
    assert not ms.single_delay and segment_data(ms, 1.0).S == 1
    return ms


def test_one_segment_reproduces_the_robust_analysis_of_example_4_2_2(f422, moved422):
    K = EXAMPLE_4_2_2["K_paper"]
    # (degree 0: the re-analysis inside the Theorem 2 test below)
    one = kr.analyze_robust_dissipativity(f422.system, 1.0, f422.uncertainty, K=K, degree=1,
                                          check=False)
    seg = kr.analyze_robust_dissipativity(moved422, 1.0, f422.uncertainty, K=K, degree=1)
    assert seg.certified and "per segment" in seg.equations
    assert seg.decision_variables == one.decision_variables
    assert seg.gamma == pytest.approx(one.gamma, rel=1e-7)
    # the nominal closed loop is the paper's (its abscissa, PAPER-NOTES)
    assert seg.spectral_abscissa == pytest.approx(
        EXAMPLE_4_2_2["nominal_closed_loop_abscissa_paper"], abs=1e-3)
    # the slack-free robust analysis of the paper's K beats Theorem 2's 0.62
    assert seg.gamma < EXAMPLE_4_2_2["gamma_paper"]


def test_one_segment_reproduces_theorem2_of_example_4_2_2(f422, moved422):
    tune = kr.TuningOptions(search=False, multipliers="single")  # the paper's one kappa_2
    one = kr.synthesize(f422.system, 1.0, uncertainty=f422.uncertainty, tune=tune)
    seg = kr.synthesize(moved422, 1.0, uncertainty=f422.uncertainty, tune=tune)
    assert seg.certified and seg.robust
    assert abs(seg.gamma_design - EXAMPLE_4_2_2["gamma_independent"]) < 5e-3
    assert seg.gamma_design == pytest.approx(one.gamma_design, rel=1e-7)
    assert seg.gamma == pytest.approx(one.gamma, rel=1e-7)  # its re-analysis (67), degree 0
    assert "(67)" in seg.tuning["source"]
    assert seg.decision_variables == one.decision_variables
    assert seg.closed_loop_abscissa < -0.15


# ------------------------------------------------------------------------ (2) two delays
@pytest.fixture(scope="module")
def two_delays():
    s = kr.read_system_file(kr.example_path("two_delays")).system
    # the stiffness 4 of x2' = -4 x1 - 0.8 x2(t - r) + ... is 4 -+ 0.5: Delta in [-1, 1]
    unc = norm_bounded(s, {"A1": ([[0.0], [1.0], [0.0]], [[0.5, 0.0, 0.0]])})
    return s, unc


def two_delays_mats(s):
    return dict(A1=s.A1, A2=s.A2, A3=np.zeros((3, 3)), B1=np.zeros((3, 1)), B2=s.B2, C1=s.C1,
                C2=np.zeros((3, 3)), C3=np.zeros((3, 3)), D1=np.zeros((3, 1)), D2=s.D2)


def test_two_delay_robust_gain_bounds_every_sampled_closed_loop(two_delays):
    s, unc = two_delays
    r = 0.5
    nom = kr.analyze_dissipativity(s, r, degree=2)
    rob = kr.analyze_robust_dissipativity(s, r, unc, degree=2)
    assert nom.certified and rob.certified
    assert segment_data(s, r).S == 2
    assert nom.gamma <= rob.gamma
    # sampled admissible Delta (the boundary -1, +1 and inside): stable, gain below gamma
    rng = np.random.default_rng(7)
    deltas = [-1.0, 1.0] + [float(unc.sample(rng, boundary=False)[0][0, 0]) for _ in range(2)]
    gains = []
    for dl in deltas:
        sp = unc.perturbed(s, [np.array([[dl]])])
        assert kr.spectrum(sp, r).abscissa < 0
        gains.append(kr.l2_gain(sp, r).gain)
    assert max(gains) <= rob.gamma
    assert max(gains) > nom.gamma * 1.1  # the samples do move the gain (1.79 against 1.56)
    # Lemma 6 in the frequency domain at the certificate's kappa (independent of the LMIs)
    blocks = [(b.on, b.G, b.H) for b in unc.ordered()]
    ah = [(r / 2, s.delays[0].A)]
    M = frequency_response(two_delays_mats(s), r, ah, lambda x: np.zeros(1), np.zeros((1, 3)),
                           blocks, OMEGAS)
    g = lemma6_gamma(M, kappas_of(rob, 1), blocks, 3, 1)
    assert g <= rob.gamma * (1 + 1e-6)
    assert g >= rob.gamma * (1 - 2e-3)  # 5.8473 against 5.8509 at degree 2


# ------------------------------------------------------------------------ every target
BASIS_EXPR = ["1", "exp(2*tau)"]


def all_targets_system():
    """n = 2 with x(t - r) (A2, C2), a delay at r/2 that cuts the kernel [-r, 0] in two
    segments, a kernel [1, e^{2 tau}] in x' and z, an input with feedthrough."""
    mats = dict(A1=np.array([[-2.0, 0.5], [0.3, -1.5]]), A2=np.array([[0.2, 0.0], [0.1, -0.3]]),
                A3=np.array([[0.1, 0.0, -0.3, 0.1], [0.0, 0.2, 0.1, -0.2]]),
                B1=np.array([[0.0], [1.0]]), B2=np.array([[1.0], [0.5]]),
                C1=np.array([[1.0, 0.0]]), C2=np.array([[0.0, 0.2]]),
                C3=np.array([[0.1, 0.0, 0.2, 0.1]]), D1=np.array([[0.1]]), D2=np.array([[0.1]]))
    Ah = np.array([[-0.4, 0.1], [0.0, -0.2]])
    s = kr.DelaySystem(**mats, basis=kr.KernelBasis.from_expressions(BASIS_EXPR),
                       delays=(kr.DelayTerm(at="r/2", A=Ah),))
    spec = {"A1": ([[0.1], [0.2]], [[0.3, 0.1]]), "B1": ([[0.1], [0.1]], [[0.4]]),
            "A2": ([[0.1], [0.0]], [[0.2, 0.2]]), "A3": ([[0.0], [0.1]], [[0.1, 0.2, 0.1, 0.1]]),
            "B2": ([[0.2], [0.0]], [[0.3]]), "C1": ([[0.1]], [[0.2, 0.1]]),
            "D1": ([[0.1]], [[0.3]]), "C2": ([[0.1]], [[0.1, 0.3]]),
            "C3": ([[0.1]], [[0.1, 0.0, 0.2, 0.1]]), "D2": ([[0.1]], [[0.2]])}
    return s, mats, Ah, norm_bounded(s, spec)


def kernel_integral(r):
    """int_{-r}^0 [1, e^{2 tau}] e^{s tau} dtau in closed form."""
    return lambda s: np.array([-np.expm1(-s * r) / s, -np.expm1(-(s + 2) * r) / (s + 2)])


def test_every_target_on_a_cut_kernel_agrees_with_lemma6_in_frequency():
    s, mats, Ah, unc = all_targets_system()
    r = 1.0
    K = np.array([[-0.5, -0.5]])
    assert segment_data(s, r).S == 2  # the kernel window [-r, 0] is cut at -r/2
    res = kr.analyze_robust_dissipativity(s, r, unc, K=K, degree=1)
    assert res.certified
    blocks = [(b.on, b.G, b.H) for b in unc.ordered()]
    M = frequency_response(mats, r, [(r / 2, Ah)], kernel_integral(r), K, blocks, OMEGAS)
    g = lemma6_gamma(M, kappas_of(res, 10), blocks, 1, 1)
    assert g <= res.gamma * (1 + 1e-6)
    assert g >= res.gamma * (1 - 1e-4)  # 0.85215685 against 0.85215888
    # the nominal closed loop is one member of the set
    assert res.l2_gain <= res.gamma and res.spectral_abscissa < 0


def test_theorem2_certificate_holds_in_frequency_on_a_cut_kernel():
    """The design's own certificate (lambda_i = 1/kappa_i after the congruence), checked in
    the frequency domain at the designed K: the H rows with X, V and I~ are right too."""
    from krasovskii._tasks.multi_designer import MultiDesigner
    s, mats, Ah, unc = all_targets_system()
    r = 1.0
    des = MultiDesigner(s, r, uncertainty=unc, degree=0)
    sol = des.design(eta1=1.0)
    assert sol.certified
    K = des.gain(sol)
    gamma = float(sol.values["gamma"][0, 0])
    blocks = [(b.on, b.G, b.H) for b in unc.ordered()]
    M = frequency_response(mats, r, [(r / 2, Ah)], kernel_integral(r), K, blocks, OMEGAS)
    kap = [1.0 / float(sol.values[f"lam{i + 1}"][0, 0]) for i in range(10)]
    g = lemma6_gamma(M, kap, blocks, 1, 1)
    assert g <= gamma * (1 + 1e-6)
    assert g >= 0.9 * gamma  # 0.4615 against 0.4797 (the slack of Theorem 2)


def test_kernel_rows_are_the_kernel_on_each_segment():
    """H_i (f_i(tau) (x) I) = H (m(tau) (x) I) on every segment of [-r, 0], with f_i rebuilt
    from the data alone (f_i(tau) = expm(N_i (tau - top)) f_i(top)) and m by numpy."""
    s, mats, Ah, unc = all_targets_system()
    r, n = 1.0, 2
    for degree in (0, 2):
        sd = segment_data(s, r, degree=degree)
        rows = synthesis_rows(unc, sd, s, r, base=s)
        b = [blk.on for blk in unc.ordered()].index("A3")
        H = unc.ordered()[b].H
        off = n * (sd.S + 1)
        for seg in sd.segments:
            w = n * seg.rho
            Hi = rows[f"uncS_{b}"][:, off:off + w]
            for tau in np.linspace(seg.bottom, seg.top, 5):
                f = sla.expm(seg.Mhat * (tau - seg.top)) @ seg.M0
                m = np.kron(np.array([[1.0], [np.exp(2 * tau)]]), np.eye(n))
                assert np.allclose(Hi @ f, H @ m, atol=1e-10)
            off += w


def test_missing_slots_are_added_as_zero_terms():
    """A2 = C2 = 0 and no kernel: the uncertainty on x(t - r) and on the kernel [-r, 0]
    (basis [1]) gets its cut and its zero kernel; the certificate agrees with Lemma 6."""
    A1, Ah = np.array([[-2.0, 0.5], [0.3, -1.5]]), np.array([[-0.4, 0.1], [0.0, -0.2]])
    Z2, Z12 = np.zeros((2, 2)), np.zeros((1, 2))
    mats = dict(A1=A1, A2=Z2, A3=Z2, B1=np.zeros((2, 0)), B2=np.array([[1.0], [0.5]]),
                C1=np.array([[1.0, 0.0]]), C2=Z12, C3=Z12, D1=np.zeros((1, 0)),
                D2=np.array([[0.1]]))
    s = kr.DelaySystem(**mats, delays=(kr.DelayTerm(at="r/2", A=Ah),))
    unc = norm_bounded(s, {"A2": ([[0.3], [0.0]], [[0.5, 0.2]]),
                           "A3": ([[0.0], [0.3]], [[0.4, 0.3]]),
                           "C2": ([[0.2]], [[0.1, 0.3]]), "C3": ([[0.2]], [[0.3, 0.1]])})
    r = 1.0
    assert segment_data(s, r).cuts == (-0.5,)
    model = robust_model(s, unc, r)
    assert segment_data(model, r).cuts == (-0.5, -1.0)
    assert all(not np.any(t.A) for t in model.delays[1:])
    assert len(model.segments) == 1 and not np.any(model.segments[0].A3)
    res = kr.analyze_robust_dissipativity(s, r, unc, degree=1)
    assert res.certified
    blocks = [(b.on, b.G, b.H) for b in unc.ordered()]
    M = frequency_response(mats, r, [(r / 2, Ah)], lambda x: np.array([-np.expm1(-x * r) / x]),
                           np.zeros((0, 2)), blocks, OMEGAS)
    g = lemma6_gamma(M, kappas_of(res, 4), blocks, 1, 1)
    assert g <= res.gamma * (1 + 1e-6)
    assert g >= res.gamma * (1 - 1e-4)  # 0.7632589 against 0.7632614


def test_what_is_refused():
    s, mats, Ah, unc = all_targets_system()
    # the further delays' matrices carry no uncertainty: no such target
    with pytest.raises(kr.ValidationError, match="'on' must be one of"):
        kr.Uncertainty.block(s, on="delay[0].A", G=[[1.0], [0.0]], H=[[1.0, 0.0]],
                             norm_bound=True)
    # a kernel on [-r, 0] to perturb, when another kernel covers part of it: refused
    seg = kr.KernelSegment(window=("-r", "-r/2"), basis=kr.KernelBasis.monomials(0),
                           A3=[[0.1, 0.0], [0.0, 0.1]])
    s2 = kr.DelaySystem(A1=[[-1.0, 0.0], [0.0, -1.0]], B2=[[1.0], [0.0]], C1=[[1.0, 0.0]],
                        segments=(seg,))
    unc2 = norm_bounded(s2, {"A3": ([[0.1], [0.0]], [[0.1, 0.0]])})
    with pytest.raises(kr.ValidationError, match="uncertainty on A3"):
        kr.analyze_robust_dissipativity(s2, 1.0, unc2)
    # the proofs do not handle several delays
    with pytest.raises(kr.UnsupportedModelError, match="proofs"):
        kr.analyze_robust_dissipativity(s, 1.0, unc, prove=True)
    with pytest.raises(kr.UnsupportedModelError, match="proofs"):
        kr.synthesize(s, 1.0, uncertainty=unc, prove=True)


# ------------------------------------------------------------------------ (3) synthesis
PLANT_UNC = """
[[uncertainty]]
on = "A1"
G = [[0], [1]]
H = [[0.02, 0]]
norm_bound = true
"""


@pytest.fixture(scope="module")
def plant_file(tmp_path_factory):
    """The shipped delayed-input plant (x1' = x2, x2' = u(t - r) + w) with a spring
    x2' += 0.02 Delta x1, |Delta| <= 1, added."""
    text = kr.example_path("delayed_input_plant").read_text() + PLANT_UNC
    path = tmp_path_factory.mktemp("robust") / "plant_unc.toml"
    path.write_text(text)
    return path


def test_robust_synthesis_with_a_delayed_input(plant_file):
    f = kr.read_system_file(plant_file)
    s, unc, r = f.system, f.uncertainty, 2.0
    res = kr.synthesize(s, r, uncertainty=unc, degree=1)
    assert res.verdict == kr.Verdict.FEASIBLE and res.certified and res.robust
    k1, k2 = (float(x) for x in res.K[0])
    rng = np.random.default_rng(3)
    deltas = [-1.0, 1.0] + [float(unc.sample(rng, boundary=True)[0][0, 0]) for _ in range(2)]
    gains = []
    for dl in deltas:
        assert abs(dl) == pytest.approx(1.0)  # a scalar Delta's boundary is -1, +1
        cl = unc.perturbed(s, [np.array([[dl]])]).closed_loop(res.K)
        assert kr.spectrum(cl, r).abscissa < 0
        # independently: s^2 - 0.02 Delta - (k2 s + k1) e^{-s r} has no zero in Re s > 0
        # (|0.02 + (k2 s + k1)| < |s|^2 on |s| = 10 bounds them)
        assert rhp_zeros(lambda x: x ** 2 - 0.02 * dl - (k2 * x + k1) * np.exp(-x * r),
                         10.0) == 0
        gains.append(kr.l2_gain(cl, r).gain)
    assert max(gains) < res.gamma
    assert max(gains) > 0.99 * res.gamma  # 27.888 against 27.890: the bound is tight here
    # the nominal design without uncertainty is better, the robust K pays for the spring
    nominal = kr.synthesize(s, r, degree=1)
    assert nominal.gamma < res.gamma


def test_cli_robust_on_a_multi_delay_file(plant_file, tmp_path, capsys):
    kfile = tmp_path / "K.json"
    code = main(["synthesize", str(plant_file), "--robust", "--degree", "1", "--json",
                 "--save", str(kfile)])
    out, err = capsys.readouterr()
    assert code == 0, err
    d = json.loads(out)
    assert d["robust"] is True and d["certified"] is True and "(67)" in d["tuning"]["source"]
    code = main(["dissipativity", str(plant_file), "--robust", "--gain-file", str(kfile),
                 "--degree", "1", "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    a = json.loads(out)
    assert a["certified"] is True and "per segment" in a["equations"]
    assert a["gamma"] == pytest.approx(d["gamma"], rel=1e-6)  # the same (67) of the same K
    assert a["l2_gain"] < a["gamma"]
    # the nominal analysis of the same K is below the robust one
    code = main(["dissipativity", str(plant_file), "--gain-file", str(kfile), "--degree", "1",
                 "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert json.loads(out)["gamma"] < a["gamma"]
    code = main(["dissipativity", str(kr.example_path("two_delays")), "--robust"])
    out, err = capsys.readouterr()
    assert code == 2 and "--robust: the file has no [[uncertainty]]" in err
