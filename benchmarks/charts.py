"""Benchmark: a 10^4-point spectral stability chart, serial vs Dask vs a process pool.

    python benchmarks/charts.py [--repeat 3]

Example 4.1, r in 0.01:2.6:200 x A1[0,0] in 0.195:0.595:50 (10^4 points), the spectral
judge, chunks of 400 points (one column of r, two parameter values).  Each row is the median
of ``--repeat`` runs measured in this process, one after another:

* serial: ``client="serial"`` (the chunks in this thread);
* LocalCluster, 2 workers x 1 thread, in-process (``inproc``, the embedded default's
  transport) and in 2 worker processes (TCP on 127.0.0.1); cluster start-up is its own row;
* process pool: ``concurrent.futures.ProcessPoolExecutor(2)`` mapping the same chunk
  function over the same chunks (start-up included: a pool per run), and the per-point
  process pool of ``sweep --jobs`` (each point pickles the judge) on the same 10^4 points.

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
    ap.add_argument("--repeat", type=int, default=3)
    n = ap.parse_args().repeat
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


if __name__ == "__main__":
    main()
