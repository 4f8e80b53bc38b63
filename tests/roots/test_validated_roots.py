"""Validated roots (issue 11): every reported root proved on the exact characteristic
equation, checked against an independent 50-digit computation; spurious candidates are
listed apart and never set the abscissa."""

from __future__ import annotations

import json
from fractions import Fraction

import mpmath
import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from krasovskii._interface import cli
from krasovskii._interface.files import example_path, read_system_file
from krasovskii._judges.spectrum import spectrum
from krasovskii._judges.spectrum.validate import validate_roots
from krasovskii._model.basis import KernelBasis
from krasovskii._model.expressions import TAU
from krasovskii._model.system import DelaySystem
from krasovskii._proofs import characteristic_data

pytestmark = pytest.mark.proofs

EXAMPLES = ["example_4_1", "example_4_1_expr", "example_4_2_1", "example_4_2_1_expr",
            "example_4_2_2", "example_4_2_2_expr"]


def _mp(x):
    f = Fraction(repr(float(x)))
    return mpmath.mpf(f.numerator) / f.denominator


def _delta_mp(system, r, s):
    """det Delta(s) and d/ds det Delta(s) at 50 digits for the model as written (every
    number the decimal it spells), J(s) and J'(s) by quadrature of the basis functions
    themselves: independent of the closed forms and of the exact basis data of the
    library."""
    n, rho = system.n, system.rho
    exprs = [e.xreplace({f: sp.Rational(repr(float(f))) for f in e.atoms(sp.Float)})
             for e in system.basis.expressions]
    fns = [sp.lambdify(TAU, e, "mpmath") for e in exprs]
    r = _mp(r)
    J = [mpmath.quad(lambda t, f=f: mpmath.exp(s * t) * f(t), [-r, 0]) for f in fns]
    dJ = [mpmath.quad(lambda t, f=f: t * mpmath.exp(s * t) * f(t), [-r, 0]) for f in fns]
    A1, A2, A3 = (np.asarray(X, float) for X in (system.A1, system.A2, system.A3))
    e = mpmath.exp(-s * r)
    D = [[(s if a == b else 0) - _mp(A1[a, b]) - _mp(A2[a, b]) * e
          - sum(J[i] * _mp(A3[a, i * n + b]) for i in range(rho)) for b in range(n)]
         for a in range(n)]
    Dp = [[(1 if a == b else 0) + r * _mp(A2[a, b]) * e
           - sum(dJ[i] * _mp(A3[a, i * n + b]) for i in range(rho)) for b in range(n)]
          for a in range(n)]
    if n == 1:
        return D[0][0], Dp[0][0]
    det = D[0][0] * D[1][1] - D[0][1] * D[1][0]
    ddet = Dp[0][0] * D[1][1] + D[0][0] * Dp[1][1] - Dp[0][1] * D[1][0] - D[0][1] * Dp[1][0]
    return det, ddet


def _contains_a_zero(system, r, enc):
    """Newton's method on det Delta at 50 digits from the enclosure's centre converges to
    a zero inside the enclosure (three steps from a simple root 1e-15 away: 1e-45)."""
    with mpmath.workdps(50):
        c = mpmath.mpc(enc.center.real, enc.center.imag)
        z = c
        for _ in range(3):
            f, fp = _delta_mp(system, r, z)
            z = z - f / fp
        f, _ = _delta_mp(system, r, z)
        scale = 1 + abs(z)
        return abs(f) < mpmath.mpf(10) ** -30 * scale and \
            abs(z - c) <= enc.radius * (1 + 1e-9) + mpmath.mpf(10) ** -35


# ----------------------------------------------------------------------------- examples
@pytest.mark.parametrize("name", EXAMPLES)
def test_every_root_of_the_shipped_examples_is_validated(name):
    sf = read_system_file(example_path(name))
    for r in ([sf.delay] if sf.delay else [0.13, 0.3]):
        plain = spectrum(sf.system, r, count=6)
        res = spectrum(sf.system, r, count=6, validate=True,
                       exact=characteristic_data(sf.system, r, sf.literals))
        assert all(res.validated) and res.abscissa_validated
        assert res.abscissa == plain.abscissa
        for z, e in zip(res.roots, res.enclosures):
            # validated roots agree with the float ones to 1e-10
            assert abs(e.center - z) <= 1e-10 * (1 + abs(z))
            assert e.radius < 1e-10


def test_roots_json_contract(capsys):
    ex = str(example_path("example_4_1"))
    assert cli.main(["roots", ex, "--delay", "0.3", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert len(d["validated"]) == len(d["enclosure_radius"]) == len(d["roots"])
    assert all(d["validated"]) and d["abscissa_validated"] is True and d["unvalidated"] == []
    # the real root of s - 0.395 + 5 int_{-0.3}^0 cos(12 t) e^{s t} dt (mpmath, 30 digits)
    with mpmath.workdps(30):
        exact = mpmath.findroot(lambda s: s - mpmath.mpf("0.395") + 5 * mpmath.quad(
            lambda t: mpmath.cos(12 * t) * mpmath.exp(s * t), [-mpmath.mpf("0.3"), 0]), 0.5)
    assert d["abscissa"] == pytest.approx(float(exact), abs=1e-12)
    assert cli.main(["roots", ex, "--delay", "0.3", "--json", "--no-validate"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert not {"validated", "enclosure_radius", "abscissa_validated"} & set(d)


# ----------------------------------------------------------------------------- spurious
def test_a_spurious_candidate_fails_and_never_sets_the_abscissa(monkeypatch, ex41_system):
    import krasovskii._judges.spectrum.roots as roots_mod
    real = roots_mod._compute

    def with_a_fake(system, r, count, N):
        out = real(system, r, count, N)
        # a point with a tiny float residual claim, where det Delta has no zero
        fake = complex(out.roots[0].real + 0.4, 0.0)
        return out._replace(roots=np.concatenate([[fake], out.roots]),
                            residuals=np.concatenate([[1e-16], out.residuals]),
                            verdict="unstable")

    monkeypatch.setattr(roots_mod, "_compute", with_a_fake)
    res = spectrum(ex41_system, 0.13, count=4, validate=True)
    assert res.validated[0] is False and res.roots[0] in res.unvalidated
    assert res.abscissa == pytest.approx(-0.02208026, abs=1e-8)  # the true rightmost root
    assert res.abscissa_validated is False  # a failed candidate lies to its right
    assert res.verdict == "unknown"  # the float "unstable" rested on the fake alone
    assert json.loads(json.dumps(res.to_dict()))["unvalidated"] == [[res.roots[0].real, 0.0]]


def test_a_double_root_is_validated_by_the_argument_principle():
    # s - a2 e^{-s} = 0 with a2 = -1/e has the double root s = -1 (r = 1)
    s = DelaySystem(A1=[[0.0]], A2=[[-float(mpmath.exp(-1))]])
    enc = validate_roots(s, 1.0, [-1.0 + 1e-9j, -1.0 - 1e-9j])
    assert all(e.validated for e in enc)
    e = enc[0]
    assert e.method == "argument principle" and e.multiplicity == 2
    assert abs(e.center - (-1.0)) <= e.radius and e.radius < 1e-3


def test_a_point_that_is_not_a_root_is_not_validated(ex41_system):
    enc = validate_roots(ex41_system, 0.3, [0.3, 0.5205490550890522, -3.0 + 2.0j])
    assert [e.validated for e in enc] == [False, True, False]
    assert enc[1].real_lower > 0


# ----------------------------------------------------------------------------- property
_BASES = {"trig": lambda w: KernelBasis.from_expressions(["1", f"sin({w}*tau)", f"cos({w}*tau)"]),
          "poly": lambda w: KernelBasis.from_expressions(["1", "tau"]),
          "exp": lambda w: KernelBasis.from_expressions([f"exp({w / 4}*tau)"])}


@st.composite
def systems(draw):
    n = draw(st.integers(1, 2))
    kind = draw(st.sampled_from(sorted(_BASES)))
    w = draw(st.integers(1, 12))
    basis = _BASES[kind](w)
    coef = st.integers(-20, 20).map(lambda k: k / 10)
    A1 = [[draw(coef) for _ in range(n)] for _ in range(n)]
    A2 = [[draw(coef) for _ in range(n)] for _ in range(n)]
    A3 = [[draw(coef) for _ in range(n * basis.rho)] for _ in range(n)]
    r = draw(st.integers(1, 20)) / 10
    return DelaySystem(A1=A1, A2=A2, A3=A3, basis=basis), r


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(systems())
def test_no_validated_root_is_spurious(case):
    system, r = case
    res = spectrum(system, r, count=3, validate=True, exact=characteristic_data(system, r))
    for z, enc in zip(res.roots, res.enclosures):
        if enc.validated and enc.root.imag >= 0 and enc.method == "krawczyk":
            assert _contains_a_zero(system, r, enc), (z, enc)


def test_stable_is_not_kept_when_a_validated_disc_reaches_the_right_half_plane(monkeypatch,
                                                                               ex41_system):
    """A validated enclosure proves a root somewhere in its disc: if the disc of the
    rightmost root reaches Re s >= 0 (a cluster's disc may be ~1e-2 wide), "stable" is not
    proved and must read "unknown"."""
    import dataclasses

    import krasovskii._judges.spectrum.validate as val
    real = val.validate_roots

    def wide(system, r, roots, exact=None):
        out = list(real(system, r, roots, exact=exact))
        e = out[0]  # Ex 4.1 at r = 0.13: the rightmost root -0.0221, now in a wide disc
        out[0] = dataclasses.replace(e, radius=0.05, real_upper=e.center.real + 0.05)
        return out
    res = spectrum(ex41_system, 0.13, count=4, validate=True)
    assert res.verdict == "stable"
    monkeypatch.setattr(val, "validate_roots", wide)
    res = spectrum(ex41_system, 0.13, count=4, validate=True)
    assert res.verdict == "unknown" and "reaches Re s >= 0" in res.reason
