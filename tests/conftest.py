"""Shared fixtures: the shipped examples of Feng & Nguang, Section 4.

The systems are immutable (frozen dataclasses, read-only arrays), so one copy per
session is safe to share.
"""

from __future__ import annotations

import pytest

from krasovskii.interface.files import example_path, read_system_file


@pytest.fixture(scope="session")
def ex41_system():
    """Example 4.1, eq (69)-(70): x' = 0.395 x - 5 int cos(12 tau) x(t + tau) dtau."""
    return read_system_file(example_path("example_4_1")).system


@pytest.fixture(scope="session")
def ex421_system():
    """Example 4.2.1, eqs (71)-(73)."""
    return read_system_file(example_path("example_4_2_1")).system


@pytest.fixture(scope="session")
def ex422_file():
    """Example 4.2.2: the SystemFile (``.system``, ``.uncertainty``, ``.supply``, ``.delay``)."""
    return read_system_file(example_path("example_4_2_2"))


@pytest.fixture(scope="session")
def dask_client():
    """One small embedded cluster (the default of krasovskii.studies: in-process, threads,
    localhost only) shared by the tests that run on Dask; started on first use."""
    from distributed import Client

    from krasovskii.studies.cluster import embedded_cluster
    cluster = embedded_cluster()
    client = Client(cluster, set_as_default=False)
    yield client
    client.close()
    cluster.close()
