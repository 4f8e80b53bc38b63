"""Robustness populations: admissible Delta sampled, each closed loop judged (eq 54).

For samples k = 0 .. N-1 (the samplers of :mod:`krasovskii._studies.sampling`) the
perturbed system (54) is closed under u = K x and judged independently of the LMIs:

* its spectral abscissa (characteristic roots), and
* its true L2 gain sup_w sigma_max G(i w) of w -> z (:func:`krasovskii._judges.frequency.l2_gain`),
  whose search includes the limit w -> infinity, sigma_max(D2(Delta)) (``feedthrough``).

Beside the population: the certified robust gamma of the same K over the whole set, by
the LMIs (49), (67), (59) (Remark 9), and the worst admissible feedthrough (a floor under
the worst L2 gain of the set).  A sound certificate has every sample's gain below it.

Samples are computed in chunks on Dask and written to the store as they finish; the Delta
of every sample are stored with it, so the worst one is rebuilt from the store alone.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, replace

import numpy as np

from .. import _limits as limits
from .._threads import single_threaded_blas
from .._validate import as_matrix, as_positive
from .._errors import ValidationError
from .._model.system import DelaySystem
from .._serial import JsonLayout, Serialised
from .._status import Status, raise_unless
from .cluster import require_dependencies, run_chunks
from .options import StudyOptions
from .placement import cost_per_point
from .sampling import feedthrough_supremum, geometry, sample_deltas
from .store import Layout, Variable, open_store, spec_hash

__all__ = ["monte_carlo", "MonteCarloResult", "QUANTILES", "STATUS_CODES"]

#: quantile levels reported (each quantile is a sample value: numpy method "higher")
QUANTILES = (0.01, 0.05, 0.25, 0.5, 0.75, 0.95, 0.99)
#: status of :class:`~krasovskii._judges.frequency.L2GainResult` -> stored code
STATUS_CODES = {"ok": 0, "unstable": 1, "stability unknown": 2, "no channel": 3,
                "tail uncertain": 4, "no root verified": 5, "failed": 6}
SAMPLES_PER_CHUNK = 8


@dataclass(frozen=True)
class SampleTask:
    """Samples start .. stop-1 (picklable)."""

    index: int
    system: DelaySystem
    uncertainty: object
    K: np.ndarray
    r: float
    seed: int
    start: int
    stop: int
    boundary: bool
    lifted: bool

    def __call__(self):
        from .._judges.frequency import l2_gain
        t0 = time.perf_counter()
        geos = [geometry(b) for b in self.uncertainty.blocks]
        n = self.stop - self.start
        out = {name: np.full(n, np.nan) for name in ("abscissa", "l2_gain", "feedthrough",
                                                      "peak_frequency")}
        out["status"] = np.zeros(n, dtype=np.int8)
        deltas = [np.zeros((n,) + g.shape) for g in geos]
        for i, k in enumerate(range(self.start, self.stop)):
            ds = sample_deltas(geos, self.seed, k, boundary=self.boundary)
            closed = self.uncertainty.perturbed(self.system, ds).closed_loop(self.K)
            out["feedthrough"][i] = np.linalg.norm(closed.D2, 2)
            try:
                res = l2_gain(closed, self.r)
            except (KeyboardInterrupt, SystemExit):
                raise
            except Exception:  # noqa: BLE001 -- a judge that cannot answer: unknown
                out["l2_gain"][i], out["status"][i] = np.inf, STATUS_CODES["failed"]
                continue
            out["abscissa"][i], out["l2_gain"][i] = res.abscissa, res.gain
            out["peak_frequency"][i] = res.peak_frequency
            out["status"][i] = STATUS_CODES.get(res.status, STATUS_CODES["failed"])
            for j, d in enumerate(ds):
                deltas[j][i] = d
        for j, d in enumerate(deltas):
            out[_delta_name(j, self.uncertainty.blocks[j])] = d
        return {"kind": "samples", "index": self.index, "values": out,
                "seconds": time.perf_counter() - t0}


@dataclass(frozen=True)
class GammaTask:
    """The certified robust gamma of K over the set: LMIs (49), (67), (59)."""

    system: DelaySystem
    uncertainty: object
    K: np.ndarray
    r: float
    solver: str
    lifted: bool
    degree: object = None  # a DegreePolicy (None: degree 0)

    def __call__(self):
        from .._model.supply import SupplyRate
        from .._tasks.dissipativity import analyze_robust_dissipativity
        if not self.system.single_delay:  # the robust LMIs refuse several delays: the
            from .._judges.frequency import l2_gain  # samples still run, gamma is NaN
            nominal = l2_gain(self.system.closed_loop(self.K), self.r)
            return {"kind": "gamma", "gamma": math.nan, "degree": 0,
                    "nominal": float(nominal.gain)}
        res = analyze_robust_dissipativity(
            self.system, self.r, self.uncertainty, K=self.K, supply=SupplyRate.l2_gain(),
            solver=self.solver, degree=self.degree)
        gamma = res.gamma if (res.certified and res.gamma is not None) else math.nan
        return {"kind": "gamma", "gamma": gamma, "degree": int(res.degree),
                "nominal": math.nan if res.l2_gain is None else res.l2_gain}


def _run(task):
    if task.lifted:
        with limits.lifted():
            return task()
    return task()


def _delta_name(j, block):
    return f"delta{j + 1}_{block.on}"


@dataclass(frozen=True, eq=False)
class MonteCarloResult(Serialised):
    """A robustness population and its summary.

    Attributes
    ----------
    dataset : xarray.Dataset
        Dimension ``sample``: ``abscissa`` (NaN: unknown), ``l2_gain`` (inf: unstable or
        not known to be stable; "tail uncertain" gains are lower bounds),
        ``feedthrough`` (sigma_max of the perturbed D2, the w -> inf limit of the gain),
        ``peak_frequency`` (inf: the limit), ``status`` (:data:`STATUS_CODES`) and the
        Delta of every block (``delta1_A1``, ...).
    worst_l2_gain, worst_abscissa : float
        The largest over the samples.
    worst_sample : int
        The sample with the largest gain (an unstable one: the largest abscissa).
    not_stable_samples : int
        Samples unstable or not known to be stable (gain inf).
    quantiles, abscissa_quantiles : dict
        Level (as a string) -> sample value, levels :data:`QUANTILES`.
    certified_gamma : float
        The certified robust gamma of K (NaN: not certified, or a system with several
        delays, which the robust LMIs do not handle yet; the samples are computed).
    certified_degree : int
        The Legendre degree of the LMIs that certified it.
    feedthrough_sup : float or None
        The worst admissible feedthrough (None when not computable: F != 0 on D2).
    nominal_l2_gain : float
        The L2 gain of the nominal closed loop.
    worst_system : DelaySystem
        The perturbed closed loop of the worst sample (its reproducer).
    placement : Placement or None
        Where the chunks ran and why (:class:`~krasovskii._studies.placement.Placement`;
        the JSON key ``placement``).
    """

    dataset: object
    samples: int
    boundary: bool
    seed: int
    r: float
    K: np.ndarray
    worst_l2_gain: float
    worst_abscissa: float
    worst_sample: int
    quantiles: dict
    abscissa_quantiles: dict
    not_stable_samples: int
    certified_gamma: float
    feedthrough_sup: object
    nominal_l2_gain: float
    worst_system: DelaySystem
    worst_deltas: list
    store: object
    chunks_computed: int
    chunks_reused: int
    wall_time_s: float
    certified_degree: int = 0
    placement: object = None

    _json = JsonLayout(omit=("dataset", "worst_system", "worst_deltas"))

    def _codes(self):
        return np.asarray(self.dataset["status"].values)

    @property
    def status(self) -> Status:
        """COMPUTED (every sample's gain computed: status "ok" or "no channel"), UNSTABLE
        (some sample has a verified root with Re s >= 0) or UNKNOWN (otherwise)."""
        codes = self._codes()
        if np.any(codes == STATUS_CODES["unstable"]):
            return Status.UNSTABLE
        if np.all(np.isin(codes, (STATUS_CODES["ok"], STATUS_CODES["no channel"]))):
            return Status.COMPUTED
        return Status.UNKNOWN

    @property
    def why(self) -> str:
        """Empty, or how many samples are unstable or undecided."""
        codes = self._codes()
        names = {v: k for k, v in STATUS_CODES.items()}
        bad = [c for c in codes.tolist() if names.get(c) not in ("ok", "no channel")]
        if not bad:
            return ""
        counts = {names.get(c, str(c)): bad.count(c) for c in sorted(set(bad))}
        return ", ".join(f"{n} sample(s) {k}" for k, n in counts.items())

    def raise_for_status(self):
        """Return self when COMPUTED, else raise :class:`~krasovskii._errors.ResultError`."""
        return raise_unless(self, (Status.COMPUTED,))

    def __str__(self) -> str:
        def f(x):
            return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.6g}"
        kind = "boundary" if self.boundary else "uniform"
        lines = [f"Monte Carlo: {self.samples} {kind} samples of the uncertainty set at "
                 f"r = {self.r:g} (seed {self.seed})", "-" * 60,
                 f"  worst L2 gain              {f(self.worst_l2_gain)}  (sample "
                 f"{self.worst_sample})",
                 f"  worst spectral abscissa    {f(self.worst_abscissa)}",
                 f"  unstable or unknown        {self.not_stable_samples}",
                 "  L2 gain quantiles          " + "  ".join(
                     f"{k}: {f(v)}" for k, v in self.quantiles.items()),
                 f"  certified robust gamma     {f(self.certified_gamma)}  (LMIs (49), (67), "
                 "(59)" + ("" if math.isnan(self.certified_gamma)
                           else f", degree {self.certified_degree}") + ")"
                 + ("" if self.worst_system.single_delay else
                    "  not available: the robust LMIs do not handle several delays yet"),
                 f"  worst admissible feedthrough (w -> inf)  {f(self.feedthrough_sup)}",
                 f"  nominal closed-loop L2 gain {f(self.nominal_l2_gain)}",
                 f"  chunks: {self.chunks_computed} computed, {self.chunks_reused} reused   "
                 f"wall time: {self.wall_time_s:.2f} s"]
        if self.placement is not None:
            lines.append(self.placement.line())
        if self.store:
            lines.append(f"  store: {self.store}")
        return "\n".join(lines)


def _quantiles(x):
    return {f"{q:g}": float(np.quantile(x, q, method="higher")) for q in QUANTILES}


def monte_carlo(problem, r: float = None, *, K=None, samples: int, boundary: bool = False,
                seed: int = 0, solver=None, degree=0, study: StudyOptions = None,
                progress: bool = False) -> MonteCarloResult:
    """A Monte Carlo population of the closed loop under u = K x over the set (56).

    Parameters
    ----------
    problem : Problem
        The open loop and the blocks (54)-(56) of its uncertainty
        (:class:`~krasovskii._tasks.options.Problem`, e.g. a system file's ``.problem``).
    r : float, optional
        The delay; default the problem's.
    K : (p, n) array_like, optional
        The gain (default 0: the open loop).
    samples : int
        N.
    boundary : bool
        Boundary samples (extreme points) instead of uniform ones
        (:mod:`krasovskii._studies.sampling`).
    seed : int
        Sample k uses ``numpy.random.default_rng([seed, k])``.
    solver : SolverOptions or str, optional
        The solver of the robust LMIs (its name counts in the store's specification).
    degree : DegreePolicy, int or "auto"
        Legendre degree of the LMIs that certify the robust gamma beside the samples
        (default 0, the paper's functional; a design made at degree d is certified best at
        d); the policy's ``max_degree`` caps ``"auto"`` (default 6) and its
        ``time_budget`` (seconds) stops it starting new degrees.
    study : StudyOptions, optional
        Where and how it runs (:class:`~krasovskii._studies.options.StudyOptions`): the
        client, the zarr store (resumed), ``chunks`` samples per chunk (default 8), the
        names of the fields in messages.
    progress : bool
        A progress bar of the chunks on a terminal (stderr).

    Returns
    -------
    MonteCarloResult
    """
    t0 = time.perf_counter()
    require_dependencies()
    from .._tasks.options import DegreePolicy, Problem, SolverOptions
    study = StudyOptions.parse(study)
    f = {"samples": "samples", "K": "K", "r": "r", "store": "store", "seed": "seed",
         "degree": "degree", "max_degree": "max_degree", **(study.fields or {})}
    if isinstance(problem, Problem):
        system, uncertainty = problem.system, problem.uncertainty
        r = problem.delay if r is None else r
    elif isinstance(problem, DelaySystem):
        system, uncertainty = problem, None
    else:
        raise ValidationError(f"problem: expected a Problem (a system and its uncertainty), "
                              f"got {type(problem).__name__}")
    if uncertainty is None or not getattr(uncertainty, "blocks", None):
        raise ValidationError("uncertainty: the system has no [[uncertainty]] blocks to sample")
    r = as_positive(r, f["r"])
    limits.check("delay", r, f["r"])
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
        raise ValidationError(f"{f['samples']}: expected a positive integer, got {samples!r}")
    limits.check("montecarlo_samples", int(samples), f["samples"])
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValidationError(f"{f['seed']}: expected an integer >= 0, got {seed!r}")
    K = np.zeros((system.p, system.n)) if K is None else as_matrix(K, f["K"],
                                                                   (system.p, system.n))
    if system.m == 0 or system.q == 0:
        raise ValidationError("system: the L2 gain needs a disturbance B2 and an output "
                              "(C1/C2/C3/D1/D2)")
    solver, policy = SolverOptions.parse(solver).name, DegreePolicy.parse(degree)
    degree, max_degree = policy.degree, policy.max_degree
    chunk = SAMPLES_PER_CHUNK if study.chunks is None else study.chunks
    if not isinstance(chunk, int):
        raise ValidationError(f"chunks: expected one positive integer (samples per chunk), "
                              f"got {chunk!r}")
    store = study.store
    geos = [geometry(b) for b in uncertainty.blocks]  # fails early if a set cannot be sampled
    samples, seed = int(samples), int(seed)
    layout = Layout((samples,), (min(int(chunk), samples),))
    variables = [Variable(n, "float64", np.nan, d) for n, d in (
        ("abscissa", "spectral abscissa of the perturbed closed loop"),
        ("l2_gain", "true L2 gain sup_w sigma_max G(iw) of w -> z (inf: not stable)"),
        ("feedthrough", "sigma_max of the perturbed D2: the limit of the gain as w -> inf"),
        ("peak_frequency", "frequency of the peak (inf: the limit w -> inf)"))]
    variables.append(Variable("status", "int8", -1,
                              "L2 gain status: " + json.dumps(STATUS_CODES)))
    for j, (b, g) in enumerate(zip(uncertainty.blocks, geos)):
        name = _delta_name(j, b)
        variables.append(Variable(name, "float64", np.nan, f"Delta of block {j + 1} (on {b.on})",
                                  extra=((f"{name}_row", g.shape[0]), (f"{name}_col", g.shape[1]))))
    spec = {"study": "monte carlo", "format": 1, "system": system.to_dict(),
            "basis": {"M": np.asarray(system.basis.M).tolist(),
                      "m0": np.asarray(system.basis.m0).tolist()},
            "uncertainty": [{k: np.asarray(getattr(b, k)).tolist() if k != "on" else b.on
                             for k in ("on", "G", "H", "F", "Xi", "Lambda", "Gamma")}
                            for b in uncertainty.blocks],
            "r": r, "K": K.tolist(), "samples": samples, "boundary": bool(boundary),
            "seed": seed, "solver": solver, "chunk": layout.chunks[0]}
    if degree != 0:  # (degree-0 stores keep the hash they had before degrees existed)
        spec["degree"] = degree
        if degree == "auto":  # the cap matters only then (a time budget never: it is a
            spec["max_degree"] = max_degree  # resource, and gamma is computed once)
    attrs = {"study": "monte carlo", "r": r, "boundary": bool(boundary), "seed": seed,
             "sampler": "boundary: Q = polar factor of a Gaussian matrix; uniform: Q uniform "
                        "on ||Q|| <= 1 by rejection; Delta = C + N Q W (studies.sampling)",
             "spec_sha256": spec_hash(spec), "spec": json.dumps(spec, sort_keys=True)}
    with study.client_context() as get_client:  # a scheduler: reached first
        st = open_store(store, layout, ("sample",), variables,
                        {"sample": np.arange(samples, dtype=np.int64)}, attrs,
                        scalars=("certified_gamma", "nominal_l2_gain")
                        + (("certified_degree",) if degree != 0 else ()), field=f["store"])
        lifted = limits.is_lifted()
        todo = [k for k in range(layout.count) if not st.done[k]]
        tasks = []
        if st.get_scalar("certified_gamma") is None:
            tasks.append(GammaTask(system, uncertainty, K, r, solver, lifted, policy))
        for k in todo:
            reg = layout.region(k)[0]
            tasks.append(SampleTask(k, system, uncertainty, K, r, seed, reg.start, reg.stop,
                                    bool(boundary), lifted))

        def write(res):
            if res["kind"] == "gamma":
                st.put_scalar("nominal_l2_gain", res["nominal"])
                if degree != 0:  # before gamma: gamma marks the task done on a resume
                    st.put_scalar("certified_degree", res["degree"])
                st.put_scalar("certified_gamma", res["gamma"])
            else:
                st.write(res["index"], res["values"])

        left = sum(t.stop - t.start for t in tasks if isinstance(t, SampleTask))
        serial = left * cost_per_point("l2_gain", system.n) + (
            cost_per_point("robust_gamma", system.n, degree=max_degree if degree == "auto"
                           else int(degree)) if len(tasks) > len(todo) else 0.0)
        where = study.placement(left, serial / max(1, left), tasks=len(tasks))
        if tasks:
            with single_threaded_blas():
                run_chunks(get_client(where), _run, tasks, write, progress=progress,
                           label="montecarlo")
    ds = st.dataset()
    sup, _ = feedthrough_supremum(system, uncertainty)
    out = _summary(ds, system, uncertainty, K, r, samples, bool(boundary), seed, st, sup,
                   chunks_computed=len(todo), chunks_reused=layout.count - len(todo),
                   wall=time.perf_counter() - t0)
    used = st.get_scalar("certified_degree") if degree != 0 else 0
    return replace(out, certified_degree=int(used or 0), placement=where)


def _summary(ds, system, uncertainty, K, r, samples, boundary, seed, st, sup, *,
             chunks_computed, chunks_reused, wall):
    gains = ds["l2_gain"].values
    absc = ds["abscissa"].values
    bad = ~(np.isfinite(gains))
    if np.any(bad):  # the worst: not stable; among those the largest abscissa
        a = np.where(bad, np.nan_to_num(absc, nan=np.inf), -np.inf)
        worst = int(np.argmax(a))
    else:
        worst = int(np.argmax(gains))
    deltas = [ds[_delta_name(j, b)].values[worst] for j, b in enumerate(uncertainty.blocks)]
    worst_system = uncertainty.perturbed(system, deltas).closed_loop(K)
    finite_a = absc[np.isfinite(absc)]
    return MonteCarloResult(
        dataset=ds, samples=samples, boundary=boundary, seed=seed, r=r, K=K,
        worst_l2_gain=float(np.max(gains)) if not np.any(bad) else math.inf,
        worst_abscissa=float(np.max(absc)) if finite_a.size == absc.size else math.nan,
        worst_sample=worst, quantiles=_quantiles(gains),
        abscissa_quantiles=_quantiles(np.where(np.isfinite(absc), absc, np.inf)),
        not_stable_samples=int(np.sum(bad)), certified_gamma=_nan(st.get_scalar("certified_gamma")),
        feedthrough_sup=sup, nominal_l2_gain=_nan(st.get_scalar("nominal_l2_gain")),
        worst_system=worst_system, worst_deltas=deltas,
        store=None if st.path is None else str(st.path), chunks_computed=chunks_computed,
        chunks_reused=chunks_reused, wall_time_s=wall)


def _nan(x):
    return math.nan if x is None else float(x)
