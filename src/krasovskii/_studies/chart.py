"""2-D stability charts: the spectral abscissa and LMI certificates on a (r, parameter) grid.

The grid r_1..r_N x p_1..p_M is cut into chunks; each chunk is one task (on Dask, or
serial).  A chunk builds, for each parameter value it holds, the system once and -- for the
LMI judge -- compiles its stability program (49) + (52) once, then evaluates every delay of
the chunk: no judge object is shared between threads, and nothing is compiled per point.

Variables of the chart (dimensions ``r`` and the parameter's name, e.g. ``A1[0,0]``):

``abscissa`` (float64)
    max Re s over the characteristic roots (the spectral judge); NaN where the roots could
    not be certified complete (read: not known to be stable) or where the spectral judge
    was not asked for.
``certified`` (bool)
    The LMIs (49) + (52) are feasible *and* every block re-checked in float64 (the LMI
    judge).  False where not certified or not computed; with ``judge="both"`` the LMIs
    are only tried where the abscissa is not >= 0 (a certificate there is impossible).
``degree`` (int8)
    The degree of the (Legendre-augmented) functional that certified the cell: the one
    asked for (``degree=N``), or the smallest d <= ``max_degree`` that certified it
    (``degree="auto"``); -1 where no certificate.  Degree 0 is the paper's functional.
"""

from __future__ import annotations

import inspect
import json
import time
from dataclasses import dataclass

import numpy as np

from .. import _limits as limits
from .._threads import single_threaded_blas
from .._errors import ValidationError
from .._model.system import DelaySystem
from .._serial import JsonLayout, Serialised
from .._status import Status, raise_unless
from .cluster import require_dependencies, run_chunks
from .options import StudyOptions
from .placement import cost_per_point
from .spec import ParamEntry, check_gain, parse_entry
from .store import Layout, Variable, open_store, spec_hash

__all__ = ["stability_chart", "chart_study", "ChartRun", "JUDGES", "chart_chunk",
           "degree_available"]

JUDGES = ("spectral", "lmi", "both")

#: points per chunk by judge (a chunk takes ~0.5-1 s on one core)
CHUNK_POINTS = {"spectral": 400, "lmi": 50, "both": 100}

VARIABLES = (
    Variable("abscissa", "float64", np.nan,
             "spectral abscissa max Re s of the characteristic roots (NaN: not known)"),
    Variable("certified", "bool", False,
             "LMIs (49)+(52) feasible and every block re-checked in float64"),
    Variable("degree", "int8", -1,
             "smallest degree of the functional that certified the cell (-1: none)"),
)


def degree_available() -> bool:
    """True when the LMI layer takes a ``degree`` (the Legendre-augmented functional)."""
    from .._tasks.stability import StabilityTest
    return "degree" in inspect.signature(StabilityTest).parameters


def _check_degree(degree, judge, field="degree"):
    """The degrees tried per cell, in order: ``(N,)`` for a fixed degree, ``(0, ..., D)``
    for ``"auto"`` with the cap D (the same :class:`DegreePolicy` as every task)."""
    from .._tasks.options import DegreePolicy
    if isinstance(degree, np.integer):
        degree = int(degree)
    try:
        policy = DegreePolicy.parse(degree)
    except ValidationError as exc:
        raise ValidationError(f"{field}: {exc}".replace(f"{field}: degree: ", f"{field}: ")) \
            from None
    degrees = tuple(range(policy.max_degree + 1)) if policy.auto else (int(policy.degree),)
    if max(degrees) > 0 and judge == "spectral":
        raise ValidationError(f"{field}: a degree applies to the LMI judge; use judge 'lmi' "
                              "or 'both'")
    if max(degrees) > 0 and not degree_available():
        raise ValidationError(f"{field}: degree > 0 is not available in this version (the "
                              "LMI layer has only the paper's functional, degree 0)")
    return degrees


@dataclass(frozen=True)
class ChartTask:
    """One chunk of a chart: everything a worker needs (picklable, no compiled state)."""

    index: int
    system: DelaySystem
    entry: ParamEntry
    gain: object
    rs: np.ndarray
    ps: np.ndarray
    judge: str
    degrees: tuple
    solver: str
    lifted: bool


def chart_chunk(task: ChartTask) -> dict:
    """Evaluate one chunk: returns its index, the three arrays and the seconds spent."""
    if task.lifted:
        with limits.lifted():
            return _chart_chunk(task)
    return _chart_chunk(task)


def _chart_chunk(task: ChartTask) -> dict:
    from .._tasks.checks import spectral_check
    from .._tasks.degree import search_degrees
    t0 = time.perf_counter()
    nr, npar = len(task.rs), len(task.ps)
    absc = np.full((nr, npar), np.nan)
    cert = np.zeros((nr, npar), dtype=bool)
    deg = np.full((nr, npar), -1, dtype=np.int8)
    for j, p in enumerate(task.ps):
        system = task.entry.system_at(task.system, float(p), task.gain)
        tests = {}  # degree -> StabilityTest, compiled once per chunk and parameter value

        def test_at(d, system=system, tests=tests):
            if d not in tests:
                tests[d] = _stability_test(system, d, task.solver)
            return tests[d]
        for i, r in enumerate(task.rs):
            r = float(r)
            if task.judge != "lmi":  # NaN when unknown (incomplete roots, a limit, ...)
                absc[i, j] = spectral_check(system, r).abscissa
            if task.judge == "spectral" or absc[i, j] >= 0:
                continue
            found = search_degrees(None, system, lambda d: (d, test_at(d)(r).feasible),
                                   done=lambda got: got[1], degrees=task.degrees)
            if found.found:  # the smallest degree that certified
                cert[i, j], deg[i, j] = True, found.best[0]
    return {"index": task.index, "abscissa": absc, "certified": cert, "degree": deg,
            "seconds": time.perf_counter() - t0}


def _stability_test(system, degree, solver):
    from .._tasks.stability import StabilityTest
    if degree:
        return StabilityTest(system, solver=solver, degree=degree)
    return StabilityTest(system, solver=solver)


def _spectral_count(test):
    """The number of points whose abscissa passes ``test`` (None for the LMI judge)."""
    return lambda run: (None if run.judge == "lmi" else
                        int(np.sum(test(run.dataset["abscissa"].values))))


@dataclass(frozen=True, eq=False)
class ChartRun(Serialised):
    """A computed chart and how it was computed.

    Attributes
    ----------
    dataset : xarray.Dataset
        Coordinates ``r`` and the parameter; variables ``abscissa``, ``certified``,
        ``degree`` (see the module docstring).
    store : str or None
        The zarr directory, when one was used.
    points, chunks_computed, chunks_reused : int
        Grid points; chunks computed by this run; chunks found done in the store.
    wall_time_s : float
        This run's time (cluster start-up included).
    placement : Placement or None
        Where the chunks ran and why (:class:`~krasovskii._studies.placement.Placement`;
        the JSON key ``placement``).
    """

    dataset: object
    store: object
    points: int
    chunks_computed: int
    chunks_reused: int
    wall_time_s: float
    judge: str
    param: str
    placement: object = None

    _json = JsonLayout(omit=("dataset",), extra={
        "stable_points": _spectral_count(lambda a: a < 0),
        "unknown_points": _spectral_count(np.isnan),
        "certified_points": lambda run: int(np.sum(run.dataset["certified"].values))})

    @property
    def status(self) -> Status:
        """COMPUTED (every point decided: a map, no claim of its own) or UNKNOWN (a
        spectral point whose stability is unknown, abscissa NaN)."""
        if self.judge != "lmi" and bool(np.any(np.isnan(self.dataset["abscissa"].values))):
            return Status.UNKNOWN
        return Status.COMPUTED

    @property
    def why(self) -> str:
        """Empty, or how many points are unknown."""
        if self.status == Status.UNKNOWN:
            k = int(np.sum(np.isnan(self.dataset["abscissa"].values)))
            return f"{k} of {int(self.points)} point(s) of unknown stability"
        return ""

    def raise_for_status(self):
        """Return self when COMPUTED, else raise :class:`~krasovskii._errors.ResultError`."""
        return raise_unless(self, (Status.COMPUTED,))

    def __str__(self) -> str:
        d = self.to_dict()
        ds = self.dataset
        rs, ps = ds["r"].values, ds[self.param].values
        lines = [f"Stability chart over r in [{rs[0]:g}, {rs[-1]:g}] ({rs.size} points) x "
                 f"{self.param} in [{ps[0]:g}, {ps[-1]:g}] ({ps.size} points), "
                 f"judge: {self.judge}", "-" * 60]
        if self.judge != "lmi":
            lines.append(f"  stable (abscissa < 0):  {d['stable_points']} of {d['points']} "
                         f"points ({d['unknown_points']} unknown)")
        if self.judge != "spectral":
            lines.append(f"  LMI certified:          {d['certified_points']} points")
        lines.append(f"  chunks: {d['chunks_computed']} computed, {d['chunks_reused']} reused"
                     f"   wall time: {d['wall_time_s']:.2f} s")
        if self.placement is not None:
            lines.append(self.placement.line())
        if self.store:
            lines.append(f"  store: {self.store}")
        return "\n".join(lines)


def _grid(values, name, field):
    try:
        v = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValidationError(f"{field}: expected a sequence of numbers for {name}") from None
    if v.size == 0 or not np.all(np.isfinite(v)):
        raise ValidationError(f"{field}: expected finite numbers for {name}")
    return v


def _default_chunks(judge, nr, npar):
    target = CHUNK_POINTS[judge]
    cr = min(nr, target)
    return cr, max(1, min(npar, target // cr))


def _spec(system, entry, gain, rs, ps, judge, degree, solver, chunks):
    basis = system.basis
    return {"study": "stability chart", "format": 1,
            "system": system.to_dict(),
            "basis": {"M": np.asarray(basis.M).tolist(), "m0": np.asarray(basis.m0).tolist()},
            "r": rs.tolist(), "param": entry.name, "values": ps.tolist(),
            "gain": None if gain is None else np.asarray(gain).tolist(),
            "judge": judge, "solver": solver, "chunks": list(chunks),
            # a fixed degree N as before; "auto" with the cap D (the degrees 0..D tried)
            "degree": degree[0] if len(degree) == 1 else f"auto<={degree[-1]}"}


def chart_study(system: DelaySystem, delays, param, values, *, judge: str = "spectral",
                gain=None, degree=0, solver=None, study: StudyOptions = None,
                progress: bool = False) -> ChartRun:
    """Compute (or resume) a stability chart; see :func:`stability_chart`.

    ``study`` (:class:`~krasovskii._studies.options.StudyOptions`) chooses the cluster,
    the store, the chunks and the names of the fields in error messages (the command line
    names its flags).

    Returns
    -------
    ChartRun
        The Dataset and the run's counts (chunks computed and reused, wall time).
    """
    t0 = time.perf_counter()
    require_dependencies()
    from .._tasks.options import SolverOptions
    study, solver = StudyOptions.parse(study), SolverOptions.parse(solver).name
    store, chunks = study.store, study.chunks
    f = {"param": "param", "delays": "delays", "values": "values", "grid": "grid",
         "gain": "gain", "degree": "degree", "store": "store", **(study.fields or {})}
    if not isinstance(system, DelaySystem):
        raise ValidationError(f"system: expected a DelaySystem, got {type(system).__name__}")
    if judge not in JUDGES:
        raise ValidationError(f"judge: expected one of {', '.join(JUDGES)}, got {judge!r}")
    degrees = _check_degree(degree, judge, f["degree"])
    entry = parse_entry(param, f["param"])
    gain = check_gain(system, gain, f["gain"])
    entry.check(system, gain, f["param"])
    rs = _grid(delays, "r", f["delays"])
    if np.any(rs <= 0):
        raise ValidationError(f"{f['delays']}: expected delays r > 0")
    limits.check("delay", float(np.max(rs)), f["delays"])
    ps = _grid(values, entry.name, f["values"])
    limits.check("chart_points", rs.size * ps.size, f["grid"],
                 shown=f"{rs.size} x {ps.size} = {rs.size * ps.size}")
    if judge != "spectral":  # the LMI program of the base system: its limits fire here
        from .._tasks.degree import fit_largest
        base = entry.system_at(system, float(ps[0]), gain)
        fit_largest(degrees, lambda d: _stability_test(base, d, solver))
    chunks = _default_chunks(judge, rs.size, ps.size) if chunks is None else chunks
    if not isinstance(chunks, tuple) or len(chunks) != 2:
        raise ValidationError(f"chunks: expected two positive integers, got {chunks!r}")
    chunks = (min(int(chunks[0]), rs.size), min(int(chunks[1]), ps.size))
    layout = Layout((rs.size, ps.size), chunks)
    spec = _spec(system, entry, gain, rs, ps, judge, degrees, solver, chunks)
    attrs = {"study": "stability chart", "judge": judge, "param": entry.name,
             "degree_max": max(degrees), "spec_sha256": spec_hash(spec),
             "spec": json.dumps(spec, sort_keys=True)}
    with study.client_context() as get_client:  # a scheduler: reached first
        st = open_store(store, layout, ("r", entry.name), VARIABLES,
                        {"r": rs, entry.name: ps}, attrs, field=f["store"])
        todo = [k for k in range(layout.count) if not st.done[k]]
        reused = layout.count - len(todo)
        lifted = limits.is_lifted()
        tasks = [ChartTask(k, system, entry, gain, rs[layout.region(k)[0]],
                           ps[layout.region(k)[1]], judge, degrees, solver, lifted)
                 for k in todo]

        def write(res):
            st.write(res["index"], {name: res[name]
                                    for name in ("abscissa", "certified", "degree")})

        left = sum(t.rs.size * t.ps.size for t in tasks)
        where = study.placement(left, _cost(system, judge, degrees, float(np.max(rs))),
                                tasks=len(tasks))
        if tasks:
            with single_threaded_blas():
                run_chunks(get_client(where), chart_chunk, tasks, write, progress=progress,
                           label="chart")
    return ChartRun(dataset=st.dataset(), store=None if store is None else str(store),
                    points=int(rs.size * ps.size), chunks_computed=len(tasks),
                    chunks_reused=reused, wall_time_s=time.perf_counter() - t0, judge=judge,
                    param=entry.name, placement=where)


def _cost(system, judge, degrees, r):
    """Estimated serial seconds per cell (:func:`~krasovskii._studies.placement.cost_per_point`)."""
    try:
        terms = len(system.discrete_terms(r)) + len(system.distributed_terms(r))
    except Exception:  # noqa: BLE001 -- an estimate only: the judges report real errors
        terms = 1
    return cost_per_point(judge, system.n, degree=max(degrees), terms=terms)


def stability_chart(system: DelaySystem, delays, param, values, *, judge: str = "spectral",
                    gain=None, degree=0, solver=None, study: StudyOptions = None,
                    progress: bool = False):
    """The stability chart of ``system`` over delays x values of one matrix entry.

    Parameters
    ----------
    system : DelaySystem
        The open loop (eq 1).
    delays : array_like
        The delays r > 0 (the first dimension).
    param : str or ParamEntry
        The entry varied, ``"A1[0,0]"`` or a gain entry ``"K[0,1]"`` (the second dimension).
    values : array_like
        Its values.
    judge : {"spectral", "lmi", "both"}
        Characteristic roots, the LMIs (49) + (52), or both.
    gain : (p, n) array_like, optional
        Analyse the closed loop under u = K x (the base K for a gain entry; 0 by default).
    degree : int, "auto" or DegreePolicy
        The degree of the augmented functional (needs the LMI judge), as in every task:
        an integer N is exactly N; ``"auto"`` (or ``DegreePolicy("auto", max_degree=D)``)
        tries 0, 1, ... D per cell and reports the smallest that certified it.
    solver : SolverOptions or str, optional
        The LMI judge's solver (its name; :class:`~krasovskii._tasks.options.SolverOptions`).
    study : StudyOptions, optional
        Where and how the chart runs (:class:`~krasovskii._studies.options.StudyOptions`):
        the client (None: serial or worker processes by the size of the job, or what
        ``mode`` asks; ``"serial"``), the zarr store (chunks written as they finish; a second call with
        the same arguments computes only the chunks missing), the points per chunk along
        r and along the parameter.
    progress : bool
        A progress bar of the chunks on a terminal (stderr).

    Returns
    -------
    xarray.Dataset
        Coordinates ``r`` and the parameter; variables ``abscissa``, ``certified``,
        ``degree`` (see :mod:`krasovskii._studies.chart`).

    Examples
    --------
    >>> ds = stability_chart(system, np.linspace(0.01, 2.6, 400), "A1[0,0]",
    ...                      np.linspace(0.195, 0.595, 101))     # doctest: +SKIP
    >>> ds.abscissa.sel({"A1[0,0]": 0.395}, method="nearest")    # doctest: +SKIP
    """
    return chart_study(system, delays, param, values, judge=judge, gain=gain, degree=degree,
                       solver=solver, study=study, progress=progress).dataset

