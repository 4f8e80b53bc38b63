"""One status vocabulary for every result of the library: :class:`Status`.

Each result class (``kr.AnalysisResult``, ``kr.SpectrumResult``, ``kr.SweepResult``, ...)
derives ``status`` from its own fields, says ``why`` in one string, and has
``raise_for_status()``, which raises :class:`~krasovskii._errors.ResultError` unless the
status is a positive answer for that class (each class documents which).
"""

from __future__ import annotations

from enum import Enum

__all__ = ["Status", "POSITIVE", "raise_unless"]


class Status(str, Enum):
    """What kind of answer a result is, one vocabulary for the whole library.

    A ``str`` enum: ``Status.PROVED == "proved"``, and JSON writes the value.  Each member
    carries a sentence of advice, :attr:`advice`.

    Members
    -------
    PROVED
        Proved in ball arithmetic on the exact model (a stability or gain statement that
        holds for the exact data, every rounding error accounted for).
    CERTIFIED
        An LMI certificate re-checked in float64: every block rebuilt from the solver's
        variables holds with margin.  Sufficient conditions only; not a proof.
    STABLE
        Judged by counted characteristic roots: the argument principle shows no root in
        Re s >= 0 (or a computed value of a system so judged stable).
    UNSTABLE
        A verified characteristic root with Re s >= 0 (proved when it comes from a
        proof): the system is not exponentially stable.
    INFEASIBLE
        The LMIs do not hold (the solver's infeasibility, or a margin t* not above its
        tolerance).  The conditions are sufficient only: this does not say "unstable".
    COMPUTED
        A value computed by a judge within its stated tolerances (a trajectory, the L2
        gain of a system whose stability is settled, a chart or population of them); it
        makes no stability claim of its own beyond the one stated.
    UNKNOWN
        The evidence is missing (a count did not match, a certificate did not check, a
        proof stayed undecided, part of a range is undecided); see ``why``.
    FAILED
        The solver or the numerics failed (a solver error or unbounded program); the LMI
        tasks raise :class:`~krasovskii._errors.SolverFailure` instead of returning it.

    Notes
    -----
    The old vocabularies, which stay as they were (fields and JSON keys), map as follows:

    ===============================================  ===========================  ==========
    class (field)                                    old value                    Status
    ===============================================  ===========================  ==========
    Verdict; Analysis/Dissipativity/SynthesisResult  feasible (and certified)     CERTIFIED
    (verdict)                                        feasible, not certified      UNKNOWN
                                                     infeasible                   INFEASIBLE
                                                     inconclusive                 UNKNOWN
    ... with a proof (proof.verdict / proved)        proved stable / proved       PROVED
                                                     proved unstable              UNSTABLE
    StabilityProof (verdict)                         proved stable                PROVED
                                                     proved unstable              UNSTABLE
                                                     undecided                    UNKNOWN
    GainProof (proved)                               True / False                 PROVED /
                                                                                  UNKNOWN
    IntervalProof (verdict)                          proved stable / undecided    PROVED /
                                                                                  UNKNOWN
    SpectrumResult, SpectralVerdict (verdict)        stable / unstable / unknown  STABLE /
                                                                                  UNSTABLE /
                                                                                  UNKNOWN
    L2GainResult (status)                            ok, no channel               COMPUTED
                                                     unstable                     UNSTABLE
                                                     stability unknown,           UNKNOWN
                                                     tail uncertain, other
    SimulationResult                                 (a trajectory)               COMPUTED
                                                     zeta(0) short of tolerance   UNKNOWN
    SweepResult (evidence, unknown, intervals)       some delay undecided         UNKNOWN
                                                     proved                       PROVED
                                                     crossings (spectral judge)   STABLE
                                                     sampled (LMI judge)          CERTIFIED
                                                     no interval: spectral / LMI  UNSTABLE /
                                                                                  INFEASIBLE
    CertifyResult (windows, unknown_reason)          a spectral delay undecided   UNKNOWN
                                                     every window proved          PROVED
                                                     every window LMI-sampled     CERTIFIED
                                                     otherwise (roots only)       STABLE
                                                     no window                    UNSTABLE
    HierarchyRow (margin)                            a margin / NaN               CERTIFIED /
                                                                                  INFEASIBLE
    ChartRun (abscissa)                              every point decided          COMPUTED
                                                     some point unknown (NaN)     UNKNOWN
    MonteCarloResult (dataset status codes)          every sample ok              COMPUTED
                                                     a sample unstable            UNSTABLE
                                                     otherwise                    UNKNOWN
    SolverStatus; Solution (status)                  solved                       COMPUTED
                                                     inaccurate                   UNKNOWN
                                                     infeasible                   INFEASIBLE
                                                     unbounded, error             FAILED
    ===============================================  ===========================  ==========

    (``Solution`` and ``L2GainResult`` already have a field ``status`` of the old
    vocabulary: there the new one is ``answer_status``, JSON key ``"answer_status"``.)
    The docs page "Results and their status" (``docs/pages/results.md``) has this table
    with the statuses each ``raise_for_status()`` accepts; every ``to_dict`` is generated
    from the result's fields by :mod:`krasovskii._serial`.
    """

    PROVED = "proved"
    CERTIFIED = "certified"
    STABLE = "stable"
    UNSTABLE = "unstable"
    INFEASIBLE = "infeasible"
    COMPUTED = "computed"
    UNKNOWN = "unknown"
    FAILED = "failed"

    @property
    def advice(self) -> str:
        """One sentence: what this answer means and what to do about it."""
        return _ADVICE[self]

    def __str__(self) -> str:
        return self.value


_ADVICE = {
    Status.PROVED: "Proved in ball arithmetic on the exact model.",
    Status.CERTIFIED: "An LMI certificate re-checked in float64 (sufficient conditions, "
                      "not a proof; ask for prove=True to prove it).",
    Status.STABLE: "Judged by counted characteristic roots: none in Re s >= 0.",
    Status.UNSTABLE: "A verified characteristic root with Re s >= 0: not exponentially "
                     "stable.",
    Status.INFEASIBLE: "The LMIs do not hold; they are sufficient only, so try a higher "
                       "degree or check the roots before calling it unstable.",
    Status.COMPUTED: "A value computed within the judge's stated tolerances.",
    Status.UNKNOWN: "The evidence is missing; see why.",
    Status.FAILED: "The solver or the numerics failed; see why, or try another solver.",
}

#: statuses that answer "yes" to the question a result asks (each class narrows this)
POSITIVE = frozenset({Status.PROVED, Status.CERTIFIED, Status.STABLE, Status.COMPUTED})


def raise_unless(result, positive=POSITIVE):
    """Return ``result`` when its ``status`` is in ``positive``, else raise
    :class:`~krasovskii._errors.ResultError` naming the class, the status and why."""
    status = result.status if not hasattr(result, "answer_status") else result.answer_status
    if status in positive:
        return result
    from ._errors import ResultError
    why = result.why
    raise ResultError(f"{type(result).__name__}: {status.value}" + (f" ({why})" if why else ""),
                      result)
