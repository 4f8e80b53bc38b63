"""Benchmark (issue 20): the SDP solves, wall time and gamma of the tuned degree searches,
before and after the warm-started search, side by side (run by hand).

    python benchmarks/synthesis_search.py [--before COMMIT] [--only 4.2.1|4.2.2]

"before" runs the same CLI command from ``COMMIT`` (default: the commit before the warm
start, 7525777), checked out with ``git worktree add --detach`` in a temporary folder
outside the main tree (removed at the end unless ``--keep``); "after" runs this tree.
Each run is a fresh interpreter, one after the other.  The solves are counted one layer
below the library's own counter (the direct Clarabel engine's ``solve``, which both
versions have), so the two columns are counted alike; "after" also checks that this count
equals the JSON's ``solver_calls``.  BLAS is single-threaded (as the synthesis itself).

Measured on the 2-core development machine (load average 1.5, shared with other jobs;
the solves and gamma do not depend on the load, the wall times do):

    case           solves         ratio    wall s         ratio        gamma
                   before  after           before  after              before      after
    4.2.1             195     45   0.23       7.7    1.8   0.23     0.267881    0.26782
    4.2.2             347     47   0.14      73.3    6.2   0.09    0.3407323  0.3405037
    delayed_input     231     51   0.22       4.0    1.1   0.28     14.61214   14.59611
    two_delays        160     57   0.36      22.3    6.5   0.29    0.1009398   0.100788
    two_segments      264     63   0.24       5.2    2.0   0.39    0.1004569  0.1003892

(4.2.2 is robust: ``--robust``.)  After, 4.2.2's phases: tuning 3.5 s, analysis 2.2 s,
setup 0.3 s, judges 0.1 s, floors 0.01 s (before, the floor was computed 6 times, ~1 s
each under the profiler).  ``--paper`` runs the first two rows only.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BEFORE = "7525777"

CASES = {
    "4.2.1": ["synthesize", "example_4_2_1", "--delay", "1", "--tune", "--degree", "auto",
              "--json"],
    "4.2.2": ["synthesize", "example_4_2_2", "--delay", "1", "--robust", "--tune",
              "--degree", "auto", "--json"],
    # several delays (MultiDesigner), at the files' delays
    "delayed_input": ["synthesize", "delayed_input_plant", "--tune", "--degree", "auto",
                      "--json"],
    "two_delays": ["synthesize", "two_delays", "--tune", "--degree", "auto", "--json"],
    "two_segments": ["synthesize", "two_segments", "--tune", "--degree", "auto", "--json"],
}

#: the driver run in each interpreter: count the engine's solves, run the CLI, print one
#: JSON line {"engine_calls", "wall_s", "out"}
DRIVER = r"""
import io, json, sys, time, contextlib
from krasovskii._lmi.solve import clarabel_direct
calls = [0]
orig = clarabel_direct.DirectClarabel.solve
def counting(self, *a, **k):
    calls[0] += 1
    return orig(self, *a, **k)
clarabel_direct.DirectClarabel.solve = counting
from krasovskii._interface.cli import main
buf = io.StringIO()
t0 = time.perf_counter()
with contextlib.redirect_stdout(buf):
    code = main(sys.argv[1:])
wall = time.perf_counter() - t0
print(json.dumps({"code": code, "engine_calls": calls[0], "wall_s": wall,
                  "out": json.loads(buf.getvalue())}))
"""


def run(src: Path, args):
    env = dict(os.environ, PYTHONPATH=str(src))
    for v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(v, "1")
    p = subprocess.run([sys.executable, "-c", DRIVER, *args], capture_output=True, text=True,
                       env=env, cwd=tempfile.gettempdir(), check=True)
    got = json.loads(p.stdout.strip().splitlines()[-1])
    out = got["out"]
    if "solver_calls" in out and out["solver_calls"] != got["engine_calls"]:
        raise SystemExit(f"solver_calls {out['solver_calls']} != engine calls "
                         f"{got['engine_calls']}")
    return {"solves": got["engine_calls"], "wall": got["wall_s"], "gamma": out["gamma"],
            "certified": out["certified"], "degrees": out["degrees_tried"],
            "phases": out.get("phase_times_s")}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", default=BEFORE, help="the commit to compare with")
    ap.add_argument("--only", choices=sorted(CASES), default=None)
    ap.add_argument("--paper", action="store_true", help="Examples 4.2.1 and 4.2.2 only")
    ap.add_argument("--keep", action="store_true", help="keep the worktree")
    a = ap.parse_args()
    tree = Path(tempfile.mkdtemp(prefix="krasovskii_before_")) / "tree"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree),
                    a.before], check=True, capture_output=True)
    rows = []
    try:
        for name, args in CASES.items():
            if (a.only and name != a.only) or (a.paper and not name.startswith("4.")):
                continue
            before = run(tree / "src", args)
            after = run(ROOT / "src", args)
            rows.append((name, before, after))
            print(f"{name}: before {before}\n       after  {after}", file=sys.stderr)
    finally:
        if not a.keep:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                            str(tree)], check=False, capture_output=True)
    head = (f"{'case':13} {'solves':>7} {'':>6} {'ratio':>6}   {'wall s':>7} {'':>6} "
            f"{'ratio':>6}   {'gamma':>10} {'':>10}")
    print(head)
    print(f"{'':13} {'before':>7} {'after':>6} {'':>6}   {'before':>7} {'after':>6} {'':>6}   "
          f"{'before':>10} {'after':>10}")
    for name, b, f in rows:
        print(f"{name:13} {b['solves']:7d} {f['solves']:6d} {f['solves'] / b['solves']:6.2f}   "
              f"{b['wall']:7.1f} {f['wall']:6.1f} {f['wall'] / b['wall']:6.2f}   "
              f"{b['gamma']:10.7g} {f['gamma']:10.7g}")
    for name, b, f in rows:
        if f["phases"]:
            print(f"{name} after, phases (s): " + ", ".join(
                f"{k} {v:.2f}" for k, v in f["phases"].items()))


if __name__ == "__main__":
    main()
