"""The rigorous re-check of an LMI certificate: the program's own builders in ball
arithmetic on exact data, and an LDL^T of every block with positive pivot lower bounds.

:func:`prove_program` is the ball counterpart of
:func:`~krasovskii._lmi.solve.certificate.check_certificate`: the same ``Block.builder``
functions, evaluated with the :data:`~krasovskii._lmi.blocks.ARB` back end on

* the solver's variables, read as the binary rationals the floats store;
* the data of the program, every entry replaced by its exact source (:mod:`.exact`,
  :mod:`.window`) -- a data key without a known exact source is refused, never guessed;

so that a proved block is positive (or negative) definite for the model as written in
the file, at the delay given, or at every delay of an interval.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .._threads import arb_precision
from .._lmi.blocks import ARB
from .._serial import JsonLayout, Serialised
from .._status import Status, raise_unless
from .balls import DEFAULT_PRECISION, Taylor1, arb_array, ldl_pivots, lower_float, taylor_ends
from .exact import ExactSystem, NotProvable, stacked_G
from .window import kron_eye, fraction_array, rigorous_window

__all__ = ["Proof", "ProofContext", "prove_program", "rigorous_data", "check_agree"]

_WINDOW_KEYS = ("r", "M0", "Mr", "Mhat", "A3", "C3", "Fk")
_SYSTEM_KEYS = ("A1", "A2", "B1", "B2", "C1", "C2", "D1", "D2")
_SIZES = ("n", "rho", "m", "q", "p", "k", "gamma_var")
_SLOT_KEYS = ("J2", "Lz", "J3", "Dz")
#: data that are free parameters of a sufficient condition (any value gives a valid LMI):
#: tuning factors (23), the fixed X = I, V = K of the slack programs, the analysed gain
_FREE_KEYS = ("eta1", "eta2", "eps", "N1", "N2", "N3", "X", "V", "K")
#: float data and their exact replacement must agree to this relative tolerance (a guard
#: against a mapping that would prove some other program)
_AGREE = 1e-6


@dataclass(frozen=True)
class ProofContext:
    """The exact model a program was built from.

    Attributes
    ----------
    exact : ExactSystem
        Of the very system the program's constant data came from (a closed loop for
        the analysis of a gain).
    slot : dict, optional
        The exact supply data (:func:`~.exact.exact_slot`).
    uncertainty : dict, optional
        The exact uncertainty data (:func:`~.exact.exact_uncertainty`).
    """

    exact: ExactSystem
    slot: Optional[dict] = None
    uncertainty: Optional[dict] = None


def _blocks_json(blocks, proof) -> list:
    return [{"name": b[0], "equation": b[1], "min_pivot_lower_bound": b[2],
             "proved": bool(b[3])} for b in blocks]


class ProvedAnswer:
    """``status``, ``why`` and ``raise_for_status`` of a proof with fields ``proved`` and
    ``message``: PROVED when proved, else UNKNOWN (not proved: ``why`` says what failed).
    Mixed into :class:`Proof` and :class:`~krasovskii._proofs.verdict.GainProof`."""

    @property
    def status(self) -> Status:
        """PROVED when proved, else UNKNOWN."""
        return Status.PROVED if self.proved else Status.UNKNOWN

    @property
    def why(self) -> str:
        """The message (which block failed, or why nothing could be proved)."""
        return self.message

    def raise_for_status(self):
        """Return self when PROVED, else raise :class:`~krasovskii._errors.ResultError`."""
        return raise_unless(self, (Status.PROVED,))


@dataclass(frozen=True)
class Proof(ProvedAnswer, Serialised):
    """The outcome of a ball-arithmetic re-check of a certificate.

    Attributes
    ----------
    proved : bool
        Every block's LDL^T pivots have positive lower bounds.
    min_pivot_lower_bound : float
        The smallest pivot lower bound over all blocks (of sign * block; -inf when a
        block failed before its pivots were all computed).
    precision_bits : int
    time_s : float
    delays : (float, float)
        The delays covered (equal ends for a point).
    blocks : tuple of (name, equation, min pivot lower bound, proved)
    message : str
    status : Status
        PROVED when every block is proved, else UNKNOWN (see ``why``).
    why : str
        The message.

    ``to_dict`` writes the fields but ``proved`` (``blocks`` as dicts) and no status key:
    this outcome is nested in a :class:`~.verdict.StabilityProof` or
    :class:`~.verdict.GainProof` ("certificate"), whose own ``proved`` and status say it.
    """

    proved: bool
    min_pivot_lower_bound: float
    precision_bits: int
    time_s: float
    delays: tuple = (float("nan"), float("nan"))
    blocks: tuple = field(default=())
    message: str = ""

    _json = JsonLayout(omit=("proved",), convert={"blocks": _blocks_json}, status=None)



def check_agree(key, ball, flt):
    """Raise :class:`~.exact.NotProvable` unless the exact data ``ball`` round to the solved
    data ``flt`` (same shape, within the ball radius plus 1e-6 relative)."""
    flt = np.asarray(flt, dtype=float)
    ball = np.asarray(ball, dtype=object)
    if ball.shape != flt.shape:
        raise NotProvable(f"LMI data {key!r}: shape {ball.shape} of the exact data, "
                          f"{flt.shape} of the solved data")
    if not flt.size:
        return
    scale = 1.0 + float(np.max(np.abs(flt)))
    for idx in np.ndindex(flt.shape):
        b = ball[idx]
        b = b.c0 if isinstance(b, Taylor1) else b  # an interval's data: the centre's value
        mid, rad = (float(b.mid()), float(b.rad())) if hasattr(b, "mid") else (float(b), 0.0)
        if abs(mid - flt[idx]) > rad + _AGREE * scale:
            raise NotProvable(f"LMI data {key!r}{list(idx)}: exact value {mid:.9g} is not the "
                              f"solved {flt[idx]:.9g}")


def rigorous_data(program, data: dict, ctx: ProofContext, r, T) -> dict:
    """The program's data ``{**program.constant_data, **data}`` in ball arithmetic.

    Raises
    ------
    NotProvable
        For a data key without a known exact source, or exact data that do not agree
        with the solved ones.
    """
    if getattr(T, "several_delays", False):  # one block per segment (issue 17): the
        return T.rigorous_data(program, data, ctx, r)  # data of .segments.SegmentWindows
    dd = {**program.constant_data, **data}
    win = rigorous_window(ctx.exact, r, T, data)
    out = {}
    for key, val in dd.items():
        if key in _WINDOW_KEYS:
            out[key] = win[key]
        elif key in _SYSTEM_KEYS:
            out[key] = arb_array(ctx.exact[key])
        elif key in _SIZES:
            out[key] = val
        elif key in _SLOT_KEYS:
            if ctx.slot is None or key not in ctx.slot:
                raise NotProvable(f"LMI data {key!r}: no exact supply rate given")
            out[key] = arb_array(ctx.slot[key])
        elif key in ("unc_F", "unc_T1", "unc_T2", "unc_T3"):
            out[key] = arb_array(ctx.uncertainty[key])
        elif key in ("unc_Gs", "unc_Go"):
            Gs, Go = stacked_G(ctx.uncertainty, dd["n"], dd["m"])
            out[key] = arb_array(Gs if key == "unc_Gs" else Go)
        elif key == "unc_H":
            TiK = kron_eye(fraction_array(win["Tinv"]), dd["n"])
            rows = []
            for on, mats in ctx.uncertainty["_blocks"]:
                H = mats["H"]
                if on in ("A3", "C3"):  # H (T^{-1} (x) I), zero on the added functions
                    H = np.hstack([H.dot(TiK), np.zeros((H.shape[0], dd["n"] * win["added"]),
                                                        dtype=object)])
                rows.append((on, arb_array(H)))
            out[key] = tuple(rows)
            for (on_f, Hf), (on_b, Hb) in zip(val, rows):
                check_agree(f"unc_H ({on_f})", Hb, Hf)
            continue
        elif key in ("unc_blocks", "unc_sizes", "unc_mult"):
            out[key] = val  # structure only: block objects, sizes, multiplier names
            continue
        elif key in _FREE_KEYS:
            arr = np.asarray(val, dtype=float)
            out[key] = arr if key == "eps" else (arb_array(arr) if arr.ndim else arb_array(
                arr.reshape(1, 1))[0, 0])
            continue
        else:
            raise NotProvable(f"LMI data {key!r}: no exact source known to the proof")
        if key not in _SIZES:
            check_agree(key, out[key] if key != "r" else np.array(out[key]), val)
    return out


def prove_program(program, values: dict, data: dict, ctx: ProofContext, r, T, *,
                  precision: int = DEFAULT_PRECISION) -> Proof:
    """Prove every strict block of ``program`` at the solver's ``values`` in ball arithmetic.

    Parameters
    ----------
    program : LMIProgram
    values : dict
        The solver's variables (float arrays, read exactly).
    data : dict
        The per-solve data the program was solved with (``WindowData.as_dict()`` and any
        extra keys).
    ctx : ProofContext
    r : number or (number, number)
        The delay, or an interval of delays, read exactly.
    T : float array
        The change of basis of the window data (``WindowData.T``).
    precision : int
        Working precision in bits; a failure that looks like ball width (a pivot ball
        around a positive midpoint) is retried once at twice the precision.

    Returns
    -------
    Proof
        ``proved`` False (with the reason) when a block is not proved, the data cannot
        be made exact, or the values are not finite.
    """
    t0 = time.perf_counter()
    delays = (float(r[0]), float(r[1])) if isinstance(r, tuple) else (float(r), float(r))
    if not values or not all(np.all(np.isfinite(np.asarray(v, float))) for v in values.values()):
        return Proof(False, -np.inf, precision, time.perf_counter() - t0, delays,
                     message="the solver returned no finite certificate")
    bits = int(precision)
    for attempt in range(2):
        try:
            proof, widthy = _attempt(program, values, data, ctx, r, T, bits)
        except NotProvable as exc:
            return Proof(False, -np.inf, bits, time.perf_counter() - t0, delays,
                         message=str(exc))
        if proof[0] or not widthy or attempt == 1:
            break
        bits *= 2
    proved, low, rows, msg = proof
    return Proof(proved, low, bits, time.perf_counter() - t0, delays, rows, msg)


def _attempt(program, values, data, ctx, r, T, bits):
    with arb_precision(bits):
        dd = rigorous_data(program, data, ctx, r, T)
        v = {}
        for name, val in values.items():
            arr = np.asarray(val, dtype=float)
            v[name] = arb_array(arr.reshape(program.var(name).shape))
        rows, low, ok_all, widthy, msg = [], np.inf, True, False, "every block proved"
        for blk in program.blocks:
            B = np.asarray(blk.builder(v, dd, ARB), dtype=object)
            if B.ndim == 0:
                B = B.reshape(1, 1)
            B = B * blk.sign
            ok, lb, asym, bad, npiv = True, np.inf, False, None, 0
            for E in taylor_ends(B):  # both ends of an interval of delays (or the point)
                asym = asym or _asymmetric(E)
                ok_e, piv = ldl_pivots(E)
                lb = min(lb, min((lower_float(p) for p in piv), default=np.inf)
                         if ok_e else -np.inf)
                if not ok_e and ok:
                    bad, npiv = piv[-1], len(piv)
                ok = ok and ok_e
            if asym:
                ok, msg = False, f"block {blk.name} {blk.equation} is not symmetric"
            elif not ok:
                widthy = widthy or float(bad.mid()) > 0
                if ok_all:
                    msg = (f"block {blk.name} {blk.equation} not proved: pivot "
                           f"{npiv} of {B.shape[0]} is {bad.str(5)}")
            ok_all = ok_all and ok
            low = min(low, lb)
            rows.append((blk.name, blk.equation, lb, ok))
    return (ok_all, float(low), tuple(rows), msg), widthy


def _asymmetric(B) -> bool:
    from .balls import arb_of
    k = B.shape[0]
    for i in range(k):
        for j in range(i + 1, k):
            if not (arb_of(B[i, j]) - arb_of(B[j, i])).contains(0):
                return True
    return False
