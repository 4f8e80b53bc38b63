"""Soundness of the model: a basis is exact or refused (issue 15, class 1), and exact
constants (pi) reach the proofs.

Every reference here is independent of the code under test: the functions are generated
together with an mpmath evaluator (never through the project's parser), closure is checked
against mpmath derivatives, and the truth of the pi systems comes from a closed-form
characteristic function and the argument principle in mpmath.
"""

from __future__ import annotations

import json
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import mpmath as mp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from krasovskii._errors import KernelError
from krasovskii._interface import cli
from krasovskii._model.basis import KernelBasis
from krasovskii._model.kernels import derive_basis, kernel_coefficients

SETTINGS = dict(deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow])
SCRIPT = Path(sys.executable).with_name("krasovskii")

# ----------------------------------------------------------------------------- strategies
small_q = st.fractions(min_value=Fraction(-3, 2), max_value=Fraction(3, 2),
                       max_denominator=8)
pos_q = st.fractions(min_value=Fraction(1, 4), max_value=Fraction(6), max_denominator=6)
eps = st.builds(lambda m, k: f"{m}e-{k}", st.integers(1, 9), st.integers(6, 30))


def q_text(q: Fraction) -> str:
    return f"({q.numerator}/{q.denominator})"


# ------------------------------------------------------------------ (a) near-closed: refused
def refused(texts):
    with pytest.raises(KernelError) as info:
        KernelBasis.from_expressions(texts)
    msg = str(info.value)
    assert "\n" not in msg
    return msg


@settings(max_examples=25, **SETTINGS)
@given(a=small_q, b=st.integers(-40, 40), e=eps, c=pos_q)
def test_hidden_exponential_is_refused(a, b, e, c):
    # c exp(a tau) + eps exp(b tau), b != a: the derivative leaves a term in exp(b tau)
    if Fraction(b) == a:
        b += 1
    msg = refused([f"{q_text(c)}*exp({q_text(a)}*tau) + {e}*exp({b}*tau)"])
    assert "not closed under d/dtau" in msg and "basis[0]" in msg


@settings(max_examples=20, **SETTINGS)
@given(k=st.integers(1, 8), e=eps, lower=st.booleans())
def test_hidden_power_is_refused(k, e, lower):
    # 1 + eps tau^k (alone, or next to 1, tau, ..., tau^(k-2): tau^(k-1) is missing)
    texts = ([f"tau**{j}" for j in range(k - 1)] if lower else []) + [f"1 + {e}*tau**{k}"]
    if lower and k >= 2:
        texts[0] = "1"  # the constant given separately: the sum is then tau^k's job
    msg = refused(texts)
    assert "not closed under d/dtau" in msg or "linearly dependent" in msg


@settings(max_examples=20, **SETTINGS)
@given(w=pos_q, w2=pos_q, e=eps, pi=st.booleans())
def test_hidden_oscillation_is_refused(w, w2, e, pi):
    # [sin(w tau) + eps cos(w2 tau), cos(w tau)], w2 != w (w in units of pi or not)
    if w2 == w:
        w2 += Fraction(1, 3)
    u = f"pi*{q_text(w)}" if pi else q_text(w)
    msg = refused([f"sin({u}*tau) + {e}*cos({q_text(w2)}*tau)", f"cos({u}*tau)"])
    assert "not closed under d/dtau" in msg


@settings(max_examples=20, **SETTINGS)
@given(a=small_q, w=pos_q, e=eps, kind=st.sampled_from(["secular", "rate", "product"]))
def test_hidden_term_in_a_product_is_refused(a, w, e, kind):
    base = [f"exp({q_text(a)}*tau)*sin({q_text(w)}*tau)",
            f"exp({q_text(a)}*tau)*cos({q_text(w)}*tau)"]
    if kind == "secular":      # + eps tau e^{a tau} sin(w tau): tau^1 terms missing
        base[0] += f" + {e}*tau*exp({q_text(a)}*tau)*sin({q_text(w)}*tau)"
    elif kind == "rate":       # a rate off by eps: a different mode altogether
        base[1] = f"exp(({q_text(a)} + {e})*tau)*cos({q_text(w)}*tau)"
    else:                      # a product with a hidden factor
        base[0] = f"exp({q_text(a)}*tau)*sin({q_text(w)}*tau)*(1 + {e}*sin(tau))"
    refused(base)


@settings(max_examples=10, **SETTINGS)
@given(e=eps, b=st.integers(1, 30))
def test_a_kernel_outside_a_given_basis_is_refused(e, b):
    basis = KernelBasis.from_expressions(["exp(tau)"])
    with pytest.raises(KernelError, match=r"A3_tau\[0\]\[0\]: .*not in the span"):
        kernel_coefficients(A3_tau=[[f"exp(tau) + {e}*exp(-{b}*tau)"]], n=1, basis=basis)


def test_the_issue_reproducers_are_refused_with_the_term_named():
    msg = refused(["exp(tau) + 5e-18*exp(-20*tau)"])
    assert "basis[0]" in msg and "exp(-20*tau)" in msg
    msg = refused(["1 + 3e-8*tau**4"])
    assert "basis[0]" in msg and "tau**3" in msg


def test_a_kernel_with_a_hidden_term_gets_the_hidden_mode_in_its_basis():
    # kernels (not bases) are data: the derived basis keeps the fast term, exactly, and
    # the model reproduces the kernel at r = 2.2, where the "negligible" part is 32
    basis, C = derive_basis(["exp(tau) + 5e-18*exp(-20*tau)"], include_constant=False)
    tau = -2.2
    got = float(C[0] @ basis(tau))
    ref = float(mp.exp(tau) + mp.mpf("5e-18") * mp.exp(-20 * tau))
    assert ref > 30 and abs(got - ref) <= 1e-12 * ref


def test_functions_outside_the_class_keep_their_errors():
    assert "not finite" in refused(["tau**0.5"])
    assert "not closed under d/dtau" in refused(["exp(tau**2)"])
    assert "not an exponential polynomial" in refused(["exp(1e-9*tau**2)"])


# ------------------------------------------------------------------ (b) closed: accepted
def _function(j, a, b, kind):
    """(text, mpmath function) of tau^j e^{a tau} g(b tau); b = (q, with pi)."""
    bq, with_pi = b
    parts = [f"tau**{j}"] if j else []
    if a != 0:
        parts.append(f"exp({q_text(a)}*tau)")
    bt = f"pi*{q_text(bq)}" if with_pi else q_text(bq)
    if kind != "exp":
        parts.append(f"{kind}({bt}*tau)")
    text = "*".join(parts) or "1"
    am = mp.mpf(a.numerator) / a.denominator
    bm = mp.mpf(bq.numerator) / bq.denominator * (mp.pi if with_pi else 1)
    g = {"exp": lambda t: 1, "sin": lambda t: mp.sin(bm * t), "cos": lambda t: mp.cos(bm * t)}[kind]
    return text, (lambda t: t ** j * mp.exp(am * t) * g(t))


@st.composite
def closed_bases(draw):
    """A closed family (whole mode blocks), optionally mixed by a unit-triangular rational
    matrix (sums of terms: the sympy route), with its mpmath evaluators."""
    funcs = []
    nblocks = draw(st.integers(1, 2))
    rates = set()
    for _ in range(nblocks):
        osc = draw(st.booleans())
        a = draw(small_q)
        b = (draw(pos_q), draw(st.booleans())) if osc else (Fraction(0), False)
        if (a, b) in rates:
            continue
        rates.add((a, b))
        K = draw(st.integers(0, 2 if osc else 3))
        for j in range(K + 1):
            for kind in (("sin", "cos") if osc else ("exp",)):
                funcs.append(_function(j, a, b, kind))
    texts = [t for t, _ in funcs]
    fs = [f for _, f in funcs]
    if draw(st.booleans()) and len(funcs) > 1:  # g_i = f_i + c_i f_{i+1}
        cs = [draw(st.fractions(min_value=-2, max_value=2, max_denominator=5))
              for _ in range(len(funcs) - 1)]
        texts = [f"{texts[i]} + {q_text(c)}*{texts[i + 1]}" if c else texts[i]
                 for i, c in enumerate(cs)] + [texts[-1]]
        base = list(fs)
        fs = [(lambda i, c: (lambda t: base[i](t) + (mp.mpf(c.numerator) / c.denominator)
                             * base[i + 1](t)))(i, c) for i, c in enumerate(cs)] + [base[-1]]
    return texts, fs


@settings(max_examples=30, **SETTINGS)
@given(case=closed_bases(), r=st.floats(0.5, 10.0))
def test_closed_bases_are_accepted_and_reproduce_their_functions(case, r):
    texts, fs = case
    basis = KernelBasis.from_expressions(texts)
    assert basis.exact is not None
    mp.mp.dps = 30
    # closure itself, against mpmath derivatives: m'(tau) = M m(tau) with the float M
    for t in (-0.7, -0.2):
        vals = np.array([float(f(mp.mpf(t))) for f in fs])
        ders = np.array([float(mp.diff(f, mp.mpf(t))) for f in fs])
        assert np.allclose(ders, basis.M @ vals, rtol=1e-12, atol=1e-12 * np.max(np.abs(vals)))
    # and the model m(tau) = expm(M tau) m(0) on the whole window [-r, 0]
    taus = np.linspace(-r, 0.0, 21)
    ref = np.array([[float(f(mp.mpf(float(t)))) for f in fs] for t in taus])
    got = basis(taus)
    scale = np.max(np.abs(ref), axis=0)
    err = np.max(np.abs(got - ref), axis=0)
    assert np.all(err <= 1e-9 * scale + 1e-12 * np.max(scale)), (texts, r, err / scale)


@settings(max_examples=15, **SETTINGS)
@given(case=closed_bases())
def test_the_numpy_free_route_gives_the_sympy_route_exact_m(case):
    from krasovskii._model.expressions import parse_expression
    texts, _ = case
    fast = KernelBasis.from_expressions(texts)
    slow = KernelBasis.from_expressions([parse_expression(t) for t in texts])  # sympy route
    assert np.array_equal(fast.M, slow.M) and np.array_equal(fast.m0, slow.m0)
    import sympy as sp
    for row_f, row_s in zip(fast.exact.M, slow.exact.M):
        for x, y in zip(row_f, row_s):
            assert sp.simplify(sp.sympify(x) - sp.sympify(y)) == 0


def test_pi_stays_exact_in_the_model():
    import sympy as sp
    b = KernelBasis.from_expressions(["sin(pi*tau/3)", "cos(pi*tau/3)"])
    assert b.exact.M[0][1] == sp.pi / 3 and b.exact.M[1][0] == -sp.pi / 3
    with mp.workdps(60):  # the correctly rounded pi/3 (at 53 bits mpmath rounds twice)
        assert b.M[0, 1] == float(mp.pi / 3)


# ------------------------------------------------------------------ (c) pi proved
def _delta(a1, c_sin, c_cos, w, r):
    """Delta(s) = s - a1 - int_{-r}^0 (c_sin sin(w tau) + c_cos cos(w tau)) e^{s tau} dtau,
    in closed form: int e^{(s + i w) tau} = (1 - e^{-(s + i w) r}) / (s + i w)."""
    def E(z):
        return r if z == 0 else (1 - mp.exp(-z * r)) / z

    def f(s):
        ep, em = E(s + 1j * w), E(s - 1j * w)
        return s - a1 - c_cos * (ep + em) / 2 - c_sin * (ep - em) / 2j
    return f


def _roots_in_right_half(f, R):
    """Winding number of f around the boundary of {Re s >= 0, |s| <= R} (mpmath)."""
    pts = [1j * R * (1 - 2 * k / 800) for k in range(801)] + \
          [R * mp.exp(1j * (-mp.pi / 2 + mp.pi * k / 800)) for k in range(1, 801)]
    vals = [f(p) for p in pts]
    turn = sum(mp.arg(vals[k + 1] / vals[k]) for k in range(len(vals) - 1))
    return int(mp.nint(turn / (2 * mp.pi)))


PI_CASES = [
    # (A1, A3 on [sin(pi tau/3), cos(pi tau/3)], r): A1 = 0.2 is unstable without the kernel
    ("[[0.2]]", "[[0, -2]]", 1.0, 0.2, 0.0, -2.0),
    ("[[-2.0]]", "[[0.5, 0.5]]", 1.5, -2.0, 0.5, 0.5),
]


@pytest.mark.parametrize("A1, A3, r, a1, cs, cc", PI_CASES)
def test_a_basis_with_pi_is_proved_stable(tmp_path, capsys, A1, A3, r, a1, cs, cc):
    mp.mp.dps = 30
    w = mp.pi / 3
    f = _delta(a1, cs, cc, w, r)
    # truth: roots with Re s >= 0 satisfy |s| <= |a1| + (|cs| + |cc|) r; none inside
    R = abs(a1) + (abs(cs) + abs(cc)) * r + 1
    assert _roots_in_right_half(f, R) == 0
    assert mp.re(f(0)) > 0  # and no real root at 0
    p = tmp_path / "pi.toml"
    p.write_text(f'[system]\nA1 = {A1}\n[kernel]\nbasis = ["sin(pi*tau/3)", '
                 f'"cos(pi*tau/3)"]\nA3 = {A3}\n')
    assert cli.main(["stability", str(p), "--delay", str(r), "--prove", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["certified"] is True and d["proof_verdict"] == "proved stable", d["proof_message"]


def test_a_kernel_written_with_pi_is_proved_stable(tmp_path, capsys):
    mp.mp.dps = 30
    # x' = 0.2 x + int (pi/2 sin(pi tau/3) - 2 cos(pi tau/3)) x(t + tau) dtau at r = 1
    f = _delta(0.2, mp.pi / 2, -2.0, mp.pi / 3, 1.0)
    assert _roots_in_right_half(f, 0.2 + (mp.pi / 2 + 2) + 1) == 0
    p = tmp_path / "pi_tau.toml"
    p.write_text('[system]\nA1 = [[0.2]]\n[kernel]\n'
                 'A3_tau = [["pi/2*sin(pi*tau/3) - 2*cos(pi*tau/3)"]]\n')
    assert cli.main(["stability", str(p), "--delay", "1", "--prove", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["certified"] is True and d["proof_verdict"] == "proved stable", d["proof_message"]


# ------------------------------------------------------------------ (d) the CLI refuses
C1 = '[system]\nA1 = [[-1.0]]\n[kernel]\nbasis = ["exp(tau) + 5e-18*exp(-20*tau)"]\nA3 = [[0.5]]\n'


def test_cli_refuses_a_near_closed_basis_in_one_line(tmp_path, capsys):
    p = tmp_path / "c1.toml"
    p.write_text(C1)
    for extra in ([], ["--json"], ["--prove"]):
        code = cli.main(["stability", str(p), "--delay", "2.2"] + extra)
        out, err = capsys.readouterr()
        assert code == 2 and out == ""
        assert err.startswith("krasovskii: error:") and err.count("\n") == 1, err
        assert "not closed under d/dtau" in err and "exp(-20*tau)" in err


def test_console_script_refuses_a_near_closed_basis(tmp_path):
    p = tmp_path / "c1.toml"
    p.write_text(C1.replace('"exp(tau) + 5e-18*exp(-20*tau)"', '"1 + 3e-8*tau**4"'))
    proc = subprocess.run([str(SCRIPT), "stability", str(p), "--delay", "100"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.startswith("krasovskii: error:") and proc.stderr.count("\n") == 1
    assert "not closed under d/dtau" in proc.stderr and "Traceback" not in proc.stderr
