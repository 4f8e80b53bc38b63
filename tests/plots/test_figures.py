"""The report's figures draw what their captions say (read back from the matplotlib
artists, not from pixels)."""

import numpy as np
import pytest

from krasovskii._errors import ValidationError
from krasovskii._interface import figures
from krasovskii._interface.files import example_path, read_system_file
from krasovskii._paper import EXAMPLE_4_2_1, EXAMPLE_4_2_2, exact_intervals_4_1

pytestmark = pytest.mark.plot


@pytest.fixture(scope="module")
def ex41():
    return read_system_file(example_path("example_4_1")).system


def _legend(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_abscissa_chart(ex41, tmp_path):
    windows = exact_intervals_4_1(2)
    fig = figures.plot_abscissa_chart(ex41, 0.01, 0.75, windows=windows, degree=2, points=60,
                                      path=tmp_path / "c.png")
    ax = fig.axes[0]
    curve = next(line for line in ax.get_lines() if len(line.get_xdata()) > 2)
    r, a = curve.get_xdata(), curve.get_ydata()
    assert np.all(np.diff(r) > 0) and np.all(np.isfinite(a))
    # the curve crosses zero exactly at the exact window ends (a root at s = 0 there)
    for lo, hi in windows:
        assert abs(np.interp(lo, r, a)) < 1e-6 and abs(np.interp(hi, r, a)) < 1e-6
        assert np.interp(0.5 * (lo + hi), r, a) < 0
    # PAPER-NOTES: rightmost root -0.02208026 at r = 0.13 (on the curve's grid? interpolate)
    from krasovskii._paper import EXAMPLE_4_1
    assert abs(np.interp(0.13, r, a) - EXAMPLE_4_1["abscissa"][0.13]) < 5e-3
    spans = [p for p in ax.patches]
    assert len(spans) == 2
    legend = _legend(ax)
    assert any("degree 2" in t for t in legend)
    assert any("Re s = 0" in t for t in legend)
    assert (tmp_path / "c.png").read_bytes()[:4] == b"\x89PNG"


def test_sigma_figure_lines(tmp_path):
    s = read_system_file(example_path("example_4_2_1")).system
    K = np.array(EXAMPLE_4_2_1["K_paper"])
    fig = figures.sigma_figure(s, 1.0, K=K, gamma=0.2708, omegas=np.logspace(-1, 2, 200))
    ax = fig.axes[0]
    hlines = {round(float(line.get_ydata()[0]), 5) for line in ax.get_lines()
              if len(set(line.get_ydata())) == 1 and len(line.get_ydata()) == 2}
    assert 0.2708 in hlines
    assert round(float(np.linalg.norm(s.D2, 2)), 5) in hlines  # the floor
    # the title names K (as the one sigma plot writes a gain) and r
    assert "K = [[1.7839, -6.3792]]" in ax.get_title() and "r = 1" in ax.get_title()
    assert ax.get_xscale() == "log"
    # drawn by the public plot_sigma on the grid given (and the peak): the curve is the
    # closed loop's sigma_max, never above its L2 gain
    from krasovskii._judges.frequency import l2_gain
    lg = l2_gain(s.closed_loop(K), 1.0)
    curve = max(ax.get_lines(), key=lambda ln: len(ln.get_xdata()))
    assert len(curve.get_xdata()) == 201 and curve.get_xdata()[0] == pytest.approx(0.1)
    assert np.nanmax(curve.get_ydata()) == pytest.approx(lg.gain, rel=1e-9)
    assert round(lg.gain, 5) in hlines
    assert not ax.collections  # no band without an uncertainty
    with pytest.raises(ValidationError, match="disturbance"):
        figures.sigma_figure(read_system_file(example_path("example_4_1")).system, 0.13)


def test_sigma_figure_band_of_sampled_deltas(tmp_path):
    f = read_system_file(example_path("example_4_2_2"))
    K = np.array(EXAMPLE_4_2_2["K_paper"])
    gamma = EXAMPLE_4_2_2["gamma_paper"]  # the paper's robust bound for its K
    fig = figures.sigma_figure(f.system, 1.0, K=K, gamma=gamma, uncertainty=f.uncertainty,
                               samples=3, omegas=np.logspace(-1, 1.5, 120),
                               path=tmp_path / "s.png")
    ax = fig.axes[0]
    (band,) = ax.collections
    top = max(float(np.max(p.vertices[:, 1])) for p in band.get_paths())
    # every sampled Delta stays below the robust bound certified for all of them
    assert 0 < top < gamma
    legend = _legend(ax)
    assert any("3 sampled admissible" in t for t in legend)
    assert any(t.startswith("certified") and "every admissible" in t for t in legend)
    assert any("floor" in t and "nominal" in t for t in legend)
    assert ax.get_ylim()[1] >= top
    assert (tmp_path / "s.png").read_bytes()[:4] == b"\x89PNG"


def test_response_with_band_of_sampled_deltas(tmp_path):
    f = read_system_file(example_path("example_4_2_2"))
    K = np.array(EXAMPLE_4_2_2["K_paper"])
    fig = figures.plot_disturbance_response(f.system, 1.0, K, uncertainty=f.uncertainty,
                                            samples=3, T=12.0, path=tmp_path / "r.png")
    ax_w, ax_z = fig.axes[:2]
    assert len(ax_w.get_lines()) == 2  # w1, w2
    w1 = ax_w.get_lines()[0].get_ydata()
    assert w1.max() == pytest.approx(1.0, abs=1e-3)
    bands = ax_z.collections
    assert len(bands) == 2  # one band per output
    assert any("3 sampled admissible" in t for t in _legend(ax_z))
    assert "K = [3.2847, -16.774]" in fig.get_suptitle()


def test_the_roots_plot_labels_the_judges_verdict_not_the_sign(tmp_path):
    """A list of roots no count backs (complete False: the judge says "unknown") although its
    rightmost root is at -11.5; the legend must not read "stable"."""
    import matplotlib
    matplotlib.use("Agg")
    from krasovskii._interface.plot import plot_roots
    from krasovskii._judges.spectrum import SpectrumResult
    res = SpectrumResult(roots=np.array([-11.5 + 0j, -12.0 + 3j, -12.0 - 3j]), abscissa=-11.5,
                         dropped_spurious=0, residuals=np.full(3, 1e-16), N=40, r=1.0,
                         complete=False, verdict="unknown",
                         reason="no count of the roots right of -11.6 matched the list")
    assert res.verdict == "unknown"
    ax = plot_roots(res, path=tmp_path / "r.png")
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("(unknown)" in t for t in labels) and not any("stable" in t for t in labels)
