"""The public functions: spectrum, spectral_verdict, spectral_abscissa, characteristic_matrix.

Completeness is settled by counting (:mod:`.evidence`, :mod:`.counting`): the argument
principle on det Delta(s) around the region Re s >= alpha of the root bound, alpha just
left of the last reported root, must count exactly the roots found there; otherwise the
list is incomplete (with a count just left of the rightmost root the abscissa may still
be known) and a count larger than the roots found triggers one more collocation with
twice the nodes.

The number of nodes N is chosen from an a-priori bound: a root with Re s >= alpha satisfies
|s| <= ||A(s)|| <= ||A1|| + ||A2|| e^{-alpha r} + int ||A3~(tau)|| e^{alpha tau} dtau =: R(alpha),
and the collocation resolves every eigenvalue with |s| r up to about rho_max(N) (the
Chebyshev interpolation error of e^{s theta} on [-r, 0] is below 1e-6 there).  N is
increased until R(alpha) r <= rho_max(N) for alpha the real part of the last reported root,
so that the collocation resolves every root to the right of it.

With several delays and kernel segments (issue 17) the same holds with every term in the
bound (:meth:`~.characteristic.CharacteristicProblem.bound`) and H, the longest delay or
window edge, in place of r: the collocation lives on [-H, 0] and resolves |s| H <= rho_max(N).

The work is bounded before anything is allocated: r, ``count`` and an explicit N are
checked against the documented limits (``delay``, ``root_count``, ``collocation_size``,
``collocation_memory``); the automatic N stops at the cap of
:func:`~.collocation.automatic_N_cap`.  An upper bound alpha* of the abscissa gives a lower bound
R(alpha*) r of what completeness needs: when even that is beyond the cap (ill-scaled data,
gains far beyond the delay's time scale), one moderate collocation looks for unstable roots
and the verdict says why the rest is unknown -- no time is spent on a hopeless growth.

Verdicts (:func:`spectral_verdict`, :attr:`SpectrumResult.verdict`): "stable" only when a
count backs it (see :mod:`.evidence`) with abscissa < 0; "unstable" when a root with
Re s >= 0 passed the residual check (found roots are real even when the list is
incomplete); "unknown" otherwise, with the reason.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Optional

import numpy as np

from ..._model.system import DelaySystem
from ..._serial import serial_dict
from ..._status import Status, raise_unless
from .._checks import check_collocation, check_count, check_delay
from .caches import quiet_numpy
from .characteristic import NumericalTrouble, CharacteristicProblem, check_system
from .evidence import Outcome, settle, verdict_of
from .collocation import (RESOLUTION_TOL, FIRST_MATRIX_SIZE, N_MIN, SEARCH_MATRIX_SIZE,
                          automatic_N_cap, N_for, N_needed, resolved_rho)
from .refine import RESIDUAL_TOL, dedupe, order_roots, refine_roots, roots_at, with_conjugates
from .result import SpectrumResult, verdict_status

__all__ = ["spectrum", "spectral_abscissa", "spectral_verdict", "characteristic_matrix",
           "SpectralVerdict"]


class SpectralVerdict(NamedTuple):
    """What the characteristic roots say about exponential stability.

    Attributes
    ----------
    abscissa : float
        The spectral abscissa when settled (``verdict`` "stable", or "unstable": then the
        real part of a verified root with Re s >= 0, a lower bound of the abscissa when
        the list is incomplete); NaN when ``verdict`` is "unknown".
    verdict : str
        ``"stable"``, ``"unstable"`` or ``"unknown"``.
    reason : str
        Why the verdict is unknown (empty otherwise).
    status : Status
        :attr:`verdict` in the library's vocabulary (the one map of
        :data:`~krasovskii._judges.spectrum.result.VERDICT_STATUS`, shared with
        :class:`SpectrumResult`).
    why : str
        :attr:`reason`.
    """

    abscissa: float
    verdict: str
    reason: str

    @property
    def status(self) -> Status:
        """STABLE, UNSTABLE or UNKNOWN: :attr:`verdict` in the library's vocabulary."""
        return verdict_status(self.verdict)

    @property
    def why(self) -> str:
        """:attr:`reason` (empty when settled)."""
        return self.reason

    def raise_for_status(self):
        """Return self when STABLE, else raise :class:`~krasovskii._errors.ResultError`."""
        return raise_unless(self, (Status.STABLE,))

    def to_dict(self) -> dict:
        """{"abscissa" (NaN: null in JSON), "verdict", "reason", "status", "why"}."""
        return serial_dict(self)


def _ode_roots(P: CharacteristicProblem):
    try:
        ev = np.linalg.eigvals(P.A1).astype(complex)
    except (np.linalg.LinAlgError, ValueError):
        raise NumericalTrouble("the eigenvalues of A1 did not converge in LAPACK "
                                "(ill-scaled data?)") from None
    real = np.abs(ev.imag) <= 1e-14 * (1 + np.abs(ev))
    ev[real] = ev[real].real
    res = P.residual(ev)
    keep = np.isfinite(ev) & (res <= RESIDUAL_TOL)
    ev, res = ev[keep], res[keep]
    o = order_roots(ev)
    return ev[o], res[o]


def _fmt(x: float) -> str:
    return f"{x:.3g}" if math.isfinite(x) else "inf"


def _cap_reason(P, N, need, N_cap, tol):
    m, m_cap = P.n * (N + 1), P.n * (N_cap + 1)
    if not math.isfinite(need):
        return (f"the root bound is not finite in float64 (ill-scaled data); searched with "
                f"n (N + 1) = {m}")
    N_need = N_needed(need, tol)
    if N >= N_cap:
        return (f"collocation size cap n (N + 1) = {m} reached; completeness needs "
                f"N ~ {_fmt(N_need)} (root bound |s| r <= {_fmt(need)})")
    return (f"completeness needs N ~ {_fmt(N_need)} (root bound |s| r <= {_fmt(need)}), "
            f"beyond the collocation size cap n (N + 1) <= {m_cap}; searched with "
            f"n (N + 1) = {m} for unstable roots")


#: N is chosen for this multiple of the need (the roots found move the need a little)
_MARGIN = 1.1
#: below this interpolation tolerance the collocation cannot resolve the roots in float64
_TOL_FLOOR = 1e-14


def _compute(system, r, count, N) -> Outcome:
    check_system(system)
    r = check_delay(r)
    count = check_count(count)
    if N is not None:
        N = check_collocation(N, system.n)
    with quiet_numpy():
        try:
            return _compute_checked(system, r, count, N)
        except NumericalTrouble as exc:
            return Outcome(np.zeros(0, complex), np.zeros(0), 0, int(N or 0), r, False,
                            "unknown", str(exc))


def _need(P, z):
    """(what completeness needs in |s| r, the interpolation tolerance) at the last root."""
    if not z.size:
        return math.inf, RESOLUTION_TOL
    a = float(z[-1].real)
    R = P.bound(a)  # once: resolution_tol needs the same bound
    return R * P.H * 1.1, max(P.resolution_tol(a, R), _TOL_FLOOR)


def _compute_checked(system, r, count, N) -> Outcome:
    P = CharacteristicProblem(system, r)
    H = P.H  # the collocation interval [-H, 0] (H = r for the paper's model)
    if not (P.has_delay or P.has_kernel):
        z, e = _ode_roots(P)
        z, e = z[:count], e[:count]
        complete = z.size == min(count, P.n)
        verdict, reason = verdict_of(z, complete, "" if complete else
                                   "an eigenvalue of A1 failed the residual check")
        return Outcome(z, e, 0, 0, r, complete, verdict, reason,
                        -math.inf if complete else math.nan, z.size if complete else -1)
    if N is not None:  # fixed by the caller
        z, e, dropped, _ = roots_at(P, N, count, trusted_only=False)
        need, tol = _need(P, z[:count])
        rho_max = resolved_rho(N, tol)
        hint = "" if need <= rho_max else (
            f"N = {N} (given) resolves |s| r <= {_fmt(rho_max)}; completeness needs "
            f"|s| r <= {_fmt(need)} (N ~ {_fmt(N_needed(need, tol))})")
        out = settle(P, z, e, dropped, N, count, hint)
        # a list from too few nodes (given) is never called complete, even when counted
        return out._replace(complete=out.complete and not hint)
    N_cap = automatic_N_cap(P.n)
    N_first = automatic_N_cap(P.n, FIRST_MATRIX_SIZE)
    # a lower bound of what completeness needs: every root has Re s <= alpha*, and the
    # root bound is non-increasing, so the last reported root needs at least R(alpha*) r
    alpha_star = P.abscissa_bound()
    # (just left of alpha*: the Bauer-Fike bound jumps where a disc stops reaching alpha)
    a_low = alpha_star - 2e-6 * (1.0 + abs(alpha_star))
    need_min = P.bound(a_low) * H * 1.1 if math.isfinite(alpha_star) else math.inf
    tol_star = P.resolution_tol(alpha_star) if math.isfinite(alpha_star) else RESOLUTION_TOL
    if tol_star < _TOL_FLOOR:
        return _ill_scaled(P, count, alpha_star, tol_star)
    if not need_min <= resolved_rho(N_cap, tol_star):
        # completeness is out of reach: look for unstable roots (real even when the list
        # is incomplete) with a moderate N -- enough to resolve every root with Re s >= 0
        # when R(0) allows -- and say why the rest is unknown
        N = N_for(P.bound(0.0) * H * 1.1, P.n, automatic_N_cap(P.n, SEARCH_MATRIX_SIZE), tol_star)
        z, e, dropped, _ = roots_at(P, N, count, trusted_only=True)
        return settle(P, z, e, dropped, N, count,
                       _cap_reason(P, N, need_min, N_cap, tol_star))
    # the usual first try: the bound at alpha = -1/r (at most the first-try size), or the
    # lower bound; before it, a much cheaper try at the lower bound itself when that is
    # far smaller (a large delayed gain: the rightmost roots sit near alpha*)
    guess = min(P.bound(-1.0 / H) * H * 1.1, resolved_rho(N_first, tol_star))
    N = N_for(max(_MARGIN * need_min, guess), P.n, N_cap, tol_star)
    N_small = N_for(_MARGIN * need_min, P.n, N_cap, tol_star)
    if 4 * N_MIN < min(N, N_small):
        # the root bound asks for many nodes (large damped gains: roots far left, or a
        # long chain); the rightmost roots are often resolved by a few, and a count
        # settles them in milliseconds
        z, e, dropped, _ = roots_at(P, 2 * N_MIN, count, trusted_only=True)
        out = settle(P, z, e, dropped, 2 * N_MIN, count)
        if out.complete:
            return out
    if 2 * N_small < N:
        z, e, dropped, _ = roots_at(P, N_small, count, trusted_only=True)
        need, tol = _need(P, z[:count])
        if z.size >= count and need <= resolved_rho(N_small, tol):
            out = settle(P, z, e, dropped, N_small, count)
            if out.complete:
                return out
    looked_further = 0
    while True:
        z_all, e_all, dropped, _ = roots_at(P, N, count, trusted_only=True)
        z, e = z_all[:count], e_all[:count]
        # complete: the root bound at the last reported root lies in the resolved disc,
        # so every root to its right has been found
        need, tol = _need(P, z)
        complete = need <= resolved_rho(N, tol)
        if N >= N_cap:
            break
        if complete:
            if z.size >= count or looked_further >= 2:
                break
            # fewer roots than asked for in the resolved disc: look a little further
            looked_further += 1
            N = min(2 * N, N_cap)
            continue
        if not need <= resolved_rho(N_cap, tol):
            # even the cap cannot certify the roots found (a larger N could only help by
            # finding roots further right): unknown, without the cost of the cap
            break
        # grow at most geometrically: a larger N may find roots further right, which
        # lowers the bound
        N_new = N_for(_MARGIN * need, P.n, N_cap, tol) if math.isfinite(need) else 2 * N
        N = min(max(N_new, N + 1), 2 * N, N_cap)
    out = settle(P, z_all, e_all, dropped, N, count,
                  "" if complete else _cap_reason(P, N, need, N_cap, tol))
    if not out.complete and N < N_cap and out.missing:
        # the count saw roots the collocation missed: once more with twice the nodes
        N = min(2 * N, N_cap)
        z_all, e_all, dropped, _ = roots_at(P, N, count, trusted_only=True)
        need, tol = _need(P, z_all[:count])
        out = settle(P, z_all, e_all, dropped, N, count,
                      "" if need <= resolved_rho(N, tol) else _cap_reason(P, N, need, N_cap, tol))
    return out


def _ill_scaled(P, count, alpha_star, tol):
    """The delayed terms dwarf the roots: no collocation can resolve them in float64.

    Newton on the exact equation from the abscissa bound alpha* and from the eigenvalues
    of A1 may still find roots (real ones: unstable if Re s >= 0); the rest is unknown.
    """
    try:
        ev = np.linalg.eigvals(P.A1).astype(complex)
    except (np.linalg.LinAlgError, ValueError):
        ev = np.zeros(0, complex)
    start = np.concatenate([[complex(alpha_star)], ev[np.isfinite(ev) & (ev.imag >= 0)]])
    s, res, acc = refine_roots(P, start, start)
    found, fres = dedupe(s[acc], res[acc])
    z, e = with_conjugates(found, fres)
    ratio = RESOLUTION_TOL / tol if tol > 0 else math.inf
    reason = (f"ill-scaled data: the delayed terms are {_fmt(ratio)} times larger than the "
              f"roots (|s| <= {_fmt(P.bound(alpha_star))}), beyond what a collocation "
              f"resolves in float64")
    return settle(P, z, e, 0, 0, count, reason)


def spectrum(system: DelaySystem, r: float, *, count: int = 6,
             N: Optional[int] = None, validate: bool = False,
             exact: Optional[dict] = None) -> SpectrumResult:
    """The rightmost characteristic roots of the open-loop system (u = w = 0).

    Pseudospectral (Chebyshev) collocation of the infinitesimal generator (Breda, Maset &
    Vermiglio 2005) gives candidates; each is refined by Newton's method on the exact
    characteristic equation det Delta(s) = 0 with the kernel transform in closed form, and
    kept only if its relative residual is at rounding level.  The argument principle on
    det Delta counts the roots right of the last one reported (:mod:`.evidence`): the
    list is ``complete`` only when that count matches.  The result's ``verdict`` is
    "stable" only when a count backs it with abscissa < 0, "unstable" when a verified
    root has Re s >= 0, else "unknown" with the ``reason``.

    Parameters
    ----------
    system : DelaySystem
        Only the state matrices are used: A1, A2, A3 with the basis, and the ``A`` of
        every further delay and the ``A3`` of every kernel segment (apply
        :meth:`DelaySystem.closed_loop` first for a closed loop).
    r : float
        The delay, 0 < r <= the documented limit ``delay``.
    count : int
        How many roots (conjugates counted separately) to return, at most the limit
        ``root_count``.
    N : int, optional
        Number of collocation intervals.  By default it is chosen, and increased, until the
        root bound says that the collocation resolves every root right of the last one returned
        (up to the cap of the module docstring).  Given, n (N + 1) is checked against the
        limits ``collocation_size`` and ``collocation_memory`` first.
    validate, exact : bool, dict
        Prove each root on the exact characteristic equation (see
        :func:`~.validate.validated_result`; ``exact`` its data, by default the model's
        floats): a candidate that fails never sets the abscissa.

    Returns
    -------
    SpectrumResult

    Raises
    ------
    ValidationError
        If ``r`` is not a finite positive number, or ``count``/``N`` are not valid.
    LimitError
        If r, count or N exceed their documented limits, or a kernel quadrature would
        exceed ``quadrature_size`` (checked before anything is allocated).

    Examples
    --------
    >>> from krasovskii import read_system_file, example_path
    >>> sys = read_system_file(example_path("example_4_1")).system   # doctest: +SKIP
    >>> spectrum(sys, 0.13).abscissa                                  # doctest: +SKIP
    -0.0220802...
    """
    out = _compute(system, r, count, N)
    roots = np.array(out.roots, dtype=complex)
    res = np.array(out.residuals, dtype=float)
    roots.setflags(write=False)
    res.setflags(write=False)
    abscissa = float(roots[0].real) if roots.size else float("nan")
    result = SpectrumResult(roots=roots, abscissa=abscissa, dropped_spurious=int(out.dropped),
                            residuals=res, N=int(out.N), r=float(out.r),
                            complete=bool(out.complete), verdict=out.verdict,
                            reason=out.reason, count_alpha=float(out.count_alpha),
                            counted=int(out.counted))
    from .validate import validated_result
    return validated_result(system, result, exact) if validate else result


def spectral_verdict(system: DelaySystem, r: float, *,
                     N: Optional[int] = None) -> SpectralVerdict:
    """Is the system exponentially stable at delay r, by its characteristic roots?

    The fast path of :func:`spectrum` (``count=1``).  ``"stable"`` only when the argument
    principle counts no root right of the one found (or none in Re s >= alpha for some
    alpha < 0) and that root has Re s < 0; ``"unstable"`` when a root with Re s >= 0
    passed the residual check on the exact characteristic equation; ``"unknown"``
    otherwise, with the reason (a count that does not match the roots found, a root bound
    beyond float64, a failed eigenvalue problem).

    Parameters
    ----------
    system : DelaySystem
    r : float
        The delay, 0 < r <= the documented limit ``delay``.
    N : int, optional
        Number of collocation intervals (chosen automatically by default).

    Returns
    -------
    SpectralVerdict
        ``(abscissa, verdict, reason)``; abscissa NaN when unknown.

    Raises
    ------
    ValidationError, LimitError
        For invalid arguments (r, N) or limits they exceed.
    """
    out = _compute(system, r, 1, N)
    if out.verdict == "unknown":
        return SpectralVerdict(float("nan"), "unknown", out.reason)
    return SpectralVerdict(float(out.roots[0].real), out.verdict, "")


def spectral_abscissa(system: DelaySystem, r: float, *, N: Optional[int] = None) -> float:
    """max Re s over the characteristic roots (the fast path of :func:`spectrum`).

    Same machinery with ``count=1``: one collocation eigenvalue problem (cached
    quadrature and differentiation matrices per basis, r and N) and a few vectorised Newton
    steps on the exact characteristic equation, and one count of the roots right of it.
    NaN when the verdict is "unknown" (no root verified, or no count showed that no root
    lies to the right of the one found): callers read NaN as "not known to be stable".  When the list is
    incomplete but a root with Re s >= 0 was verified, its real part (a lower bound of the
    abscissa, still >= 0).  :func:`spectral_verdict` also says why it is unknown.

    Parameters
    ----------
    system : DelaySystem
    r : float
        The delay, > 0.
    N : int, optional
        Number of collocation intervals (chosen automatically by default).

    Returns
    -------
    float
    """
    return spectral_verdict(system, r, N=N).abscissa


def characteristic_matrix(system: DelaySystem, r: float, s, *, derivative: bool = False):
    """Delta(s) = s I - A1 - A2 e^{-s r} - sum_i J_i(s) A3_i, vectorised over s.

    With further delays and kernel segments, Delta(s) = s I - A1 - sum_k A_k e^{-s h_k}
    - sum_j int_{a_j}^{b_j} A3_j (m_j(tau) (x) I) e^{s tau} dtau (the paper's A2 and A3
    among them), and dDelta/ds = I + sum_k h_k A_k e^{-s h_k} - sum_j int tau (...).

    Parameters
    ----------
    system : DelaySystem
    r : float
    s : complex or array of complex
    derivative : bool
        Also return dDelta/ds.

    Returns
    -------
    (..., n, n) complex array (and its derivative)
    """
    check_system(system)
    r = check_delay(r)
    s_arr = np.asarray(s, dtype=complex)
    P = CharacteristicProblem(system, r)
    with np.errstate(all="ignore"):
        D, Dp, _ = P.delta(s_arr.ravel(), derivative=derivative)
    shape = s_arr.shape + (P.n, P.n)
    if derivative:
        return D.reshape(shape), np.array(Dp).reshape(shape)
    return D.reshape(shape)
