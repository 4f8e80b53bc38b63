"""The ``krasovskii`` command line: stability, roots, sweep; JSON, tables and errors."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from krasovskii import paper
from krasovskii._interface import cli
from krasovskii._interface.files import example_path

EX41 = str(example_path("example_4_1"))
SCRIPT = Path(sys.executable).with_name("krasovskii")

GOOD = """\
[system]
A1 = [[0.395]]

[kernel]
basis = ["1", "sin(12*tau)", "cos(12*tau)"]
A3 = [[0, 0, -5]]
"""


def run(argv, capsys):
    """Run the CLI in-process: (exit code, stdout, stderr)."""
    try:
        code = cli.main(argv)
    except SystemExit as exc:  # argparse errors exit
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def run_json(argv, capsys):
    code, out, err = run(argv + ["--json"], capsys)
    assert code == 0, err
    assert out.count("\n") == 1, "exactly one JSON object on one line"
    return json.loads(out)


# ------------------------------------------------------------------ stability
def test_stability_json(capsys):
    d = run_json(["stability", EX41, "--delay", "0.13"], capsys)
    assert d["feasible"] is True and d["certified"] is True
    assert isinstance(d["margin"], float) and d["margin"] > 0
    assert type(d["decision_variables"]) is int
    assert d["decision_variables"] == paper.EXAMPLE_4_1["decision_variables_paper"] == 12
    assert d["solver"] == "CLARABEL"
    assert isinstance(d["solve_time_s"], float) and d["solve_time_s"] >= 0


def test_stability_json_infeasible(capsys):
    d = run_json(["stability", EX41, "--delay", "0.3"], capsys)
    assert d["feasible"] is False and d["certified"] is False
    assert d["margin"] < 1e-7


def test_stability_delay_from_the_file(tmp_path, capsys):
    p = tmp_path / "with_delay.toml"
    p.write_text(GOOD + "\n[analysis]\ndelay = 0.13\n")
    d = run_json(["stability", str(p)], capsys)
    assert d["feasible"] is True and d["delay"] == 0.13
    # --delay wins over the file
    d = run_json(["stability", str(p), "--delay", "0.3"], capsys)
    assert d["feasible"] is False and d["delay"] == 0.3


def test_stability_table(capsys):
    code, out, err = run(["stability", EX41, "--delay", "0.13"], capsys)
    assert code == 0 and err == ""
    assert re.search(r"verdict\s+feasible", out)
    assert re.search(r"decision variables\s+12", out)
    assert re.search(r"certified\s+True", out)
    assert not out.lstrip().startswith("{")


# ------------------------------------------------------------------ roots
def test_roots_json(capsys):
    d = run_json(["roots", EX41, "--delay", "0.3", "--count", "4"], capsys)
    assert d["abscissa"] == pytest.approx(paper.EXAMPLE_4_1["abscissa"][0.3], abs=1e-8)
    roots = d["roots"]
    # one real root, then two conjugate pairs: the 4th root's partner is listed too
    assert len(roots) == 5 and roots[3][0] == roots[4][0] and roots[3][1] == -roots[4][1] > 0
    assert all(isinstance(z, list) and len(z) == 2 for z in roots)
    re_parts = [z[0] for z in roots]
    assert re_parts == sorted(re_parts, reverse=True)  # rightmost first
    assert roots[0] == [pytest.approx(d["abscissa"], abs=0), 0.0]  # a real root at the right
    assert type(d["dropped_spurious"]) is int and d["dropped_spurious"] >= 0


def test_roots_json_stable_delay(capsys):
    d = run_json(["roots", EX41, "--delay", "0.13", "--count", "2"], capsys)
    assert d["abscissa"] == pytest.approx(paper.EXAMPLE_4_1["abscissa"][0.13], abs=1e-8)
    assert len(d["roots"]) == 2


def test_roots_table(capsys):
    code, out, err = run(["roots", EX41, "--delay", "0.3", "--count", "4"], capsys)
    assert code == 0 and err == ""
    assert "+0.5205490551" in out
    assert "unstable" in out


# ------------------------------------------------------------------ sweep
@pytest.fixture(scope="module")
def spectral_sweep_json():
    """One full spectral sweep through the CLI (stdout captured by hand: module scope)."""
    import contextlib
    import io
    buf, errbuf = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(errbuf):
        code = cli.main(["sweep", EX41, "--from", "0.01", "--to", "2.6", "--judge", "spectral",
                         "--tol", "1e-5", "--json"])
    return code, buf.getvalue(), errbuf.getvalue()


def test_sweep_json(spectral_sweep_json):
    code, out, err = spectral_sweep_json
    assert code == 0, err
    assert out.count("\n") == 1
    d = json.loads(out)
    assert d["judge"] == "spectral"
    assert len(d["intervals"]) == 5
    for (lo, hi), (elo, ehi) in zip(d["intervals"], paper.exact_intervals_4_1(5)):
        assert abs(lo - elo) <= 1e-5 and abs(hi - ehi) <= 1e-5
    assert type(d["evaluations"]) is int and d["evaluations"] > 101
    assert isinstance(d["wall_time_s"], float) and d["wall_time_s"] > 0


def test_sweep_table(capsys):
    code, out, err = run(["sweep", EX41, "--from", "0.05", "--to", "0.7", "--judge",
                          "spectral", "--tol", "1e-4", "--no-progress"], capsys)
    assert code == 0
    lines = [ln for ln in out.splitlines() if re.match(r"\s+\d+: \(", ln)]
    assert len(lines) == 2
    assert re.search(r"1: \(0\.10\d+, 0\.15\d+\)", out)
    assert "evaluations:" in out


def test_sweep_lmi_judge_short(capsys):
    d = run_json(["sweep", EX41, "--from", "0.05", "--to", "0.3", "--tol", "1e-4"], capsys)
    assert d["judge"] == "lmi"
    assert len(d["intervals"]) == 1
    (lo, hi), = d["intervals"]
    (elo, ehi) = paper.exact_intervals_4_1(1)[0]
    assert abs(lo - elo) <= 2e-4 and abs(hi - ehi) <= 2e-4


# ------------------------------------------------------------------ errors
BAD_FILES = {
    "malformed": ("[system\nA1 = [[1]]\n", r"malformed TOML"),
    "shapes": (GOOD.replace("[[0, 0, -5]]", "[[0, -5]]"), r"A3: expected shape \(1, 3\), got \(1, 2\)"),
    "shapes_A2": ("[system]\nA1 = [[1]]\nA2 = [[1, 2]]\n", r"A2: expected shape \(1, 1\), got \(1, 2\)"),
    "non_numeric": ("[system]\nA1 = [['x']]\n", r"A1: expected numeric entries"),
    "nan": ("[system]\nA1 = [[nan]]\n", r"A1: expected finite entries"),
    "inf": (GOOD.replace("[[0, 0, -5]]", "[[0, 0, inf]]"), r"A3: expected finite entries"),
    "not_closed": (GOOD.replace('"cos(12*tau)"', '"tau"'), r"not closed under d/dtau"),
    "dependent": (GOOD.replace('["1", "sin(12*tau)", "cos(12*tau)"]', '["1", "tau", "2*tau+1"]'),
                  r"linearly dependent"),
    "grammar": (GOOD.replace('"cos(12*tau)"', '"cos(12*tau).real"'), r"not allowed"),
    "grammar_call": (GOOD.replace('"cos(12*tau)"', '"log(tau)"'), r"the function 'log' is not allowed"),
    "no_system": ("[kernel]\nbasis = ['1']\n", r"missing \[system\]"),
    "bad_delay_in_file": (GOOD + "[analysis]\ndelay = -1\n", r"\[analysis\] delay"),
}


def assert_clean_error(code, out, err, pattern):
    assert code == 2
    assert out == ""
    assert err.startswith("krasovskii: error:")
    assert err.endswith("\n") and err.count("\n") == 1, f"not one line: {err!r}"
    assert "Traceback" not in err
    assert re.search(pattern, err), err


@pytest.mark.parametrize("name", sorted(BAD_FILES))
@pytest.mark.parametrize("command", [["stability", "--delay", "0.13"],
                                     ["roots", "--delay", "0.13"],
                                     ["sweep", "--from", "0.1", "--to", "0.2"]],
                         ids=["stability", "roots", "sweep"])
def test_bad_files(tmp_path, capsys, name, command):
    text, pattern = BAD_FILES[name]
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    code, out, err = run([command[0], str(p), *command[1:]], capsys)
    assert_clean_error(code, out, err, pattern)
    assert str(p) in err  # names the file


def test_missing_file(tmp_path, capsys):
    p = tmp_path / "missing.toml"
    code, out, err = run(["stability", str(p), "--delay", "0.13"], capsys)
    assert_clean_error(code, out, err, r"missing\.toml: no such file")


@pytest.mark.parametrize("delay", ["0", "-1", "nan", "abc", "inf", "-0.5", ""])
@pytest.mark.parametrize("command", ["stability", "roots"])
def test_bad_delay(capsys, command, delay):
    code, out, err = run([command, EX41, "--delay", delay], capsys)
    assert_clean_error(code, out, err, r"--delay")


@pytest.mark.parametrize("delay", ["0", "-1", "nan", "abc"])
def test_bad_delay_with_equals_sign(capsys, delay):
    code, out, err = run(["stability", EX41, f"--delay={delay}"], capsys)
    assert_clean_error(code, out, err, r"--delay: expected a (positive finite )?number")


def test_missing_delay(capsys):
    code, out, err = run(["stability", EX41], capsys)
    assert_clean_error(code, out, err, r"--delay: required")


@pytest.mark.parametrize("a, b", [("0.5", "0.5"), ("0.5", "0.1")])
def test_from_not_below_to(capsys, a, b):
    code, out, err = run(["sweep", EX41, "--from", a, "--to", b, "--judge", "spectral"], capsys)
    assert_clean_error(code, out, err, r"--to: expected a number greater than --from")


@pytest.mark.parametrize("args, pattern", [
    (["--judge", "roots"], r"--judge: invalid choice: 'roots'"),
    (["--tol", "0"], r"--tol"),
    (["--tol", "-1e-5"], r"--tol"),
    (["--from", "0", "--to", "1"], r"--from"),
    (["--grid", "0"], r"--grid"),
])
def test_bad_sweep_options(capsys, args, pattern):
    base = {"--from": "0.1", "--to": "0.2"}
    argv = ["sweep", EX41]
    keys = set(args[::2])
    for k, v in base.items():
        if k not in keys:
            argv += [k, v]
    code, out, err = run(argv + args, capsys)
    assert_clean_error(code, out, err, pattern)


@pytest.mark.parametrize("argv, pattern", [
    (["frobnicate"], r"invalid choice: 'frobnicate'"),
    (["roots", EX41, "--delay", "0.3", "--count", "0"], r"--count"),
    (["stability", EX41, "--delay", "0.13", "--solver", "nosuch"], r"solver 'NOSUCH': not installed"),
])
def test_other_usage_errors(capsys, argv, pattern):
    code, out, err = run(argv, capsys)
    assert_clean_error(code, out, err, pattern)


# ------------------------------------------------------------------ the console script
def _env():
    env = dict(os.environ)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    return env


def test_console_script_json():
    assert SCRIPT.exists()
    proc = subprocess.run([str(SCRIPT), "stability", EX41, "--delay", "0.13", "--json"],
                          capture_output=True, text=True, timeout=120, env=_env())
    assert proc.returncode == 0, proc.stderr
    d = json.loads(proc.stdout)
    assert d["feasible"] is True and d["decision_variables"] == 12


def test_console_script_error(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[system\nA1 = [[1]]\n")
    proc = subprocess.run([str(SCRIPT), "roots", str(p), "--delay", "0.3"],
                          capture_output=True, text=True, timeout=120, env=_env())
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.startswith("krasovskii: error:") and proc.stderr.count("\n") == 1
    assert "Traceback" not in proc.stderr and "malformed TOML" in proc.stderr
