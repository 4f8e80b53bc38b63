"""The L2 gain (H-infinity norm) sup_w sigma_max(G(i w)) of the channel w -> z.

For an exponentially stable system (decided by the characteristic roots) the supremum is
searched in three parts:

1. a dense grid on [0, w_hi] -- geometric from 1e-4 (times the smallest root modulus if
   that is below 1), then linear with 12 points per period 2 pi / r of the factor
   e^{-i w r} -- enriched around the imaginary part of every computed characteristic root
   (narrow resonance peaks), followed by a bounded scalar optimisation of the largest local
   maxima;
2. above w_hi the factor z = e^{-i w r} is the only fast variable (J(i w) =
   (i w I + M)^{-1}(m(0) - z m(-r))).  Treating z as a free point of the unit circle gives
   the envelope f*(w) = max_{|z|=1} sigma_max F(w, z) >= sigma_max G(i w), which varies
   slowly (on a log scale) and tends to sigma_max(D2).  Wherever f* exceeds the best value
   found, the dense search is extended there;
3. the limit: sigma_max G(i w) -> sigma_max(D2) as w -> infinity (the C2 e^{-i w r} term
   multiplies (i w I - A)^{-1} B2 = O(1/w)).  When no finite frequency beats it, the gain
   is sigma_max(D2) and ``peak_frequency`` is inf.

With further delays and kernel segments (issue 17) r is H, the longest delay or window
edge, in the grid step; the envelope has one factor e^{-i w l} per distinct lag l
(:meth:`~.transfer.Channel.envelope`); and the limit is still sigma_max(D2): the delayed
inputs B2_k w(t - h_k) act through Delta(i w)^{-1} = O(1/w) like B2, and the model has no
delayed feedthrough of w.
"""

from __future__ import annotations

import math
import numpy as np

from ... import _limits as limits
from ..._validate import as_positive
from ..._model.system import DelaySystem
from .._checks import check_delay
from ..spectrum.characteristic import check_system
from ..spectrum.roots import spectrum
from .result import L2GainResult
from .transfer import Channel, lag_max, scaled_norm2

__all__ = ["l2_gain", "L2GainResult"]


def _band_size(w_lo: float, w_hi: float, rel: float, lin: float) -> float:
    """The number of points :func:`_band_grid` would make (without making them)."""
    if not (math.isfinite(w_hi) and w_lo > 0):
        return math.inf
    w_switch = lin / rel
    size = 1.0
    if w_lo < min(w_switch, w_hi):
        size += math.ceil(math.log(min(w_switch, w_hi) / w_lo) / math.log1p(rel)) + 1
    start = max(w_switch, w_lo)
    if start < w_hi:
        size += math.ceil((w_hi - start) / lin) + 1
    return size


def _band_grid(w_lo: float, w_hi: float, rel: float, lin: float) -> np.ndarray:
    """0, then geometric from w_lo with ratio 1 + rel until the step reaches lin, then linear."""
    w_switch = lin / rel
    pts = [np.array([0.0])]
    if w_lo < min(w_switch, w_hi):
        k = int(math.ceil(math.log(min(w_switch, w_hi) / w_lo) / math.log1p(rel)))
        pts.append(w_lo * (1.0 + rel) ** np.arange(k + 1))
    start = max(w_switch, w_lo)
    if start < w_hi:
        k = int(math.ceil((w_hi - start) / lin))
        pts.append(start + lin * np.arange(k + 1))
    return np.unique(np.concatenate(pts))


_MAX_EXTENSION = 2e5  # most points of one extension of the dense band
_ENVELOPE_PER_DECADE = 50


def _tail_envelope(ch: "Channel", lo: float, tol_abs: float, limit: float):
    """Upper estimates of sigma_max G(i w) on [lo, w_top] and beyond.

    w_top is where the crude bound ||G - D2|| <= c_bar ||B2|| / (w - a_bar) falls below
    ``tol_abs``.  Between the log-spaced points the envelope is bounded by its value plus
    half its second difference (it is smooth on a log scale).

    Returns (w grid, upper estimates there, bound beyond w_top).
    """
    K = ch.c_bar * ch.b_norm
    w_top = max(10.0 * lo, ch.a_bar + K / tol_abs) if K > 0 else 10.0 * lo
    w_top = min(w_top, lo * 1e12)
    npts = int(math.ceil(_ENVELOPE_PER_DECADE * math.log10(w_top / lo))) + 1
    wt = np.geomspace(lo, w_top, npts)
    f, _ = ch.envelope(wt)
    d2 = np.zeros_like(f)
    if f.size > 2:
        d2[1:-1] = np.abs(f[2:] - 2 * f[1:-1] + f[:-2])
        d2[0], d2[-1] = d2[1], d2[-2]
        pad = np.concatenate([[d2[0]], d2, [d2[-1]]])
        d2 = np.maximum(np.maximum(pad[:-2], pad[1:-1]), pad[2:])
    U = f + 0.5 * d2
    return wt, U, limit + ch.tail_bound(w_top)


def _linear_grid(a: float, b: float, h: float) -> np.ndarray:
    k = max(1, int(math.ceil((b - a) / h)))
    return np.linspace(a, b, k + 1)


_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
_MAX_PEAKS = 256  # local maxima refined per scan


class _Search:
    """Running maximum of sigma_max G(i w) over evaluated points."""

    def __init__(self, ch: Channel):
        self.ch = ch
        self.best = -np.inf
        self.w_best = np.nan

    def _g(self, w):
        g = self.ch.gain_at(w)
        return np.where(np.isfinite(g), g, -np.inf)

    def scan(self, w: np.ndarray, chunk: int = 4096):
        """Evaluate on the sorted grid w, then refine its promising local maxima.

        A local maximum is refined unless its parabolic estimate (through it and its two
        neighbours), plus twice the parabola's rise as a margin, is below the best estimate.
        """
        g = np.concatenate([self._g(w[i:i + chunk]) for i in range(0, w.size, chunk)])
        self._update(w, g)
        if w.size < 3:
            return
        left = np.concatenate([[-np.inf], g[:-1]])
        right = np.concatenate([g[1:], [-np.inf]])
        idx = np.flatnonzero((g >= left) & (g >= right) & np.isfinite(g))
        if idx.size == 0:
            return
        est = g[idx].copy()
        rise = np.zeros(idx.size)
        inner = (idx > 0) & (idx < w.size - 1)
        i = idx[inner]
        ga, gb, gc = g[i - 1], g[i], g[i + 1]
        curv = ga - 2 * gb + gc
        with np.errstate(all="ignore"):
            bump = np.where(curv < 0, (ga - gc) ** 2 / (-8.0 * curv), 0.0)
        bump = np.minimum(np.nan_to_num(bump, nan=0.0, posinf=0.0), np.abs(gb))
        est[inner] = gb + bump
        rise[inner] = bump
        top = float(np.max(est))
        keep = est + 2.0 * rise >= top - 1e-12 * abs(top)
        cand = idx[keep][np.argsort(-est[keep])][:_MAX_PEAKS]
        lo = w[np.maximum(cand - 1, 0)]
        hi = w[np.minimum(cand + 1, w.size - 1)]
        self.refine(lo, hi)

    def refine(self, a, b, iters: int = 48):
        """Batched golden-section search for the maximum of sigma_max G on each [a_k, b_k]."""
        a = np.array(a, dtype=float, ndmin=1)
        b = np.array(b, dtype=float, ndmin=1)
        ok = b > a
        a, b = a[ok], b[ok]
        if a.size == 0:
            return
        c = b - _GOLDEN * (b - a)
        d = a + _GOLDEN * (b - a)
        fc, fd = self._g(c), self._g(d)
        self._update(c, fc)
        self._update(d, fd)
        for _ in range(iters):
            left = fc >= fd  # the maximum is in [a, d]
            b = np.where(left, d, b)
            a = np.where(left, a, c)
            c_new = np.where(left, b - _GOLDEN * (b - a), d)
            d_new = np.where(left, c, a + _GOLDEN * (b - a))
            x = np.where(left, c_new, d_new)  # the one new point of each bracket
            fx = self._g(x)
            self._update(x, fx)
            fc, fd = np.where(left, fx, fd), np.where(left, fc, fx)
            c, d = c_new, d_new
            if np.all(b - a <= 1e-11 * np.maximum(1.0, np.abs(a) + np.abs(b))):
                break

    def _update(self, w, g):
        k = int(np.argmax(g))
        if g[k] > self.best:
            self.best = float(g[k])
            self.w_best = float(w[k])


def l2_gain(system: DelaySystem, r: float, *, rtol: float = 1e-7) -> L2GainResult:
    """The L2 gain sup_w sigma_max(G(i w)) of the disturbance channel w -> z (u = 0).

    Parameters
    ----------
    system : DelaySystem
        Apply :meth:`DelaySystem.closed_loop` first to analyse a closed loop.
    r : float
        The delay, > 0.
    rtol : float
        Relative tolerance of the high-frequency check: the search stops when the
        envelope above the band is below gain (1 + rtol).

    Returns
    -------
    L2GainResult
        ``gain = inf`` with ``status = "unstable"`` when a characteristic root has
        Re s >= 0; ``gain = NaN`` with ``status = "stability unknown"`` when the roots
        cannot settle stability (``reason`` says why).

    Raises
    ------
    ValidationError, LimitError
        For an invalid r or rtol, r beyond the limit ``delay``, or a dense band of more
        than ``frequency_points`` frequencies (checked before any evaluation).

    Notes
    -----
    The characteristic roots (:func:`spectrum`) decide stability and seed the search:
    the imaginary part of each root is a candidate resonance.  See the module docstring
    for the three parts of the search (band, envelope, limit).
    """
    check_system(system)
    r = check_delay(r)
    rtol = as_positive(rtol, "rtol")
    with np.errstate(all="ignore"):
        return _l2_gain(system, r, rtol)


def _unsettled(sp, limit, r) -> "L2GainResult":
    """The result when the roots do not say "stable": inf (unstable) or NaN (unknown)."""
    if sp.verdict == "unstable":
        z = sp.roots[0]
        where = f"{z.real:+.6g}" + (f" {z.imag:+.6g}i" if z.imag else "")
        return L2GainResult(gain=np.inf, peak_frequency=np.nan, status="unstable",
                            abscissa=float(sp.abscissa), limit=limit, tail_bound=np.inf,
                            band=0.0, evaluations=0, r=r,
                            reason=f"characteristic root {where} with Re s >= 0: not "
                                   f"exponentially stable, no finite L2 gain")
    return L2GainResult(gain=np.nan, peak_frequency=np.nan, status="stability unknown",
                        abscissa=np.nan, limit=limit, tail_bound=np.inf, band=0.0,
                        evaluations=0, r=r,
                        reason=f"the characteristic roots could not settle stability: "
                               f"{sp.reason}")


def _l2_gain(system, r, rtol):
    H = lag_max(system, r)  # the longest delay or window edge (r for the paper's model)
    lin = np.pi / (6.0 * H)  # 12 points per period of e^{-i w H}, the fastest factor
    # the roots decide stability and seed the search: every root closer to the axis than
    # the grid step (a peak narrower than the grid) must be among them
    count = max(12, 4 * system.n)
    sp = spectrum(system, r, count=count)
    while (sp.roots.size >= count and sp.roots[-1].real > -lin and count < 96
           and sp.verdict == "stable"):
        count *= 2
        sp = spectrum(system, r, count=count)
    limit = scaled_norm2(system.D2) if system.D2.size else 0.0
    if sp.verdict != "stable":
        return _unsettled(sp, limit, r)
    abscissa = sp.abscissa
    if system.m == 0 or system.q == 0:
        return L2GainResult(gain=0.0, peak_frequency=0.0, status="no channel",
                            abscissa=abscissa, limit=0.0, tail_bound=0.0, band=0.0,
                            evaluations=0, r=r)
    ch = Channel(system, r)
    roots = np.asarray(sp.roots)
    roots = roots[roots.imag >= 0]
    mu_max = ch.mu_max
    im_max = float(np.max(roots.imag)) if roots.size else 0.0
    scale = max(ch.a_bar, mu_max, im_max, 1.0 / H)
    w_hi = 20.0 * scale
    w_lo = 1e-4 * min(1.0, float(np.min(np.abs(roots))) if roots.size else 1.0)
    w_lo = max(w_lo, 1e-12)
    rel = 1.0 / 64

    search = _Search(ch)
    # the size of the dense band, checked before anything is evaluated
    planned = _band_size(w_lo, w_hi, rel, lin)
    limits.check("frequency_points", planned, f"L2-gain search at r = {r:g}",
                 shown=f"{planned:.3g} frequencies (up to w = {w_hi:.3g}, step {lin:.3g})")
    budget = limits.value("frequency_points") if not limits.is_lifted() else math.inf
    grid = _band_grid(w_lo, w_hi, rel, lin)
    # resonances: points around the imaginary part of every root
    seeds = [np.abs(z.imag) + abs(z.real) * np.array([-3, -1, -0.3, 0, 0.3, 1, 3])
             for z in roots if z.imag > 0]
    if seeds:
        grid = np.unique(np.concatenate([grid] + seeds))
        grid = grid[grid >= 0]
    search.scan(grid)
    # each resonance peak: between the half-power points around Im z (and twice as wide)
    res_roots = roots[roots.imag > 0]
    if res_roots.size:
        search.refine(np.maximum(0.0, res_roots.imag - 2 * np.abs(res_roots.real)),
                      res_roots.imag + 2 * np.abs(res_roots.real))
    band = float(grid[-1])

    # high frequencies: the envelope, extended search where it beats the best value
    def tol():
        return rtol * max(search.best, limit, 1e-300)

    tail = np.inf
    reason = ""
    for _ in range(12):
        wt, U, beyond = _tail_envelope(ch, band, tol(), limit)
        tail = max(float(np.max(U)), beyond)
        over = U > max(search.best, limit) + tol()
        if not np.any(over):
            break
        # extend the dense band towards the last frequency where the envelope is too high
        # (at most 4 times further each round: the best value, hence the region, changes)
        k = int(np.max(np.flatnonzero(over)))
        new_top = min(float(wt[min(k + 1, wt.size - 1)]), 4.0 * band,
                      band + _MAX_EXTENSION * lin)
        ext = _linear_grid(band, new_top, lin)
        if ch.evaluations + ext.size > budget:
            reason = (f"the frequency budget ({_fmt_int(budget)} evaluations, limit "
                      f"frequency_points) ran out at w = {band:.4g}")
            break
        search.scan(ext)
        band = new_top
    else:
        wt, U, beyond = _tail_envelope(ch, band, tol(), limit)
        tail = max(float(np.max(U)), beyond)

    gain, peak = search.best, search.w_best
    if limit >= gain:
        gain, peak = limit, np.inf
    status = "ok" if tail <= gain + tol() else "tail uncertain"
    if status == "ok":
        reason = ""
    elif not reason:
        reason = (f"the envelope above w = {band:.4g} stays at {tail:.6g} > the gain found "
                  f"(1 + rtol)")
    if not (math.isfinite(gain) and gain >= 0):
        status, gain = "tail uncertain", np.nan
        reason = "the frequency response is not finite in float64 (ill-scaled data)"
    return L2GainResult(gain=float(gain), peak_frequency=float(peak), status=status,
                        abscissa=float(abscissa), limit=float(limit), tail_bound=float(tail),
                        band=float(band), evaluations=int(ch.evaluations), r=float(r),
                        reason=reason)


def _fmt_int(x) -> str:
    return f"{int(x)}" if x < 1e7 else f"{x:.3g}"
