"""The H2 norm of the disturbance channel w -> z, computed to a stated accuracy.

For an exponentially stable system with D2 = 0 (u = 0; close the loop first, or pass K)

    ||G||_2^2 = (1/pi) int_0^inf ||G(i w)||_F^2 dw   (= int_0^inf ||z||^2 dt summed over
                                                      unit impulses w = delta e_j)

is computed in two parts (docs/pages/h2.md, section "The exact norm"):

1. **[0, W]: adaptive Gauss-Kronrod.**  Panels of width at most pi / H (half the period
   of the fastest factor e^{-i w H}, H the longest lag), with break points at the
   imaginary parts Im s +- (0, 1, 3) |Re s| of every characteristic root closer to the
   axis than a panel is wide (the resonances); the (10, 21)-point Gauss-Kronrod pair on
   each panel, panels bisected while the sum of |K21 - G10| exceeds a quarter of
   rtol x ||G||_2^2.  |K21 - G10| is the error of the Gauss rule: a generous estimate of
   the Kronrod rule's error.
2. **[W, inf): the high-frequency expansion.**  With s = i w, A(s) = A_d(s) + A_J(s)
   (discrete and kernel parts), likewise C(s), B(s) = B2 + sum_k B2_k e^{-s h_k}, and
   J(s) = (sI + M)^{-1} (e^{s b} m(b) - e^{s a} m(a)) on each kernel window [a, b],

       G = G0 + G1 + R,   G0 = C_d B / s,   G1 = (J1 C3) B / s + C_d A_d B / s^2,

   J1 = (e^{s b} m(b) - e^{s a} m(a)) / s.  G0 and G1 are finite sums of matrices times
   e^{-i w lambda}, so int_W^inf ||G0||^2 + 2 Re <G0, G1> is a sum of
   int_W^inf cos(mu w) / w^2 and int_W^inf sin(mu w) / w^3 (closed forms in Si, Ci).  The
   rest is bounded: ||R(i w)||_F <= K_R / w^3, ||G0||_F <= g0 / w, ||G1||_F <= g1 / w^2 for
   w >= W (norm bounds of the data, with ||Delta^{-1}|| <= 1 / (w - a_bar) and
   ||(i w I + M)^{-1}|| <= 1 / (w - ||M||)), so

       |int_W^inf ||G||^2 - ||G0||^2 - 2 Re <G0, G1>|
           <= (g1^2 + 2 g0 K_R) / (3 W^3) + g1 K_R / (2 W^4) + K_R^2 / (5 W^5),

   and W is chosen so that this is below a quarter of rtol x ||G||_2^2.

The error estimate of the norm is (quadrature estimate + tail bound) / (2 ||G||_2).
Stability is decided first by the counted characteristic roots (:func:`spectrum`): an
unstable system has no H2 norm (undefined), an unknown verdict gives an unknown norm; a
non-zero D2 makes the norm infinite (the impulse passes straight through).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ... import _limits as limits
from ..._serial import JsonLayout, Serialised
from ..._status import Status, raise_unless
from ..._validate import as_matrix, as_positive
from ..._model.system import DelaySystem
from .._checks import check_delay
from ..spectrum.characteristic import check_system
from ..spectrum.roots import spectrum
from .transfer import Channel, lag_max, scaled_norm2

__all__ = ["h2_norm", "H2NormResult"]


# ----------------------------------------------------------------------------- result
@dataclass(frozen=True, eq=False)
class H2NormResult(Serialised):
    """The H2 norm of w -> z.

    Attributes
    ----------
    h2_norm : float
        ||G||_2 = (1/pi int_0^inf ||G(i w)||_F^2 dw)^{1/2}; inf when D2 != 0 (the impulse
        passes straight through to z); NaN when the system is not exponentially stable
        (undefined) or its stability is unknown.
    h2_error_estimate : float
        An estimate of |h2_norm - ||G||_2| (quadrature estimate plus the bound of the
        tail beyond ``band``); 0 for an infinite or trivially zero norm, NaN when undefined.
    stable : bool or None
        Exponential stability by the counted characteristic roots; None when unknown.
    outcome : str
        ``"ok"``; ``"no channel"`` (no w or no z: the norm is 0); ``"infinite"``
        (D2 != 0); ``"unstable"``; ``"stability unknown"``; ``"inaccurate"`` (the
        error estimate exceeds rtol x h2_norm: the frequency budget ran out).
    abscissa : float
        The spectral abscissa (NaN when unknown).
    r : float
        The delay.
    rtol : float
        The requested relative accuracy.
    band : float
        W, the end of the numerically integrated band [0, W].
    tail : float
        The share of ||G||_2^2 from [W, inf) (the closed-form expansion).
    evaluations : int
        Evaluations of G(i w).
    reason : str
        Why the outcome is not "ok" (empty when it is).
    """

    h2_norm: float
    h2_error_estimate: float
    stable: Optional[bool]
    outcome: str
    abscissa: float
    r: float
    rtol: float
    band: float = 0.0
    tail: float = 0.0
    evaluations: int = 0
    reason: str = ""

    _json = JsonLayout(keys={"r": "delay"}, omit=("reason",))

    @property
    def status(self) -> Status:
        """COMPUTED ("ok", "no channel", "infinite"), UNSTABLE ("unstable"), UNKNOWN
        ("stability unknown", "inaccurate")."""
        return {"ok": Status.COMPUTED, "no channel": Status.COMPUTED,
                "infinite": Status.COMPUTED,
                "unstable": Status.UNSTABLE}.get(self.outcome, Status.UNKNOWN)

    @property
    def why(self) -> str:
        """:attr:`reason`."""
        return self.reason

    def raise_for_status(self):
        """Return self when COMPUTED, else raise :class:`~krasovskii._errors.ResultError`."""
        return raise_unless(self, (Status.COMPUTED,))

    def __str__(self) -> str:
        head = f"H2 norm at r = {self.r:g}: "
        if self.outcome in ("unstable", "stability unknown"):
            return head + f"undefined ({self.reason})"
        if self.outcome == "infinite":
            return head + f"inf ({self.reason})"
        text = (f"{head}{self.h2_norm:.12g} +- {self.h2_error_estimate:.2g} "
                f"[{self.outcome}{': ' + self.reason if self.reason else ''}]")
        if self.outcome != "no channel":
            text += (f"\n  integrated on [0, {self.band:.4g}] (tail beyond: "
                     f"{self.tail:.3g} of ||G||_2^2 in closed form); spectral abscissa "
                     f"{self.abscissa:+.6g}; {self.evaluations} evaluations")
        return text


# ----------------------------------------------------------------------------- GK21
_XGK = np.array([0.995657163025808080735527280689003, 0.973906528517171720077964012084452,
                 0.930157491355708226001207180059508, 0.865063366688984510732096688423493,
                 0.780817726586416897063717578345042, 0.679409568299024406234327365114874,
                 0.562757134668604683339000099272694, 0.433395394129247190799265943165784,
                 0.294392862701460198131126603103866, 0.148874338981631210884826001129720])
_WGK = np.array([0.011694638867371874278064396062192, 0.032558162307964727478818972459390,
                 0.054755896574351996031381300244580, 0.075039674810919952767043140916190,
                 0.093125454583697605535065465083366, 0.109387158802297641899210590325805,
                 0.123491976262065851077600525478410, 0.134709217311473325928054001771707,
                 0.142775938577060080797094273138717, 0.147739104901338491374841515972068])
_WGK0 = 0.149445554002916905664936468389821
_WG = np.array([0.066671344308688137593568809893332, 0.149451349150580593145776339657697,
                0.219086362515982043995534934228163, 0.269266719309996355091226921569469,
                0.295524224714752870173892994651338])
#: the 21 Kronrod nodes on [-1, 1], their weights, and the 10-point Gauss weights on them
X21 = np.concatenate([-_XGK, [0.0], _XGK[::-1]])
W21 = np.concatenate([_WGK, [_WGK0], _WGK[::-1]])
W10 = np.zeros(21)
W10[1:10:2] = _WG
W10[11:20:2] = _WG[::-1]


def _gk(f, a, b):
    """(K21, |K21 - G10|) of f on the panels [a_i, b_i] (f vectorised)."""
    c, h = 0.5 * (a + b), 0.5 * (b - a)
    x = c[:, None] + h[:, None] * X21[None, :]
    y = f(x.ravel()).reshape(x.shape)
    k = h * (y @ W21)
    g = h * (y @ W10)
    return k, np.abs(k - g)


# ----------------------------------------------------------------------------- tail
def _merge(terms):
    """[(lag, matrix)] with equal lags (to 1e-12 relative) summed, zero matrices dropped."""
    out = []
    for lag, X in terms:
        X = np.asarray(X, dtype=float)
        if not np.any(X):
            continue
        for i, (l2, Y) in enumerate(out):
            if abs(l2 - lag) <= 1e-12 * max(1.0, abs(lag)):
                out[i] = (l2, Y + X)
                break
        else:
            out.append((float(lag), X))
    return [(l, X) for l, X in out if np.any(X)]


def _exp_integrals(mu, W, k):
    """I_j(mu) = int_W^inf e^{i mu w} w^{-j} dw for j = 2, 3 (returned as I_k)."""
    from scipy.special import sici
    if mu == 0.0:
        return W ** (1 - k) / (k - 1)
    x = abs(mu) * W
    si, ci = sici(x)
    I = -ci + 1j * math.copysign(1.0, mu) * (0.5 * math.pi - si)
    for j in range(2, k + 1):
        I = np.exp(1j * mu * W) * W ** (1 - j) / (j - 1) + (1j * mu / (j - 1)) * I
    return I


class _Tail:
    """The expansion G0 + G1 of G(i w) at high frequency and the bound of the rest."""

    def __init__(self, ch: Channel):
        n, m = ch.n, ch.m
        Cd = [(0.0, ch.C1)] + [(h, Ck) for h, _, Ck, _, _ in ch.terms]
        Ad = [(0.0, ch.A1)] + [(h, Ak) for h, Ak, _, _, _ in ch.terms]
        Bl = [(0.0, ch.B2)] + [(h, Bk) for h, _, _, Bk, _ in ch.terms if Bk is not None]
        Cd, Ad, Bl = _merge(Cd), _merge(Ad), _merge(Bl)
        # the kernel's leading part J1 C3 = (e^{s b} C3(b) - e^{s a} C3(a)) / s
        Ce = []
        self.kernels = []  # (||M||, ||m(a)|| + ||m(b)||, ||A3f||, ||C3f||)
        for seg, basis, (A3f, C3f) in zip(ch.segments, ch.kernel_bases, ch.kernel_flats):
            mb = np.asarray(basis.m0 if seg.b == 0.0 else basis(seg.b), float).ravel()
            ma = np.asarray(basis(seg.a), float).ravel()
            Ce.append((-seg.b, (mb @ C3f).reshape(m, n)))
            Ce.append((-seg.a, -(ma @ C3f).reshape(m, n)))
            self.kernels.append((scaled_norm2(basis.M), float(np.linalg.norm(ma)
                                                            + np.linalg.norm(mb)),
                                 scaled_norm2(A3f), scaled_norm2(C3f)))
        Ce = _merge(Ce)
        self.E = _merge([(lc + lb, C @ B) for lc, C in Cd for lb, B in Bl])
        self.F = _merge([(le + lb, C @ B) for le, C in Ce for lb, B in Bl]
                        + [(lc + la + lb, C @ A @ B) for lc, C in Cd for la, A in Ad
                           for lb, B in Bl])
        self.g0 = sum(np.linalg.norm(X) for _, X in self.E)
        self.g1 = sum(np.linalg.norm(X) for _, X in self.F)
        self.cd = sum(scaled_norm2(X) for _, X in Cd)
        self.ad = sum(scaled_norm2(X) for _, X in Ad)
        self.bF = sum(float(np.linalg.norm(X)) for _, X in Bl)
        self.a_bar = ch.a_bar
        self.M_max = max([k[0] for k in self.kernels], default=0.0)

    def min_band(self) -> float:
        """The smallest W at which the bounds hold with room (w - a_bar >= w / 2)."""
        return 2.0 * max(self.a_bar, self.M_max, 1e-300)

    def remainder_coefficient(self, W: float) -> float:
        """K_R with ||R(i w)||_F <= K_R / w^3 for every w >= W (W >= min_band)."""
        aJ = sum(p * a3 / (W - mu) for mu, p, a3, c3 in self.kernels)
        cJ = sum(p * c3 / (W - mu) for mu, p, a3, c3 in self.kernels)
        wcJ = W * cJ  # w ||C_J|| <= this for w >= W (decreasing in w)
        A = min(self.a_bar, self.ad + aJ)
        C = self.cd + cJ
        # w^2 ||C_J - J1 C3|| <= sum ||M|| p ||C3f|| w / (w - ||M||)
        cJ2 = sum(mu * p * c3 * W / (W - mu) for mu, p, a3, c3 in self.kernels)
        wA_J = W * aJ
        return self.bF * (cJ2 + wcJ * A + self.cd * wA_J
                          + C * A * A * W / (W - self.a_bar))

    def bound(self, W: float) -> float:
        """The bound of int_W^inf | ||G||^2 - ||G0||^2 - 2 Re <G0, G1> | dw."""
        K = self.remainder_coefficient(W)
        g0, g1 = self.g0, self.g1
        return ((g1 * g1 + 2.0 * g0 * K) / (3.0 * W ** 3) + g1 * K / (2.0 * W ** 4)
                + K * K / (5.0 * W ** 5))

    def integral(self, W: float) -> float:
        """int_W^inf ||G0||_F^2 + 2 Re <G0, G1> dw in closed form."""
        total = 0.0
        for l1, X in self.E:
            for l2, Y in self.E:
                c = float(np.sum(X * Y))
                mu = l1 - l2
                if abs(mu) <= 1e-12 * max(1.0, abs(l1), abs(l2)):
                    mu = 0.0
                total += c * float(np.real(_exp_integrals(mu, W, 2)))
        for l1, X in self.E:
            for l2, Y in self.F:
                c = float(np.sum(X * Y))
                mu = l1 - l2
                if abs(mu) <= 1e-12 * max(1.0, abs(l1), abs(l2)):
                    continue  # sin(0) = 0
                total += 2.0 * c * float(np.imag(_exp_integrals(mu, W, 3)))
        return total


# ----------------------------------------------------------------------------- norm
def h2_norm(system: DelaySystem, r: float, *, K=None, rtol: float = 1e-8) -> H2NormResult:
    """The H2 norm ||G||_2 of the disturbance channel w -> z, with an error estimate.

    ||G||_2^2 = (1/pi) int_0^inf ||G(i w)||_F^2 dw is the energy int_0^inf ||z||^2 dt of
    the responses to the unit impulses w = delta(t) e_j (zero initial history), summed
    over j.  Adaptive Gauss-Kronrod quadrature on [0, W] (break points at the resonances,
    the imaginary parts of the rightmost roots) and a closed-form expansion of G beyond W
    with a bound of what it leaves out (see the module docstring and docs/pages/h2.md).

    Parameters
    ----------
    system : DelaySystem
        The open loop (u = 0), or a closed loop from :meth:`DelaySystem.closed_loop`;
        several delays and kernel segments included.
    r : float
        The delay, > 0.
    K : array_like, optional
        A state-feedback gain (p x n): the norm of the closed loop u = K x.
    rtol : float
        The requested relative accuracy of the norm (default 1e-8).

    Returns
    -------
    H2NormResult
        ``h2_norm``, ``h2_error_estimate``, ``stable``; inf when D2 != 0, NaN (with the
        reason) when the system is unstable or its stability unknown.

    Raises
    ------
    ValidationError, LimitError
        Invalid r, K or rtol, or limits they exceed.
    """
    check_system(system)
    r = check_delay(r)
    rtol = as_positive(rtol, "rtol")
    if K is not None:
        system = system.closed_loop(as_matrix(K, "K", (system.p, system.n)))
    with np.errstate(all="ignore"):
        return _h2(system, r, rtol)


def _roots(system, r, width):
    """The spectrum with every root closer to the axis than ``width`` (resonances)."""
    count = max(12, 4 * system.n)
    sp = spectrum(system, r, count=count)
    while (sp.verdict == "stable" and sp.roots.size >= count
           and sp.roots[-1].real > -width and count < 96):
        count *= 2
        sp = spectrum(system, r, count=count)
    return sp


def _h2(system, r, rtol):
    H = lag_max(system, r)
    width0 = math.pi / H  # half the period of the fastest factor e^{-i w H}
    sp = _roots(system, r, width0)
    base = dict(r=float(r), rtol=float(rtol))
    if sp.verdict == "unstable":
        z = sp.roots[0]
        where = f"{z.real:+.6g}" + (f" {z.imag:+.6g}i" if z.imag else "")
        return H2NormResult(np.nan, np.nan, False, "unstable", float(sp.abscissa),
                            reason=f"characteristic root {where} with Re s >= 0: not "
                                   f"exponentially stable, the H2 norm is undefined", **base)
    stable = True if sp.verdict == "stable" else None
    abscissa = float(sp.abscissa) if stable else np.nan
    if system.m == 0 or system.q == 0:
        return H2NormResult(0.0, 0.0, stable, "no channel", abscissa,
                            reason="no disturbance w or no output z: the norm is 0", **base)
    if np.any(np.asarray(system.D2) != 0):
        return H2NormResult(np.inf, 0.0, stable, "infinite", abscissa,
                            reason=f"D2 != 0 (sigma_max(D2) = "
                                   f"{scaled_norm2(system.D2):.6g}): the impulse reaches z "
                                   f"directly, the H2 norm is infinite", **base)
    if stable is None:
        return H2NormResult(np.nan, np.nan, None, "stability unknown", np.nan,
                            reason=f"the characteristic roots could not settle stability: "
                                   f"{sp.reason}", **base)
    ch = Channel(system, r)
    tail = _Tail(ch)
    roots = np.asarray(sp.roots)

    chunk = max(256, (1 << 22) // max(1, system.n * system.n + system.n * system.q))

    def f(w):  # ||G(i w)||_F^2, in chunks (bounded memory for large n)
        out = np.empty(w.size)
        for i in range(0, w.size, chunk):
            Gv = ch.G(1j * w[i:i + chunk])
            out[i:i + chunk] = np.sum(Gv.real ** 2 + Gv.imag ** 2, axis=(1, 2))
        return out

    budget = limits.value("frequency_points") if not limits.is_lifted() else math.inf
    res_roots = roots[roots.imag > 0]
    im_max = float(np.max(res_roots.imag)) if res_roots.size else 0.0
    W_min = max(tail.min_band(), 4.0 * im_max, 4.0 * width0)

    # the smallest band must fit the documented budget before anything is evaluated
    planned = 21.0 * (math.ceil(W_min / width0) + 5 * res_roots.size)
    limits.check("frequency_points", planned, f"H2 norm at r = {r:g}",
                 shown=f"{planned:.3g} frequencies (up to w = {W_min:.3g}, panels of "
                       f"{width0:.3g})")
    # a first estimate of ||G||_2^2 (pi x): a coarse pass on [0, W_min] and the tail there
    breaks = _breaks(0.0, W_min, width0, res_roots)
    q0, _ = _gk(f, breaks[:-1], breaks[1:])
    I0 = float(np.sum(q0)) + tail.integral(W_min)
    target = 0.25 * rtol * max(abs(I0), 1e-300)
    # W: the tail's bound below a quarter of rtol ||G||^2, within the frequency budget
    W = W_min
    W_cap = max(W_min, 0.25 * budget / 21.0 * width0)
    while tail.bound(W) > target and W < W_cap:
        W = min(2.0 * W, W_cap)
    Q, err_q, evals = _adaptive(f, _breaks(0.0, W, width0, res_roots), target, budget, ch)
    T = tail.integral(W)
    Rb = tail.bound(W)
    I = Q + T
    err_I = err_q + Rb
    if not (math.isfinite(I) and I >= -err_I):
        return H2NormResult(np.nan, np.nan, True, "inaccurate", abscissa, band=W,
                            evaluations=int(ch.evaluations),
                            reason="the frequency response is not finite in float64 "
                                   "(ill-scaled data)", **base)
    I = max(I, 0.0)
    norm2 = I / math.pi
    err2 = err_I / math.pi
    norm = math.sqrt(norm2)
    err = err2 / (norm + math.sqrt(max(norm2 - err2, 0.0))) if norm2 > err2 else \
        math.sqrt(norm2 + err2) - norm
    outcome, reason = "ok", ""
    if err > rtol * norm:
        outcome = "inaccurate"
        reason = (f"the error estimate {err:.3g} exceeds rtol x ||G||_2 = {rtol * norm:.3g} "
                  f"(quadrature {err_q / math.pi:.2g}, tail beyond w = {W:.4g}: "
                  f"{Rb / math.pi:.2g}; limit frequency_points)")
    return H2NormResult(float(norm), float(err), True, outcome, abscissa, band=float(W),
                        tail=float(T / math.pi), evaluations=int(ch.evaluations),
                        reason=reason, **base)


def _breaks(a, b, width, res_roots):
    """Panel ends on [a, b]: a grid of step <= width and the resonance points."""
    k = max(1, int(math.ceil((b - a) / width)))
    pts = [np.linspace(a, b, k + 1)]
    for z in res_roots:
        pts.append(z.imag + abs(z.real) * np.array([-3.0, -1.0, 0.0, 1.0, 3.0]))
    x = np.unique(np.concatenate(pts))
    x = x[(x >= a) & (x <= b)]
    return x


def _adaptive(f, breaks, target, budget, ch):
    """Global adaptive GK21 on the panels between ``breaks``: bisect the panels whose
    estimated error is above their share until the sum is below ``target``.

    Returns (integral, error estimate, evaluations)."""
    a, b = breaks[:-1], breaks[1:]
    k, e = _gk(f, a, b)
    for _ in range(60):
        total = float(np.sum(e))
        if total <= target:
            break
        share = 0.5 * target / max(a.size, 1)
        bad = e > share
        if not np.any(bad):
            break
        if ch.evaluations + 42 * int(np.sum(bad)) > budget:
            break
        mid = 0.5 * (a[bad] + b[bad])
        na = np.concatenate([a[bad], mid])
        nb = np.concatenate([mid, b[bad]])
        nk, ne = _gk(f, na, nb)
        a = np.concatenate([a[~bad], na])
        b = np.concatenate([b[~bad], nb])
        k = np.concatenate([k[~bad], nk])
        e = np.concatenate([e[~bad], ne])
    return float(np.sum(k)), float(np.sum(e)), int(ch.evaluations)
