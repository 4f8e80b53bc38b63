"""Where a study runs by default: serial, or worker processes, by the size of the job.

A study whose ``StudyOptions`` ask for nothing in particular (``mode="auto"``, no client,
no scheduler, no ``threads``/``processes``) estimates its serial time -- points left to
compute x an estimated cost per point (:func:`cost_per_point`, from the judge and the
system's size) -- and counts the free cores (:func:`free_cores`: the cores this process
may use minus the 1-minute load average of the *other* processes, at least 1).  Then the
pure rule :func:`choose_mode`:

* **serial** when only 1 core is free, when there is at most one task (nothing runs in
  parallel), or when ``PROCESS_STARTUP_S`` + serial / (w x ``PROCESS_EFFICIENCY``) (w
  workers = min(free cores, tasks)) is not at least ``MIN_GAIN`` times shorter than the
  serial estimate;
* **processes** (w worker processes of one thread each) otherwise -- and only when the
  main module can be re-imported by a spawned worker (:func:`spawn_safe`: a script needs
  its ``if __name__ == "__main__":`` guard; an interactive session, ``python -c`` and
  ``python -m pkg`` need none);
* **threads never**: the judges are Python-heavy work on small matrices and hold the GIL,
  so the threads of one process add the cluster's start-up and scheduling to a serial
  computation and never beat it (measured below).  Threads remain an explicit choice
  (``mode="threads"``, ``--threads N``), e.g. for a judge that releases the GIL.

Measured on 2026-12-24, the project's 2-core machine (AMD EPYC, 2 vCPUs, Linux, Python
3.11.7, dask.distributed 2026.11.0), fresh processes, 1-minute load 0.6-0.8 from other
work, Example 4.1 (n = 1), each a median of 4:

* start-up + shutdown of the embedded in-process cluster (threads; ``import
  distributed``, start, first task, close): **0.19 s** -> ``THREAD_STARTUP_S``;
* the same with 2 worker processes: **1.0 s** (1.0-1.6 s under load; start 0.55-0.9 s,
  close 0.2-0.4 s) -> ``PROCESS_STARTUP_S``;
* cost per point, serial: spectral 0.42 ms (n = 1, the 200 x 50 grid of the benchmark;
  0.97 ms on a coarser 100 x 10 grid: consecutive delays of a chunk are cheaper when
  close), 1.54 ms (n = 2, 50 x 4); LMI (49)+(52)
  3.4 ms (n = 1), 9.1 ms (n = 2); ``both`` 1.6 ms (n = 1); Monte Carlo L2 gain 4.3 ms a
  sample (Example 4.2.2, n = 2), its robust gamma 0.08 s -> :data:`COST_PER_POINT_S` and
  :data:`COST_EXPONENT` (cost ~ base x n^exponent);
* the 2-process speed-up, start-up excluded, ~1.4 of the ideal 2 (the client's own
  thread, the scheduler and the store writes share the two cores) ->
  ``PROCESS_EFFICIENCY`` = 0.7.

The estimates are rough (a factor 2 either way); they decide only near the break-even,
where the modes differ little by definition.  ``benchmarks/charts.py --placement`` times
every mode against the choice.
"""

from __future__ import annotations

import math
import os
import re
import sys
from dataclasses import dataclass

__all__ = ["MODES", "choose_mode", "cost_per_point", "free_cores", "spawn_safe",
           "Placement", "THREAD_STARTUP_S", "PROCESS_STARTUP_S", "PROCESS_EFFICIENCY",
           "MIN_GAIN", "COST_PER_POINT_S", "COST_EXPONENT"]

#: the values of ``StudyOptions.mode``
MODES = ("auto", "serial", "threads", "processes")

#: seconds to start and close the embedded in-process cluster (threads), measured
THREAD_STARTUP_S = 0.19
#: seconds to start and close an embedded cluster of 2 worker processes, measured
PROCESS_STARTUP_S = 1.0
#: the parallel work of w processes runs at w x this many cores' speed (measured ~0.7)
PROCESS_EFFICIENCY = 0.7
#: processes are chosen only when they are expected this many times faster than serial
MIN_GAIN = 1.2

#: seconds per point at n = 1 by kind of work (the chart's judges, a Monte Carlo sample)
COST_PER_POINT_S = {"spectral": 0.5e-3, "lmi": 3.4e-3, "both": 2.0e-3, "l2_gain": 2.2e-3,
                    "robust_gamma": 3.0e-2}
#: cost ~ COST_PER_POINT_S x n ** COST_EXPONENT (fitted on n = 1 and n = 2)
COST_EXPONENT = {"spectral": 1.0, "lmi": 1.4, "both": 1.0, "l2_gain": 1.0,
                 "robust_gamma": 1.4}


@dataclass(frozen=True)
class Placement:
    """Where a study ran, and why (the ``placement`` key of its JSON).

    Attributes
    ----------
    mode : str
        ``"serial"``, ``"threads"``, ``"processes"``, ``"client"`` (a Dask client given)
        or ``"scheduler"`` (an existing cluster by its address).
    reason : str
        One sentence: what was asked, or the estimate that chose.
    free_cores : int
        The free cores counted (:func:`free_cores`).
    points : int
        Points (chart cells, Monte Carlo samples) left to compute.
    workers : int or None
        Workers of the embedded cluster (None: serial, or a cluster not started here).
    """

    mode: str
    reason: str
    free_cores: int
    points: int
    workers: object = None

    def to_dict(self) -> dict:
        """The JSON-ready dict: mode, reason, free_cores, points, workers."""
        return {"mode": self.mode, "reason": self.reason, "free_cores": int(self.free_cores),
                "points": int(self.points), "workers": self.workers}

    def line(self) -> str:
        """One line for the text output: what ran where, and why."""
        where = {"serial": "serial, in this process",
                 "threads": f"{self.workers or 'the'} thread(s) of an in-process Dask cluster",
                 "processes": f"{self.workers or 'the'} Dask worker process(es) on this machine",
                 "client": "the Dask client given",
                 "scheduler": "the Dask cluster at the scheduler given"}[self.mode]
        return f"  ran: {where} ({self.reason})"


def cost_per_point(kind: str, n: int, *, degree: int = 0, terms: int = 1) -> float:
    """Estimated serial seconds per point (see the module docstring).

    Parameters
    ----------
    kind : {"spectral", "lmi", "both", "l2_gain", "robust_gamma"}
        The work per point: a chart's judge, a Monte Carlo sample's L2 gain, or (once per
        population) its certified robust gamma.
    n : int
        The system's state dimension.
    degree : int
        The largest Legendre degree the LMI judge may try (its LMIs grow with n (d + 1)).
    terms : int
        Delay terms (discrete and distributed) of the system: each adds to every
        evaluation of the characteristic function (1 for the paper's model).

    Returns
    -------
    float
    """
    size = max(1, int(n))
    if kind in ("lmi", "both", "robust_gamma") and degree:
        size *= 1 + int(degree)
    return COST_PER_POINT_S[kind] * size ** COST_EXPONENT[kind] * max(1.0, 0.5 + 0.5 * terms)


def choose_mode(points: int, cost_per_point_s: float, free_cores: int, *, tasks: int = None,
                spawn_ok: bool = True):
    """The rule of the default placement: ``(mode, reason)``, mode "serial" or "processes".

    Pure (no clock, no system call), so that it is tested without timing.

    Parameters
    ----------
    points : int
        Points left to compute.
    cost_per_point_s : float
        Estimated serial seconds per point (:func:`cost_per_point`).
    free_cores : int
        Free cores (:func:`free_cores`).
    tasks : int, optional
        Chunks (tasks) to run: no more workers than tasks (default: ``points``).
    spawn_ok : bool
        The main module can be re-imported by a worker process (:func:`spawn_safe`).

    Returns
    -------
    (str, str)
        The mode and a one-sentence reason.  Threads are never chosen (module docstring).
    """
    points, cores = max(0, int(points)), max(1, int(free_cores))
    tasks = points if tasks is None else max(0, int(tasks))
    serial = points * float(cost_per_point_s)
    est = f"~{_secs(serial)} s of work"
    if tasks == 0:
        return "serial", "nothing left to compute"
    if cores < 2:
        return "serial", f"auto: {est}, 1 free core"
    workers = min(cores, tasks)
    if workers < 2:
        return "serial", f"auto: {est} in {tasks} chunk: nothing to run in parallel"
    parallel = PROCESS_STARTUP_S + serial / (workers * PROCESS_EFFICIENCY)
    if serial < MIN_GAIN * parallel:
        return "serial", (f"auto: {est}, too little to pay the ~{PROCESS_STARTUP_S:g} s "
                          f"start-up of worker processes on {cores} free cores")
    if not spawn_ok:
        return "serial", (f"auto: {est} on {cores} free cores, but worker processes would "
                          "re-run this script: it has no `if __name__ == \"__main__\":` "
                          "guard (mode='processes' forces them)")
    return "processes", (f"auto: {est} on {cores} free cores: {workers} worker processes, "
                         f"~{_secs(parallel)} s with their start-up")


def _secs(t: float) -> str:
    return f"{t:.0f}" if t >= 10 else f"{t:.2g}"


def workers_for(free: int, tasks: int) -> int:
    """The worker processes the rule uses: min(free cores, tasks), at least 1."""
    return max(1, min(int(free), int(tasks)))


def free_cores() -> int:
    """The cores free for a study: usable cores minus the others' load, at least 1.

    The usable cores are ``os.sched_getaffinity(0)`` (else ``os.cpu_count()``); the load
    is the 1-minute load average (``os.getloadavg()``, 0 where it does not exist) less
    this process's own share of it (a session that has just computed would otherwise
    count itself), rounded to the nearest core.
    """
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):  # pragma: no cover - Windows
        load = 0.0
    return max(1, int(math.floor(cores - max(0.0, load - _own_load()) + 0.5)))


def _own_load() -> float:
    """This process's share of the 1-minute load average: its mean CPU use since it
    started times the weight 1 - exp(-t/60) the kernel's average gives the last t s."""
    try:
        import time

        import psutil  # a dependency of dask.distributed
        p = psutil.Process()
        t = max(1e-3, time.time() - p.create_time())
        c = p.cpu_times()
        return min(1.0, (c.user + c.system) / t) * (1.0 - math.exp(-t / 60.0))
    except Exception:  # noqa: BLE001 -- no psutil, no /proc: count nothing of our own
        return 0.0


_GUARD = re.compile(r"""__name__\s*==\s*['"]__main__['"]|['"]__main__['"]\s*==\s*__name__""")


def spawn_safe() -> bool:
    """True when a spawned worker process can import the main module without re-running
    the study: no main file (an interactive session, ``python -c``), ``python -m pkg``
    (multiprocessing skips a package's ``__main__``), or a script with an
    ``if __name__ == "__main__":`` guard."""
    main = sys.modules.get("__main__")
    spec = getattr(main, "__spec__", None)
    if spec is not None and str(getattr(spec, "name", "")).split(".")[-1] == "__main__":
        return True
    path = getattr(main, "__file__", None)
    if not path:
        return True
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            return bool(_GUARD.search(fh.read()))
    except OSError:
        return False
