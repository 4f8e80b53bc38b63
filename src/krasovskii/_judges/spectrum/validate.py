"""Validated characteristic roots: a proof that an exact zero of det Delta lies in a disc.

A candidate root (from collocation and Newton, :mod:`.refine`) is only a number whose
residual is small.  Here it is *proved*, in ball arithmetic (python-flint ``acb``), that
the exact characteristic equation

    Delta(s) v = 0,   Delta(s) = s I - A1 - A2 e^{-s r} - sum_i J_i(s) A3_i,
    J(s) = int_{-r}^0 e^{s tau} m(tau) dtau   (one block exponential, as in :mod:`.transform`)

has a solution near it (with several delays and kernel segments, issue 17:
Delta(s) = s I - A1 - sum_k A_k e^{-s h_k} - sum_j sum_i J_ji(s) A3_ji, each
J_j(s) = int_{a_j}^{b_j} e^{s tau} m_j(tau) dtau = e^{s b_j} times the block exponential
on [-L_j, 0] with m_j(b_j) in place of m_j(0), m_j(b_j) = e^{M_j b_j} m_j(0) in balls):

* **Krawczyk's test** (simple roots) on F(s, v) = [Delta(s) v; c^T v - 1] (c = e_k at the
  largest entry of the approximate null vector): x~ the approximation, Y ~ F'(x~)^{-1},
  X a box around x~; if K(X) = x~ - Y F(x~) + (I - Y F'(X))(X - x~) lies in the interior
  of X, F has exactly one zero in X: a root (v != 0), enclosed by the s-box of K(X).
* **The argument principle** (clusters, multiple roots): on a circle around the
  candidates, every arc's enclosure of det Delta excludes 0 (the argument moves by less
  than pi along it); the increments sum, in balls, to 2 pi w with a unique integer w: the
  disc holds exactly w roots counted with multiplicity.

The system's data are read exactly: by default the binary rationals of the model's
floats (A1, A2, A3, M, m(0), r); a caller with exact rationals (the file's decimals,
:mod:`krasovskii._proofs`) passes them as ``exact``.  Further delays and segments are read
from the model's floats, their delays and window edges as exact affine functions
scale r + offset of the exact r.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from fractions import Fraction
from typing import Optional

import numpy as np

from ..._threads import arb_precision

__all__ = ["RootEnclosure", "validate_roots", "validated_result", "VALIDATION_PRECISION"]

#: working precision (bits) of the validation
VALIDATION_PRECISION = 128


@dataclass(frozen=True)
class RootEnclosure:
    """The validation of one candidate root.

    Attributes
    ----------
    root : complex
        The candidate.
    validated : bool
    center : complex
        The centre of the enclosure (nan if not validated).
    radius : float
        A disc |s - center| <= radius holds the root (a cluster's disc holds
        ``multiplicity`` roots); inf if not validated.
    real_lower, real_upper : float
        Bounds on the real part of every root in the enclosure (a validated root with
        ``real_lower > 0`` proves instability).
    method : str
        ``"krawczyk"``, ``"argument principle"`` or ``""``.
    multiplicity : int
        Roots in the enclosure (1 for Krawczyk).
    """

    root: complex
    validated: bool
    center: complex = complex("nan")
    radius: float = math.inf
    real_lower: float = -math.inf
    real_upper: float = math.inf
    method: str = ""
    multiplicity: int = 0


def _q(x):
    from flint import fmpq
    f = x if isinstance(x, Fraction) else Fraction(x) if isinstance(x, int) else Fraction(float(x))
    return fmpq(f.numerator, f.denominator)


class _ExactDelta:
    """Delta(s) and Delta'(s) in acb for a ball s, from exact data."""

    def __init__(self, system, r, exact):
        from flint import acb, arb, arb_mat, fmpq_mat
        ex = exact or {}
        n, rho = system.n, system.rho
        self.n, self.rho = n, rho

        def mat(name, default):
            src = ex.get(name)
            A = np.asarray(default if src is None else src, dtype=object)
            A = A.reshape(np.shape(default))
            out = fmpq_mat(A.shape[0], A.shape[1]) if A.ndim == 2 else None
            if A.ndim == 1:
                out = fmpq_mat(A.shape[0], 1)
                for i in range(A.shape[0]):
                    out[i, 0] = _q(A[i])
                return out
            for i in range(A.shape[0]):
                for j in range(A.shape[1]):
                    out[i, j] = _q(A[i, j])
            return out

        self.A1 = mat("A1", system.A1)
        self.A2 = mat("A2", system.A2)
        A3 = mat("A3", system.A3)
        self.A3b = []
        for i in range(rho):
            B = fmpq_mat(n, n)
            for a in range(n):
                for b in range(n):
                    B[a, b] = A3[a, i * n + b]
            self.A3b.append(B)
        self.nonzero = [any(B[a, b] != 0 for a in range(n) for b in range(n)) for B in self.A3b]
        self.has_kernel = any(self.nonzero)
        self.M = mat("M", system.basis.M)
        self.m0 = mat("m0", system.basis.m0)
        rq = _q(ex["r"] if ex.get("r") is not None else r)
        self.r = arb(rq)
        self._acb = acb
        # further delays and kernel segments (issue 17): the model's floats, delays and
        # window edges exact affine functions of the exact r; or, when the caller has them
        # (``exact["delays"]``: (scale, offset, A) per delay; ``exact["segments"]``:
        # (a scale, a offset, b scale, b offset, M, m0, A3) per segment), the exact ones
        self.delays = []    # (h, A) with A an fmpq_mat
        self.segments = []  # (a, b, L, M, m(b), [blocks], [nonzero])
        ex_d, ex_s = ex.get("delays"), ex.get("segments")
        for k, d in enumerate(getattr(system, "delays", ())):
            sc, off, Ad = ex_d[k] if ex_d is not None else (d.at.scale, d.at.offset, d.A)
            if np.any(np.asarray(Ad, dtype=object) != 0):
                self.delays.append((arb(_q(sc) * rq + _q(off)), _fmpq_matrix(Ad)))
        for j, sg in enumerate(getattr(system, "segments", ())):
            asc, aof, bsc, bof, Mj, m0j, A3j = ex_s[j] if ex_s is not None else (
                sg.window[0].scale, sg.window[0].offset, sg.window[1].scale,
                sg.window[1].offset, sg.basis.M, sg.basis.m0, sg.A3)
            A3j = np.asarray(A3j, dtype=object)
            if not np.any(A3j != 0):
                continue
            rho_j = sg.basis.rho
            a = arb(_q(asc) * rq + _q(aof))
            b = arb(_q(bsc) * rq + _q(bof))
            Mj = _fmpq_matrix(Mj)
            m0j = _fmpq_matrix(np.reshape(np.asarray(m0j, dtype=object), (rho_j, 1)))
            mb = m0j if bsc == 0 and bof == 0 else (arb_mat(Mj) * b).exp() * arb_mat(m0j)
            blocks = [_fmpq_matrix(A3j[:, i * n:(i + 1) * n]) for i in range(rho_j)]
            nz = [bool(np.any(A3j[:, i * n:(i + 1) * n] != 0)) for i in range(rho_j)]
            self.segments.append((a, b, b - a, Mj, mb, blocks, nz))

    def _J(self, s):
        """J(s) and dJ/ds (lists of acb) for a ball s."""
        from flint import acb_mat
        rho = self.rho
        B = acb_mat(rho + 2, rho + 2)
        for i in range(rho):
            for j in range(rho):
                B[i, j] = -self.M[i, j]
            B[i, i] = B[i, i] - s
            B[i, rho] = self.m0[i, 0]
        B[rho, rho + 1] = 1
        E = (B * self.r).exp()
        J = [E[i, rho] for i in range(rho)]
        dJ = [-(self.r * E[i, rho] - E[i, rho + 1]) for i in range(rho)]
        return J, dJ

    def _segment_J(self, seg, s):
        """J(s) = int_a^b e^{s tau} m(tau) dtau = e^{s b} J~(s) and its derivative
        e^{s b} (b J~ + J~') for a ball s, J~ on [-L, 0] with m(b) for m(0)."""
        from flint import acb_mat
        a, b, L, M, mb, _, _ = seg
        rho = M.nrows()
        B = acb_mat(rho + 2, rho + 2)
        for i in range(rho):
            for j in range(rho):
                B[i, j] = -M[i, j]
            B[i, i] = B[i, i] - s
            B[i, rho] = mb[i, 0]
        B[rho, rho + 1] = 1
        E = (B * L).exp()
        e = (s * b).exp()
        J = [e * E[i, rho] for i in range(rho)]
        dJ = [e * (b * E[i, rho] - (L * E[i, rho] - E[i, rho + 1])) for i in range(rho)]
        return J, dJ

    def __call__(self, s, derivative=False):
        from flint import acb_mat
        n = self.n
        e = (-s * self.r).exp()
        D = acb_mat(n, n)
        Dp = acb_mat(n, n) if derivative else None
        for a in range(n):
            for b in range(n):
                D[a, b] = -self.A1[a, b] - self.A2[a, b] * e
                if derivative:
                    Dp[a, b] = self.r * e * self.A2[a, b]
            D[a, a] = D[a, a] + s
            if derivative:
                Dp[a, a] = Dp[a, a] + 1
        if self.has_kernel:
            J, dJ = self._J(s)
            for i, Bi in enumerate(self.A3b):
                if not self.nonzero[i]:
                    continue
                D = D - acb_mat(Bi) * J[i]
                if derivative:
                    Dp = Dp - acb_mat(Bi) * dJ[i]
        for h, A in self.delays:
            e = (-s * h).exp()
            D = D - acb_mat(A) * e
            if derivative:
                Dp = Dp + acb_mat(A) * (h * e)
        for seg in self.segments:
            J, dJ = self._segment_J(seg, s)
            for i, (Bi, nz) in enumerate(zip(seg[5], seg[6])):
                if not nz:
                    continue
                D = D - acb_mat(Bi) * J[i]
                if derivative:
                    Dp = Dp - acb_mat(Bi) * dJ[i]
        return D, Dp


def _fmpq_matrix(X):
    """The binary rationals of a float matrix (the rationals themselves of a matrix of
    Fractions) as an fmpq_mat."""
    from flint import fmpq_mat
    X = np.asarray(X, dtype=object)
    out = fmpq_mat(X.shape[0], X.shape[1])
    for i in range(X.shape[0]):
        for j in range(X.shape[1]):
            out[i, j] = _q(X[i, j])
    return out


def _box(z: complex, rad: float):
    from flint import acb, arb
    return acb(arb(z.real, rad), arb(z.imag, rad))


def _krawczyk(P: _ExactDelta, z: complex, D_float: np.ndarray):
    """Try Krawczyk's test around z; an enclosure (center, radius, re_lo, re_hi) or None."""
    from flint import acb, acb_mat
    n = P.n
    # approximate null vector of Delta(z) and its normalisation
    _, _, Vh = np.linalg.svd(D_float)
    v = Vh[-1].conj()
    k = int(np.argmax(np.abs(v)))
    v = v / v[k]
    N = n + 1
    x0 = [complex(z)] + [complex(c) for c in v]
    s0 = acb(x0[0].real, x0[0].imag)
    D0, Dp0 = P(s0, derivative=True)
    vv = acb_mat([[acb(c.real, c.imag)] for c in x0[1:]])
    F0 = D0 * vv
    Fx = [F0[i, 0] for i in range(n)] + [vv[k, 0] - 1]
    Jm = _jacobian(D0, Dp0, vv, k, n)
    Jf = np.array([[complex(Jm[i, j].mid()) for j in range(N)] for i in range(N)])
    try:
        Y = np.linalg.inv(Jf)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(Y)):
        return None
    Ya = acb_mat([[acb(Y[i, j].real, Y[i, j].imag) for j in range(N)] for i in range(N)])
    YF = Ya * acb_mat([[f] for f in Fx])
    step = max(abs(complex(YF[i, 0].mid())) for i in range(N))
    scale = 1.0 + abs(z)
    for rad in sorted({max(4.0 * step, 1e-13 * scale), max(1e3 * step, 1e-10 * scale),
                       max(1e5 * step, 1e-7 * scale)}):
        X = [_box(c, rad) for c in x0]
        sX = X[0]
        DX, DpX = P(sX, derivative=True)
        vX = acb_mat([[c] for c in X[1:]])
        JX = _jacobian(DX, DpX, vX, k, n)
        I_YJ = acb_mat([[1 if i == j else 0 for j in range(N)] for i in range(N)]) - Ya * JX
        dX = acb_mat([[X[i] - acb(x0[i].real, x0[i].imag)] for i in range(N)])
        K = [acb(x0[i].real, x0[i].imag) - YF[i, 0] for i in range(N)]
        corr = I_YJ * dX
        K = [K[i] + corr[i, 0] for i in range(N)]
        if all(X[i].contains_interior(K[i]) for i in range(N)):
            Ks = K[0]
            c = complex(float(Ks.real.mid()), float(Ks.imag.mid()))
            # the disc around the float centre that holds the whole box (the centre's
            # rounding included): an upper bound of |s - c| over the box
            rr = float((Ks - acb(c.real, c.imag)).abs_upper())
            rr = math.nextafter(rr * (1 + 1e-12), math.inf)
            return c, rr, _lower(Ks.real), _upper(Ks.real)
    return None


def _jacobian(D, Dp, v, k, n):
    """F'(s, v) = [[Delta'(s) v, Delta(s)], [0, e_k^T]] as an acb_mat."""
    from flint import acb_mat
    N = n + 1
    J = acb_mat(N, N)
    dv = Dp * v
    for i in range(n):
        J[i, 0] = dv[i, 0]
        for j in range(n):
            J[i, 1 + j] = D[i, j]
    J[n, 1 + k] = 1
    return J


def _lower(x) -> float:
    lo = float(x.lower())
    return math.nextafter(lo, -math.inf)


def _upper(x) -> float:
    hi = float(x.upper())
    return math.nextafter(hi, math.inf)


def _det(P: _ExactDelta, s):
    D, _ = P(s)
    return D[0, 0] if P.n == 1 else D.det()


def _det_on(P: _ExactDelta, mid: complex, box):
    """det Delta over a box around ``mid`` by the mean-value form of the matrix:
    Delta(box) in Delta(mid) + Delta'(box) (box - mid), which stays tight where det Delta
    is small (near a cluster) unlike the direct ball evaluation."""
    from flint import acb
    m = acb(mid.real, mid.imag)
    Dm, _ = P(m)
    _, Dp = P(box, derivative=True)
    D = Dm + Dp * (box - m)
    return D[0, 0] if P.n == 1 else D.det()


def _winding(P: _ExactDelta, c: complex, rho: float, arcs: int = 64, depth: int = 6):
    """The number of zeros of det Delta in |s - c| < rho, proved, or None."""
    from flint import acb, arb
    pi = arb.pi()
    todo = [(k / arcs, (k + 1) / arcs, 0) for k in range(arcs)]
    total = arb(0)
    point = {}

    def at(t):
        if t not in point:
            w = acb(c.real, c.imag) + acb(rho) * (acb(0, 2 * t) * pi).exp()
            point[t] = _det(P, w)
        return point[t]

    while todo:
        t0, t1, d = todo.pop()
        tm = 0.5 * (t0 + t1)
        mid = c + rho * complex(math.cos(2 * math.pi * tm), math.sin(2 * math.pi * tm))
        half = 2.0 * rho * math.sin(math.pi * (t1 - t0) / 2)  # the arc lies in this disc
        arc_box = _box(mid, 1.01 * half + 1e-15 * (1 + abs(mid)))
        f = _det_on(P, mid, arc_box)
        if f.contains(0):
            if d >= depth:
                return None
            todo += [(t0, tm, d + 1), (tm, t1, d + 1)]
            continue
        q = at(t1) / at(t0)
        if q.real.contains(0) and q.imag.contains(0):
            return None
        total = total + q.arg()
    w = total / (2 * pi)
    lo, hi = math.ceil(float(w.lower())), math.floor(float(w.upper()))
    if lo != hi or not w.contains(lo):
        return None
    return int(lo)


def validate_roots(system, r: float, roots, *, exact: Optional[dict] = None,
                   precision: int = VALIDATION_PRECISION) -> tuple:
    """Validate each candidate root of ``system`` at delay ``r``.

    Parameters
    ----------
    system : DelaySystem
    r : float
    roots : sequence of complex
        Candidates (conjugate pairs validated once, by symmetry of a real system).
    exact : dict, optional
        Exact data overriding the model's floats: ``A1, A2, A3`` (n x n, n x n rho),
        ``M``, ``m0`` (the basis) and ``r``, as Fractions, ints or floats; for further
        delays and segments ``delays`` and ``segments`` (see :class:`_ExactDelta`).
    precision : int
        Bits of the ball arithmetic.

    Returns
    -------
    tuple of RootEnclosure, aligned with ``roots``.
    """
    roots = [complex(z) for z in roots]
    if not roots:
        return ()
    from .characteristic import CharacteristicProblem
    Pf = CharacteristicProblem(system, float(r))
    with arb_precision(precision):
        P = _ExactDelta(system, r, exact)
        out = {}
        upper = [z for z in roots if z.imag >= 0]
        failed = []
        for z in upper:
            if z in out:
                continue
            D = Pf.delta(np.array([z]))[0][0]
            got = _krawczyk(P, z, D) if np.all(np.isfinite(D)) else None
            if got is None:
                failed.append(z)
                continue
            c, rad, lo, hi = got
            out[z] = RootEnclosure(z, True, c, rad, lo, hi, "krawczyk", 1)
        for z in failed:
            out[z] = _cluster(P, z, upper, out)
    res = []
    for z in roots:
        e = out.get(z) or out.get(z.conjugate())
        if e is not None and e.root != z:  # the conjugate's enclosure, mirrored
            e = RootEnclosure(z, e.validated, e.center.conjugate(), e.radius, e.real_lower,
                              e.real_upper, e.method, e.multiplicity)
        res.append(e if e is not None else RootEnclosure(z, False))
    return tuple(res)


def _cluster(P, z, candidates, done):
    """The argument principle on a small circle around z and its close neighbours (their
    conjugates included: a cluster on the real axis is one disc centred on it)."""
    scale = 1.0 + abs(z)
    allc = list(dict.fromkeys(list(candidates) + [y.conjugate() for y in candidates]))
    near = [y for y in allc if abs(y - z) <= 1e-4 * scale]
    others = [y for y in allc if abs(y - z) > 1e-4 * scale]
    center = complex(np.mean(near))
    if any(y.conjugate() in near and y.imag != 0 for y in near):
        center = complex(center.real, 0.0)
    spread = max(abs(y - center) for y in near)
    gap = min((abs(y - center) for y in others), default=math.inf)
    radii = sorted({max(4 * spread, 1e-6 * scale), max(16 * spread, 1e-4 * scale),
                    max(16 * spread, 1e-3 * scale), max(16 * spread, 1e-2 * scale)})
    for rho in radii:
        if rho >= 0.5 * gap:
            break
        if 0 < abs(center.imag) <= rho:
            continue  # the disc would meet its own mirror image
        w = _winding(P, center, rho)
        if w is not None and w >= 1:
            lo, hi = center.real - rho, center.real + rho
            return RootEnclosure(z, True, center, rho, math.nextafter(lo, -math.inf),
                                 math.nextafter(hi, math.inf), "argument principle", w)
    return RootEnclosure(z, False)


def validated_result(system, res, exact: Optional[dict] = None):
    """``res`` (a :class:`~.result.SpectrumResult`) with ``validated``, ``enclosure_radius``,
    ``enclosures`` set and the abscissa of the validated roots only (in each disc, to
    rounding; NaN if none).  "unstable" needs a validated root with a proved Re s > 0; "unknown"
    when a failed candidate lies right of the validated abscissa (or none is validated), or
    a validated disc (a cluster's may be ~1e-2 wide) reaches Re s >= 0 under "stable"."""
    encl = validate_roots(system, res.r, res.roots, exact=exact)
    ok = tuple(bool(e.validated) for e in encl)
    good = [z.real if abs(z - e.center) <= e.radius + 1e-14 * (1 + abs(z)) else e.center.real
            for z, e in zip(res.roots, encl) if e.validated]  # within rounding of the disc
    abscissa = float(max(good)) if good else float("nan")
    verdict, reason = res.verdict, res.reason
    failed_right = any(not v and (not good or z.real > abscissa) for z, v in zip(res.roots, ok))
    if any(e.validated and e.real_lower > 0 for e in encl):
        verdict, reason = "unstable", ""
    elif failed_right or not good or verdict == "unstable":  # unstable: no root proved there
        verdict, reason = "unknown", ("a candidate root failed validation on the exact "
                                      "characteristic equation" if failed_right or not good
                                      else "no root is proved right of the imaginary axis")
    elif verdict == "stable" and any(e.validated and e.real_upper >= 0 for e in encl):
        verdict, reason = "unknown", "a validated root's enclosure reaches Re s >= 0"
    return replace(res, abscissa=abscissa, validated=ok,
                   enclosure_radius=tuple(float(e.radius) for e in encl), enclosures=encl,
                   verdict=verdict, reason=reason)
