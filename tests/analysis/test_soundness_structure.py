"""Adversarial checks of the exact block split of the stability LMIs (issue 20).

The claims attacked (``krasovskii._lmi.structure`` and ``krasovskii._lmi.split``):

1. soundness and exactness: a split "feasible" is a whole-program "feasible" and the roots
   are in Re s < 0; a split "not feasible" is a whole-program "not feasible" (at r clearly
   away from the LMI margin, found by bisection with the whole program);
2. :func:`find_blocks` never returns a T whose T^{-1} A T is not block diagonal (checked
   here with an independently computed inverse) and refuses what does not split;
3. hidden structure, directed rings, a stable part beside an unstable one, degrees 0..3,
   r = 0.01 and 10, kernels sin/cos and 1, tau, tau^2;
4. thread safety.

References never come from the split: the whole program (``structure="full"``), the roots
(``kr.spectrum``) and closed forms (Lambert W for scalar and triangular parts).
"""

from __future__ import annotations

import threading

import numpy as np
import pytest
from scipy.special import lambertw

import krasovskii as kr
from krasovskii._lmi.structure import COND_LIMIT, MAX_STATES, RESIDUAL_TOL, find_blocks

SINCOS = ["1", "sin(2*tau)", "cos(2*tau)"]
POLY = ["1", "tau", "tau^2"]

# two different two-state agents (position, velocity) and their kernel coefficients
A1a = np.array([[0.0, 1.0], [-1.0, -1.0]])
A2a = np.array([[0.0, 0.0], [-0.6, -0.6]])
Ca = np.array([[0.0, 0.0], [0.2, 0.05]])
A1b = np.array([[0.0, 1.0], [-2.0, -1.5]])
A2b = np.array([[0.0, 0.0], [-0.3, -0.4]])
Cb = np.array([[0.0, 0.0], [0.1, 0.0]])


def bd(*blocks):
    """Block-diagonal matrix of square blocks."""
    n = sum(b.shape[0] for b in blocks)
    out = np.zeros((n, n))
    k = 0
    for b in blocks:
        m = b.shape[0]
        out[k:k + m, k:k + m] = b
        k += m
    return out


def rand_bd(rng, sizes, scale=1.0, shift=0.0):
    return bd(*[shift * np.eye(m) + scale * rng.standard_normal((m, m)) for m in sizes])


def conj(T0, A):
    return np.linalg.solve(T0, A) @ T0


def system(A1, A2, A3=None, basis=SINCOS):
    if A3 is None:
        return kr.DelaySystem(A1=A1, A2=A2)
    return kr.DelaySystem(A1=A1, A2=A2, A3=A3, basis=kr.KernelBasis.from_expressions(basis))


def stab(s, structure="auto", degree=0):
    return kr.StabilityTest(s, degree=degree, solver=kr.SolverOptions(structure=structure))


def off_residual(sb, mats):
    """max |off-diagonal blocks of T^{-1} A T| / max |A|, T^{-1} by our own solve."""
    n = sb.T.shape[0]
    mask = np.ones((n, n), bool)
    for b in sb.blocks:
        mask[np.ix_(b, b)] = False
    worst = 0.0
    for A in mats:
        A = np.asarray(A, float)
        if not np.any(A):
            continue
        B = np.linalg.solve(sb.T, A @ sb.T)
        worst = max(worst, float(np.abs(B[mask]).max(initial=0.0)) / float(np.abs(A).max()))
    return worst


def assert_verified(sb, mats):
    """The returned structure is what it claims: a partition, well conditioned, diagonal."""
    n = np.asarray(mats[0]).shape[0]
    flat = [i for b in sb.blocks for i in b]
    assert flat == list(range(n)) and len(sb.blocks) >= 2
    assert np.all(np.isreal(sb.T)) and sb.T.shape == (n, n)
    assert np.linalg.cond(sb.T) <= COND_LIMIT * 1.01
    assert np.abs(sb.Tinv @ sb.T - np.eye(n)).max() < 1e-8
    assert off_residual(sb, mats) <= 10 * RESIDUAL_TOL


# ------------------------------------------------------------------------ find_blocks itself
def _fuzz_cases():
    rng = np.random.default_rng(20)
    cases = []
    for sizes in [(1, 1), (1, 2), (2, 2), (1, 1, 2), (1, 3), (2, 3), (1, 2, 3), (3, 3)]:
        n = sum(sizes)
        for cond in (1.0, 10.0, 1e3, 1e5, 1e8):
            U, _ = np.linalg.qr(rng.standard_normal((n, n)))
            V, _ = np.linalg.qr(rng.standard_normal((n, n)))
            T0 = U @ np.diag(np.geomspace(1.0, 1.0 / cond, n)) @ V
            for nm in (1, 2, 3):
                cases.append([conj(T0, rand_bd(rng, sizes)) for _ in range(nm)])
    for p in (2, 3, 4):  # identical agents on a ring, symmetric and directed
        I = np.eye(p)
        P = np.roll(I, 1, 0)
        for L in (2 * I - P - P.T, I - P):
            a, b, c = (rng.standard_normal((2, 2)) for _ in range(3))
            cases.append([np.kron(I, a) + np.kron(L, b), np.kron(I, c), np.kron(L, a)])
    for scale in (1e-8, 1e8):
        cases.append([scale * rand_bd(rng, (2, 2)) for _ in range(3)])
    cases.append([1e6 * rand_bd(rng, (2, 2)), 1e-6 * rand_bd(rng, (2, 2))])
    return cases


def test_find_blocks_never_returns_an_unverified_split():
    found = 0
    cases = _fuzz_cases()
    for mats in cases:
        sb = find_blocks(mats)
        if sb is not None:
            found += 1
            assert_verified(sb, mats)
    # structure that is clearly present (cond <= 10) is found; 125 of the cases in all
    assert len(cases) >= 120 and found >= 60


@pytest.mark.parametrize("eps", [1e-6, 1e-8, 1e-10])
@pytest.mark.parametrize("where", [0, 1, 2])
def test_a_nearly_decoupled_system_is_not_split(eps, where):
    rng = np.random.default_rng(int(-np.log10(eps)) * 10 + where)
    mats = [rand_bd(rng, (2, 2)) for _ in range(3)]
    mats[where][:2, 2:] += eps * rng.standard_normal((2, 2))
    mats[where][2:, :2] += eps * rng.standard_normal((2, 2))
    assert find_blocks(mats) is None
    one_sided = [rand_bd(rng, (1, 2)) for _ in range(3)]
    one_sided[where][0, 1:] += eps  # a common invariant subspace with no invariant complement
    assert find_blocks(one_sided) is None


@pytest.mark.parametrize("eps", [1e-11, 1e-12])
def test_couplings_below_the_residual_tolerance_may_be_dropped_but_never_decide(eps):
    # documented tolerance (RESIDUAL_TOL = 1e-11 relative): a coupling this small may be
    # taken for zero.  Then the residual is within the tolerance and the verdicts away
    # from the LMI margin are the whole program's (which sees the coupling)
    A1 = bd(A1a, A1b)
    A1[:2, 2:] += eps * np.array([[1.0, -2.0], [0.5, 1.0]])
    A1[2:, :2] += eps * np.array([[-1.0, 0.3], [2.0, 1.0]])
    A2 = bd(A2a, A2b)
    A3 = np.hstack([bd(Ca, Cb), np.zeros((4, 8))])
    sb = find_blocks([A1, A2, A3[:, :4]])
    if sb is not None:
        assert off_residual(sb, [A1, A2, A3[:, :4]]) <= RESIDUAL_TOL
    s = system(A1, A2, A3)
    auto, full = stab(s), stab(s, "full")
    for r in (0.5, 3.0, 11.0):
        a, w = auto(r), full(r)
        assert a.feasible == w.feasible, r
        if a.feasible:
            assert a.certified and kr.spectrum(s, r).abscissa < 0


def test_jordan_chains_are_never_cut():
    a = -1.0
    J = np.array([[a, 1.0], [0.0, a]])
    assert find_blocks([J]) is None
    assert find_blocks([J, 0.3 * J, np.zeros((2, 2))]) is None
    J3 = np.array([[a, 1, 0], [0, a, 1], [0, 0, a]])
    assert find_blocks([J3]) is None
    N = np.diag(np.ones(3), 1)  # one nilpotent chain of length 4
    assert find_blocks([N]) is None and find_blocks([N, np.eye(4)]) is None
    rng = np.random.default_rng(4)
    for p in (2, 3):
        I = np.eye(p)
        for mats in ([np.kron(I, J)], [np.kron(I, J), np.kron(I, rng.standard_normal((2, 2)))]):
            sb = find_blocks(mats)
            assert sb is not None
            assert_verified(sb, mats)
            # every block carries a whole chain: even size and A1 - a I not zero on it
            for i, b in enumerate(sb.blocks):
                assert len(b) % 2 == 0
                assert np.abs(sb.block_matrix(mats[0], i) - a * np.eye(len(b))).max() > 0.1
        # J (x) I with a generic coupling on the other factor: chains again never cut
        mats = [np.kron(J, I), np.kron(np.eye(2), rng.standard_normal((p, p)))]
        sb = find_blocks(mats)
        if sb is not None:
            assert_verified(sb, mats)
            for i, b in enumerate(sb.blocks):
                B = sb.block_matrix(mats[0], i)
                assert len(b) % 2 == 0 and np.abs(B - a * np.eye(len(b))).max() > 0.1


def test_ill_conditioned_similarity_gives_none_or_a_verified_split():
    rng = np.random.default_rng(8)
    for cond in (1e5, 1e8):
        for _ in range(4):
            U, _ = np.linalg.qr(rng.standard_normal((4, 4)))
            V, _ = np.linalg.qr(rng.standard_normal((4, 4)))
            T0 = U @ np.diag(np.geomspace(1.0, 1.0 / cond, 4)) @ V
            mats = [conj(T0, rand_bd(rng, (2, 2))) for _ in range(3)]
            sb = find_blocks(mats)
            if sb is not None:
                assert_verified(sb, mats)


def test_complex_modes_stay_together_and_identical_blocks_split_to_agents():
    R = lambda w: np.array([[0.0, w], [-w, 0.0]])  # noqa: E731
    rng = np.random.default_rng(9)
    T0 = rng.standard_normal((4, 4)) + 3 * np.eye(4)
    mats = [conj(T0, bd(R(1.0) - 0.1 * np.eye(2), R(2.0)))]
    sb = find_blocks(mats)
    assert sb is not None and sb.sizes == (2, 2)
    assert_verified(sb, mats)
    for p in (2, 3, 4):
        I = np.eye(p)
        mats = [np.kron(I, rng.standard_normal((2, 2))) for _ in range(3)]
        sb = find_blocks(mats)
        assert sb is not None and sb.sizes == (2,) * p
        assert_verified(sb, mats)
        # and every block is the agent itself (the same spectrum as a)
        for i in range(p):
            np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(sb.block_matrix(mats[0], i))),
                                       np.sort_complex(np.linalg.eigvals(mats[0][:2, :2])),
                                       atol=1e-9)


def test_zero_matrices_sizes_and_the_state_limit():
    rng = np.random.default_rng(10)
    A = rand_bd(rng, (2, 2))
    Z = np.zeros((4, 4))
    with_zeros, alone = find_blocks([Z, A, Z]), find_blocks([A])
    assert (with_zeros is None) == (alone is None)
    if alone is not None:
        assert with_zeros.sizes == alone.sizes
        assert_verified(with_zeros, [Z, A, Z])
    assert find_blocks([Z, Z, Z]) is None
    assert find_blocks([np.array([[1.5]])]) is None  # n = 1
    assert find_blocks([]) is None
    sb = find_blocks([np.diag([1.0, 2.0]), np.diag([3.0, -1.0])])  # n = 2
    assert sb is not None and sb.sizes == (1, 1)
    assert find_blocks([np.array([[1.0, 2.0], [3.0, 4.0]]), np.array([[0.0, 1.0], [1.0, 0.0]])]) \
        is None
    mats = [rand_bd(rng, (1, 2)) for _ in range(3)]  # n = 3
    sb = find_blocks(mats)
    assert sb is not None and sorted(sb.sizes) == [1, 2]
    assert_verified(sb, mats)
    # n = MAX_STATES splits; n = MAX_STATES + 1 is refused (the commutant is not computed)
    a, b = rng.standard_normal((2, 2)), rng.standard_normal((2, 2))
    p = MAX_STATES // 2
    mats = [np.kron(np.eye(p), a) + np.kron(np.diag(np.arange(p, dtype=float)), b)]
    sb = find_blocks(mats)
    assert sb is not None and sum(sb.sizes) == MAX_STATES
    assert_verified(sb, mats)
    assert find_blocks([np.diag(np.arange(MAX_STATES + 1, dtype=float))]) is None


@pytest.mark.parametrize("field", ["A1", "A2", "A3"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_data_never_reach_the_split(field, bad):
    data = {"A1": -np.eye(3), "A2": 0.1 * np.eye(3), "A3": np.zeros((3, 9))}
    data[field] = data[field].copy()
    data[field][0, 0] = bad
    with pytest.raises(kr.ValidationError, match=field):
        kr.DelaySystem(basis=kr.KernelBasis.from_expressions(SINCOS), **data)


# ------------------------------------------------------------------ through the LMIs (verdicts)
def _bisect_whole(t, lo, hi, tol):
    assert t(lo).feasible and not t(hi).feasible
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if t(mid).feasible else (lo, mid)
    return lo, hi


def _hidden(basis):
    rng = np.random.default_rng(5)
    T0 = np.linalg.qr(rng.standard_normal((4, 4)))[0] @ np.diag([1.0, 2.0, 0.5, 1.5])
    return system(conj(T0, bd(A1a, A1b)), conj(T0, bd(A2a, A2b)),
                  np.hstack([conj(T0, bd(Ca, Cb)), conj(T0, bd(0.5 * Ca, -Cb)), np.zeros((4, 4))]),
                  basis)


@pytest.mark.parametrize("basis", [SINCOS, POLY], ids=["sincos", "poly"])
def test_hidden_blocks_decide_as_the_whole_program(basis):
    s = _hidden(basis)
    full0 = stab(s, "full")
    lo, hi = _bisect_whole(full0, 0.01, 12.0, 0.05)  # the whole program's LMI margin
    for degree in (0, 1, 2, 3):
        auto, full = stab(s, degree=degree), stab(s, "full", degree=degree)
        assert auto.split is not None and auto.split.sizes == (2, 2)
        # feasible sets grow with the degree: below the degree-0 margin all are feasible;
        # at r = 10 the roots are unstable (checked): nothing may be feasible there
        rs = [0.01, 0.7 * lo, 10.0] + ([0.97 * lo, 1.03 * hi] if degree == 0 else [])
        for r in rs:
            a, w = auto(r), full(r)
            assert a.feasible == w.feasible, (degree, r, a.margin, w.margin)
            if a.feasible:
                assert a.certified and a.blocks == (2, 2)
        assert auto(0.7 * lo).feasible
    assert kr.spectrum(s, 0.7 * lo).abscissa < 0 and kr.spectrum(s, 10.0).abscissa > 0


def test_hidden_blocks_are_proved_stable_in_ball_arithmetic():
    s = _hidden(SINCOS)
    res = kr.analyze_stability(s, 1.0, prove=True, solver=kr.SolverOptions(structure="auto"))
    assert res.blocks == (2, 2) and res.feasible
    assert res.status == kr.Status.PROVED, res.proof.message
    assert res.spectral_abscissa < 0


def test_identical_agents_on_a_directed_ring():
    p = 3
    I = np.eye(p)
    L = I - np.roll(I, 1, 0)  # non-symmetric: Laplacian eigenvalues 0, 1.5 +- 0.87i
    b1 = np.array([[0.0, 0.0], [-0.3, -0.1]])
    s = system(np.kron(I, A1a) + np.kron(L, b1), np.kron(I, A2a),
               np.hstack([np.kron(L, Cb), np.kron(I, Ca), np.zeros((2 * p, 2 * p))]))
    auto, full = stab(s), stab(s, "full")
    assert auto.split is not None and sorted(auto.split.sizes) == [2, 4]
    for r in (0.01, 3.0, 10.0):
        a, w = auto(r), full(r)
        assert a.feasible == w.feasible, r
        if a.feasible:
            assert a.certified and kr.spectrum(s, r).abscissa < 0
    assert auto(3.0).feasible and not auto(10.0).feasible


def _lambert_abscissa(a, b, r):
    """Rightmost root of s = a + b e^{-s r} (principal branch: the rightmost, real a, b)."""
    return float((a + lambertw(b * r * np.exp(-a * r), 0) / r).real)


def test_a_stable_part_beside_an_unstable_one():
    # stable agent (+) triangular unstable part: x1' = 0.3 x1 - 0.1 x1(t-r), x2' = x1 - x2
    # - 0.2 x2(t-r); its rightmost root in closed form (Lambert W), hidden by an orthogonal T0
    rng = np.random.default_rng(2)
    T0 = np.linalg.qr(rng.standard_normal((4, 4)))[0]
    u1 = np.array([[0.3, 0.0], [1.0, -1.0]])
    u2 = np.diag([-0.1, -0.2])
    s = system(conj(T0, bd(A1a, u1)), conj(T0, bd(A2a, u2)),
               np.hstack([conj(T0, bd(Ca, np.zeros((2, 2)))), np.zeros((4, 8))]))
    auto, full = stab(s), stab(s, "full")
    assert auto.split is not None and sorted(auto.split.sizes) == [2, 2]
    for r in (0.01, 1.0, 10.0):
        a, w = auto(r), full(r)
        assert not a.feasible and not a.certified and not w.feasible
        assert a.verdict == kr.Verdict.INFEASIBLE
        exact = _lambert_abscissa(0.3, -0.1, r)
        assert exact > 0
        assert kr.spectrum(s, r).abscissa == pytest.approx(exact, abs=1e-8)
    res = kr.analyze_stability(s, 1.0, prove=True)
    assert res.proof.verdict == "proved unstable", res.proof.message
    # (float64 Lambert W against an enclosure of the rounded, rotated model: 1e-12 slack)
    exact = _lambert_abscissa(0.3, -0.1, 1.0)
    assert res.proof.root.real_lower - 1e-12 <= exact <= res.proof.root.real_upper + 1e-12
    assert res.status == kr.Status.UNSTABLE


@pytest.mark.parametrize("degree", [0, 1])
def test_scalar_blocks_against_lambert_w(degree):
    # three scalar equations x' = a x + b x(t-r) at once (n = 3 = MIN_STATES, 1 x 1 blocks,
    # no kernel), hidden by a rotation: the roots in closed form
    a = np.array([-1.0, -2.0, 0.5])
    b = np.array([-0.5, 1.0, -1.0])
    rng = np.random.default_rng(6)
    T0 = np.linalg.qr(rng.standard_normal((3, 3)))[0]
    s = system(conj(T0, np.diag(a)), conj(T0, np.diag(b)))
    auto, full = stab(s, degree=degree), stab(s, "full", degree=degree)
    assert auto.split is not None and auto.split.sizes == (1, 1, 1)
    for r in (0.01, 0.5, 2.0, 10.0):
        exact = max(_lambert_abscissa(ai, bi, r) for ai, bi in zip(a, b))
        assert kr.spectrum(s, r).abscissa == pytest.approx(exact, abs=1e-8)
        x, y = auto(r), full(r)
        assert x.feasible == y.feasible, r
        if x.feasible:
            assert exact < 0 and x.blocks == (1, 1, 1)
        if exact > 0:
            assert not x.feasible
    assert auto(0.5).feasible


def test_two_states_are_never_split():
    s = system(np.diag([-1.0, -2.0]), np.diag([0.1, 0.2]))
    t = stab(s)
    assert t.split is None and t(1.0).blocks == () and t(1.0).feasible


def test_random_hidden_blocks_soundness():
    rng = np.random.default_rng(42)
    split_seen = agree = 0
    for case, sizes in enumerate([(1, 2), (2, 2), (1, 1, 2), (1, 3), (2, 1, 1), (1, 2)]):
        n = sum(sizes)
        A1 = rand_bd(rng, sizes, 0.6, -1.5)
        A2 = rand_bd(rng, sizes, 0.5)
        A3 = [rand_bd(rng, sizes, 0.3) for _ in range(3)]
        Q = rng.standard_normal((n, n))
        Q = Q / np.linalg.norm(Q, 2) + 0.7 * np.eye(n)
        basis = SINCOS if case % 2 else POLY
        s = system(conj(Q, A1), conj(Q, A2), np.hstack([conj(Q, A) for A in A3]), basis)
        auto, full = stab(s), stab(s, "full")
        split_seen += auto.split is not None
        r = float(rng.uniform(0.05, 3.0))
        a, w = auto(r), full(r)
        agree += a.feasible == w.feasible
        if a.feasible:
            assert a.certified and kr.spectrum(s, r).abscissa < 0
        if not w.feasible:
            assert not a.feasible
    assert split_seen == 6 and agree == 6


def test_a_badly_scaled_fast_part_split_is_sound():
    # a fast agent (x1000) beside a slow scalar at r = 1e-6: the whole program's
    # interior-point solve fails numerically (a status, not a verdict), the split's blocks
    # are well scaled and its certificate is re-checked on the whole program: it must then
    # be right (the roots)
    k = 1e3
    s = system(bd(k * A1a, np.array([[-1.0]])), bd(k * A2a, np.array([[0.5]])),
               np.hstack([bd(k * k * Ca, np.zeros((1, 1))), np.zeros((3, 6))]))
    auto, full = stab(s), stab(s, "full")
    for r in (1e-6, 4e-3):
        a, w = auto(r), full(r)
        if a.feasible:
            assert a.certified and kr.spectrum(s, r).abscissa < 0
        if w.verdict in (kr.Verdict.FEASIBLE, kr.Verdict.INFEASIBLE):
            assert a.feasible == w.feasible, r
    assert auto(4e-3).feasible


def test_four_threads_give_the_serial_answers_to_the_last_bit():
    s = _hidden(SINCOS)
    t = stab(s, degree=1)
    assert t.split is not None
    rs = [0.3, 2.0, 8.0, 9.5]
    serial = [t(r) for r in rs]
    out, errors = {}, []

    def work(k):
        try:
            out[k] = [t(r) for r in (rs if k % 2 == 0 else rs[::-1])]
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors and len(out) == 4
    for k, got in out.items():
        got = got if k % 2 == 0 else got[::-1]
        for g, ref in zip(got, serial):
            assert g.margin == ref.margin and g.feasible == ref.feasible
            assert g.blocks == ref.blocks
            for name, v in ref.variables.items():
                assert np.array_equal(g.variables[name], v)
