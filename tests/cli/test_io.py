"""TOML system files: the shipped examples and every kind of bad file."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from krasovskii._errors import (DimensionError, ExpressionError, KernelError, SystemFileError,
                               ValidationError)
from krasovskii._interface.files import example_path, parse_system, read_system_file, to_json

GOOD = """\
[system]
A1 = [[0.395]]

[kernel]
basis = ["1", "sin(12*tau)", "cos(12*tau)"]
A3 = [[0, 0, -5]]
"""


def write(tmp_path, text, name="sys.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


# ------------------------------------------------------------------ the examples
def test_example_4_1_file(ex41_system):
    s = ex41_system
    np.testing.assert_array_equal(s.A1, [[0.395]])
    np.testing.assert_array_equal(s.A3, [[0, 0, -5]])
    np.testing.assert_array_equal(s.basis.M, [[0, 0, 0], [0, 0, 12], [0, -12, 0]])
    assert (s.n, s.p, s.q, s.m, s.rho) == (1, 0, 0, 0, 3)
    assert read_system_file(example_path("example_4_1")).delay is None


def test_example_4_2_1_file():
    sf = read_system_file(example_path("example_4_2_1"))
    assert sf.delay == 1.0
    assert sf.supply is not None and sf.uncertainty is None
    # eq (73)
    np.testing.assert_allclose(sf.system.A3, 0.1 * np.array(
        [[-4, 10, -0.1, 0.2, 0.3, 0.2], [-10, 4, 0.01, 0.3, -0.2, 0.4]]), rtol=1e-14)
    np.testing.assert_allclose(sf.system.C3, 0.1 * np.array(
        [[0, 1, 0.2, 0, 0, 0.1], [0, -2, 0.1, 0.3, -0.1, 0]]), rtol=1e-14, atol=1e-17)


def test_example_4_2_2_file(ex422_file):
    assert ex422_file.delay == 1.0
    assert ex422_file.uncertainty is not None
    assert ex422_file.system.n == 2 and ex422_file.system.rho == 3
    assert ex422_file.source.endswith("example_4_2_2.toml")


@pytest.mark.parametrize("name", ["example_4_1", "example_4_2_1"])
def test_expression_variant_of_an_example_has_the_same_kernel(name):
    a = read_system_file(example_path(name)).system
    b = read_system_file(example_path(name + "_expr")).system
    taus = np.linspace(-1.0, 0.0, 17)
    np.testing.assert_allclose(b.A3_tilde(taus), a.A3_tilde(taus), rtol=0, atol=1e-10)
    np.testing.assert_array_equal(b.A1, a.A1)


def test_unknown_example():
    with pytest.raises(SystemFileError, match=r"no shipped example named 'nope'"):
        example_path("nope")


def test_parse_system_from_a_dict():
    sf = parse_system({"system": {"A1": [[-1.0]]}, "analysis": {"delay": 0.5}})
    assert sf.delay == 0.5
    np.testing.assert_array_equal(sf.system.A1, [[-1.0]])


def test_a_good_file_round_trip(tmp_path):
    sf = read_system_file(write(tmp_path, GOOD + "\n[analysis]\ndelay = 0.13\n"))
    assert sf.delay == 0.13
    assert sf.source.endswith("sys.toml")
    np.testing.assert_allclose(sf.system.A3_tilde(-0.1), [[-5 * math.cos(-1.2)]], rtol=1e-13)


# ------------------------------------------------------------------ bad files
BAD = [
    ("malformed", "[system\nA1 = [[1]]\n", SystemFileError, r"malformed TOML"),
    ("malformed_value", "[system]\nA1 = [[1,]\n", SystemFileError, r"malformed TOML"),
    ("empty", "", SystemFileError, r"missing \[system\] section"),
    ("no_system", "[kernel]\nbasis = ['1']\n", SystemFileError, r"missing \[system\] section"),
    ("system_not_table", "system = 1\n", SystemFileError, r"missing \[system\] section"),
    ("unknown_section", "[system]\nA1 = [[1]]\n[foo]\nx = 1\n", SystemFileError,
     r"unknown section\(s\) \['foo'\]"),
    ("unknown_field", "[system]\nA1 = [[1]]\nA9 = [[1]]\n", SystemFileError,
     r"\[system\]: unknown field\(s\) \['A9'\]"),
    ("A3_in_system", "[system]\nA1 = [[1]]\nA3 = [[1]]\n", SystemFileError,
     r"\[system\]: unknown field\(s\) \['A3'\].*A3, C3 belong to \[kernel\]"),
    ("unknown_kernel_field", "[system]\nA1 = [[1]]\n[kernel]\nbasiz = ['1']\n",
     SystemFileError, r"\[kernel\]: unknown field\(s\) \['basiz'\]"),
    ("kernel_not_table", "kernel = 1\n[system]\nA1 = [[1]]\n", SystemFileError,
     r"\[kernel\]: expected a table"),
    ("missing_A1", "[system]\nA2 = [[1]]\n", SystemFileError,
     r"\[system\]: missing required field A1"),
    ("shape_A2", "[system]\nA1 = [[1]]\nA2 = [[1, 2]]\n", DimensionError,
     r"A2: expected shape \(1, 1\), got \(1, 2\)"),
    ("shape_A1", "[system]\nA1 = [[1, 2]]\n", DimensionError,
     r"A1: expected a non-empty square matrix, got shape \(1, 2\)"),
    ("shape_A3", GOOD.replace("[[0, 0, -5]]", "[[0, -5]]"), DimensionError,
     r"A3: expected shape \(1, 3\), got \(1, 2\)"),
    ("shape_B1", "[system]\nA1 = [[1, 0], [0, 1]]\nB1 = [[1]]\n", DimensionError,
     r"B1: expected shape \(2, \?\), got \(1, 1\)"),
    ("ragged", "[system]\nA1 = [[1, 0], [0]]\n", DimensionError, r"A1: .*ragged"),
    ("non_numeric", "[system]\nA1 = [['a']]\n", ValidationError,
     r"A1: expected numeric entries, got 'a'"),
    ("non_numeric_table", "[system]\nA1 = [[{x = 1}]]\n", ValidationError,
     r"A1: expected numeric entries"),
    ("nan", "[system]\nA1 = [[nan]]\n", ValidationError, r"A1: expected finite entries"),
    ("inf", "[system]\nA1 = [[1]]\nA2 = [[inf]]\n", ValidationError,
     r"A2: expected finite entries"),
    ("minus_inf", GOOD.replace("[[0, 0, -5]]", "[[0, 0, -inf]]"), ValidationError,
     r"A3: expected finite entries"),
    ("A3_without_basis", "[system]\nA1 = [[1]]\n[kernel]\nA3 = [[1]]\n", SystemFileError,
     r"\[kernel\]: A3/C3 given without a basis"),
    ("negative_delay", GOOD + "[analysis]\ndelay = -1\n", ValidationError,
     r"\[analysis\] delay: expected a positive number, got -1"),
    ("zero_delay", GOOD + "[analysis]\ndelay = 0.0\n", ValidationError,
     r"\[analysis\] delay: expected a positive number, got 0\.0"),
    ("nan_delay", GOOD + "[analysis]\ndelay = nan\n", ValidationError,
     r"\[analysis\] delay: expected a positive number, got nan"),
    ("inf_delay", GOOD + "[analysis]\ndelay = inf\n", ValidationError,
     r"\[analysis\] delay: expected a positive number, got inf"),
    ("string_delay", GOOD + "[analysis]\ndelay = '0.1'\n", ValidationError,
     r"\[analysis\] delay: expected a positive number, got '0\.1'"),
    ("bool_delay", GOOD + "[analysis]\ndelay = true\n", ValidationError,
     r"\[analysis\] delay: expected a positive number, got True"),
    ("analysis_not_table", GOOD.replace("[system]", "analysis = 1\n[system]"), SystemFileError,
     r"\[analysis\]: expected a table"),
    ("basis_string", GOOD.replace('["1", "sin(12*tau)", "cos(12*tau)"]', '"1"'), KernelError,
     r"basis: expected a list of expressions"),
    ("basis_not_closed", GOOD.replace('"cos(12*tau)"', '"tau"'), KernelError,
     r"not closed under d/dtau"),
    ("basis_dependent",
     GOOD.replace('["1", "sin(12*tau)", "cos(12*tau)"]', '["1", "tau", "2*tau+1"]'),
     KernelError, r"linearly dependent"),
    ("basis_grammar", GOOD.replace('"cos(12*tau)"', '"tan(12*tau)"'), ExpressionError,
     r"basis\[2\]: the function 'tan' is not allowed"),
]


@pytest.mark.parametrize("name, text, exc, message", BAD, ids=[b[0] for b in BAD])
def test_bad_system_files(tmp_path, name, text, exc, message):
    path = write(tmp_path, text, name + ".toml")
    with pytest.raises(exc, match=message) as info:
        read_system_file(path)
    msg = str(info.value)
    assert "\n" not in msg, "one-line message"
    assert msg.startswith(str(path) + ": ")  # names the file
    assert isinstance(info.value, ValueError)


def test_missing_file(tmp_path):
    path = tmp_path / "missing.toml"
    with pytest.raises(SystemFileError, match=r"missing\.toml: no such file$"):
        read_system_file(path)


def test_directory_is_not_a_file(tmp_path):
    with pytest.raises(SystemFileError, match=r": not a file$"):
        read_system_file(tmp_path)


def test_undecodable_file(tmp_path):
    path = tmp_path / "binary.toml"
    path.write_bytes(b"\xff\xfe[system]\n")
    with pytest.raises(SystemFileError, match=r"binary\.toml: cannot read") as info:
        read_system_file(path)
    assert "\n" not in str(info.value)


def test_unknown_analysis_field(tmp_path):
    with pytest.raises(SystemFileError, match=r"\[analysis\]: unknown field"):
        read_system_file(write(tmp_path, GOOD + "[analysis]\ndealy = 0.13\n"))


@pytest.mark.parametrize("entry", ['"0.395"', "true"])
def test_strings_and_booleans_in_matrices(tmp_path, entry):
    with pytest.raises(ValidationError, match=r"A1: expected numeric entries"):
        read_system_file(write(tmp_path, f"[system]\nA1 = [[{entry}]]\n"))


# ------------------------------------------------------------------ JSON out
def test_to_json_handles_numpy_complex_and_non_finite():
    out = json.loads(to_json({"a": np.array([[1.0, 2.0]]), "b": np.float64(0.5),
                              "c": np.int64(3), "d": np.bool_(True), "e": 1 - 2j,
                              "f": float("nan"), "g": [float("inf"), 1.0]}))
    assert out == {"a": [[1.0, 2.0]], "b": 0.5, "c": 3, "d": True, "e": [1.0, -2.0],
                   "f": None, "g": [None, 1.0]}


def test_to_json_rejects_unknown_objects():
    with pytest.raises(TypeError, match=r"not JSON serialisable: object"):
        to_json({"x": object()})


def test_measurement_table_round_trip(tmp_path):
    """[measurement] (issue 18) is written back and reads back to the same floats."""
    import krasovskii as kr
    f = kr.read_system_file(kr.example_path("fattouh_estimator"))
    given = kr.Measurement(C1=[[0.0, 7.0]], C2=[[0.5, 0.0]], D2=[[0.0, 0.01]])
    meas = given.for_system(f.system)  # C3 = 0 of the system's shape
    path = tmp_path / "est.toml"
    kr.write_system_file(path, f.system, measurement=given, delay=0.3)
    back = kr.read_system_file(path)
    for name in ("C1", "C2", "C3", "D2"):
        np.testing.assert_array_equal(getattr(back.measurement, name), getattr(meas, name))
    assert "[measurement]" in path.read_text() and back.delay == 0.3
