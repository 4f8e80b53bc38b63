"""Kernels written as expressions: the derived basis and coefficients (Remark 11)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from krasovskii import DelaySystem, KernelBasis
from krasovskii._interface import files as io
from krasovskii._errors import DimensionError, ExpressionError, KernelError, ValidationError
from krasovskii._model.expressions import TAU, parse_expression
from krasovskii._model.kernels import derive_basis, project_onto_basis
from krasovskii._model.system import system_from_kernels

# eq (71): the kernels of Examples 4.2.1 / 4.2.2
A3_71 = [["-0.4 - 0.1*exp(tau)*sin(20*tau) + 0.3*exp(tau)*cos(20*tau)",
          "1 + 0.2*exp(tau)*sin(20*tau) + 0.2*exp(tau)*cos(20*tau)"],
         ["-1 + 0.01*exp(tau)*sin(20*tau) - 0.2*exp(tau)*cos(20*tau)",
          "0.4 + 0.3*exp(tau)*sin(20*tau) + 0.4*exp(tau)*cos(20*tau)"]]
C3_71 = [["0.2*exp(tau)*sin(20*tau)", "0.1 + 0.1*exp(tau)*cos(20*tau)"],
         ["0.1*exp(tau)*sin(20*tau) - 0.1*exp(tau)*cos(20*tau)",
          "-0.2 + 0.3*exp(tau)*sin(20*tau)"]]
SYS_421 = dict(A1=[[0, 0], [0, 0.1]], A2=[[-1, -1], [0, 0.9]], B1=[[0], [1]],
               B2=[[0.1, -0.11], [0.21, 0.1]], C1=[[-0.1, 0.2], [0, 0.1]],
               C2=[[-0.1, 0], [0, 0.2]], D1=[[0.2], [0.3]], D2=[[0.1, 0.2], [0.12, 0.1]])
BASIS_72 = ["1", "10*exp(tau)*sin(20*tau)", "10*exp(tau)*cos(20*tau)"]


def _direct(entries, taus):
    """Evaluate expression strings directly (lambdify of the parsed expression)."""
    out = []
    for e in entries:
        f = sp.lambdify(TAU, parse_expression(e), "numpy")
        out.append(np.broadcast_to(np.asarray(f(taus), dtype=float), taus.shape))
    return np.column_stack(out)


def _rel_err(got, ref):
    return float(np.max(np.abs(got - ref)) / max(np.max(np.abs(ref)), 1e-300))


def _reproduces(entries, r=1.0, tol=1e-12, include_constant=False):
    # the derivation itself: the smallest closed span of the entries (the library adds the
    # constant function by default; see test_example_4_1 and test_constant_is_added)
    basis, C = derive_basis(entries, include_constant=include_constant)
    taus = np.linspace(-r, 0.0, 301)
    assert _rel_err(basis(taus) @ C.T, _direct(entries, taus)) < tol
    return basis, C


def _spans(basis, exprs):
    """True if span(basis) == span(exprs) (same dimension, each in the other's span)."""
    taus = np.linspace(-1.0, 0.0, 60)
    U = basis(taus)
    V = _direct(exprs, taus)
    rank = np.linalg.matrix_rank
    return U.shape[1] == V.shape[1] == rank(U, 1e-9) == rank(V, 1e-9) == rank(np.hstack([U, V]), 1e-9)


# ------------------------------------------------------------------ the paper's examples
class TestPaperKernels:
    def test_71_basis_rho3_and_reproduction(self):
        s = system_from_kernels(A3_tau=A3_71, C3_tau=C3_71, **SYS_421)
        assert s.rho == 3
        assert [str(e) for e in s.basis.expressions] == [
            "1", "exp(tau)*sin(20*tau)", "exp(tau)*cos(20*tau)"]
        A3e = [e for row in A3_71 for e in row]
        C3e = [e for row in C3_71 for e in row]
        for r in (1.0, 10.0):
            taus = np.linspace(-r, 0.0, 301)
            assert _rel_err(s.A3_tilde(taus).reshape(len(taus), -1), _direct(A3e, taus)) < 1e-12
            assert _rel_err(s.C3_tilde(taus).reshape(len(taus), -1), _direct(C3e, taus)) < 1e-12

    def test_71_same_space_and_kernels_as_72(self):
        s = system_from_kernels(A3_tau=A3_71, C3_tau=C3_71, **SYS_421)
        assert _spans(s.basis, BASIS_72)
        paper = io.read_system_file(io.example_path("example_4_2_1")).system
        taus = np.linspace(-1.0, 0.0, 201)
        assert np.max(np.abs(s.A3_tilde(taus) - paper.A3_tilde(taus))) < 1e-13
        assert np.max(np.abs(s.C3_tilde(taus) - paper.C3_tilde(taus))) < 1e-13
        # (72) is ours with the oscillating functions scaled by 10 (Remark 12)
        blk = paper.kernel_blocks("A3")
        np.testing.assert_allclose(s.kernel_blocks("A3"), blk * np.array([1, 10, 10])[:, None, None],
                                   atol=1e-14)

    def test_71_with_basis_72_gives_the_papers_73(self):
        s = system_from_kernels(A3_tau=A3_71, C3_tau=C3_71, **SYS_421,
                                basis=KernelBasis.from_expressions(BASIS_72))
        paper = io.read_system_file(io.example_path("example_4_2_1")).system
        np.testing.assert_allclose(s.A3, paper.A3, atol=1e-13)
        np.testing.assert_allclose(s.C3, paper.C3, atol=1e-13)

    def test_example_4_1(self):
        basis, C = _reproduces(["-5*cos(12*tau)"], r=2.6)
        # the smallest closed span of the kernel: (70) without its constant
        assert basis.rho == 2
        assert basis.expressions == (sp.sin(12 * TAU), sp.cos(12 * TAU))
        np.testing.assert_array_equal(C, [[0.0, -5.0]])
        np.testing.assert_array_equal(basis.M, [[0, 12], [-12, 0]])
        # by default the constant is added: exactly the paper's (70)
        basis, C = _reproduces(["-5*cos(12*tau)"], r=2.6, include_constant=True)
        assert basis.expressions == (1, sp.sin(12 * TAU), sp.cos(12 * TAU))
        np.testing.assert_array_equal(basis.M, [[0, 0, 0], [0, 0, 12], [0, -12, 0]])
        np.testing.assert_array_equal(C, [[0.0, 0.0, -5.0]])
        s = system_from_kernels(A1=[[0.395]], A3_tau=[["-5*cos(12*tau)"]])
        assert s.rho == 3
        taus = np.linspace(-2.6, 0.0, 301)
        assert _rel_err(s.A3_tilde(taus)[:, 0, 0], -5 * np.cos(12 * taus)) < 1e-12

    def test_example_4_1_with_basis_70(self):
        b70 = KernelBasis.from_expressions(["1", "sin(12*tau)", "cos(12*tau)"])
        s = DelaySystem.from_kernels(A1=[[0.395]], A3_tau=[["-5*cos(12*tau)"]], basis=b70)
        np.testing.assert_allclose(s.A3, [[0, 0, -5]], atol=1e-14)


# ------------------------------------------------------------------ function classes
class TestDerivedBasis:
    def test_polynomial(self):
        basis, C = _reproduces(["1 + 2*tau + tau^3"], r=10.0)
        assert basis.expressions == (1, TAU, TAU ** 2, TAU ** 3)
        np.testing.assert_array_equal(C, [[1, 2, 0, 1]])
        assert _spans(basis, ["1", "tau", "tau^2", "tau^3"])

    def test_tau_exp_sin_needs_four(self):
        basis, C = _reproduces(["tau*exp(2*tau)*sin(3*tau)"], r=3.0)
        assert basis.rho == 4
        assert _spans(basis, ["exp(2*tau)*sin(3*tau)", "exp(2*tau)*cos(3*tau)",
                              "tau*exp(2*tau)*sin(3*tau)", "tau*exp(2*tau)*cos(3*tau)"])

    def test_tau_exp_allowed(self):
        basis, C = _reproduces(["tau*exp(tau)"])
        assert basis.expressions == (sp.exp(TAU), TAU * sp.exp(TAU))
        np.testing.assert_array_equal(C, [[0, 1]])

    def test_sinh_cosh(self):
        basis, C = _reproduces(["sinh(2*tau)", "3*cosh(2*tau) - 1", "cosh(tau)*sinh(tau)"])
        assert basis.rho == 3
        assert _spans(basis, ["1", "exp(2*tau)", "exp(-2*tau)"])
        np.testing.assert_allclose(C[2], C[0] / 2, atol=1e-15)  # sinh cosh = sinh(2 tau)/2

    def test_product_of_trig_gives_sum_frequencies(self):
        basis, C = _reproduces(["sin(2*tau)*cos(3*tau)"], r=5.0)
        assert basis.rho == 4
        assert _spans(basis, ["sin(tau)", "cos(tau)", "sin(5*tau)", "cos(5*tau)"])

    def test_powers_and_cancellation(self):
        basis, C = _reproduces(["sin(tau)^2 + cos(tau)^2"])
        assert basis.expressions == (1,) and np.allclose(C, [[1]])
        basis, _ = _reproduces(["cos(tau)^3"])
        assert _spans(basis, ["sin(tau)", "cos(tau)", "sin(3*tau)", "cos(3*tau)"])

    def test_constant_and_zero_kernels(self):
        s = system_from_kernels(A1=[[1, 0], [0, 2]], A3_tau=[[3, "0.5"], [0, "-1"]])
        assert s.rho == 1 and s.basis.expressions == (1,)
        np.testing.assert_array_equal(s.A3, [[3, 0.5], [0, -1]])
        z = system_from_kernels(A1=[[1]], A3_tau=[["0"]])
        assert z.rho == 1 and not np.any(z.A3)

    def test_one_basis_for_A3_and_C3(self):
        s = system_from_kernels(A1=np.eye(2), A3_tau=[["cos(tau)", 0], [0, "tau"]],
                                C3_tau=[["exp(-tau)", "1"]], C1=[[1, 0]])
        assert s.rho == 5 and s.A3.shape == (2, 10) and s.C3.shape == (1, 10)
        taus = np.linspace(-2, 0, 50)
        np.testing.assert_allclose(s.A3_tilde(taus)[:, 0, 0], np.cos(taus), atol=1e-13)
        np.testing.assert_allclose(s.A3_tilde(taus)[:, 1, 1], taus, atol=1e-13)
        np.testing.assert_allclose(s.C3_tilde(taus)[:, 0, 0], np.exp(-taus), atol=1e-13)

    def test_closure_M_matches_derivatives(self):
        basis, _ = derive_basis(["tau^2*exp(-tau)*cos(4*tau) + sinh(tau) + tau"])
        taus = np.linspace(-1, 0, 25)
        d = np.column_stack([np.broadcast_to(np.asarray(
            sp.lambdify(TAU, sp.diff(e, TAU), "numpy")(taus), float), taus.shape)
            for e in basis.expressions])
        np.testing.assert_allclose(d, basis(taus) @ basis.M.T, atol=1e-11)

    def test_scale_on(self):
        basis, C = derive_basis(["tau^3 + 2*exp(-tau)"], scale_on=3.0)
        taus = np.linspace(-3, 0, 301)
        mx = np.max(np.abs(basis(taus)), axis=0)
        assert np.all((mx > 0.99) & (mx < 1.01))
        np.testing.assert_allclose(basis(taus) @ C[0], taus ** 3 + 2 * np.exp(-taus), rtol=1e-12)

    def test_sympy_input_with_plain_tau_symbol(self):
        t = sp.Symbol("tau")
        basis, C = derive_basis([sp.cos(3 * t)], include_constant=False)
        assert basis.rho == 2


# ------------------------------------------------------------------ errors
class TestErrors:
    @pytest.mark.parametrize("bad", ["1/(1+tau)", "exp(tau**2)", "tau**(1/2)",
                                     "sin(tau)**-1", "exp(sin(tau))", "tau**tau", "1/tau"])
    def test_outside_the_class(self, bad):
        with pytest.raises(KernelError, match=r"A3_tau\[0\]\[1\]: .* is not an exponential "
                                              r"polynomial( \(.*\))?; supported: sums of tau\^k"):
            system_from_kernels(A1=np.eye(2), A3_tau=[["1", bad], ["0", "cos(tau)"]])

    def test_message_example(self):
        with pytest.raises(KernelError) as exc:
            system_from_kernels(A1=[[1]], A3_tau=[["1/(1+tau)"]])
        assert str(exc.value).startswith("A3_tau[0][0]: 1/(tau + 1) is not an exponential "
                                         "polynomial; supported:")

    def test_grammar(self):
        with pytest.raises(ExpressionError, match=r"C3_tau\[0\]\[0\]"):
            system_from_kernels(A1=[[1]], A3_tau=[["1"]], C3_tau=[["sqrt(-tau)"]])
        with pytest.raises(ExpressionError):
            system_from_kernels(A1=[[1]], A3_tau=[["x*tau"]])

    def test_malicious_entry_never_runs(self, tmp_path, monkeypatch):
        monkeypatch.chdir(tmp_path)
        payload = "__import__('os').system('touch pwned')"
        with pytest.raises(ExpressionError):
            system_from_kernels(A1=[[1]], A3_tau=[[payload]])
        with pytest.raises(ExpressionError):
            derive_basis([payload])
        f = tmp_path / "evil.toml"
        f.write_text(f'[system]\nA1 = [[1]]\n[kernel]\nA3_tau = [["{payload}"]]\n')
        with pytest.raises(ValidationError):
            io.read_system_file(f)
        assert not (tmp_path / "pwned").exists()

    def test_shapes(self):
        with pytest.raises(DimensionError, match="A3_tau: expected a rectangular matrix"):
            system_from_kernels(A1=np.eye(2), A3_tau=[["1", "2"], ["3"]])
        with pytest.raises(DimensionError, match=r"A3_tau: expected shape \(2, 2\), got \(1, 2\)"):
            system_from_kernels(A1=np.eye(2), A3_tau=[["1", "2"]])
        with pytest.raises(DimensionError, match=r"A3_tau: expected shape \(1, 1\)"):
            system_from_kernels(A1=[[1]], A3_tau=[["1", "2"], ["3", "4"]])
        with pytest.raises(DimensionError, match="A3_tau: expected a nested list"):
            system_from_kernels(A1=[[1]], A3_tau=["cos(tau)"])
        with pytest.raises(DimensionError, match=r"C3_tau: expected shape \(\?, 1\)"):
            system_from_kernels(A1=[[1]], C3_tau=[["1", "2"]])
        with pytest.raises(DimensionError, match=r"C3_tau: expected 2 rows \(as C1\)"):
            system_from_kernels(A1=[[1]], C3_tau=[["1"]], C1=[[1], [2]])
        with pytest.raises(ValidationError, match=r"A3_tau\[0\]\[0\]"):
            system_from_kernels(A1=[[1]], A3_tau=[[True]])

    def test_not_in_given_basis(self):
        with pytest.raises(KernelError, match=r"A3_tau\[0\]\[0\]: cos\(tau\) is not in the span"):
            system_from_kernels(A1=[[1]], A3_tau=[["cos(tau)"]], basis=KernelBasis.monomials(3))


# ------------------------------------------------------------------ system files
@pytest.mark.parametrize("name", ["example_4_1", "example_4_2_1", "example_4_2_2"])
def test_io_expr_files_match_explicit_files(name):
    se = io.read_system_file(io.example_path(name + "_expr")).system
    sx = io.read_system_file(io.example_path(name)).system
    for r in (1.0, 2.6):
        taus = np.linspace(-r, 0.0, 201)
        ka, kx = se.A3_tilde(taus), sx.A3_tilde(taus)
        assert np.max(np.abs(ka - kx)) <= 1e-12 * np.max(np.abs(kx))
        if sx.m:
            ca, cx = se.C3_tilde(taus), sx.C3_tilde(taus)
            assert np.max(np.abs(ca - cx)) <= 1e-12 * np.max(np.abs(cx))
    for f in ("A1", "A2", "B1", "B2", "C1", "C2", "D1", "D2"):
        np.testing.assert_array_equal(getattr(se, f), getattr(sx, f))


# ------------------------------------------------------------------ projection
def test_projection_exact_member_and_error_bound():
    b70 = KernelBasis.from_expressions(["1", "sin(12*tau)", "cos(12*tau)"])
    p = project_onto_basis(["-5*cos(12*tau)"], b70, 2.0)
    np.testing.assert_allclose(p.coefficients, [[0, 0, -5]], atol=1e-10)
    assert p.l2_error[0] < 1e-10
    # 1/(1+tau) is not representable: the reported L2 error is the true one
    leg = KernelBasis.legendre(3, 0.5)
    p = project_onto_basis(["1/(1+tau)"], leg, 0.5)
    x, w = np.polynomial.legendre.leggauss(200)
    taus = -0.25 + 0.25 * x
    resid = 1 / (1 + taus) - leg(taus) @ p.coefficients[0]
    err = np.sqrt(np.sum(0.25 * w * resid ** 2))
    assert abs(p.l2_error[0] - err) <= 1e-6 * err
    assert 1e-5 < p.relative_error[0] < 1e-2
    assert "L2 error" in str(p)
