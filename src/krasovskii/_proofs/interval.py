"""Stability proved for every delay of an interval, by adaptive splitting.

One certificate of (49)+(52), solved at the centre c of a piece [lo, hi], is evaluated
with r as the ball [lo, hi] (:func:`~.window.rigorous_window`): if every block is proved,
the system is stable for every r in the piece.  Pieces are laid from the centre of the
window towards each end, each next to the part already proved: after a success the next
piece is half as wide again, after a failure half as wide (and solved at its own
centre), until an end is reached, the pieces are narrower than ``min_width``, or the
``budget`` of SDP solves is spent.  A window whose centre proves nothing (a stability
boundary there) is halved and each half tried from its own centre.  The piece ends are
the binary floats reported, so the reported pieces are exactly the ones proved.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .._threads import single_threaded_blas
from .._serial import JsonLayout, Serialised
from .._status import Status, raise_unless
from .balls import DEFAULT_PRECISION
from .certificate import ProofContext, prove_program
from .pieces import piece_certificate, record_piece_proof
from .exact import NotProvable, exact_system
from .verdict import PROVED_STABLE, UNDECIDED

__all__ = ["IntervalProof", "prove_interval", "prove_windows", "multi_delay_program"]

#: the delays of a piece [lo, hi] at which one certificate is solved for (ends and centre)
_NODES = (0.0, 0.5, 1.0)
_KEYS = ("r", "M0", "Mr", "Mhat", "A3", "C3", "Fk")

#: SDP solves allowed per window, and the smallest piece tried (relative to the window)
DEFAULT_BUDGET = 400
DEFAULT_MIN_WIDTH = 2.0 ** -14
#: a certificate goes to the ball check only above this margin, relative to the data
INTERVAL_MARGIN_REL_TOL = 1e-9
#: times a region that proves nothing from its centre is halved and tried again
_MAX_HALVINGS = 4


@dataclass(frozen=True)
class IntervalProof(Serialised):
    """Which parts of a window [a, b] of delays are proved stable.

    Attributes
    ----------
    a, b : float
    proven : list of (float, float)
        Disjoint pieces, each proved stable for every delay in it (adjacent pieces merged).
    proven_fraction : float
        Their total length over b - a.
    solves : int
        SDP solves used.
    time_s : float
    min_pivot_lower_bound : float
        Over every proved piece.
    precision_bits : int
    message : str
    """

    a: float
    b: float
    proven: list = field(default_factory=list)
    proven_fraction: float = 0.0
    solves: int = 0
    time_s: float = 0.0
    min_pivot_lower_bound: float = float("nan")
    precision_bits: int = DEFAULT_PRECISION
    message: str = ""

    _json = JsonLayout(keys={"message": "proof_message"},
                       omit=("a", "b", "time_s", "min_pivot_lower_bound", "precision_bits"),
                       extra={"interval": lambda p: [p.a, p.b], "proof_verdict": "verdict",
                              "proof": lambda p: {
                                  "min_pivot_lower_bound": p.min_pivot_lower_bound,
                                  "precision_bits": int(p.precision_bits),
                                  "time_s": float(p.time_s)}})

    @property
    def verdict(self) -> str:
        """"proved stable" when the whole window is covered, else "undecided"."""
        return PROVED_STABLE if self.proven_fraction >= 1.0 else UNDECIDED

    @property
    def status(self) -> Status:
        """PROVED when every delay of the window is proved stable, else UNKNOWN."""
        return Status.PROVED if self.verdict == PROVED_STABLE else Status.UNKNOWN

    @property
    def why(self) -> str:
        """The proof's message (what was proved, and why not the rest)."""
        return self.message

    def raise_for_status(self):
        """Return self when PROVED, else raise :class:`~krasovskii._errors.ResultError`."""
        return raise_unless(self, (Status.PROVED,))


def prove_interval(system, a: float, b: float, *, literals=None, solver=None,
                   budget: int = DEFAULT_BUDGET, min_width: Optional[float] = None,
                   precision: int = DEFAULT_PRECISION, degree: int = 0) -> IntervalProof:
    """Prove stability by (49)+(52) for every delay in [a, b] (as much of it as the budget
    allows).

    Parameters
    ----------
    system : DelaySystem
    a, b : float
        The window, 0 < a < b (binary floats, read exactly).
    literals : dict or ExactSystem, optional
        The exact model (a system file's literal table), else the floats' decimals.
    solver : str or SolverOptions, optional
        The SDP solver of the certificates (a name, or an object with a ``name``; default
        the library's default solver).
    budget : int
        SDP solves allowed.
    min_width : float, optional
        Pieces narrower than this are not split further (default (b - a) 2^-14).
    degree : int
        The Legendre degree of the functional: the system is written in the basis
        [m; tau^{k+1} ... tau^d] of :func:`~krasovskii._lmi.augmented.augmented_system` (the
        same span as the degree-d data, an exact description of the same system) and
        proved with it.
    precision : int
        The working precision of the balls, in bits (raised where a block needs it).

    Returns
    -------
    IntervalProof

    Notes
    -----
    A certificate is taken to the ball check only when its margin t* is distinguishable
    from zero: above ``1e-9`` relative to the program's data
    (:meth:`~krasovskii._lmi.solve.Solution.margin_threshold`); the ball check decides.
    """
    from .._lmi.solve import DEFAULT_SOLVER
    name = getattr(solver, "name", solver) or DEFAULT_SOLVER
    if not system.single_delay:  # one block per segment of the history
        return _several_windows(system, [(a, b)], literals=literals, solver=name,
                                budget=budget, min_width=min_width, precision=precision,
                                degrees=[degree])[0]
    lsys = system
    if degree:
        from .._lmi.augmented import augmented_system
        lsys = augmented_system(system, int(degree))
    multi = _whole_or_split(system, lsys, name)
    return _prove_with(multi, system, a, b, literals=literals, budget=budget,
                       min_width=min_width, precision=precision, degree=degree)


def _prove_with(multi, system, a, b, *, literals, budget, min_width, precision, degree):
    """:func:`prove_interval` with the multi-delay program ``multi`` already compiled (one
    per degree for many windows, :func:`prove_windows`)."""
    from .._lmi.analysis import stability_program
    from .._lmi.data import window_data
    t0 = time.perf_counter()
    a, b = float(a), float(b)
    if not 0 < a < b:
        from .._errors import ValidationError
        raise ValidationError(f"interval: expected 0 < a < b, got [{a:g}, {b:g}]")
    if degree:
        from .._lmi.augmented import augmented_system
        system = augmented_system(system, int(degree))
    try:
        exact = exact_system(system, literals)
    except NotProvable as exc:
        return IntervalProof(a, b, message=f"the model is not exact: {exc}",
                             time_s=time.perf_counter() - t0)
    program = stability_program(system)
    ctx = ProofContext(exact)
    width_min = (b - a) * DEFAULT_MIN_WIDTH if min_width is None else float(min_width)
    state = {"solves": 0, "low": float("inf"), "bits": precision, "reasons": set()}

    def attempt(lo, hi):
        """Solve at both ends and the centre of [lo, hi] (one certificate) and prove it on
        the whole piece."""
        c = 0.5 * (lo + hi)
        wd = window_data(system, c)
        data = {}
        for i, t in enumerate(_NODES):
            r_i = lo + t * (hi - lo)
            d_i = wd.as_dict() if t == 0.5 else data_in_basis(system, r_i, wd.T)
            data.update({f"{k}@{i}": v for k, v in d_i.items()})
        sol = piece_certificate(multi, data, state, INTERVAL_MARGIN_REL_TOL)
        if sol is None:
            return False
        pr = prove_program(program, sol.values, wd.as_dict(), ctx, (lo, hi), wd.T,
                           precision=precision)
        return record_piece_proof(state, pr)

    proven = _cover(a, b, attempt, state, budget, width_min)
    return _interval_proof(a, b, proven, state, budget, t0)


def _cover(a, b, attempt, state, budget, width_min) -> list:
    """The pieces of [a, b] that ``attempt(lo, hi)`` proves, laid from the centre outwards
    (see the module docstring); ``state["solves"]`` counts the solves against ``budget``."""
    proven = []

    def sweep(lo_lim, hi_lim):
        """Pieces from the centre of [lo_lim, hi_lim] outwards, once to each end; whether
        any was proved."""
        mid = 0.5 * (lo_lim + hi_lim)
        found = False
        for direction in (+1, -1):
            edge, w = mid, (hi_lim - lo_lim) / 8
            while state["solves"] < budget:
                far = hi_lim if direction > 0 else lo_lim
                w = min(w, abs(far - edge))
                if w < width_min:
                    break
                lo, hi = (edge, edge + w) if direction > 0 else (edge - w, edge)
                if attempt(lo, hi):
                    proven.append((lo, hi))
                    found = True
                    edge = hi if direction > 0 else lo
                    w *= 1.5
                else:
                    w *= 0.5
        return found

    with single_threaded_blas():
        # a region whose centre proves nothing (a window end there, say) is halved and
        # each half tried from its own centre, a few times over
        regions = [(a, b, 0)]
        while regions and state["solves"] < budget:
            lo_lim, hi_lim, depth = regions.pop(0)
            if not sweep(lo_lim, hi_lim) and depth < _MAX_HALVINGS:
                c = 0.5 * (lo_lim + hi_lim)
                regions += [(lo_lim, c, depth + 1), (c, hi_lim, depth + 1)]
    return proven


def _interval_proof(a, b, proven, state, budget, t0) -> IntervalProof:
    pieces = _merge(sorted(proven))
    frac = sum(hi - lo for lo, hi in pieces) / (b - a)
    if frac >= 1.0:
        msg = "every delay of the window proved stable"
    else:
        why = "; ".join(sorted(state["reasons"])) or "budget spent"
        spent = "; budget spent" if state["solves"] >= budget else ""
        msg = (f"proved stable on {100 * frac:.2f} % of the window in {len(pieces)} piece(s); "
               f"not proved elsewhere ({why}{spent})")
    return IntervalProof(a, b, pieces, frac, state["solves"], time.perf_counter() - t0,
                         state["low"] if proven else float("nan"), state["bits"], msg)


def multi_delay_program(system, count: int = len(_NODES)):
    """(49) and (52) at ``count`` delays at once, one set of variables P, Q, R, S, U: a
    certificate that holds at both ends and the centre of a piece, whose ball check over
    the whole piece then succeeds on far wider pieces than a one-delay certificate.

    The data of delay i are the window data with keys suffixed ``@i``, all in one basis
    (:func:`data_in_basis`); the normalisation is that of the centre.
    """
    from .._lmi.analysis import (functional_block, lyapunov_variables, normalization_block,
                                stability_phi)
    from .._lmi.program import Block, LMIProgram

    def at(i, builder):
        def build(v, d, xp):
            return builder(v, {**d, **{k: d[f"{k}@{i}"] for k in _KEYS}}, xp)
        return build

    centre = count // 2
    blocks = [Block("S", lambda v, d, xp: v["S"], +1, True, "(49)", static=True),
              Block("U", lambda v, d, xp: v["U"], +1, True, "(49)", static=True)]
    for i in range(count):
        blocks += [Block(f"functional@{i}", at(i, functional_block), +1, True, "(49)"),
                   Block(f"derivative@{i}", at(i, stability_phi), -1, True, "(52)")]
    n, rho = system.n, system.rho
    return LMIProgram(name="stability at several delays",
                      variables=lyapunov_variables(n, rho), blocks=tuple(blocks),
                      objective="margin", normalization=at(centre, normalization_block),
                      constant_data={"A1": system.A1, "A2": system.A2, "n": n, "rho": rho},
                      equations="(49), (52)",
                      parameters=tuple(f"{k}@{i}" for i in range(count) for k in _KEYS))


def _whole_or_split(system, lsys, name):
    """The solver of :func:`multi_delay_program` for ``lsys`` (``system`` at the degree):
    block by block when the data split exactly (:mod:`krasovskii._lmi.split`; the
    certificate is assembled for the whole system and proved on it), else whole."""
    from .._lmi.solve import Solver
    from .._lmi.split import SplitSolver, split_for
    whole = Solver(multi_delay_program(lsys), solver=name)
    split = split_for(system, lsys, {"solver": name}, program=multi_delay_program)
    return whole if split is None else SplitSolver(split, whole, INTERVAL_MARGIN_REL_TOL)


def data_in_basis(system, r: float, T) -> dict:
    """The window data of :func:`krasovskii._lmi.data.window_data` at delay r, but in the
    given basis m~ = T m (float; F is then only close to I)."""
    n = system.n
    b = system.basis
    I = np.eye(n)
    Ti = np.linalg.inv(T)
    Fm = np.linalg.inv(T @ b.gram(r) @ T.T)
    Fm = 0.5 * (Fm + Fm.T)
    kron = (lambda X: np.asarray(X, float)) if n == 1 else (lambda X: np.kron(X, I))  # noqa: E731
    Tk = Ti if n == 1 else np.kron(Ti, I)
    return {"r": float(r), "M0": kron((T @ b.m0).reshape(-1, 1)),
            "Mr": kron((T @ b.at_minus_r(r)).reshape(-1, 1)), "Mhat": kron(T @ b.M @ Ti),
            "A3": system.A3 @ Tk, "C3": system.C3 @ Tk, "Fk": kron(Fm)}


def _merge(pieces):
    out = []
    for lo, hi in pieces:
        if out and lo <= out[-1][1]:
            out[-1] = (out[-1][0], max(hi, out[-1][1]))
        else:
            out.append((lo, hi))
    return out


def prove_windows(system, windows, *, literals=None, solver=None,
                  budget: int = DEFAULT_BUDGET, precision: int = DEFAULT_PRECISION,
                  degree=0) -> list:
    """:func:`prove_interval` for each window ``(a, b)`` (one compiled program per
    degree): the hook of ``sweep --prove`` and ``certify --prove``.

    Parameters
    ----------
    system : DelaySystem
    windows : sequence of (float, float)
        The windows 0 < a < b (binary floats, read exactly).
    literals : dict or ExactSystem, optional
        The exact model (a system file's literal table), else the floats' decimals.
    solver : str or SolverOptions, optional
        The SDP solver of the certificates (default the library's default solver).
    budget : int
        SDP solves allowed per window.
    precision : int
        The working precision of the balls, in bits.
    degree : int or sequence of int
        One Legendre degree for all windows, or one per window.

    Returns
    -------
    list of IntervalProof
        One per window, in order.
    """
    from .._lmi.augmented import augmented_system
    from .._lmi.solve import DEFAULT_SOLVER
    name = getattr(solver, "name", solver) or DEFAULT_SOLVER
    degrees = list(degree) if isinstance(degree, (list, tuple)) else [degree] * len(windows)
    if not system.single_delay:  # one block per segment of the history
        return _several_windows(system, windows, literals=literals, solver=name,
                                budget=budget, min_width=None, precision=precision,
                                degrees=degrees)
    solvers = {}
    out = []
    for (lo, hi), d in zip(windows, degrees):
        d = int(d or 0)
        if d not in solvers:
            lsys = augmented_system(system, d) if d else system
            solvers[d] = _whole_or_split(system, lsys, name)
        out.append(_prove_with(solvers[d], system, lo, hi, literals=literals, budget=budget,
                               min_width=None, precision=precision, degree=d))
    return out


def _several_windows(system, windows, *, literals, solver, budget, min_width, precision,
                     degrees) -> list:
    """:func:`prove_windows` for a system with several delays or kernel segments
    (:mod:`.segment_interval`): the same covering of each window by pieces, each piece
    one certificate of (49), (52) per segment proved over all its delays."""
    from .segment_interval import SeveralDelayPieces
    out = []
    pieces = {}
    try:
        exact = exact_system(system, literals)
    except NotProvable as exc:
        return [IntervalProof(float(lo), float(hi), message=f"the model is not exact: {exc}")
                for lo, hi in windows]
    for (a, b), d in zip(windows, degrees):
        t0 = time.perf_counter()
        a, b = float(a), float(b)
        if not 0 < a < b:
            from .._errors import ValidationError
            raise ValidationError(f"interval: expected 0 < a < b, got [{a:g}, {b:g}]")
        d = int(d or 0)
        if d not in pieces:
            pieces[d] = SeveralDelayPieces(system, exact, d, solver, precision)
        width_min = (b - a) * DEFAULT_MIN_WIDTH if min_width is None else float(min_width)
        state = {"solves": 0, "low": float("inf"), "bits": precision, "reasons": set()}
        # the history changes its structure where two delays or window edges cross: no
        # piece holds such a delay, so each part between them is covered on its own, with
        # its share of the budget
        cross = pieces[d].crossings(a, b)
        if cross:
            state["reasons"].add("delays or window edges cross at r = " + ", ".join(
                f"{x:.10g}" for x in cross) + " (no piece holds such a delay)")
        ends = [a] + cross + [b]
        proven = []
        for lo, hi in zip(ends, ends[1:]):
            share = state["solves"] + max(1, int(round(budget * (hi - lo) / (b - a))))
            proven += _cover(lo, hi, lambda x, y, p=pieces[d], st=state: p.attempt(x, y, st),
                             state, min(budget, share), width_min)
        out.append(_interval_proof(a, b, proven, state, budget, t0))
    return out
