"""Issue 18's plots: ``kr.plot_h2`` (the H2 energy shaded under ||G(i w)||_F^2) and
``kr.plot_estimate`` (the states against their estimates), and the CLI's ``--plot``.

References are independent of the code drawn: the closed form of Gumussoy & Michiels for
||G||_2 of x' = -x(t - r) + 2 w, z = 2 x, the transfer function 4 / (s + e^{-s r}) written
out here, and the error system (E3) simulated on its own (not the 2n-state loop drawn).
"""

import math
from pathlib import Path

import numpy as np
import pytest

import krasovskii as kr

pytestmark = pytest.mark.plot

EXAMPLES = Path(kr.__file__).resolve().parent / "examples"
R = 0.5
CLOSED_FORM = 4.0 * math.sqrt((1 + math.sin(R)) / (2 * math.cos(R)))  # 3.6723795...


@pytest.fixture(scope="module")
def scalar():
    return kr.read_system_file(EXAMPLES / "h2_scalar.toml").system


@pytest.fixture(scope="module")
def fattouh():
    sf = kr.read_system_file(EXAMPLES / "fattouh_estimator.toml")
    return sf.problem, kr.design_estimator(sf.problem, 0.3)


def _polygon_area(ax):
    v = ax.collections[0].get_paths()[0].vertices
    x, y = v[:, 0], v[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1)))


def test_the_shaded_area_is_the_h2_energy(scalar, tmp_path):
    assert abs(CLOSED_FORM - 3.6723795) < 1e-7
    ax = kr.plot_h2(scalar, R, path=tmp_path / "h2.png")
    shaded = _polygon_area(ax) / math.pi  # from the drawn polygon, in (w, ||G||_F^2)
    assert shaded == pytest.approx(CLOSED_FORM ** 2, rel=1e-3)
    assert shaded <= CLOSED_FORM ** 2  # the grid leaves out [0, w0) and its top's tail
    w, f = ax.lines[0].get_data()
    s = 1j * np.asarray(w)
    exact = np.abs(4.0 / (s + np.exp(-s * R))) ** 2
    assert np.max(np.abs(f - exact) / exact) < 1e-10
    assert w[0] <= 1e-4 and w[-1] >= 1e3
    text = ax.get_legend().get_texts()
    assert any("3.6723795" in t.get_text() for t in text)
    assert (tmp_path / "h2.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_bound_is_in_the_legend_and_the_title(scalar):
    ax = kr.plot_h2(scalar, R, bound=3.7)
    assert any("certified bound 3.7" in t.get_text() for t in ax.get_legend().get_texts())
    assert "3.7" in ax.get_title()


def test_no_finite_norm_no_plot(scalar):
    unstable = kr.DelaySystem(A1=[[0.5]], A2=[[0.0]], B2=[[1.0]], C1=[[1.0]])
    with pytest.raises(kr.KrasovskiiError, match="no finite H2 norm"):
        kr.plot_h2(unstable, R)


def test_the_estimates_converge_to_the_states(fattouh, tmp_path):
    problem, res = fattouh
    fig = kr.plot_estimate(res, problem, path=tmp_path / "est.png")
    n = 2
    assert len(fig.axes) == n + 1
    err = []
    for i, ax in enumerate(fig.axes[:n]):
        (t, x), (_, xh) = (line.get_data() for line in ax.lines[:2])
        assert ax.lines[1].get_linestyle() == "--"
        err.append(np.asarray(x) - np.asarray(xh))
    e = np.linalg.norm(np.array(err), axis=0)
    T = float(t[-1])
    decay = math.exp(res.error_abscissa * T)  # the error system's decay over [0, T]
    assert e[0] == pytest.approx(math.sqrt(2))  # x = 1, x^ = 0 at t = 0
    assert e[-1] < 10 * decay * e[0] and e[-1] < 1e-3 * e[0]
    # the drawn error is the error system (E3) simulated on its own from e = 1
    alone = res.simulate(T, w=kr.pulse(np.ones(2), width=T / 4), history=1.0)
    assert np.linalg.norm(alone.x[-1]) == pytest.approx(e[-1], rel=1e-3)
    assert (tmp_path / "est.png").stat().st_size > 1000


def test_an_estimator_needs_its_problem(fattouh):
    _, res = fattouh
    with pytest.raises(kr.ValidationError, match="problem"):
        kr.plot_estimate(res)


def test_the_cli_writes_the_pngs(tmp_path):
    from krasovskii._interface.cli import main
    h2 = tmp_path / "h2.png"
    assert main(["h2norm", str(EXAMPLES / "h2_scalar.toml"), "--plot", str(h2)]) == 0
    est = tmp_path / "est.png"
    assert main(["estimate", str(EXAMPLES / "fattouh_estimator.toml"), "--plot",
                 str(est)]) == 0
    for p in (h2, est):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["synthesize", str(EXAMPLES / "h2_scalar.toml"), "--plot",
                 str(tmp_path / "x.png")]) == 2


def test_output_feedback_plot_from_the_cli(tmp_path):
    from krasovskii._interface.cli import main
    of = tmp_path / "of.png"
    assert main(["synthesize", str(EXAMPLES / "example_4_2_1_output.toml"),
                 "--output-feedback", "--plot", str(of)]) == 0
    assert of.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
