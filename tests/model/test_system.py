"""DelaySystem (eq 1): validation, derived systems and the kernels A3~(tau), C3~(tau)."""

from __future__ import annotations

import numpy as np
import pytest

from krasovskii import DelaySystem, KernelBasis
from krasovskii._errors import DimensionError, ValidationError

BASIS_70 = KernelBasis.from_expressions(["1", "sin(12*tau)", "cos(12*tau)"])

# Example 4.2.1 written out by hand from the paper, eqs (71) and (73)
SYS_421 = dict(A1=[[0, 0], [0, 0.1]], A2=[[-1, -1], [0, 0.9]], B1=[[0], [1]],
               B2=[[0.1, -0.11], [0.21, 0.1]], C1=[[-0.1, 0.2], [0, 0.1]],
               C2=[[-0.1, 0], [0, 0.2]], D1=[[0.2], [0.3]], D2=[[0.1, 0.2], [0.12, 0.1]])


def kernel_71(tau):
    """A3~(tau) of eq (71), typed from the paper."""
    e, s, c = np.exp(tau), np.sin(20 * tau), np.cos(20 * tau)
    return np.array([[-0.4 - 0.1 * e * s + 0.3 * e * c, 1 + 0.2 * e * s + 0.2 * e * c],
                     [-1 + 0.01 * e * s - 0.2 * e * c, 0.4 + 0.3 * e * s + 0.4 * e * c]])


def output_kernel_71(tau):
    """C3~(tau) of eq (71), typed from the paper."""
    e, s, c = np.exp(tau), np.sin(20 * tau), np.cos(20 * tau)
    return np.array([[0.2 * e * s, 0.1 + 0.1 * e * c],
                     [0.1 * e * s - 0.1 * e * c, -0.2 + 0.3 * e * s]])


TAUS = np.linspace(-1.0, 0.0, 23)


# ------------------------------------------------------------------ shapes
@pytest.mark.parametrize("kwargs, message", [
    (dict(A1=[[0.395]], A3=[[0, -5]], basis=BASIS_70),
     r"^A3: expected shape \(1, 3\), got \(1, 2\)$"),
    (dict(A1=[[1, 2]]), r"^A1: expected a non-empty square matrix, got shape \(1, 2\)$"),
    (dict(A1=[[1, 0], [0, 1]], A2=[[1, 2, 3], [4, 5, 6]]),
     r"^A2: expected shape \(2, 2\), got \(2, 3\)$"),
    (dict(A1=[[1, 0], [0, 1]], A3=np.zeros((2, 4)), basis=BASIS_70),
     r"^A3: expected shape \(2, 6\), got \(2, 4\)$"),
    (dict(A1=[[1, 0], [0, 1]], B1=[[1], [2], [3]]),
     r"^B1: expected shape \(2, \?\), got \(3, 1\)$"),
    (dict(A1=[[1, 0], [0, 1]], B2=np.zeros((1, 2))),
     r"^B2: expected shape \(2, \?\), got \(1, 2\)$"),
    (dict(A1=[[1, 0], [0, 1]], C1=[[1, 2, 3]]), r"^C1: expected shape \(\?, 2\), got \(1, 3\)$"),
    (dict(A1=[[1, 0], [0, 1]], C1=[[1, 0]], C2=[[1, 0], [0, 1]]),
     r"^C2: expected shape \(1, 2\), got \(2, 2\)$"),
    (dict(A1=[[1, 0], [0, 1]], B1=[[1], [0]], C1=[[1, 0]], D1=[[1, 1]]),
     r"^D1: expected shape \(1, 1\), got \(1, 2\)$"),
    (dict(A1=[[1, 0], [0, 1]], B2=[[1], [0]], C1=[[1, 0]], D2=[[1], [1]]),
     r"^D2: expected shape \(1, 1\), got \(2, 1\)$"),
    (dict(A1=[[1]], C1=[[1]], C3=[[1, 2]], basis=BASIS_70),
     r"^C3: expected shape \(1, 3\), got \(1, 2\)$"),
    (dict(A1=[[1, 0], [0]]), r"^A1: expected a rectangular matrix, got ragged rows$"),
    (dict(A1=[]), r"^A1: "),
    (dict(A1=np.zeros((2, 2, 2))), r"^A1: expected a 2-D matrix, got 3-D data$"),
])
def test_shape_errors_name_the_field_and_both_shapes(kwargs, message):
    with pytest.raises(DimensionError, match=message):
        DelaySystem(**kwargs)


@pytest.mark.parametrize("field", ["A1", "A2", "A3", "B1", "B2", "C1", "C2", "C3", "D1", "D2"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_entries(field, bad):
    kw = {k: np.array(v, dtype=float) for k, v in SYS_421.items()}
    kw["A3"] = np.zeros((2, 6))
    kw["C3"] = np.zeros((2, 6))
    kw[field][0, -1] = bad
    with pytest.raises(ValidationError, match=rf"^{field}: expected finite entries"):
        DelaySystem(**kw, basis=BASIS_70)


@pytest.mark.parametrize("bad", ["a", "0.1x", 1 + 2j, {"x": 1}, object()])
def test_non_numeric_entries(bad):
    with pytest.raises(ValidationError, match=r"^A2: expected numeric entries, got "):
        DelaySystem(A1=[[1, 0], [0, 1]], A2=[[1, bad], [0, 1]])


def test_none_entry_is_rejected():
    with pytest.raises(ValidationError, match=r"^A2: "):
        DelaySystem(A1=[[1, 0], [0, 1]], A2=[[1, None], [0, 1]])


def test_boolean_entries_are_rejected():
    with pytest.raises(ValidationError, match=r"^A1: "):
        DelaySystem(A1=[[True]])


def test_numeric_string_entries_are_rejected():
    with pytest.raises(ValidationError, match=r"^A1: expected numeric entries"):
        DelaySystem(A1=[["0.395"]])


def test_scalar_boolean_is_rejected():
    with pytest.raises(ValidationError, match=r"^A1: expected a numeric matrix, got a boolean"):
        DelaySystem(A1=True)


def test_distributed_term_needs_a_basis():
    with pytest.raises(ValidationError, match=r"^basis: a distributed term A3 needs a kernel basis"):
        DelaySystem(A1=[[1.0]], A3=[[2.0]])
    with pytest.raises(ValidationError, match=r"^basis: expected a KernelBasis, got str"):
        DelaySystem(A1=[[1.0]], basis="1")
    # a zero A3 without a basis is the same as no distributed term
    s = DelaySystem(A1=[[1.0]], A3=[[0.0]])
    assert s.rho == 1 and np.all(s.A3 == 0)


# ------------------------------------------------------------------ stored data
def test_defaults_and_sizes():
    s = DelaySystem(A1=[[1, 2], [3, 4]])
    assert (s.n, s.p, s.q, s.m, s.rho) == (2, 0, 0, 0, 1)
    np.testing.assert_array_equal(s.A2, np.zeros((2, 2)))
    np.testing.assert_array_equal(s.A3, np.zeros((2, 2)))
    assert s.B1.shape == (2, 0) and s.B2.shape == (2, 0)
    assert s.C1.shape == (0, 2) and s.C3.shape == (0, 2) and s.D1.shape == (0, 0)
    np.testing.assert_array_equal(s.basis(-0.5), [1.0])


def test_arrays_are_read_only_float_copies():
    A1 = [[1, 2], [3, 4]]
    arr = np.array(A1)
    s = DelaySystem(A1=arr)
    assert s.A1.dtype == np.float64
    assert not s.A1.flags.writeable
    with pytest.raises(ValueError):
        s.A1[0, 0] = 7.0
    arr[0, 0] = 99
    assert s.A1[0, 0] == 1.0  # a copy, not a view


def test_sizes_of_example_4_2_1(ex421_system):
    s = ex421_system
    assert (s.n, s.p, s.q, s.m, s.rho) == (2, 1, 2, 2, 3)
    for k, v in SYS_421.items():
        np.testing.assert_array_equal(getattr(s, k), v)


def test_to_dict_round_trip(ex421_system):
    d = ex421_system.to_dict()
    assert set(d) == {"A1", "A2", "A3", "B1", "B2", "C1", "C2", "C3", "D1", "D2"}
    again = DelaySystem(**d, basis=ex421_system.basis)
    for k in d:
        np.testing.assert_array_equal(getattr(again, k), getattr(ex421_system, k))


# ------------------------------------------------------------------ closed loop
def test_closed_loop_matrices(ex421_system):
    K = [[1.7839, -6.3792]]
    cl = ex421_system.closed_loop(K)
    # Pi1 = A1 + B1 K and Omega1 = C1 + D1 K, by hand
    np.testing.assert_allclose(cl.A1, [[0.0, 0.0], [1.7839, 0.1 - 6.3792]], rtol=1e-15)
    np.testing.assert_allclose(cl.C1, [[-0.1 + 0.2 * 1.7839, 0.2 - 0.2 * 6.3792],
                                       [0.3 * 1.7839, 0.1 - 0.3 * 6.3792]], rtol=1e-14)
    for k in ("A2", "A3", "B2", "C2", "C3", "D2"):
        np.testing.assert_array_equal(getattr(cl, k), getattr(ex421_system, k))
    assert cl.p == 0 and cl.B1.shape == (2, 0) and cl.D1.shape == (2, 0)
    assert cl.basis is ex421_system.basis
    # the open loop is untouched
    np.testing.assert_array_equal(ex421_system.A1, SYS_421["A1"])


@pytest.mark.parametrize("K, message", [
    ([[1.0, 2.0, 3.0]], r"^K: expected shape \(1, 2\), got \(1, 3\)$"),
    ([[1.0, 2.0], [3.0, 4.0]], r"^K: expected shape \(1, 2\), got \(2, 2\)$"),
])
def test_closed_loop_gain_shape(ex421_system, K, message):
    with pytest.raises(DimensionError, match=message):
        ex421_system.closed_loop(K)


def test_closed_loop_gain_must_be_finite(ex421_system):
    with pytest.raises(ValidationError, match=r"^K: expected finite entries"):
        ex421_system.closed_loop([[np.nan, 1.0]])


def test_without_output(ex421_system):
    s = ex421_system.without_output()
    assert (s.q, s.m, s.p) == (0, 0, 1)
    np.testing.assert_array_equal(s.A3, ex421_system.A3)


# ------------------------------------------------------------------ kernels
def test_kernel_of_example_4_1(ex41_system):
    got = ex41_system.A3_tilde(TAUS)
    assert got.shape == (len(TAUS), 1, 1)
    np.testing.assert_allclose(got[:, 0, 0], -5 * np.cos(12 * TAUS), rtol=0, atol=1e-12)
    single = ex41_system.A3_tilde(-0.2)
    assert single.shape == (1, 1)
    np.testing.assert_allclose(single[0, 0], -5 * np.cos(-2.4), rtol=1e-13)


def test_kernel_of_example_4_2_1_is_eq_71(ex421_system):
    got = ex421_system.A3_tilde(TAUS)
    assert got.shape == (len(TAUS), 2, 2)
    want = np.stack([kernel_71(t) for t in TAUS])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    got_c = ex421_system.C3_tilde(TAUS)
    want_c = np.stack([output_kernel_71(t) for t in TAUS])
    np.testing.assert_allclose(got_c, want_c, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ex421_system.A3_tilde(-0.37), kernel_71(-0.37), atol=1e-12)


def test_kernel_blocks(ex421_system):
    blocks = ex421_system.kernel_blocks("A3")
    assert blocks.shape == (3, 2, 2)
    # eq (73): A3 = 0.1 [[-4, 10, -0.1, 0.2, 0.3, 0.2], [-10, 4, 0.01, 0.3, -0.2, 0.4]]
    np.testing.assert_allclose(blocks[0], [[-0.4, 1.0], [-1.0, 0.4]], rtol=1e-15)
    np.testing.assert_allclose(blocks[1], [[-0.01, 0.02], [0.001, 0.03]], rtol=1e-15)
    np.testing.assert_allclose(blocks[2], [[0.03, 0.02], [-0.02, 0.04]], rtol=1e-15)


@pytest.mark.parametrize("name", ["ex41", "ex421"])
def test_with_basis_leaves_the_kernels_unchanged(name, ex41_system, ex421_system):
    s = ex41_system if name == "ex41" else ex421_system
    rng = np.random.default_rng(7)
    T_random = np.eye(3) + 0.3 * rng.standard_normal((3, 3))
    for T in (T_random, s.basis.orthonormalizer(1.0)):
        t = s.with_basis(T)
        assert not np.allclose(t.basis.M, s.basis.M) or not np.allclose(t.A3, s.A3)
        np.testing.assert_allclose(t.A3_tilde(TAUS), s.A3_tilde(TAUS), rtol=0, atol=1e-11)
        if s.m:
            np.testing.assert_allclose(t.C3_tilde(TAUS), s.C3_tilde(TAUS), rtol=0, atol=1e-11)
            np.testing.assert_allclose(t.C3, s.C3 @ np.kron(np.linalg.inv(T), np.eye(s.n)),
                                       rtol=1e-12, atol=1e-14)
        np.testing.assert_array_equal(t.A1, s.A1)
        np.testing.assert_array_equal(t.A2, s.A2)


def test_output_kernel_of_a_system_without_output(ex41_system):
    assert ex41_system.C3_tilde(-0.1).shape == (0, 1)
    assert ex41_system.C3_tilde(TAUS).shape == (len(TAUS), 0, 1)


def test_with_basis_shape_check(ex41_system):
    with pytest.raises(DimensionError, match=r"^T: expected shape \(3, 3\), got \(2, 2\)$"):
        ex41_system.with_basis(np.eye(2))
