"""Monte Carlo populations over the uncertainty set of Example 4.2.2 (eqs 54-56)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from krasovskii import paper
from krasovskii._errors import ValidationError
from krasovskii._interface.cli import main
from krasovskii._interface.files import example_path, read_system_file
from krasovskii._judges.frequency import l2_gain
from krasovskii._studies.montecarlo import monte_carlo
from krasovskii._studies.options import StudyOptions
from krasovskii._tasks.options import DegreePolicy
from krasovskii._studies.sampling import (admissibility, feedthrough_supremum, geometry,
                                         sample_deltas)

pytestmark = pytest.mark.dask

EX422 = str(example_path("example_4_2_2"))
K = paper.EXAMPLE_4_2_2["K_paper"]


def _q(g, delta):
    return np.linalg.solve(g.N, delta - g.center) @ np.linalg.inv(g.W)


def test_samples_are_admissible_and_the_boundary_sampler_is_on_the_boundary(ex422_file):
    blocks = ex422_file.uncertainty.blocks
    geos = [geometry(b) for b in blocks]
    for k in range(40):
        for boundary in (True, False):
            for b, g, d in zip(blocks, geos, sample_deltas(geos, 3, k, boundary=boundary)):
                lam = admissibility(b, d)  # the matrix of (55) at Delta
                assert lam >= -1e-12
                if boundary:  # every singular value of Q is 1: (55) holds with equality
                    assert np.linalg.svd(_q(g, d), compute_uv=False) == pytest.approx(1, abs=1e-12)
                    assert abs(lam) < 1e-12
    # reproducible per sample, whatever the order
    a = sample_deltas(geos, 3, 7, boundary=False)
    sample_deltas(geos, 3, 8, boundary=False)
    assert all(np.array_equal(x, y) for x, y in zip(a, sample_deltas(geos, 3, 7, boundary=False)))


def test_the_uniform_sampler_is_uniform_on_the_set(ex422_file):
    # uniform on a star-shaped body in R^4 (2x2 Delta): P(Q in t * ball) = t^4
    g = geometry(ex422_file.uncertainty.blocks[0])
    n = 2000
    norms = np.array([np.linalg.norm(_q(g, sample_deltas([g], 11, k, boundary=False)[0]), 2)
                      for k in range(n)])
    for t in (0.5, 0.8):
        p = t ** 4
        assert abs(np.mean(norms <= t) - p) < 5 * np.sqrt(p * (1 - p) / n)
    assert norms.max() <= 1.0


def test_worst_feedthrough_is_attained_and_not_beaten_by_samples(ex422_file):
    s, unc = ex422_file.system, ex422_file.uncertainty
    sup, deltas = feedthrough_supremum(s, unc)
    k = [i for i, b in enumerate(unc.blocks) if b.on == "D2"][0]
    b = unc.blocks[k]
    assert admissibility(b, deltas[k]) >= -1e-12
    assert np.linalg.norm(s.D2 + b.G @ deltas[k] @ b.H, 2) == pytest.approx(sup, rel=1e-14)
    g = [geometry(b)]
    sampled = max(np.linalg.norm(s.D2 + b.G @ sample_deltas(g, 5, i, boundary=True)[0] @ b.H, 2)
                  for i in range(3000))
    assert sup - 1e-3 < sampled <= sup + 1e-12
    # the floor 0.32958 found by an independent prototype (issue 8: "the worst admissible
    # Delta as w -> infinity")
    assert sup == pytest.approx(0.32958, abs=1e-5)


@pytest.fixture(scope="module")
def population(dask_client, ex422_file):
    return monte_carlo(ex422_file.problem, 1.0, K=K, samples=6, boundary=True,
                       study=StudyOptions(client=dask_client, chunks=2))


def test_population_gains_include_the_limit_and_stay_below_the_certificate(population,
                                                                        ex422_file):
    ds = population.dataset
    g, f = ds["l2_gain"].values, ds["feedthrough"].values
    assert np.all(np.isfinite(g)) and population.not_stable_samples == 0
    assert np.all(g >= f)                      # the w -> inf limit is part of every gain
    assert population.worst_l2_gain == g.max()
    assert population.worst_l2_gain > 0.28
    # the worst admissible feedthrough is a floor under the set's worst gain, not a ceiling
    # of the samples: each gain approaches its limit from above (peaks near w ~ 1e3)
    assert population.feedthrough_sup >= f.max()
    # the certified robust gamma of the paper's K (Remark 9) bounds every sample; with one
    # multiplier per uncertainty block it is at most the single-multiplier (67) value
    from krasovskii._tasks.dissipativity import analyze_robust_dissipativity
    single = analyze_robust_dissipativity(ex422_file.system, 1.0, ex422_file.uncertainty, K=K,
                                          check=False, multipliers="single")
    assert population.certified_gamma <= single.gamma + 1e-7
    assert population.worst_l2_gain < population.certified_gamma
    assert population.worst_abscissa < 0
    # the nominal closed loop: at least its feedthrough sigma_max(D2), below the certificate
    assert (np.linalg.norm(ex422_file.system.D2, 2) <= population.nominal_l2_gain
            < population.certified_gamma)
    q = population.quantiles
    assert list(q) == ["0.01", "0.05", "0.25", "0.5", "0.75", "0.95", "0.99"]
    assert all(v in g for v in q.values())      # quantiles are sample values
    assert q["0.99"] == population.worst_l2_gain


def test_the_worst_sample_alone_has_the_same_gain(population, ex422_file):
    ds = population.dataset
    k = population.worst_sample
    unc = ex422_file.uncertainty
    deltas = [ds[f"delta{j + 1}_{b.on}"].values[k] for j, b in enumerate(unc.blocks)]
    closed = unc.perturbed(ex422_file.system, deltas).closed_loop(K)
    assert l2_gain(closed, 1.0).gain == population.worst_l2_gain


def test_serial_equals_the_cluster_and_resume(population, ex422_file, tmp_path):
    path = tmp_path / "mc.zarr"
    kw = dict(K=K, samples=6, boundary=True,
              study=StudyOptions(chunks=2, store=path, client="serial"))
    first = monte_carlo(ex422_file.problem, 1.0, **kw)
    assert np.array_equal(first.dataset["l2_gain"].values, population.dataset["l2_gain"].values)
    again = monte_carlo(ex422_file.problem, 1.0, **kw)
    assert (again.chunks_computed, again.chunks_reused) == (0, 3)
    assert again.certified_gamma == first.certified_gamma
    with pytest.raises(ValidationError, match="holds a different monte carlo"):
        monte_carlo(ex422_file.problem, 1.0,
                    **{**kw, "boundary": False})


def test_montecarlo_command_and_its_reproducer(tmp_path, capsys):
    out = tmp_path / "mc.zarr"
    assert main(["montecarlo", EX422, "--delay", "1", "--gain", json.dumps(K), "--samples", "4",
                 "--boundary", "--out", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("worst_l2_gain", "worst_abscissa", "quantiles", "reproducer"):
        assert key in d
    repro = read_system_file(d["reproducer"])
    assert repro.system.p == 0 and repro.delay == 1.0        # the closed loop itself
    assert l2_gain(repro.system, repro.delay).gain == d["worst_l2_gain"]
    assert main(["dissipativity", d["reproducer"], "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["l2_gain"] == d["worst_l2_gain"]


@pytest.mark.parametrize("args, match", [
    (["--samples", "0"], "--samples: expected a positive integer"),
    (["--samples", "200000"], "--samples: 200000 exceeds the limit 100000.*--force"),
    (["--gain", "[[1]]"], "--gain: expected a (numeric )?1 x 2 matrix"),
    (["--seed", "-1"], "--seed: expected an integer >= 0"),
])
def test_montecarlo_bad_input_is_one_line_exit_2(args, match, tmp_path, capsys):
    base = ["montecarlo", EX422, "--samples", "3", "--out", str(tmp_path / "m.zarr")]
    assert main(base + args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert __import__("re").search(match, err), err


def test_montecarlo_needs_an_uncertainty_set(tmp_path, capsys):
    assert main(["montecarlo", str(example_path("example_4_2_1")), "--samples", "3",
                 "--out", str(tmp_path / "m.zarr")]) == 2
    assert "has no [[uncertainty]] blocks" in capsys.readouterr().err


def test_a_degree_tightens_the_certified_gamma_beside_the_samples(population, ex422_file,
                                                                  tmp_path):
    """``degree`` certifies the robust gamma with the Legendre-augmented LMIs: never above
    degree 0 (nested feasible sets), still above every sample; the degree is kept in the
    store, so a resumed study reports it without solving again."""
    path = tmp_path / "mc2.zarr"
    kw = dict(K=K, samples=6, boundary=True, degree=2,
              study=StudyOptions(chunks=2, store=path, client="serial"))
    d2 = monte_carlo(ex422_file.problem, 1.0, **kw)
    assert d2.certified_degree == 2 and population.certified_degree == 0
    assert population.worst_l2_gain < d2.certified_gamma <= population.certified_gamma + 1e-7
    assert np.array_equal(d2.dataset["l2_gain"].values, population.dataset["l2_gain"].values)
    again = monte_carlo(ex422_file.problem, 1.0, **kw)
    assert again.chunks_computed == 0 and again.certified_degree == 2
    assert again.certified_gamma == d2.certified_gamma
    with pytest.raises(ValidationError, match="--degree|degree"):
        monte_carlo(ex422_file.problem, 1.0, K=K, samples=2,
                    study=StudyOptions(client="serial"), degree=-1)


def test_the_degree_cap_is_part_of_a_store_only_for_auto(ex422_file, tmp_path):
    """A fixed degree ignores --max-degree, so the CLI (cap 6) and the API (cap None) share a
    store; a bad cap is refused before any store is made."""
    path = tmp_path / "mc3.zarr"
    kw = dict(K=K, samples=2, boundary=True, study=StudyOptions(chunks=2, store=path,
                                                                 client="serial"))
    first = monte_carlo(ex422_file.problem, 1.0, degree=DegreePolicy(1, max_degree=6), **kw)
    again = monte_carlo(ex422_file.problem, 1.0, degree=1, **kw)
    assert again.chunks_computed == 0 and again.certified_gamma == first.certified_gamma
    bad = tmp_path / "bad.zarr"
    with pytest.raises(ValidationError, match="max_degree"):
        monte_carlo(ex422_file.problem, 1.0, K=K, samples=2,
                    study=StudyOptions(client="serial", store=bad),
                    degree=DegreePolicy("auto", max_degree=-1))
    assert not bad.exists()
