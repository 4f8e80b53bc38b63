"""The worst-case sinusoid: the sinusoidal disturbance with the largest simulated L2 ratio.

The frequency response G(i omega) of eq (1) picks candidate frequencies and input
directions; each candidate is simulated from zero history and its ||z||_2 / ||w||_2
measured as in :func:`~krasovskii._judges.simulation.l2_gain_estimate`.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar

from ... import _limits as limits
from ..._validate import as_positive, frozen
from ..._errors import ValidationError
from ..._model.system import DelaySystem
from ..._serial import JsonLayout, Serialised
from ..._status import Status, raise_unless
from ..._model.windows import laplace_nodes, laplace_window
from .history import History
from .integrator import integrate, check_horizon
from .l2_estimate import check_io, l2_norms

__all__ = ["SinusoidSearch", "worst_case_sinusoid"]


def _frequency_response(system: DelaySystem, r, omegas, *, K=None) -> np.ndarray:
    """The transfer matrix from w to z on the imaginary axis, G(i omega), shape (k, m, q).

    The Laplace transform of eq (1) (of the closed loop (3) when K is given):

        G(s) = [C1 + C2 e^{-sr} + C3 (J(s) (x) I_n)]
               (sI - A1 - A2 e^{-sr} - A3 (J(s) (x) I_n))^{-1} B2 + D2,

    with J(s) = int_{-r}^0 e^{s tau} m(tau) dtau in closed form
    (:func:`krasovskii.frequency.transfer_function`).  It only picks the input directions
    and frequencies to simulate; the gain estimate itself comes from the time domain.

    Parameters
    ----------
    system : DelaySystem
    r : float
    omegas : array_like
        Real frequencies.
    K : (p, n) array_like, optional
    """
    check_io(system)
    r = as_positive(r, "r")
    if K is not None:
        if system.p == 0:
            raise ValidationError("K: the system has no control input (p = 0, B1 absent)")
        system = system.closed_loop(K)
    try:
        om = np.atleast_1d(np.array(omegas, dtype=float))
    except (TypeError, ValueError):
        raise ValidationError("omegas: expected an array of real frequencies") from None
    if om.ndim != 1 or not np.all(np.isfinite(om)):
        raise ValidationError("omegas: expected a 1-D array of finite frequencies")
    if not system.single_delay:
        return SeveralResponse(system, r)(om)
    from ..frequency import transfer_function  # the closed form, shared with l2_gain
    return transfer_function(system, r, 1j * om)


class SeveralResponse:
    """G(i omega) of a system with several delays (issue 17), shape (k, m, q):

        G(s) = C(s) (s I - A(s))^{-1} B(s) + D2,
        A(s) = A1 + sum_k A_k e^{-s h_k} + sum_j A3_j (J_j(s) (x) I_n),
        C(s) = C1 + sum_k C_k e^{-s h_k} + sum_j C3_j (J_j(s) (x) I_n),
        B(s) = B2 + sum_k B2_k e^{-s h_k},

    with J_j(s) = int_{a_j}^{b_j} e^{s tau} m_j(tau) dtau = e^{s b_j} int_{-L_j}^0
    e^{s sigma} m_j(b_j + sigma) dsigma in closed form (``laplace_window``, its quadrature
    nodes computed once per window).  It only picks the frequencies and directions to
    simulate; NaN where sI - A(s) is singular.
    """

    def __init__(self, system: DelaySystem, r: float):
        self.system = system
        self.disc = system.discrete_terms(r)
        self.windows = []
        for t in system.distributed_terms(r):
            ev = t.basis.evaluator
            shifted = None if ev is None else (lambda x, ev=ev, b=t.b: ev(np.asarray(x) + b))
            M, mb = np.asarray(t.basis.M, float), np.asarray(t.basis(t.b), float)
            nodes = laplace_nodes(M, mb, t.b - t.a, evaluator=shifted)
            self.windows.append((t, M, mb, nodes, shifted))

    def __call__(self, om) -> np.ndarray:
        system = self.system
        s = 1j * np.asarray(om, float).ravel()
        k, n = s.size, system.n
        A = np.broadcast_to(system.A1, (k, n, n)).astype(complex)
        C = np.broadcast_to(system.C1, (k, system.m, n)).astype(complex)
        B = np.broadcast_to(system.B2, (k, n, system.q)).astype(complex)
        with np.errstate(all="ignore"):
            for t in self.disc:
                e = np.exp(-s * t.h)[:, None, None]
                A, C, B = A + e * t.A, C + e * t.C, B + e * t.B2
            for t, M, mb, nodes, shifted in self.windows:
                rho = t.basis.rho
                J = laplace_window(M, mb, s, t.b - t.a, nodes=nodes, evaluator=shifted) \
                    * np.exp(s * t.b)[:, None]
                A = A + np.einsum("ki,aib->kab", J, np.asarray(t.A3).reshape(n, rho, n))
                C = C + np.einsum("ki,aib->kab", J, np.asarray(t.C3).reshape(-1, rho, n))
            Dl = s[:, None, None] * np.eye(n) - A
            G = np.full((k, system.m, system.q), np.nan, complex)
            for i in range(k):
                try:
                    G[i] = C[i] @ np.linalg.solve(Dl[i], B[i]) + system.D2
                except np.linalg.LinAlgError:
                    pass
        return G


@dataclass(frozen=True, eq=False)
class SinusoidSearch(Serialised):
    """The outcome of :func:`worst_case_sinusoid`.

    Attributes
    ----------
    ratio : float
        The best simulated ||z||_2 / ||w||_2 on [0, T] from zero history (a lower bound
        of the L2 gain).
    frequency : float
        The frequency omega of that input.
    direction : (q,) complex ndarray
        The unit input direction v: w_j(t) = |v_j| sin(omega t + arg v_j).
    peak_gain : float
        sigma_max(G(i omega)) at ``frequency``: the steady-state gain the simulated ratio
        approaches from below as T grows (the L2 gain if that frequency is the peak and
        the system is stable).
    frequencies, gains : ndarray
        The frequency grid and sigma_max(G(i omega)) on it.
    candidates : tuple of (frequency, ratio)
        Every simulated candidate.
    T : float
        The horizon.
    status : Status
        COMPUTED (a simulated lower bound of the L2 gain, within the integrator's
        tolerances) or UNKNOWN (the ratio is not finite).
    why : str
        Empty, or why the ratio is unknown.
    """

    ratio: float
    frequency: float
    direction: np.ndarray
    peak_gain: float
    frequencies: np.ndarray = field(repr=False)
    gains: np.ndarray = field(repr=False)
    candidates: tuple = ()
    T: float = 0.0

    _json = JsonLayout(omit=("frequencies", "gains"))

    @property
    def status(self) -> Status:
        """COMPUTED when the best ratio is finite, else UNKNOWN."""
        return Status.COMPUTED if np.isfinite(self.ratio) else Status.UNKNOWN

    @property
    def why(self) -> str:
        """Empty, or why the ratio is unknown."""
        return "" if np.isfinite(self.ratio) else "the simulated L2 ratio is not finite"

    def raise_for_status(self):
        """Return self when COMPUTED, else raise :class:`~krasovskii._errors.ResultError`."""
        return raise_unless(self, (Status.COMPUTED,))

    def to_dict(self) -> dict:
        """JSON-ready dict: ``ratio``, ``frequency``, ``direction`` (complex entries as
        [re, im]), ``peak_gain``, ``candidates``, ``T``, ``status`` and ``why``."""
        return super().to_dict()


def worst_case_sinusoid(system: DelaySystem, r, *, K=None, frequencies=None,
                        T: float = 20.0, candidates: int = 3, rtol: float = 1e-6,
                        atol: float = 1e-10) -> SinusoidSearch:
    """Search sinusoidal disturbances w(t) = Im(v e^{i omega t}) for the largest L2 ratio.

    sigma_max(G(i omega)), with G the transfer matrix w -> z of eq (1) (computed here,
    so that the simulator stays independent of :mod:`krasovskii.frequency`), is evaluated
    on the frequency grid; its ``candidates`` largest local maxima are refined by a
    bounded scalar search and, for each, the input along the top right singular vector v
    of G(i omega),
    w_j(t) = |v_j| sin(omega t + arg v_j), is simulated from zero history on [0, T] and
    ||z||_2 / ||w||_2 computed as in :func:`l2_gain_estimate`.  Every simulated ratio is
    a lower bound of the L2 gain (zero history, finite horizon).

    Parameters
    ----------
    system : DelaySystem
        Must have a disturbance (q > 0) and an output (m > 0).
    r : float
    K : (p, n) array_like, optional
        Evaluate the closed loop (3) under u = K x.
    frequencies : array_like, optional
        The grid of omega > 0.  Default: up to w_hi = max(100, 50 / r, 10 max|Im eig M|),
        400 log-spaced points from 1e-3, a linear grid with 8 points per period 2 pi / r
        of e^{-i omega r}, and the frequencies of the kernel basis.
    T : float
        Simulation horizon.  Transients make the ratio fall short of sigma_max by O(1/T);
        the cost grows like omega T (explicit steps per period of the input).
    candidates : int
        How many local maxima to simulate.
    rtol, atol : float
        Integrator tolerances (a ratio needs far less than a trajectory).

    Returns
    -------
    SinusoidSearch
    """
    check_io(system)
    r, T = check_horizon(r, T)
    rtol = as_positive(rtol, "rtol")
    atol = as_positive(atol, "atol")
    if isinstance(candidates, bool) or not isinstance(candidates, numbers.Integral) \
            or candidates < 1:
        raise ValidationError(f"candidates: expected a positive integer, got {candidates!r}")
    if K is not None:
        if system.p == 0:
            raise ValidationError("K: the system has no control input (p = 0, B1 absent)")
        system = system.closed_loop(K)
    if frequencies is None:
        bases = [system.basis] + [t.basis for t in system.distributed_terms(r)]
        eig = np.abs(np.imag(np.concatenate([np.linalg.eigvals(b.M) for b in bases])))
        hi = max(100.0, 50.0 / r, 10.0 * float(np.max(eig, initial=0.0)))
        # log-spaced, plus 8 points per period 2 pi / H of the factor e^{-i omega H}
        # (H = r for one delay; the longest delay or window edge for several)
        H = r if system.single_delay else system.history_length(r)
        nlin = int(min(20000, np.ceil(8.0 * hi * H / (2.0 * np.pi)) + 1))
        om = np.unique(np.concatenate([np.logspace(-3, np.log10(hi), 400),
                                       np.linspace(0.0, hi, nlin)[1:], eig[eig > 0]]))
    else:
        try:
            om = np.array(frequencies, dtype=float).ravel()
        except (TypeError, ValueError):
            raise ValidationError("frequencies: expected an array of numbers") from None
        if om.size == 0 or not np.all(np.isfinite(om)) or np.any(om <= 0):
            raise ValidationError("frequencies: expected positive finite frequencies")
        om = np.unique(om)

    with np.errstate(all="ignore"):
        return _search(system, r, om, T, candidates, rtol, atol)


def _sigma_max(G: np.ndarray) -> np.ndarray:
    """sigma_max of a stack of matrices; -inf where G is not finite (a root on the axis)
    or LAPACK's SVD does not converge."""
    out = np.full(G.shape[0], -np.inf)
    ok = np.flatnonzero(np.all(np.isfinite(G), axis=(1, 2)))
    if ok.size:
        try:
            out[ok] = np.linalg.svd(G[ok], compute_uv=False)[:, 0]
        except np.linalg.LinAlgError:
            for i in ok:
                try:
                    out[i] = np.linalg.svd(G[i], compute_uv=False)[0]
                except np.linalg.LinAlgError:
                    pass
    return out


def _search(system, r, om, T, candidates, rtol, atol):
    if system.single_delay:
        def response(o):
            return _frequency_response(system, r, o)
    else:  # several delays: the windows' quadrature nodes once for the whole search
        response = SeveralResponse(system, r)

    def sigma(o):
        return float(_sigma_max(response([o]))[0])

    gains = _sigma_max(response(om))
    if not np.any(np.isfinite(gains)):
        raise ValidationError("frequencies: the frequency response is not finite at any "
                              "of them (ill-scaled data, or roots on the imaginary axis)")
    peaks = [i for i in range(om.size)
             if (i == 0 or gains[i] >= gains[i - 1])
             and (i == om.size - 1 or gains[i] >= gains[i + 1])]
    # refine the largest local maxima (cheap: frequency response only), rank the
    # refined values, then simulate the best ``candidates`` of them
    refined = []
    for i in sorted(peaks, key=lambda i: -gains[i])[:max(10, candidates)]:
        o, g = float(om[i]), float(gains[i])
        if 0 < i < om.size - 1:
            opt = minimize_scalar(lambda v: -sigma(v), bounds=(om[i - 1], om[i + 1]),
                                  method="bounded", options={"xatol": 1e-9 * om[i]})
            if -opt.fun > g:
                o, g = float(opt.x), float(-opt.fun)
        refined.append((g, o))
    refined.sort(reverse=True)
    # the explicit steps follow the input too: about omega T / 6 more (checked first)
    fastest = max((o for _, o in refined[:candidates]), default=0.0)
    limits.check("simulation_steps", fastest * T / 6.0, "T",
                 shown=f"omega T / 6 = {fastest * T / 6.0:.3g} steps")
    hist = History(0.0, None, system.n,
                   r if system.single_delay else system.history_length(r))
    tried, best = [], None
    for _, o in refined[:candidates]:
        try:
            _, sv, Vh = np.linalg.svd(response([o])[0])
        except (np.linalg.LinAlgError, ValueError):
            continue  # not finite at this frequency
        v = Vh[0].conj()
        v = v / np.linalg.norm(v)
        amp, ph = np.abs(v), np.angle(v)

        def wfun(t, o=o, amp=amp, ph=ph):
            return amp * np.sin(o * t + ph)

        traj = integrate(system, r, T, hist, None, wfun, rtol, atol, np.array([T]))._trajectory
        zn, wn = l2_norms(traj)
        ratio = zn / wn
        tried.append((o, float(ratio)))
        if best is None or ratio > best[0]:
            best = (float(ratio), o, v, float(sv[0]))
    if best is None:
        raise ValidationError("frequencies: no candidate frequency has a finite response")
    return SinusoidSearch(ratio=best[0], frequency=best[1], direction=np.array(best[2]),
                          peak_gain=best[3], frequencies=frozen(om), gains=frozen(gains),
                          candidates=tuple(tried), T=T)
