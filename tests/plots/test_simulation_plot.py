"""``simulate --plot`` / ``kr.plot_simulation``: every signal on its own panel (issue 19).

The control u = K x had shared the states' axis (a spike near -9.5 flattened the states);
now it has a panel of its own, and so has the output z; each panel's curves are the
signals themselves (read back from the artists).
"""

import numpy as np
import pytest

import krasovskii as kr

pytestmark = pytest.mark.plot


@pytest.fixture(scope="module")
def tutorial():
    from pathlib import Path
    path = Path(__file__).resolve().parents[2] / "docs/pages/tutorial/fading_memory.toml"
    return kr.read_system_file(path).system


def _panels(fig):
    return {ax.get_ylabel(): ax for ax in fig.axes}


def test_the_control_has_its_own_panel_and_is_k_times_x(tutorial, tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    K = np.array([[-2.75157, -3.38118]])
    res = kr.simulate(tutorial, 1.0, 12.0, K=K, history=[1.0, 1.0])
    fig = kr.plot_simulation(tutorial, 1.0, res, K=K, path=tmp_path / "s.png")
    panels = _panels(fig)
    assert list(panels) == ["state x", "control u = K x", "output z"]
    (u_line,) = [ln for ln in panels["control u = K x"].get_lines() if len(ln.get_xdata()) > 2]
    assert np.allclose(u_line.get_ydata(), res.x @ K[0])
    # u(0) = K x(0) = -6.13: on its own axis, the states' axis spans the states only
    lo, hi = panels["state x"].get_ylim()
    assert lo > -2.0 and hi < 2.0 and u_line.get_ydata()[0] < -6.0
    x_lines = [ln for ln in panels["state x"].get_lines() if len(ln.get_xdata()) > 2]
    assert len(x_lines) == 2
    assert "K = [-2.7516, -3.3812]" in fig._suptitle.get_text()
    assert (tmp_path / "s.png").read_bytes()[:4] == b"\x89PNG"


def test_an_open_loop_without_output_has_the_state_panel_only(ex41_system):
    import matplotlib
    matplotlib.use("Agg")
    res = kr.simulate(ex41_system, 0.13, 3.0)
    fig = kr.plot_simulation(ex41_system, 0.13, res)
    assert list(_panels(fig)) == ["state x"]
    assert "open loop" in fig._suptitle.get_text()
