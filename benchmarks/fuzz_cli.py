"""Fuzz the command line by hand: N generated (system file, argv) cases, a table of outcomes.

    python benchmarks/fuzz_cli.py --cases 2000 [--seed 1]

The generator is tests/cli_fuzz.py (the same one the CI test runs with 40 cases): system
files from ordinary to hostile (extreme magnitudes, nan/inf tokens, ragged and wrong
shapes, 0x0 and 40x40 systems, deep nesting, long and nested expressions, unknown
tables) and command lines for stability, roots, sweep, dissipativity, synthesize and
simulate (delays from 1e-3 to 1e12 and invalid ones, huge --count/--grid/--until, tiny
--tol, non-SDP solvers, missing plot folders, malformed gains).  Prints exit codes, the
problems found (traceback = exit 1, hang, multi-line stderr, stable from an incomplete
judge), the slowest cases and which documented limits fired how often.
"""

from __future__ import annotations

import argparse
import collections
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from hypothesis import HealthCheck, Phase, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from cli_fuzz import LIMIT_RE, command_line, judge_case, run_case, system_file  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="krasovskii-fuzz-"))
    codes = collections.Counter()
    limits = collections.Counter()
    errors = collections.Counter()
    problems, times = [], []
    commands = collections.Counter()

    @settings(max_examples=args.cases, deadline=None, database=None,
              phases=[Phase.generate],
              suppress_health_check=list(HealthCheck))
    @given(data=st.data())
    def one(data):
        i = len(times)
        path = tmp / f"case{i}.toml"
        path.write_text(data.draw(system_file()))
        argv = data.draw(command_line(str(path), str(tmp)))
        code, out, err, secs = run_case(argv)
        times.append((secs, argv))
        codes[code] += 1
        commands[argv[0]] += 1
        for what in LIMIT_RE.findall(err):
            limits[what] += 1
        if code == 2 and not LIMIT_RE.search(err):
            errors[err.split(":")[2].strip()[:40] if err.count(":") >= 2 else err[:40]] += 1
        bad = judge_case(argv, code, out, err)
        if bad or secs > 30:
            problems.append((argv, bad or ["over 30 s"], err.strip()[:200], path.read_text()))
        if len(times) % 100 == 0:  # a running count, so that a cut-short run still tells
            print(f"... {len(times)} cases: exits {dict(codes)}, problems {len(problems)}, "
                  f"slowest {max(s for s, _ in times):.1f} s", flush=True)

    t0 = time.perf_counter()
    import random
    random.seed(args.seed)
    one()
    wall = time.perf_counter() - t0
    print(f"{len(times)} cases in {wall:.0f} s (generator: tests/cli_fuzz.py, seed {args.seed})")
    print("\n| exit code | cases |\n|---|---|")
    for c, k in sorted(codes.items(), key=lambda kv: str(kv[0])):
        print(f"| {c} | {k} |")
    print("\n| command | cases |\n|---|---|")
    for c, k in commands.most_common():
        print(f"| {c} | {k} |")
    print("\n| limit that fired | times |\n|---|---|")
    for c, k in limits.most_common():
        print(f"| {c} | {k} |")
    print("\n| other input errors (first words) | times |\n|---|---|")
    for c, k in errors.most_common(25):
        print(f"| {c} | {k} |")
    times.sort(key=lambda t: -t[0])
    print("\nslowest cases:")
    for secs, argv in times[:5]:
        print(f"  {secs:6.2f} s  {' '.join(argv)}")
    print(f"\nproblems: {len(problems)}")
    for argv, bad, err, text in problems[:20]:
        print(f"  {' '.join(argv)}: {bad}\n    stderr: {err}\n    file: {text[:300]!r}")


if __name__ == "__main__":
    main()
