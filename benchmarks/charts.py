"""Benchmark: a 10^4-point spectral stability chart, serial vs Dask vs a process pool.

    python benchmarks/charts.py [--repeat 3]
    python benchmarks/charts.py --placement [--repeat 1]   # where a study runs (below)

Example 4.1, r in 0.01:2.6:200 x A1[0,0] in 0.195:0.595:50 (10^4 points), the spectral
judge, chunks of 400 points (one column of r, two parameter values).  Each row is the median
of ``--repeat`` runs measured in this process, one after another:

* serial: ``client="serial"`` (the chunks in this thread);
* LocalCluster, 2 workers x 1 thread, in-process (``inproc``, the embedded default's
  transport) and in 2 worker processes (TCP on 127.0.0.1); cluster start-up is its own row;
* process pool: ``concurrent.futures.ProcessPoolExecutor(2)`` mapping the same chunk
  function over the same chunks (start-up included: a pool per run), and the per-point
  process pool of ``sweep --jobs`` (each point pickles the judge) on the same 10^4 points.

``--placement``: the default placement (``krasovskii._studies.placement``) against every
mode, for 10^2 points (10 x 10) and 10^4 points (200 x 50) of the same chart with its
default chunks (400 points a chunk).  Each run is a fresh Python process timing
``chart_study`` alone (as the command line does: ``import distributed``, cluster start-up
and shutdown, the workers' imports included): serial, threads (the in-process cluster,
one thread per core), processes (one worker process per core) and auto (the default; the
mode it chose is printed).  Ratios are serial time / mode time (> 1: faster than serial).

Then the cost model of a chart on a cluster: per-point cost t_p (serial), per-chunk overhead
t_c (the slope of the time against the number of chunks, on one worker thread, store writes
included), and the expected time of 10^6 points on 100 workers.
"""

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import shutil  # noqa: E402
import statistics  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402

import numpy as np  # noqa: E402

from krasovskii import SpectralJudge, example_path, read_system_file  # noqa: E402
from krasovskii._studies.chart import ChartTask, chart_chunk, chart_study  # noqa: E402
from krasovskii._studies.cluster import embedded_cluster  # noqa: E402
from krasovskii._studies.options import StudyOptions  # noqa: E402
from krasovskii._studies.spec import parse_entry  # noqa: E402
from krasovskii._studies.store import Layout  # noqa: E402

RS = np.linspace(0.01, 2.6, 200)
PS = np.linspace(0.195, 0.595, 50)
CHUNKS = (200, 2)


def timed(f, repeat):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def tasks(system, chunks):
    entry = parse_entry("A1[0,0]")
    lay = Layout((RS.size, PS.size), chunks)
    return [ChartTask(k, system, entry, None, RS[lay.region(k)[0]], PS[lay.region(k)[1]],
                      "spectral", 0, "CLARABEL", False) for k in range(lay.count)]


def _point(args):
    judge, r = args
    return judge(r)


def per_point_pool(system):
    entry = parse_entry("A1[0,0]")
    jobs = [(SpectralJudge(entry.system_at(system, p)), r) for p in PS for r in RS]
    with ProcessPoolExecutor(2) as ex:
        list(ex.map(_point, jobs))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=None,
                    help="runs per row, median (default: 3; 1 with --placement)")
    ap.add_argument("--placement", action="store_true",
                    help="time every placement mode and the default's choice")
    ap.add_argument("--placement-run", nargs=2, metavar=("MODE", "POINTS"),
                    help=argparse.SUPPRESS)  # one run, in the fresh process it needs
    args = ap.parse_args()
    if args.placement_run:
        return placement_run(args.placement_run[0], int(args.placement_run[1]))
    if args.placement:
        return placement_table(args.repeat or 1)
    n = args.repeat or 3
    from distributed import Client
    system = read_system_file(example_path("example_4_1")).system
    points = RS.size * PS.size
    rows = []

    def chart(client, chunks=CHUNKS, store=None):
        return chart_study(system, RS, "A1[0,0]", PS,
                           study=StudyOptions(client=client, chunks=chunks, store=store))

    chart("serial")  # warm the caches of this process
    t_serial = timed(lambda: chart("serial"), n)
    rows.append(("serial (this thread)", t_serial))

    t0 = time.perf_counter()
    cl = embedded_cluster(workers=2, threads=1)
    c = Client(cl, set_as_default=False)
    t_start = time.perf_counter() - t0
    rows.append(("  LocalCluster start-up, 2 in-process workers (once)", t_start))
    rows.append(("LocalCluster, 2 workers x 1 thread, in-process",
                 timed(lambda: chart(c), n)))
    c.close()
    cl.close()

    t0 = time.perf_counter()
    cl = embedded_cluster(workers=2, threads=1, processes=True)
    c = Client(cl, set_as_default=False)
    rows.append(("  LocalCluster start-up, 2 worker processes (once)", time.perf_counter() - t0))
    chart(c)  # the workers import and warm up
    rows.append(("LocalCluster, 2 worker processes x 1 thread", timed(lambda: chart(c), n)))
    c.close()
    cl.close()

    ts = tasks(system, CHUNKS)

    def pool():
        with ProcessPoolExecutor(2) as ex:
            list(ex.map(chart_chunk, ts))
    rows.append(("process pool (2), same chunks (a new pool per run)", timed(pool, n)))
    rows.append(("process pool (2), per point (sweep --jobs style)",
                 timed(lambda: per_point_pool(system), n)))

    # ---- cost model: time against the number of chunks on one worker thread
    cl = embedded_cluster(workers=1, threads=1)
    c = Client(cl, set_as_default=False)
    tmp = tempfile.mkdtemp(prefix="krasovskii-bench-")
    model = []
    for chunks in ((200, 2), (20, 1)):
        def with_store(chunks=chunks):
            path = os.path.join(tmp, "b.zarr")
            shutil.rmtree(path, ignore_errors=True)
            chart(c, chunks=chunks, store=path)
        lay = Layout((RS.size, PS.size), chunks)
        model.append((lay.count, timed(with_store, n)))
    c.close()
    cl.close()
    shutil.rmtree(tmp, ignore_errors=True)
    (k1, t1), (k2, t2) = model
    t_chunk = max(0.0, (t2 - t1) / (k2 - k1))
    t_point = (t1 - k1 * t_chunk) / points

    print(f"\nExample 4.1 spectral chart, {RS.size} x {PS.size} = {points} points, "
          f"chunks {CHUNKS} ({len(ts)} chunks), median of {n}\n")
    w = max(len(r[0]) for r in rows)
    print(f"{'':{w}}   wall s   points/s   vs serial")
    for name, t in rows:
        extra = "" if "start-up" in name else f"{points / t:10.0f}   {t_serial / t:8.2f}x"
        print(f"{name:{w}}  {t:7.2f}  {extra}")
    print(f"\ncost model (1 worker thread, zarr store): {k1} chunks {t1:.2f} s, "
          f"{k2} chunks {t2:.2f} s")
    print(f"  per point t_p = {1e3 * t_point:.3f} ms, per chunk t_c = {1e3 * t_chunk:.2f} ms "
          "(scheduling, transfer, store write)")
    big, workers, per = 1_000_000, 100, 400
    nch = big // per
    compute = big * t_point / workers
    worst = compute + nch * t_chunk            # every chunk overhead serial at the client
    best = compute + nch * t_chunk / workers   # overheads spread over the workers
    print(f"  10^6 points on {workers} workers, {per} points per chunk ({nch} chunks): "
          f"compute {compute:.0f} s; with chunk overhead {best:.0f} s if it parallelises, "
          f"{worst:.0f} s if it is all serial at the client")
    print(f"  (serial in this process: {big * t_point / 3600:.2f} h)")


# ---------------------------------------------------------------------------- --placement
PLACEMENT_GRIDS = {100: (10, 10), 10_000: (200, 50)}
PLACEMENT_MODES = ("serial", "threads", "processes", "auto")


def placement_run(mode, points):
    """One chart in this (fresh) process: prints JSON {wall, mode, reason, free_cores}."""
    import json
    nr, npar = PLACEMENT_GRIDS[points]
    system = read_system_file(example_path("example_4_1")).system
    study = StudyOptions() if mode == "auto" else StudyOptions(mode=mode)
    t0 = time.perf_counter()
    run = chart_study(system, np.linspace(0.01, 2.6, nr), "A1[0,0]",
                      np.linspace(0.195, 0.595, npar), study=study)
    wall = time.perf_counter() - t0
    print(json.dumps({"wall": wall, "mode": run.placement.mode, "reason": run.placement.reason,
                      "free_cores": run.placement.free_cores, "load": os.getloadavg()[0]}))


def placement_table(repeat):
    import json
    import subprocess
    import sys
    runs = {key: [] for key in ((p, m) for p in PLACEMENT_GRIDS for m in PLACEMENT_MODES)}
    for k in range(repeat):  # rounds of every mode one after another: a drifting load
        for points in PLACEMENT_GRIDS:  # (other work on the machine) hits every mode alike
            for mode in PLACEMENT_MODES:
                out = subprocess.run([sys.executable, __file__, "--placement-run", mode,
                                      str(points)], capture_output=True, text=True, check=True)
                r = json.loads(out.stdout.strip().splitlines()[-1])
                runs[points, mode].append(r)
                print(f"  round {k + 1}: {points:>6} points  {mode:<9} {r['wall']:7.2f} s   "
                      f"ran {r['mode']} ({r['reason']}; 1-min load {r['load']:.2f})",
                      flush=True)
    results = {key: (statistics.median(r["wall"] for r in rs), rs) for key, rs in runs.items()}
    loads = [r["load"] for rs in runs.values() for r in rs]
    print(f"\n1-min load average during the runs: {min(loads):.2f} .. {max(loads):.2f} "
          f"(this machine: {len(os.sched_getaffinity(0))} cores)")
    print(f"\nExample 4.1 spectral chart, default chunks, fresh process per run, median of "
          f"{repeat}; wall s (serial / mode)\n")
    print("| points | serial | threads | processes | auto (chose) |")
    print("|---:|---:|---:|---:|---|")
    for points in PLACEMENT_GRIDS:
        ts = results[points, "serial"][0]
        cells = []
        for mode in PLACEMENT_MODES:
            t = results[points, mode][0]
            cell = f"{t:.2f} s" if mode == "serial" else f"{t:.2f} s ({ts / t:.2f}x)"
            if mode == "auto":
                chosen = sorted({r["mode"] for r in results[points, mode][1]})
                cell += f" {'/'.join(chosen)}"
            cells.append(cell)
        print(f"| {points} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
