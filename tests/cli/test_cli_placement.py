"""``chart`` / ``montecarlo`` say where they ran (issue 20): ``--serial``, the default's
choice in the JSON key ``placement`` and one text line, and ``--serial`` with a flag that
needs Dask as a one-line error."""

from __future__ import annotations

import json
import re

import pytest

from krasovskii._interface.cli import main

CHART = ["chart", "example_4_1", "--delay", "0.05:0.3:6", "--param", "A1[0,0]=0.3:0.395:2",
         "--no-progress"]
MC = ["montecarlo", "example_4_2_2", "--samples", "3", "--no-progress"]


def run(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("base", [CHART, MC], ids=["chart", "montecarlo"])
def test_serial_is_asked_for_and_reported(tmp_path, capsys, base):
    code, out, err = run(capsys, *base, "--out", tmp_path / "s.zarr", "--serial", "--json")
    assert code in (0, 1), err  # 1: a result with unknown points is still a result
    where = json.loads(out)["placement"]
    assert where["mode"] == "serial" and where["reason"] == "asked for: --serial"
    assert where["free_cores"] >= 1 and where["points"] == (12 if base is CHART else 3)
    code, out, err = run(capsys, *base, "--out", tmp_path / "t.zarr", "--serial")
    assert "  ran: serial, in this process (asked for: --serial)" in out.splitlines()


def test_the_default_reports_its_choice(tmp_path, capsys):
    code, out, err = run(capsys, *CHART, "--out", tmp_path / "a.zarr", "--json")
    where = json.loads(out)["placement"]
    # 12 points in one chunk: nothing to run in parallel, whatever the machine's load
    assert where["mode"] == "serial" and where["reason"].startswith("auto: ")
    assert "nothing to run in parallel" in where["reason"] or "1 free core" in where["reason"]


@pytest.mark.parametrize("flags, other", [
    (["--processes"], "--processes"), (["--threads", "2"], "--threads"),
    (["--scheduler", "tcp://127.0.0.1:1"], "--scheduler"), (["--dashboard"], "--dashboard")])
@pytest.mark.parametrize("base", [CHART, MC], ids=["chart", "montecarlo"])
def test_serial_with_a_dask_flag_is_one_line(tmp_path, capsys, base, flags, other):
    code, out, err = run(capsys, *base, "--out", tmp_path / "x.zarr", "--serial", *flags)
    assert code == 2 and out == ""
    assert err.startswith("krasovskii: error: --serial:") and err.count("\n") == 1, err
    assert re.search(f"cannot be combined with {other}$", err.strip()), err
    assert not (tmp_path / "x.zarr").exists()


def test_serial_is_in_the_help(capsys):
    code, out, err = run(capsys, "chart", "--help")
    assert code == 0
    assert "--serial" in out and "--processes" in out and "--threads" in out
