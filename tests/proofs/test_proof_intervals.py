"""Proofs over whole intervals of delays and the mutation test of the prover (issue 11)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from krasovskii import paper
from krasovskii._interface.files import example_path, read_system_file
from krasovskii._lmi.analysis import stability_program
from krasovskii._lmi.data import window_data
from krasovskii._lmi.dissipative import dissipativity_program
from krasovskii._lmi.solve import Solver
from krasovskii._lmi.solve.certificate import check_certificate
from krasovskii._model.supply import SupplyRate
from krasovskii._model.system import DelaySystem
from krasovskii._proofs import (PROVED_STABLE, ProofContext, exact_system, prove_interval,
                               prove_program)
from krasovskii._proofs.exact import exact_slot
from krasovskii._tasks.certify import certify_windows
from krasovskii._tasks.dissipativity import solve_certified
from krasovskii._tasks.sweep import LMIJudge, stability_intervals

pytestmark = pytest.mark.proofs


@pytest.fixture(scope="module")
def ex41():
    return read_system_file(example_path("example_4_1"))


def test_the_five_windows_of_example_4_1_are_proved(ex41):
    # certify --from 0.01 --to 2.6 --prove: >= 99 % of each exact window proved, every
    # proved piece inside the exact window (sin(12 r) > 0.948)
    res = certify_windows(ex41.system, 0.01, 2.6, prove=True, literals=ex41.literals)
    exact = paper.exact_intervals_4_1(5)
    assert len(res.windows) == 5
    for (lo, hi), w in zip(exact, res.windows):
        pieces = w["proven"]
        assert pieces, w["proof_message"]
        assert all(lo < a < b < hi for a, b in pieces)
        assert sum(b - a for a, b in pieces) >= 0.99 * (hi - lo)
        assert w["proof_verdict"] in ("proved stable", "undecided")
        assert w["proven_fraction"] == pytest.approx(
            sum(b - a for a, b in pieces) / (w["spectral"][1] - w["spectral"][0]))


def test_sweep_prove_reports_each_interval(ex41):
    res = stability_intervals(LMIJudge(ex41.system), 0.1, 0.2, grid=21, prove=True,
                              literals=ex41.literals)
    (lo, hi), = res.intervals
    d = res.to_dict()["proofs"][0]
    assert set(d) >= {"proven", "proven_fraction", "proof_verdict", "proof"}
    assert d["proven_fraction"] > 0.99 and all(lo <= a < b <= hi for a, b in d["proven"])
    a, b = paper.exact_intervals_4_1(1)[0]
    assert all(a < x < y < b for x, y in d["proven"])


def test_an_interval_across_a_window_end_proves_only_the_stable_side(ex41):
    lo, hi = paper.exact_intervals_4_1(1)[0]
    p = prove_interval(ex41.system, lo - 0.01, lo + 0.01, literals=ex41.literals, budget=60)
    assert p.proven and all(a > lo for a, _ in p.proven)
    assert 0.4 < p.proven_fraction < 0.5 and p.verdict != PROVED_STABLE


def test_a_whole_interval_is_proved_stable():
    # x' = -x + 0.5 x(t - r): stable for every r (|A2| < -A1); one window proved whole
    s = DelaySystem(A1=[[-1.0]], A2=[[0.5]])
    p = prove_interval(s, 0.5, 3.0, budget=80)
    assert p.proven == [(0.5, 3.0)] and p.verdict == PROVED_STABLE
    assert p.min_pivot_lower_bound > 0


# ----------------------------------------------------------------------------- mutations
def _stability_case(ex41):
    s = ex41.system
    prog = stability_program(s)
    wd = window_data(s, 0.13)
    sol = Solver(prog).solve(wd.as_dict())
    return s, prog, wd, sol.values


def _indefinite(prog, values, data):
    """An independent float64 judgement: some block is clearly not definite."""
    checks = check_certificate(prog, values, data, rel_tol=0.0)
    return min(c.min_eigenvalue for c in checks) < -1e-6


def test_no_mutated_certificate_is_proved(ex41):
    """>= 100 random mutations of one certificate variable, each making a block indefinite
    (judged in float64): none is proved."""
    rng = np.random.default_rng(11)
    s, prog, wd, values = _stability_case(ex41)
    ctx = ProofContext(exact_system(s, ex41.literals))
    assert prove_program(prog, values, wd.as_dict(), ctx, 0.13, wd.T).proved  # unmutated
    tried = 0
    while tried < 100:
        name = rng.choice([v.name for v in prog.variables])
        var = prog.var(name)
        X = np.array(values[name], dtype=float)
        i, j = (int(rng.integers(k)) for k in var.shape)
        X[i, j] += rng.choice([-1, 1]) * 10.0 ** rng.uniform(-2, 1)
        if var.symmetric:
            X[j, i] = X[i, j]
        mutated = {**values, name: X}
        if not _indefinite(prog, mutated, wd.as_dict()):
            continue
        tried += 1
        pr = prove_program(prog, mutated, wd.as_dict(), ctx, 0.13, wd.T)
        assert not pr.proved and "not proved: pivot" in pr.message  # the LDL^T said no


def test_no_certificate_of_mutated_data_is_proved(ex421_system):
    """>= 100 random mutations of one data entry of the model (the file's numbers), each
    making a block of the unchanged certificate indefinite: none is proved."""
    rng = np.random.default_rng(7)
    s0 = ex421_system.closed_loop(paper.EXAMPLE_4_2_1["K_paper"])
    sup = SupplyRate.l2_gain(0.3)
    wd0 = window_data(s0, 1.0)
    prog0, sol, _ = solve_certified(lambda sp_, b: dissipativity_program(s0, sp_, margin_bound=b),
                                    sup, wd0.as_dict())
    assert sol.certified
    values = {k: v for k, v in sol.values.items() if k != "gamma"}
    ctx0 = ProofContext(exact_system(s0), exact_slot(sup, prog0.constant_data))
    assert prove_program(prog0, values, wd0.as_dict(), ctx0, 1.0, wd0.T).proved  # unmutated
    fields = ["A1", "A2", "A3", "B2", "C1", "C2", "C3", "D2"]
    tried = 0
    while tried < 100:
        name = rng.choice(fields)
        X = np.array(getattr(s0, name), dtype=float)
        i, j = (int(rng.integers(k)) for k in X.shape)
        X[i, j] = round(X[i, j] + rng.choice([-1, 1]) * 10.0 ** rng.uniform(-2, 0.5), 3)
        s = DelaySystem(**{**{f: getattr(s0, f) for f in fields + ["B1", "D1"]},
                           name: X, "basis": s0.basis})
        prog = dissipativity_program(s, sup)
        wd = window_data(s, 1.0)
        if not _indefinite(prog, values, wd.as_dict()):
            continue
        tried += 1
        ctx = ProofContext(exact_system(s), exact_slot(sup, prog.constant_data))
        pr = prove_program(prog, values, wd.as_dict(), ctx, 1.0, wd.T)
        assert not pr.proved and "not proved: pivot" in pr.message


def test_sweep_degree_auto_proves_at_the_degree_that_certified(capsys):
    """The classic benchmark on [4.6, 5.0] is certified at degree 1 only (degree 0 stops at
    4.472); ``--degree auto --prove`` must prove it with the degree-1 functional."""
    from krasovskii._interface.cli import main
    assert main(["sweep", "classic_gkc", "--from", "4.6", "--to", "5.0", "--degree", "auto",
                 "--max-degree", "2", "--prove", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["intervals"] == [[4.6, 5.0]] and d["degrees_used"] == {"1": 101}
    (p,) = d["proofs"]
    assert p["proof_verdict"] == "proved stable" and p["proven_fraction"] == 1.0
