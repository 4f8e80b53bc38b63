"""Charts and Monte Carlo populations on a system file with several delays (issue 17).

``chart`` on ``two_delays.toml`` over r and the entry A1[2,2] = -a of the lag factor: the
characteristic function factors into (s^2 + 0.8 s e^{-s r} + 4)(s + a + 1.72 e^{-s r/2}),
so the stable cells are known in closed form for every a
(:func:`krasovskii._paper.exact_windows_two_delays` with that a); the LMI-certified cells
must be stable ones.  ``montecarlo`` on the same file with an uncertainty on A1[2,2]: the
samples are computed (their perturbed closed loops' gains by the roots), the nominal gain is
the reference of :mod:`krasovskii._paper`, and the certified robust gamma is absent with
the reason (the robust LMIs do not handle several delays), never a number.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from krasovskii import _paper as paper
from krasovskii._interface.cli import main
from krasovskii._interface.files import example_path

pytestmark = pytest.mark.dask

RS = [0.5, 1.5, 3.0, 3.18]
AS = [1.5, 1.0]  # a = -A1[2,2]


def _stable(r, a):
    wins = paper.exact_windows_two_delays(a=a, r_max=10.0)
    return any(lo < r < hi for lo, hi in wins)


def test_chart_on_two_delays_matches_the_closed_form(tmp_path, capsys):
    import xarray as xr
    out = tmp_path / "c.zarr"
    code = main(["chart", "two_delays", "--delay", f"{RS[0]}:{RS[-1]}:2", "--param",
                 "A1[2,2]=-1.5:-1.0:2", "--judge", "both", "--out", str(out), "--threads",
                 "1", "--no-progress", "--json"])
    assert code == 0, capsys.readouterr().err
    d = json.loads(capsys.readouterr().out)
    assert d["status"] == "computed" and d["unknown_points"] == 0
    # a second chart on the interior delays (the first had the ends only)
    out2 = tmp_path / "c2.zarr"
    assert main(["chart", "two_delays", "--delay", f"{RS[1]}:{RS[2]}:2", "--param",
                 "A1[2,2]=-1.5:-1.0:2", "--judge", "both", "--out", str(out2), "--threads",
                 "1", "--no-progress", "--json"]) == 0
    capsys.readouterr()
    seen = 0
    for store in (out, out2):
        ds = xr.open_zarr(store)
        for r in ds["r"].values:
            for c in ds["A1[2,2]"].values:
                cell = ds.sel({"r": r, "A1[2,2]": c})
                absc, cert = float(cell["abscissa"]), bool(cell["certified"])
                want = _stable(float(r), -float(c))
                assert (absc < 0) == want, (r, c, absc)
                assert not cert or want  # a certified cell is a stable one
                seen += 1
    assert seen == 8
    # the chart covers stable and unstable cells of both factors: (3.18, a = 1.5) is stable
    # only because the lag factor's margin grows with a
    assert _stable(3.18, 1.5) and not _stable(3.18, 1.0) and _stable(0.5, 1.0)


def test_montecarlo_on_two_delays_samples_and_reports_no_robust_gamma(tmp_path, capsys):
    text = example_path("two_delays").read_text()
    f = tmp_path / "two_delays_uncertain.toml"
    f.write_text(text + '\n[[uncertainty]]\non = "A1"\nG = [[0], [0], [0.2]]\n'
                 'H = [[0, 0, 1]]\nnorm_bound = true\n')
    out = tmp_path / "mc.zarr"
    code = main(["montecarlo", str(f), "--delay", "0.5", "--samples", "4", "--out", str(out),
                 "--threads", "1", "--no-progress", "--json"])
    assert code == 0, capsys.readouterr().err
    d = json.loads(capsys.readouterr().out)
    assert d["status"] == "computed" and d["not_stable_samples"] == 0
    assert d["certified_gamma"] is None  # NaN: not available for several delays
    assert d["nominal_l2_gain"] == pytest.approx(paper.TWO_DELAYS["l2_gain"], rel=1e-9)
    # each sample: A1[2,2] = -a = -1 + 0.2 delta; its gain by the closed form
    # |G(i w)| = sqrt(1 + 1/|f2(i w)|^2)/|f1(i w)| (a grid to 50, then a bounded search)
    import xarray as xr
    from scipy.optimize import minimize_scalar
    ds = xr.open_zarr(out)
    r = 0.5
    for k in range(4):
        a = 1.0 - 0.2 * float(ds["delta1_A1"].values[k].ravel()[0])

        def g(w):
            s = 1j * np.asarray(w, float)
            f1 = s * s + 0.8 * s * np.exp(-s * r) + 4
            f2 = s + a + 1.72 * np.exp(-s * r / 2)
            return np.sqrt(1 + 1 / np.abs(f2) ** 2) / np.abs(f1)
        ws = np.linspace(0, 50, 200_001)
        i = int(np.argmax(g(ws)))
        best = -minimize_scalar(lambda w: -g(w), bounds=(ws[i - 1], ws[i + 1]),
                                method="bounded", options={"xatol": 1e-12}).fun
        assert float(ds["l2_gain"].values[k]) == pytest.approx(best, rel=1e-8)
    assert math.isfinite(d["worst_abscissa"]) and d["worst_abscissa"] < 0
    assert main(["montecarlo", str(f), "--delay", "0.5", "--samples", "4", "--out", str(out),
                 "--threads", "1", "--no-progress"]) == 0
    text_out = capsys.readouterr().out
    assert "not available: the robust LMIs do not handle several delays yet" in text_out
