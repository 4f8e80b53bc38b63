"""Benchmark: the start-up cost of a small command, against the bare numeric imports.

Runs each command ``--repeat`` times as a fresh process, alternating them so that load on
the machine hits both alike, and prints the mean, median and best wall time of each and
the difference to the baseline ``python -c "import numpy, scipy.linalg"`` (issue 9: the
stability command may cost at most 0.35 s more).

    PYTHONPATH=src python benchmarks/startup.py [--repeat 10]

(``PYTHONPATH=<another tree>/src`` measures another tree, e.g. before a change.)
"""

from __future__ import annotations

import argparse
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

def _example(name):
    """The bundled file's path (a path, so that older trees without names run too)."""
    import importlib.util
    spec = importlib.util.find_spec("krasovskii")
    return str(Path(spec.submodule_search_locations[0]) / "examples" / f"{name}.toml")


BASELINE = [sys.executable, "-c", "import numpy, scipy.linalg"]
COMMANDS = {
    "stability example_4_1 --json": [sys.executable, "-m", "krasovskii", "stability",
                                     _example("example_4_1"), "--delay", "0.13", "--json"],
    "roots example_4_1 --json": [sys.executable, "-m", "krasovskii", "roots",
                                 _example("example_4_1"), "--delay", "0.3", "--json"],
    "--help": [sys.executable, "-m", "krasovskii", "--help"],
}


def _once(cmd):
    """(wall, cpu) seconds of one run; cpu = user + sys of the child (less sensitive to
    other load on the machine than the wall time)."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=10, help="runs of each command (default: 10)")
    args = ap.parse_args(argv)
    cmds = {"baseline (import numpy, scipy.linalg)": BASELINE, **COMMANDS}
    times = {k: [] for k in cmds}
    for k, c in cmds.items():  # warm the file cache
        _once(c)
    for _ in range(args.repeat):
        for k, c in cmds.items():
            times[k].append(_once(c))
    key = "baseline (import numpy, scipy.linalg)"
    base = statistics.median(t for t, _ in times[key])
    base_best = min(t for t, _ in times[key])
    base_cpu = statistics.median(c for _, c in times[key])
    w = max(map(len, cmds))
    print(f"wall and cpu (user + sys) seconds, {args.repeat} runs each")
    print(f"{'command':<{w}}  {'mean':>6}  {'median':>6}  {'best':>6}  {'median-base':>11}  "
          f"{'best-base':>9}  {'cpu med':>7}  {'cpu-base':>8}")
    for k, tc in times.items():
        t = [x for x, _ in tc]
        c = [y for _, y in tc]
        print(f"{k:<{w}}  {statistics.mean(t):6.3f}  {statistics.median(t):6.3f}  {min(t):6.3f}"
              f"  {statistics.median(t) - base:+11.3f}  {min(t) - base_best:+9.3f}"
              f"  {statistics.median(c):7.3f}  {statistics.median(c) - base_cpu:+8.3f}")


if __name__ == "__main__":
    main()
