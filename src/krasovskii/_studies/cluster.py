"""Where the chunks run: dask.distributed, an embedded local cluster unless told otherwise.

* **Default** (``StudyOptions(mode="auto")``, no client, no address): serial or worker
  processes by the size of the job and the free cores (:mod:`krasovskii._studies.placement`).
* **Threads** (``mode="threads"``, ``--threads N``): an in-process ``LocalCluster`` with
  one worker whose threads number the machine's cores.  Scheduler and worker talk over
  dask's ``inproc`` transport (no network socket at all); their HTTP servers (health and metrics routes,
  the dashboard when asked) bind ``127.0.0.1`` only, on a random port unless the dashboard
  is asked for (``127.0.0.1:8787``).  Nothing listens on another interface.
* **An existing cluster**: ``scheduler="tls://HOST:PORT"`` (``--scheduler``).  A remote
  scheduler must be reached over TLS: the certificates come from a
  :class:`distributed.security.Security` object, the ``--tls-*`` options, or dask's own
  configuration (``distributed.comm.tls.*``).  Plain ``tcp://`` is accepted for a loopback
  address, and for another host only with ``insecure_local_network=True``
  (``--insecure-local-network``).  The workers need krasovskii installed.
* **Worker processes** (``mode="processes"``, ``processes=True``, ``--processes``): the same on localhost, the
  workers in processes of their own (TCP on 127.0.0.1 only).  On a 2-core machine the
  thread workers are *slower* than serial for these judges (Python-heavy small matrices:
  the GIL), the processes faster; see ``benchmarks/charts.py``.
* **Serial**: ``client="serial"`` or ``mode="serial"`` (``--serial``) runs the chunks one
  after another in the calling thread (no Dask; for small studies, tests and benchmarks).

:func:`run_chunks` submits the chunk tasks and hands each result, as it finishes, to a
callback (the store writes it at once), with a progress bar counting chunks.
"""

from __future__ import annotations

import contextlib
import ipaddress
import logging
import os
import socket
import sys

from .._errors import ValidationError

__all__ = ["embedded_cluster", "connect", "dask_client", "study_client", "run_chunks",
           "SERIAL", "require_dependencies", "machine_threads"]

#: the ``client`` value that runs the chunks in the calling thread, without Dask
SERIAL = "serial"

DEFAULT_CONNECT_TIMEOUT = 10.0


def require_dependencies() -> None:
    """Raise a one-line error when dask.distributed, zarr or xarray is missing."""
    import importlib.util
    missing = [m for m in ("distributed", "zarr", "xarray")
               if importlib.util.find_spec(m) is None]
    if missing:
        from .._errors import KrasovskiiError
        raise KrasovskiiError(f"charts and Monte Carlo studies need {', '.join(missing)}: "
                              "pip install 'krasovskii[studies]'")


def machine_threads() -> int:
    """The cores this process may run on (``os.sched_getaffinity``, else ``os.cpu_count``)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)



def _local_worker_class():
    from distributed import Worker

    class LocalWorker(Worker):
        """A worker whose HTTP server has no dashboard (bound to 127.0.0.1 by the caller)."""

        def __init__(self, *args, **kwargs):
            kwargs["dashboard"] = False
            super().__init__(*args, **kwargs)

    return LocalWorker


def embedded_cluster(*, workers: int = 1, threads: int = None, dashboard: bool = False,
                     processes: bool = False):
    """Start a ``LocalCluster`` bound to localhost (see the module docstring).

    Parameters
    ----------
    workers : int
        Number of workers (default 1).
    threads : int, optional
        Threads per worker (default: the cores available to this process, divided among
        the workers).
    dashboard : bool
        Serve dask's dashboard on ``http://127.0.0.1:8787`` (or the next free port).
    processes : bool
        Workers in their own processes (TCP on 127.0.0.1) instead of threads of this
        process (``inproc``, the default).

    Returns
    -------
    distributed.LocalCluster
    """
    from distributed import LocalCluster
    if threads is None:
        threads = max(1, machine_threads() // max(1, workers))
    http = "127.0.0.1:8787" if dashboard else "127.0.0.1:0"
    # dask's own logs stay quiet below CRITICAL: a failed chunk raises in the caller (with
    # its traceback there), and a shutdown after Ctrl-C logs only lost heartbeats
    kwargs = dict(n_workers=int(workers), threads_per_worker=int(threads),
                  processes=bool(processes), dashboard_address=http,
                  scheduler_kwargs={"dashboard": bool(dashboard)},
                  worker_dashboard_address="127.0.0.1:0", silence_logs=logging.CRITICAL)
    if processes:  # every server binds 127.0.0.1: the workers' HTTP servers take their host
        kwargs.update(host="127.0.0.1", protocol="tcp://", worker_dashboard_address=None)
    else:
        kwargs.update(worker_class=_local_worker_class())
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "Port 8787 is already in use"
        if processes:
            return _start_quiet_workers(lambda: LocalCluster(**kwargs), int(workers))
        return LocalCluster(**kwargs)


def _start_quiet_workers(start, workers: int):
    """``start()`` (a cluster with ``workers`` worker processes), the workers deaf to Ctrl-C.

    Ctrl-C in a terminal signals the whole foreground process group: worker processes
    would each raise KeyboardInterrupt and print dask's tracebacks.  An ignored signal
    stays ignored across ``fork`` and ``exec`` (Python then installs no KeyboardInterrupt
    handler; a blocked one would not survive the spawn), so SIGINT is ignored here until
    the worker processes exist -- some 50 ms, while the rest of the start-up (their
    imports, about a second) runs with this process listening again.  The cluster is
    started by a helper thread meanwhile; an interrupt closes it once it is up.  The
    workers leave the interrupt to this process, which cancels the chunks and closes the
    cluster (the nanny ends the workers).  Only from the main thread, the one that may
    set signal handlers; elsewhere ``start()`` is simply called.
    """
    import multiprocessing
    import signal
    import threading
    if threading.current_thread() is not threading.main_thread():
        return start()
    box = {}

    def build():
        try:
            box["cluster"] = start()
        except BaseException as exc:  # noqa: BLE001 -- re-raised in the caller's thread
            box["error"] = exc

    def spawned() -> int:
        return sum(p.name.startswith("Dask Worker") for p in multiprocessing.active_children())

    helper = threading.Thread(target=build, name="krasovskii-cluster-start", daemon=True)
    old = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        helper.start()
        while helper.is_alive() and spawned() < workers:
            helper.join(0.005)
    finally:
        signal.signal(signal.SIGINT, old)
    try:
        while helper.is_alive():
            helper.join(0.05)
    except KeyboardInterrupt:
        helper.join(60.0)
        if "cluster" in box:
            with contextlib.suppress(Exception):
                box["cluster"].close()
        raise
    if "error" in box:
        raise box["error"]
    return box["cluster"]


def _is_loopback(host: str) -> bool:
    if host in ("localhost",):
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        try:
            return all(ipaddress.ip_address(info[4][0]).is_loopback
                       for info in socket.getaddrinfo(host, None))
        except (OSError, ValueError):
            return False


def _split_address(address: str, field: str):
    text = str(address)
    if "://" not in text:
        raise ValidationError(f"{field}: expected tls://HOST:PORT or tcp://HOST:PORT, "
                              f"got {address!r}")
    scheme, rest = text.split("://", 1)
    if scheme not in ("tls", "tcp"):
        raise ValidationError(f"{field}: expected the scheme tls:// (or tcp://), got "
                              f"{scheme}:// in {address!r}")
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValidationError(f"{field}: expected {scheme}://HOST:PORT with a port number, "
                              f"got {address!r}")
    return scheme, host, int(port)


def connect(address: str, *, security=None, tls_ca_file=None, tls_cert=None, tls_key=None,
            insecure_local_network: bool = False, timeout: float = DEFAULT_CONNECT_TIMEOUT,
            field: str = "scheduler"):
    """A :class:`distributed.Client` of the scheduler at ``address``.

    Parameters
    ----------
    address : str
        ``tls://HOST:PORT``; ``tcp://`` only for a loopback host or with
        ``insecure_local_network``.
    security : distributed.security.Security, optional
        TLS credentials; else built from ``tls_ca_file``, ``tls_cert``, ``tls_key``, else
        dask's configuration.
    timeout : float
        Seconds to wait for the scheduler.

    Raises
    ------
    ValidationError
        Malformed address, TLS missing, or the scheduler cannot be reached (one line).
    """
    from distributed import Client
    from distributed.security import Security
    scheme, host, port = _split_address(address, field)
    if scheme == "tcp" and not (insecure_local_network or _is_loopback(host)):
        raise ValidationError(
            f"{field}: {address} is not encrypted; use tls://{host}:{port} with TLS "
            "credentials (--tls-ca-file, --tls-cert, --tls-key, or dask's "
            "distributed.comm.tls configuration), or pass --insecure-local-network on a "
            "network you trust")
    if scheme == "tls":
        if security is None:
            if any(x is not None for x in (tls_ca_file, tls_cert, tls_key)):
                missing = [n for n, v in (("--tls-ca-file", tls_ca_file), ("--tls-cert", tls_cert),
                                          ("--tls-key", tls_key)) if v is None]
                if missing:
                    raise ValidationError(f"{field}: TLS needs {', '.join(missing)} as well")
                for name, path in (("--tls-ca-file", tls_ca_file), ("--tls-cert", tls_cert),
                                   ("--tls-key", tls_key)):
                    if not os.path.isfile(path):
                        raise ValidationError(f"{name}: {path}: no such file")
                security = Security(tls_ca_file=tls_ca_file, tls_client_cert=tls_cert,
                                    tls_client_key=tls_key, require_encryption=True)
            else:
                security = Security()
        if not getattr(security, "tls_ca_file", None):
            raise ValidationError(
                f"{field}: {address} needs TLS credentials: --tls-ca-file, --tls-cert and "
                "--tls-key, or dask's distributed.comm.tls configuration")
    # Built in two steps so that a constructor that fails half-way leaves us the object to
    # close: left to the garbage collector, its __del__ stops its event loop from whatever
    # thread collects it, and if that thread is starting another loop (it holds
    # distributed's LoopRunner lock) the two deadlock.
    client = Client.__new__(Client)
    try:
        client.__init__(address, security=security, timeout=timeout, set_as_default=False)
        return client
    except (OSError, TimeoutError) as exc:
        _discard(client)
        why = " ".join(str(exc).split())[:200] or type(exc).__name__
        raise ValidationError(f"{field}: cannot reach the scheduler at {address} within "
                              f"{timeout:g} s ({why})") from None
    except Exception as exc:  # noqa: BLE001 -- e.g. MemoryError: another service answered
        _discard(client)
        raise ValidationError(f"{field}: {address} did not answer as a Dask scheduler "
                              f"({type(exc).__name__})") from None
    except BaseException:
        _discard(client)
        raise


def _discard(client) -> None:
    """Close a client whose constructor failed, here and now (see :func:`connect`).

    A failed constructor marks the client closed but leaves its event-loop thread running;
    stopping the loop runner (idempotent) ends it.
    """
    with contextlib.suppress(BaseException):
        client.close(timeout=2)
    with contextlib.suppress(BaseException):
        client._loop_runner.stop()
    with contextlib.suppress(BaseException):
        client.status = "closed"  # its __del__ then does nothing


@contextlib.contextmanager
def dask_client(client=None, *, scheduler=None, dashboard: bool = False, workers: int = 1,
                threads: int = None, processes: bool = False, **connect_options):
    """A context giving the client to run on, and closing what it opened.

    ``client``: a :class:`distributed.Client` (used as is), :data:`SERIAL`, or None: then
    ``scheduler`` (an address, see :func:`connect`) or, by default, an
    :func:`embedded_cluster` (``processes=True``: ``threads`` worker processes of one
    thread each, default one per core, instead of threads of this process).
    """
    if client is not None:
        if client != SERIAL and not hasattr(client, "submit"):
            raise ValidationError(f"client: expected a distributed.Client, {SERIAL!r} or None, "
                                  f"got {type(client).__name__}")
        yield client
        return
    if scheduler is not None:
        c = connect(scheduler, **connect_options)
        try:
            yield c
        finally:
            c.close()
        return
    from distributed import Client
    if processes:
        n = threads or machine_threads()
        cluster = embedded_cluster(workers=n, threads=1, dashboard=dashboard, processes=True)
    else:
        cluster = embedded_cluster(workers=workers, threads=threads, dashboard=dashboard)
    c = Client(cluster, set_as_default=False)
    if dashboard:
        sys.stderr.write(f"dask dashboard: {c.dashboard_link}\n")
    try:
        yield c
    finally:
        c.close()
        cluster.close()


@contextlib.contextmanager
def study_client(client=None, *, scheduler=None, **options):
    """A context giving ``get(placement=None)``, which returns the client a study runs on.

    A given ``scheduler`` is reached at once, so that a bad or unreachable address fails
    before a store is written; the embedded cluster (the default) starts only when
    ``get()`` is first called, so a study resumed with nothing left to do starts none.
    ``placement`` (:class:`~krasovskii._studies.placement.Placement`, for an embedded
    cluster) says where: ``"serial"`` returns :data:`SERIAL` and starts nothing,
    ``"threads"`` / ``"processes"`` an embedded cluster of that kind with
    ``placement.workers`` workers.  Everything opened is closed on exit
    (:func:`dask_client`).
    """
    with contextlib.ExitStack() as stack:
        box = []

        def get(placement=None):
            if not box:
                kw = dict(options)
                mode = getattr(placement, "mode", None)
                if client is None and scheduler is None and mode == "serial":
                    box.append(SERIAL)
                    return box[0]
                if client is None and scheduler is None and mode in ("threads", "processes"):
                    kw["processes"] = mode == "processes"
                    if placement.workers:
                        kw["threads"] = int(placement.workers)
                box.append(stack.enter_context(dask_client(client, scheduler=scheduler,
                                                           **kw)))
            return box[0]
        if scheduler is not None:
            get()
        yield get


def run_chunks(client, fn, tasks, on_result, *, progress: bool = False, label: str = "chunks"):
    """Run ``fn(task)`` for every task and call ``on_result(result)`` as each finishes.

    With a Dask client the tasks run on its workers (in any order); the callback runs in
    the calling thread, so writes to a store never race.  On an error or an interrupt the
    tasks not yet finished are cancelled and the exception propagates.
    """
    from .._display import progress_bar
    tasks = list(tasks)
    bar = progress_bar(len(tasks), label, enabled=progress, unit="chunk")
    try:
        if client == SERIAL:
            for t in tasks:
                on_result(fn(t))
                bar.update(1)
            return
        from distributed import as_completed
        futures = [client.submit(fn, t, pure=False) for t in tasks]
        try:
            for fut in as_completed(futures, loop=client.loop):
                on_result(fut.result())
                bar.update(1)
        except BaseException:
            client.cancel(futures)
            raise
    finally:
        bar.close()
