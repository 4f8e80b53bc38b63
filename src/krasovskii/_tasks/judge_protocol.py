"""The contract of a delay judge: what :func:`~krasovskii._tasks.sweep.stability_intervals`,
:func:`~krasovskii._tasks.certify.certify_windows` and the studies ask of the object that
says "stable at r".

The two judges of the library, :class:`~krasovskii._tasks.lmi_judge.LMIJudge` (the LMIs
(49) + (52)) and :class:`~krasovskii._tasks.sweep.SpectralJudge` (the characteristic
roots), satisfy it; a user's judge may too (``stability_intervals`` accepts any).
"""

from __future__ import annotations

from typing import Protocol, Tuple, runtime_checkable

__all__ = ["Judge", "check_judge_answer"]


@runtime_checkable
class Judge(Protocol):
    """A verdict of stability at a delay r.

    A judge must implement the methods and attribute below (the structural type is
    checked by ``isinstance(obj, Judge)``).

    Attributes
    ----------
    name : str
        A short name shown in progress bars and results (``"lmi"``, ``"spectral"``).

    Methods
    -------
    __call__(r)
        ``(stable, value)`` at the delay ``r`` > 0: ``stable`` a bool that is True only
        when the judge holds evidence it checked itself at that very r (a float64
        re-checked certificate, a complete spectrum with every root in Re s < 0);
        ``value`` a float, the judge's measure of the answer (t* or the spectral
        abscissa), NaN when the judge could not decide -- then ``stable`` is False and
        the sweep reports the delay as unknown, never as unstable.
    explain(r)
        One line (str) saying why the verdict at ``r`` is what it is; called on the first
        undecided delay of a sweep.

    Notes
    -----
    Optional, used when present: ``system`` (the :class:`~krasovskii._model.system.DelaySystem`
    judged: the crossing scan and the proofs need it), ``info()`` (a dict added to the
    sweep result), ``degree``, ``max_degree``, ``degrees_used`` and ``solver_name`` (the
    degree and solver the interval proofs use).

    A judge given to an executor (``stability_intervals(..., executor=...)``) must be
    thread-safe and cheap to pickle, and give the serial answer from any thread or
    process; both library judges are (their compiled programs live in the one cache of
    :mod:`krasovskii._lmi.solve.cache`, built once per process and key).
    """

    name: str

    def __call__(self, r: float) -> Tuple[bool, float]:
        ...

    def explain(self, r: float) -> str:
        ...


def check_judge_answer(answer) -> Tuple[bool, float]:
    """An answer of a :class:`Judge` checked against the contract: ``(bool, float)``, and
    not ``stable`` with an undecided (NaN) value.

    Parameters
    ----------
    answer : object
        What ``judge(r)`` returned.

    Returns
    -------
    (bool, float)

    Raises
    ------
    krasovskii._errors.ValidationError
        The answer breaks the contract.
    """
    import math

    from .._errors import ValidationError
    if not (isinstance(answer, tuple) and len(answer) == 2):
        raise ValidationError(f"judge: expected (stable, value) from judge(r), got {answer!r}")
    stable, value = answer
    if not isinstance(stable, bool):
        raise ValidationError(f"judge: expected a bool verdict, got {type(stable).__name__}")
    if not isinstance(value, float):
        raise ValidationError(f"judge: expected a float value, got {type(value).__name__}")
    if stable and math.isnan(value):
        raise ValidationError("judge: a stable verdict with an undecided (NaN) value")
    return stable, value
