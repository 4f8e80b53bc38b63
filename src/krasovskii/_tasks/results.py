"""Result types: one frozen dataclass per kind of answer, each with ``to_dict()``.

The LMI results carry their solver facts in one :class:`~krasovskii._lmi.solve.stats.
SolverStats` (``stats``, JSON "solver_stats", built from the flat fields so they never
disagree) and the library's hints in ``hints`` (JSON "hint"); the CLI only renders them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Optional

import numpy as np

from .._lmi.solve.stats import SolverStats
from .._serial import OMIT, JsonLayout, Serialised
from .._status import Status, raise_unless

__all__ = ["Verdict", "AnalysisResult", "DissipativityResult", "format_table", "lmi_status", "lmi_why",
           "CertifiedAnswer"]


class Verdict(str, Enum):
    """The answer to "do the LMIs hold?"."""

    FEASIBLE = "feasible"
    INFEASIBLE = "infeasible"
    INCONCLUSIVE = "inconclusive"

    @property
    def status(self) -> Status:
        """The :class:`~krasovskii._status.Status` of this verdict (a vocabulary, not a
        result: FEASIBLE -> CERTIFIED, INFEASIBLE -> INFEASIBLE, INCONCLUSIVE -> UNKNOWN)."""
        return {Verdict.FEASIBLE: Status.CERTIFIED, Verdict.INFEASIBLE: Status.INFEASIBLE,
                Verdict.INCONCLUSIVE: Status.UNKNOWN}[self]


def lmi_status(verdict, certified, proof) -> Status:
    """PROVED / UNSTABLE from a proof when it settled; else the LMI verdict (FEASIBLE
    without a float64 certificate: UNKNOWN)."""
    if proof is not None:
        if getattr(proof, "status", None) in (Status.PROVED, Status.UNSTABLE):
            return proof.status
    if verdict == Verdict.FEASIBLE and not certified:
        return Status.UNKNOWN
    return verdict.status


class CertifiedAnswer:
    """``status`` and ``raise_for_status`` of an LMI answer without a proof (fields
    ``verdict``, ``certified``): CERTIFIED when certified, INFEASIBLE for an infeasible
    verdict, else UNKNOWN (:func:`lmi_status`).  Mixed into the H2 and estimator results."""

    @property
    def status(self) -> Status:
        """CERTIFIED, INFEASIBLE or UNKNOWN (:func:`lmi_status`)."""
        return lmi_status(self.verdict, self.certified, None)

    def raise_for_status(self):
        """Return self when CERTIFIED, else raise :class:`~krasovskii._errors.ResultError`
        carrying self."""
        return raise_unless(self, (Status.CERTIFIED,))


def lmi_why(message, proof) -> str:
    """The result's message, and the proof's when the proof did not prove it."""
    if proof is None or proof.status == Status.PROVED or not proof.message:
        return message
    return f"{message}; proof: {proof.message}" if message else f"proof: {proof.message}"


def _degrees_tried(value, result):
    """The degrees tried, or the degree used when none was recorded."""
    return [int(d) for d in (value or (result.degree,))]


def _hint(value, result):
    """The hints "; "-joined; the key is left out when there is none."""
    return "; ".join(value) if value else OMIT


def _min_eigenvalue(result):
    """The smallest eigenvalue over the float64 certificate checks (None without checks)."""
    return min((c.min_eigenvalue for c in result.checks), default=None)


#: the JSON layout the three LMI results share: the delay is "delay", the hints "hint",
#: the solver facts "solver_stats", a proof's keys merged into the top level
def _blocks(value, result):
    """JSON "blocks": the block sizes, only when the LMIs were solved block by block."""
    return [int(b) for b in value] if value else OMIT


_LMI_JSON = dict(keys={"r": "delay", "hints": "hint"},
                 convert={"degrees_tried": _degrees_tried, "hints": _hint},
                 merge=("proof",))


def _ro(a):
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class AnalysisResult(Serialised):
    """Stability analysis by (49) + (52) at one delay.

    Attributes
    ----------
    verdict : Verdict
    feasible : bool
        True only when the margin t* exceeds ``margin_tol`` *and* the certificate checks.
    certified : bool
        Every block rebuilt in float64 from the solver's variables holds with margin.
    margin : float
        t*: the largest t with every block >= t I under the normalisation.
    """

    verdict: Verdict
    feasible: bool
    certified: bool
    margin: float
    margin_tol: float
    r: float
    decision_variables: int
    solver: str
    engine: str
    solve_time_s: float
    wall_time_s: float
    checks: tuple = ()
    variables: dict = field(default_factory=dict, repr=False)
    message: str = ""
    equations: str = "(49), (52)"
    spectral_abscissa: Optional[float] = None
    #: the Legendre degree of the functional used (0: the paper's (20))
    degree: int = 0
    #: the degrees tried (``degree="auto"``: 0, 1, ... up to the one used or the cap)
    degrees_tried: tuple = ()
    #: the ball-arithmetic verdict (:class:`~krasovskii._proofs.StabilityProof`) when asked
    proof: Optional[object] = None
    #: the solver's own status word and iteration count (see :attr:`stats`)
    solver_status: str = ""
    iterations: Optional[int] = None
    #: what the library suggests about this answer (:mod:`~krasovskii._tasks.hints`), e.g.
    #: that the LMI test is sufficient only where the roots say stable; JSON key "hint"
    hints: tuple = ()
    #: the state sizes of the diagonal blocks the LMIs were solved as (exactly, see
    #: :mod:`krasovskii._lmi.structure`); empty: one program
    blocks: tuple = ()

    _json = JsonLayout(omit=("margin_tol", "wall_time_s", "checks", "variables",
                             "solver_status", "iterations"),
                       extra={"min_eigenvalue": _min_eigenvalue, "solver_stats": "stats"},
                       **{**_LMI_JSON, "convert": {**_LMI_JSON["convert"],
                                                   "blocks": _blocks}})

    @property
    def stats(self) -> SolverStats:
        """The solver facts of this answer in one object (from the flat fields)."""
        return SolverStats(self.solver, self.engine, self.solver_status,
                           float(self.solve_time_s), self.iterations,
                           int(self.decision_variables), float(self.margin_tol))

    @property
    def status(self) -> Status:
        """PROVED (the proof), CERTIFIED (feasible: margin above tolerance and the float64
        certificate checks), UNSTABLE (proved unstable), INFEASIBLE or UNKNOWN."""
        return lmi_status(self.verdict, self.feasible, self.proof)

    @property
    def why(self) -> str:
        """The message (and the proof's, when the proof did not prove stability)."""
        return lmi_why(self.message, self.proof)

    def raise_for_status(self):
        """Return self when the status is PROVED or CERTIFIED, else raise
        :class:`~krasovskii._errors.ResultError` (a KrasovskiiError) carrying self."""
        from .._errors import ResultError
        if self.status not in (Status.PROVED, Status.CERTIFIED):
            raise ResultError(f"LMIs {self.equations} not certified at r={self.r:g}: "
                              f"{self.status.value} ({self.why})", self)
        return self

    def __str__(self):
        rows = [("verdict", self.verdict.value), ("delay r", f"{self.r:g}"),
                ("margin t*", f"{self.margin:.3e} (tol {self.margin_tol:.0e})"),
                ("certified", str(self.certified)),
                ("degree", _degree_text(self.degree, self.degrees_tried)),
                ("decision variables", str(self.decision_variables)),
                ("solver", f"{self.solver} ({self.engine})"),
                ("solve time", f"{self.solve_time_s * 1e3:.2f} ms")]
        if self.blocks:
            rows.insert(6, ("solved as", f"{len(self.blocks)} blocks of "
                                         f"{' + '.join(map(str, self.blocks))} states "
                                         f"(the same feasible set, exactly)"))
        if self.spectral_abscissa is not None:
            rows.append(("spectral abscissa (roots)", f"{self.spectral_abscissa:+.10g}"))
        rows += _check_rows(self.checks)
        rows.append(("note", self.message))
        rows += _proof_rows(self.proof)
        return format_table(f"Stability LMIs {self.equations}", rows)


@dataclass(frozen=True, eq=False)
class DissipativityResult(Serialised):
    """Dissipativity analysis by (33) + (49) for a given system (open or closed loop).

    Attributes
    ----------
    verdict : Verdict
        FEASIBLE when the LMIs were solved (see :attr:`certified` for the re-check).
    gamma : float or None
        The smallest certified L2-gain bound (L2 supply; None for another supply rate or
        when infeasible).
    certified : bool
        Every block rebuilt in float64 from the solver's variables holds with margin.
    r : float
        The delay (JSON key "delay").
    supply : str
        The supply rate, described.
    spectral_abscissa : float or None
        Of the characteristic roots at r, when checked.
    l2_gain : float or None
        The true L2 gain sup sigma_max(G(i w)), when checked: gamma is never below it.
    degree, degrees_tried, degree_history :
        The Legendre degree used, those tried (``degree="auto"``) and one record each.
    gamma_floor : float or None
        No certified L2 gain can be below it (sigma_max(D2), or the worst admissible
        feedthrough for robust analysis).
    proof : GainProof or None
        The ball-arithmetic re-check, when asked (its keys are merged into ``to_dict``).
    stats : SolverStats
        The solver facts (JSON key "solver_stats").
    hints : tuple of str
        What the library suggests about this answer (JSON key "hint", when any).
    status : Status
        PROVED, CERTIFIED, INFEASIBLE or UNKNOWN (see :attr:`status`).
    why : str
        The message (and the proof's, when the proof did not prove the bound).
    """

    verdict: Verdict
    gamma: Optional[float]
    certified: bool
    r: float
    decision_variables: int
    solver: str
    engine: str
    solve_time_s: float
    wall_time_s: float
    supply: str
    checks: tuple = ()
    variables: dict = field(default_factory=dict, repr=False)
    message: str = ""
    equations: str = "(33), (49)"
    spectral_abscissa: Optional[float] = None
    l2_gain: Optional[float] = None
    #: the Legendre degree of the functional used (0: the paper's (20)), the degrees
    #: tried (``degree="auto"``) and one record per degree tried
    degree: int = 0
    degrees_tried: tuple = ()
    degree_history: tuple = ()
    #: no certified L2 gain can be below it: sigma_max(D2), or for robust analysis the
    #: worst admissible feedthrough as omega -> infinity (None for other supplies)
    gamma_floor: Optional[float] = None
    #: the ball-arithmetic re-check (:class:`~krasovskii._proofs.GainProof`) when asked
    proof: Optional[object] = None
    #: the solver's own status word and iteration count (see :attr:`stats`)
    solver_status: str = ""
    iterations: Optional[int] = None
    #: what the library suggests about this answer (JSON key "hint", when any)
    hints: tuple = ()

    _json = JsonLayout(omit=("engine", "wall_time_s", "checks", "variables", "solver_status",
                             "iterations"),
                       extra={"feasible": "feasible", "min_eigenvalue": _min_eigenvalue,
                              "solver_stats": "stats"},
                       **_LMI_JSON)

    @property
    def stats(self) -> SolverStats:
        """The solver facts of this answer in one object (from the flat fields; no margin
        threshold: gamma is a bound, not a margin test)."""
        return SolverStats(self.solver, self.engine, self.solver_status,
                           float(self.solve_time_s), self.iterations,
                           int(self.decision_variables))

    @property
    def feasible(self) -> bool:
        return self.verdict == Verdict.FEASIBLE

    @property
    def status(self) -> Status:
        """PROVED (the gain proof), CERTIFIED (feasible and the float64 certificate
        checks), INFEASIBLE or UNKNOWN."""
        return lmi_status(self.verdict, self.certified, self.proof)

    @property
    def why(self) -> str:
        """The message (and the proof's, when the proof did not prove the bound)."""
        return lmi_why(self.message, self.proof)

    def raise_for_status(self):
        """Return self when the status is PROVED or CERTIFIED, else raise
        :class:`~krasovskii._errors.ResultError` carrying self."""
        return raise_unless(self, (Status.PROVED, Status.CERTIFIED))

    def __str__(self):
        rows = [("verdict", self.verdict.value), ("supply rate", self.supply),
                ("gamma", "-" if self.gamma is None else f"{self.gamma:.6g}"),
                ("certified", str(self.certified)), ("delay r", f"{self.r:g}"),
                ("degree", _degree_text(self.degree, self.degrees_tried)),
                ("decision variables", str(self.decision_variables)),
                ("solver", f"{self.solver} ({self.engine})"),
                ("solve time", f"{self.solve_time_s * 1e3:.2f} ms")]
        if self.spectral_abscissa is not None:
            rows.append(("spectral abscissa (roots)", f"{self.spectral_abscissa:+.10g}"))
        if self.l2_gain is not None:
            rows.append(("true L2 gain sup sigma(G(iw))", f"{self.l2_gain:.6g}"))
        if self.gamma_floor is not None:
            rows.append(("gamma floor (w -> inf)", f"{self.gamma_floor:.6g}"))
        rows += _check_rows(self.checks)
        rows.append(("note", self.message))
        rows += _proof_rows(self.proof)
        return format_table(f"Dissipativity LMIs {self.equations}", rows)


def _proof_rows(proof) -> list:
    return [] if proof is None else proof.rows()


def _degree_text(degree, tried) -> str:
    """"2" or "2 (tried 0, 1, 2)" for the degree row of a table."""
    tried = tuple(tried or ())
    if len(tried) > 1:
        return f"{degree} (tried {', '.join(str(d) for d in tried)})"
    return str(degree)


def _check_rows(checks):
    """Table rows of the float64 certificate checks (min eigenvalue of sign * block)."""
    return [(f"  block {c.name} {c.equation}", f"min eig {c.min_eigenvalue:+.3e}") for c in checks]


def format_table(title, rows) -> str:
    """A two-column plain-text table."""
    w = max((len(str(a)) for a, _ in rows), default=0)
    lines = [title, "-" * max(len(title), 20)]
    lines += [f"{str(a).ljust(w)}  {b}" for a, b in rows]
    return "\n".join(lines)


@dataclass(frozen=True, eq=False)
class SynthesisResult(Serialised):
    """A state-feedback design u = K x (Theorem 1 or 2) and its checks.

    Attributes
    ----------
    verdict : Verdict
        FEASIBLE when the design LMIs were solved and certified.
    K : ndarray or None
    gamma : float or None
        The smallest certified bound for the returned K: min(gamma_design, gamma_analysis).
    gamma_design : float or None
        The bound of the design LMIs (21)+(22) or (21)+(62) that produced K (None when K
        came from a redesign whose own certificate failed but whose re-analysis holds).
    gamma_analysis : float or None
        The bound of the slack-free re-analysis (33)+(49) (or (67) when robust) of K.
    certified : bool
        The design certificate holds (after a fallback, :attr:`attempts`: the re-analysis
        certificate of K), the closed loop's spectral abscissa is negative, and (for an
        L2 gain) gamma is not below the closed loop's true L2 gain.
    attempts : tuple of dict
        The first design's attempts (:mod:`krasovskii._tasks.attempts`): one record each
        (``attempt``, ``solver``, ``status``, ``certified``, ``gamma``, ``outcome``).
    """

    verdict: Verdict
    K: Optional[np.ndarray]
    gamma: Optional[float]
    gamma_design: Optional[float]
    gamma_analysis: Optional[float]
    certified: bool
    closed_loop_abscissa: Optional[float]
    closed_loop_l2_gain: Optional[float]
    decision_variables: int
    solve_time_s: float
    wall_time_s: float
    r: float
    supply: str
    robust: bool
    solver: str
    tuning: dict = field(default_factory=dict)
    checks: tuple = ()
    message: str = ""
    equations: str = ""
    #: the Legendre degree of every LMI of the design (0: the paper's), the degrees tried
    #: (``degree="auto"``) with one record each, and the floor no gamma can beat
    degree: int = 0
    degrees_tried: tuple = ()
    degree_history: tuple = ()
    gamma_floor: Optional[float] = None
    #: the ball-arithmetic proof that gamma bounds the closed loop's L2 gain, when asked
    proof: Optional[object] = None
    #: the first design's attempts (:mod:`~krasovskii._tasks.attempts`), one dict each
    attempts: tuple = ()
    #: the engine, status word and iteration count of the first design solve ("" / None
    #: when there was none); ``solve_time_s`` is the design's solves in all
    engine: str = ""
    solver_status: str = ""
    iterations: Optional[int] = None
    #: what the library suggests about this answer (JSON key "hint", when any)
    hints: tuple = ()

    _json = JsonLayout(omit=("checks", "engine", "solver_status", "iterations"),
                       extra={"solver_stats": "stats"}, **_LMI_JSON)

    @property
    def stats(self) -> SolverStats:
        """The solver facts of the design in one object (from the flat fields)."""
        return SolverStats(self.solver, self.engine, self.solver_status,
                           float(self.solve_time_s), self.iterations,
                           int(self.decision_variables))

    @property
    def status(self) -> Status:
        """PROVED (the gain proof), CERTIFIED (a design whose checks all hold, see
        :attr:`certified`), INFEASIBLE or UNKNOWN."""
        return lmi_status(self.verdict, self.certified, self.proof)

    @property
    def why(self) -> str:
        """The message (and the proof's, when the proof did not prove the bound)."""
        return lmi_why(self.message, self.proof)

    def raise_for_status(self):
        """Return self when the status is PROVED or CERTIFIED, else raise
        :class:`~krasovskii._errors.ResultError` carrying self."""
        return raise_unless(self, (Status.PROVED, Status.CERTIFIED))

    def __str__(self):
        f = lambda x: "-" if x is None else f"{x:.6g}"  # noqa: E731
        from .._display import format_matrix
        K = "-" if self.K is None else format_matrix(self.K)
        rows = [("verdict", self.verdict.value), ("design", self.equations),
                ("supply rate", self.supply), ("K", K), ("gamma (certified)", f(self.gamma)),
                ("gamma design", f(self.gamma_design)), ("gamma re-analysis", f(self.gamma_analysis)),
                ("gamma floor (w -> inf)", f(self.gamma_floor)),
                ("certified", str(self.certified)),
                ("degree", _degree_text(self.degree, self.degrees_tried)),
                ("closed-loop abscissa", f(self.closed_loop_abscissa)),
                ("closed-loop L2 gain", f(self.closed_loop_l2_gain)),
                ("decision variables", str(self.decision_variables)),
                ("solve time", f"{self.solve_time_s * 1e3:.1f} ms"), ("delay r", f"{self.r:g}")]
        if self.tuning:
            rows.append(("tuning", ", ".join(f"{k}={v}" for k, v in self.tuning.items()
                                            if k != "history")))
        rows.append(("note", self.message))
        rows += _proof_rows(self.proof)
        return format_table("State-feedback synthesis", rows)
