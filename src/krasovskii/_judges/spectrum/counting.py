"""How many characteristic roots lie in Re s >= alpha: the argument principle on det Delta.

Every root with Re s >= alpha lies in the box [alpha, x] x [-y, y] of
:meth:`CharacteristicProblem.region` (the root bound R(alpha) and the Bauer-Fike discs around the
eigenvalues of A1).  The number of zeros of det Delta(s) inside a slightly larger box is
its winding number along the boundary; the system is real, det Delta(conj s) =
conj det Delta(s), so it is twice the change of arg det Delta along the upper half of the
boundary, (x', 0) -> (x', y') -> (alpha, y') -> (alpha, 0), divided by 2 pi.

The change of arg is evaluated with error control: the path is sampled adaptively until,
between neighbouring samples, arg det Delta moves by less than pi/4 and |det Delta| by
less than a factor e^{1/2}, and every segment is confirmed by its midpoint (the two
halves add up to the whole, so no turn of the argument hides between samples); at every
sample the relative residual sigma_min(Delta(s)) / scale(s) must stay above
:data:`_CONTOUR_TOL`, so that the evaluation error of Delta (~1e-13 of its scale) moves
det Delta by at most ~1e-2 of itself (a root on or next to the path makes the count
unknown).  The sum of the increments is then within 0.05
of an integer multiple of pi, or the count is unknown.

This is error control in floating point, not a proof (the roots themselves are proved
by :mod:`.validate`): a turn of the argument could hide between two samples only if
det Delta varied on a scale finer than the samples although its values and their
midpoints agree with a smooth, slowly turning function.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Optional

import numpy as np

from .caches import QUIET, quiet_numpy
from .characteristic import CharacteristicProblem

#: smallest relative residual sigma_min(Delta) / scale accepted on the contour: Delta(s)
#: is evaluated to ~1e-13 of its scale, so det Delta keeps its argument to ~1e-2 above it
_CONTOUR_TOL = 1e-11
#: the most samples of det Delta for one count (beyond: unknown)
MAX_CONTOUR_SAMPLES = 40000
_MAX_ARG_STEP = math.pi / 4
_MAX_LOG_STEP = 0.5
#: the largest (width + height) r of a counting box (beyond: the count is not attempted)
_MAX_REGION = 1e6
_DEBUG = False
#: the new points of a coarse segment (quarters) and of a fine unverified one (midpoint)
_QUARTERS = np.array([[0.25, 0.5, 0.75]])
_MIDPOINT = np.array([[0.5, np.nan, np.nan]])
arctan2 = np.arctan2
count = np.count_nonzero  # (for .any() and .all() of bool arrays: the same truth, cheaper)


class RootCount(NamedTuple):
    """The number of roots with Re s >= ``alpha`` (None when it could not be settled,
    ``reason`` says why) and the samples of det Delta it took."""

    number: Optional[int]
    alpha: float
    reason: str
    samples: int


def _evaluate(P: CharacteristicProblem, s: np.ndarray):
    """(unit phase of det Delta, log |det Delta|, relative residual) at the points s.

    For n > 1 the residual sigma_min / scale is bounded below first by
    |det| / (||Delta||_F^{n-1} scale) (sigma_min >= |det| / sigma_max^{n-1}); the singular
    values are computed only where that bound is below :data:`_CONTOUR_TOL`."""
    if not QUIET.depth:  # (errors ignored: inside quiet_numpy, without a nested errstate)
        with quiet_numpy():
            return _evaluate(P, s)
    D, _, J = P.delta(s)
    if P.n == 1:  # (|d| once: it is also sigma_min, as in P.residual_of)
        d = D[:, 0, 0]
        ad = np.abs(d)
        sc = P.scale(s, J)
        res = ad / sc
        bad = ~(np.isfinite(res) & np.isfinite(sc))
        if count(bad):
            res[bad] = np.inf
        return d / ad, np.log(ad), res
    ok = np.isfinite(D).all(axis=(1, 2))
    ph = np.full(s.shape, np.nan, complex)
    lg = np.full(s.shape, np.nan)
    if np.count_nonzero(ok):
        ph[ok], lg[ok] = np.linalg.slogdet(D[ok])
    fro = np.sqrt(np.sum(np.abs(D) ** 2, axis=(1, 2)))
    res = np.exp(lg - (P.n - 1) * np.log(fro)) / P.scale(s, J)
    low = ~(res >= _CONTOUR_TOL)
    if np.count_nonzero(low):
        res[low] = P.residual_of(D[low], s[low], None if J is None else J[low])
    return ph, lg, res


def count_roots(P: CharacteristicProblem, alpha: float, *, hints=(),
                max_samples: int = MAX_CONTOUR_SAMPLES) -> RootCount:
    """The number of characteristic roots (with multiplicity) with Re s >= alpha.

    Parameters
    ----------
    P : CharacteristicProblem
        The system at one delay.
    alpha : float
        The left edge of the region.
    hints : sequence of complex
        Known roots: the samples on the edge Re s = alpha start dense (geometrically
        spaced) next to each, which saves refinement steps (the count does not trust them).
    max_samples : int
        The most evaluations of det Delta.

    Returns
    -------
    RootCount
    """
    box = P.region(alpha)
    if box is None:
        return RootCount(0, alpha, "", 0)  # the root bound leaves no room right of alpha
    x, y = box
    if not (math.isfinite(x) and math.isfinite(y)):
        return RootCount(None, alpha, "the root bound is not finite", 0)
    pad = 0.05 * max(x - alpha, y) + 1e-3 * (1.0 + abs(alpha)) + 0.1 / P.H
    X, Y = x + pad, y + pad
    if not (X - alpha + Y) * P.H <= _MAX_REGION:
        return RootCount(None, alpha, f"the counting region is too large (|s| r up to "
                                      f"{(X - alpha + Y) * P.H:.3g})", 0)
    corners = np.array([complex(X, 0.0), complex(X, Y), complex(alpha, Y), complex(alpha, 0.0)])
    # the edges' lengths: |Y|, |alpha - X|, |Y| (the differences of the corners are real
    # or imaginary, so these are the same floats as np.abs(np.diff(corners)))
    lengths = (abs(Y), abs(alpha - X), abs(Y))
    # first samples: a few per unit of |s| H on each edge (e^{-s h} turns by h Im s,
    # h <= H the longest delay or window edge; H = r for the paper's model)
    t = [np.zeros(1)]
    for k, L in enumerate(lengths):
        m = int(min(max(8, math.ceil(L * P.H * 0.7) + 8), max_samples // 4))
        t.append(k + np.arange(1, m + 1) / m)
    # next to a known root at distance d from the left edge, samples at d 2^k,
    # k = -1 .. min(log2(Y / d), 60) + 1, around it (a conjugate pair gives the same
    # samples: each (Re, |Im|) once; all hints at once, the same numbers as one by one)
    seen = {}
    for zh in np.asarray(hints, complex).ravel().tolist():
        d = abs(zh.real - alpha)
        yh = abs(zh.imag)
        if math.isfinite(d) and 0 < d < Y and yh <= Y:
            seen.setdefault((d, yh), min(int(math.log2(Y / d)), 60) + 1)
    if seen:
        dd = np.array([k[0] for k in seen])
        yy = np.array([k[1] for k in seen])
        top = np.array(list(seen.values()))
        ks = np.arange(-1, int(top.max()) + 1)
        off = dd[:, None] * 2.0 ** ks[None, :]
        valid = ks[None, :] <= top[:, None]
        ys = np.concatenate([yy, (yy[:, None] + off)[valid], (yy[:, None] - off)[valid]])
        ys = ys[(ys > 0) & (ys < Y)]
        t.append(3.0 - ys / Y)
    # np.unique without its dispatch (no NaN here): sorted, equal neighbours dropped
    t = np.concatenate(t)
    t.sort()
    t = t[np.concatenate(([True], t[1:] != t[:-1]))]

    def point(tt):
        k = np.minimum(np.floor(tt).astype(int), 2)
        f = tt - k
        return corners[k] + f * (corners[k + 1] - corners[k])

    def at(tt):
        ph, lg, res = _evaluate(P, point(tt))
        return ph, lg, res

    ph, lg, res = at(t)
    verified = np.zeros(t.size - 1, bool)
    while True:
        if not (count(np.isfinite(ph)) == ph.size and count(np.isfinite(lg)) == lg.size):
            return RootCount(None, alpha, "det Delta is not finite on the counting contour "
                                          "(ill-scaled data)", t.size)
        if count(res < _CONTOUR_TOL):
            bad = point(t[res < _CONTOUR_TOL][:1])[0]
            return RootCount(None, alpha, f"a root lies next to the counting contour (near "
                                          f"{bad.real:.6g}{bad.imag:+.6g}i)", t.size)
        # (np.angle is arctan2(imag, real), np.diff a[1:] - a[:-1]: the same floats)
        q = ph[1:] / ph[:-1]
        inc = arctan2(q.imag, q.real)
        dl = np.abs(lg[1:] - lg[:-1])
        coarse = (np.abs(inc) > _MAX_ARG_STEP) | (dl > _MAX_LOG_STEP)
        todo = coarse | ~verified
        if not count(todo):
            break
        if t.size + np.count_nonzero(todo) > max_samples:
            return RootCount(None, alpha, f"the argument of det Delta did not settle in "
                                          f"{max_samples} samples", t.size)
        idx = np.flatnonzero(todo)
        if _DEBUG:
            print("iter", t.size, idx.size, np.count_nonzero(coarse))
        # a coarse segment is cut in four; a fine one unverified gets its midpoint, and is
        # confirmed when its halves add up to it and are fine themselves
        frac = np.where(coarse[idx, None], _QUARTERS, _MIDPOINT)
        tn = t[idx, None] + frac * (t[idx + 1] - t[idx])[:, None]
        keep = np.isfinite(tn)
        tm = tn[keep]
        counts = keep.sum(axis=1)  # new points per segment (3 or 1)
        ph_new, lg_new, res_new = at(tm)  # (in the order of tm: row by row)
        if count(keep[:, 0]) == idx.size:  # (always: the first point of each row)
            first = np.cumsum(counts) - counts  # its place in tm
            phm, lgm = ph_new[first], lg_new[first]
        else:  # pragma: no cover - a non-finite sample time
            phn = np.full(tn.shape, np.nan, complex)
            lgn = np.full(tn.shape, np.nan)
            phn[keep], lgn[keep] = ph_new, lg_new
            phm, lgm = phn[:, 0], lgn[:, 0]
        q = phm / ph[idx]
        h1 = arctan2(q.imag, q.real)
        q = ph[idx + 1] / phm
        h2 = arctan2(q.imag, q.real)
        fine = (np.abs(h1) <= _MAX_ARG_STEP) & (np.abs(h2) <= _MAX_ARG_STEP) & \
            (np.abs(lgm - lg[idx]) <= _MAX_LOG_STEP) & (np.abs(lg[idx + 1] - lgm) <= _MAX_LOG_STEP)
        agree = np.abs(h1 + h2 - inc[idx]) <= 1e-6
        done = ~coarse[idx] & fine & agree
        t = np.concatenate([t, tm])
        order = np.argsort(t, kind="stable")
        t = t[order]
        ph = np.concatenate([ph, ph_new])[order]
        lg = np.concatenate([lg, lg_new])[order]
        res = np.concatenate([res, res_new])[order]
        pieces = np.ones(verified.size, int)
        pieces[idx] = 1 + counts
        vd = verified.copy()
        vd[idx] = done
        # old segment i -> its pieces (the new points lie inside it, in order)
        verified = np.repeat(vd, pieces)
    q = ph[1:] / ph[:-1]
    total = float(np.sum(arctan2(q.imag, q.real)))
    w = total / math.pi  # twice the half contour, over 2 pi
    k = int(round(w))
    if abs(w - k) > 0.05 or k < 0:
        return RootCount(None, alpha, f"the winding number of det Delta is not an integer "
                                      f"({w:.3g})", t.size)
    return RootCount(k, alpha, "", t.size)
