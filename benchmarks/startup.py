"""Benchmark: the start-up cost of a small command, against the bare numeric imports.

Runs each command ``--repeat`` times as a fresh process, alternating them so that load on
the machine hits both alike, and prints the mean, median and best wall time of each and
the difference to the baseline ``python -c "import numpy, scipy.linalg"`` (issue 9: the
stability command may cost at most 0.35 s more).

    PYTHONPATH=src python benchmarks/startup.py [--repeat 10]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

BASELINE = [sys.executable, "-c", "import numpy, scipy.linalg"]
COMMANDS = {
    "stability --json": [sys.executable, "-m", "krasovskii", "stability", "example_4_1",
                         "--delay", "0.13", "--json"],
    "roots --json": [sys.executable, "-m", "krasovskii", "roots", "example_4_1",
                     "--delay", "0.3", "--json"],
    "--help": [sys.executable, "-m", "krasovskii", "--help"],
}


def _once(cmd) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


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
    base = statistics.median(times["baseline (import numpy, scipy.linalg)"])
    w = max(map(len, cmds))
    print(f"{'command':<{w}}  {'mean':>7}  {'median':>7}  {'best':>7}  {'median - baseline':>18}")
    for k, t in times.items():
        print(f"{k:<{w}}  {statistics.mean(t):7.3f}  {statistics.median(t):7.3f}  {min(t):7.3f}"
              f"  {statistics.median(t) - base:+18.3f}")


if __name__ == "__main__":
    main()
