"""CLI round trips of dissipativity / synthesize, and their bad input."""

import json

import pytest

from krasovskii._interface.cli import main
from krasovskii._interface.files import example_path
from krasovskii._paper import EXAMPLE_4_2_1, EXAMPLE_4_2_2


def run(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_synthesize_json_keys_and_values(capsys):
    code, out, err = run(capsys, "synthesize", str(example_path("example_4_2_1")), "--delay", "1", "--json")
    assert code == 0, err
    d = json.loads(out)
    for key in ("K", "gamma", "gamma_design", "certified", "closed_loop_abscissa",
                "closed_loop_l2_gain", "decision_variables", "solve_time_s"):
        assert key in d
    assert abs(d["gamma_design"] - EXAMPLE_4_2_1["gamma_independent"]) < 1e-3
    assert d["certified"] is True and d["closed_loop_abscissa"] < -0.15
    assert d["closed_loop_l2_gain"] <= d["gamma"] <= d["gamma_design"]
    assert len(d["K"]) == 1 and len(d["K"][0]) == 2


def test_synthesize_robust_and_table(capsys):
    code, out, err = run(capsys, "synthesize", str(example_path("example_4_2_2")), "--delay", "1", "--robust")
    assert code == 0, err
    assert "Theorem 2" in out and "gamma design" in out
    code, out, err = run(capsys, "synthesize", str(example_path("example_4_2_2")), "--robust", "--json",
                         "--multipliers", "single")
    d = json.loads(out)  # delay from the file's [analysis] section
    assert abs(d["gamma_design"] - EXAMPLE_4_2_2["gamma_independent"]) < 5e-3 and d["robust"]
    # one multiplier per uncertainty block (the default) contains the paper's single one
    code, out, err = run(capsys, "synthesize", str(example_path("example_4_2_2")), "--robust", "--json")
    assert json.loads(out)["gamma_design"] <= d["gamma_design"] * (1 + 1e-6)


def test_synthesize_explicit_factors(capsys):
    code, out, err = run(capsys, "synthesize", str(example_path("example_4_2_1")), "--delay", "1",
                         "--eta1", "1", "--eta2", "0", "--eps", "0,0,0", "--json")
    assert code == 0, err
    assert json.loads(out)["tuning"]["eta1"] == 1.0


def test_dissipativity_with_gain(capsys):
    code, out, err = run(capsys, "dissipativity", str(example_path("example_4_2_1")), "--delay", "1",
                         "--gain", "[[1.7839, -6.3792]]", "--json")
    assert code == 0, err
    d = json.loads(out)
    # P, S, U: 3 each; Q: 12; R: 21; gamma: 1
    assert d["certified"] is True and d["decision_variables"] == 43
    assert EXAMPLE_4_2_1["closed_loop_l2_gain_independent"] <= d["gamma"] < EXAMPLE_4_2_1["gamma_paper"]


@pytest.mark.parametrize("args, message", [
    (["synthesize", "{f41}", "--delay", "1"], "supply"),
    (["synthesize", "{f421}", "--delay", "1", "--robust"], "--robust: the file has no"),
    (["synthesize", "{f421}", "--delay", "1", "--eps", "1,2"], "eps: expected 3 values"),
    (["synthesize", "{f421}", "--delay", "1", "--eps", "a,b"], "--eps"),
    (["dissipativity", "{f421}", "--delay", "1", "--gain", "[[1, 2, 3]]"],
     r"--gain: expected a 1 x 2 matrix \(inputs x states\) such as \[\[0, 0\]\], got shape 1 x 3"),
    (["dissipativity", "{f421}", "--delay", "1", "--gain", "nope"], "--gain: expected a JSON array"),
])
def test_bad_input_is_one_line(capsys, args, message):
    f = {"f41": str(example_path("example_4_1")), "f421": str(example_path("example_4_2_1"))}
    args = [a.format(**f) for a in args]
    code = main(args)
    out, err = capsys.readouterr()
    assert code == 2
    assert err.startswith("krasovskii: error:") and err.count("\n") == 1
    assert "Traceback" not in err
    import re
    assert re.search(message, err), err


def test_supply_and_uncertainty_file_errors(tmp_path, capsys):
    base = example_path("example_4_2_1").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(base.replace('type = "l2"', 'type = "passivity"\n[system2]\nx=1').replace("[analysis]", "[analysis_]"))
    code, out, err = run(capsys, "synthesize", str(bad), "--delay", "1")
    assert code == 2 and "unknown section" in err
    bad.write_text(base.replace('type = "l2"', 'type = "sector"\nalpha = 1\nbeta = 0'))
    code, out, err = run(capsys, "synthesize", str(bad), "--delay", "1")
    assert code == 2 and "alpha <= beta" in err
    bad.write_text(base.replace('type = "l2"', 'type = "general"\nJ1inv = [[-1, 0], [0, 1]]\nJ2 = [[0, 0], [0, 0]]\nJ3 = [[-1, 0], [0, -1]]'))
    code, out, err = run(capsys, "synthesize", str(bad), "--delay", "1")
    assert code == 2 and "J1inv: expected positive semi-definite" in err
