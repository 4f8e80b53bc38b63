"""How a study runs: :class:`StudyOptions` (where, with what store, in what chunks).

A study (:func:`~krasovskii._studies.chart.stability_chart`,
:func:`~krasovskii._studies.montecarlo.monte_carlo`) takes its problem and the task
options (:mod:`krasovskii._tasks.options`) like any task, and how it runs as one
:class:`StudyOptions`: the Dask client or scheduler, the zarr store it writes and resumes,
the chunking, and the names its error messages give the fields (the command line names
its flags).  Validated once, at construction, with one-line errors naming the field.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

from .._errors import ValidationError

__all__ = ["StudyOptions"]


@dataclass(frozen=True, eq=False)
class StudyOptions:
    """Where and how a study runs.

    Parameters
    ----------
    client : distributed.Client, "serial" or None
        None (default): an embedded in-process LocalCluster started for the call (or the
        ``scheduler``); ``"serial"``: no Dask, in this process.
    store : path, optional
        A zarr directory: chunks are written as they finish, and a second call with the
        same arguments computes only the chunks missing (resume).
    chunks : int or (int, int), optional
        Points per chunk: samples for a Monte Carlo study, (along r, along the parameter)
        for a chart.  Default: the study's.
    scheduler : str, optional
        The address of a Dask scheduler, reached first (when ``client`` is None).
    dashboard : bool
        Serve the embedded cluster's dashboard.
    connect_options : dict, optional
        Keywords of :func:`~krasovskii._studies.cluster.dask_client` (threads, processes,
        TLS files, timeout).
    fields : dict, optional
        Names of the fields in error messages (``{"store": "--out"}``).

    Examples
    --------
    >>> kr.StudyOptions(client="serial", chunks=(4, 1)).chunks
    (4, 1)
    """

    client: Any = None
    store: Any = None
    chunks: Any = None
    scheduler: Optional[str] = None
    dashboard: bool = False
    connect_options: Optional[dict] = None
    fields: Optional[dict] = None

    def __post_init__(self):
        if isinstance(self.client, str) and self.client != "serial":
            raise ValidationError(f"client: expected a distributed.Client, 'serial' or None, "
                                  f"got {self.client!r}")
        c = self.chunks
        if c is not None:
            parts = (c,) if not isinstance(c, (tuple, list)) else tuple(c)
            if not parts or len(parts) > 2 or any(
                    isinstance(x, bool) or not isinstance(x, int) or x < 1 for x in parts):
                raise ValidationError(f"chunks: expected a positive integer or two, got {c!r}")
            object.__setattr__(self, "chunks", parts[0] if len(parts) == 1
                               and not isinstance(c, (tuple, list)) else parts)
        if self.scheduler is not None and not isinstance(self.scheduler, str):
            raise ValidationError(f"scheduler: expected an address such as "
                                  f"'tcp://host:8786', got {self.scheduler!r}")
        if not isinstance(self.dashboard, bool):
            raise ValidationError(f"dashboard: expected True or False, got {self.dashboard!r}")
        for name in ("connect_options", "fields"):
            v = getattr(self, name)
            if v is not None and not isinstance(v, dict):
                raise ValidationError(f"{name}: expected a dict, got {type(v).__name__}")

    @classmethod
    def parse(cls, value) -> "StudyOptions":
        """A :class:`StudyOptions` from itself or None (the defaults).

        Parameters
        ----------
        value : StudyOptions or None

        Returns
        -------
        StudyOptions
        """
        if value is None:
            return cls()
        if not isinstance(value, cls):
            raise ValidationError(f"study: expected StudyOptions, got {type(value).__name__}")
        return value

    def client_context(self):
        """:func:`~krasovskii._studies.cluster.study_client` of these options."""
        from .cluster import study_client
        return study_client(self.client, scheduler=self.scheduler, dashboard=self.dashboard,
                            **(self.connect_options or {}))
