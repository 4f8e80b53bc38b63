"""Every imaginary-axis crossing of the characteristic roots for r in [a, b].

A root crosses the imaginary axis at delay r exactly where Delta(i omega; r) is singular
for some real omega (the data are real, so omega >= 0 suffices).  Such an omega is bounded:
from i omega v = (A1 + A2 e^{-i omega r} + int A3~ e^{i omega tau}) v,

    |omega| <= W = ||A1|| + ||A2|| + int_{-b}^0 ||A3~(tau)|| dtau.

The rectangle [0, W] x [a, b] is covered by cells [w0 +- hw] x [r0 +- hr]; a cell holds no
crossing when

    sigma_min(Delta(i w0; r0)) > Lw hw + Lr hr + eps,

because sigma_min is 1-Lipschitz in Delta and ||dDelta/domega|| <= Lw = 1 + b ||A2|| +
int |tau| ||A3~||, ||dDelta/dr|| = ||s A2 e^{-sr} - e^{-sr} A3~(-r)|| <= Lr = omega ||A2|| +
max ||A3~(-r)|| over the cell's delays (the kernel norms are bounded panel by panel: on
[t, t + h], ||m(tau) - m(t)|| <= (e^{||M|| h} - 1) ||m(t)||); eps allows for the rounding
of Delta.
With several delays (issue 17: h_k(r) = c_k r + o_k, window edges affine in r, the paper's
A2 at r and A3 on [-r, 0] among them) the same scan runs on

    Delta(i omega; r) = i omega I - A1 - sum_k A_k e^{-i omega h_k(r)}
                        - sum_j int_{a_j(r)}^{b_j(r)} A3~_j(tau) e^{i omega tau} dtau

with W = ||A1|| + sum ||A_k|| + sum_j int ||A3~_j||, Lw = 1 + sum_k ||A_k|| max h_k +
sum_j int |tau| ||A3~_j|| and Lr = omega sum_k |c_k| ||A_k|| + sum over the moving window
edges e of |de/dr| max ||A3~_j(e)|| over the cell (d/dr e^{-i omega h_k} =
-i omega c_k e^{-i omega h_k}; a moving edge adds the integrand there times its speed),
the kernel norms bounded panel by panel on the union of each window over [a, b]
(:class:`~.axis_delta.SeveralAxisDelta`).
Strips of delays are halved (and the cells of a strip halved in omega) until every cell is
excluded or the strip is narrower than ``tol / 4``; what remains are small boxes around
the crossings.  Each connected group of boxes is polished by Newton's method in
(omega, r) on u* Delta v = 0 (u, v the singular vectors of the smallest singular value);
a group that touches omega = 0 is a real root: det Delta(0; r) is real, its sign changes
are bisected (a zero without a sign change touches the axis and is noted, direction 0).
The direction of a crossing is sign Re ds/dr = -Re(u* Delta_r v / u* Delta_s v): roots
entering (+1) or leaving (-1) the right half-plane as r grows, one for omega = 0, a
conjugate pair otherwise.  A group Newton cannot explain, or a part of the range left when
the ``budget`` of cell evaluations is spent, is a zone marked unknown, never crossing-free.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..._display import progress_bar
from ..._model.system import DelaySystem
from ..._serial import JsonLayout, Serialised
from .axis_delta import AxisDelta as _Evaluator
from .axis_delta import SeveralAxisDelta

__all__ = ["Crossing", "CrossingZone", "CrossingScan", "imaginary_axis_crossings"]

#: cell evaluations allowed per scan (each a sigma_min of one Delta)
DEFAULT_BUDGET = 1_000_000
#: rounding allowed for Delta, relative to |omega| + ||A1|| + ||A2|| + int ||A3~||
_ROUNDING = {True: 1e-10, False: 1e-8}  # closed form through eig M / the spectrum's J


@dataclass(frozen=True)
class Crossing(Serialised):
    """A root on the imaginary axis: s = +-i ``frequency`` at ``delay``.

    ``direction`` is sign Re ds/dr (+1 entering the right half-plane as r grows, -1
    leaving, 0 touching or undetermined); ``roots`` is 1 (s = 0) or 2 (a conjugate pair).
    """

    delay: float
    frequency: float
    direction: int
    roots: int

    #: a fact found by the scan, not an answer: its fields only, no status
    _json = JsonLayout(status=None)

    @property
    def change(self) -> int:
        """The change of the number of roots in the right half-plane."""
        return self.direction * self.roots


@dataclass(frozen=True)
class CrossingZone:
    """Delays [lo, hi] not proved crossing-free, with the crossings found there; ``unknown``
    says why the zone is not explained (empty when it is)."""

    lo: float
    hi: float
    crossings: tuple = ()
    unknown: str = ""


@dataclass(frozen=True)
class CrossingScan:
    """The result of :func:`imaginary_axis_crossings`: outside the ``zones`` no root lies
    on the imaginary axis for any delay of [a, b]."""

    a: float
    b: float
    tol: float
    zones: tuple
    frequency_bound: float
    evaluations: int
    notes: tuple = ()

    @property
    def crossings(self) -> tuple:
        return tuple(c for z in self.zones for c in z.crossings)

    @property
    def unknown(self) -> tuple:
        return tuple(z for z in self.zones if z.unknown)


class _Budget(Exception):
    pass


def _merge(iv, gap=0.0):
    out = []
    for lo, hi in sorted(iv):
        if out and lo <= out[-1][1] + gap:
            out[-1] = (out[-1][0], max(out[-1][1], hi))
        else:
            out.append((lo, hi))
    return out


class _Cover:
    """The cell exclusion of one scan: a quadtree on (omega, r), every cell of a level
    evaluated at once."""

    def __init__(self, ev, a, b, budget, bar=None):
        self.ev, self.budget, self.evaluations, self.bar = ev, budget, 0, bar
        self.W, self.Lw, self.K3, self.size = ev.bounds(a, b)
        self.rounding = _ROUNDING[ev.fast or not ev.has_kernel]

    def scan(self, lo, hi, intervals, width):
        """Boxes (w_lo, w_hi, r_lo, r_hi) not excluded, and the r-ranges left unscanned
        when the budget ran out."""
        Lw, K3 = self.Lw, self.K3
        floor = self.rounding * self.size
        wc = np.array([0.5 * (x + y) for x, y in intervals])
        hw = np.array([0.5 * (y - x) for x, y in intervals])
        rc, hr = np.full(wc.size, 0.5 * (lo + hi)), np.full(wc.size, 0.5 * (hi - lo))
        boxes = []
        while wc.size:
            if self.evaluations + wc.size > self.budget:
                return boxes, _merge(zip(rc - hr, rc + hr))
            sig = self.ev.sigma(wc, rc)
            self.evaluations += wc.size
            if self.bar is not None:
                self.bar.update(wc.size)
            lr = self.ev.slope_r(wc + hw, rc - hr, rc + hr, K3) * hr
            slack = Lw * hw + lr + self.rounding * (wc + hw + self.size)
            keep = ~(sig > slack)  # NaN: kept
            wc, hw, rc, hr, lr = wc[keep], hw[keep], rc[keep], hr[keep], lr[keep]
            sw = Lw * hw > np.maximum(lr, floor)
            sr = ~sw & (2 * hr > width)
            done = ~sw & ~sr
            boxes += list(zip(wc[done] - hw[done], wc[done] + hw[done],
                              rc[done] - hr[done], rc[done] + hr[done]))
            hw2, hr2 = hw / 2, hr / 2
            wc = np.concatenate([wc[sw] - hw2[sw], wc[sw] + hw2[sw], wc[sr], wc[sr]])
            rc = np.concatenate([rc[sw], rc[sw], rc[sr] - hr2[sr], rc[sr] + hr2[sr]])
            hw = np.concatenate([hw2[sw], hw2[sw], hw[sr], hw[sr]])
            hr = np.concatenate([hr[sw], hr[sw], hr2[sr], hr2[sr]])
        return boxes, []


def _groups(boxes):
    """Connected groups of touching boxes, each as its bounding box."""
    k = len(boxes)
    parent = list(range(k))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    B = np.array(boxes, float).reshape(-1, 4)
    B = B[np.argsort(B[:, 2])]
    ends = B[:, 2]
    for i in range(k):
        w0, w1, r0, r1 = B[i]
        ew, er = 1e-12 * (1 + abs(w1)), 1e-12 * (1 + abs(r1))
        j1 = int(np.searchsorted(ends, r1 + er, side="right"))
        C = B[i + 1:j1]
        near = np.nonzero((C[:, 0] <= w1 + ew) & (C[:, 1] >= w0 - ew) & (C[:, 3] >= r0 - er))[0]
        for j in near:
            parent[find(i + 1 + int(j))] = find(i)
    out = {}
    for i in range(k):
        out.setdefault(find(i), []).append(B[i])
    return [(min(b[0] for b in g), max(b[1] for b in g), min(b[2] for b in g),
             max(b[3] for b in g)) for g in out.values()]


def _direction(ev, w, r):
    """sign Re ds/dr at the crossing (w, r)."""
    s = 1j * w
    D, Ds = ev.delta_and_ds(w, r)
    U, S, Vh = np.linalg.svd(D)
    u, v = U[:, -1], Vh[-1].conj()
    den = u.conj() @ Ds @ v
    dsdr = -(u.conj() @ ev.d_dr(s, r) @ v) / den if den != 0 else complex("nan")
    if not np.isfinite(dsdr) or abs(dsdr.real) <= 1e-9 * abs(dsdr):
        return 0
    return 1 if dsdr.real > 0 else -1


def _newton(ev, w, r, box, size):
    """Newton's method in (omega, r) on u* Delta(i omega; r) v = 0 from (w, r): the crossing
    inside ``box`` (its bounding box, grown by rounding), or None."""
    w0, w1, r0, r1 = box
    gw, gr = 1e-9 * (1 + w1) + (w1 - w0), 1e-9 * r1 + (r1 - r0)
    for _ in range(40):
        D, Ds = ev.delta(np.array([w]), np.array([r]), derivative=True)
        U, S, Vh = np.linalg.svd(D[0])
        u, v = U[:, -1], Vh[-1].conj()
        Fw = u.conj() @ (1j * Ds[0]) @ v
        Fr = u.conj() @ ev.d_dr(1j * w, r) @ v
        F = u.conj() @ D[0] @ v
        Jm = np.array([[Fw.real, Fr.real], [Fw.imag, Fr.imag]])
        try:
            dw, dr = np.linalg.solve(Jm, [-F.real, -F.imag])
        except np.linalg.LinAlgError:
            return None
        w, r = w + dw, r + dr
        if not (np.isfinite(w) and np.isfinite(r)) or r <= 0:
            return None
        if abs(dw) <= 1e-14 * (1 + abs(w)) and abs(dr) <= 1e-14 * r:
            break
    w = abs(w)
    sig = ev.sigma(np.array([w]), np.array([r]))[0]
    ok = (sig <= 1e-9 * (size + w) and w0 - gw <= w <= w1 + gw and r0 - gr <= r <= r1 + gr)
    return (float(w), float(r)) if ok else None


def _real_zeros(ev, lo, hi):
    """Zeros of det Delta(0; r) on [lo, hi]: (sign-change roots, touching points)."""
    rs = np.linspace(lo, hi, 33)
    det = lambda x: np.linalg.det(ev.delta(np.zeros(np.size(x)), np.atleast_1d(x)).real)  # noqa: E731
    d = det(rs)
    found = []
    for i in np.nonzero(np.sign(d[:-1]) * np.sign(d[1:]) < 0)[0]:
        x0, x1, s0 = rs[i], rs[i + 1], np.sign(d[i])
        for _ in range(80):
            mid = 0.5 * (x0 + x1)
            if not x0 < mid < x1:
                break
            if np.sign(det(mid)[0]) == s0:
                x0 = mid
            else:
                x1 = mid
        found.append(0.5 * (x0 + x1))
    touch = [] if found else [float(rs[int(np.argmin(np.abs(d)))])]
    return found, touch


def imaginary_axis_crossings(system: DelaySystem, a: float, b: float, *, tol: float = 1e-6,
                             budget: int = DEFAULT_BUDGET,
                             progress: bool = False) -> CrossingScan:
    """Every delay r in [a, b] at which a characteristic root lies on the imaginary axis.

    Parameters
    ----------
    system : DelaySystem
        Real data (A1, A2, A3 and the basis; the open loop, as :func:`spectrum`); with
        several delays (issue 17) every delay h_k(r) = c_k r + o_k and every window edge
        moves with r as written (fixed ones stay fixed).
    a, b : float
        0 < a < b.
    tol : float
        Strips of delays are halved down to ``tol / 4``: each zone is a few strips wide.
    budget : int
        Cell evaluations allowed; what is left when it is spent is an unknown zone.
    progress : bool
        Count the cell evaluations on a progress bar (stderr, a terminal only).

    Returns
    -------
    CrossingScan
        Zones (sorted, disjoint) with their crossings; every delay of [a, b] outside them
        is proved (up to the rounding allowance of Delta) to have no root on the axis.
    """
    a, b, tol = float(a), float(b), float(tol)
    if getattr(system, "single_delay", True):
        ev = _Evaluator(system)
    else:
        # every delay > 0 and every window valid at both ends is valid between them
        # (affine in r); a one-line error naming the field otherwise
        for r in (a, b):
            system.discrete_terms(r)
            system.distributed_terms(r)
        ev = SeveralAxisDelta(system)
    ev.check(b)
    with progress_bar(None, "sweep (spectral): crossings", enabled=progress,
                      unit="cell") as bar:
        cover = _Cover(ev, a, b, budget, bar)
        width = tol / 4
        boxes, left = cover.scan(a, b, [(0.0, cover.W)], width)
    cover.bar = None
    zones, notes = [], []
    for lo, hi in left:
        zones.append(CrossingZone(lo, hi, (), f"the budget of {budget} cell evaluations was "
                                              f"spent before [{lo:g}, {hi:g}] was scanned"))
    for box in _groups(boxes):
        w0, w1, r0, r1 = box
        found = []
        if w0 <= 0.0:  # a real root (omega = 0) or a pair close to it
            zs, touch = _real_zeros(ev, r0, r1)
            found += [Crossing(z, 0.0, _direction(ev, 0.0, z), 1) for z in zs]
            for z in touch:
                notes.append(f"a real root touches s = 0 near r = {z:.9g} without a sign "
                             f"change of det Delta(0; r)")
        if not found:
            got = _newton(ev, 0.5 * (w0 + w1), 0.5 * (r0 + r1), box, cover.size)
            if got is None and w0 <= 0.0 and touch:
                found.append(Crossing(touch[0], 0.0, 0, 1))
            elif got is None:
                # a near miss (sigma small, no zero)? look again, finer, inside the box
                sub, rest = cover.scan(r0, r1, [(w0, w1)], width / 64)
                if sub or rest:
                    zones.append(CrossingZone(max(r0, a), min(r1, b), (),
                                              f"Delta(i w; r) is nearly singular near "
                                              f"w = {w0:.6g}..{w1:.6g}, r = {r0:.9g}..{r1:.9g}"
                                              f" and Newton found no crossing there"))
                continue
            else:
                wf, rf = got
                kind = 1 if wf <= 1e-9 * cover.W else 2
                found.append(Crossing(rf, 0.0 if kind == 1 else wf,
                                      _direction(ev, 0.0 if kind == 1 else wf, rf), kind))
        zones.append(CrossingZone(max(r0, a), min(r1, b), tuple(found)))
    return CrossingScan(a, b, tol, _merge_zones(zones), cover.W, cover.evaluations,
                        tuple(notes))


def _merge_zones(zones):
    out = []
    for z in sorted(zones, key=lambda z: (z.lo, z.hi)):
        if out and z.lo <= out[-1].hi:
            p = out[-1]
            why = "; ".join(x for x in (p.unknown, z.unknown) if x)
            out[-1] = CrossingZone(p.lo, max(p.hi, z.hi),
                                   tuple(sorted(p.crossings + z.crossings,
                                                key=lambda c: c.delay)), why)
        else:
            out.append(z)
    return tuple(out)
