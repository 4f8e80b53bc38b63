"""Kernel bases m(tau) with dm/dtau = M m (Assumption 1, eq 2).

Reference values come from the paper (eqs 70, 72, Remark 2) or from independent
computations (scipy quadrature, numpy's Legendre series, closed-form integrals).
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial import legendre as npleg
from scipy.integrate import quad

from krasovskii._model.basis import KernelBasis
from krasovskii._errors import ExpressionError, KernelError, ValidationError
from krasovskii._model.expressions import TAU

HYP = settings(max_examples=25, deadline=None)

EXPR_70 = ["1", "sin(12*tau)", "cos(12*tau)"]
EXPR_72 = ["1", "10*exp(tau)*sin(20*tau)", "10*exp(tau)*cos(20*tau)"]

# the same functions written directly (independent of the parser and of expm)
FUNCS_70 = [lambda t: 1.0 + 0.0 * t, lambda t: np.sin(12 * t), lambda t: np.cos(12 * t)]
FUNCS_72 = [lambda t: 1.0 + 0.0 * t, lambda t: 10 * np.exp(t) * np.sin(20 * t),
            lambda t: 10 * np.exp(t) * np.cos(20 * t)]

# paper, eqs (70) and (72)
M_70 = np.array([[0, 0, 0], [0, 0, 12], [0, -12, 0]], dtype=float)
M_72 = np.array([[0, 0, 0], [0, 1, 20], [0, -20, 1]], dtype=float)


@pytest.fixture(scope="module")
def b70():
    return KernelBasis.from_expressions(EXPR_70)


@pytest.fixture(scope="module")
def b72():
    return KernelBasis.from_expressions(EXPR_72)


def quad_gram(funcs, r):
    k = len(funcs)
    G = np.empty((k, k))
    for i in range(k):
        for j in range(i, k):
            G[i, j] = G[j, i] = quad(lambda t: funcs[i](t) * funcs[j](t), -r, 0.0,
                                     limit=400, epsabs=1e-13, epsrel=1e-12)[0]
    return G


def quad_laplace(funcs, s, r, power=0):
    """int_{-r}^0 tau^power e^{s tau} f(tau) dtau for each f, by quadrature."""
    out = []
    for f in funcs:
        def g(t, part):
            v = t ** power * np.exp(s * t) * f(t)
            return v.real if part == 0 else v.imag
        re = quad(g, -r, 0.0, args=(0,), limit=400, epsabs=1e-13, epsrel=1e-12)[0]
        im = quad(g, -r, 0.0, args=(1,), limit=400, epsabs=1e-13, epsrel=1e-12)[0]
        out.append(re + 1j * im)
    return np.array(out)


# ------------------------------------------------------------------ derived M (paper)
def test_derived_M_of_eq_70(b70):
    np.testing.assert_array_equal(b70.M, M_70)
    np.testing.assert_array_equal(b70.m0, [1.0, 0.0, 1.0])
    assert b70.rho == 3


def test_derived_M_of_eq_72(b72):
    np.testing.assert_array_equal(b72.M, M_72)
    np.testing.assert_array_equal(b72.m0, [1.0, 0.0, 10.0])


def test_expressions_are_kept(b72):
    ref = [sp.Integer(1), 10 * sp.exp(TAU) * sp.sin(20 * TAU), 10 * sp.exp(TAU) * sp.cos(20 * TAU)]
    assert len(b72.expressions) == 3
    for got, want in zip(b72.expressions, ref):
        assert sp.simplify(got - want) == 0


def test_basis_arrays_are_read_only(b70):
    with pytest.raises(ValueError):
        b70.M[0, 0] = 1.0
    with pytest.raises(ValueError):
        b70.m0[0] = 2.0


# ------------------------------------------------------------------ Gram matrices
@pytest.mark.parametrize("r", [0.05, 0.13, 0.3, 1.0, 2.6])
def test_gram_of_eq_70_vs_quad(b70, r):
    G = b70.gram(r)
    assert G.shape == (3, 3)
    np.testing.assert_allclose(G, G.T, rtol=0, atol=0)
    np.testing.assert_allclose(G, quad_gram(FUNCS_70, r), rtol=1e-10, atol=1e-12 * r)


@pytest.mark.parametrize("r", [0.1, 0.5, 1.0, 3.0])
def test_gram_of_eq_72_vs_quad(b72, r):
    G = b72.gram(r)
    ref = quad_gram(FUNCS_72, r)
    np.testing.assert_allclose(G, ref, rtol=1e-10, atol=1e-11 * np.max(np.abs(ref)))
    assert np.all(np.linalg.eigvalsh(G) > 0)  # linearly independent functions


@HYP
@given(r=st.floats(0.01, 5.0))
def test_gram_of_eq_70_random_r(b70, r):
    np.testing.assert_allclose(b70.gram(r), quad_gram(FUNCS_70, r), rtol=1e-9, atol=1e-12)


def test_gram_at_minus_r(b72):
    r = 0.7
    np.testing.assert_allclose(b72.at_minus_r(r), [f(-r) for f in FUNCS_72], rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("r", [0.0, -1.0, float("nan"), float("inf"), "abc"])
def test_gram_rejects_bad_r(b70, r):
    with pytest.raises(ValidationError, match=r"^r: "):
        b70.gram(r)


@HYP
@given(degree=st.integers(0, 5), r=st.floats(0.01, 50.0))
def test_legendre_gram_is_diagonal_remark_2(degree, r):
    # (the closed-form Gram loses about 1.3 digits per degree: ~1e-8 r at degree 6; see
    # test_legendre_gram_high_degree)
    G = KernelBasis.legendre(degree, r).gram(r)
    want = np.diag([r / (2 * i + 1) for i in range(degree + 1)])
    np.testing.assert_allclose(G, want, rtol=0, atol=1e-8 * r)


@pytest.mark.parametrize("degree", [8, 10, 12])
def test_legendre_gram_high_degree(degree):
    r = 1.0
    G = KernelBasis.legendre(degree, r).gram(r)
    want = np.diag([r / (2 * i + 1) for i in range(degree + 1)])
    np.testing.assert_allclose(G, want, rtol=0, atol=1e-8 * r)


@HYP
@given(degree=st.integers(0, 6), r=st.floats(0.05, 20.0),
       u=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=5))
def test_legendre_evaluation_vs_numpy(degree, r, u):
    taus = -r * np.asarray(u)
    b = KernelBasis.legendre(degree, r)
    x = 2.0 * (taus + r) / r - 1.0  # [-r, 0] -> [-1, 1]
    want = np.column_stack([npleg.legval(x, np.eye(degree + 1)[i]) for i in range(degree + 1)])
    np.testing.assert_allclose(b(taus), want, rtol=0, atol=1e-9)
    # the symbolic expressions describe the same polynomials
    for i, ex in enumerate(b.expressions):
        f = sp.lambdify(TAU, ex, "numpy")
        np.testing.assert_allclose(np.broadcast_to(f(taus), taus.shape), want[:, i],
                                   rtol=0, atol=1e-9)


def test_legendre_end_values():
    r = 0.8
    b = KernelBasis.legendre(5, r)
    np.testing.assert_allclose(b(0.0), np.ones(6), atol=1e-12)
    np.testing.assert_allclose(b(-r), (-1.0) ** np.arange(6), atol=1e-12)


@HYP
@given(degree=st.integers(0, 6), r=st.floats(0.2, 3.0))
def test_monomial_gram_closed_form(degree, r):
    G = KernelBasis.monomials(degree).gram(r)
    k = np.add.outer(np.arange(degree + 1), np.arange(degree + 1))
    want = (-1.0) ** k * r ** (k + 1) / (k + 1)  # int_{-r}^0 tau^k dtau
    np.testing.assert_allclose(G, want, rtol=0, atol=1e-9 * np.max(np.abs(want)))


@HYP
@given(degree=st.integers(0, 8), tau=st.floats(-2.0, 0.0))
def test_monomial_evaluation(degree, tau):
    b = KernelBasis.monomials(degree)
    want = tau ** np.arange(degree + 1)
    np.testing.assert_allclose(b(tau), want, rtol=1e-12, atol=1e-12)
    expected_M = np.diag(np.arange(1.0, degree + 1), -1)  # d/dtau tau^k = k tau^(k-1)
    np.testing.assert_array_equal(b.M, expected_M)


@pytest.mark.parametrize("bad", [-1, 1.5, True, "2", None])
def test_degree_validation(bad):
    with pytest.raises(ValidationError, match=r"degree: expected a non-negative integer"):
        KernelBasis.monomials(bad)
    with pytest.raises(ValidationError, match=r"degree: expected a non-negative integer"):
        KernelBasis.legendre(bad, 1.0)


@pytest.mark.parametrize("r", [0.0, -2.0, float("nan")])
def test_legendre_needs_positive_r(r):
    with pytest.raises(ValidationError, match=r"^r: "):
        KernelBasis.legendre(3, r)


# ------------------------------------------------------------------ evaluation
@pytest.mark.parametrize("which", ["70", "72"])
def test_evaluation_vs_the_expressions(which, b70, b72):
    b, funcs, exprs = (b70, FUNCS_70, EXPR_70) if which == "70" else (b72, FUNCS_72, EXPR_72)
    taus = np.linspace(-2.6, 0.0, 41)
    want = np.column_stack([f(taus) for f in funcs])
    got = b(taus)
    assert got.shape == (41, 3)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-11 * np.max(np.abs(want)))
    # the stored sympy expressions agree with the numbers, too
    for i, ex in enumerate(b.expressions):
        f = sp.lambdify(TAU, ex, "numpy")
        np.testing.assert_allclose(np.broadcast_to(f(taus), taus.shape), want[:, i],
                                   rtol=1e-13, atol=1e-13)
    # scalar tau -> (rho,), nested arrays keep their shape
    assert b(-0.3).shape == (3,)
    np.testing.assert_allclose(b(-0.3), [f(-0.3) for f in funcs], rtol=1e-12, atol=1e-13)
    assert b(np.zeros((2, 5))).shape == (2, 5, 3)


# ------------------------------------------------------------------ Laplace transform
S_72 = [0.0, -1 + 20j, -1 - 20j, 0.7 - 3j, 5.0, -2.5 + 0.5j]


@pytest.mark.parametrize("s", S_72)
@pytest.mark.parametrize("r", [0.3, 1.0])
def test_laplace_of_eq_72_vs_quad(b72, s, r):
    J, dJ = b72.laplace(s, r, derivative=True)
    assert J.shape == dJ.shape == (3,)
    np.testing.assert_allclose(J, quad_laplace(FUNCS_72, s, r), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(dJ, quad_laplace(FUNCS_72, s, r, power=1), rtol=1e-10, atol=1e-12)
    assert np.allclose(b72.laplace(s, r), J, rtol=0, atol=0)


def test_laplace_at_minus_eigenvalues_of_M(b70, b72):
    """Where sI + M is singular the naive (sI + M)^{-1}(...) formula breaks down."""
    mus = np.linalg.eigvals(M_72)
    np.testing.assert_allclose(sorted(mus, key=lambda z: (z.real, z.imag)),
                               [0, 1 - 20j, 1 + 20j], atol=1e-12)
    r = 1.0
    for s in -mus:
        J = b72.laplace(s, r)
        assert np.all(np.isfinite(J))
        np.testing.assert_allclose(J, quad_laplace(FUNCS_72, s, r), rtol=1e-10, atol=1e-12)
    # eq (70): eig(M) = 0, +-12j ; at s = 0, J is the plain integral of m
    r = 0.13
    J0 = b70.laplace(0.0, r)
    np.testing.assert_allclose(J0.real, [r, (np.cos(12 * r) - 1) / 12, np.sin(12 * r) / 12],
                               rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(J0.imag, 0.0, atol=1e-15)
    for s in (12j, -12j):
        np.testing.assert_allclose(b70.laplace(s, r), quad_laplace(FUNCS_70, s, r),
                                   rtol=1e-10, atol=1e-13)


@pytest.mark.parametrize("s", [0.0, -1 + 20j, 0.4 + 2j, -3.0])
def test_laplace_derivative_vs_finite_differences(b72, s):
    r, h = 1.0, 1e-5
    _, dJ = b72.laplace(s, r, derivative=True)
    fd_re = (b72.laplace(s + h, r) - b72.laplace(s - h, r)) / (2 * h)
    fd_im = (b72.laplace(s + 1j * h, r) - b72.laplace(s - 1j * h, r)) / (2j * h)  # analytic
    np.testing.assert_allclose(dJ, fd_re, rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(dJ, fd_im, rtol=1e-7, atol=1e-8)


def test_laplace_is_vectorised(b72):
    s = np.array([[0.0, -1 + 20j, 2j], [0.5, -0.5 - 1j, 3.0]])
    J, dJ = b72.laplace(s, 0.6, derivative=True)
    assert J.shape == dJ.shape == (2, 3, 3)
    for idx in np.ndindex(s.shape):
        Jk, dJk = b72.laplace(s[idx], 0.6, derivative=True)
        np.testing.assert_allclose(J[idx], Jk, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(dJ[idx], dJk, rtol=1e-13, atol=1e-15)


# ------------------------------------------------------------------ orthonormalisation
@pytest.mark.parametrize("which, r", [("70", 0.13), ("70", 2.6), ("72", 1.0), ("72", 0.2)])
def test_orthonormalized_has_identity_gram(which, r, b70, b72):
    b, funcs = (b70, FUNCS_70) if which == "70" else (b72, FUNCS_72)
    o = b.orthonormalized(r)
    np.testing.assert_allclose(o.gram(r), np.eye(3), rtol=0, atol=1e-10)
    # it is the same function space: m~ = T m with T the orthonormalizer
    T = b.orthonormalizer(r)
    taus = np.linspace(-r, 0, 9)
    np.testing.assert_allclose(o(taus), b(taus) @ T.T, rtol=0, atol=1e-9)
    # and orthonormal by quadrature, independently of the closed form
    mt = [lambda t, i=i: (T @ np.array([f(t) for f in funcs]))[i] for i in range(3)]
    np.testing.assert_allclose(quad_gram(mt, r), np.eye(3), rtol=0, atol=1e-8)


@HYP
@given(r=st.floats(0.05, 3.0))
def test_orthonormalized_random_r(b72, r):
    np.testing.assert_allclose(b72.orthonormalized(r).gram(r), np.eye(3), rtol=0, atol=1e-9)


def test_transformed_basis_keeps_the_functions(b72):
    T = np.array([[1.0, 0.5, 0.0], [0.0, 2.0, -1.0], [0.3, 0.0, 1.0]])
    t = b72.transformed(T)
    np.testing.assert_allclose(t.M, T @ M_72 @ np.linalg.inv(T), rtol=1e-12, atol=1e-12)
    taus = np.linspace(-1, 0, 5)
    np.testing.assert_allclose(t(taus), b72(taus) @ T.T, rtol=1e-11, atol=1e-11)


# ------------------------------------------------------------------ errors
@pytest.mark.parametrize("exprs, message", [
    (["sin(tau)"], r"not closed under d/dtau.*basis\[0\] = sin\(tau\)"),
    (["1", "tau**2"], r"not closed under d/dtau.*basis\[1\] = tau\*\*2"),
    (["exp(tau)", "sin(3*tau)"], r"not closed under d/dtau.*basis\[1\]"),
    (["1", "tau", "2*tau+1"], r"linearly dependent"),
    (["sin(2*tau)", "cos(2*tau)", "sin(2*tau)"], r"linearly dependent"),
    (["exp(tau)", "2*exp(tau)"], r"linearly dependent"),
    ([], r"expected at least one function"),
    (["0"], r"basis\[0\]: 0 vanishes identically"),
    ("sin(tau)", r"expected a list of expressions"),
    (["exp(-800*tau)"], r"not finite"),
])
def test_inadmissible_bases(exprs, message):
    with pytest.raises(KernelError, match=message) as info:
        KernelBasis.from_expressions(exprs)
    assert "\n" not in str(info.value)
    assert isinstance(info.value, ValidationError)


def test_unknown_symbol():
    # a sympy expression with a foreign symbol reaches the basis check
    with pytest.raises(KernelError, match=r"basis\[1\]: unknown symbols \['x'\]"):
        KernelBasis.from_expressions(["1", sp.Symbol("x") * TAU])
    # a string naming an unknown symbol is stopped earlier, by the grammar
    # (documented in KernelBasis.from_expressions: ExpressionError)
    with pytest.raises(ExpressionError, match=r"basis\[0\]: the name 'x' is not allowed"):
        KernelBasis.from_expressions(["x"])


def test_raw_constructor_checks_independence_and_shapes():
    with pytest.raises(KernelError, match=r"linearly dependent"):
        KernelBasis(M=np.zeros((2, 2)), m0=[1.0, 1.0])  # two constant functions
    with pytest.raises(ValidationError, match=r"basis\.M: expected a non-empty square matrix"):
        KernelBasis(M=np.zeros((2, 3)), m0=[1.0, 0.0])
    with pytest.raises(ValidationError, match=r"basis\.m0"):
        KernelBasis(M=np.zeros((2, 2)), m0=[1.0, 0.0, 0.0])
    with pytest.raises(ValidationError, match=r"basis\.expressions: expected 1 expressions, got 2"):
        KernelBasis(M=[[0.0]], m0=[1.0], expressions=(sp.Integer(1), TAU))
