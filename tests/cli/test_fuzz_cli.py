"""Honest limits end to end (issue 12): every reproducer of the issue, and generated system
files and command lines through every command.

Each case must exit 0 (an answer) or 2 (bad input, a documented limit) with at most one
line on stderr, and never read "stable" from an incomplete judge.  A hang guard (30 s)
interrupts a case that does not finish; it is a hang detector, not a speed test.
"""

from __future__ import annotations

import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cli_fuzz import command_line, judge_case, run_case, system_file
from krasovskii._interface.files import example_path

EX41 = str(example_path("example_4_1"))
EX421 = str(example_path("example_4_2_1"))


def _file(tmp_path, text, name="sys.toml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def _expect(argv, codes=(2,)):
    code, out, err, _ = run_case(argv)
    assert code in codes, f"{argv}: exit {code}, stderr {err!r}"
    assert not judge_case(argv, code, out, err), judge_case(argv, code, out, err)
    return code, out, err


SCALAR_1E100 = """[system]
A1 = [[1.175]]
A2 = [[1.111]]
[kernel]
basis = ["1", "tau"]
A3 = [[1e100, 1e100]]
"""


# ------------------------------------------------------------ the reproducers
def test_no_false_stable_from_huge_kernel(tmp_path):
    f = _file(tmp_path, SCALAR_1E100)
    code, out, err = _expect(["roots", f, "--delay", "1", "--json"], codes=(2,))
    assert "exceeds the limit" in err and "--force" in err  # the entry limit, by default
    # beyond the (soft) limit the judge still answers honestly: never a false "stable"
    code, out, err = _expect(["roots", f, "--delay", "1", "--json", "--force"], codes=(0,))
    assert json.loads(out)["stable"] is not True


def test_no_final_abscissa_from_1e308(tmp_path):
    f = _file(tmp_path, "[system]\nA1 = [[1.175]]\nA2 = [[1e308]]\n")
    code, out, err = _expect(["roots", f, "--delay", "1", "--json"], codes=(2,))
    assert "exceeds the limit" in err
    code, out, err = _expect(["roots", f, "--delay", "1", "--json", "--force"], codes=(0,))
    d = json.loads(out)
    # the real root of s = 1.175 + 1e308 e^{-s}: 1.175 + W0(1e308 e^{-1.175}) (mpmath)
    import mpmath
    exact = float(1.175 + mpmath.lambertw(mpmath.mpf("1e308") * mpmath.exp(-1.175)).real)
    assert d["stable"] is False and abs(d["abscissa"] - exact) < 1e-9 * exact


@pytest.mark.parametrize("text", [
    "[system]\nA1 = " + "[" * 500 + "1" + "]" * 500 + "\n",
    '[system]\nA1 = [[0.1]]\n[kernel]\nA3_tau = [["' + "+".join(["1"] * 1000) + '+tau"]]\n',
    '[system]\nA1 = [[0.1]]\n[kernel]\nA3_tau = [["' + "-" * 3000 + 'tau"]]\n',
    '[system]\nA1 = [[0.1]]\n[kernel]\nA3_tau = [["' + "sin(" * 199 + "tau" + ")" * 199 + '"]]\n',
], ids=["toml-nested-500", "1000-terms", "3000-unary-minus", "sin-nested-199"])
def test_deep_inputs_are_one_line_errors(tmp_path, text):
    _expect(["stability", _file(tmp_path, text), "--delay", "0.5"], codes=(0, 2))


def test_steep_kernel_basis_change(tmp_path):
    text = '[system]\nA1 = [[-1]]\n[kernel]\nA3_tau = [["exp(-800*tau)"]]\n'
    _expect(["stability", _file(tmp_path, text), "--delay", "0.5"], codes=(0, 2))


def test_sweep_of_huge_data(tmp_path):
    text = "[system]\nA1 = [[1e100]]\nA2 = [[-1e100]]\n"
    _expect(["sweep", _file(tmp_path, text), "--from", "0.1", "--to", "1"], codes=(0, 2))


@pytest.mark.parametrize("argv", [
    ["stability", EX41, "--delay", "1e12"],
    ["roots", EX41, "--delay", "1e6"],
    ["roots", EX41, "--delay", "1e5"],
    ["sweep", EX41, "--from", "0.01", "--to", "2.6", "--grid", "1000000000000"],
    ["sweep", EX41, "--from", "0.01", "--to", "1e6"],
    ["sweep", EX41, "--from", "0.1", "--to", "0.2", "--tol", "1e-17"],
    ["simulate", EX41, "--delay", "0.13", "--until", "1e9"],
    ["sweep", EX41, "--from", "0.1", "--to", "0.5", "--solver", "OSQP"],
    ["stability", EX41, "--delay", "0.13", "--solver", "OSQP"],
    ["roots", EX41, "--delay", "0.13", "--plot", "/nonexistent/dir/x.png"],
    ["reproduce", "--quick", "--report", "/proc/x"],
], ids=lambda a: " ".join(a[:1] + a[2:])[:60])
def test_unbounded_or_misleading_work_is_refused(argv):
    _, _, err = _expect(argv)
    assert err.startswith("krasovskii: error: ")


def test_large_state_dimension_is_refused(tmp_path):
    n = 40
    A1 = [[-1.0 if i == j else 0.01 for j in range(n)] for i in range(n)]
    text = f"[system]\nA1 = {json.dumps(A1)}\nA2 = {json.dumps(A1)}\n"
    _expect(["stability", _file(tmp_path, text), "--delay", "1"])


def test_kernel_with_a_huge_derived_basis_is_refused(tmp_path):
    entries = " + ".join(f"sin({k}*tau)*exp(-{k}*tau)*tau^3" for k in range(1, 16))
    text = f'[system]\nA1 = [[-1]]\n[kernel]\nA3_tau = [["{entries}"]]\n'
    _expect(["stability", _file(tmp_path, text), "--delay", "1"])


def test_dissipativity_of_an_unstable_plant_says_unstable(capsys):
    code, out, err = _expect(["dissipativity", EX421, "--delay", "1"], codes=(0,))
    assert "unstable" in out.lower()


def test_negative_eta1_is_a_clean_answer():
    _expect(["synthesize", EX421, "--delay", "1", "--eta1", "-1"], codes=(0, 2))


def test_api_solver_type_is_validated(ex41_system):
    from krasovskii._errors import ValidationError
    from krasovskii._tasks.stability import analyze_stability
    with pytest.raises(ValidationError, match="solver"):
        analyze_stability(ex41_system, 0.13, solver=3)


@pytest.mark.parametrize("call", ["r=1e6", "N=100000"])
def test_api_spectrum_limits(ex41_system, call):
    from krasovskii._errors import KrasovskiiError
    from krasovskii._judges.spectrum import spectrum
    kwargs = {"r": 1e6} if call == "r=1e6" else {"r": 0.13, "N": 100000}
    with pytest.raises(KrasovskiiError):
        spectrum(ex41_system, **kwargs)


# ------------------------------------------------------------ generated cases
@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                 HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_generated_files_and_command_lines(tmp_path, data):
    path = _file(tmp_path, data.draw(system_file(), label="file"))
    argv = data.draw(command_line(path, str(tmp_path)), label="argv")
    code, out, err, _ = run_case(argv)
    problems = judge_case(argv, code, out, err)
    assert not problems, f"{argv}: {problems}; stderr {err!r}"
