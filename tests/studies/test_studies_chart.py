"""Stability charts on Dask: specs, the Example 4.1 column, judges, the store and resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import krasovskii as kr
import xarray as xr

from krasovskii import limits, paper
from krasovskii._errors import ValidationError
from krasovskii._interface.cli import main
from krasovskii._interface.files import example_path
from krasovskii._judges.spectrum import spectral_abscissa
from krasovskii._studies import chart_study, stability_chart
from krasovskii._studies.chart import degree_available
from krasovskii._studies.options import StudyOptions
from krasovskii._studies.spec import parse_delays, parse_entry, parse_grid, parse_param

pytestmark = pytest.mark.dask

EX41 = str(example_path("example_4_1"))
EX421 = str(example_path("example_4_2_1"))
SRC = str(Path(__file__).resolve().parents[2] / "src")


# ------------------------------------------------------------------ specs
def test_grid_and_param_specs():
    assert np.array_equal(parse_grid("0.01:2.6:400", "--delay"), np.linspace(0.01, 2.6, 400))
    entry, vals = parse_param("A1[0,0]=0.195:0.595:101")
    assert entry.name == "A1[0,0]" and vals.size == 101 and vals[50] == pytest.approx(0.395)
    assert parse_entry(" K[ 0 ][1] ").name == "K[0,1]"
    assert parse_grid("0.5:0.5:1", "x").tolist() == [0.5]


@pytest.mark.parametrize("text, match", [
    ("A1[0,0]", "expected NAME\\[i,j\\]=LO:HI:M"),
    ("A1(0,0)=0:1:3", "expected an entry NAME\\[i,j\\]"),
    ("Q1[0,0]=0:1:3", "unknown matrix 'Q1'"),
    ("A1[0,0]=0:1", "expected LO:HI:M"),
    ("A1[0,0]=a:1:3", "expected numbers LO and HI"),
    ("A1[0,0]=0:1:2.5", "expected an integer count M"),
    ("A1[0,0]=1:0:3", "expected HI > LO"),
    ("A1[0,0]=0:1:0", "expected a count M >= 1"),
    ("A1[0,0]=0:inf:3", "expected finite LO and HI"),
])
def test_malformed_param_specs_name_the_flag(text, match):
    with pytest.raises(ValidationError, match="^--param") as exc:
        parse_param(text)
    assert exc.match(match)
    assert "\n" not in str(exc.value)


def test_delay_grid_must_be_positive_and_within_the_delay_limit():
    with pytest.raises(ValidationError, match="--delay: expected LO > 0"):
        parse_delays("0:1:3")
    with pytest.raises(ValidationError, match="--delay: .* exceeds the limit"):
        parse_delays("1:1e5:3")


def test_entries_outside_the_matrix_are_refused(ex41_system, ex421_system):
    with pytest.raises(ValidationError, match=r"A1\[1,0\] is outside A1, whose shape is 1x1"):
        stability_chart(ex41_system, [0.1], "A1[1,0]", [0.3], study=StudyOptions(client="serial"))
    with pytest.raises(ValidationError, match=r"K\[0,0\] needs a control input"):
        stability_chart(ex41_system, [0.1], "K[0,0]", [0.3], study=StudyOptions(client="serial"))
    with pytest.raises(ValidationError, match=r"K\[1,0\] is outside K, whose shape is 1x2"):
        stability_chart(ex421_system, [0.1], "K[1,0]", [0.3], study=StudyOptions(client="serial"))


# ------------------------------------------------------------------ the charts
def test_example_4_1_column_changes_sign_at_the_ten_exact_ends(ex41_system, dask_client):
    # the column A1 = 0.395 of the chart (r: 0.01:2.6:400): the abscissa changes
    # sign exactly ten times, each time within one r step of an exact window end
    rs = np.linspace(0.01, 2.6, 400)
    ds = stability_chart(ex41_system, rs, "A1[0,0]", [0.195, 0.395],
                         study=StudyOptions(client=dask_client))
    assert ds["abscissa"].dims == ("r", "A1[0,0]")
    a = ds["abscissa"].sel({"A1[0,0]": 0.395}).values
    assert np.all(np.isfinite(a))
    k = np.flatnonzero(np.sign(a[1:]) != np.sign(a[:-1]))
    ends = sorted(e for iv in paper.exact_intervals_4_1(5) for e in iv)
    assert len(k) == 10
    for i, e in zip(k, ends):
        assert rs[i] <= e <= rs[i + 1]
    # the reference roots of PAPER-NOTES at two delays, through the chart's own grid
    ds2 = stability_chart(ex41_system, [0.13, 0.3], "A1[0,0]", [0.395],
                          study=StudyOptions(client="serial"))
    assert ds2["abscissa"].values[:, 0] == pytest.approx(
        [paper.EXAMPLE_4_1["abscissa"][0.13], paper.EXAMPLE_4_1["abscissa"][0.3]], abs=1e-7)


def test_on_the_cluster_equals_serial_and_lmi_certificates_imply_stability(ex41_system,
                                                                          dask_client):
    rs = np.linspace(0.05, 0.75, 36)
    ps = np.linspace(0.2, 0.45, 6)
    kw = dict(judge="both")
    on_cluster = stability_chart(ex41_system, rs, "A1[0,0]", ps, **kw,
                                 study=StudyOptions(client=dask_client, chunks=(6, 1)))
    serial = stability_chart(ex41_system, rs, "A1[0,0]", ps, **kw,
                             study=StudyOptions(client="serial", chunks=(6, 1)))
    xr.testing.assert_identical(on_cluster, serial)
    a, cert = serial["abscissa"].values, serial["certified"].values
    assert cert.any() and np.all(a[cert] < 0)          # LMI feasible => stable
    assert np.array_equal(serial["degree"].values >= 0, cert)
    # the LMIs are essentially exact on Example 4.1 (PAPER-NOTES): certified wherever the
    # abscissa is clearly negative
    assert np.all(cert[a < -1e-3])


def test_a_gain_entry_is_the_closed_loop(ex421_system):
    K = np.array(paper.EXAMPLE_4_2_1["K_paper"])
    vals = [-8.0, K[0, 1], -4.0]
    ds = stability_chart(ex421_system, [1.0], "K[0,1]", vals, gain=K,
                         study=StudyOptions(client="serial"))
    for v, a in zip(vals, ds["abscissa"].values[0]):
        Kv = K.copy()
        Kv[0, 1] = v
        assert a == spectral_abscissa(ex421_system.closed_loop(Kv), 1.0)
    assert ds["abscissa"].values[0, 1] == pytest.approx(
        paper.EXAMPLE_4_2_1["closed_loop_abscissa_paper"], abs=1e-4)


def test_degree_is_passed_through_only_when_the_lmi_layer_has_it(ex41_system):
    if degree_available():
        # the classic benchmark (stable for r < 6.1725814): degree 0 certifies up to 4.472,
        # 1 up to 6.0593, 2 up to 6.1689 (the hierarchy measured independently, issue 8)
        from krasovskii._interface.files import read_system_file
        gkc = read_system_file(example_path("classic_gkc")).system
        ds = stability_chart(gkc, [4.4, 5.0, 6.1, 6.2], "A1[1,1]", [-0.9], judge="both",
                             degree=kr.DegreePolicy("auto", max_degree=3),
                             study=StudyOptions(client="serial"))
        assert ds["degree"].values[:, 0].tolist() == [0, 1, 2, -1]
        assert ds["certified"].values[:, 0].tolist() == [True, True, True, False]
        assert ds["abscissa"].values[3, 0] > 0
        # degree=N means exactly N, as in every task (not "up to N"): the cells degree 1
        # certifies are reported at 1, and 6.1 (degree 2 needed) is not certified
        ds1 = stability_chart(gkc, [4.4, 5.0, 6.1], "A1[1,1]", [-0.9], judge="lmi",
                              degree=1, study=StudyOptions(client="serial"))
        assert ds1["degree"].values[:, 0].tolist() == [1, 1, -1]
        assert ds1["certified"].values[:, 0].tolist() == [True, True, False]
    else:
        with pytest.raises(ValidationError, match="degree > 0 is not available"):
            stability_chart(ex41_system, [0.13], "A1[0,0]", [0.395], judge="lmi", degree=1,
                            study=StudyOptions(client="serial"))
    with pytest.raises(ValidationError, match="a degree applies to the LMI judge"):
        stability_chart(ex41_system, [0.13], "A1[0,0]", [0.395], degree=1,
                        study=StudyOptions(client="serial"))


def test_the_grid_limit_is_soft(ex41_system, monkeypatch):
    monkeypatch.setitem(limits.LIMITS, "chart_points",
                        limits.Limit("chart_points", 4, "grid points", soft=True))
    with pytest.raises(limits.LimitError, match="3 x 2 = 6 exceeds the limit 4.*--force"):
        stability_chart(ex41_system, [0.1, 0.2, 0.3], "A1[0,0]", [0.3, 0.4],
                        study=StudyOptions(client="serial"))
    with limits.lifted():
        ds = stability_chart(ex41_system, [0.1, 0.2, 0.3], "A1[0,0]", [0.3, 0.4],
                             study=StudyOptions(client="serial"))
    assert ds["abscissa"].shape == (3, 2)


# ------------------------------------------------------------------ the store
def test_store_resume_refusal_and_no_code_on_reading(ex41_system, tmp_path):
    path = tmp_path / "c.zarr"
    rs, ps = np.linspace(0.05, 0.3, 8), [0.3, 0.395]
    first = chart_study(ex41_system, rs, "A1[0,0]", ps,
                        study=StudyOptions(store=path, chunks=(4, 1), client="serial"))
    assert (first.chunks_computed, first.chunks_reused) == (4, 0)
    again = chart_study(ex41_system, rs, "A1[0,0]", ps,
                        study=StudyOptions(store=path, chunks=(4, 1), client="serial"))
    assert (again.chunks_computed, again.chunks_reused) == (0, 4)
    xr.testing.assert_identical(first.dataset, again.dataset)
    opened = xr.open_zarr(path)  # what a user reads: the variables and coordinates
    assert set(opened.data_vars) == {"abscissa", "certified", "degree"}
    assert np.array_equal(opened["abscissa"].values, first.dataset["abscissa"].values)
    with pytest.raises(ValidationError, match="holds a different stability chart"):
        chart_study(ex41_system, rs, "A1[0,0]", [0.3, 0.4],
                    study=StudyOptions(store=path, chunks=(4, 1), client="serial"))
    other = tmp_path / "not_a_store.zarr"
    other.mkdir()
    (other / "notes.txt").write_text("mine")  # an empty folder would be used; this one not
    with pytest.raises(ValidationError, match="is not a krasovskii study store"):
        chart_study(ex41_system, rs, "A1[0,0]", ps,
                    study=StudyOptions(store=other, client="serial"))
    # a codec outside the list (here: a pickle filter) is refused before any chunk is read
    meta = path / "abscissa" / "zarr.json"
    doc = json.loads(meta.read_text())
    doc["codecs"].insert(0, {"name": "numcodecs.pickle", "configuration": {}})
    meta.write_text(json.dumps(doc))
    with pytest.raises(ValidationError, match="codecs .*numcodecs.pickle.* refusing to read"):
        chart_study(ex41_system, rs, "A1[0,0]", ps,
                    study=StudyOptions(store=path, chunks=(4, 1), client="serial"))


def _cli(*args):
    env = {**os.environ, "PYTHONPATH": SRC}
    return subprocess.Popen([sys.executable, "-m", "krasovskii", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _done_count(store):
    d = Path(store) / "_progress" / "done"
    # chunk files are named by their index; a write in flight is a temporary file beside
    return sum(1 for p in d.rglob("*") if p.is_file() and p.name.isdigit())


def test_a_killed_run_resumes_to_the_identical_dataset(ex41_system, tmp_path, dask_client):
    store = tmp_path / "kill.zarr"
    args = ["chart", EX41, "--delay", "0.01:1.3:60", "--param", "A1[0,0]=0.2:0.6:20",
            "--chunks", "60,1", "--out", str(store), "--json"]
    proc = _cli(*args, "--threads", "1")  # one thread: slow enough to be caught half way
    t0 = time.monotonic()
    while not (store.exists() and _done_count(store) >= 3):
        assert proc.poll() is None, f"finished before it could be killed: {proc.stderr.read()}"
        assert time.monotonic() - t0 < 120
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    killed_at = _done_count(store)
    assert 3 <= killed_at < 20
    second = _cli(*args)
    out, err = second.communicate(timeout=300)
    assert second.returncode == 0, err
    summary = json.loads(out)
    assert summary["chunks_reused"] == killed_at
    assert summary["chunks_computed"] == 20 - killed_at
    assert summary["points"] == 1200
    fresh = stability_chart(ex41_system, np.linspace(0.01, 1.3, 60), "A1[0,0]",
                            np.linspace(0.2, 0.6, 20),
                                study=StudyOptions(chunks=(60, 1), client=dask_client))
    xr.testing.assert_identical(xr.open_zarr(store).load(), fresh)


# ------------------------------------------------------------------ the command line
@pytest.mark.plot
def test_chart_command_json_and_plot(tmp_path, capsys):
    out, png = tmp_path / "c.zarr", tmp_path / "c.png"
    code = main(["chart", EX41, "--delay", "0.05:0.3:12", "--param", "A1[0,0]=0.3:0.45:4",
                 "--judge", "both", "--out", str(out), "--plot", str(png), "--json"])
    assert code == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("store", "points", "chunks_computed", "chunks_reused", "wall_time_s"):
        assert key in d
    assert d["points"] == 48 and d["store"] == str(out) and d["chunks_reused"] == 0
    assert png.stat().st_size > 10_000
    assert d["certified_points"] > 0
    assert main(["chart", EX41, "--delay", "0.05:0.3:12", "--param", "A1[0,0]=0.3:0.45:4",
                 "--judge", "both", "--out", str(out), "--json"]) == 0
    d2 = json.loads(capsys.readouterr().out)
    assert d2["chunks_computed"] == 0 and d2["chunks_reused"] == d["chunks_computed"]


@pytest.mark.parametrize("extra, match", [
    (["--param", "A1[0,0]=0.1:0.2"], r"--param A1\[0,0\]: expected LO:HI:M"),
    (["--param", "A1[3,0]=0.1:0.2:3"], r"--param: A1\[3,0\] is outside A1"),
    (["--param", "A1[0,0]=0.1:0.2:2000000", "--delay", "0.1:1:2"],
     "--delay x --param: 2 x 2000000 = 4000000 exceeds the limit 1000000.*--force"),
    (["--scheduler", "tcp://127.0.0.1:PORT"], "--scheduler: cannot reach the scheduler at "
                                              "tcp://127.0.0.1:PORT within 1 s"),
    (["--scheduler", "tcp://10.1.2.3:8786"], "--scheduler: tcp://10.1.2.3:8786 is not "
                                             "encrypted"),
    (["--scheduler", "tls://10.1.2.3:8786"], "needs TLS credentials"),
    (["--scheduler", "http://x:1"], "expected the scheme tls://"),
    (["--gain", "[[1, 2]]"], "--gain: the system has no control input"),
])
def test_chart_bad_input_is_one_line_exit_2(extra, match, tmp_path, capsys):
    args = ["chart", EX41, "--delay", "0.1:0.2:3", "--param", "A1[0,0]=0.3:0.4:2",
            "--out", str(tmp_path / "x.zarr"), "--connect-timeout", "1"]
    # later flags win in argparse, so the extra ones replace the defaults above
    if any("PORT" in x for x in extra):  # a port nothing listens on
        import socket
        with socket.socket() as sock:
            sock.bind(("127.0.0.1", 0))
            port = str(sock.getsockname()[1])
        extra = [x.replace("PORT", port) for x in extra]
        match = match.replace("PORT", port)
    assert main(args + extra) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("krasovskii: error: ")
    assert __import__("re").search(match, err), err
    assert not (tmp_path / "x.zarr").exists()  # refused before a store (or folder) is made


def test_the_lmi_program_compiles_once_per_chunk_and_value(ex41_system, monkeypatch):
    import krasovskii._tasks.stability as stab
    made = []
    original = stab.StabilityTest.__init__

    def counting(self, *args, **kwargs):
        made.append(1)
        original(self, *args, **kwargs)
    monkeypatch.setattr(stab.StabilityTest, "__init__", counting)
    run = chart_study(ex41_system, np.linspace(0.1, 0.16, 8), "A1[0,0]", [0.3, 0.395],
                      judge="lmi", study=StudyOptions(chunks=(4, 2), client="serial"))
    assert run.dataset["certified"].values.sum() > 0
    # two chunks x two parameter values, for 16 points, plus the one up-front check of the
    # program (its size limits) before any chunk is scheduled
    assert len(made) == 2 * 2 + 1
    assert np.all(np.isnan(run.dataset["abscissa"].values))  # the roots were not asked for
    assert run.to_dict()["stable_points"] is None
