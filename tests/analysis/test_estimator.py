"""H-infinity estimators (issue 18): kr.Measurement, kr.design_estimator, `krasovskii estimate`.

The reference case is Peet & Gu (ACC 2019) Example 1, after Fattouh, Sename & Dion (1998),
as PIETOOLS' DDE library states it (its estimator examples): x' = [[-3, 4], [2, 0]] x +
[[0, 0], [1, 0]] x(t - 0.3) + w, z = x, y = 7 x2, PIETOOLS' gamma 0.2357.  The independent
checks: the error system written out by hand, its characteristic function
det(s I - A_e - A2 e^{-s r}) evaluated at the roots the judge returns, its transfer
function (i w I - A_e - A2 e^{-i w r})^{-1} B2 on a dense grid (a lower bound of the true
gain, so the certified gamma must lie above it), and the plant and the estimator simulated
as one coupled system (x - x^ must equal the error system's own trajectory).
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

import krasovskii as kr
from krasovskii._interface.cli import main

R = 0.3
A1 = np.array([[-3.0, 4.0], [2.0, 0.0]])
A2 = np.array([[0.0, 0.0], [1.0, 0.0]])
CY = np.array([[0.0, 7.0]])
#: PIETOOLS' library (examples_DDE_library_PIETOOLS.m, Hinf estimator Example 1)
PIETOOLS_GAMMA = 0.2357


@pytest.fixture(scope="module")
def fattouh():
    return kr.read_system_file(kr.example_path("fattouh_estimator"))


@pytest.fixture(scope="module")
def design(fattouh):
    return kr.design_estimator(fattouh.problem, R)


def _sigma(L, w):
    """sigma_max of the error system's transfer function w -> z - z^ at i w, by hand."""
    Ae = A1 - L @ CY
    s = 1j * w
    G = np.linalg.solve(s * np.eye(2) - Ae - A2 * np.exp(-s * R), np.eye(2))  # C1 = B2 = I
    return np.linalg.norm(G, 2)


def _grid_gain(L):
    """The largest sigma on a dense grid, refined around its best point (a lower bound)."""
    ws = np.concatenate([[0.0], np.logspace(-3, 4, 6000)])
    vals = np.array([_sigma(L, w) for w in ws])
    k = int(np.argmax(vals))
    lo, hi = ws[max(k - 1, 0)], ws[min(k + 1, ws.size - 1)]
    ref = minimize_scalar(lambda w: -_sigma(L, w), bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-10})
    return max(vals[k], -ref.fun)


# ------------------------------------------------------------------ the model
def test_the_file_reads_the_measurement_and_the_problem_carries_it(fattouh):
    m = fattouh.measurement
    assert isinstance(m, kr.Measurement) and m.ny == 1
    assert np.array_equal(m.C1, CY) and not m.C2.any() and not m.D2.any()
    assert m.C3.shape == (1, 2) and m.D2.shape == (1, 2)  # rho = 1 (the constant basis)
    assert fattouh.problem.measurement is m or np.array_equal(fattouh.problem.measurement.C1, CY)
    assert kr.Measurement(C2=[[1.0, 2.0]]).ny == 1


def test_the_error_system_is_written_out(fattouh):
    L = np.array([[1.5], [-2.0]])
    e = kr.estimator_error_system(fattouh.system, fattouh.measurement, L)
    assert np.array_equal(e.A1, A1 - L @ CY) and np.array_equal(e.A2, A2)
    assert np.array_equal(e.B2, np.eye(2)) and np.array_equal(e.C1, np.eye(2))
    assert e.p == 0 and not e.A3.any()


@pytest.mark.parametrize("kwargs, pattern", [
    ({}, r"^measurement: expected at least one of C1, C2, C3, D2"),
    ({"C1": [[1.0, 2.0, 3.0]]}, r"^measurement\.C1: expected shape \(1, 2\)"),
    ({"C1": [[1.0, 0.0]], "C2": [[1.0, 0.0], [0.0, 1.0]]}, r"^measurement\.C2: expected shape"),
    ({"C1": [[1.0, 0.0]], "C3": [[1.0]]}, r"^measurement\.C3: expected shape \(1, 2\)"),
    ({"C1": [[1.0, 0.0]], "D2": [[1.0]]}, r"^measurement\.D2: expected shape \(1, 2\)"),
    ({"C1": [["a", 0.0]]}, r"^measurement\.C1: expected numeric entries"),
    ({"C1": [[np.inf, 0.0]]}, r"^measurement\.C1: "),
    ({"C1": np.zeros((0, 2))}, r"^measurement\.C1: expected at least one row"),
])
def test_bad_measurements_are_one_line_errors_naming_the_field(fattouh, kwargs, pattern):
    with pytest.raises(kr.ValidationError) as exc:
        kr.Measurement(**kwargs).for_system(fattouh.system)
    msg = str(exc.value)
    assert re.search(pattern, msg) and "\n" not in msg, msg


# ------------------------------------------------------------------ the design
def test_the_design_is_certified_and_the_error_system_stable_by_its_roots(design):
    res = design
    assert res.status == kr.Status.CERTIFIED and res.certified, res.why
    assert res.L.shape == (2, 1) and res.degree == 0
    assert res.gamma == min(g for g in (res.gamma_design, res.gamma_analysis) if g is not None)
    # the roots of the error system satisfy the characteristic equation written by hand
    sp = kr.spectrum(res.error_system, R, count=6)
    assert sp.complete and sp.abscissa < 0 and res.error_abscissa == pytest.approx(sp.abscissa)
    Ae = A1 - res.L @ CY
    for s in sp.roots:
        M = s * np.eye(2) - Ae - A2 * np.exp(-s * R)
        sv = np.linalg.svd(M, compute_uv=False)
        assert sv[-1] <= 1e-9 * sv[0], (s, sv)
    # more than a stabilising observer: the plant itself is unstable (x' = A1 x + A2 x(t-r))
    assert kr.spectral_abscissa(kr.DelaySystem(A1=A1, A2=A2), R) > 0.5


def test_the_true_gain_is_below_the_certified_gamma(design):
    res = design
    grid = _grid_gain(res.L)
    assert grid <= res.error_l2_gain * (1 + 1e-9)  # the grid is a lower bound of the gain
    assert grid >= res.error_l2_gain * (1 - 1e-6)  # and the judge found the peak
    assert res.error_l2_gain <= res.gamma * (1 + 1e-9)
    # the published operator-valued design is better or equal; ours within 15 %
    assert PIETOOLS_GAMMA <= res.gamma <= 1.15 * PIETOOLS_GAMMA


def test_tuning_and_degree_can_only_lower_gamma(fattouh, design):
    tuned = kr.design_estimator(fattouh.problem, R, tune=True)
    assert tuned.certified and tuned.gamma <= design.gamma * (1 + 1e-9)
    assert tuned.error_l2_gain <= tuned.gamma * (1 + 1e-9)
    # within a gain bound too (the search starts from the untuned bounded design)
    start = kr.design_estimator(fattouh.problem, R, gain_bound=1000.0)
    tuned = kr.design_estimator(fattouh.problem, R, tune=True, gain_bound=1000.0)
    assert tuned.certified and tuned.gamma <= start.gamma * (1 + 1e-9)
    assert tuned.error_l2_gain <= tuned.gamma * (1 + 1e-9)
    assert np.linalg.norm(tuned.L, 2) < 1000.0
    auto = kr.design_estimator(fattouh.problem, R, degree="auto")
    assert auto.certified and auto.gamma <= design.gamma * (1 + 1e-9)
    assert auto.degrees_tried[0] == 0 and auto.degree in auto.degrees_tried
    assert auto.error_l2_gain <= auto.gamma * (1 + 1e-9)


def test_a_gain_bound_holds_and_costs_gamma(fattouh, design):
    kappa = 5.0
    res = kr.design_estimator(fattouh.problem, R, gain_bound=kappa)
    assert res.certified, res.why
    assert np.linalg.norm(res.L, 2) < kappa
    assert "(E8)" in res.equations and res.tuning["gain_bound"] == kappa
    assert res.error_l2_gain <= res.gamma * (1 + 1e-9)
    assert _grid_gain(res.L) <= res.gamma


def test_the_simulated_error_is_the_difference_of_plant_and_estimate(fattouh, design):
    res = design
    T = 3.0
    sim = res.simulate(T, history=[1.0, -0.5])
    # the plant and the estimator as one coupled system (no control input: K is 0 x 2)
    loop = kr.observer_loop(fattouh.system, fattouh.measurement, np.zeros((0, 2)), res.L)
    w = lambda t: np.array([np.sin(3 * t), np.cos(t)])  # noqa: E731
    both = kr.simulate(loop, R, T, history=[1.0, -0.5, 0.0, 0.0], t_eval=sim.t)
    # the plant is unstable (|x| ~ 50 at T) and the observer stiff (L Cy ~ 350): the
    # difference is held relative to the size of the states (the integrator keeps ~1e-7)
    size = np.abs(both.x).max()
    assert size > 10
    assert np.abs(both.x[:, :2] - both.x[:, 2:] - sim.x).max() <= 1e-6 * size
    # with a disturbance too, and the error decays by its abscissa when w = 0
    sim_w = res.simulate(T, w=w, history=0.0)
    both_w = kr.simulate(loop, R, T, w=w, history=0.0, t_eval=sim_w.t)
    assert np.abs(both_w.x[:, :2] - both_w.x[:, 2:] - sim_w.x).max() <= \
        1e-6 * np.abs(both_w.x).max()
    assert np.linalg.norm(sim.x[-1]) < 1e-3 * np.linalg.norm(sim.x[0])


# ------------------------------------------------------------------ refusals and statuses
def test_an_undetectable_measurement_gives_no_certified_gain():
    # Example 4.2.1 measuring y = x1: no constant L makes the error system stable (a
    # direct search of the abscissa over L ends at +0.368, docs/pages/estimators.md)
    f = kr.read_system_file(kr.example_path("example_4_2_1"))
    res = kr.design_estimator(f.problem, 1.0, measurement=kr.Measurement(C1=[[1.0, 0.0]]))
    assert res.status != kr.Status.CERTIFIED and res.L is None and not res.certified
    assert res.why and res.to_dict()["L"] is None


def test_refusals_are_one_line_errors(fattouh):
    bare = kr.DelaySystem(A1=A1, A2=A2, B2=np.eye(2), C1=np.eye(2))
    with pytest.raises(kr.ValidationError, match=r"^measurement: expected a Measurement"):
        kr.design_estimator(bare, R)
    with pytest.raises(kr.ValidationError, match=r"^C1: .*no output z"):
        kr.design_estimator(kr.DelaySystem(A1=A1, B2=np.eye(2)), R,
                            measurement=kr.Measurement(C1=CY))
    with pytest.raises(kr.ValidationError, match=r"^B2: .*no disturbance w"):
        kr.design_estimator(kr.DelaySystem(A1=A1, C1=np.eye(2)), R,
                            measurement=kr.Measurement(C1=CY))
    with pytest.raises(kr.ValidationError, match=r"^eta1, eta2, eps: .*\(E5\)"):
        kr.design_estimator(fattouh.problem, R, tune=kr.TuningOptions(search=False, eta1=-1.0))
    with pytest.raises(kr.ValidationError, match=r"^gain_bound: expected a positive number"):
        kr.design_estimator(fattouh.problem, R, gain_bound=0.0)
    two = kr.DelaySystem(A1=A1, A2=A2, B2=np.eye(2), C1=np.eye(2),
                         delays=[kr.DelayTerm(at="r/2", A=np.eye(2))])
    with pytest.raises(kr.UnsupportedModelError, match=r"^the estimator design: "):
        kr.design_estimator(two, R, measurement=kr.Measurement(C1=CY))


# ------------------------------------------------------------------ the command line
def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_estimate_prints_the_keys(capsys, design):
    code, out, err = _run(capsys, "estimate", "fattouh_estimator", "--json")
    assert code == 0, err
    d = json.loads(out)
    for key in ("L", "gamma", "certified", "error_abscissa", "error_l2_gain", "degree"):
        assert key in d, key
    assert d["certified"] is True and d["degree"] == 0 and d["delay"] == R
    assert d["gamma"] == pytest.approx(design.gamma, rel=1e-6)
    assert np.asarray(d["L"]).shape == (2, 1)
    code, out, err = _run(capsys, "estimate", "fattouh_estimator", "--gain-bound", "5")
    assert code == 0 and "H-infinity estimator" in out and "(E8)" in out


def _file(tmp_path, table: str, system=None) -> str:
    p = tmp_path / "f.toml"
    system = system or ("[system]\nA1 = [[-3, 4], [2, 0]]\nA2 = [[0, 0], [1, 0]]\n"
                        "B2 = [[1, 0], [0, 1]]\nC1 = [[1, 0], [0, 1]]\n")
    # a top-level key (not a table) must come before the first table
    p.write_text(table + system if not table.startswith("[") else system + table)
    return str(p)


@pytest.mark.parametrize("table, pattern", [
    ("[measurement]\nC1 = [[0, 7, 1]]\n", r"measurement\.C1: expected shape \(1, 2\)"),
    ("[measurement]\nC1 = [[0, 7]]\nC2 = [[1]]\n", r"measurement\.C2: expected shape \(1, 2\)"),
    ("[measurement]\nC1 = [[0, 7]]\nC3 = [[1, 2, 3]]\n", r"measurement\.C3: expected shape"),
    ("[measurement]\nC1 = [[0, 7]]\nD2 = [[1]]\n", r"measurement\.D2: expected shape \(1, 2\)"),
    ("[measurement]\nC1 = [[0, \"x\"]]\n", r"measurement\.C1: expected numeric entries"),
    ("[measurement]\nC1 = [[0, 7]]\nC4 = [[1, 0]]\n", r"measurement\.C4: unknown field"),
    ("[measurement]\nC3_tau = [[\"1\", \"0\"]]\n", r"measurement\.C3_tau: unknown field"),
    ("[measurement]\n", r"measurement: expected at least one of C1, C2, C3, D2"),
    ("measurement = 3\n", r"measurement: expected a table"),
    ("[measurement]\nC1 = [[0, 1e400]]\n", r"measurement\.C1"),
])
def test_bad_measurement_tables_exit_2_naming_the_field(tmp_path, capsys, table, pattern):
    code, out, err = _run(capsys, "estimate", _file(tmp_path, table), "--delay", "0.3")
    assert code == 2 and out == "", (code, out, err)
    assert err.startswith("krasovskii: error: ") and err.count("\n") == 1, err
    assert re.search(pattern, err), err


def test_estimate_refuses_files_it_cannot_design_for(tmp_path, capsys):
    code, out, err = _run(capsys, "estimate", "example_4_2_1", "--delay", "1")
    assert code == 2 and "no [measurement] table" in err and err.count("\n") == 1
    plain = "[system]\nA1 = [[-1]]\nC1 = [[1]]\n"
    code, out, err = _run(capsys, "estimate", _file(tmp_path, "[measurement]\nC1 = [[1]]\n",
                                                    plain), "--delay", "1")
    assert code == 2 and "B2: " in err and "no disturbance w" in err
    two = ("[system]\nA1 = [[-1]]\nB2 = [[1]]\nC1 = [[1]]\n[[delay]]\nat = 0.5\nA = [[0.1]]\n"
           "[measurement]\nC1 = [[1]]\n")
    (tmp_path / "two.toml").write_text(two)
    code, out, err = _run(capsys, "estimate", str(tmp_path / "two.toml"), "--delay", "1")
    assert code == 2 and "the estimator design" in err and err.count("\n") == 1
