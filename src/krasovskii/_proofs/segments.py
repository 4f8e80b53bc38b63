"""The LMI data of several delays and kernel segments (issue 17) in ball arithmetic.

The programs of :mod:`krasovskii._lmi.multi_delay` read, per cut point theta_i of the
history (:mod:`krasovskii._lmi.segments`), the sums of the discrete terms' matrices there,
and per segment [theta_i, theta_{i-1}] the data of its basis f_i: f_i(top), f_i(bottom),
N_i with f_i' = N_i f_i, the inverse Gram matrix F_i on the segment and the kernel
coefficients.  Here they are rebuilt from the exact model (:mod:`.exact`) at the exact r:

* the cut points are exact (every delay and window edge ``scale r + offset`` with
  rational coefficients, at the decimal r spells); they must have the structure of the
  float data the solver saw (the same number, each within 1e-9), else nothing is proved;
* the matrices at each cut are exact sums of the file's literals;
* segment i is covered by the kernel the float data name, checked exactly (its window
  holds the segment); its basis seen from the segment's top is the solver's,
  f(sigma) = D m(sigma + top) with the same powers of two D: D M D^{-1} exact, f(0) =
  D e^{M top} m(0) a ball (``arb_mat.exp``), the coefficients A3 (D^{-1} (x) I) exact; a
  segment without kernel has the constant (exact);
* then the segment is the paper's window [-L_i, 0] (L_i exact) for that basis, and its
  data come from :func:`~.window.rigorous_window` itself, with the solver's change of
  basis T_i read as the rational matrix it stores and the added Legendre functions' rows
  the binary rationals of the solved ones (any functions closed under d/dsigma give a
  valid functional), exactly as for one delay.

:func:`segment_certificate` then runs the program's own block builders on these balls
(:func:`~.certificate.prove_program`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .balls import Taylor1, arb_array, arb_of, fmpq_of, is_exact_irrational
from .certificate import ProofContext, check_agree, prove_program
from .exact import NotProvable
from .window import delay_ball, rigorous_window

__all__ = ["SegmentWindows", "exact_terms", "exact_cuts", "rigorous_segments",
           "multi_rigorous_data", "segment_certificate"]

#: exact and float cut points must agree to this relative distance (the floats are
#: affine functions of r computed in float64)
_CUT_AGREE = 1e-9

_SEG_KEY = re.compile(r"^(M0|Mr|Mhat|Fk|A3|C3|L)_(\d+)$")
_CUT_KEY = re.compile(r"^(Ac|Cc|B1c|B2c|D1c)_(\d+)$")
_CUT_MATS = {"Ac": "A", "Cc": "C", "B1c": "B1", "B2c": "B2", "D1c": "D1"}
_SYSTEM_KEYS = ("A1", "A2", "B1", "B2", "C1", "C2", "D1", "D2")
_SIZES = ("n", "S", "rhos", "m", "q", "p", "k", "gamma_var", "supply", "wcuts")
_SLOT_KEYS = ("J2", "Lz", "J3", "Dz")


@dataclass(frozen=True, eq=False)
class SegmentWindows:
    """What a several-delay certificate was solved with: the float system and its
    :class:`~krasovskii._lmi.segments.SegmentData` (passed as ``T`` to
    :func:`~.certificate.prove_program`, which then builds the data here).

    Attributes
    ----------
    system : DelaySystem
        The system the segment data were computed from.
    data : SegmentData
        The float segment data (cut points, per-segment T, the added functions).
    """

    system: object
    data: object
    several_delays: bool = True

    def rigorous_data(self, program, data: dict, ctx: ProofContext, r) -> dict:
        """:func:`multi_rigorous_data` of these segment data."""
        return multi_rigorous_data(program, data, ctx, r, self)


def _zeros(r, c):
    out = np.empty((r, c), dtype=object)
    out[...] = Fraction(0)
    return out


def _eq_float(x, f) -> bool:
    return abs(float(x) - float(f)) <= _CUT_AGREE * max(1.0, abs(float(f)))


def exact_terms(system, exact) -> tuple:
    """(discrete, distributed) terms of the exact model, delays and edges affine in r.

    ``discrete``: ((scale, offset) of h, {A, C, B1, B2, D1}, source) in the order of
    ``system.discrete_terms``; ``distributed``: ((scale, offset) of a, of b, M, m0,
    {A3, C3}, source) in the order of ``system.distributed_terms`` (the paper's terms
    first, when non-zero).
    """
    n, m, p, q = system.n, system.m, system.p, system.q
    one, zero = Fraction(1), Fraction(0)
    disc, dist = [], []
    if np.any(system.A2) or np.any(system.C2):
        disc.append(((one, zero), {"A": exact["A2"], "C": exact["C2"], "B1": _zeros(n, p),
                                   "B2": _zeros(n, q), "D1": _zeros(m, p)}, "A2/C2"))
    for k, d in enumerate(exact.delays):
        disc.append(((d.scale, d.offset), d.mats, f"delay[{k}]"))
    if np.any(system.A3) or np.any(system.C3):
        dist.append(((-one, zero), (zero, zero), exact.M, exact.m0,
                     {"A3": exact["A3"], "C3": exact["C3"]}, "A3/C3"))
    for j, sg in enumerate(exact.segments):
        dist.append((sg.a, sg.b, sg.M, sg.m0, sg.mats, f"kernel[{j}]"))
    return tuple(disc), tuple(dist)


def _at(f, r):
    return f[0] * r + f[1]


def _check_terms(disc, dist, r):
    for h, _, src in disc:
        if not _at(h, r) > 0:
            raise NotProvable(f"{src}: the delay {_at(h, r)} at r = {r} is not > 0")
    for a, b, _, _, _, src in dist:
        if not _at(a, r) < _at(b, r) <= 0:
            raise NotProvable(f"{src}.window: [{_at(a, r)}, {_at(b, r)}] at r = {r} is not a "
                              "window a < b <= 0")


def exact_cuts(disc, dist, r, sd, ends=None):
    """The exact cut points theta_1 > ... > theta_S at r, checked against the float ones,
    and the affine function (scale, offset) of each (None where several coincide at r).

    With ``ends`` (the ends of an interval of delays around r) the history must keep its
    structure over the whole interval: each cut one affine function, negative and in
    the same strict order at both ends (affine functions: then at every r between)."""
    funs = {(-h[0], -h[1]) for h, _, _ in disc} | {t[0] for t in dist} | {t[1] for t in dist}
    for x in (r,) + tuple(ends or ()):
        _check_terms(disc, dist, x)
    groups = {}
    for f in funs:
        v = _at(f, r)
        if v < 0:
            groups.setdefault(v, set()).add(f)
        elif ends is not None and f != (0, 0):
            raise NotProvable(f"the delay or window edge {f[0]} r + {f[1]} is 0 at r = {r}")
    cuts = sorted(groups, reverse=True)
    if len(cuts) != len(sd.cuts) or not all(_eq_float(c, f) for c, f in zip(cuts, sd.cuts)):
        raise NotProvable(
            f"the exact cut points of the history ({', '.join(f'{float(c):.12g}' for c in cuts)})"
            f" are not those of the float data ({', '.join(f'{c:.12g}' for c in sd.cuts)}): "
            "two delays or window edges closer than the float tolerance")
    if ends is None:
        return cuts, [None] * len(cuts)
    fs = []
    for c in cuts:
        if len(groups[c]) != 1:
            raise NotProvable("two delays or window edges cross inside the interval")
        fs.append(next(iter(groups[c])))
    for x in ends:
        vals = [_at(f, x) for f in fs]
        if not (all(v < 0 for v in vals) and all(u > v for u, v in zip(vals, vals[1:]))):
            raise NotProvable("the cut points of the history change order or reach 0 inside "
                              "the interval (two delays or window edges cross)")
    return cuts, fs


def _arb_matrix(A):
    from flint import arb_mat
    A = np.asarray(A, dtype=object)
    out = arb_mat(A.shape[0], A.shape[1])
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            out[i, j] = arb_of(A[i, j])
    return out


def _times(x, f: Fraction):
    """x * f exactly (x a Fraction, int or exact sympy number)."""
    if is_exact_irrational(x):
        import sympy as sp
        return x * sp.Rational(f.numerator, f.denominator)
    return Fraction(x) * f


@dataclass(frozen=True, eq=False)
class _SegmentModel:
    """The exact basis of one segment seen from its top, in the shape
    :func:`~.window.rigorous_window` reads (n, rho, M, m0, ["A3"], ["C3"])."""

    n: int
    rho: int
    M: np.ndarray
    m0: np.ndarray
    mats: dict

    def __getitem__(self, name):
        return self.mats[name]


def _segment_model(system, seg, term, top, float_basis) -> _SegmentModel:
    """The basis f(sigma) = D m(sigma + top) of a kernel segment (D the float data's powers
    of two), exact where it can be and balls for f(0); the constant without kernel."""
    from .._lmi.segments import shifted_basis
    n, m = system.n, system.m
    if term is None:
        M = np.array([[Fraction(0)]], dtype=object)
        m0 = np.array([Fraction(1)], dtype=object)
        return _SegmentModel(n, 1, M, m0, {"A3": _zeros(n, n), "C3": _zeros(m, n)})
    _, _, Mk, m0k, mats, _ = term
    rho = Mk.shape[0]
    if top == 0:
        return _SegmentModel(n, rho, Mk, np.asarray(m0k, dtype=object), dict(mats))
    _, d = shifted_basis(float_basis, seg.top, seg.bottom)
    dq = [Fraction(float(x)) for x in d]  # powers of two: exact
    Mt = np.empty((rho, rho), dtype=object)
    for i in range(rho):
        for j in range(rho):
            Mt[i, j] = _times(Mk[i, j], dq[j] / dq[i])
    mtop = (_arb_matrix(Mk) * arb_of(top)).exp() * _arb_matrix(
        np.asarray(m0k, dtype=object).reshape(rho, 1))
    m0t = np.empty(rho, dtype=object)
    for i in range(rho):
        m0t[i] = mtop[i, 0] / arb_of(dq[i])
    Dk = _zeros(n * rho, n * rho)
    for i in range(rho):
        for c in range(n):
            Dk[i * n + c, i * n + c] = dq[i]
    out = {}
    for name in ("A3", "C3"):
        X = np.asarray(mats[name], dtype=object)
        out[name] = X.dot(Dk) if X.size else X
    return _SegmentModel(n, rho, Mt, m0t, out)


def rigorous_segments(system, exact, r, sd, interval=None) -> dict:
    """The per-solve data of :meth:`~krasovskii._lmi.segments.SegmentData.as_dict` at the
    exact delay ``r`` in ball arithmetic (see the module docstring).

    Parameters
    ----------
    system : DelaySystem
        The float system the segment data ``sd`` were computed from.
    exact : ExactSystem
        Its exact model (with :attr:`~.exact.ExactSystem.delays` and ``segments``).
    r : Fraction or number
        The delay, read exactly.
    sd : SegmentData
        The float data the program was solved with.
    interval : (number, number), optional
        An interval of delays [lo, hi] (read exactly) whose centre is ``r``: the data are
        then first-order Taylor models in r - centre valid over all of it (each segment
        through :func:`~.window.rigorous_window` with its edges' slopes), provided the
        structure of the history is the same all over it.

    Returns
    -------
    dict
        The keys of ``sd.as_dict()`` as balls (object arrays of arb; ``L_i`` and ``r``
        balls), or Taylor models over an interval.

    Raises
    ------
    NotProvable
        When the exact structure (cut points, covering kernels, shapes) is not the float
        data's.
    """
    r = Fraction(r) if not isinstance(r, Fraction) else r
    ends, eta = None, None
    if interval is not None:
        ends = tuple(Fraction(x) if isinstance(x, Fraction) else Fraction(float(x))
                     for x in interval)
        eta = (ends[1] - ends[0]) / 2
    disc, dist = exact_terms(system, exact)
    cuts, funs = exact_cuts(disc, dist, r, sd, ends)
    index = {c: i for i, c in enumerate(cuts, start=1)}
    n, m, p, q = system.n, system.m, system.p, system.q
    shapes = {"A": (n, n), "C": (m, n), "B1": (n, p), "B2": (n, q), "D1": (m, p)}
    sums = {name: [_zeros(*shapes[name]) for _ in cuts] for name in shapes}
    for h, mats, _ in disc:
        i = index[-_at(h, r)] - 1
        for name in shapes:
            X = np.asarray(mats[name], dtype=object)
            if X.size:
                sums[name][i] = sums[name][i] + X
    out = {"r": delay_ball(r) if interval is None else
           Taylor1(arb_of(fmpq_of(r)), 1, 0, arb_of(fmpq_of(eta)))}
    float_terms = system.distributed_terms(float(sd.r))
    top, top_slope = Fraction(0), Fraction(0)
    for i, seg in enumerate(sd.segments, start=1):
        bottom = cuts[i - 1]
        j = seg.kernel
        term = None
        if j is not None:
            if j >= len(dist) or dist[j][5] != float_terms[j].source:
                raise NotProvable(f"segment {i}: its kernel is not the exact model's")
            term = dist[j]
            if not (_at(term[0], r) <= bottom and top <= _at(term[1], r)):
                raise NotProvable(f"segment {i} [{bottom}, {top}] is not inside the window of "
                                  f"{term[5]} [{_at(term[0], r)}, {_at(term[1], r)}]")
        else:
            for t in dist:
                if _at(t[0], r) < top and bottom < _at(t[1], r):
                    raise NotProvable(f"segment {i} [{bottom}, {top}] meets the window of "
                                      f"{t[5]}, which the float data do not put there")
        model = _segment_model(system, seg, term, top,
                               float_terms[j].basis if j is not None else None)
        L = top - bottom
        fd = {"Mhat": seg.Mhat, "M0": seg.M0}
        if interval is None:
            win = rigorous_window(model, L, seg.T, fd)
            out[f"L_{i}"] = arb_of(L)
        else:
            bottom_slope = funs[i - 1][0]
            win = rigorous_window(model, L, seg.T, fd, slopes=(top_slope, bottom_slope, eta))
            out[f"L_{i}"] = win["r"]
            top_slope = bottom_slope
        for key in ("M0", "Mr", "Mhat", "Fk", "A3", "C3"):
            out[f"{key}_{i}"] = win[key]
        top = bottom
    for i in range(1, len(cuts) + 1):
        for key, name in _CUT_MATS.items():
            out[f"{key}_{i}"] = arb_array(sums[name][i - 1])
    return out


def multi_rigorous_data(program, data: dict, ctx: ProofContext, r, windows) -> dict:
    """The data ``{**program.constant_data, **data}`` of a several-delay program in ball
    arithmetic (the counterpart of :func:`~.certificate.rigorous_data`).

    Raises
    ------
    NotProvable
        For a data key without a known exact source, or exact data that do not agree
        with the solved ones.
    """
    dd = {**program.constant_data, **data}
    if isinstance(r, tuple):  # every delay of an interval: Taylor models around its centre
        lo, hi = (x if isinstance(x, Fraction) else Fraction(float(x)) for x in r)
        seg = rigorous_segments(windows.system, ctx.exact, (lo + hi) / 2, windows.data,
                                interval=(lo, hi))
    else:
        seg = rigorous_segments(windows.system, ctx.exact, r, windows.data)
    out = {}
    for key, val in dd.items():
        if key in _SIZES:
            out[key] = val
            continue
        if key == "r" or _SEG_KEY.match(key) or _CUT_KEY.match(key):
            if key not in seg:
                raise NotProvable(f"LMI data {key!r}: not in the exact segment data")
            out[key] = seg[key]
        elif key in _SYSTEM_KEYS:
            out[key] = arb_array(ctx.exact[key])
        elif key in _SLOT_KEYS:
            if ctx.slot is None or key not in ctx.slot:
                raise NotProvable(f"LMI data {key!r}: no exact supply rate given")
            out[key] = arb_array(ctx.slot[key])
        else:
            raise NotProvable(f"LMI data {key!r}: no exact source known to the proof")
        check_agree(key, out[key] if np.ndim(out[key]) else np.array(out[key]), val)
    return out


def segment_certificate(system, r: float, r_exact, degree: int, values: dict,
                        ctx: ProofContext, *, precision: int):
    """Prove the several-delay stability certificate ``values`` (the solver's variables at
    ``r`` and ``degree``) in ball arithmetic: (49) and (52) per segment
    (:func:`~krasovskii._lmi.multi_delay.multi_stability_program`).

    Parameters
    ----------
    system : DelaySystem
    r : float
        The delay the certificate was solved at (its segment data are recomputed there).
    r_exact : Fraction
        The delay the proof is for (the decimal ``r`` spells).
    degree : int
    values : dict
        The solver's variables (read as the binary rationals they store).
    ctx : ProofContext
        The exact model.
    precision : int
        Working precision in bits.

    Returns
    -------
    Proof
    """
    from .._lmi.multi_delay import multi_stability_program
    from .._lmi.segments import segment_data
    from .certificate import Proof
    sd = segment_data(system, r, degree=int(degree))
    program = multi_stability_program(system, sd.signature())
    names = {var.name: var for var in program.variables}
    vals = {k: v for k, v in values.items() if k in names}
    bad = [k for k, var in names.items() if k not in vals or np.size(vals[k]) != var.shape[0] * var.shape[1]]
    if bad:
        return Proof(False, -np.inf, precision, 0.0, (float(r_exact), float(r_exact)),
                     message=f"the certificate does not fit the program of the segment data "
                             f"at r = {r:g} (variables {', '.join(bad)})")
    return prove_program(program, vals, sd.as_dict(), ctx, r_exact, SegmentWindows(system, sd),
                         precision=precision)
