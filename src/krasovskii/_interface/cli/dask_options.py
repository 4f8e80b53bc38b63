"""The options of the commands that run on Dask (``chart``, ``montecarlo``).

No option: serial or worker processes on localhost, as the size of the job and the free
cores say (``krasovskii._studies.placement``; the output says which and why).
``--serial`` runs in this process, ``--threads N`` on an in-process cluster of N threads,
``--processes`` on worker processes (N with ``--threads N``).  ``--scheduler
tls://HOST:PORT`` uses an existing cluster, with ``--tls-ca-file/--tls-cert/--tls-key`` or
dask's TLS configuration; plain ``tcp://`` to another host needs
``--insecure-local-network``.
"""

from __future__ import annotations

from .arguments import count, positive
from .errors import CLIError


def add_dask_options(sp):
    """Add ``--scheduler``, the TLS options, ``--connect-timeout``, ``--dashboard``,
    ``--threads``, ``--processes``, ``--serial``."""
    g = sp.add_argument_group("where it runs (default: serial or worker processes, by the "
                              "size of the job and the free cores)")
    g.add_argument("--scheduler", metavar="tls://HOST:PORT",
                   help="an existing Dask scheduler; TLS is required unless the host is "
                        "loopback or --insecure-local-network is given (default: an embedded "
                        "in-process cluster on localhost)")
    g.add_argument("--tls-ca-file", metavar="FILE",
                   help="CA certificate for --scheduler (default: dask's TLS configuration)")
    g.add_argument("--tls-cert", metavar="FILE",
                   help="client certificate for --scheduler (default: dask's TLS "
                        "configuration)")
    g.add_argument("--tls-key", metavar="FILE",
                   help="client private key for --scheduler (default: dask's TLS "
                        "configuration)")
    g.add_argument("--insecure-local-network", action="store_true",
                   help="allow plain tcp:// to a scheduler on another host (a trusted network)")
    g.add_argument("--connect-timeout", type=positive, default=10.0, metavar="S",
                   help="seconds to wait for --scheduler (default: 10)")
    g.add_argument("--dashboard", action="store_true",
                   help="serve the embedded cluster's dashboard on http://127.0.0.1:8787")
    g.add_argument("--threads", type=count, default=None, metavar="N",
                   help="workers of the embedded cluster, threads (or processes with "
                        "--processes) (default: the cores available)")
    g.add_argument("--processes", action="store_true",
                   help="the embedded cluster's workers in processes of their own, on "
                        "127.0.0.1 (faster than threads for these judges on few cores; "
                        "benchmarks/charts.py)")
    g.add_argument("--serial", action="store_true",
                   help="run in this process, without Dask (default: chosen by the size of "
                        "the job and the free cores; the output says which and why)")


def dask_options(args) -> dict:
    """Keyword arguments for the studies' ``scheduler``/``dashboard``/``connect_options``/
    ``mode`` (``--serial`` with ``--threads``, ``--processes`` or ``--scheduler``: an
    error naming both)."""
    serial = bool(getattr(args, "serial", False))
    if serial:
        other = next((flag for flag, on in (("--scheduler", args.scheduler),
                                            ("--processes", args.processes),
                                            ("--threads", args.threads is not None),
                                            ("--dashboard", args.dashboard)) if on), None)
        if other:
            raise CLIError(f"--serial: runs without Dask; it cannot be combined with {other}")
    connect = {}
    if args.scheduler:
        connect = dict(tls_ca_file=args.tls_ca_file, tls_cert=args.tls_cert,
                       tls_key=args.tls_key, insecure_local_network=args.insecure_local_network,
                       timeout=args.connect_timeout, field="--scheduler")
    else:
        connect = {"threads": args.threads, "processes": bool(args.processes)}
    return {"scheduler": args.scheduler or None, "dashboard": bool(args.dashboard),
            "connect_options": connect, "mode": "serial" if serial else "auto"}


#: the flags that name the placement fields in messages and in the ``placement`` reason
PLACEMENT_FIELDS = {"mode": "--serial", "serial": "--serial", "processes": "--processes",
                    "threads": "--threads", "scheduler": "--scheduler"}
