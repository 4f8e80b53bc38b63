"""The command line as a new user meets it (issue 9): bundled examples by name, help texts
with defaults, output paths checked before any work, progress bars, hints, start-up."""

from __future__ import annotations

import argparse
import io
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from krasovskii._interface.cli import build_parser, main
from krasovskii._tasks.options import TuningOptions

ROOT = Path(__file__).resolve().parents[2]
K_PAPER = "[[1.7839, -6.3792]]"


def run(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(code, out, err, pattern):
    assert code == 2, (code, err)
    assert out == ""
    assert err.startswith("krasovskii: error:") and err.count("\n") == 1, err
    assert re.search(pattern, err), err


# ------------------------------------------------------------------ examples
def test_examples_lists_every_bundled_file(capsys):
    code, out, err = run(capsys, "examples", "--json")
    assert code == 0, err
    rows = json.loads(out)["examples"]
    shipped = sorted(p.stem for p in (ROOT / "src" / "krasovskii" / "examples").glob("*.toml"))
    assert [r["name"] for r in rows] == shipped and len(shipped) >= 6
    for r in rows:
        assert Path(r["path"]).is_file() and Path(r["path"]).stem == r["name"]
        assert len(r["description"]) > 20 and "\n" not in r["description"]
    code, out, err = run(capsys, "examples")
    assert all(name in out for name in shipped)
    assert "Example 4.1" in out


def test_a_bundled_name_works_from_any_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "stability", "example_4_1", "--delay", "0.13", "--json")
    assert code == 0, err
    assert json.loads(out)["feasible"] is True
    code, out, err = run(capsys, "stability", "example_4_1.toml", "--delay", "0.13", "--json")
    assert code == 0 and json.loads(out)["feasible"] is True


def test_an_existing_path_wins_over_a_bundled_name(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "example_4_1").write_text("[system]\nA1 = [[-2.0]]\n")
    code, out, err = run(capsys, "roots", "example_4_1", "--delay", "1", "--count", "1",
                         "--json")
    assert code == 0, err
    assert json.loads(out)["abscissa"] == pytest.approx(-2.0, abs=1e-12)  # x' = -2 x


def test_unknown_file_names_the_bundled_examples(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "stability", "examples/example_4_1.toml", "--delay", "0.13")
    one_line_error(code, out, err, r"examples/example_4_1\.toml: no such file, nor a bundled "
                                   r"example .*example_4_2_1.*'krasovskii examples'")


# ------------------------------------------------------------------ help
def _subparsers():
    p = build_parser()
    sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    return p, sub.choices


def test_every_option_has_help_and_its_default():
    _, subs = _subparsers()
    missing = []
    for name, sp in subs.items():
        for a in sp._actions:
            if isinstance(a, argparse._HelpAction):
                continue
            flag = a.option_strings[0] if a.option_strings else a.dest
            if not a.help:
                missing.append(f"{name} {flag}: no help")
            elif a.option_strings and not isinstance(a, argparse._StoreTrueAction) \
                    and not a.required and "default" not in a.help:
                missing.append(f"{name} {flag}: no default in {a.help!r}")
            elif a.default not in (None, False):
                m = re.search(r"default: ([\w.+-]+)", a.help)
                said = m and (float(m.group(1)) == a.default if isinstance(a.default, (int, float))
                              else m.group(1) == str(a.default))
                if not said:
                    missing.append(f"{name} {flag}: default {a.default!r} not in {a.help!r}")
    assert not missing, "\n".join(missing)


def test_main_help_names_the_file_format_and_the_examples():
    p = subprocess.run([sys.executable, "-m", "krasovskii", "--help"], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 0 and p.stderr == ""
    assert "System files" in p.stdout and "krasovskii examples" in p.stdout
    for command in ("stability", "roots", "sweep", "l2gain", "examples", "synthesize"):
        assert re.search(rf"^\s+{command}\s", p.stdout, re.M), command


# ------------------------------------------------------------------ output paths first
def _forbid(monkeypatch, module, name):
    import importlib
    mod = importlib.import_module(module)

    def boom(*a, **k):  # pragma: no cover - reaching it is the failure
        raise AssertionError(f"{module}.{name} ran before the output path was checked")
    monkeypatch.setattr(mod, name, boom)


@pytest.mark.parametrize("args, module, name, pattern", [
    (["sweep", "example_4_1", "--from", "0.1", "--to", "0.2", "--plot", "{d}/no/such/x.png"],
     "krasovskii._tasks.sweep", "stability_intervals", r"--plot: .*the folder .*no/such does not exist"),
    (["roots", "example_4_1", "--delay", "0.3", "--plot", "{d}/no/x.png"],
     "krasovskii._judges.spectrum", "spectrum", r"--plot: .* does not exist"),
    (["l2gain", "example_4_2_1", "--delay", "1", "--gain", K_PAPER, "--plot", "{d}/x.txt"],
     "krasovskii._judges.frequency", "l2_gain", r"--plot: .*unknown image format 'txt'"),
    (["simulate", "example_4_2_1", "--until", "1", "--plot", "{d}"],
     "krasovskii._judges.simulation", "simulate", r"--plot: .* is a folder"),
    (["synthesize", "example_4_2_1", "--delay", "1", "--save", "{d}/no/K.json"],
     "krasovskii._tasks.synthesis", "synthesize", r"--save: .* does not exist"),
    (["reproduce", "--report", "{d}/no/such/report"],
     "krasovskii._interface.reproduce", "reproduce", r"--report: .*the folder .* does not exist"),
    (["reproduce", "--report", "{d}/file.txt"],
     "krasovskii._interface.reproduce", "reproduce", r"--report: .* is not a folder"),
])
def test_output_paths_are_checked_before_any_work(tmp_path, capsys, monkeypatch, args, module,
                                                  name, pattern):
    (tmp_path / "file.txt").write_text("x")
    _forbid(monkeypatch, module, name)
    code, out, err = run(capsys, *[a.format(d=tmp_path) for a in args])
    one_line_error(code, out, err, pattern)


def test_unwritable_folder(tmp_path, capsys):
    import os
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):  # root ignores permission bits: a file as folder instead
            target = tmp_path / "file.txt"
            target.write_text("x")
            png, pattern = target / "x.png", r"is not a folder"
        else:
            png, pattern = ro / "x.png", r"is not writable"
        code, out, err = run(capsys, "roots", "example_4_1", "--delay", "0.3", "--plot", png)
        one_line_error(code, out, err, pattern)
    finally:
        ro.chmod(0o700)


# ------------------------------------------------------------------ progress and hints
class _TTY(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar_only_on_a_terminal_and_when_enabled(monkeypatch):
    from krasovskii import _display
    assert isinstance(_display.progress_bar(10, "x", enabled=True), _display._Silent)  # pytest: no TTY
    monkeypatch.setattr(sys, "stderr", _TTY())
    assert isinstance(_display.progress_bar(10, "x", enabled=False), _display._Silent)
    bar = _display.progress_bar(10, "x", enabled=True)
    assert not isinstance(bar, _display._Silent)
    bar.close()


def test_sweep_shows_its_bisection_phase(monkeypatch, capsys):
    from krasovskii import _display
    monkeypatch.setattr(_display, "PROGRESS_DELAY_S", 0.0)
    tty = _TTY()
    monkeypatch.setattr(sys, "stderr", tty)
    code = main(["sweep", "example_4_1", "--from", "0.05", "--to", "0.2", "--grid", "16",
                 "--tol", "1e-4", "--judge", "lmi"])
    assert code == 0
    assert "sweep (lmi): grid" in tty.getvalue()
    assert "sweep (lmi): bisection" in tty.getvalue()
    tty1 = _TTY()  # the spectral sweep has no grid: the crossing scan, then the root counts
    monkeypatch.setattr(sys, "stderr", tty1)
    assert main(["sweep", "example_4_1", "--from", "0.05", "--to", "0.2", "--tol", "1e-4",
                 "--judge", "spectral"]) == 0
    assert "sweep (spectral): crossings" in tty1.getvalue()
    assert "sweep (spectral): root counts" in tty1.getvalue()
    tty2 = _TTY()
    monkeypatch.setattr(sys, "stderr", tty2)
    main(["sweep", "example_4_1", "--from", "0.05", "--to", "0.2", "--grid", "16", "--tol",
          "1e-4", "--judge", "spectral", "--no-progress"])
    assert "sweep" not in tty2.getvalue()


def test_tuning_shows_progress(monkeypatch):
    from krasovskii import _display
    from krasovskii._interface.files import example_path, read_system_file
    from krasovskii._tasks.synthesis import synthesize
    monkeypatch.setattr(_display, "PROGRESS_DELAY_S", 0.0)
    tty = _TTY()
    monkeypatch.setattr(sys, "stderr", tty)
    sf = read_system_file(example_path("example_4_2_1"))
    synthesize(sf.system, 1.0, tune=TuningOptions(budget=4, rounds=1), progress=True,
               check=False)
    assert "tuning" in tty.getvalue() and "solve" in tty.getvalue()


def test_lmi_sufficient_only_is_said(capsys):
    # closed loop of 4.2.1 at r = 1.1: stable by its roots, the LMIs (49)+(52) infeasible
    code, out, err = run(capsys, "stability", "example_4_2_1", "--delay", "1.1", "--gain",
                         K_PAPER, "--json")
    d = json.loads(out)
    assert d["feasible"] is False and d["spectral_abscissa"] < 0
    assert "sufficient only" in d["hint"] and "--degree" in d["hint"]
    code, out, err = run(capsys, "sweep", "example_4_2_1", "--gain", K_PAPER, "--from", "1.0",
                         "--to", "1.2", "--grid", "11", "--tol", "1e-3")
    assert code == 0 and "note:" in out and "sufficient only" in out
    # and not when the LMIs and the roots agree (Example 4.1 at r = 0.3: both unstable)
    code, out, err = run(capsys, "stability", "example_4_1", "--delay", "0.3", "--json")
    assert "hint" not in json.loads(out)


# ------------------------------------------------------------------ start-up
def test_small_commands_do_not_import_the_heavy_modules():
    code = ("import sys; from krasovskii._interface.cli import main; "
            "main(['stability', 'example_4_1', '--delay', '0.13', '--json']); "
            "heavy = ('sympy', 'scipy.integrate', 'scipy.special', 'scipy.optimize', 'cvxpy', "
            "'matplotlib', 'tqdm'); print(sorted(m for m in heavy if m in sys.modules))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    first, last = p.stdout.strip().splitlines()
    assert json.loads(first)["feasible"] is True
    assert last == "[]"


@pytest.mark.parametrize("text", [
    "1", "tau", "sin(12*tau)", "cos(12*tau)", "10*exp(tau)*sin(20*tau)", "-2.5*cosh(tau/3)",
    "tau**3 - 2*tau^2 + 1", "exp(-pi*tau)*cos(2*pi*tau)", "sinh(0.5*tau) + +tau", "3/4*tau",
    "sin(cos(tau))", "(tau + 1)*(tau - 2)", "exp(tau)/7",
])
def test_numeric_function_agrees_with_sympy(text):
    import sympy as sp

    from krasovskii._model.expressions import TAU, parse_expression
    from krasovskii._model.numeric_expressions import numeric_function
    f = numeric_function(text)
    assert f is not None
    ex = parse_expression(text)
    x = np.linspace(-1.0, 0.0, 17)
    v, d = f(x)
    ref_v = np.broadcast_to(np.asarray(sp.lambdify(TAU, ex, "numpy")(x), float), x.shape)
    ref_d = np.broadcast_to(np.asarray(sp.lambdify(TAU, sp.diff(ex, TAU), "numpy")(x), float),
                            x.shape)
    assert np.allclose(v, ref_v, rtol=1e-13, atol=1e-13)
    assert np.allclose(d, ref_d, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("text", [
    "tau/tau", "1/(2-2)", "(tau+1)**2", "2**3", "sin(tau)**2", "x", "__import__('os')",
    "tau.real", "abs(tau)", "1e400", "10**20*tau", "sin(tau, 1)", "", "1j*tau",
])
def test_numeric_function_leaves_the_rest_to_the_full_parser(text):
    from krasovskii._model.numeric_expressions import numeric_function
    assert numeric_function(text) is None


def test_simple_basis_is_the_same_without_sympy():
    from krasovskii._model.basis import KernelBasis
    from krasovskii._model.closure import _from_simple_texts
    texts = ["1", "10*exp(tau)*sin(20*tau)", "10*exp(tau)*cos(20*tau)"]
    fast = _from_simple_texts(KernelBasis, texts, "")
    assert fast is not None
    # the sympy path on the same functions (given as sympy objects, so no fast path)
    from krasovskii._model.expressions import parse_expression
    slow = KernelBasis.from_expressions([parse_expression(t) for t in texts])
    assert np.array_equal(fast.M, slow.M) or np.allclose(fast.M, slow.M, rtol=1e-14, atol=1e-14)
    assert np.allclose(fast.m0, slow.m0, rtol=0, atol=1e-15)
    assert list(fast.expressions) == list(slow.expressions)  # parsed when asked for
    # errors keep the sympy path's message
    from krasovskii._errors import KernelError
    with pytest.raises(KernelError, match=r"not closed under d/dtau.*basis\[1\] = sin\(tau\)"):
        KernelBasis.from_expressions(["1", "sin(tau)"])


@pytest.mark.parametrize("Q", [1, 2, 3, 7, 16, 64, 128, 300])
def test_gauss_legendre_matches_scipy(Q):
    from scipy.special import roots_legendre

    from krasovskii._judges.spectrum.caches import gauss_legendre
    x, w = gauss_legendre(Q)
    xr, wr = roots_legendre(Q)
    assert np.allclose(x, xr, rtol=0, atol=5e-16 * max(1, Q) ** 0.5)
    assert np.allclose(w, wr, rtol=1e-9, atol=0)
    # exact for polynomials of degree < 2Q
    for k in range(0, 2 * Q, max(1, Q // 4)):
        exact = 0.0 if k % 2 else 2.0 / (k + 1)
        assert abs(np.sum(w * x ** k) - exact) < 1e-13


@pytest.mark.plot
def test_sweep_plot_is_the_abscissa_chart_with_the_degree(tmp_path, capsys, monkeypatch):
    """``sweep --plot`` draws Figure 1 as a chart: the abscissa curve, the zero line and the
    LMI windows shaded with the degree they were certified at (issue 9)."""
    import matplotlib
    matplotlib.use("Agg")
    from krasovskii._interface import figures
    seen = {}
    real = figures.plot_abscissa_chart

    def spy(system, a, b, **kw):
        seen.update(kw, a=a, b=b)
        return real(system, a, b, **{**kw, "points": 40})
    monkeypatch.setattr(figures, "plot_abscissa_chart", spy)
    png = tmp_path / "fig1.png"
    code = main(["sweep", "example_4_1", "--from", "0.05", "--to", "0.3", "--judge", "lmi",
                 "--degree", "1", "--plot", str(png)])
    err = capsys.readouterr().err
    assert code == 0 and png.stat().st_size > 5000 and "wrote the stability chart" in err
    assert seen["degree"] == 1 and (seen["a"], seen["b"]) == (0.05, 0.3)
    from krasovskii._paper import exact_intervals_4_1
    (lo, hi), = seen["windows"]  # the first window of (69)
    (elo, ehi) = exact_intervals_4_1()[0]
    assert abs(lo - elo) < 1e-3 and abs(hi - ehi) < 1e-3


@pytest.mark.plot
def test_simulate_plot_draws_the_disturbance_and_the_band_of_a_robust_loop(tmp_path, capsys,
                                                                           monkeypatch):
    """``simulate --plot``: w, x, u = K x and z each on a panel of its own, K and r in the
    title, and for a closed loop of a file with [[uncertainty]] a band of sampled
    admissible Delta per signal."""
    import matplotlib
    matplotlib.use("Agg")
    from krasovskii._interface import plot
    figs = []
    real = plot.plot_simulation

    def spy(*a, **kw):
        figs.append(real(*a, **{**kw, "samples": 3}))
        return figs[-1]
    monkeypatch.setattr(plot, "plot_simulation", spy)
    png = tmp_path / "sim.png"
    code = main(["simulate", "example_4_2_2", "--delay", "1", "--until", "4",
                 "--gain", "[[3.2847, -16.7739]]", "--history", "[0, 0]",
                 "--disturbance", '["exp(-(t-1)**2)", "0"]', "--plot", str(png)])
    err = capsys.readouterr().err
    assert code == 0 and png.stat().st_size > 10_000 and "wrote the response plot" in err
    fig, = figs
    panels = {ax.get_ylabel(): ax for ax in fig.axes}
    assert list(panels) == ["disturbance w", "state x", "control u = K x", "output z"]
    assert len(panels["disturbance w"].lines) >= 2
    title = fig._suptitle.get_text()
    assert "K = [3.2847, -16.774]" in title and "r = 1" in title
    assert len(panels["output z"].collections) == 2  # one band per output z1, z2
    labels = [t.get_text() for t in panels["output z"].get_legend().get_texts()]
    assert "z1, 3 sampled admissible Δ" in labels and "z1" in labels
    assert "x1" in [t.get_text() for t in panels["state x"].get_legend().get_texts()]


@pytest.mark.plot
def test_sweep_plot_with_degree_auto_names_the_degrees_used(tmp_path, capsys, monkeypatch):
    import matplotlib
    matplotlib.use("Agg")
    from krasovskii._interface import figures
    seen = {}
    real = figures.plot_abscissa_chart

    def spy(system, a, b, **kw):
        seen.update(kw)
        return real(system, a, b, **{**kw, "points": 30})
    monkeypatch.setattr(figures, "plot_abscissa_chart", spy)
    png = tmp_path / "auto.png"
    assert main(["sweep", "example_4_1", "--from", "0.05", "--to", "0.3", "--degree", "auto",
                 "--max-degree", "1", "--plot", str(png)]) == 0
    assert seen["degree"] == "auto (0)" and png.stat().st_size > 5000


@pytest.mark.plot
def test_simulate_band_leaves_out_samples_the_integrator_cannot_follow(monkeypatch):
    """One sampled Delta that defeats the integrator must not fail a simulation that
    succeeded: it is left out of the band, and the label says how many are drawn."""
    import matplotlib
    matplotlib.use("Agg")
    import krasovskii._judges.simulation as simmod
    from krasovskii._errors import KrasovskiiError
    from krasovskii import plot_simulation
    from krasovskii._interface.files import example_path, read_system_file
    sf = read_system_file(example_path("example_4_2_2"))
    K = [[3.2847, -16.7739]]
    res = simmod.simulate(sf.system, 1.0, 2.0, K=K, history=[0.1, 0.0])
    real, calls = simmod.simulate, []

    def flaky(*a, **kw):
        calls.append(1)
        if len(calls) == 2:
            raise KrasovskiiError("simulate: the integrator failed on [1, 2]")
        return real(*a, **kw)
    monkeypatch.setattr(simmod, "simulate", flaky)
    fig = plot_simulation(sf.system, 1.0, res, K=K, history=[0.1, 0.0],
                          uncertainty=sf.uncertainty, samples=3)
    labels = [t.get_text() for t in fig.axes[-1].get_legend().get_texts()]
    assert "z1, 2 of 3 sampled admissible Δ" in labels and len(calls) == 3
