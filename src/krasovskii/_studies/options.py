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
        None (default): the ``scheduler``, else an embedded cluster or none as ``mode``
        says; ``"serial"``: no Dask, in this process.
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
    mode : {"auto", "serial", "threads", "processes"}
        Where the study runs when neither ``client`` nor ``scheduler`` is given:
        ``"auto"`` (default) chooses serial or worker processes by the size of the job
        and the free cores (:mod:`krasovskii._studies.placement`; ``threads`` or
        ``processes`` in ``connect_options`` are an explicit choice and win);
        ``"serial"`` in this process; ``"threads"`` an in-process LocalCluster;
        ``"processes"`` a LocalCluster of worker processes on 127.0.0.1.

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
    mode: str = "auto"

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
        self._check_mode()

    def _check_mode(self):
        from .placement import MODES
        name = (self.fields or {}).get("mode", "mode")
        if not isinstance(self.mode, str) or self.mode not in MODES:
            raise ValidationError(f"{name}: expected one of {', '.join(MODES)}, "
                                  f"got {self.mode!r}")
        if self.mode == "auto":
            return
        given = [what for what, on in (
            ("client", self.client is not None and not (self.client == "serial"
                                                        and self.mode == "serial")),
            ("scheduler", self.scheduler is not None),
            ("processes", self.mode != "processes"
             and bool((self.connect_options or {}).get("processes")))) if on]
        if given:
            raise ValidationError(f"{name}: {self.mode!r} conflicts with {given[0]} (give "
                                  "one of them)")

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
        """:func:`~krasovskii._studies.cluster.study_client` of these options: a context
        giving ``get(placement=None)``, the client a study runs on (``placement``, a
        :class:`~krasovskii._studies.placement.Placement` from :meth:`placement`, says
        serial, threads or processes and how many workers)."""
        from .cluster import study_client
        return study_client(self.client, scheduler=self.scheduler, dashboard=self.dashboard,
                            **(self.connect_options or {}))

    def placement(self, points: int, cost_per_point_s: float, *, tasks: int = None):
        """Where a study of ``points`` points (``tasks`` chunks) runs, and why.

        What these options ask wins: a client, a scheduler, ``mode``, or ``threads`` /
        ``processes`` in ``connect_options``; else (``mode="auto"``) the rule
        :func:`~krasovskii._studies.placement.choose_mode` on the estimated cost and the
        free cores.

        Parameters
        ----------
        points : int
            Points left to compute.
        cost_per_point_s : float
            Estimated serial seconds per point
            (:func:`~krasovskii._studies.placement.cost_per_point`).
        tasks : int, optional
            The chunks to run (default ``points``).

        Returns
        -------
        Placement
        """
        from .placement import (Placement, choose_mode, free_cores, spawn_safe,
                                workers_for)
        free = free_cores()
        tasks = int(points) if tasks is None else int(tasks)
        names = self.fields or {}
        connect = self.connect_options or {}
        threads, processes = connect.get("threads"), bool(connect.get("processes"))

        def asked(mode, what, workers=None):
            return Placement(mode, f"asked for: {what}", free, int(points), workers)
        if self.client is not None:
            if self.client == "serial":
                return asked("serial", names.get("client", "client='serial'"))
            return asked("client", "a Dask client given")
        if self.scheduler is not None:
            return asked("scheduler", f"{names.get('scheduler', 'scheduler')} "
                                      f"{self.scheduler}")
        mode_name = names.get("mode", "mode")
        if self.mode == "serial":
            return asked("serial", names.get("serial", f"{mode_name}='serial'"))
        if self.mode == "processes" or processes:
            n = int(threads) if threads else workers_for(free, max(tasks, 1))
            what = (names.get("processes", "processes=True") if processes
                    else f"{mode_name}='processes'")
            return asked("processes", what, n)
        if self.mode == "threads" or threads:
            from .cluster import machine_threads
            name = names.get("threads", "threads")
            what = (f"{name}{' ' if name.startswith('--') else '='}{threads}" if threads
                    else f"{mode_name}='threads'")
            return asked("threads", what, int(threads or machine_threads()))
        mode, reason = choose_mode(points, cost_per_point_s, free, tasks=tasks,
                                   spawn_ok=spawn_safe())
        return Placement(mode, reason, free, int(points),
                         workers_for(free, tasks) if mode == "processes" else None)
