"""Closed loops on the command line (issue 9): --gain / --gain-file on every system command,
``synthesize --save``, ``l2gain`` and its sigma plot, whole conjugate pairs in ``roots``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

from krasovskii._interface.cli import main
from krasovskii._interface.files import example_path

K_PAPER = "[[1.7839, -6.3792]]"  # the paper's gain of Example 4.2.1


def run(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def run_json(capsys, *args):
    code, out, err = run(capsys, *args, "--json")
    assert code == 0, err
    assert out.count("\n") == 1
    return json.loads(out), err


def one_line_error(code, out, err, pattern):
    import re
    assert code == 2, (code, err)
    assert out == ""
    assert err.startswith("krasovskii: error:") and err.count("\n") == 1, err
    assert "Traceback" not in err
    assert re.search(pattern, err), err


# ------------------------------------------------------------------ an independent G(i w)
def _sigma_max_independent(path, K, r, w):
    """sigma_max G(i w) of Example 4.2.1's closed loop from the TOML's numbers alone.

    Basis m = [1, 10 e^tau sin 20 tau, 10 e^tau cos 20 tau], so
    J(s) = int_{-r}^0 e^{s tau} m(tau) dtau follows from E(a) = (1 - e^{-a r}) / a with
    e^tau sin 20 tau = Im e^{(1 + 20 i) tau}; A(s) = A1 + B1 K + A2 e^{-s r} + sum J_i A3_i,
    C(s) likewise, G = C (sI - A)^{-1} B2 + D2.
    """
    d = tomllib.loads(Path(path).read_text())
    S, ker = d["system"], d["kernel"]
    assert ker["basis"] == ["1", "10*exp(tau)*sin(20*tau)", "10*exp(tau)*cos(20*tau)"]
    A1, A2, B1, B2 = (np.array(S[k], float) for k in ("A1", "A2", "B1", "B2"))
    C1, C2, D1, D2 = (np.array(S[k], float) for k in ("C1", "C2", "D1", "D2"))
    A3, C3 = np.array(ker["A3"], float), np.array(ker["C3"], float)
    K = np.array(K, float)
    n = A1.shape[0]
    s = 1j * np.asarray(w, float)

    def E(a):
        return (1 - np.exp(-a * r)) / a

    ep, em = E(s + 1 + 20j), E(s + 1 - 20j)
    safe = np.where(s == 0, 1.0, s)
    J = [np.where(s == 0, r, (1 - np.exp(-safe * r)) / safe),  # int e^{s tau} = r at s = 0
         10 * (ep - em) / 2j, 10 * (ep + em) / 2]
    z = np.exp(-s * r)[:, None, None]
    A = (A1 + B1 @ K)[None] + A2[None] * z
    C = (C1 + D1 @ K)[None] + C2[None] * z
    for i in range(3):
        A = A + J[i][:, None, None] * A3[None, :, i * n:(i + 1) * n]
        C = C + J[i][:, None, None] * C3[None, :, i * n:(i + 1) * n]
    G = C @ np.linalg.solve(s[:, None, None] * np.eye(n)[None] - A, B2[None]) + D2[None]
    return np.linalg.svd(G, compute_uv=False)[:, 0]


def test_l2gain_of_the_paper_gain_matches_an_independent_frequency_grid(capsys):
    d, _ = run_json(capsys, "l2gain", "example_4_2_1", "--delay", "1", "--gain", K_PAPER)
    assert set(d) >= {"l2_gain", "peak_frequency", "limit_gain", "stable"}
    assert d["stable"] is True
    from krasovskii._paper import EXAMPLE_4_2_1
    assert abs(d["l2_gain"] - EXAMPLE_4_2_1["closed_loop_l2_gain_independent"]) < 1e-4
    # independent: sigma_max on a fine grid (the ripple has period 2 pi / r; 600 points per
    # period), and the limit sigma_max(D2) from the matrix itself
    w = np.arange(0.0, 2000.0, 2 * np.pi / 600)
    sig = _sigma_max_independent(example_path("example_4_2_1"), json.loads(K_PAPER), 1.0, w)
    assert sig.max() <= d["l2_gain"] * (1 + 1e-9)   # a supremum is never below a sample
    assert sig.max() >= d["l2_gain"] - 2e-6          # and the grid comes close to it
    assert abs(w[np.argmax(sig)] - d["peak_frequency"]) < 0.1
    D2 = np.array(tomllib.loads(example_path("example_4_2_1").read_text())["system"]["D2"])
    assert d["limit_gain"] == pytest.approx(np.linalg.svd(D2, compute_uv=False)[0], rel=1e-12)
    assert d["limit_gain"] < d["l2_gain"]


def test_l2gain_open_loop_is_unstable(capsys):
    d, _ = run_json(capsys, "l2gain", "example_4_2_1", "--delay", "1")
    assert d["stable"] is False and d["l2_gain"] is None  # inf -> null
    assert d["spectral_abscissa"] > 0


def test_save_then_gain_file_everywhere(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    d, err = run_json(capsys, "synthesize", "example_4_2_1", "--delay", "1", "--save", "K.json")
    assert "wrote the gain K.json" in err
    saved = json.loads((tmp_path / "K.json").read_text())
    assert saved["format"] == "krasovskii-gain/1"
    assert saved["K"] == d["K"] and saved["gamma"] == d["gamma"] and saved["delay"] == 1.0
    assert saved["file"].endswith("example_4_2_1.toml")
    # the delay comes from the gain file; the closed loop is stable and the LMIs hold
    st, _ = run_json(capsys, "stability", "example_4_2_1", "--gain-file", "K.json")
    assert st["delay"] == 1.0 and st["feasible"] is True and st["K"] == saved["K"]
    assert st["spectral_abscissa"] == pytest.approx(d["closed_loop_abscissa"], abs=1e-9)
    l2, _ = run_json(capsys, "l2gain", "example_4_2_1", "--gain-file", "K.json")
    assert l2["gamma"] == saved["gamma"] >= l2["l2_gain"]
    assert l2["l2_gain"] == pytest.approx(d["closed_loop_l2_gain"], rel=1e-9)
    ro, _ = run_json(capsys, "roots", "example_4_2_1", "--gain-file", "K.json", "--count", "2")
    assert ro["abscissa"] == pytest.approx(d["closed_loop_abscissa"], abs=1e-9)
    di, _ = run_json(capsys, "dissipativity", "example_4_2_1", "--gain-file", "K.json")
    assert di["certified"] is True and di["gamma"] >= l2["l2_gain"]
    si, _ = run_json(capsys, "simulate", "example_4_2_1", "--gain-file", "K.json",
                     "--until", "5", "--history", "[1, -1]")
    assert si["K"] == saved["K"]
    sw, _ = run_json(capsys, "sweep", "example_4_2_1", "--gain-file", "K.json", "--from", "0.9",
                     "--to", "1.1", "--grid", "5", "--tol", "1e-2", "--judge", "spectral")
    assert sw["intervals"] and sw["intervals"][0][0] == 0.9


def test_closed_loop_table_prints_K_as_a_pasteable_matrix(capsys):
    code, out, err = run(capsys, "synthesize", "example_4_2_1", "--delay", "1")
    assert code == 0, err
    row = next(ln for ln in out.splitlines() if ln.startswith("K "))
    K_text = json.loads(row.split(None, 1)[1])  # "[[1.78, -6.36]]" is JSON, no numpy repr
    d, _ = run_json(capsys, "synthesize", "example_4_2_1", "--delay", "1")
    assert np.allclose(K_text, d["K"], rtol=1e-5)
    code, out, err = run(capsys, "stability", "example_4_2_1", "--gain", K_PAPER)
    assert "K = [[1.7839, -6.3792]]" in out


# ------------------------------------------------------------------ bad gains
@pytest.mark.parametrize("args, pattern", [
    (["--gain", "[[1, 2, 3]]"], r"--gain: expected a 1 x 2 matrix \(inputs x states\)"),
    (["--gain", "[[1], [2]]"], r"--gain: expected a 1 x 2 matrix .*got shape 2 x 1"),
    (["--gain", "[[1, \"a\"]]"], r"--gain: expected a numeric 1 x 2 matrix"),
    (["--gain", "[[1, \"2\"]]"], r"--gain: expected a numeric 1 x 2 matrix"),
    (["--gain", "[[true, 2]]"], r"--gain: expected a numeric 1 x 2 matrix"),
    (["--gain", "nope"], r"--gain: expected a JSON array"),
    (["--gain-file", "{missing}"], r"--gain-file: .*missing\.json: no such file"),
    (["--gain-file", "{notjson}"], r"--gain-file: .*notjson\.json: not JSON"),
    (["--gain-file", "{nokey}"], r"--gain-file: .*nokey\.json: expected a JSON object with a key \"K\""),
    (["--gain-file", "{badshape}"], r"--gain-file: .*badshape\.json: K: expected a 1 x 2 matrix"),
    (["--gain", K_PAPER, "--gain-file", "{nokey}"], r"not allowed with argument"),
])
@pytest.mark.parametrize("command", ["stability", "roots", "l2gain", "dissipativity"])
def test_bad_gains_are_one_line_errors_naming_the_flag(tmp_path, capsys, command, args, pattern):
    files = {"missing": tmp_path / "missing.json", "notjson": tmp_path / "notjson.json",
             "nokey": tmp_path / "nokey.json", "badshape": tmp_path / "badshape.json"}
    files["notjson"].write_text("K = [[1, 2]]\n")
    files["nokey"].write_text('{"gain": [[1, 2]]}')
    files["badshape"].write_text('{"K": [[1, 2, 3]]}')
    args = [a.format(**{k: str(v) for k, v in files.items()}) for a in args]
    code, out, err = run(capsys, command, "example_4_2_1", "--delay", "1", *args)
    one_line_error(code, out, err, pattern)


def test_gain_on_a_system_without_input(capsys):
    code, out, err = run(capsys, "stability", "example_4_1", "--delay", "0.13", "--gain", "[[1]]")
    one_line_error(code, out, err, r"--gain: the system has no control input")


# ------------------------------------------------------------------ roots: whole pairs
def _assert_whole_pairs(roots):
    z = [complex(a, b) for a, b in roots]
    for i, w in enumerate(z):
        if w.imag != 0:
            assert any(abs(v - w.conjugate()) < 1e-9 * max(1, abs(w)) for v in z), \
                f"lone complex root {w} in {z}"


@pytest.mark.parametrize("count", [1, 2, 3, 4, 12])
def test_roots_count_never_cuts_a_conjugate_pair(capsys, count):
    d, _ = run_json(capsys, "roots", "example_4_2_1", "--delay", "1", "--gain", K_PAPER,
                    "--count", count)
    assert len(d["roots"]) in (count, count + 1)
    _assert_whole_pairs(d["roots"])
    if count == 12:  # the 12th root is the upper half of a pair: 13 listed
        assert len(d["roots"]) == 13
    # rightmost first, and the list is the prefix of a longer one (no root skipped)
    longer, _ = run_json(capsys, "roots", "example_4_2_1", "--delay", "1", "--gain", K_PAPER,
                         "--count", count + 4)
    assert np.allclose(d["roots"], longer["roots"][:len(d["roots"])], rtol=1e-9, atol=1e-12)


@pytest.mark.plot
def test_roots_plot_and_written_paths(tmp_path, capsys):
    png = tmp_path / "roots.png"
    code, out, err = run(capsys, "roots", "example_4_2_1", "--delay", "1", "--gain", K_PAPER,
                         "--count", "12", "--plot", png)
    assert code == 0, err
    assert png.stat().st_size > 10_000
    assert err.strip() == f"krasovskii: wrote the roots plot {png}"


@pytest.mark.plot
def test_plot_roots_draws_whole_pairs_and_the_abscissa_in_the_title():
    from dataclasses import replace

    from krasovskii._interface.plot import plot_roots
    from krasovskii._interface.files import read_system_file
    from krasovskii._judges.spectrum import spectrum
    s = read_system_file(example_path("example_4_2_1")).system.closed_loop(json.loads(K_PAPER))
    res = spectrum(s, 1.0, count=12)
    lone = replace(res, roots=res.roots[:4], residuals=res.residuals[:4])  # cuts a pair
    ax = plot_roots(lone, K=json.loads(K_PAPER))
    pts = ax.collections[0].get_offsets()
    assert len(pts) == 5  # the partner of the 4th root is drawn
    title = ax.get_title()
    assert f"abscissa {res.abscissa:+.4g}" in title and "r = 1" in title
    assert "K = [[1.7839, -6.3792]]" in title


# ------------------------------------------------------------------ the sigma plot
@pytest.mark.plot
def test_l2gain_plot_shows_gamma_and_the_floor(tmp_path, capsys):
    gain = tmp_path / "K.json"
    gain.write_text(json.dumps({"K": json.loads(K_PAPER), "gamma": 0.27078, "delay": 1.0}))
    png = tmp_path / "sigma.png"
    code, out, err = run(capsys, "l2gain", "example_4_2_1", "--gain-file", gain, "--plot", png)
    assert code == 0, err
    assert png.stat().st_size > 20_000 and f"wrote the sigma plot {png}" in err
    assert "gamma 0.27078 >= L2 gain" in out


@pytest.mark.plot
def test_plot_sigma_lines():
    from krasovskii._interface.files import read_system_file
    from krasovskii._interface.plot import plot_sigma
    from krasovskii._judges.frequency import l2_gain
    s = read_system_file(example_path("example_4_2_1")).system.closed_loop(json.loads(K_PAPER))
    res = l2_gain(s, 1.0)
    ax = plot_sigma(s, 1.0, res, gamma=0.27078, points=400)
    assert ax.get_xscale() == "log"
    levels = {round(float(ln.get_ydata()[0]), 6) for ln in ax.get_lines()
              if len(set(np.ravel(ln.get_ydata()))) == 1 and len(ln.get_ydata()) == 2}
    assert {round(res.gain, 6), round(res.limit, 6), 0.27078} <= levels
    labels = " ".join(t.get_text() for t in ax.get_legend().get_texts())
    assert "floor" in labels and "certified" in labels and "L2 gain" in labels
    # the curve never rises above the gain (the gain is its supremum)
    curve = max(ax.get_lines(), key=lambda ln: len(ln.get_xdata()))
    assert np.nanmax(curve.get_ydata()) <= res.gain * (1 + 1e-9)
    assert math.isclose(curve.get_xdata()[0], 1e-3)
