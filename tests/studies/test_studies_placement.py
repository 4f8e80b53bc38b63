"""Where a study runs by default (issue 20): the pure rule, the free cores, the guard
check, the ``mode`` field, and the ``placement`` key of the results.

No timing is asserted: the rule is a pure function of (points, cost per point, free cores,
tasks).  Its reference facts are arithmetic, not the code's own constants: no placement
can beat serial when the serial work is shorter than the start-up of the workers even
with perfect parallelism, one task or one free core leaves nothing to run in parallel,
and more work or more cores can only move the choice towards processes.
"""

from __future__ import annotations

import json
import sys
import types

import numpy as np
import pytest

import krasovskii as kr
from krasovskii._errors import ValidationError
from krasovskii._studies import placement as pl
from krasovskii._studies.chart import chart_study
from krasovskii._studies.options import StudyOptions


# ------------------------------------------------------------------ the pure rule
def test_nothing_left_one_core_or_one_chunk_is_serial():
    assert pl.choose_mode(0, 1.0, 8, tasks=0) == ("serial", "nothing left to compute")
    for free, tasks in ((1, 1000), (64, 1)):  # 10^4 s of work, yet nothing in parallel
        mode, why = pl.choose_mode(10_000, 1.0, free, tasks=tasks)
        assert mode == "serial", (free, tasks)
        assert ("1 free core" in why) if free == 1 else ("nothing to run in parallel" in why)


@pytest.mark.parametrize("workers", [2, 3, 8])
def test_work_shorter_than_an_ideal_break_even_is_serial(workers):
    # with perfect speed-up, w workers save serial * (1 - 1/w), which must exceed the
    # start-up: below serial = startup * w / (w - 1) no placement can win
    limit = pl.PROCESS_STARTUP_S * workers / (workers - 1)
    for serial in np.linspace(0.0, limit, 12)[:-1]:
        points = 1000
        assert pl.choose_mode(points, serial / points, workers, tasks=100)[0] == "serial"


def test_a_big_job_on_free_cores_runs_on_processes_unless_the_script_is_unguarded():
    mode, why = pl.choose_mode(10_000, 1e-2, 2, tasks=25)  # ~100 s of serial work
    assert mode == "processes" and "2 worker processes" in why and "100 s" in why
    mode, why = pl.choose_mode(10_000, 1e-2, 2, tasks=25, spawn_ok=False)
    assert mode == "serial" and "__main__" in why


def test_threads_are_never_chosen_and_the_choice_is_monotone():
    grid = [(p, c, f, t) for p in (1, 10, 100, 10**4, 10**6) for c in (1e-4, 1e-3, 1e-2, 1.0)
            for f in (1, 2, 4, 32) for t in (1, 2, 25, 10**4)]
    chosen = {}
    for p, c, f, t in grid:
        mode, why = pl.choose_mode(p, c, f, tasks=t)
        assert mode in ("serial", "processes") and why
        chosen[p, c, f, t] = mode
    for (p, c, f, t), mode in chosen.items():
        if mode == "processes":  # more work per point or more free cores: still processes
            for c2 in (1e-4, 1e-3, 1e-2, 1.0):
                if c2 >= c:
                    assert chosen[p, c2, f, t] == "processes", (p, c, c2, f, t)
            for f2 in (1, 2, 4, 32):
                if f2 >= f:
                    assert chosen[p, c, f2, t] == "processes", (p, c, f, f2, t)
    assert "processes" in chosen.values() and "serial" in chosen.values()


def test_workers_are_capped_by_the_free_cores_and_the_tasks():
    assert pl.workers_for(2, 25) == 2 and pl.workers_for(8, 3) == 3 and pl.workers_for(4, 0) == 1


def test_the_cost_estimate_grows_with_the_size_the_degree_and_the_terms():
    for kind in pl.COST_PER_POINT_S:
        assert 0 < pl.cost_per_point(kind, 1) < pl.cost_per_point(kind, 2) < \
            pl.cost_per_point(kind, 8)
        assert pl.cost_per_point(kind, 2, terms=3) > pl.cost_per_point(kind, 2)
    assert pl.cost_per_point("lmi", 2, degree=2) > pl.cost_per_point("lmi", 2)
    assert pl.cost_per_point("spectral", 2, degree=2) == pl.cost_per_point("spectral", 2)
    assert pl.cost_per_point("lmi", 2) > pl.cost_per_point("spectral", 2)


# ------------------------------------------------------------------ free cores, the guard
@pytest.mark.parametrize("cores, load, own, free", [
    (8, 3.0, 0.0, 5), (8, 3.0, 1.0, 6), (2, 0.7, 0.0, 1), (2, 0.4, 0.0, 2), (2, 9.0, 0.0, 1),
    (4, 0.0, 0.0, 4), (4, 0.2, 0.9, 4)])
def test_free_cores_are_the_cores_less_the_others_load_at_least_one(monkeypatch, cores, load,
                                                                    own, free):
    monkeypatch.setattr(pl.os, "sched_getaffinity", lambda pid: set(range(cores)),
                        raising=False)
    monkeypatch.setattr(pl.os, "getloadavg", lambda: (load, 0.0, 0.0))
    monkeypatch.setattr(pl, "_own_load", lambda: own)
    assert pl.free_cores() == free


def test_own_load_is_a_share_of_one_core():
    assert 0.0 <= pl._own_load() <= 1.0


def _fake_main(monkeypatch, path=None, spec=None):
    mod = types.ModuleType("__main__")
    if path is not None:
        mod.__file__ = str(path)
    mod.__spec__ = spec
    monkeypatch.setitem(sys.modules, "__main__", mod)


def test_spawn_safe_needs_the_guard_of_a_script(tmp_path, monkeypatch):
    guarded, bare = tmp_path / "guarded.py", tmp_path / "bare.py"
    guarded.write_text("import krasovskii\n\nif __name__ == '__main__':\n    main()\n")
    bare.write_text("import krasovskii\nkrasovskii.stability_chart(...)\n")
    _fake_main(monkeypatch, guarded)
    assert pl.spawn_safe()
    _fake_main(monkeypatch, bare)
    assert not pl.spawn_safe()
    _fake_main(monkeypatch, tmp_path / "gone.py")
    assert not pl.spawn_safe()
    _fake_main(monkeypatch)  # an interactive session, python -c
    assert pl.spawn_safe()
    _fake_main(monkeypatch, bare, types.SimpleNamespace(name="pkg.__main__"))  # python -m pkg
    assert pl.spawn_safe()


# ------------------------------------------------------------------ StudyOptions.mode
@pytest.mark.parametrize("kw, match", [
    (dict(mode="fast"), r"^mode: expected one of auto, serial, threads, processes, got 'fast'$"),
    (dict(mode=2), r"^mode: expected one of .* got 2$"),
    (dict(mode="threads", connect_options={"processes": True}),
     r"^mode: 'threads' conflicts with processes"),
    (dict(mode="serial", connect_options={"processes": True}),
     r"^mode: 'serial' conflicts with processes"),
    (dict(mode="processes", scheduler="tcp://127.0.0.1:8786"),
     r"^mode: 'processes' conflicts with scheduler"),
    (dict(mode="threads", client="serial"), r"^mode: 'threads' conflicts with client"),
    (dict(mode="fast", fields={"mode": "--serial"}), r"^--serial: expected one of"),
])
def test_mode_is_validated_in_one_line_naming_the_field(kw, match):
    with pytest.raises(ValidationError, match=match) as info:
        StudyOptions(**kw)
    assert "\n" not in str(info.value)


def test_consistent_explicit_choices_are_accepted():
    assert StudyOptions().mode == "auto"
    assert StudyOptions(mode="serial", client="serial").mode == "serial"
    assert StudyOptions(mode="processes", connect_options={"processes": True,
                                                           "threads": 2}).mode == "processes"


@pytest.fixture
def two_free_cores(monkeypatch):
    monkeypatch.setattr(pl, "free_cores", lambda: 2)
    monkeypatch.setattr(pl, "spawn_safe", lambda: True)


@pytest.mark.parametrize("kw, mode, workers, why", [
    (dict(client="serial"), "serial", None, "asked for: client='serial'"),
    (dict(mode="serial"), "serial", None, "asked for: mode='serial'"),
    (dict(mode="threads"), "threads", None, "asked for: mode='threads'"),
    (dict(connect_options={"threads": 3}), "threads", 3, "asked for: threads=3"),
    (dict(mode="processes"), "processes", 2, "asked for: mode='processes'"),
    (dict(connect_options={"processes": True, "threads": 3}), "processes", 3,
     "asked for: processes=True"),
    (dict(scheduler="tcp://127.0.0.1:8786"), "scheduler", None,
     "asked for: scheduler tcp://127.0.0.1:8786"),
    (dict(connect_options={"processes": True},
          fields={"processes": "--processes"}), "processes", 2, "asked for: --processes"),
    (dict(connect_options={"threads": 4}, fields={"threads": "--threads"}), "threads", 4,
     "asked for: --threads 4"),
])
def test_an_explicit_choice_wins_over_the_rule(two_free_cores, kw, mode, workers, why):
    where = StudyOptions(**kw).placement(10**6, 1.0, tasks=10**4)  # the rule: processes
    assert where.mode == mode and where.reason == why and where.points == 10**6
    assert where.free_cores == 2
    if workers is not None:
        assert where.workers == workers
    if mode == "threads" and workers is None:
        assert where.workers >= 1


def test_auto_follows_the_rule(two_free_cores):
    small = StudyOptions().placement(20, 1e-3, tasks=1)
    assert small.mode == "serial" and small.workers is None and small.reason.startswith("auto:")
    big = StudyOptions().placement(10**4, 1e-2, tasks=25)
    assert big.mode == "processes" and big.workers == 2
    assert big.reason == pl.choose_mode(10**4, 1e-2, 2, tasks=25)[1]


# ------------------------------------------------------------------ the placement key
def test_the_chart_reports_where_it_ran_in_json_and_text(ex41_system):
    run = chart_study(ex41_system, np.linspace(0.05, 0.3, 6), "A1[0,0]", [0.3, 0.395],
                      study=StudyOptions(mode="serial"))
    d = json.loads(kr.to_json(run.to_dict()))
    assert d["placement"] == {"mode": "serial", "reason": "asked for: mode='serial'",
                              "free_cores": d["placement"]["free_cores"], "points": 12,
                              "workers": None}
    assert d["placement"]["free_cores"] >= 1
    assert "  ran: serial, in this process (asked for: mode='serial')" in str(run).splitlines()
    auto = chart_study(ex41_system, [0.1], "A1[0,0]", [0.395]).to_dict()["placement"]
    assert auto["mode"] == "serial" and auto["points"] == 1  # one chunk: nothing in parallel


def test_a_resumed_chart_with_nothing_left_reports_it(ex41_system, tmp_path):
    kw = dict(study=StudyOptions(store=tmp_path / "c.zarr", chunks=(3, 1)))
    chart_study(ex41_system, np.linspace(0.05, 0.3, 6), "A1[0,0]", [0.3], **kw)
    again = chart_study(ex41_system, np.linspace(0.05, 0.3, 6), "A1[0,0]", [0.3], **kw)
    assert again.chunks_computed == 0
    assert again.placement.to_dict()["reason"] == "nothing left to compute"
    assert again.placement.points == 0


def test_monte_carlo_reports_where_it_ran(ex422_file):
    res = kr.monte_carlo(ex422_file.problem, samples=3, study=StudyOptions(mode="serial"))
    d = json.loads(kr.to_json(res.to_dict()))
    assert d["placement"]["mode"] == "serial" and d["placement"]["points"] == 3
    assert any(line.startswith("  ran: serial") for line in str(res).splitlines())


@pytest.mark.dask
def test_serial_threads_and_processes_give_the_same_chart(ex41_system):
    import xarray as xr
    rs, ps = np.linspace(0.05, 0.3, 8), [0.3, 0.395]
    runs = {m: chart_study(ex41_system, rs, "A1[0,0]", ps, judge="both",
                           study=StudyOptions(mode=m, chunks=(4, 1),
                                              connect_options={"threads": 2}
                                              if m != "serial" else None))
            for m in ("serial", "threads", "processes")}
    for m, run in runs.items():
        assert run.placement.mode == m
        xr.testing.assert_identical(run.dataset, runs["serial"].dataset)
    assert runs["processes"].placement.workers == 2


@pytest.mark.dask
def test_auto_starts_the_worker_processes_it_chose(ex41_system, monkeypatch):
    import xarray as xr
    monkeypatch.setattr(pl, "free_cores", lambda: 2)
    monkeypatch.setattr(pl, "PROCESS_STARTUP_S", 0.0)  # any job of 2 chunks pays now
    monkeypatch.setattr(pl, "MIN_GAIN", 1.0)
    rs = np.linspace(0.05, 0.3, 8)
    auto = chart_study(ex41_system, rs, "A1[0,0]", [0.395], study=StudyOptions(chunks=(4, 1)))
    assert auto.placement.mode == "processes" and auto.placement.workers == 2
    assert auto.placement.reason.startswith("auto: ") and "2 worker processes" in \
        auto.placement.reason
    serial = chart_study(ex41_system, rs, "A1[0,0]", [0.395],
                         study=StudyOptions(mode="serial", chunks=(4, 1)))
    xr.testing.assert_identical(auto.dataset, serial.dataset)
