"""The characteristic matrix Delta(s) of one system at one delay, and what is built on it.

    Delta(s) = s I - A1 - sum_k A_k e^{-s h_k} - sum_j sum_i J_ji(s) A3_ji,
    J_j(s) = int_{a_j}^{b_j} e^{s tau} m_j(tau) dtau,

the discrete delays h_k and the windows [a_j, b_j] of :meth:`DelaySystem.discrete_terms`
and :meth:`DelaySystem.distributed_terms` at r (the paper's model: A2 at h = r and A3 on
[-r, 0], Delta(s) = s I - A1 - A2 e^{-s r} - sum_i J_i(s) A3_i).

:class:`CharacteristicProblem` gathers the system matrices (cached per system in :class:`_SystemData`),
evaluates Delta(s) and Delta'(s) vectorised over s, the relative residual
sigma_min(Delta(s)) / scale(s) by which roots are accepted, the a-priori root bound
R(alpha) (norm bounds of every term and a Bauer-Fike bound around the eigenvalues of
A1), an upper bound of the spectral abscissa, and the eigenvalues of the collocation
matrix on [-H, 0], H the longest delay or window edge.

Every norm is computed scaled (entries up to the float64 maximum do not overflow) and
everything non-finite becomes a status: an infinite residual (not a root), an infinite
bound (completeness out of reach) or :class:`NumericalTrouble` (the eigenvalue problem
failed), never a numpy warning or a LAPACK message.
"""

from __future__ import annotations

import math
import weakref
from collections import OrderedDict

import numpy as np

from ..._errors import ValidationError
from ..._model.system import DelaySystem
from .caches import QUIET, ignore_errors, lru_get, quiet_numpy
from .collocation import RESOLUTION_TOL, delay_row, derivative_rows, segment_weights
from .norms import (eigen_data, fro, norm2, smallest_singular_values,
                    times_exp)
from .transform import segment_transform


def _panel_norms(seg, ker):
    """||A3~(tau)|| and ||A3~'(tau)|| on the panels of a fine grid of one window
    [a, b]: (panel right ends, widths, 1.05 x panel maxima of both, the norms at b and
    at a, a, b)."""
    a, b = seg.a, seg.b
    tau, _, mq = seg.norm_grid()
    with ignore_errors():
        t = np.concatenate([[a], tau, [b]])
        mt = np.concatenate([seg.m(np.array([a])), mq, seg.m(np.array([b]))])
        # (the Gauss nodes lie strictly inside [a, b], in order: then the sort is the
        # identity and is skipped)
        if np.count_nonzero(t[1:] > t[:-1]) != t.size - 1:
            order = np.argsort(t)
            t, mt = t[order], mt[order]
        quad = lambda X: ker.s3 * np.sqrt(
            np.maximum(np.einsum("qi,ij,qj->q", X, ker.G3, X), 0.0))
        kn, dkn = quad(mt), quad(mt @ seg.M.T)
        pk = 1.05 * np.maximum(kn[1:], kn[:-1])  # panel maxima
        pdk = 1.05 * np.maximum(dkn[1:], dkn[:-1])
    return (t[1:], t[1:] - t[:-1], pk, pdk, float(kn[-1]), float(kn[0]), a, b)


_TINY = np.array(np.finfo(float).tiny)  # (0-d: np.maximum without a scalar cast)
_ONE = np.array(1.0 + 0.0j)


def _times_exp(a: float, x: float) -> float:
    """:func:`~.norms.times_exp` (a e^x, inf beyond the float64 range), inlined."""
    if a == 0.0:
        return 0.0
    if x > 700.0:
        return math.inf
    v = a * math.exp(x)
    return v if v == v and v != -math.inf else math.inf


class NumericalTrouble(Exception):
    """The collocation eigenvalue problem failed; ``str(exc)`` says what happened."""


class _SystemData:
    """What depends only on the (immutable) system: A1, its eigen-decomposition, and the
    matrices of every delayed term with their norms (per source, filled on first use)."""

    def __init__(self, system: DelaySystem):
        self.n = n = system.n
        self.A1 = np.asarray(system.A1)
        self.I = np.eye(n)
        self.nA1 = norm2(self.A1)
        self.fA1 = fro(self.A1)
        eig = eigen_data(self.A1)
        # (plain lists: the root bound is evaluated some 30 times per call)
        self.eigen = None if eig is None else (eig[0].real.tolist(), np.abs(eig[0]).tolist(),
                                               eig[1], eig[2], np.abs(eig[0].imag).tolist())
        self.colloc_ev = OrderedDict()  # (r, N) -> collocation eigenvalues (a few kept)
        self.Iflat = self.I.ravel().astype(complex)
        self.A1flat = self.A1.ravel()
        self.discrete = {}     # source -> (A, A flat, ||A||_2, ||A||_F)
        self.distributed = {}  # source -> _Kernel

    def discrete_data(self, term):
        d = self.discrete.get(term.source)
        if d is None:
            A = np.asarray(term.A)
            d = (A, A.ravel(), norm2(A), fro(A))
            self.discrete[term.source] = d
        return d

    def kernel_data(self, term):
        d = self.distributed.get(term.source)
        if d is None:
            d = _Kernel(term.A3, term.basis, self.n)
            self.distributed[term.source] = d
        return d


class _Kernel:
    """The coefficient blocks of one distributed term and their norms."""

    def __init__(self, A3, basis, n):
        rho = basis.rho
        A3 = np.asarray(A3)
        self.A3b = np.ascontiguousarray(A3.reshape(n, rho, n).transpose(1, 0, 2))  # (rho, n, n)
        self.fA3 = np.array([fro(B) for B in self.A3b])  # (rho,)
        # ||A3~(tau)||_F^2 = s3^2 m(tau)^T G m(tau), G_ij = <A3_i, A3_j>_F / s3^2 (scaled)
        self.s3 = float(np.max(np.abs(self.A3b))) if self.A3b.size else 0.0
        A3s = self.A3b / self.s3 if self.s3 > 0 else self.A3b
        self.G3 = np.einsum("iab,jab->ij", A3s, A3s)
        self.A3flat = self.A3b.reshape(rho, n * n)


_SYSTEM_CACHE: "weakref.WeakKeyDictionary[DelaySystem, _SystemData]" = weakref.WeakKeyDictionary()


def _system_data(system: DelaySystem) -> _SystemData:
    try:
        return _SYSTEM_CACHE[system]
    except KeyError:
        d = _SystemData(system)
        _SYSTEM_CACHE[system] = d
        return d


class CharacteristicProblem:
    """One system at one delay: matrices, characteristic matrix, root bound.

    The terms are those of :meth:`DelaySystem.discrete_terms` and
    :meth:`DelaySystem.distributed_terms` at r with a non-zero state matrix (the output
    matrices do not enter Delta); ``H`` is the history they read (the largest delay and
    window edge; r for the paper's model), the interval of the collocation and the time
    scale of every resolution and sampling rule.
    """

    def __init__(self, system: DelaySystem, r: float):
        d = _system_data(system)
        self.r = r
        self.n = n = d.n
        self.A1, self.I = d.A1, d.I
        self.nA1, self.fA1, self.eigen = d.nA1, d.fA1, d.eigen
        self._colloc_ev = d.colloc_ev
        self.Iflat, self.A1flat = d.Iflat, d.A1flat
        disc = [t for t in system.discrete_terms(r) if np.any(t.A)]
        dist = [t for t in system.distributed_terms(r) if np.any(t.A3)]
        self.has_delay, self.has_kernel = bool(disc), bool(dist)
        self.H = float(max([t.h for t in disc] + [-t.a for t in dist], default=r))
        dd = [d.discrete_data(t) for t in disc]
        self.h = [float(t.h) for t in disc]
        self.Ak = [x[0] for x in dd]
        self.Akflat = [x[1] for x in dd]
        self.nAk = [x[2] for x in dd]
        self.fAk = [x[3] for x in dd]
        self.nA_sum = float(sum(self.nAk))
        self.kernels = [d.kernel_data(t) for t in dist]
        self.segments = [segment_transform(t.basis, t.a, t.b) for t in dist]
        if dist:
            self.fA3 = np.concatenate([k.fA3 for k in self.kernels])
            self.A3flat = np.concatenate([k.A3flat for k in self.kernels], axis=0)
        if n == 1:
            self.a1 = float(d.A1[0, 0])
            self.ak = [float(A[0, 0]) for A in self.Ak]
            if dist:
                self.a3 = self.A3flat[:, 0]
            # the scalars of Delta as 0-d complex arrays, in the places of the Python
            # floats of the formulas (the same complex operations, without a cast of a
            # float on every evaluation)
            self._c_a1 = np.array(complex(self.a1))
            self._c_terms = [(np.array(complex(-h)), np.array(complex(a)),
                              np.array(complex(h * a))) for h, a in zip(self.h, self.ak)]
        else:
            self._c_terms = [(np.array(complex(-h)), np.array(complex(h))) for h in self.h]
        self._f_A1 = np.array(self.fA1)  # (a 0-d float array: the same sums in scale)
        self._f_terms = [(-h, np.array(f)) for h, f in zip(self.h, self.fAk)]
        self._kernel_norms = None
        self._K00 = None
        self._bounds_memo = {}

    # -------------------------------------------------------------- Delta(s)
    def kernel_J(self, s, derivative: bool = False):
        """The transforms of every distributed term side by side: (k, sum rho_j) (and dJ)."""
        if len(self.segments) == 1:
            return self.segments[0].J(s, derivative)
        got = [t.J(s, derivative) for t in self.segments]
        if not derivative:
            return np.concatenate(got, axis=-1)
        return (np.concatenate([g[0] for g in got], axis=-1),
                np.concatenate([g[1] for g in got], axis=-1))

    def delta(self, s: np.ndarray, derivative: bool = False):
        """Delta(s) (and Delta'(s)) as (k, n, n) arrays; also J(s) (or None).

        Delta(s) = s I - A1 - sum_k A_k e^{-s h_k} - sum_j sum_i J_ji(s) A3_ji and
        Delta'(s) = I + sum_k h_k A_k e^{-s h_k} - sum_j sum_i J_ji'(s) A3_ji, with
        J_j(s) = int_{a_j}^{b_j} e^{s tau} m_j(tau) dtau (:class:`~.transform.SegmentTransform`).
        """
        if not QUIET.depth:  # (errors ignored: inside quiet_numpy, without a nested errstate)
            with quiet_numpy():
                return self.delta(s, derivative)
        n = self.n
        k = s.shape[0]
        if n == 1:
            return self._delta_scalar(s, derivative)
        D = np.multiply.outer(s, self.Iflat) - self.A1flat
        Dp = np.broadcast_to(self.Iflat, D.shape) if derivative else None
        # (no 0 * inf where e^{-s h} overflows without a delay)
        for (c_neg_h, c_h), Af in zip(self._c_terms, self.Akflat):
            E = np.exp(c_neg_h * s)  # e^{-h s}
            D = D - np.multiply.outer(E, Af)
            if derivative:
                Dp = Dp + np.multiply.outer(c_h * E, Af)
        J = None
        if self.has_kernel:
            if derivative:
                J, dJ = self.kernel_J(s, True)
                Dp = Dp - dJ.dot(self.A3flat)
            else:
                J = self.kernel_J(s)
            D = D - J.dot(self.A3flat)
        D = D.reshape(k, n, n)
        if derivative:
            Dp = Dp.reshape(k, n, n)
        return D, Dp, J

    def _delta_scalar(self, s, derivative):
        # (Dp starts as the 0-d 1 + 0j: 1 - x and 1 + x elementwise, as from np.ones)
        D = s - self._c_a1
        Dp = _ONE if derivative else None
        for c_neg_h, c_a, c_ha in self._c_terms:
            E = np.exp(c_neg_h * s)  # e^{-h s}
            D = D - c_a * E
            if derivative:
                Dp = Dp + c_ha * E  # + (h a) e^{-h s}
        J = None
        if self.has_kernel:
            if derivative:
                J, dJ = self.kernel_J(s, True)
                Dp = Dp - dJ.dot(self.a3)
            else:
                J = self.kernel_J(s)
            D = D - J.dot(self.a3)
        D = D.reshape(-1, 1, 1)
        if derivative:
            Dp = np.ones(D.shape, complex) if Dp is _ONE else Dp.reshape(-1, 1, 1)
        return D, Dp, J

    def scale(self, s: np.ndarray, J) -> np.ndarray:
        """The size of the terms of Delta(s): residuals are relative to it."""
        if not QUIET.depth:
            with quiet_numpy():
                return self.scale(s, J)
        sc = np.abs(s) + self._f_A1
        for neg_h, f in self._f_terms:
            # (-Re s) h is the float Re s (-h)
            sc = sc + f * np.exp(s.real * neg_h)
        if J is not None:
            sc = sc + np.abs(J).dot(self.fA3)
        return np.maximum(sc, _TINY)

    def residual(self, s: np.ndarray) -> np.ndarray:
        """sigma_min(Delta(s)) / scale(s); inf where not finite."""
        if s.size == 0:
            return np.zeros(0)
        D, _, J = self.delta(s)
        return self.residual_of(D, s, J)

    def residual_of(self, D, s, J) -> np.ndarray:
        """The relative residual from Delta(s) (and J(s)) already computed."""
        if not QUIET.depth:
            with quiet_numpy():
                return self.residual_of(D, s, J)
        if self.n == 1:
            smin = np.abs(D[:, 0, 0])
        else:
            ok = np.isfinite(D).all(axis=(1, 2))
            smin = np.full(s.shape, np.inf)
            if ok.any():
                smin[ok] = smallest_singular_values(D[ok])
        sc = self.scale(s, J)
        res = smin / sc
        # an overflowing scale would make any point look like a root: not a root (a
        # non-finite sigma_min makes res non-finite already: sc is positive)
        bad = ~(np.isfinite(res) & np.isfinite(sc))
        if np.count_nonzero(bad):
            res[bad] = np.inf
        return res

    # -------------------------------------------------------------- root bound
    def _kernel_terms(self, alpha: float):
        """(K0, K1) of :meth:`bound` (0, 0 without a kernel), for every alpha.

        On each window [a_j, b_j], ||A3~_j|| and ||A3~_j'|| (Frobenius) are sampled on a
        fine Gauss-Legendre grid plus the window's ends (the kernel is smooth and the grid
        resolves it); on each panel between neighbouring nodes the norm is bounded by 1.05
        times the larger end value and e^{alpha tau} is integrated exactly, so the bound
        holds for every alpha (a quadrature of the product would miss the spike of
        e^{alpha tau} at tau = b for large alpha).  The windows' contributions add up.
        """
        if not self.has_kernel:
            return 0.0, 0.0
        if self._kernel_norms is None:
            self._kernel_norms = [_panel_norms(seg, ker)
                                  for seg, ker in zip(self.segments, self.kernels)]
            # the largest |tau| and log of the largest panel sum: below e^{700} nothing
            # overflows, and the sums need no errstate (evaluated ~25 times per delay)
            # (np.maximum.reduce and np.add.reduce: what np.max and np.sum call)
            with ignore_errors():
                self._kernel_span = max(-t[6] for t in self._kernel_norms)
                big = max(float(np.maximum.reduce(t[2], initial=0.0)
                                + np.maximum.reduce(t[3], initial=0.0))
                          * float(np.add.reduce(t[1])) + t[4] + t[5]
                          for t in self._kernel_norms)
            self._kernel_log = math.log(big) if 0.0 < big < math.inf else (
                -math.inf if big == 0.0 else math.inf)
            # every window's panels side by side: e^{alpha tau} in one pass, the sums per
            # window on its slice (the same numbers in the same order as window by window)
            cut = [0]
            for t in self._kernel_norms:
                cut.append(cut[-1] + t[0].size)
            right = np.concatenate([t[0] for t in self._kernel_norms])
            # per window: its slice of the panels (a view of the work array), the panel
            # maxima and the ends
            work = np.empty_like(right)
            self._kernel_flat = (
                right, np.concatenate([t[1] for t in self._kernel_norms]), work,
                np.empty_like(right),
                [(work[i:j], t[2], t[3], t[4], t[5], t[6], t[7])
                 for i, j, t in zip(cut[:-1], cut[1:], self._kernel_norms)])
        if abs(alpha) * self._kernel_span + self._kernel_log < 690.0:
            K0, K1 = self._kernel_sums(alpha)
        else:
            with np.errstate(all="ignore"):
                K0, K1 = self._kernel_sums(alpha)
        # (finite_or_inf written out)
        return (K0 if K0 == K0 and K0 != -math.inf else math.inf,
                K1 if K1 == K1 and K1 != -math.inf else math.inf)

    def _kernel_sums(self, alpha: float):
        # (ndarray.dot: the same BLAS dot as @, without the matmul dispatch; so in delta)
        right, h, E, F, windows = self._kernel_flat
        # int over [right - h, right] of e^{alpha tau} = e^{alpha right}
        # (1 - e^{-alpha h}) / alpha (h > 0: the quotient is exact for alpha != 0;
        # -x / alpha and x / (-alpha) are the same float), in the work arrays E and F
        # (the same operations as np.exp(alpha * right) * (np.expm1(-alpha * h) / (-alpha)),
        # without their temporaries; at alpha = 0, h itself)
        if alpha == 0.0:
            E[:] = h
        else:
            np.multiply(alpha, right, out=E)
            np.exp(E, out=E)
            np.multiply(-alpha, h, out=F)
            np.expm1(F, out=F)
            np.divide(F, -alpha, out=F)
            np.multiply(E, F, out=E)
        K0 = K1 = 0.0
        for Ej, pk, pdk, k_b, k_a, a, b in windows:
            K0 += float(pk.dot(Ej))
            # by parts: the ends A3~(b) e^{alpha b} and A3~(a) e^{alpha a}
            kb = k_b if b == 0.0 else _times_exp(k_b, alpha * b)
            K1 += kb + _times_exp(k_a, alpha * a) + float(pdk.dot(Ej))
        return K0, K1

    def _bounds(self, alpha: float):
        """(R(alpha), the largest real part and the largest |Im s| allowed by the
        Bauer-Fike discs, each at most R(alpha), and the size of the terms that formed the
        real part) for the roots with Re s >= alpha (remembered per alpha: the steering of
        one call asks for the same alpha again)."""
        hit = self._bounds_memo.get(alpha)
        if hit is None:
            hit = self._bounds_memo[alpha] = self._bounds_at(alpha)
        return hit

    def _bounds_at(self, alpha: float):
        # (times_exp and finite_or_inf of .norms written out: this runs ~25 times per
        # delay, mostly in the bisection of abscissa_bound; the same floats)
        inf = math.inf
        c2 = 0.0
        for h, nA in zip(self.h, self.nAk):
            if nA != 0.0:
                x = -alpha * h
                v = inf if x > 700.0 else nA * math.exp(x)
                c2 += v if v == v and v != -inf else inf
        c2 = c2 if c2 == c2 and c2 != -inf else inf
        K0, K1 = self._kernel_terms(alpha)
        c = self.nA1 + c2
        c = c if c == c and c != -inf else inf
        R = c + K0
        R = R if R == R and R != -inf else inf
        if self.has_kernel:
            q = c * c + 4.0 * K1
            R1 = 0.5 * (c + math.sqrt(q)) if math.isfinite(q) else inf
            R = min(R, R1)
        re_max = im_max = inf
        size = R  # (the size of the terms of the real part: R, or the discs' centre and radius)
        if self.eigen is not None:
            # roots with Re s >= alpha are eigenvalues of A1 + P(s), ||P(s)|| <= c2 + K0
            lam_re, lam_abs, kappa, fres, lam_im = self.eigen
            rad = 1.01 * kappa * (fres + c2 + K0) + 1e-12 * (1.0 + self.nA1)
            if math.isfinite(rad):
                sel = [i for i, x in enumerate(lam_re) if x + rad >= alpha]
                if not sel:
                    return 0.0, -inf, 0.0, 0.0  # no root at all with Re s >= alpha
                R = min(R, max([lam_abs[i] for i in sel]) + rad)
                re_c = max([lam_re[i] for i in sel])
                re_max = re_c + rad
                size = R + abs(re_c) + rad
                # the part of each disc right of alpha: |Im s| <= |Im lam| + its half chord
                im = []
                for i in sel:
                    w = max(alpha - lam_re[i], 0.0)
                    im.append(lam_im[i] + math.sqrt(max((rad - w) * (rad + w), 0.0)))
                im_max = max(im) * (1.0 + 1e-12) + 1e-300
        return R, min(R, re_max), min(R, im_max), size

    def region(self, alpha: float):
        """A box [alpha, x] x [-y, y] holding every root with Re s >= alpha, as (x, y);
        None when no root has Re s >= alpha (inf entries when the bound is not finite)."""
        _, x, y, _ = self._bounds(alpha)
        if x < alpha:
            return None
        return x, y

    def bound(self, alpha: float) -> float:
        """R(alpha): every root with Re s >= alpha has |s| <= R(alpha) (non-increasing).

        From s v = A(s) v: |s| <= c + K0 with c = ||A1|| + sum_k ||A_k|| e^{-alpha h_k}
        and K0 = sum_j int_{a_j}^{b_j} ||A3~_j(tau)|| e^{alpha tau} dtau; and, integrating
        each kernel term by parts, |s| <= c + K1 / |s| with K1 = sum_j (||A3~_j(b_j)||
        e^{alpha b_j} + ||A3~_j(a_j)|| e^{alpha a_j} + int ||A3~_j'(tau)|| e^{alpha tau}
        dtau).  And (Bauer-Fike) s is an eigenvalue of A1 + P(s) with ||P(s)|| <=
        sum_k ||A_k|| e^{-alpha h_k} + K0 =: p: it lies within kappa(V) p of an eigenvalue
        of A1 = V Lambda V^{-1}, which confines the roots near the eigenvalues of A1 that
        are not far to the left (large stable gains).  The smallest of the three bounds is
        returned (inf when it overflows).  For the paper's model: one delay h = r (A2)
        and one window [-r, 0] (A3).
        """
        return self._bounds(alpha)[0]

    def resolution_tol(self, alpha: float, R: float = None) -> float:
        """The interpolation error of e^{s theta} to accept for roots with Re s >= alpha.

        The collocation replaces e^{s theta} by a polynomial whose error is relative to
        max |e^{s theta}| = max(1, e^{-Re(s) H}) on [-H, 0]; the delayed terms turn it into
        an error (sum_k ||A_k|| + sum_j int ||A3~_j||) max(1, e^{-alpha H}) tol in Delta
        (||A2|| + int ||A3~|| and H = r for the paper's model), which must stay small
        against the roots, |s| <= R(alpha).  So tol = 1e-6 min(1, R / that scale): 1e-6
        for data of the size of the roots, smaller (a larger N) when the delayed terms
        are much larger (a large ||A2|| balanced by e^{-s r}).
        """
        if self._K00 is None:
            self._K00 = self._kernel_terms(0.0)[0]
        S = times_exp(self.nA_sum + self._K00, max(-alpha * self.H, 0.0))
        R = self.bound(alpha) if R is None else R  # (R: the bound at alpha, if known)
        if not (S > 0 and R > 0) or R >= S:
            return RESOLUTION_TOL
        return RESOLUTION_TOL * (R / S) if math.isfinite(S) else 0.0

    def abscissa_bound(self) -> float:
        """alpha*: every root has Re s <= alpha* (-inf when there is no root at all).

        A root s satisfies Re s <= u(Re s) with u(alpha) = min(R(alpha), the largest real
        part of the Bauer-Fike discs reaching Re s >= alpha), a non-increasing function, so
        Re s <= alpha* = sup {alpha : alpha <= u(alpha)} (bisection).

        A step whose outcome the ends of the bracket already settle skips the evaluation
        of u: u(hi) <= u(mid) <= u(lo) for lo < mid < hi, so mid <= u(hi) means
        mid <= u(mid), and mid > u(lo) means mid > u(mid).  Only decided with a margin
        of 1e-8 of the size of the terms forming u (:meth:`_bounds`) -- the rounding of
        u is below 1e-12 of it -- so each step goes the way the evaluation of u(mid)
        would send it, and alpha* is the same float.
        """
        H = self.H
        memo = self._bounds_memo
        u = lambda a: self._bounds(a)[1]
        hi = max(self.bound(0.0), 0.0) + 1.0
        if not math.isfinite(hi):
            return math.inf
        lo = -1.0 / H
        while lo > u(lo):  # every root lies left of lo: go further left
            if lo < -700.0 / H:
                return lo
            lo *= 2.0
        # u and the size of its terms at the last evaluated points at or left of lo and
        # at or right of hi (u(hi) only once a step moved hi); u non-increasing, so they
        # bound u on the bracket
        isfinite = math.isfinite
        at_lo = memo[lo]
        at_lo = (at_lo[1], at_lo[3])
        at_hi = None
        for _ in range(200):  # bisection in asinh: the bracket may span 600 decades
            try:
                mid = math.sinh(0.5 * (math.asinh(lo) + math.asinh(hi)))
            except OverflowError:  # pragma: no cover - a bracket at the float64 maximum
                break
            if not lo < mid < hi:
                break
            go_right = None  # (lo = mid): settled by the bounds, else by u(mid)
            if isfinite(at_lo[0]) and isfinite(at_lo[1]) and \
                    mid > at_lo[0] + 1e-8 * (1.0 + abs(mid) + at_lo[1]):
                go_right = False
            elif at_hi is not None and isfinite(at_hi[0]) and isfinite(at_hi[1]) and \
                    mid <= at_hi[0] - 1e-8 * (1.0 + abs(mid) + at_hi[1]):
                go_right = True
            if go_right is None:
                got = self._bounds(mid)
                go_right = mid <= got[1]
                if go_right:
                    at_lo = (got[1], got[3])
                else:
                    at_hi = (got[1], got[3])
            if go_right:
                lo = mid
            else:
                hi = mid
            if hi - lo <= 1e-6 * (1.0 + abs(lo)):  # ample: it only steers the work
                break
        return hi

    # -------------------------------------------------------------- collocation
    def collocation_eigenvalues(self, N: int) -> np.ndarray:
        """The eigenvalues of the collocation matrix with N intervals (cached per system,
        r and N: spectral_abscissa, then l2_gain at the same delay pay once)."""
        return lru_get(self._colloc_ev, (self.r, N), lambda: self._collocation_eigenvalues(N),
                        size=4)

    def _collocation_eigenvalues(self, N: int) -> np.ndarray:
        """Chebyshev collocation on [-H, 0]: A1 at node 0, each A_k on the interpolated
        value at -h_k (node N when h_k = H), each kernel integrated on its window."""
        n, H = self.n, self.H
        A = derivative_rows(N, H, n).copy()
        if n == 1:
            for j, (seg, ker) in enumerate(zip(self.segments, self.kernels)):
                W = segment_weights(seg, H, N)  # (N+1, rho_j): int m_j l_k on [a_j, b_j]
                a3 = ker.A3flat[:, 0]
                if j == 0:
                    A[0] = W @ a3  # int A3~(tau) l_k(tau) dtau
                else:
                    A[0] += W @ a3
            A[0, 0] += self.a1
            for h, a in zip(self.h, self.ak):
                if h == H:
                    A[0, N] += a
                else:
                    A[0] += a * delay_row(N, H, h)
        else:
            row0 = A[:n]
            for j, (seg, ker) in enumerate(zip(self.segments, self.kernels)):
                W = segment_weights(seg, H, N)
                # block k of row 0: sum_i W[k, i] A3_i
                blk = np.tensordot(W, ker.A3b, axes=(1, 0)).transpose(1, 0, 2).reshape(
                    n, (N + 1) * n)
                if j == 0:
                    row0[:] = blk
                else:
                    row0 += blk
            row0[:, :n] += self.A1
            for h, Ak in zip(self.h, self.Ak):
                if h == H:
                    row0[:, N * n:] += Ak
                else:
                    row0 += np.kron(delay_row(N, H, h)[None, :], Ak)
        if np.count_nonzero(np.isfinite(A)) != A.size:
            raise NumericalTrouble(
                f"the collocation matrix of order {A.shape[0]} has entries beyond the float64 "
                f"range (ill-scaled data)")
        try:
            with ignore_errors():
                ev = np.linalg.eigvals(A)
        except (np.linalg.LinAlgError, ValueError):
            raise NumericalTrouble(
                f"the eigenvalues of the collocation matrix (order {A.shape[0]}) did not "
                f"converge in LAPACK (ill-scaled data?)") from None
        ev = ev if ev.dtype == complex else ev.astype(complex)
        ev = ev[np.isfinite(ev)]
        ev.setflags(write=False)
        return ev


def check_system(system):
    if not isinstance(system, DelaySystem):
        raise ValidationError(f"system: expected a DelaySystem, got {type(system).__name__}")
