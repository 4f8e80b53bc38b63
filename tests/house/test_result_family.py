"""One result family: every result class says ``status`` (a :class:`kr.Status`), ``why``
and has ``raise_for_status()``; its ``to_dict`` carries both.

The real cases are Example 4.1 (eq 69) at r = 0.13 and r = 0.3.  The independent facts
are the paper's: the only stable interval below 0.6 is [0.104, 0.1578] (Section 4.1,
Table 2), the spectral abscissa is -0.02208 at r = 0.13 and +0.52055 at r = 0.3 (a real
root; PAPER-NOTES.md: the characteristic function at s = 0 is -0.395 + 5 sin(12 r)/12).
"""

import inspect
import json
import math

import numpy as np
import pytest

import krasovskii as kr

#: every result class of the public surface: name -> the statuses raise_for_status accepts
RESULTS = {
    "AnalysisResult": {kr.Status.PROVED, kr.Status.CERTIFIED},
    "DissipativityResult": {kr.Status.PROVED, kr.Status.CERTIFIED},
    "SynthesisResult": {kr.Status.PROVED, kr.Status.CERTIFIED},
    "EstimatorResult": {kr.Status.CERTIFIED},
    "OutputFeedbackResult": {kr.Status.CERTIFIED},
    "SweepResult": {kr.Status.PROVED, kr.Status.CERTIFIED, kr.Status.STABLE},
    "CertifyResult": {kr.Status.PROVED, kr.Status.CERTIFIED, kr.Status.STABLE},
    "HierarchyRow": {kr.Status.CERTIFIED},
    "SpectrumResult": {kr.Status.STABLE},
    "SpectralVerdict": {kr.Status.STABLE},
    "L2GainResult": {kr.Status.COMPUTED},
    "H2NormResult": {kr.Status.COMPUTED},
    "H2BoundResult": {kr.Status.CERTIFIED},
    "H2SynthesisResult": {kr.Status.CERTIFIED},
    "SimulationResult": {kr.Status.COMPUTED},
    "ChartRun": {kr.Status.COMPUTED},
    "MonteCarloResult": {kr.Status.COMPUTED},
    "StabilityProof": {kr.Status.PROVED},
    "GainProof": {kr.Status.PROVED},
    "IntervalProof": {kr.Status.PROVED},
}
#: classes of kr.__all__ with a to_dict that are inputs or containers, not answers
NOT_RESULTS = {"DelaySystem", "KernelBasis", "SupplyRate", "Uncertainty", "Problem",
               "SolverOptions", "DegreePolicy", "ProofOptions", "TuningOptions",
               "StudyOptions", "IntegratorOptions", "SystemFile", "GainFile", "Report",
               "RootEnclosure", "StabilityTest", "LMIJudge", "SpectralJudge",
               "SolverStats"}  # solver facts carried by a result, not an answer
#: L2GainResult already has a field ``status`` (its own vocabulary): ours is answer_status
OLD_STATUS_FIELD = {"L2GainResult"}


def _status(res):
    return res.answer_status if type(res).__name__ in OLD_STATUS_FIELD else res.status


def _status_key(res):
    return "answer_status" if type(res).__name__ in OLD_STATUS_FIELD else "status"


def test_status_is_one_str_enum_with_advice():
    assert issubclass(kr.Status, str)
    assert {s.value for s in kr.Status} == {"proved", "certified", "stable", "unstable",
                                           "infeasible", "computed", "unknown", "failed"}
    for s in kr.Status:
        assert s.advice.endswith(".") and len(s.advice) > 20
        assert s.name in kr.Status.__doc__  # each member documented, with the mapping
    assert issubclass(kr.ResultError, kr.KrasovskiiError)
    assert "Status" in kr.__all__ and "ResultError" in kr.__all__


def test_every_public_class_with_to_dict_is_classified():
    with_dict = {n for n in kr.__all__ if inspect.isclass(getattr(kr, n, None))
                 and hasattr(getattr(kr, n), "to_dict")}
    unclassified = with_dict - set(RESULTS) - NOT_RESULTS
    assert not unclassified, f"classify these as results or not: {sorted(unclassified)}"
    assert set(RESULTS) <= set(kr.__all__)


@pytest.mark.parametrize("name", sorted(RESULTS))
def test_every_result_class_has_the_protocol(name):
    cls = getattr(kr, name)
    status = "answer_status" if name in OLD_STATUS_FIELD else "status"
    for attr in (status, "why", "raise_for_status", "to_dict"):
        assert hasattr(cls, attr), f"{name}.{attr}"
    assert isinstance(inspect.getattr_static(cls, status), property)
    assert isinstance(inspect.getattr_static(cls, "why"), property)
    assert RESULTS[name] < set(kr.Status)  # a positive answer, never every status


def _check(res, expected, positive):
    """The status is ``expected``; to_dict carries it and why; raise_for_status raises
    exactly when it is not positive, with the result attached."""
    name = type(res).__name__
    st = _status(res)
    assert isinstance(st, kr.Status) and st == expected, (name, st, res.why)
    assert isinstance(res.why, str)
    d = res.to_dict()
    assert d[_status_key(res)] == expected.value and d["why"] == res.why
    json.loads(kr.to_json(d))
    if expected in positive:
        assert res.raise_for_status() is res
    else:
        assert res.why, f"{name}: a {expected.value} answer must say why"
        with pytest.raises(kr.ResultError) as err:
            res.raise_for_status()
        assert err.value.result is res and expected.value in str(err.value)


@pytest.fixture(scope="module")
def ex41():
    return kr.read_system_file(kr.example_path("example_4_1"))


# ------------------------------------------------------------------ the real cases
def test_stability_at_0_13_is_certified_and_at_0_3_infeasible(ex41):
    ok = kr.analyze_stability(ex41.problem, 0.13)
    _check(ok, kr.Status.CERTIFIED, RESULTS["AnalysisResult"])
    assert ok.to_dict()["verdict"] == "feasible" and ok.feasible  # old keys unchanged
    bad = kr.analyze_stability(ex41.problem, 0.3)
    _check(bad, kr.Status.INFEASIBLE, RESULTS["AnalysisResult"])
    assert bad.to_dict()["verdict"] == "infeasible" and bad.to_dict()["message"] == bad.why
    with pytest.raises(kr.KrasovskiiError):  # the old contract: a KrasovskiiError
        bad.raise_for_status()


def test_proofs_at_0_13_proved_and_at_0_3_proved_unstable(ex41):
    ok = kr.analyze_stability(ex41.problem, 0.13, prove=True)
    _check(ok, kr.Status.PROVED, RESULTS["AnalysisResult"])
    _check(ok.proof, kr.Status.PROVED, RESULTS["StabilityProof"])
    assert ok.to_dict()["proof_verdict"] == "proved stable" and ok.to_dict()["proved"]
    bad = kr.analyze_stability(ex41.problem, 0.3, prove=True)
    _check(bad, kr.Status.UNSTABLE, RESULTS["AnalysisResult"])
    _check(bad.proof, kr.Status.UNSTABLE, RESULTS["StabilityProof"])
    root = bad.proof.root.center
    assert root.real == pytest.approx(0.52055, abs=1e-5)  # the paper's real root
    assert "proof:" in bad.why  # the proof's reason travels with the LMI's


def test_spectrum_at_0_13_stable_and_at_0_3_unstable(ex41):
    ok = kr.spectrum(ex41.system, 0.13)
    assert ok.abscissa == pytest.approx(-0.02208, abs=1e-5)
    _check(ok, kr.Status.STABLE, RESULTS["SpectrumResult"])
    assert ok.why == ""
    bad = kr.spectrum(ex41.system, 0.3)
    assert bad.abscissa == pytest.approx(0.52055, abs=1e-5)
    # an unstable spectrum is settled: it needs no reason, yet it raises
    assert _status(bad) == kr.Status.UNSTABLE
    with pytest.raises(kr.ResultError):
        bad.raise_for_status()
    assert bad.to_dict()["status"] == "unstable" and bad.to_dict()["verdict"] == "unstable"
    for r, want in ((0.13, kr.Status.STABLE), (0.3, kr.Status.UNSTABLE)):
        v = kr.spectral_verdict(ex41.system, r)
        assert v.status == want and v.to_dict()["status"] == want.value
        if want == kr.Status.STABLE:
            assert v.raise_for_status() is v
        else:
            with pytest.raises(kr.ResultError):
                v.raise_for_status()


@pytest.mark.parametrize("judge", ["spectral", "lmi"])
def test_sweeps_around_0_13_and_0_3(ex41, judge):
    J = kr.SpectralJudge(ex41.system) if judge == "spectral" else kr.LMIJudge(ex41.system)
    # [0.11, 0.15] lies inside the paper's stable interval [0.104, 0.1578]
    ok = kr.stability_intervals(J, 0.11, 0.15, tol=1e-3)
    assert ok.intervals == [(0.11, 0.15)]
    _check(ok, kr.Status.STABLE if judge == "spectral" else kr.Status.CERTIFIED,
           RESULTS["SweepResult"])
    # [0.28, 0.32] lies between the paper's first and second intervals
    bad = kr.stability_intervals(J, 0.28, 0.32, tol=1e-3)
    assert bad.intervals == []
    _check(bad, kr.Status.UNSTABLE if judge == "spectral" else kr.Status.INFEASIBLE,
           RESULTS["SweepResult"])
    assert bad.to_dict()["unknown_reason"] == ""  # old key unchanged


def test_l2_gain_and_simulation(ex41):
    g = kr.l2_gain(ex41.system, 0.3)
    _check(g, kr.Status.UNSTABLE, RESULTS["L2GainResult"])
    assert g.to_dict()["status"] == "unstable" and math.isinf(g.gain)  # old key kept
    g = kr.l2_gain(ex41.system, 0.13)
    _check(g, kr.Status.COMPUTED, RESULTS["L2GainResult"])
    sim = kr.simulate(ex41.system, 0.13, 1.0)
    _check(sim, kr.Status.COMPUTED, RESULTS["SimulationResult"])


# ------------------------------------------- the derivations, on results built by hand
def test_hand_built_results_derive_their_status():
    _check(kr.HierarchyRow(2, 12, 0.1578, 1.0, 20), kr.Status.CERTIFIED, RESULTS["HierarchyRow"])
    _check(kr.HierarchyRow(2, 12, float("nan"), 1.0, 1), kr.Status.INFEASIBLE,
           RESULTS["HierarchyRow"])
    _check(kr.IntervalProof(0.11, 0.15, proven=[(0.11, 0.15)], proven_fraction=1.0,
                            message="every delay of the window proved stable"),
           kr.Status.PROVED, RESULTS["IntervalProof"])
    _check(kr.IntervalProof(0.11, 0.15, proven=[(0.11, 0.13)], proven_fraction=0.5,
                            message="proved stable on 50 % of the window"),
           kr.Status.UNKNOWN, RESULTS["IntervalProof"])
    _check(kr.GainProof(False, "gamma = 1 bounds the L2 gain", None, "a pivot <= 0", 0.1),
           kr.Status.UNKNOWN, RESULTS["GainProof"])
    win = {"spectral": [0.104, 0.1578], "sampled": [0.104, 0.1578], "proven_fraction": 0.9}
    cert = dict(a=0.0, b=0.6, tol=1e-3, max_degree=2, wall_time_s=1.0)
    _check(kr.CertifyResult([win], **cert), kr.Status.CERTIFIED, RESULTS["CertifyResult"])
    _check(kr.CertifyResult([{**win, "proven_fraction": 1.0}], **cert), kr.Status.PROVED,
           RESULTS["CertifyResult"])
    _check(kr.CertifyResult([{**win, "sampled": None}], **cert), kr.Status.STABLE,
           RESULTS["CertifyResult"])
    _check(kr.CertifyResult([], **cert), kr.Status.UNSTABLE, RESULTS["CertifyResult"])
    _check(kr.CertifyResult([win], **cert, unknown_reason="size cap"), kr.Status.UNKNOWN,
           RESULTS["CertifyResult"])
    common = dict(r=0.13, decision_variables=12, solver="CLARABEL", engine="direct",
                  solve_time_s=0.0, wall_time_s=0.0, supply="l2")
    _check(kr.DissipativityResult(kr.Verdict.FEASIBLE, 1.0, True, **common),
           kr.Status.CERTIFIED, RESULTS["DissipativityResult"])
    _check(kr.DissipativityResult(kr.Verdict.FEASIBLE, 1.0, False, message="check failed",
                                  **common), kr.Status.UNKNOWN, RESULTS["DissipativityResult"])
    _check(kr.DissipativityResult(kr.Verdict.INCONCLUSIVE, None, False, message="inaccurate",
                                  **common), kr.Status.UNKNOWN, RESULTS["DissipativityResult"])
    syn = dict(K=np.zeros((1, 2)), gamma=None, gamma_design=None, gamma_analysis=None,
               closed_loop_abscissa=None, closed_loop_l2_gain=None, decision_variables=1,
               solve_time_s=0.0, wall_time_s=0.0, r=0.13, supply="l2", robust=False,
               solver="CLARABEL")
    _check(kr.SynthesisResult(kr.Verdict.INFEASIBLE, certified=False, message="no design",
                              **syn), kr.Status.INFEASIBLE, RESULTS["SynthesisResult"])
    _check(kr.SynthesisResult(kr.Verdict.FEASIBLE, certified=True, **syn),
           kr.Status.CERTIFIED, RESULTS["SynthesisResult"])


def test_studies_derive_their_status_from_the_dataset():
    import xarray as xr  # a study dependency
    ds = xr.Dataset({"abscissa": ("r", [-0.02, np.nan]), "certified": ("r", [True, False])})
    run = dict(store=None, points=2, chunks_computed=1, chunks_reused=0, wall_time_s=0.0,
               param="k")
    _check(kr.ChartRun(ds, judge="spectral", **run), kr.Status.UNKNOWN, RESULTS["ChartRun"])
    ok = ds.assign(abscissa=("r", [-0.02, 0.5]))
    _check(kr.ChartRun(ok, judge="both", **run), kr.Status.COMPUTED, RESULTS["ChartRun"])
    codes = {"ok": 0, "unstable": 1, "stability unknown": 2}
    mc = dict(samples=3, boundary=False, seed=0, r=0.13, K=np.zeros((1, 2)),
              worst_l2_gain=1.0, worst_abscissa=-0.1, worst_sample=0, quantiles={},
              abscissa_quantiles={}, not_stable_samples=0, certified_gamma=1.0,
              feedthrough_sup=None, nominal_l2_gain=1.0, worst_system=None, worst_deltas=[],
              store=None, chunks_computed=1, chunks_reused=0, wall_time_s=0.0)
    for got, want in (([0, 0, 0], kr.Status.COMPUTED), ([0, 2, 0], kr.Status.UNKNOWN),
                      ([0, 2, 1], kr.Status.UNSTABLE)):
        data = xr.Dataset({"status": ("sample", np.array(got, dtype=np.int8))})
        _check(kr.MonteCarloResult(data, **mc), want, RESULTS["MonteCarloResult"])
    assert codes["unstable"] == 1  # the codes used above are the library's
    from krasovskii._studies.montecarlo import STATUS_CODES
    assert all(STATUS_CODES[k] == v for k, v in codes.items())


# ------------------------------------------------------ to_dict generated from the fields
def _serialised_classes():
    """Every class whose to_dict is generated (krasovskii._serial): the public results and
    the values nested in them."""
    from krasovskii._judges.simulation.sinusoid_search import SinusoidSearch
    from krasovskii._judges.spectrum.crossings import Crossing
    from krasovskii._proofs.certificate import Proof
    return [getattr(kr, n) for n in sorted(RESULTS)] + [Proof, SinusoidSearch, Crossing,
                                                        kr.SolverStats]


@pytest.mark.parametrize("cls", _serialised_classes(), ids=lambda c: c.__name__)
def test_every_to_dict_is_generated_by_a_layout_of_real_fields(cls):
    from krasovskii._serial import JsonLayout, Serialised, field_names
    if cls is kr.SpectralVerdict:  # a NamedTuple: no mixin, the same serialiser
        assert "serial_dict(self)" in inspect.getsource(cls.to_dict)
    else:
        assert issubclass(cls, Serialised)
    lay = getattr(cls, "_json", None) or JsonLayout()
    fields = {name for name, _ in field_names(cls)}
    # a misspelt field in a layout would silently write (or drop) the wrong thing
    for what in ("keys", "omit", "convert", "merge"):
        assert set(getattr(lay, what)) <= fields, (what, set(getattr(lay, what)) - fields)
    assert set(lay.omit_none) <= fields | set(lay.extra)
    for key, how in lay.extra.items():
        assert callable(how) or hasattr(cls, how), (key, how)
    # one key per value: renames and computed keys never collide, status and why last
    written = [lay.keys.get(n, n) for n, _ in field_names(cls)
               if not n.startswith("_") and n not in lay.omit and n not in lay.merge]
    keys = written + list(lay.extra) + ([lay.status, "why"] if lay.status else [])
    assert len(keys) == len(set(keys)), sorted(k for k in keys if keys.count(k) > 1)


#: the JSON keys of the hand-written to_dicts before they were generated (read from the
#: previous commit's output on these cases): the contract the layouts keep
OLD_KEYS = {
    "AnalysisResult": ["certified", "decision_variables", "degree", "degrees_tried", "delay",
                       "engine", "equations", "feasible", "margin", "message",
                       "min_eigenvalue", "solve_time_s", "solver", "solver_stats",
                       "spectral_abscissa", "status", "verdict", "why"],
    "proof": ["proof", "proof_message", "proof_verdict", "proved"],
    "SpectrumResult": ["N", "abscissa", "complete", "count_alpha", "counted",
                       "dropped_spurious", "r", "reason", "residuals", "roots", "stable",
                       "status", "verdict", "why"],
    "validation": ["abscissa_validated", "enclosure_radius", "unvalidated", "validated"],
    "SweepResult": ["brackets", "crossings", "evaluations", "evidence", "frequency_bound",
                    "from", "intervals", "judge", "notes", "pieces", "status", "to", "tol",
                    "unknown", "unknown_reason", "wall_time_s", "why"],
    "L2GainResult": ["abscissa", "answer_status", "band", "evaluations", "gain", "limit",
                     "peak_frequency", "r", "reason", "status", "tail_bound", "why"],
    "SimulationResult": ["final_norm", "status", "t", "why", "x"],
    "DissipativityResult": ["certified", "decision_variables", "degree", "degree_history",
                            "degrees_tried", "delay", "equations", "feasible", "gamma",
                            "gamma_floor", "l2_gain", "message", "min_eigenvalue",
                            "solve_time_s", "solver", "solver_stats", "spectral_abscissa",
                            "status", "supply", "verdict", "why"],
    "SynthesisResult": ["K", "attempts", "certified", "closed_loop_abscissa",
                        "closed_loop_l2_gain", "decision_variables", "degree",
                        "degree_history", "degrees_tried", "delay", "equations", "gamma",
                        "gamma_analysis", "gamma_design", "gamma_floor", "message", "robust",
                        "solve_time_s", "solver", "solver_stats", "status", "supply",
                        "tuning", "verdict", "wall_time_s", "why"],
}


def test_the_json_keys_are_the_old_ones(ex41):
    ex421 = kr.read_system_file(kr.example_path("example_4_2_1"))
    a = kr.analyze_stability(ex41.problem, 0.13).to_dict()
    assert sorted(a) == OLD_KEYS["AnalysisResult"]
    assert a["delay"] == 0.13 and a["degrees_tried"] == [0] and "hint" not in a
    assert a["solver_stats"]["margin_tol"] > 0 and isinstance(a["solver_stats"], dict)
    p = kr.analyze_stability(ex41.problem, 0.13, prove=True).to_dict()
    assert sorted(p) == sorted(OLD_KEYS["AnalysisResult"] + OLD_KEYS["proof"])
    assert p["status"] == "proved" and p["proved"] is True  # the result's status wins
    assert "proved" not in p["proof"]["certificate"]  # Proof's own keys, as before
    s = kr.spectrum(ex41.system, 0.13).to_dict()
    assert sorted(s) == OLD_KEYS["SpectrumResult"]
    assert s["roots"][0] == [pytest.approx(-0.02208, abs=1e-5), 0.0]  # complex as [re, im]
    v = kr.spectrum(ex41.system, 0.13, validate=True).to_dict()
    assert sorted(v) == sorted(OLD_KEYS["SpectrumResult"] + OLD_KEYS["validation"])
    assert v["validated"][0] is True and v["abscissa_validated"] is True
    sw = kr.stability_intervals(kr.SpectralJudge(ex41.system), 0.11, 0.15, tol=1e-3)
    d = sw.to_dict()
    assert sorted(d) == OLD_KEYS["SweepResult"]
    assert d["from"] == 0.11 and d["to"] == 0.15 and d["unknown"] == 0
    assert d["intervals"] == [[0.11, 0.15]] and d["evidence"] == "crossings"
    assert sorted(kr.l2_gain(ex41.system, 0.13).to_dict()) == OLD_KEYS["L2GainResult"]
    assert sorted(kr.simulate(ex41.system, 0.13, 1.0).to_dict()) == OLD_KEYS["SimulationResult"]
    d = kr.analyze_dissipativity(ex421.problem, 1.0).to_dict()
    assert sorted(d) == OLD_KEYS["DissipativityResult"]
    # the open loop is unstable (abscissa +0.713): no LMI can hold
    assert d["feasible"] is False and d["verdict"] == "infeasible"
    y = kr.synthesize(ex421.problem, 1.0).to_dict()
    assert sorted(y) == OLD_KEYS["SynthesisResult"]
    assert np.asarray(y["K"]).shape == (1, 2) and isinstance(y["K"][0][0], float)


def test_plain_converts_what_json_cannot_hold():
    from krasovskii._serial import plain
    assert plain(np.array([[1.0, 2.0]])) == [[1.0, 2.0]]
    assert plain(np.array([1 + 2j, 3.0])) == [[1.0, 2.0], [3.0, 0.0]]
    assert plain(2 - 1j) == [2.0, -1.0]
    for x, want in ((np.int64(3), int), (np.float32(0.5), float), (np.bool_(True), bool)):
        assert type(plain(x)) is want
    assert plain(kr.Status.PROVED) == "proved" and plain(kr.Verdict.FEASIBLE) == "feasible"
    assert plain({"a": (1, (2, np.float64(3.5)))}) == {"a": [1, [2, 3.5]]}
    row = kr.HierarchyRow(np.int64(1), 12, 0.15, 1.0, 3)
    assert plain({"row": row}) == {"row": row.to_dict()}  # a nested result: its to_dict
    assert type(row.to_dict()["degree"]) is int  # coerced by the field's annotation
    assert math.isnan(plain(float("nan")))  # kr.to_json writes it as null
    assert json.loads(kr.to_json(kr.HierarchyRow(0, 1, float("nan"), 1.0, 1).to_dict())
                      )["margin"] is None


def test_a_layout_renames_omits_converts_computes_and_merges():
    from dataclasses import dataclass
    from typing import Optional

    from krasovskii._serial import OMIT, JsonLayout, Serialised

    @dataclass(frozen=True)
    class Inner(Serialised):
        x: float
        _json = JsonLayout(status=None)

    @dataclass(frozen=True)
    class Made(Serialised):
        r: float
        big: np.ndarray
        maybe: Optional[int]
        tags: tuple
        inner: Optional[Inner]
        extra: dict
        _private: int = 0
        _json = JsonLayout(keys={"r": "delay"}, omit=("big",), omit_none=("maybe",),
                           convert={"tags": lambda v, _: "; ".join(v) if v else OMIT},
                           extra={"twice": lambda m: 2 * m.r, "n": "n"},
                           merge=("inner", "extra"))

        @property
        def n(self):
            return len(self.big)

        @property
        def status(self):
            return kr.Status.COMPUTED

        @property
        def why(self):
            return ""

    m = Made(1, np.ones(4), None, (), Inner(2), {"delay": -1, "twice": -1, "kept": 7})
    d = m.to_dict()
    assert d == {"delay": 1.0, "twice": 2.0, "n": 4, "x": 2.0, "kept": 7,
                 "status": "computed", "why": ""}
    assert type(d["delay"]) is float  # an int delay written 1.0, as a float field
    assert list(d)[-2:] == ["status", "why"]  # last; merged keys never replace declared ones
    d = Made(0.5, np.ones(1), 3, ("a", "b"), None, {}).to_dict()
    assert d["maybe"] == 3 and d["tags"] == "a; b" and "x" not in d
    assert Inner(1.5).to_dict() == {"x": 1.5}  # status=None: no status keys


def test_the_results_page_maps_every_old_status_field():
    from pathlib import Path
    page = (Path(__file__).resolve().parents[2] / "docs" / "pages" / "results.md").read_text()
    for name in RESULTS:
        assert f"`{name}`" in page, name
    for member in kr.Status:
        assert f"`{member.name}`" in page, member
