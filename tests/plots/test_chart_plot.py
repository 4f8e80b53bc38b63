"""The stability chart's picture reads at a glance (issue 19), checked on the artists.

An all-stable chart's colourbar has distinct round ticks (it read ``0.000`` four times);
a two-sided chart's levels are round numbers with 0 among them; the legend sits below the
axes, off the data; the certified cells' hatch is light and stays inside the stable region.
"""

import numpy as np
import pytest

pytestmark = pytest.mark.plot

xr = pytest.importorskip("xarray")


def _chart(a, cert=None, rs=None, ps=None):
    a = np.asarray(a, dtype=float)
    ps = np.linspace(0.3, 0.5, a.shape[0]) if ps is None else ps
    rs = np.linspace(0.1, 0.7, a.shape[1]) if rs is None else rs
    cert = np.zeros(a.shape, bool) if cert is None else cert
    return xr.Dataset({"abscissa": (("p", "r"), a), "certified": (("p", "r"), cert),
                       "degree": (("p", "r"), np.where(cert, 0, -1))},
                      coords={"p": ps, "r": rs})


def _colorbar(ax):
    cax = [other for other in ax.figure.axes if other is not ax]
    assert len(cax) == 1
    return cax[0]


def _hatched(ax):
    return [c for c in ax.collections if c.get_hatch() or any(getattr(c, "hatches", ()) or ())]


def _ticks(cax):
    ax = cax.yaxis
    ax.figure.canvas.draw()
    return [t.get_text() for t in ax.get_ticklabels() if t.get_text()]


def test_an_all_stable_chart_has_distinct_ticks_all_negative(tmp_path):
    from krasovskii._interface.chart_plot import plot_chart
    r, p = np.meshgrid(np.linspace(0.1, 0.2, 30), np.linspace(0.3, 0.35, 12))
    a = -0.12 + 0.5 * (r - 0.13) ** 2 + 1.2 * (p - 0.3)  # between -0.12 and -0.05
    ax = plot_chart(_chart(a), path=tmp_path / "stable.png")
    labels = _ticks(_colorbar(ax))
    assert len(labels) >= 4 and len(set(labels)) == len(labels), labels
    values = [float(s.replace("\u2212", "-")) for s in labels]
    assert max(values) <= 0.0 and min(values) <= a.min() + 1e-12
    # no colour of the unstable side: every level is at or below zero
    (cs,) = [c for c in ax.collections if hasattr(c, "levels")]
    assert np.all(np.asarray(cs.levels) <= 0.0)
    assert (tmp_path / "stable.png").read_bytes()[:4] == b"\x89PNG"


def test_a_two_sided_chart_has_round_levels_through_zero_and_the_legend_below():
    from krasovskii._interface.chart_plot import plot_chart
    r, p = np.meshgrid(np.linspace(0.05, 0.75, 60), np.linspace(0.295, 0.495, 11))
    a = 0.8 * np.sin(6 * r) ** 2 - 0.175 + 0.3 * (p - 0.295)
    cert = a < -0.01
    ax = plot_chart(_chart(a, cert, rs=r[0], ps=p[:, 0]))
    cs = [c for c in ax.collections if hasattr(c, "levels") and len(c.levels) > 3][0]
    levels = np.asarray(cs.levels)
    assert 0.0 in levels and levels[0] <= a.min() and levels[-1] >= a.max()
    # round numbers: each level a small multiple of its side's step
    for side in (levels[levels < 0], levels[levels > 0]):
        step = np.min(np.diff(np.concatenate([side, [0.0]]) if side[0] < 0 else
                              np.concatenate([[0.0], side])))
        assert np.allclose(side / step, np.round(side / step), atol=1e-9)
    labels = _ticks(_colorbar(ax))
    assert len(set(labels)) == len(labels) >= 8
    # the legend is below the axes: it covers none of the data
    fig = ax.figure
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legend = ax.get_legend()
    assert legend is not None
    assert legend.get_window_extent(renderer).y1 < ax.get_window_extent(renderer).y0
    texts = [t.get_text() for t in legend.get_texts()]
    assert "abscissa = 0" in texts and any(t.startswith("LMI certified") for t in texts)
    # the hatch is light and clipped to the stable region
    hatched = _hatched(ax)
    assert len(hatched) == 1
    assert hatched[0].get_clip_path() is not None
    assert hatched[0].get_edgecolor()[0][3] < 1.0


def test_a_flat_chart_and_a_single_row_still_draw():
    from krasovskii._interface.chart_plot import plot_chart
    ax = plot_chart(_chart(np.full((4, 5), -0.25)))
    labels = _ticks(_colorbar(ax))
    assert len(set(labels)) == len(labels) >= 2
    row = np.array([[-0.2, -0.1, 0.05, 0.1]])
    ax = plot_chart(_chart(row, row < 0, ps=np.array([0.4])))
    labels = _ticks(_colorbar(ax))
    assert len(set(labels)) == len(labels) >= 3
    assert _hatched(ax)
