"""The whitelist expression parser: expressions in system files are data, never code."""

from __future__ import annotations

import builtins
import math

import numpy as np
import pytest
import sympy as sp

from krasovskii._interface import cli
from krasovskii._model.basis import KernelBasis
from krasovskii._errors import ExpressionError, ValidationError
from krasovskii._model.expressions import TAU, T, parse_expression
from krasovskii._interface.files import read_system_file

PAYLOAD = "__import__('os').system('touch pwned')"

# Other attempts to reach Python from an "expression"; each would run code (or touch the
# file system) under eval/sympify.
MALICIOUS = [
    PAYLOAD,
    "open('pwned', 'w')",
    "exec(\"open('pwned', 'w')\")",
    "eval(\"open('pwned', 'w')\")",
    "().__class__.__bases__[0].__subclasses__()",
    "sin.__globals__['__builtins__']['open']('pwned', 'w')",
    "(lambda: __import__('os').system('touch pwned'))()",
    "[__import__('os').system('touch pwned') for _ in (1,)]",
    "getattr(__import__('os'), 'system')('touch pwned')",
    "sin(__import__('os').system('touch pwned'))",
]


def _values(expr, taus, var=TAU):
    f = sp.lambdify(var, expr, "numpy")
    return np.broadcast_to(np.asarray(f(taus), dtype=float), np.shape(taus))


TAUS = np.linspace(-1.0, 0.0, 7)

# (text, the same function written directly in numpy)
ACCEPTED = [
    ("1", lambda t: np.ones_like(t)),
    ("tau", lambda t: t),
    ("-tau", lambda t: -t),
    ("+tau", lambda t: t),
    ("2.5e-1*tau", lambda t: 0.25 * t),
    ("tau^2", lambda t: t ** 2),
    ("tau**3 - 2*tau + 1", lambda t: t ** 3 - 2 * t + 1),
    ("(1 + tau)/2", lambda t: (1 + t) / 2),
    ("2**-3", lambda t: np.full_like(t, 0.125)),
    ("tau**64", lambda t: t ** 64),
    ("pi*tau", lambda t: math.pi * t),
    ("sin(12*tau)", lambda t: np.sin(12 * t)),
    ("cos(12*tau)", lambda t: np.cos(12 * t)),
    ("10*exp(tau)*sin(20*tau)", lambda t: 10 * np.exp(t) * np.sin(20 * t)),
    ("sinh(tau) + cosh(2*tau)", lambda t: np.sinh(t) + np.cosh(2 * t)),
    ("exp(-tau/2)*cos(pi*tau)^2", lambda t: np.exp(-t / 2) * np.cos(math.pi * t) ** 2),
    ("  sin( tau )  ", lambda t: np.sin(t)),
]


@pytest.mark.parametrize("text, direct", ACCEPTED, ids=[a for a, _ in ACCEPTED])
def test_accepted_expressions_mean_what_they_say(text, direct):
    expr = parse_expression(text)
    assert isinstance(expr, sp.Expr)
    assert expr.free_symbols <= {TAU}
    np.testing.assert_allclose(_values(expr, TAUS), direct(TAUS), rtol=1e-13, atol=1e-14)


def test_numbers_are_accepted_as_is():
    assert parse_expression(3) == sp.Integer(3)
    assert parse_expression(2.5) == sp.Float(2.5)
    assert parse_expression(-7) == sp.Integer(-7)


def test_signal_variable_t():
    expr = parse_expression("sin(t) + 2*t", variables=("t",))
    assert expr.free_symbols == {T}
    np.testing.assert_allclose(_values(expr, TAUS, T), np.sin(TAUS) + 2 * TAUS, rtol=1e-14)
    # tau is not allowed when only t is, and t is not allowed by default
    with pytest.raises(ExpressionError, match=r"the name 'tau'"):
        parse_expression("tau", variables=("t",))
    with pytest.raises(ExpressionError, match=r"the name 't'"):
        parse_expression("t")


REJECTED = [
    # names
    ("x", r"the name 'x'"),
    ("os", r"the name 'os'"),
    ("__builtins__", r"the name '__builtins__'"),
    ("e", r"the name 'e'"),
    ("sin", r"the name 'sin'"),
    # attributes
    ("os.system", r"Attribute"),
    ("tau.real", r"Attribute"),
    ("sin.__globals__", r"Attribute"),
    # calls outside sin cos exp sinh cosh
    ("tan(tau)", r"the function 'tan'"),
    ("log(tau)", r"the function 'log'"),
    ("sqrt(tau)", r"the function 'sqrt'"),
    ("abs(tau)", r"the function 'abs'"),
    ("eval('1')", r"the function 'eval'"),
    ("exec('1')", r"the function 'exec'"),
    ("open('f')", r"the function 'open'"),
    ("__import__('os')", r"the function '__import__'"),
    ("getattr(tau, 'real')", r"the function 'getattr'"),
    ("Symbol('x')", r"the function 'Symbol'"),
    ("sin(tau, 2)", r"one argument"),
    ("sin()", r"one argument"),
    ("sin(x=tau)", r"one argument"),
    ("sin(*[tau])", r"Starred|one argument"),
    # lambdas, comprehensions, containers
    ("lambda: 1", r"Lambda"),
    ("lambda tau: tau", r"Lambda"),
    ("[tau for tau in (1,)]", r"ListComp"),
    ("[1, 2]", r"List"),
    ("(1, 2)", r"Tuple"),
    ("{1: 2}", r"Dict"),
    ("{1}", r"Set"),
    # subscripts
    ("a[0]", r"Subscript"),
    ("(1,)[0]", r"Subscript"),
    # strings and other literals
    ("'tau'", r"the constant 'tau'"),
    ("\"x\"", r"the constant 'x'"),
    ("b'x'", r"the constant b'x'"),
    ("f'{tau}'", r"JoinedStr"),
    ("1j", r"the constant 1j"),
    ("True", r"the constant True"),
    ("None", r"the constant None"),
    ("...", r"the constant Ellipsis"),
    # other operators and syntax
    ("tau % 2", r"Mod"),
    ("tau // 2", r"FloorDiv"),
    ("tau @ tau", r"MatMult"),
    ("tau << 1", r"LShift"),
    ("tau & 1", r"BitAnd"),
    ("~tau", r"Invert"),
    ("not tau", r"Not"),
    ("tau < 1", r"Compare"),
    ("tau and 1", r"BoolOp"),
    ("tau if 1 else 2", r"IfExp"),
    ("(y := 1)", r"NamedExpr"),
    ("1/0", r"division by zero"),
    ("tau/(tau - tau)", r"division by zero"),
    # huge exponents
    ("tau**65", r"exponent larger than 64"),
    ("tau**-65", r"exponent larger than 64"),
    ("tau^100", r"exponent larger than 64"),
    ("2**1000", r"exponent larger than 64"),
    ("9**9**9", r"exponent larger than 64"),
    ("10**(10**10)", r"exponent larger than 64"),
    # not parseable at all
    ("sin(", r"cannot parse"),
    ("tau +", r"cannot parse"),
    ("import os", r"cannot parse"),
    ("x = 1", r"cannot parse"),
    ("", r"empty expression"),
    ("   ", r"empty expression"),
]


@pytest.mark.parametrize("text, message", REJECTED, ids=[a or "<empty>" for a, _ in REJECTED])
def test_rejected_expressions(text, message):
    with pytest.raises(ExpressionError, match=message) as info:
        parse_expression(text, name="basis[3]")
    msg = str(info.value)
    assert msg.startswith("basis[3]: ")  # names where the expression came from
    assert "\n" not in msg


def test_expression_error_is_a_validation_error_and_a_value_error():
    with pytest.raises(ValidationError):
        parse_expression("x")
    with pytest.raises(ValueError):
        parse_expression("x")


def test_rejection_message_states_the_grammar():
    with pytest.raises(ExpressionError) as info:
        parse_expression("tan(tau)")
    msg = str(info.value)
    assert "'tan(tau)'" in msg
    for word in ("sin", "cos", "exp", "sinh", "cosh", "tau", "pi"):
        assert word in msg


@pytest.mark.parametrize("value, message", [
    (None, r"expected an expression string, got NoneType"),
    ([1], r"expected an expression string, got list"),
    (True, r"got a boolean"),
    (float("nan"), r"expected a finite number"),
    (float("inf"), r"expected a finite number"),
    (-float("inf"), r"expected a finite number"),
    ("x" * 4001, r"4001 characters exceeds the limit 4000 characters"),
])
def test_rejected_non_expressions(value, message):
    with pytest.raises(ExpressionError, match=message):
        parse_expression(value)


def test_overflowing_literal_is_rejected():
    with pytest.raises(ExpressionError):
        parse_expression("1e400")


def test_nested_powers_cannot_bypass_the_exponent_limit():
    with pytest.raises(ExpressionError):
        parse_expression("((2**64)**64)**64")


# ---------------------------------------------------------------- nothing ever runs
@pytest.fixture
def sandbox(tmp_path, monkeypatch):
    """Run in an empty directory and record every eval / exec of suspicious source."""
    monkeypatch.chdir(tmp_path)
    calls = []
    real_eval, real_exec = builtins.eval, builtins.exec

    def spy(real):
        def wrapped(source, *args, **kwargs):
            text = source if isinstance(source, str) else repr(source)
            if "pwned" in text or "__import__" in text:
                calls.append(text)
            return real(source, *args, **kwargs)
        return wrapped

    monkeypatch.setattr(builtins, "eval", spy(real_eval))
    monkeypatch.setattr(builtins, "exec", spy(real_exec))
    yield tmp_path, calls
    assert not (tmp_path / "pwned").exists(), "an expression was executed"
    assert calls == [], f"suspicious source reached eval/exec: {calls}"


@pytest.mark.parametrize("text", MALICIOUS)
def test_malicious_expression_is_rejected_and_nothing_runs(sandbox, text):
    tmp_path, calls = sandbox
    with pytest.raises(ExpressionError):
        parse_expression(text)
    assert not (tmp_path / "pwned").exists()
    assert calls == []


def test_malicious_basis_entry_rejected_by_from_expressions(sandbox):
    tmp_path, _ = sandbox
    with pytest.raises(ExpressionError, match=r"basis\[1\]"):
        KernelBasis.from_expressions(["1", PAYLOAD])
    assert not (tmp_path / "pwned").exists()


def _write_system(tmp_path, basis_entry):
    # TOML literal strings ('...') cannot hold a single quote; use a basic string
    entry = basis_entry.replace("\\", "\\\\").replace('"', '\\"')
    path = tmp_path / "evil.toml"
    path.write_text(f'[system]\nA1 = [[0.395]]\n\n[kernel]\nbasis = ["1", "{entry}"]\n'
                    f'A3 = [[0, -5]]\n')
    return path


def test_malicious_basis_entry_in_system_file(sandbox):
    tmp_path, _ = sandbox
    path = _write_system(tmp_path, PAYLOAD)
    with pytest.raises(ExpressionError) as info:
        read_system_file(path)
    msg = str(info.value)
    assert "evil.toml" in msg and "basis[1]" in msg
    assert "\n" not in msg
    assert not (tmp_path / "pwned").exists()


def test_malicious_kernel_expression_in_system_file(sandbox):
    tmp_path, _ = sandbox
    path = tmp_path / "evil_kernel.toml"
    path.write_text('[system]\nA1 = [[0.395]]\n\n[kernel]\n'
                    'A3_tau = [["__import__(\'os\').system(\'touch pwned\')"]]\n')
    with pytest.raises(ExpressionError, match=r"A3_tau"):
        read_system_file(path)
    assert not (tmp_path / "pwned").exists()


@pytest.mark.parametrize("command", [["stability", "--delay", "0.13"],
                                     ["roots", "--delay", "0.13"],
                                     ["sweep", "--from", "0.1", "--to", "0.2"]])
def test_malicious_basis_entry_through_the_cli(sandbox, capsys, command):
    tmp_path, _ = sandbox
    path = _write_system(tmp_path, PAYLOAD)
    code = cli.main([command[0], str(path), *command[1:]])
    out, err = capsys.readouterr()
    assert code == 2
    assert out == ""
    assert err.startswith("krasovskii: error:")
    assert err.endswith("\n") and err.count("\n") == 1
    assert "Traceback" not in err
    assert "not allowed" in err and "basis[1]" in err
    assert not (tmp_path / "pwned").exists()
