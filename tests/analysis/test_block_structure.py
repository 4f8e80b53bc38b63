"""The stability LMIs solved block by block (issue 20, "smaller programs for big n").

A system whose data a real change of coordinates makes block diagonal (decoupled parts,
identical agents on a graph) is decided by one small program per block; the feasible set
is the whole program's exactly.  These tests check that exactness against the whole
program and the roots, that the certificate is the whole system's (checked, proved), and
that nothing is split that does not split.
"""

from __future__ import annotations

import json
import pickle
import threading

import numpy as np
import pytest

import krasovskii as kr
from krasovskii._interface.cli import main
from krasovskii._lmi.structure import find_blocks

BASIS = ["1", "sin(2*tau)", "cos(2*tau)"]


def ring(p, coupling=1.0):
    """p identical two-state agents on a ring (benchmarks/structure.py's family)."""
    L = (np.array([[1.0, -1.0], [-1.0, 1.0]]) if p == 2 else
         2 * np.eye(p) - np.roll(np.eye(p), 1, 0) - np.roll(np.eye(p), -1, 0))
    I = np.eye(p)
    a1 = np.array([[0.0, 1.0], [-1.0, -1.0]])
    b1 = coupling * np.array([[0.0, 0.0], [-0.3, -0.1]])
    a2 = np.array([[0.0, 0.0], [-0.6, -0.6]])
    A3 = np.hstack([np.kron(L, coupling * np.array([[0.0, 0.0], [0.1, 0.0]])),
                    np.kron(I, np.array([[0.0, 0.0], [0.2, 0.05]])), np.zeros((2 * p, 2 * p))])
    return kr.DelaySystem(A1=np.kron(I, a1) + np.kron(L, b1), A2=np.kron(I, a2), A3=A3,
                          basis=kr.KernelBasis.from_expressions(BASIS))


def stability_test(system, structure="auto", degree=0):
    return kr.StabilityTest(system, degree=degree, solver=kr.SolverOptions(structure=structure))


@pytest.fixture(scope="module")
def ring2():
    return ring(2)


def _bisect(t, lo, hi, tol):
    assert t(lo).feasible
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if t(mid).feasible else (lo, mid)
    return lo, hi


def test_the_split_decides_as_the_whole_program_at_the_lmi_margin(ring2):
    split = stability_test(ring2)
    assert split.split is not None and split.split.sizes == (2, 2)
    lo, hi = _bisect(split, 0.01, 12.0, 1e-3)
    whole = stability_test(ring2, "full")
    assert whole.split is None
    # the whole program agrees on both sides of the split's margin
    below, above = whole(lo - 2e-3), whole(hi + 2e-3)
    assert below.feasible and below.blocks == ()
    assert not above.feasible
    # and the margin is below the exact one (the roots: an independent judge)
    sweep = kr.stability_intervals(kr.SpectralJudge(ring2), 0.01, 12.0, tol=1e-6)
    assert hi <= sweep.intervals[0][1] + 1e-6


def test_the_split_certificate_is_the_whole_systems_and_checks(ring2):
    res = stability_test(ring2)(1.0)
    n, rho = 4, 3
    assert res.feasible and res.certified and res.blocks == (2, 2)
    assert res.variables["P"].shape == (n, n) and res.variables["R"].shape == (n * rho,) * 2
    # the float64 checks are those of the whole program's blocks
    assert sorted(c.size for c in res.checks) == sorted([n * (1 + rho), n, n, n * (2 + rho)])
    # independently: the functional block (49) of the assembled variables is > 0
    v = res.variables
    F = np.block([[v["P"], v["Q"]], [v["Q"].T, v["R"] + np.kron(np.eye(rho), v["S"])]])
    assert np.linalg.eigvalsh(0.5 * (F + F.T))[0] > 0
    # coupled blocks, not one agent twice: the assembled P is not block diagonal
    assert np.abs(v["P"][:2, 2:]).max() > 1e-8


def test_a_split_certificate_is_proved_in_ball_arithmetic(ring2):
    res = kr.analyze_stability(ring2, 1.0, prove=True)
    assert res.blocks == (2, 2)
    assert res.status == kr.Status.PROVED, res.why


def test_the_json_says_how_it_was_solved(tmp_path, capsys):
    s = ring(2)
    rows = lambda A: "[" + ", ".join("[" + ", ".join(repr(float(x)) for x in r) + "]"  # noqa: E731
                                     for r in A) + "]"
    f = tmp_path / "ring.toml"
    f.write_text(f"[system]\nA1 = {rows(s.A1)}\nA2 = {rows(s.A2)}\n\n[kernel]\n"
                 f"basis = {json.dumps(BASIS)}\nA3 = {rows(s.A3)}\n")
    assert main(["stability", str(f), "--delay", "1", "--json"]) == 0
    auto = json.loads(capsys.readouterr().out)
    assert main(["stability", str(f), "--delay", "1", "--json", "--structure", "full"]) == 0
    full = json.loads(capsys.readouterr().out)
    assert auto["blocks"] == [2, 2] and "blocks" not in full
    assert auto["status"] == full["status"] == "certified"
    assert auto["decision_variables"] == full["decision_variables"]


def test_no_split_where_nothing_splits():
    rng = np.random.default_rng(3)
    n = 5
    s = kr.DelaySystem(A1=-3 * np.eye(n) + 0.3 * rng.standard_normal((n, n)),
                       A2=0.3 * rng.standard_normal((n, n)),
                       A3=0.1 * rng.standard_normal((n, 3 * n)),
                       basis=kr.KernelBasis.from_expressions(BASIS))
    t = stability_test(s)
    assert t.split is None and t(0.5).blocks == ()


def test_a_nearly_decoupled_system_is_not_split():
    # two different 2-state parts, the second driving the first through terms of size
    # eps in all three matrices (different couplings): at eps = 0 the data split; at
    # eps = 1e-9 they have a common invariant subspace (the first part) but no
    # complement, so no split may be claimed
    rng = np.random.default_rng(11)

    def mats(eps):
        out = []
        for _ in range(3):
            A = np.zeros((4, 4))
            A[:2, :2] = rng.standard_normal((2, 2))
            A[2:, 2:] = rng.standard_normal((2, 2))
            A[:2, 2:] = eps * rng.standard_normal((2, 2))
            out.append(A)
        return out

    assert find_blocks(mats(1e-9)) is None
    assert find_blocks(mats(1e-3)) is None
    sb = find_blocks(mats(0.0))
    assert sb is not None and sb.sizes == (2, 2)


def test_find_blocks_recovers_hidden_blocks():
    rng = np.random.default_rng(7)
    sizes = (1, 2, 3)
    n = sum(sizes)

    def blockdiag():
        out = np.zeros((n, n))
        k = 0
        for m in sizes:
            out[k:k + m, k:k + m] = rng.standard_normal((m, m))
            k += m
        return out

    T0 = rng.standard_normal((n, n))
    mats = [np.linalg.solve(T0, blockdiag()) @ T0 for _ in range(3)]
    sb = find_blocks(mats)
    assert sb is not None and sorted(sb.sizes) == sorted(sizes)
    for A in mats:
        B = sb.Tinv @ A @ sb.T
        mask = np.ones((n, n), bool)
        for b in sb.blocks:
            mask[np.ix_(b, b)] = False
        assert np.abs(B[mask]).max() <= 1e-10 * np.abs(A).max()


def test_the_structure_option_is_validated():
    with pytest.raises(kr.ValidationError, match="structure"):
        kr.SolverOptions(structure="blocks")


def test_threads_and_pickles_give_the_serial_answer(ring2):
    t = stability_test(ring2)
    rs = [0.7, 1.3, 2.9, 11.0]
    serial = [t(r) for r in rs]
    out = {}

    def work(k):
        out[k] = [t(r) for r in rs]

    threads = [threading.Thread(target=work, args=(k,)) for k in range(3)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    copy = pickle.loads(pickle.dumps(t))
    for got in list(out.values()) + [[copy(r) for r in rs]]:
        assert [g.margin for g in got] == [s.margin for s in serial]
        assert [g.feasible for g in got] == [s.feasible for s in serial]


def test_the_shipped_ring_splits_into_its_laplacian_modes():
    # independent of the LMIs: the spectrum of the whole is the union of the spectra of
    # the modes a1 + lam b1 (lam = 0, 2, 2, 4, the ring's Laplacian eigenvalues), each a
    # two-state system built here by hand
    sf = kr.read_system_file(kr.example_path("ring_of_agents"))
    r = sf.problem.delay
    a1 = np.array([[0.0, 1.0], [-1.0, -1.0]])
    b1 = np.array([[0.0, 0.0], [-0.3, -0.1]])
    a2 = np.array([[0.0, 0.0], [-0.6, -0.6]])
    c1 = np.array([[0.0, 0.0], [0.1, 0.0]])
    c2 = np.array([[0.0, 0.0], [0.2, 0.05]])
    modes = [kr.DelaySystem(A1=a1 + lam * b1, A2=a2,
                            A3=np.hstack([lam * c1, c2, np.zeros((2, 2))]),
                            basis=kr.KernelBasis.from_expressions(BASIS))
             for lam in (0.0, 2.0, 4.0)]
    whole = kr.spectrum(sf.system, r).abscissa
    assert whole == pytest.approx(max(kr.spectrum(m, r).abscissa for m in modes), abs=1e-9)
    res = kr.analyze_stability(sf.problem, degree=1)
    assert res.blocks == (2, 2, 2, 2) and res.status == kr.Status.CERTIFIED


def test_interval_proofs_use_the_split_and_prove_the_whole_system(ring2):
    # the interval proofs' program (one certificate at several delays) is solved block by
    # block too; the ball-arithmetic proof is of the assembled certificate on the whole
    from krasovskii._proofs.interval import _whole_or_split
    from krasovskii._lmi.split import SplitSolver
    assert isinstance(_whole_or_split(ring2, ring2, "CLARABEL"), SplitSolver)
    proof = kr.prove_interval(ring2, 0.5, 0.8)
    assert proof.status == kr.Status.PROVED and proof.proven_fraction == 1.0
