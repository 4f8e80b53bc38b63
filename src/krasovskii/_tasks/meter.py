"""What a task spent: its SDP solves and the wall time of each phase.

``with metered() as m: synthesize(...)`` counts the solves made in that context
(:func:`~krasovskii._lmi.solve.count_solves`, a context variable: threads count their
own) and the seconds of the phases the task marks with :func:`phase` ("floors",
"design", "tuning", "analysis", "judges", "proof", ...).  Phases are exclusive: a phase
entered inside another pauses the outer one, so the phase times add up to at most the
total (:meth:`WorkMeter.to_dict` adds the rest as "other").  A :func:`span` is inclusive
(the whole degree search, say, with the phases inside it) and is reported beside them.
Without an entered meter, :func:`phase` and :func:`span` cost one context-variable lookup.
"""

from __future__ import annotations

import contextvars
import threading
import time
from contextlib import contextmanager

from .._lmi.solve import count_solves

__all__ = ["WorkMeter", "metered", "phase", "span"]

_METER: contextvars.ContextVar = contextvars.ContextVar("krasovskii_work_meter", default=None)


class WorkMeter:
    """The solves and phase times of the work done while it is entered.

    Attributes
    ----------
    solver_calls : int
        SDP solves made (every call of the solve front).
    solver_time_s : float
        Seconds inside those solves.
    wall_time_s : float
        Seconds from entering to leaving (so far, while entered).
    phase_times_s : dict
        Seconds per phase name (exclusive; see the module).
    span_times_s : dict
        Seconds per span name (inclusive).
    """

    def __init__(self):
        self._counter = count_solves()
        self._lock = threading.Lock()
        self._times = {}
        self._spans = {}
        self._stack = []  # [name, started] of the open phases, innermost last
        self._t0 = self._t1 = None
        self._token = None

    @property
    def solver_calls(self) -> int:
        return self._counter.calls

    @property
    def solver_time_s(self) -> float:
        return self._counter.solver_time_s

    @property
    def wall_time_s(self) -> float:
        if self._t0 is None:
            return 0.0
        return (time.perf_counter() if self._t1 is None else self._t1) - self._t0

    @property
    def phase_times_s(self) -> dict:
        with self._lock:
            return dict(self._times)

    @property
    def span_times_s(self) -> dict:
        with self._lock:
            return dict(self._spans)

    def _add_span(self, name, seconds):
        with self._lock:
            self._spans[name] = self._spans.get(name, 0.0) + seconds

    def _enter_phase(self, name):
        now = time.perf_counter()
        with self._lock:
            if self._stack:  # pause the outer phase
                outer = self._stack[-1]
                self._times[outer[0]] = self._times.get(outer[0], 0.0) + now - outer[1]
            self._stack.append([name, now])

    def _exit_phase(self):
        now = time.perf_counter()
        with self._lock:
            name, started = self._stack.pop()
            self._times[name] = self._times.get(name, 0.0) + now - started
            if self._stack:  # resume the outer one
                self._stack[-1][1] = now

    def __enter__(self) -> "WorkMeter":
        self._counter.__enter__()
        self._token = _METER.set(self)
        self._t0, self._t1 = time.perf_counter(), None
        return self

    def __exit__(self, *exc) -> None:
        self._t1 = time.perf_counter()
        _METER.reset(self._token)
        self._counter.__exit__(*exc)

    def to_dict(self) -> dict:
        """``{"solver_calls", "phase_times_s"}`` (the CLI's JSON keys): the exclusive
        phases, ``"other"`` (the rest of the wall time), ``"total"`` and the spans."""
        times = self.phase_times_s
        total = self.wall_time_s
        times["other"] = max(0.0, total - sum(times.values()))
        times["total"] = total
        times.update(self.span_times_s)
        return {"solver_calls": int(self.solver_calls),
                "phase_times_s": {k: round(v, 4) for k, v in times.items()}}


def metered() -> WorkMeter:
    """A fresh meter of SDP solves and phase times, to enter (``with metered() as m``).

    Returns
    -------
    WorkMeter
        Counts while entered, in this context only (threads count their own).

    Examples
    --------
    >>> problem = kr.read_system_file(kr.example_path("example_4_2_1")).problem
    >>> with kr.metered() as m:
    ...     res = kr.synthesize(problem, 1.0)
    >>> m.solver_calls >= 2, "design" in m.phase_times_s
    (True, True)
    """
    return WorkMeter()


@contextmanager
def phase(name: str):
    """Charge the enclosed wall time to phase ``name`` of this context's meter (if any)."""
    m = _METER.get()
    if m is None:
        yield
        return
    m._enter_phase(name)
    try:
        yield
    finally:
        m._exit_phase()


@contextmanager
def span(name: str):
    """Charge the enclosed wall time to span ``name`` (inclusive: phases inside it run on)."""
    m = _METER.get()
    if m is None:
        yield
        return
    t0 = time.perf_counter()
    try:
        yield
    finally:
        m._add_span(name, time.perf_counter() - t0)
