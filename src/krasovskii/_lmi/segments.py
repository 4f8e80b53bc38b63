"""The history cut into segments: the per-r data of the LMIs of a system with several
discrete delays and kernel segments (issue 17; derivation in docs/pages/several-delays.md).

At an analysis delay r the history [-H, 0] is cut at every discrete delay -h_k and every
window edge a_j, b_j (``system.discrete_terms(r)``, ``system.distributed_terms(r)``, which
include the paper's x(t - r) and its kernel on [-r, 0]):

    0 = theta_0 > theta_1 > ... > theta_S = -H,     segment i = [theta_i, theta_{i-1}].

On segment i the functional uses a basis f_i closed under d/dtau: the kernel functions m_j
of the one kernel whose window contains the segment (windows do not overlap), enlarged to
degree d as on one delay (``[m_j; 1 if absent; l_1 ... l_d]``, :mod:`.augmented`), or the
Legendre polynomials l_0 ... l_d of the segment when no kernel covers it.  Each segment's
data are exactly those of the paper's single window [-L_i, 0] for the basis shifted to the
segment, m~(sigma) = m_j(sigma + theta_{i-1}) = expm(M_j sigma) m_j(theta_{i-1}), so they are
computed by :func:`~krasovskii._lmi.data.window_data` itself (orthonormal on the segment,
F exact, extended precision where the Gram matrix is ill-conditioned).

Cut points closer than the model's own window tolerance (1e-12 relative,
:meth:`~krasovskii.DelaySystem.distributed_terms`) are one point.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb
from types import SimpleNamespace

import numpy as np

from .._errors import ValidationError
from .._model.basis import KernelBasis
from .augmented import added_functions, polynomial_chain
from .data import window_data

__all__ = ["SegmentData", "Segment", "segment_data", "cut_points", "CUT_TOL", "structure",
           "signature_of", "reference_signature"]

#: relative distance under which two cut points are one (the model's window tolerance)
CUT_TOL = 1e-12


@dataclass(frozen=True, eq=False)
class Segment:
    """One segment [bottom, top] of the history and its window data.

    Attributes
    ----------
    top, bottom, length : float
    kernel : int or None
        Index into ``system.distributed_terms(r)`` of the kernel covering the segment.
    rho : int
        Number of basis functions f_i.
    M0, Mr, Mhat, Fk : ndarray
        f_i(top) (x) I_n, f_i(bottom) (x) I_n, N_i (x) I_n with f_i' = N_i f_i, and
        F_i (x) I_n with F_i the exact inverse Gram matrix of f_i on the segment.
    A3, C3 : ndarray
        The kernel coefficients on the segment in the basis f_i (zero without kernel).
    T : ndarray
        The change of basis of the kernel's own functions (as in WindowData).
    added : int
        Functions added to the kernel basis by the degree.
    """

    top: float
    bottom: float
    kernel: object
    rho: int
    M0: np.ndarray
    Mr: np.ndarray
    Mhat: np.ndarray
    Fk: np.ndarray
    F: np.ndarray
    A3: np.ndarray
    C3: np.ndarray
    T: np.ndarray
    added: int

    @property
    def length(self) -> float:
        return self.top - self.bottom


@dataclass(frozen=True, eq=False)
class SegmentData:
    """Everything the several-delay LMIs need at one r.

    Attributes
    ----------
    r : float
    cuts : tuple of float
        theta_1 > ... > theta_S (theta_0 = 0 is implicit).
    segments : tuple of Segment
        Segment i (1-based in the docs) is ``segments[i - 1]``.
    Ac, Cc, B1c, B2c, D1c : tuple of ndarray
        Per cut point theta_i (i = 1..S): the sums of the discrete terms' matrices at that
        delay (zeros where none).
    degree : int
    """

    r: float
    cuts: tuple
    segments: tuple
    Ac: tuple
    Cc: tuple
    B1c: tuple
    B2c: tuple
    D1c: tuple
    degree: int

    @property
    def S(self) -> int:
        return len(self.segments)

    @property
    def rhos(self) -> tuple:
        return tuple(s.rho for s in self.segments)

    @property
    def delayed_w(self) -> tuple:
        """The cut indices (1-based) with a delayed disturbance B2_k w(t - h_k)."""
        return tuple(i + 1 for i, B in enumerate(self.B2c) if B.size and np.any(B))

    def signature(self, *, with_w: bool = False) -> tuple:
        """What fixes the shape of the programs: S and the rho_i (and the delayed
        disturbances' cuts, for dissipativity)."""
        return (self.S, self.rhos) + ((self.delayed_w,) if with_w else ())

    def as_dict(self) -> dict:
        """The per-solve data of :mod:`.multi_delay`'s builders (1-based keys)."""
        out = {"r": self.r}
        for i, s in enumerate(self.segments, start=1):
            out[f"M0_{i}"], out[f"Mr_{i}"], out[f"Mhat_{i}"] = s.M0, s.Mr, s.Mhat
            out[f"Fk_{i}"], out[f"A3_{i}"], out[f"C3_{i}"] = s.Fk, s.A3, s.C3
            out[f"L_{i}"] = float(s.length)
        for i in range(self.S):
            k = i + 1
            out[f"Ac_{k}"], out[f"Cc_{k}"] = self.Ac[i], self.Cc[i]
            out[f"B1c_{k}"], out[f"B2c_{k}"], out[f"D1c_{k}"] = \
                self.B1c[i], self.B2c[i], self.D1c[i]
        return out


def cut_points(system, r: float):
    """(cuts, discrete terms, distributed terms, index of a value among the cuts).

    ``cuts`` are theta_1 > ... > theta_S < 0; ``index(v)`` is the 1-based cut index of a
    value v (0 for v = 0)."""
    terms = system.discrete_terms(r)
    kernels = system.distributed_terms(r)
    values = [-t.h for t in terms] + [t.a for t in kernels] + [t.b for t in kernels]
    values = sorted((v for v in values if v < 0 and not _same(v, 0.0)), reverse=True)
    cuts = []
    for v in values:
        if not cuts or not _same(v, cuts[-1]):
            cuts.append(v)
    if not cuts:
        raise ValidationError("delays: the system has no delayed term at r = "
                              f"{float(r):g} (nothing to cut the history at)")

    def index(v):
        if _same(v, 0.0) or v >= 0:
            return 0
        for i, c in enumerate(cuts, start=1):
            if _same(v, c):
                return i
        raise AssertionError(f"{v} is not a cut point")  # pragma: no cover
    return tuple(cuts), terms, kernels, index


def _same(a, b) -> bool:
    return abs(a - b) <= CUT_TOL * max(1.0, abs(a), abs(b))


def _cover(kernels, index, S):
    """Segment (0-based) -> the index of the kernel whose window contains it, or None."""
    cover = [None] * S
    for j, t in enumerate(kernels):
        ia, ib = index(t.a), index(t.b)
        for i in range(ib, ia):
            if cover[i] is not None:  # pragma: no cover - the model refuses overlaps
                raise ValidationError(f"{t.source}.window: overlaps {kernels[cover[i]].source}")
            cover[i] = j
    return cover


def structure(system, r: float, degree: int = 0, *, with_w: bool = False) -> tuple:
    """The signature (S, rhos[, delayed-w cuts]) of :func:`segment_data` at ``r``, without
    computing any window data."""
    cuts, terms, kernels, index = cut_points(system, float(r))
    S = len(cuts)
    cover = _cover(kernels, index, S)
    rhos = tuple(int(degree) + 1 if j is None else
                 kernels[j].basis.rho + added_count(kernels[j].basis, degree) for j in cover)
    if not with_w:
        return (S, rhos)
    w = sorted({index(-t.h) for t in terms if t.B2.size and np.any(t.B2)})
    return (S, rhos, tuple(w))


def signature_of(data: dict, n: int, *, with_w: bool = False) -> tuple:
    """The signature of per-solve data made by :meth:`SegmentData.as_dict`."""
    S = sum(1 for k in data if k.startswith("L_"))
    rhos = tuple(int(data[f"Mhat_{i}"].shape[0]) // n for i in range(1, S + 1))
    if not with_w:
        return (S, rhos)
    w = tuple(i for i in range(1, S + 1)
              if data[f"B2c_{i}"].size and np.any(data[f"B2c_{i}"]))
    return (S, rhos, w)


#: the delays at which :func:`reference_signature` looks for the largest structure
_REFERENCE_R = (1.0, 0.5, 2.0, 0.25, 4.0, 0.1, 10.0, 0.0371, 27.3, 0.713, 1.37)


def reference_signature(system, degree: int = 0, *, with_w: bool = False):
    """The largest structure (most decision variables) among a few delays r at which the
    system is valid, for sizing a program before any r is given; None if none is."""
    from .multi_delay import multi_decision_variables
    best = None
    for r in _REFERENCE_R:
        try:
            sig = structure(system, r, degree, with_w=with_w)
        except ValidationError:
            continue
        if best is None or multi_decision_variables(system.n, sig) > \
                multi_decision_variables(system.n, best):
            best = sig
    return best


def segment_data(system, r: float, *, degree: int = 0) -> SegmentData:
    """The :class:`SegmentData` of ``system`` at ``r`` and Legendre degree ``degree``."""
    r = float(r)
    n, m, p, q = system.n, system.m, system.p, system.q
    cuts, terms, kernels, index = cut_points(system, r)
    S = len(cuts)
    Ac = [np.zeros((n, n)) for _ in range(S)]
    Cc = [np.zeros((m, n)) for _ in range(S)]
    B1c = [np.zeros((n, p)) for _ in range(S)]
    B2c = [np.zeros((n, q)) for _ in range(S)]
    D1c = [np.zeros((m, p)) for _ in range(S)]
    for t in terms:
        i = index(-t.h) - 1
        Ac[i] = Ac[i] + t.A
        Cc[i] = Cc[i] + t.C
        B1c[i] = B1c[i] + t.B1
        B2c[i] = B2c[i] + t.B2
        D1c[i] = D1c[i] + t.D1
    cover = _cover(kernels, index, S)
    segs = []
    top = 0.0
    for i in range(S):
        bottom = cuts[i]
        segs.append(_segment(system, kernels, cover[i], top, bottom, int(degree)))
        top = bottom
    return SegmentData(r=r, cuts=cuts, segments=tuple(segs), Ac=tuple(Ac), Cc=tuple(Cc),
                       B1c=tuple(B1c), B2c=tuple(B2c), D1c=tuple(D1c), degree=int(degree))


#: the basis of a segment without kernel (the constant; the degree adds l_1 ... l_d)
_CONSTANT = None


def _constant():
    global _CONSTANT
    if _CONSTANT is None:
        _CONSTANT = KernelBasis.monomials(0)
    return _CONSTANT


def _segment(system, kernels, j, top, bottom, degree) -> Segment:
    n, m = system.n, system.m
    L = top - bottom
    if j is None:
        basis = _constant()
        A3, C3 = np.zeros((n, n)), np.zeros((m, n))
    else:
        t = kernels[j]
        basis, d = shifted_basis(t.basis, top, bottom)
        Dk = np.kron(np.diag(d), np.eye(n))
        A3, C3 = np.asarray(t.A3, float) @ Dk, np.asarray(t.C3, float) @ Dk
    wsys = SimpleNamespace(n=n, basis=basis, A3=A3, C3=C3, rho=basis.rho)
    wd = window_data(wsys, L, degree=degree)
    rho = wd.Mhat.shape[0] // n
    return Segment(top=top, bottom=bottom, kernel=j, rho=rho, M0=wd.M0, Mr=wd.Mr,
                   Mhat=wd.Mhat, Fk=wd.Fk, F=wd.F, A3=wd.A3, C3=wd.C3, T=wd.T,
                   added=wd.added)


def shifted_basis(b: KernelBasis, top: float, bottom: float = None):
    """The basis sigma -> D m(sigma + top) (the same functions, seen from the top of a
    segment, each scaled by a power of two): (basis, d) with D = diag(1/d); M~ = D M D^{-1},
    m~(0) = D m(top), so a kernel A3 (m (x) I) reads A3 (diag(d) (x) I)(m~ (x) I).
    ``(b, ones)`` itself for top = 0.

    The scaling brings every function to size ~1 on [bottom, top] (a window far back in the
    history may hold exp(5 tau) ~ 1e-20 next to exp(tau) ~ 1e-4, which no float test of
    independence would tell apart from zero).  The powers of tau in the span are those of
    ``b`` (read exactly when ``b`` carries its exact form):
    sigma^p = sum_l C(p, l) (-top)^(p - l) tau^l, so the chain of
    :func:`~krasovskii._lmi.augmented.polynomial_chain` is carried over rather than found
    again by the float rule.
    """
    if top == 0.0:
        return b, np.ones(b.rho)
    bottom = top - 1.0 if bottom is None else bottom
    vals = np.abs(np.asarray(b(np.linspace(bottom, top, 17)), dtype=float)).max(axis=0)
    d = np.where(np.isfinite(vals) & (vals > 0), 2.0 ** np.round(np.log2(
        np.where(vals > 0, vals, 1.0))), 1.0)
    ev = None if b.evaluator is None else _Shifted(b.evaluator, top, 1.0 / d)
    nb = KernelBasis(M=(b.M / d[:, None]) * d[None, :], m0=np.asarray(b(top), float) / d,
                     evaluator=ev, name=f"{b.name or 'm'} from {top:g}")
    chain = polynomial_chain(b)
    nb._cache["polynomial_chain"] = tuple(
        d * sum((comb(p, l) * (-top) ** (p - l) * chain[l] for l in range(p + 1)),
                np.zeros(b.rho)) for p in range(len(chain)))
    return nb, d


class _Shifted:
    """sigma -> evaluator(sigma + top) * scale (a class, so that the basis can be pickled)."""

    def __init__(self, base, top, scale):
        self.base, self.top, self.scale = base, float(top), np.asarray(scale, float)

    def __call__(self, s):
        return np.asarray(self.base(np.asarray(s, dtype=float) + self.top)) * self.scale


def added_count(basis, degree: int) -> int:
    """Functions the degree adds to a kernel basis (:func:`added_functions`)."""
    return len(added_functions(basis, degree))
