"""Where studies run: the embedded cluster listens on localhost only; remote needs TLS."""

from __future__ import annotations

import os

import psutil
import pytest

from krasovskii._errors import ValidationError
from krasovskii._studies.cluster import SERIAL, connect, run_chunks
from krasovskii._studies.options import StudyOptions
from krasovskii._studies.cluster import dask_client as client_context

pytestmark = pytest.mark.dask


def _listening():
    return [c.laddr for c in psutil.Process(os.getpid()).net_connections(kind="inet")
            if c.status == psutil.CONN_LISTEN]


def test_the_default_cluster_binds_localhost_only(dask_client):
    # dask_client (conftest) is krasovskii._studies.cluster.embedded_cluster() with defaults
    cluster = dask_client.cluster
    assert cluster.scheduler_address.startswith("inproc://")  # no network transport at all
    assert all(w.address.startswith("inproc://") for w in cluster.workers.values())
    addrs = _listening()
    assert addrs, "the HTTP servers of scheduler and worker should be listening"
    assert all(a.ip in ("127.0.0.1", "::1") for a in addrs), addrs
    assert 8787 not in [a.port for a in addrs]  # the dashboard port: off unless asked
    assert dask_client.submit(sum, [1, 2]).result() == 3


def test_serial_and_cluster_runs_hand_every_result_to_the_callback(dask_client):
    for client in (SERIAL, dask_client):
        seen = []
        run_chunks(client, abs, [-1, -2, -3], seen.append)
        assert sorted(seen) == [1, 2, 3]


def test_a_failing_chunk_raises_its_own_error(dask_client):
    def boom(x):
        raise ValidationError(f"chunk {x}: bad")
    with pytest.raises(ValidationError, match="chunk 1: bad"):
        run_chunks(dask_client, boom, [1], lambda r: None)


@pytest.mark.parametrize("address, kw, match", [
    ("10.1.2.3:8786", {}, "expected tls://HOST:PORT"),
    ("ucx://10.1.2.3:8786", {}, "expected the scheme tls://"),
    ("tls://10.1.2.3", {}, "with a port number"),
    ("tcp://10.1.2.3:8786", {}, "is not encrypted; use tls://10.1.2.3:8786"),
    ("tls://10.1.2.3:8786", {}, "needs TLS credentials"),
    ("tls://10.1.2.3:8786", {"tls_ca_file": "/nonexistent/ca.pem"}, "TLS needs --tls-cert, "
                                                                    "--tls-key as well"),
    ("tls://10.1.2.3:8786", {"tls_ca_file": "/nonexistent/ca.pem", "tls_cert": "/x",
                             "tls_key": "/y"}, "--tls-ca-file: /nonexistent/ca.pem: no such"),
])
def test_remote_schedulers_need_tls(address, kw, match):
    with pytest.raises(ValidationError, match=match) as exc:
        connect(address, **kw)
    assert "\n" not in str(exc.value)


def closed_port():
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_unreachable_scheduler_is_one_line():
    port = closed_port()
    with pytest.raises(ValidationError, match=rf"scheduler: cannot reach the scheduler at "
                                              rf"tcp://127.0.0.1:{port} within 0.5 s") as exc:
        connect(f"tcp://127.0.0.1:{port}", timeout=0.5)
    assert "\n" not in str(exc.value)


def test_a_service_that_is_not_a_scheduler_is_one_line():
    import socket
    import threading
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)

    def answer():  # bytes that are not dask's protocol (read as an absurd frame length)
        conn, _ = srv.accept()
        conn.sendall(b"SSH-2.0-OpenSSH_9.6\r\n" * 8)
        conn.close()
    threading.Thread(target=answer, daemon=True).start()
    port = srv.getsockname()[1]
    try:
        with pytest.raises(ValidationError, match=rf"tcp://127.0.0.1:{port}") as exc:
            connect(f"tcp://127.0.0.1:{port}", timeout=2)
    finally:
        srv.close()
    assert "\n" not in str(exc.value)


def test_an_existing_loopback_cluster_is_used_through_its_address():
    from distributed import LocalCluster
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp://",
                      host="127.0.0.1", dashboard_address="127.0.0.1:0") as cl:
        with client_context(scheduler=cl.scheduler_address, timeout=5) as c:
            assert c.submit(abs, -4).result() == 4


def _io_loops():
    import threading
    return sum(t.name == "IO loop" and t.is_alive() for t in threading.enumerate())


def test_a_failed_connection_leaves_no_client_for_the_garbage_collector():
    # A half-built Client left to gc closed itself from whichever thread collected it; when
    # that thread was starting another cluster (holding distributed's LoopRunner lock), the
    # two deadlocked (CI: LocalCluster start-up timed out after 10 s).
    import gc
    import time
    from distributed import Client
    gc.collect()
    before = _io_loops()
    old = {id(o) for o in gc.get_objects() if isinstance(o, Client)}
    port = closed_port()
    for _ in range(2):
        with pytest.raises(ValidationError):
            connect(f"tcp://127.0.0.1:{port}", timeout=0.3)
    # the one that deadlocked: a service that answers, but not as a scheduler, leaves the
    # client "connecting", and its __del__ then stops the loop runner
    import socket
    import threading
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)

    def answer():
        conn, _ = srv.accept()
        conn.sendall(b"SSH-2.0-OpenSSH_9.6\r\n" * 8)
        conn.close()
    threading.Thread(target=answer, daemon=True).start()
    try:
        with pytest.raises(ValidationError, match="did not answer as a Dask scheduler"):
            connect(f"tcp://127.0.0.1:{srv.getsockname()[1]}", timeout=2)
    finally:
        srv.close()
    deadline = time.monotonic() + 5
    while _io_loops() > before and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _io_loops() == before  # each failed client's event loop was stopped here
    assert not [o for o in gc.get_objects() if isinstance(o, Client) and id(o) not in old
                and (o.status != "closed" or o._loop_runner._started)]


def test_worker_processes_bind_localhost_and_give_the_serial_chart(ex41_system):
    import numpy as np
    import xarray as xr

    from krasovskii._studies import stability_chart
    with client_context(processes=True, threads=2) as c:
        procs = [psutil.Process(os.getpid())] + psutil.Process(os.getpid()).children(
            recursive=True)
        addrs = [conn.laddr for p in procs for conn in p.net_connections(kind="inet")
                 if conn.status == psutil.CONN_LISTEN]
        assert len(procs) >= 3 and addrs
        assert all(a.ip in ("127.0.0.1", "::1") for a in addrs), addrs
        assert c.scheduler_info()["address"].startswith("tcp://127.0.0.1:")
        kw = dict(judge="both")
        rs, ps = np.linspace(0.05, 0.3, 10), [0.3, 0.395]
        xr.testing.assert_identical(
            stability_chart(ex41_system, rs, "A1[0,0]", ps, **kw,
                            study=StudyOptions(client=c, chunks=(5, 1))),
            stability_chart(ex41_system, rs, "A1[0,0]", ps, **kw,
                            study=StudyOptions(client="serial", chunks=(5, 1))))
