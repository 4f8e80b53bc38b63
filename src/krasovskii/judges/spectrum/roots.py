"""The public functions: spectrum, spectral_abscissa, characteristic_matrix.

The number of nodes N is chosen from an a-priori bound: a root with Re s >= alpha satisfies
|s| <= ||A(s)|| <= ||A1|| + ||A2|| e^{-alpha r} + int ||A3~(tau)|| e^{alpha tau} dtau =: R(alpha),
and the collocation resolves every eigenvalue with |s| r up to about rho_max(N) (the
Chebyshev interpolation error of e^{s theta} on [-r, 0] is below 1e-6 there).  N is
increased until R(alpha) r <= rho_max(N) for alpha the real part of the last reported root,
so that no root to the right of it is missed (``complete``).
"""

from __future__ import annotations

from numbers import Integral
from typing import Optional

import numpy as np

from ..._validate import as_positive
from ...errors import ValidationError
from ...model.system import DelaySystem
from .characteristic import _Problem, _check_system
from .collocation import _N_cap, _N_for
from .refine import _order, _roots_at
from .result import SpectrumResult

__all__ = ["spectrum", "spectral_abscissa", "characteristic_matrix"]


def _ode_roots(P: _Problem):
    ev = np.linalg.eigvals(P.A1).astype(complex)
    real = np.abs(ev.imag) <= 1e-14 * (1 + np.abs(ev))
    ev[real] = ev[real].real
    res = P.residual(ev)
    o = _order(ev)
    return ev[o], res[o]


def _check_N(N):
    if N is None:
        return None
    if isinstance(N, bool) or not isinstance(N, Integral) or N < 2:
        raise ValidationError(f"N: expected an integer >= 2 (collocation intervals), got {N!r}")
    return int(N)


def _compute(system, r, count, N):
    _check_system(system)
    r = as_positive(r, "r")
    if isinstance(count, bool) or not isinstance(count, Integral) or count < 1:
        raise ValidationError(f"count: expected a positive integer, got {count!r}")
    N = _check_N(N)
    P = _Problem(system, r)
    if not (P.has_delay or P.has_kernel):
        z, e = _ode_roots(P)
        z, e = z[:count], e[:count]
        return z, e, 0, 0, r, True
    auto = N is None
    if auto:
        N = _N_for(P.bound(-1.0 / r) * r * 1.1, P.n)
    N_cap = _N_cap(P.n)
    looked_further = 0
    while True:
        z, e, dropped, rho_max = _roots_at(P, N, count, trusted_only=auto)
        z, e = z[:count], e[:count]
        # complete: the root bound at the last reported root lies in the resolved disc,
        # so every root to its right has been found
        need = P.bound(float(z[-1].real)) * r * 1.1 if z.size else np.inf
        complete = need <= rho_max
        if not auto or N >= N_cap:
            break
        if complete:
            if z.size >= count or looked_further >= 2:
                break
            # fewer roots than asked for in the resolved disc: look a little further
            looked_further += 1
            N = min(2 * N, N_cap)
            continue
        # grow at most geometrically: a larger N may find roots further right, which
        # lowers the bound
        N_new = _N_for(need, P.n) if np.isfinite(need) else 2 * N
        N = min(max(N_new, N + 1), 2 * N, N_cap)
    return z, e, dropped, N, r, bool(complete)


def spectrum(system: DelaySystem, r: float, *, count: int = 6,
             N: Optional[int] = None, validate: bool = False,
             exact: Optional[dict] = None) -> SpectrumResult:
    """The rightmost characteristic roots of the open-loop system (u = w = 0).

    Pseudospectral (Chebyshev) collocation of the infinitesimal generator (Breda, Maset &
    Vermiglio 2005) gives candidates; each is refined by Newton's method on the exact
    characteristic equation det Delta(s) = 0 with the kernel transform in closed form, and
    kept only if its relative residual is at rounding level.

    Parameters
    ----------
    system : DelaySystem
        Only A1, A2, A3 and the basis are used (apply :meth:`DelaySystem.closed_loop`
        first for a closed loop).
    r : float
        The delay, > 0.
    count : int
        How many roots (conjugates counted separately) to return.
    N : int, optional
        Number of collocation intervals.  By default it is chosen, and increased, until the
        root bound certifies that no root to the right of the last one returned is missed.
    validate : bool
        Prove each root in ball arithmetic on the exact characteristic equation
        (:func:`~.validate.validate_roots`): ``validated``, ``enclosure_radius`` and
        ``abscissa_validated`` of the result; the abscissa is then the largest real part
        of a validated root (NaN if none is).
    exact : dict, optional
        Exact data for the validation (see :func:`~.validate.validate_roots`); by default
        the model's floats, read as the binary rationals they are.

    Returns
    -------
    SpectrumResult

    Raises
    ------
    ValidationError
        If ``r`` is not a finite positive number, or ``count``/``N`` are not valid.

    Examples
    --------
    >>> from krasovskii.io import read_system_file, example_path
    >>> sys = read_system_file(example_path("example_4_1")).system   # doctest: +SKIP
    >>> spectrum(sys, 0.13).abscissa                                  # doctest: +SKIP
    -0.0220802...
    """
    z, e, dropped, N, r, complete = _compute(system, r, count, N)
    roots = np.array(z, dtype=complex)
    res = np.array(e, dtype=float)
    roots.setflags(write=False)
    res.setflags(write=False)
    abscissa = float(roots[0].real) if roots.size else float("nan")
    out = SpectrumResult(roots=roots, abscissa=abscissa, dropped_spurious=int(dropped),
                         residuals=res, N=int(N), r=float(r), complete=complete)
    if validate:
        from .validate import validated_result
        out = validated_result(system, out, exact)
    return out


def spectral_abscissa(system: DelaySystem, r: float, *, N: Optional[int] = None) -> float:
    """max Re s over the characteristic roots (the fast path of :func:`spectrum`).

    Same machinery with ``count=1``: one collocation eigenvalue problem (cached
    quadrature and differentiation matrices per basis, r and N) and a few vectorised Newton
    steps on the exact characteristic equation.  NaN if no root could be verified, or if
    (with the automatic N) the size cap was reached before the result was certified
    complete: callers read NaN as "not known to be stable".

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
    z, _, _, _, _, complete = _compute(system, r, 1, N)
    if not z.size:
        return float("nan")
    if not complete and N is None:
        # the discretisation hit its size cap before it could certify that no root lies
        # to the right of the one found: "unknown" (NaN), never a possibly false "stable".
        # Every judge treats NaN as not stable.
        return float("nan")
    return float(z[0].real)


def characteristic_matrix(system: DelaySystem, r: float, s, *, derivative: bool = False):
    """Delta(s) = s I - A1 - A2 e^{-s r} - sum_i J_i(s) A3_i, vectorised over s.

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
    _check_system(system)
    r = as_positive(r, "r")
    s_arr = np.asarray(s, dtype=complex)
    P = _Problem(system, r)
    D, Dp, _ = P.delta(s_arr.ravel(), derivative=derivative)
    shape = s_arr.shape + (P.n, P.n)
    if derivative:
        return D.reshape(shape), np.array(Dp).reshape(shape)
    return D.reshape(shape)
