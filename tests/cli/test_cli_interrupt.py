"""Ctrl-C ends a study quietly: exit 130, one line, no traceback, the workers gone (issue 19).

A terminal's Ctrl-C is a SIGINT to the whole foreground process group, the worker
processes of ``chart --processes`` included.  Here the command runs in a session of its
own and the signal goes to its group, as a terminal sends it: once early (the cluster is
starting or has just started) and once while the chunks run.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.dask


def _alive_in_group(pgid: int) -> list:
    """Processes of the group that are still running (a zombie has ended)."""
    alive = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        if int(fields[2]) == pgid and fields[0] != "Z":
            alive.append(int(d.name))
    return alive


@pytest.mark.skipif(not Path("/proc/self/stat").exists() or os.name != "posix",
                    reason="reads the process table from /proc")
@pytest.mark.parametrize("after", [2.5, 6.0])
def test_ctrl_c_during_chart_processes_is_one_line_and_exit_130(tmp_path, after):
    pytest.importorskip("distributed")
    cmd = [sys.executable, "-m", "krasovskii", "chart", "example_4_1",
           "--delay", "0.01:2.6:2000", "--param", "A1[0,0]=0.295:0.495:40",
           "--out", str(tmp_path / "c.zarr"), "--processes", "--no-progress"]
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env=env, cwd=tmp_path)
    try:
        time.sleep(after)
        assert proc.poll() is None, "the chart ended before it was interrupted"
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    assert proc.returncode == 130, err[-2000:]
    assert err == "krasovskii: interrupted\n", err[-3000:]
    assert out == ""
    deadline = time.monotonic() + 20
    while _alive_in_group(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = _alive_in_group(proc.pid)
    for pid in left:  # never leave a worker behind, even when the test fails
        os.kill(pid, signal.SIGKILL)
    assert not left, f"processes of the chart still running after it exited: {left}"
