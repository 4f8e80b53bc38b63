"""The documented limits of the model layer, the reproducers of issue 12, and a fuzz test.

Every limit of :mod:`krasovskii._limits` that the model and the file reader check is
exercised at its value (accepted) and just beyond it (a one-line LimitError naming the
field, the value and the limit).  The reproducers of issue 12 (tracebacks from the TOML
reader, the expression builder, ``ast.parse``, sympy's printer and mpmath) are regression
tests.  The fuzz test feeds generated, often hostile, system-file texts to the reader:
the only exceptions allowed are KrasovskiiError subclasses with one-line messages, and no
RuntimeWarning may escape (warnings are errors there).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from krasovskii import limits
from krasovskii._validate import as_matrix
from krasovskii._errors import (ExpressionError, KernelError, KrasovskiiError,
                               SystemFileError, ValidationError)
from krasovskii._interface.files import parse_system, parse_system_text, read_system_file
from krasovskii._limits import ExpressionLimitError, KernelLimitError, LimitError
from krasovskii._model.basis import KernelBasis
from krasovskii._model.expressions import TAU, parse_expression
from krasovskii._model.system import DelaySystem, system_from_kernels
from krasovskii._model.windows import window_growth


def _warnings_are_errors():
    """Inside ``warnings.catch_warnings()``: every warning is an error (RuntimeWarnings from
    numpy above all), except the import machinery's own (a lazy import may run here)."""
    warnings.simplefilter("error")
    for cat in (ImportWarning, DeprecationWarning, PendingDeprecationWarning):
        warnings.simplefilter("ignore", cat)


def _one_line(exc):
    msg = str(exc)
    assert msg and "\n" not in msg and "\r" not in msg, msg
    return msg


def _limit(info, name):
    """The LimitError caught by ``pytest.raises``: it is the limit ``name``, one line."""
    exc = info.value
    assert isinstance(exc, LimitError), type(exc)
    assert exc.limit is not None and exc.limit.name == name, (exc.limit, str(exc))
    return _one_line(exc)


# ------------------------------------------------------------------ entry magnitudes
def test_issue12_A3_1e100_refused_at_construction():
    # issue 12: roots reported "stable" for this system (a real root lies near 1e50)
    text = ('[system]\nA1 = [[1.175]]\nA2 = [[1.111]]\n[kernel]\nbasis = ["1", "tau"]\n'
            'A3 = [[1e100, 1e100]]\n')
    with pytest.raises(LimitError) as info:
        parse_system_text(text)
    msg = _limit(info, "entry_magnitude")
    assert msg.startswith("A3[0][0]: 1e+100 exceeds the limit 1e+08")
    basis = KernelBasis.from_expressions(["1", "tau"])
    with pytest.raises(LimitError, match=r"^A3\[0\]\[0\]: 1e\+100 exceeds"):
        DelaySystem(A1=[[1.175]], A2=[[1.111]], A3=[[1e100, 1e100]], basis=basis)


def test_issue12_A2_1e308_refused_at_construction():
    with pytest.raises(LimitError) as info:
        DelaySystem(A1=[[1.175]], A2=[[1e308]])
    assert _limit(info, "entry_magnitude").startswith("A2[0][0]: 1e+308 exceeds the limit")


@pytest.mark.parametrize("field", ["A1", "A2", "B1", "B2", "C1", "C2", "D1", "D2"])
def test_every_system_field_is_bounded(field):
    mats = {"A1": [[0.0, 1.0], [-1.0, 0.0]]}
    big = [[1.0, -3e8], [0.0, 1.0]] if field in ("A1", "A2") else None
    shapes = {"B1": (2, 1), "B2": (2, 1), "C1": (1, 2), "C2": (1, 2), "D1": (1, 1),
              "D2": (1, 1)}
    if big is None:
        r, c = shapes[field]
        big = np.ones((r, c))
        big[-1, -1] = -3e8
        big = big.tolist()
        mats.update({"B1": [[1.0], [0.0]], "B2": [[0.0], [1.0]], "C1": [[1.0, 0.0]]})
    mats[field] = big
    with pytest.raises(LimitError) as info:
        DelaySystem(**mats)
    msg = _limit(info, "entry_magnitude")
    assert msg.startswith(f"{field}[") and "3e+08" in msg


def test_entry_magnitude_at_the_limit_is_accepted():
    lim = limits.value("entry_magnitude")
    DelaySystem(A1=[[-lim]], A2=[[lim]])
    with pytest.raises(LimitError):
        DelaySystem(A1=[[-lim * (1 + 1e-12)]])


def test_closed_loop_A1_plus_B1_K_is_bounded():
    S = DelaySystem(A1=[[0.0]], B1=[[1e4]])
    assert S.closed_loop([[-1e3]]).A1[0, 0] == -1e7          # a large gain is fine
    with pytest.raises(LimitError) as info:
        S.closed_loop([[1e5]])                               # 1e9 in A1 + B1 K
    assert _limit(info, "entry_magnitude").startswith("A1 + B1 K[0][0]: 1e+09")
    with pytest.raises(LimitError, match=r"^A1 \+ B1 K"), warnings.catch_warnings():
        _warnings_are_errors()
        S.closed_loop([[1e305]])                             # overflows: inf, no warning


def test_gains_and_other_matrices_are_not_limited_by_as_matrix():
    # the limit is the model's, not as_matrix's: gains, certificates may be large
    assert as_matrix([[1e100]], "K")[0, 0] == 1e100


def test_basis_rates_and_coefficients_are_bounded():
    with pytest.raises(LimitError, match=r"^A3_tau\[0\]\[0\] \(the rate 1e\+10"):
        system_from_kernels(A1=[[1.0]], A3_tau=[["exp(1e10*tau)"]])
    with pytest.raises(LimitError, match=r"^A3_tau\[0\]\[1\] \(a coefficient of"):
        system_from_kernels(A1=[[1.0, 0.0], [0.0, 1.0]],
                            A3_tau=[["1", "1e9*cos(tau)"], ["0", "0"]])
    with pytest.raises(LimitError, match=r"^basis\.m0\[0\]: 1e\+300"):
        KernelBasis.from_expressions([1e300])


def test_uncertainty_and_supply_matrices_are_bounded():
    base = "[system]\nA1 = [[-1.0]]\nB2 = [[1.0]]\nC1 = [[1.0]]\n"
    with pytest.raises(LimitError, match=r"\[\[uncertainty\]\] #1 \(on A1\): G\[0\]\[0\]"):
        parse_system_text(base + '[[uncertainty]]\non = "A1"\nG = [[1e300]]\nH = [[1e300]]\n'
                          "norm_bound = true\n")
    with pytest.raises(LimitError, match=r"supply\.J3\[0\]\[0\]"):
        parse_system_text(base + "[supply]\nJ1inv = [[1.0]]\nJ2 = [[0.0]]\nJ3 = [[-1e200]]\n")
    with pytest.raises(LimitError, match=r"supply\.beta"):
        parse_system_text(base + '[supply]\ntype = "sector"\nalpha = 0\nbeta = 1e300\n')


# ------------------------------------------------------------------ n and rho
def test_state_dimension_is_a_soft_limit():
    n = int(limits.value("state_dimension"))
    DelaySystem(A1=-np.eye(n))
    with pytest.raises(LimitError) as info:
        DelaySystem(A1=-np.eye(n + 1))
    msg = _limit(info, "state_dimension")
    assert msg.startswith(f"A1: n = {n + 1} exceeds the limit {n}") and "--force" in msg
    with limits.lifted():
        assert DelaySystem(A1=-np.eye(n + 1)).n == n + 1


def test_state_dimension_is_checked_before_a_kernel_derivation(monkeypatch):
    import krasovskii._model.kernels as kernels_mod

    def boom(**kwargs):
        raise AssertionError("the derivation ran before the limit on n")

    monkeypatch.setattr(kernels_mod, "kernel_coefficients", boom)
    with pytest.raises(LimitError, match=r"^A1: n = 31"):
        system_from_kernels(A1=np.eye(31), A3_tau=[["cos(tau)"] * 31] * 31)


def test_given_basis_size_is_bounded():
    rho = int(limits.value("basis_size"))
    KernelBasis.monomials(rho - 1)
    with pytest.raises(KernelLimitError) as info:
        KernelBasis.monomials(rho)
    assert _limit(info, "basis_size").startswith(f"basis: rho = {rho + 1} exceeds")
    with pytest.raises(KernelLimitError, match=r"^basis: rho = 60"):
        KernelBasis.from_expressions([f"tau**{k}" for k in range(60)])
    with limits.lifted():
        assert KernelBasis.monomials(rho).rho == rho + 1


def test_derived_basis_of_118_functions_refused_before_it_is_built(monkeypatch):
    # issue 12: a kernel that derives 118 basis functions ran > 180 s; the size is known
    # from the decomposition, before the basis is built and verified (work ~ rho^3)
    import krasovskii._model.derived_basis as db

    def boom(*args, **kwargs):
        raise AssertionError("the basis was built before the limit on rho")

    monkeypatch.setattr(db, "KernelBasis", boom)
    kernel = "+".join(f"cos({j}*tau)" for j in range(1, 60))       # 118 functions + 1
    with pytest.raises(KernelLimitError) as info:
        system_from_kernels(A1=[[1.0]], A3_tau=[[kernel]])
    msg = _limit(info, "basis_size")
    assert "rho = 119 exceeds the limit 40" in msg and "--force" in msg
    assert isinstance(info.value, KernelError)


# ------------------------------------------------------------------ expressions
def test_expression_length_limit():
    n = int(limits.value("expression_length"))
    text = "tau+" + "0" * (n - 4)
    assert len(text) == n and parse_expression(text) == TAU
    with pytest.raises(ExpressionLimitError) as info:
        parse_expression(text + "0", name="A3_tau[0][0]")
    assert _limit(info, "expression_length").startswith(
        f"A3_tau[0][0]: {n + 1} characters exceeds the limit {n} characters")
    assert isinstance(info.value, ExpressionError)


def test_issue12_sum_of_1000_terms_is_built_without_recursion():
    # issue 12: RecursionError in the expression builder; a long sum is one level deep
    expr = parse_expression("1+" * 1000 + "tau")
    assert expr == TAU + 1000
    S = system_from_kernels(A1=[[-1.0]], A3_tau=[["1+" * 1000 + "tau"]])
    assert [str(e) for e in S.basis.expressions] == ["1", "tau"]
    np.testing.assert_allclose(S.A3, [[1000.0, 1.0]])
    # products and quotients chain the same way
    assert parse_expression("2*" * 500 + "tau/2" + "/2" * 498) == 2 * TAU


def test_issue12_3000_unary_minus_refused_before_ast_parse():
    with pytest.raises(ExpressionLimitError) as info:
        parse_expression("-" * 3000 + "tau", name="basis[0]")
    assert _limit(info, "expression_depth").startswith("basis[0]: 3000 exceeds the limit 40")


def test_issue12_sin_nested_199_deep_refused():
    with pytest.raises(ExpressionLimitError) as info:
        parse_expression("sin(" * 199 + "tau" + ")" * 199)
    _limit(info, "expression_depth")


def test_right_nested_power_chain_refused():
    with pytest.raises(ExpressionLimitError) as info:
        parse_expression("tau" + "**1" * 1300)
    _limit(info, "expression_depth")


def test_expression_depth_at_the_limit():
    d = int(limits.value("expression_depth"))
    # k unary minus: k + 1 levels (k operators and the name)
    assert parse_expression("-" * (d - 1) + "tau") == -TAU
    with pytest.raises(ExpressionLimitError) as info:
        parse_expression("-" * d + "tau")
    assert _limit(info, "expression_depth").startswith(f"expression: {d + 1} exceeds")


def test_function_nesting_at_the_limit():
    f = int(limits.value("function_nesting"))
    parse_expression("sin(" * f + "tau" + ")" * f)
    with pytest.raises(ExpressionLimitError) as info:
        parse_expression("sin(" * (f + 1) + "tau" + ")" * (f + 1))
    assert _limit(info, "function_nesting").startswith(f"expression: {f + 1} exceeds")


@pytest.mark.parametrize("text", ["exp(exp(exp(10)))", "exp(exp(exp(10)))*tau",
                                  "exp(exp(exp(10))*tau)", "1e308*1e308", "exp(1000)**2",
                                  "sinh(1e300)", "exp(1e300)*tau"])
def test_huge_constants_are_refused_quickly(text):
    # sympy would take unbounded time to evaluate exp(exp(exp(10))) (= e^(e^22026))
    with pytest.raises(ExpressionError, match=r"a constant larger than 1e300"):
        parse_expression(text)


@pytest.mark.parametrize("kernel, fragment", [
    ("exp(1000+tau)", r"exp\(1000\) overflows a float"),
    ("cosh(1000+tau)", r"exp\(1000\) overflows a float"),
    ("exp(800*tau + 700)*exp(100)", "a coefficient overflows a float"),
])
def test_overflowing_kernel_constants_are_kernel_errors(kernel, fragment):
    with pytest.raises(KernelError, match=fragment) as info:
        system_from_kernels(A1=[[1.0]], A3_tau=[[kernel]])
    _one_line(info.value)


# ------------------------------------------------------------------ kernel growth per r
def test_issue12_kernel_growth_exp_minus_800_tau_at_r_half():
    # issue 12: ZeroDivisionError from mpmath in the basis change at r = 0.5
    from krasovskii._lmi.data import window_data
    S = parse_system_text('[system]\nA1 = [[1.0]]\n[kernel]\nA3_tau = [["exp(-800*tau)"]]\n'
                          ).system
    for call in (lambda: S.basis.gram(0.5), lambda: S.basis.at_minus_r(0.5),
                 lambda: S.basis.laplace(1.0 + 2.0j, 0.5), lambda: S.basis.gram_mp(0.5),
                 lambda: window_data(S, 0.5)):
        with pytest.raises(KernelLimitError) as info:
            call()
        msg = _limit(info, "kernel_growth")
        assert msg.startswith("kernel basis [1, exp(-800*tau)] at r = 0.5: 3.7e+173 exceeds "
                              "the limit 1e+12")
    # at r = 0.02 the growth is e^16 / sqrt(2) ~ 6e6: the window data exist
    G = S.basis.gram(0.02)
    a = 800.0
    want01 = (math.exp(a * 0.02) - 1) / a                      # int_{-r}^0 e^{-a tau}
    want11 = (math.exp(2 * a * 0.02) - 1) / (2 * a)
    np.testing.assert_allclose(G, [[0.02, want01], [want01, want11]], rtol=1e-10)


def test_kernel_growth_value_and_limit():
    S = system_from_kernels(A1=[[1.0]], A3_tau=[["exp(-10*tau)"]])
    for r in (0.1, 1.0, 2.0):
        # m(-r) = [1, e^{10 r}] is the largest point; ||m(0)|| = sqrt(2)
        want = math.log10(math.hypot(1.0, math.exp(10 * r)) / math.sqrt(2.0))
        assert S.basis.window_growth(r) == pytest.approx(want, rel=1e-12)
    # log10 growth = 12 at 10 r = ln(1e12 sqrt 2) (approximately; e^{-20 r} is negligible)
    r_edge = math.log(1e12 * math.sqrt(2.0)) / 10
    S.basis.gram(r_edge * (1 - 1e-6))
    with pytest.raises(KernelLimitError):
        S.basis.gram(r_edge * (1 + 1e-6))


def test_kernel_growth_of_bounded_bases():
    assert KernelBasis.legendre(6, 3.0).window_growth(3.0) == pytest.approx(0.0, abs=1e-12)
    b = KernelBasis.monomials(3)                               # ||[1, -r, r^2, -r^3]||
    assert b.window_growth(2.0) == pytest.approx(math.log10(math.sqrt(1 + 4 + 16 + 64)))
    # a decaying function grows nowhere: m(0) is its maximum
    assert window_growth(np.array([[5.0]]), np.array([1.0]), 3.0) == 0.0    # e^{5 tau}
    assert window_growth(np.array([[-5.0]]), np.array([1.0]), 3.0) == \
        pytest.approx(15 / math.log(10), rel=1e-12)                           # e^{-5 tau}


def test_decaying_basis_window_does_not_overflow():
    # e^{800 tau} at r = 1: expm(M r) alone overflows float64, the Gram matrix does not
    S = system_from_kernels(A1=[[-1.0]], A3_tau=[["exp(800*tau)"]])
    with warnings.catch_warnings():
        _warnings_are_errors()
        G = S.basis.gram(1.0)
        mr = S.basis.at_minus_r(1.0)
    a = 800.0
    want = [[1.0, (1 - math.exp(-a)) / a], [(1 - math.exp(-a)) / a, (1 - math.exp(-2 * a)) / (2 * a)]]
    np.testing.assert_allclose(G, want, rtol=1e-12)
    np.testing.assert_allclose(mr, [1.0, 0.0], atol=1e-300)


# ------------------------------------------------------------------ the file reader
def test_issue12_toml_arrays_nested_500_deep(tmp_path):
    text = "[system]\nA1 = " + "[" * 500 + "1" + "]" * 500 + "\n"
    with pytest.raises(LimitError) as info:
        parse_system_text(text)
    assert _limit(info, "file_nesting").startswith(
        "system file: arrays/tables nested 500 deep exceeds the limit 8")
    p = tmp_path / "deep.toml"
    p.write_text(text)
    with pytest.raises(LimitError) as info:
        read_system_file(p)
    assert _limit(info, "file_nesting").startswith(f"{p}: arrays/tables nested 500 deep")


def test_file_nesting_at_the_limit():
    d = int(limits.value("file_nesting"))
    ok = "[system]\nA1 = " + "[" * d + "1" + "]" * d + "\n"
    with pytest.raises(ValidationError) as info:                # 8-D data is not a matrix
        parse_system_text(ok)
    assert not isinstance(info.value, LimitError)
    with pytest.raises(LimitError) as info:
        parse_system_text("[system]\nA1 = " + "[" * (d + 1) + "1" + "]" * (d + 1) + "\n")
    _limit(info, "file_nesting")


def test_brackets_in_strings_and_comments_do_not_count():
    text = ('# [[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[\n[system]\nA1 = [[-1.0]]  # ]]]]]]]]]]]]]]]\n'
            '[kernel]\nbasis = ["1", \'tau\', """(((((((((((tau)))))))))))""", "[[[[[["]\n')
    with pytest.raises(ExpressionError, match=r"basis\[3\]"):  # only basis[3] is rejected
        parse_system_text(text)
    text = ('[system]\nA1 = [[-1.0]]\n[kernel]\nbasis = ["1", """((((((((((tau))))))))))""", '
            "'''[[[[[[[[[[[[\"\"\"]]]]]]]]]]]]]'''[-1:]\"]\"]\n")
    with pytest.raises(SystemFileError, match="malformed TOML"):
        parse_system_text(text)                                # a syntax error, not a limit


_NESTED = st.recursive(
    st.one_of(st.integers(-5, 5), st.text(alphabet="[]{}#'\"\\ab\n", max_size=6)),
    lambda inner: st.lists(inner, max_size=3), max_leaves=10)


def _toml_value(v):
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return _toml_string(v) if isinstance(v, str) else str(v)


def _list_depth(v):
    return 1 + max((_list_depth(x) for x in v), default=0) if isinstance(v, list) else 0


@settings(max_examples=60, deadline=None)
@given(value=_NESTED, comment=st.text(alphabet="[]{}\"'#ab", max_size=8))
def test_text_nesting_counts_only_real_brackets(value, comment):
    from krasovskii._interface.toml_scan import text_nesting
    import tomllib
    text = f"# {comment}\n[section]\nx = {_toml_value(value)}  # {comment}\n"
    assert tomllib.loads(text)["section"]["x"] == value          # the text is valid TOML
    assert text_nesting(text) == max(1, _list_depth(value))


def test_deep_dotted_tables_and_inline_tables():
    with pytest.raises(LimitError) as info:
        parse_system_text("[system]\nA1 = [[1]]\n[" + ".".join(["a"] * 600) + "]\nx = 1\n")
    _limit(info, "file_nesting")
    with pytest.raises(LimitError) as info:
        parse_system_text("[system]\nA1 = [[1]]\nB1 = " + "{a=" * 600 + "1" + "}" * 600 + "\n")
    _limit(info, "file_nesting")
    deep = [[1.0]]
    for _ in range(600):
        deep = [deep]
    with pytest.raises(LimitError):
        parse_system({"system": {"A1": deep}})


def test_file_size_is_checked_before_reading(tmp_path, monkeypatch):
    n = int(limits.value("file_size"))
    head = "[system]\nA1 = [[-1.0]]\n#"
    text = head + "x" * (n - len(head) - 1) + "\n"
    assert len(text.encode()) == n and parse_system_text(text).system.n == 1
    p = tmp_path / "big.toml"
    p.write_text(text + "#")
    import pathlib

    def boom(self):
        raise AssertionError("the file was read before its size was checked")

    monkeypatch.setattr(pathlib.Path, "read_bytes", boom)
    with pytest.raises(LimitError) as info:
        read_system_file(p)
    assert _limit(info, "file_size").startswith(f"{p}: {n + 1} bytes exceeds the limit {n} bytes")


@pytest.mark.parametrize("text, error, fragment", [
    ("[system]\nA1 = [[nan]]\n", ValidationError, "A1: expected finite entries"),
    ("[system]\nA1 = [[inf]]\n", ValidationError, "A1: expected finite entries"),
    ("[system]\nA1 = [[-inf]]\n", ValidationError, "A1: expected finite entries"),
    ("[system]\nA1 = [[1e400]]\n", ValidationError, "A1: expected finite entries"),
    ("[system]\nA1 = [[1" + "0" * 400 + "]]\n", ValidationError, "too large for a float"),
    ("[system]\nA1 = [[true]]\n", ValidationError, "A1: expected numeric entries, got True"),
    ("[system]\nA1 = []\n", ValidationError, "A1: expected a matrix"),
    ("[system]\nA1 = [[]]\n", ValidationError, "non-empty square"),
    ("[system]\nA1 = [[\"\u00e9\"]]\n", ValidationError, "numeric entries"),
    ("[system]\nA1 = [[" + "\"" + "x" * 100000 + "\"]]\n", ValidationError, r"\.\.\.$"),
    ("[system]\nA1 = [[1.0]]\n[analysis]\ndelay = nan\n", ValidationError, "delay"),
    ("[system]\nA1 = [[1.0]]\n[analysis]\ndelay = 1" + "0" * 400 + "\n", ValidationError,
     "delay: expected a positive number"),
    ("[system]\nA1 = [[1.0]]\n[analysis]\ndelay = true\n", ValidationError, "delay"),
    ("[system]\nA1 = [[1.0]]\n[analysis]\ndelay = 1e6\n", LimitError, "exceeds the limit"),
    ("[system]\nA1 = [[1.0]]\nB2 = [[1.0]]\nC1 = [[1.0]]\n[supply]\ntype = \"l2\"\ngamma = "
     "1" + "0" * 400 + "\n", ValidationError, "too large for a float"),
    ("[system]\nA1 = [[1.0]]\nB2 = [[1.0]]\nC1 = [[1.0]]\n[supply]\ntype = \"sector\"\n"
     "alpha = true\nbeta = 1\n", ValidationError, "supply.alpha: expected a real number, got a boolean"),
    ("[system]\nA1 = [[1.0]]\n[[uncertainty]]\non = \"A1\"\nG = [[1]]\nH = [[1]]\n"
     "norm_bound = \"yes\"\n", ValidationError, "norm_bound: expected true or false"),
    ("[system]\nA1 = [[1.0]]\n[[uncertainty]]\non = \"A\\nB\"\nG = [[1]]\nH = [[1]]\n"
     "norm_bound = true\n", ValidationError, "'on' must be one of"),
    ("[system]\nA1 = [[1.0]]\n[kernel]\nA3_tau = [[\"exp(1000+tau)\"]]\n", KernelError,
     "overflows a float"),
    ("[system]\nA1 = [[1.0]]\n[kernel]\nbasis = [\"tau\\u0000\"]\n", ExpressionError,
     "cannot parse"),
    ("[system]\nA1 = [[1.0]]\n[kernel]\nA3_tau = [[\"\u03c4\"]]\n", ExpressionError,
     "the name"),
    ("[system]\n" + "A" * 100000 + " = 1\nA1 = [[1]]\n", SystemFileError, "unknown field"),
    ("\x00", SystemFileError, "malformed TOML"),
    ("[system]\nA1 = [[1.0]]\n[kernel]\nbasis = {a = 1}\nA3 = [[1]]\n", KernelError,
     "expected a list"),
])
def test_hostile_values_in_a_file(text, error, fragment):
    with warnings.catch_warnings():
        _warnings_are_errors()
        with pytest.raises(error, match=fragment) as info:
            parse_system_text(text)
    assert len(_one_line(info.value)) < 600


def test_read_system_file_keeps_the_limit_data(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("[system]\nA1 = [[1e9]]\n")
    with pytest.raises(LimitError) as info:
        read_system_file(p)
    assert info.value.limit.name == "entry_magnitude" and info.value.observed == 1e9
    assert str(info.value).startswith(f"{p}: A1[0][0]: 1e+09 exceeds the limit 1e+08")


def test_describe_lists_every_model_limit():
    table = limits.describe()
    for name in ("state_dimension", "entry_magnitude", "basis_size", "kernel_growth",
                 "expression_length", "expression_depth", "function_nesting",
                 "file_nesting", "file_size"):
        lim = limits.LIMITS[name]
        row = [r for r in table.splitlines() if r.startswith(f"| `{name}` |")]
        assert len(row) == 1
        assert ("| yes |" if lim.soft else "| no |") in row[0]


# ------------------------------------------------------------------ fuzz
_ATOMS = ["tau", "1", "2.5", "pi", "0", "1e300", "1e-300", "12", "-3", "0.5"]
_HOSTILE_EXPR = [
    "1+" * 1000 + "tau", "-" * 3000 + "tau", "sin(" * 199 + "tau" + ")" * 199,
    "exp(-800*tau)", "exp(800*tau)", "exp(exp(exp(10)))", "tau" + "**1" * 1300,
    "x" * 5000, "__import__('os').system('true')", "tau\x00", "\u03c4", "exp(1000+tau)",
    "cosh(1e3+tau)", "1e308*1e308*tau", "sin(1e300*tau)", "exp(1e10*tau)", "tau**65",
    "(1+tau)**(1/3)", "1/0", "cos(12*tau)*exp(tau)", "nan", "inf", "", "   ",
    "2**(1e300*tau)", "(tau+1)**12", "sin(tau)" + "*sin(tau)" * 40,
    "sin(" * 9 + "tau" + ")" * 9, "cos(" * 8 + "tau" + ")" * 8, "(" * 41 + "tau" + ")" * 41,
    "+".join(f"cos({j}*tau)" for j in range(1, 25)), "exp(-100*tau)*cos(tau)",
]


def _expr_strategy():
    base = st.sampled_from(_ATOMS)

    def extend(inner):
        return st.one_of(
            st.tuples(inner, inner).map(lambda t: f"({t[0]}+{t[1]})"),
            st.tuples(inner, inner).map(lambda t: f"{t[0]}*{t[1]}"),
            st.tuples(inner, st.integers(-3, 70)).map(lambda t: f"({t[0]})**{t[1]}"),
            st.tuples(st.sampled_from(["sin", "cos", "exp", "sinh", "cosh", "tan"]),
                      inner).map(lambda t: f"{t[0]}({t[1]})"),
            st.tuples(inner, st.floats(-1e3, 1e3, allow_nan=False)).map(
                lambda t: f"{t[0]}*exp({t[1]!r}*tau)"),
        )

    listed = st.sampled_from(_HOSTILE_EXPR)
    return st.sampled_from([0, 1, 2]).flatmap(
        lambda k: st.recursive(base, extend, max_leaves=12) if k == 2 else listed)


def _number_text(hostile=0.3):
    """Numbers as TOML text: mostly moderate, else magnitudes 1e-300..1e300 and junk."""
    mag = st.floats(1e-300, 1e300, allow_nan=False, allow_infinity=False)
    wild = st.one_of(
        st.tuples(st.sampled_from(["", "-"]), mag).map(lambda t: t[0] + repr(t[1])),
        st.sampled_from(["nan", "inf", "-inf", "+inf", "1e400", "-1e400", "true", "false",
                         "1" + "0" * 400, "0x10", "1_000", '"1.5"', '"abc"', "[]", "{}",
                         "1979-05-27", '"\u00e9"', "1e9", "-3e8", "1e-320"]))
    tame = st.one_of(st.floats(-10.0, 10.0, allow_nan=False).map(repr),
                     st.integers(-100, 100).map(str))
    return st.floats(0, 1).flatmap(lambda u: wild if u < hostile else tame)


def _toml_string(s):
    out = ['"']
    for ch in s:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7f:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


@st.composite
def _matrix_text(draw, shape=None, entries=None):
    """A TOML matrix: of ``shape`` (rows, cols) mostly, else random, ragged or deep."""
    entries = entries if entries is not None else _number_text()
    kind = draw(st.integers(0, 39))
    if kind == 0:
        depth = draw(st.sampled_from([3, 8, 9, 12, 500]))
        return "[" * depth + draw(entries) + "]" * depth
    if kind <= 2:
        return draw(st.sampled_from(["[]", "[[]]", "1.0", '"A"', "{a = 1}", "[1, 2]",
                                     "[[1], [1, 2]]"]))
    if shape is None or kind <= 6:
        shape = (draw(st.integers(1, 4)), draw(st.integers(1, 4)))
    rows, cols = shape
    body = ", ".join("[" + ", ".join(draw(entries) for _ in range(cols)) + "]"
                     for _ in range(rows))
    return "[" + body + "]"


_CLEAN_EXPRESSIONS = st.recursive(
    st.one_of(st.sampled_from(["tau", "1", "2.5", "pi", "0.5"]),
              st.integers(-60, 60).map(lambda k: f"exp({k}*tau)")),
    lambda inner: st.one_of(
        st.tuples(inner, inner).map(lambda t: f"({t[0]}+{t[1]})"),
        st.tuples(inner, inner).map(lambda t: f"{t[0]}*{t[1]}"),
        st.tuples(st.sampled_from(["sin", "cos", "exp"]), inner,
                  st.integers(-20, 20)).map(lambda t: f"{t[0]}({t[2]}*{t[1]})")),
    max_leaves=4).map(_toml_string)
_HOSTILE_EXPRESSIONS = _expr_strategy().map(_toml_string)
_ON = ['"A1"', '"A2"', '"A3"', '"C1"', '"B2"', '"Q"', "1"]
_BOUND = ["true", "true", "false", '"yes"', "1"]
_SUPPLY = ['"l2"', '"l2"', '"sector"', '"passivity"', '"bogus"', "true", "3"]


@st.composite
def system_file_texts(draw):
    """TOML texts of system files: valid-ish and hostile (shapes, magnitudes 1e-300..1e300,
    nan/inf, booleans, deep nesting, long and nested expressions, unknown keys).

    A third of the texts are clean (consistent shapes, moderate numbers, expressions of
    the grammar), a third have one hostile spot, a third are hostile throughout.
    """
    mode = draw(st.sampled_from(["clean", "one", "wild"]))
    spot = draw(st.sampled_from(["A1", "matrix", "key", "kernel", "kernel", "supply",
                                 "uncertainty", "delay", "section", "damage", "size", "big"])) \
        if mode == "one" else None

    def hostile(where):
        return spot == where or (mode == "wild" and where not in ("size", "big"))

    def numbers(where):
        return _number_text(0.5 if hostile(where) else 0.0)

    def matrix(shape, where, entries=None):
        if hostile(where):
            return draw(_matrix_text(shape, entries if entries is not None else numbers(where)))
        rows, cols = shape
        ent = entries if entries is not None else numbers(where)
        return "[" + ", ".join("[" + ", ".join(draw(ent) for _ in range(cols)) + "]"
                               for _ in range(rows)) + "]"

    n = draw(st.sampled_from([31, 2])) if hostile("big") else draw(st.integers(1, 3))
    p, q, m = draw(st.integers(1, 2)), draw(st.integers(1, 2)), draw(st.integers(1, 2))
    shapes = {"A1": (n, n), "A2": (n, n), "B1": (n, p), "B2": (n, q), "C1": (m, n),
              "C2": (m, n), "D1": (m, p), "D2": (m, q)}
    lines = ["[system]"]
    if not (hostile("A1") and draw(st.integers(0, 4)) == 4):
        lines.append("A1 = " + matrix(shapes["A1"], "A1"))
    if hostile("matrix"):
        keys = draw(st.lists(st.sampled_from(["A2", "B1", "B2", "C1", "C2", "D1", "D2"]),
                             max_size=5, unique=True))
    else:  # a consistent plant: inputs, disturbances, outputs with matching sizes
        keys = [k for k, on in (("A2", draw(st.booleans())), ("B1", draw(st.booleans())))
                if on]
        if draw(st.booleans()):
            q = m  # a sector or passivity supply needs m = q
            keys += ["B2", "C1"] + (["C2"] if draw(st.booleans()) else []) + \
                (["D2"] if draw(st.booleans()) else []) + \
                (["D1"] if "B1" in keys and draw(st.booleans()) else [])
            shapes.update({"B2": (n, q), "D2": (m, q)})
    for key in keys:
        lines.append(f"{key} = {matrix(shapes[key], 'matrix')}")
    if hostile("key"):
        lines.append(draw(st.sampled_from(['zeta = 1', 'A3 = [[1]]', 'a1 = 1', '"A1 " = 1'])))
    expr = _HOSTILE_EXPRESSIONS if hostile("kernel") else _CLEAN_EXPRESSIONS
    choice = draw(st.integers(0, 3))
    if choice == 1:
        lines += ["[kernel]", "A3_tau = " + matrix((n, n), "kernel", expr)]
    elif choice == 2:
        k = draw(st.integers(1, 3))
        basis = draw(st.sampled_from([['"1"'], ['"1"', '"tau"'],
                                      ['"1"', '"sin(12*tau)"', '"cos(12*tau)"']]))
        if hostile("kernel"):
            basis = [draw(expr) for _ in range(k)]
        if hostile("big"):
            basis = [f'"tau**{j}"' for j in range(draw(st.sampled_from([3, 41])))]
        lines += ["[kernel]", "basis = [" + ", ".join(basis) + "]",
                  "A3 = " + matrix((n, n * len(basis)), "kernel")]
    elif choice == 3:
        lines += ["[kernel]", "A3_tau = " + matrix((n, n), "kernel", expr),
                  "C3_tau = " + matrix((m, n), "kernel", expr)]
    if hostile("supply"):
        lines += ["[supply]", f"type = {draw(st.sampled_from(_SUPPLY))}"]
        for key in draw(st.lists(st.sampled_from(["gamma", "alpha", "beta"]), unique=True)):
            lines.append(f"{key} = {draw(numbers('supply'))}")
    elif "C1" in keys and draw(st.booleans()):
        kind = draw(st.sampled_from(["l2", "sector", "passivity"]))
        lines += ["[supply]", f'type = "{kind}"']
        if kind == "l2" and draw(st.booleans()):
            lines.append(f"gamma = {draw(st.floats(0.1, 10.0))!r}")
        if kind == "sector":
            a, b = sorted(draw(st.lists(st.floats(-5.0, 5.0), min_size=2, max_size=2)))
            lines += [f"alpha = {a!r}", f"beta = {b!r}"]
    if draw(st.booleans()) or hostile("uncertainty"):
        on = draw(st.sampled_from(_ON if hostile("uncertainty") else _ON[:2]))
        rows, cols = {'"A1"': (n, n), '"A2"': (n, n), '"C1"': (m, n),
                      '"B2"': (n, q)}.get(on, (n, n))
        k = draw(st.integers(1, 2))
        lines += ["[[uncertainty]]", f"on = {on}",
                  f"G = {matrix((rows, k), 'uncertainty')}",
                  f"H = {matrix((k, cols), 'uncertainty')}"]
        if draw(st.booleans()):
            bounds = _BOUND if hostile("uncertainty") else ["true"]
            lines.append(f"norm_bound = {draw(st.sampled_from(bounds))}")
        else:
            eye = "[" + ", ".join("[" + ", ".join("1.0" if i == j else "0.0" for j in range(k))
                                  + "]" for i in range(k)) + "]"
            xi = matrix((k, k), "uncertainty") if hostile("uncertainty") else eye
            gam = matrix((k, k), "uncertainty") if hostile("uncertainty") else \
                eye.replace("1.0", "-1.0")
            lines += [f"Xi = {xi}", f"Gamma = {gam}"]
    if draw(st.booleans()) or hostile("delay"):
        delay = draw(numbers("delay")) if hostile("delay") else repr(draw(st.floats(0.01, 5.0)))
        lines += ["[analysis]", f"delay = {delay}"]
    if hostile("section"):
        lines += [f"[{draw(st.sampled_from(['bogus', 'system.x', 'a.b.c', 'kernel']))}]", "x = 1"]
    text = "\n".join(lines) + "\n"
    if hostile("size") and draw(st.booleans()):
        text += "# " + "x" * int(limits.value("file_size")) + "\n"
    if hostile("damage") and draw(st.booleans()):
        i = draw(st.integers(0, len(text)))
        text = text[:i] + draw(st.sampled_from(["[", "]", '"', "\x00", "\u00e9", "{", "#",
                                                "=", "\n"])) + text[i:]
    return text


#: limit name -> how often it fired in the fuzz test (read by benchmarks/fuzz_system_files.py)
FIRED: dict = {}


def check_one(text):
    """Read one generated text: a SystemFile or a one-line KrasovskiiError; no warning.

    On success the window data of the basis at the file's delay (or r = 1) are formed
    too (the limit ``kernel_growth``).  Returns the outcome's name.
    """
    with warnings.catch_warnings():
        _warnings_are_errors()
        try:
            sf = parse_system_text(text)
            r = sf.delay or 1.0
            sf.system.basis.gram(r)
            sf.system.basis.laplace(np.array([0.0, 1.0 + 3.0j]), r)
            return "ok"
        except KrasovskiiError as exc:
            _one_line(exc)
            if isinstance(exc, LimitError) and exc.limit is not None:
                FIRED[exc.limit.name] = FIRED.get(exc.limit.name, 0) + 1
                return "limit:" + exc.limit.name
            return type(exc).__name__


@settings(max_examples=100, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(text=system_file_texts())
def test_fuzz_system_files_give_answers_or_one_line_errors(text):
    check_one(text)


# ------------------------------------------------------------------ through the CLI
_CLI_REPRODUCERS = {
    "A3_1e100": ('[system]\nA1 = [[1.175]]\nA2 = [[1.111]]\n[kernel]\nbasis = ["1", "tau"]\n'
                 "A3 = [[1e100, 1e100]]\n", ["--delay", "1"], "entry_magnitude"),
    "A2_1e308": ("[system]\nA1 = [[1.175]]\nA2 = [[1e308]]\n", ["--delay", "1"],
                 "entry_magnitude"),
    "toml_500": ("[system]\nA1 = " + "[" * 500 + "1" + "]" * 500 + "\n", ["--delay", "1"],
                 "file_nesting"),
    "usub_3000": ('[system]\nA1 = [[-1.0]]\n[kernel]\nA3_tau = [["' + "-" * 3000 + 'tau"]]\n',
                  ["--delay", "1"], "expression_depth"),
    "sin_199": ('[system]\nA1 = [[-1.0]]\n[kernel]\nA3_tau = [["' + "sin(" * 199 + "tau"
                + ")" * 199 + '"]]\n', ["--delay", "1"], "expression_depth"),
    "exp800": ('[system]\nA1 = [[1.0]]\n[kernel]\nA3_tau = [["exp(-800*tau)"]]\n',
               ["--delay", "0.5"], "kernel_growth"),
}


@pytest.mark.parametrize("name", sorted(_CLI_REPRODUCERS))
@pytest.mark.parametrize("command", ["stability", "roots"])
def test_issue12_reproducers_exit_2_with_one_line(tmp_path, capsys, name, command):
    from krasovskii._interface.cli.main import main
    text, extra, limit = _CLI_REPRODUCERS[name]
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    code = main([command, str(p), *extra])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("krasovskii: error: ")
    assert f"({limits.LIMITS[limit].what})" in err      # the limit, by its table row


def test_issue12_sum_of_1000_terms_through_the_cli(tmp_path, capsys):
    from krasovskii._interface.cli.main import main
    p = tmp_path / "plus.toml"
    p.write_text('[system]\nA1 = [[-2000.0]]\n[kernel]\nA3_tau = [["' + "1+" * 1000
                 + 'tau"]]\n')
    assert main(["roots", str(p), "--delay", "0.001"]) == 0, capsys.readouterr().err


def test_every_documented_limit_is_checked_somewhere():
    """A row of the limits table that no code checks would promise what is not enforced
    (``delay_norm`` was such a row): each name appears in a check outside limits.py."""
    import pathlib
    src = pathlib.Path(limits.__file__).parent
    text = "\n".join(p.read_text() for p in src.rglob("*.py") if p.name != "limits.py")
    missing = [n for n in limits.LIMITS if f'"{n}"' not in text]
    assert not missing, missing


def test_the_readme_limits_table_is_the_table():
    """README "Limits and exit codes" lists exactly the rows of ``limits.describe()``."""
    import pathlib
    import re
    readme = (pathlib.Path(__file__).resolve().parents[2] / "README.md").read_text()
    rows = [r for r in limits.describe().splitlines() if r.startswith("| `")]
    listed = [ln for ln in readme.splitlines() if re.match(r"\| `[a-z_]+` \|", ln)]
    assert listed == rows
