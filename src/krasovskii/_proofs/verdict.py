"""One verdict, three values: "proved stable", "proved unstable" or "undecided".

* **proved stable**: the LMIs (49)+(52) solved at r, their certificate re-checked in ball
  arithmetic on the exact model (:func:`~.certificate.prove_program`);
* **proved unstable**: a characteristic root with a proved positive real part, validated
  on the exact characteristic equation
  (:func:`~krasovskii._judges.spectrum.validate.validate_roots`);
* **undecided**: neither, with the reasons.

For dissipativity and synthesis the proved statement is "gamma is an upper bound on the
L2 gain" (:func:`prove_dissipativity_solution`), or dissipativity for the given supply
rate.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .._model.delays import UnsupportedModelError
from .._serial import JsonLayout, Serialised
from .._status import Status, raise_unless
from .balls import DEFAULT_PRECISION, decimal_fraction
from .certificate import Proof, ProofContext, ProvedAnswer, prove_program
from .exact import NotProvable, exact_slot, exact_system, exact_uncertainty

__all__ = ["PROVED_STABLE", "PROVED_UNSTABLE", "UNDECIDED", "StabilityProof", "GainProof",
           "prove_stability", "prove_instability", "prove_dissipativity_solution",
           "instability_witness", "characteristic_data"]

PROVED_STABLE = "proved stable"
PROVED_UNSTABLE = "proved unstable"
UNDECIDED = "undecided"


def _proof_facts(result, **more) -> dict:
    """The nested "proof" of a proof's JSON: the smallest pivot lower bound, the precision
    (the certificate's when there is one), the time, ``more``, then the certificate."""
    c = result.certificate
    out = {"min_pivot_lower_bound": None if c is None else c.min_pivot_lower_bound,
           "precision_bits": int(c.precision_bits if c is not None else result.precision_bits),
           "time_s": float(result.time_s), **more}
    if c is not None:
        out["certificate"] = c.to_dict()
    return out


def _root_dict(e) -> dict:
    return {"root": [e.root.real, e.root.imag], "center": [e.center.real, e.center.imag],
            "enclosure_radius": e.radius, "real_part_lower_bound": e.real_lower,
            "real_part_upper_bound": e.real_upper, "method": e.method,
            "multiplicity": e.multiplicity}


@dataclass(frozen=True)
class StabilityProof(Serialised):
    """The proved verdict on stability at one delay.

    Attributes
    ----------
    verdict : str
        :data:`PROVED_STABLE`, :data:`PROVED_UNSTABLE` or :data:`UNDECIDED`.
    certificate : Proof or None
        The ball re-check of the LMI certificate (None when no certificate was found).
    root : RootEnclosure or None
        The validated root with a positive real part (proved unstable).
    message : str
        Why (for "undecided": what was tried).
    time_s : float
    """

    verdict: str
    certificate: Optional[Proof]
    root: Optional[object]
    message: str
    time_s: float
    precision_bits: int = DEFAULT_PRECISION

    _json = JsonLayout(keys={"verdict": "proof_verdict", "message": "proof_message"},
                       omit=("certificate", "root", "time_s", "precision_bits"),
                       extra={"proved": "proved", "proof": lambda p: _proof_facts(p, **(
                           {} if p.root is None else {"unstable_root": _root_dict(p.root)}))})

    @property
    def proved(self) -> bool:
        """Stability is proved."""
        return self.verdict == PROVED_STABLE

    @property
    def status(self) -> Status:
        """PROVED (proved stable), UNSTABLE (proved unstable) or UNKNOWN (undecided)."""
        return {PROVED_STABLE: Status.PROVED, PROVED_UNSTABLE: Status.UNSTABLE}.get(
            self.verdict, Status.UNKNOWN)

    @property
    def why(self) -> str:
        """The proof's message (for "undecided": what was tried)."""
        return self.message

    def raise_for_status(self):
        """Return self when PROVED, else raise :class:`~krasovskii._errors.ResultError`."""
        return raise_unless(self, (Status.PROVED,))

    def rows(self) -> list:
        """Table rows for the readable output."""
        rows = [("proof", self.verdict), ("  why", self.message)]
        if self.certificate is not None:
            rows.append(("  min pivot lower bound", f"{self.certificate.min_pivot_lower_bound:.3e}"
                         f" ({self.certificate.precision_bits} bits)"))
        if self.root is not None:
            e = self.root
            rows.append(("  validated root", f"{e.center.real:+.10g}{e.center.imag:+.10g}i "
                         f"+/- {e.radius:.1e} ({e.method})"))
        rows.append(("  proof time", f"{self.time_s * 1e3:.1f} ms"))
        return rows


def _exact_roots_data(exact, r_exact) -> dict:
    # the root validation reads its data as rationals: an irrational exact entry (a basis
    # written with pi) would be rounded there, so no validated root is claimed from it
    if not exact.rational():
        raise NotProvable("the exact model has irrational entries (pi); the root "
                          "validation takes rationals")
    out = {"A1": exact["A1"], "A2": exact["A2"], "A3": exact["A3"], "M": exact.M,
           "m0": exact.m0, "r": r_exact}
    if exact.multi:  # every further delay and window edge exact in the exact r
        out["delays"] = [(d.scale, d.offset, d.mats["A"]) for d in exact.delays]
        out["segments"] = [(sg.a[0], sg.a[1], sg.b[0], sg.b[1], sg.M, sg.m0, sg.mats["A3"])
                           for sg in exact.segments]
    return out


def characteristic_data(system, r: float, literals=None) -> Optional[dict]:
    """The exact data of Delta(s) for :func:`~krasovskii._judges.spectrum.validate.validate_roots`
    (A1, A2, A3, the basis M and m(0), the delay as the decimal it spells), or None when
    the model cannot be made exact (the model's floats are then validated)."""
    try:
        return _exact_roots_data(exact_system(system, literals), decimal_fraction(r))
    except (NotProvable, UnsupportedModelError):  # not exact: the model's floats
        return None


def instability_witness(system, r: float, exact, r_exact, *, count: int = 4):
    """A validated root with a proved positive real part, or None (and the rightmost
    validated root, for the message)."""
    from .._judges.spectrum import spectrum
    from .._judges.spectrum.validate import validate_roots
    sp = spectrum(system, r, count=count)
    cands = [z for z in sp.roots]
    if not cands or not exact.rational():
        return None, None
    encl = validate_roots(system, r, cands, exact=_exact_roots_data(exact, r_exact))
    good = [e for e in encl if e.validated]
    witness = next((e for e in good if e.real_lower > 0), None)
    rightmost = max(good, key=lambda e: e.real_upper, default=None)
    return witness, rightmost


def prove_instability(system, r: float, *, literals=None,
                      precision: int = DEFAULT_PRECISION) -> Optional[StabilityProof]:
    """"proved unstable" when a root with a proved positive real part is found, else None
    (cheap: one spectrum and a few ball evaluations; it settles the question before any
    LMI of higher degree is tried).

    Parameters
    ----------
    system : DelaySystem
    r : float
        The delay, read as the decimal it spells.
    literals : dict or ExactSystem, optional
        The exact model (a system file's literal table), else the decimals of the floats.
    precision : int
        The working precision of the balls, in bits.

    Returns
    -------
    StabilityProof or None
        Verdict "proved unstable" with the validated root (``root``) and its enclosure in
        ``message``; None when the model cannot be made exact or no root with a proved
        positive real part was found (which proves nothing either way).
    """
    t0 = time.perf_counter()
    try:
        exact = exact_system(system, literals)
    except NotProvable:
        return None
    witness, _ = instability_witness(system, r, exact, decimal_fraction(r))
    if witness is None:
        return None
    return StabilityProof(PROVED_UNSTABLE, None, witness, _unstable_message(witness),
                          time.perf_counter() - t0, precision)


def _unstable_message(w) -> str:
    return (f"a root of the exact characteristic equation lies within {w.radius:.1e} of "
            f"{w.center.real:.10g}{w.center.imag:+.10g}i, real part >= {w.real_lower:.10g} > 0")


def prove_stability(system, r: float, result, *, literals=None,
                    precision: int = DEFAULT_PRECISION) -> StabilityProof:
    """The proved verdict at delay ``r`` from a float stability analysis ``result``.

    The LMI certificate of ``result`` (when feasible) is re-checked in ball arithmetic on
    the exact model; when that does not prove stability, a validated root with a proved
    positive real part is looked for.

    Parameters
    ----------
    system : DelaySystem
    r : float
        The delay, read as the decimal it spells.
    result : AnalysisResult
        From :func:`krasovskii.analyze_stability` at ``r``, with its variables, at its
        ``degree``.
    literals : dict or ExactSystem, optional
        The exact model (a system file's literal table, or an
        :class:`~.exact.ExactSystem`), else the decimals of the floats.
    precision : int
        The working precision of the balls, in bits.

    Returns
    -------
    StabilityProof
        "proved stable" (the certificate, every block proved), "proved unstable" (the
        validated root) or "undecided" with the reasons in ``message``.
    """
    from .._lmi.analysis import stability_program
    from .._lmi.augmented import augmented_system
    from .._lmi.data import window_data
    t0 = time.perf_counter()
    reasons = []
    try:
        exact = exact_system(system, literals)
    except NotProvable as exc:
        return StabilityProof(UNDECIDED, None, None, f"the model is not exact: {exc}",
                              time.perf_counter() - t0, precision)
    r_exact = decimal_fraction(r)
    degree = int(getattr(result, "degree", 0) or 0)
    if not system.single_delay:
        return _prove_several(system, r, result, exact, r_exact, degree, precision, t0)
    cert = None
    if result.feasible:
        wd = window_data(system, r, degree=degree) if degree else window_data(system, r)
        program = stability_program(augmented_system(system, degree) if degree else system)
        cert = prove_program(program, result.variables, wd.as_dict(), ProofContext(exact),
                             r_exact, wd.T, precision=precision)
        if cert.proved:
            return StabilityProof(PROVED_STABLE, cert, None,
                                  f"LMIs (49)+(52) at r = {r:g} (degree {degree}): every block "
                                  "proved in ball arithmetic on the exact model",
                                  time.perf_counter() - t0, precision)
        reasons.append(f"LMI certificate not proved ({cert.message})")
    else:
        reasons.append(f"LMIs (49)+(52) not certified at r = {r:g} "
                       f"({result.verdict.value}, degree {degree})")
    return _unstable_or_undecided(system, r, exact, r_exact, cert, reasons, t0, precision)


def _unstable_or_undecided(system, r, exact, r_exact, cert, reasons, t0, precision):
    """"proved unstable" by a validated root in Re s > 0, else "undecided" (``reasons``)."""
    witness, rightmost = instability_witness(system, r, exact, r_exact)
    if witness is not None:
        return StabilityProof(PROVED_UNSTABLE, cert, witness, _unstable_message(witness),
                              time.perf_counter() - t0, precision)
    if rightmost is None:
        reasons.append("no validated root")
    else:
        reasons.append(f"no validated root in Re s > 0 (rightmost validated: Re s <= "
                       f"{rightmost.real_upper:.6g})")
    return StabilityProof(UNDECIDED, cert, None, "; ".join(reasons), time.perf_counter() - t0,
                          precision)


def _prove_several(system, r, result, exact, r_exact, degree, precision, t0):
    """:func:`prove_stability` for a system with further delays or kernel segments: the
    certificate of (49), (52) per segment of the history re-checked in ball arithmetic
    (:func:`~.segments.segment_certificate`), else a validated unstable root."""
    from .segments import segment_certificate
    reasons = []
    cert = None
    if result.feasible:
        cert = segment_certificate(system, r, r_exact, degree, result.variables,
                                   ProofContext(exact), precision=precision)
        if cert.proved:
            return StabilityProof(PROVED_STABLE, cert, None,
                                  f"LMIs (49)+(52) per segment of the history at r = {r:g} "
                                  f"(degree {degree}): every block proved in ball arithmetic "
                                  "on the exact model", time.perf_counter() - t0, precision)
        reasons.append(f"LMI certificate not proved ({cert.message})")
    else:
        reasons.append(f"LMIs (49)+(52) per segment not certified at r = {r:g} "
                       f"({result.verdict.value}, degree {degree})")
    return _unstable_or_undecided(system, r, exact, r_exact, cert, reasons, t0, precision)


# ----------------------------------------------------------------------------- gains
@dataclass(frozen=True)
class GainProof(ProvedAnswer, Serialised):
    """A proved dissipativity statement ("gamma is an upper bound on the L2 gain").

    Attributes
    ----------
    proved : bool
    statement : str
    certificate : Proof or None
    message : str
    time_s : float
    gamma : float or None
        The bound proved (L2 supply).
    """

    proved: bool
    statement: str
    certificate: Optional[Proof]
    message: str
    time_s: float
    gamma: Optional[float] = None
    precision_bits: int = DEFAULT_PRECISION

    _json = JsonLayout(keys={"message": "proof_message"},
                       omit=("statement", "certificate", "time_s", "gamma", "precision_bits"),
                       extra={"proof": lambda p: _proof_facts(p, statement=p.statement,
                                                              gamma=p.gamma)})


    def rows(self) -> list:
        rows = [("proof", ("proved: " if self.proved else "not proved: ") + self.statement),
                ("  why", self.message)]
        if self.certificate is not None:
            rows.append(("  min pivot lower bound", f"{self.certificate.min_pivot_lower_bound:.3e}"
                         f" ({self.certificate.precision_bits} bits)"))
        rows.append(("  proof time", f"{self.time_s * 1e3:.1f} ms"))
        return rows


def _statement(supply, gamma, robust):
    what = "robust " if robust else ""
    if supply.kind == "l2":
        return f"gamma = {gamma!r} is an upper bound on the {what}L2 gain"
    return f"the system is {what}dissipative for the supply rate {supply.describe()}"


def prove_dissipativity_solution(system, r, program, solution, supply, *, data, T,
                                 literals=None, K=None, uncertainty=None,
                                 precision: int = DEFAULT_PRECISION) -> GainProof:
    """Prove a solved dissipativity program: (33)+(49), or (67)+(59) with ``uncertainty``.

    Parameters
    ----------
    system : DelaySystem
        The system the window data come from: the analysed system, or the open loop when
        ``K`` is given (the exact model is then closed with the binary value of K, the
        gain as implemented).  Never the degree-augmented system: the added functions are
        read off the data (:func:`~.window.rigorous_window`).
    program, solution :
        The program solved last and its :class:`~krasovskii._lmi.solve.Solution`.
    supply : SupplyRate
        Its kind (a fixed gamma is read from the program's data).
    data : dict
        The per-solve data the program was solved with (window data, ``unc_H``).
    T : float array
        The change of basis of the window data (``WindowData.T``).
    literals : dict or ExactSystem, optional
        The file's literal table, or the exact model itself.
    """
    t0 = time.perf_counter()
    gamma = None
    if "gamma" in solution.values and np.all(np.isfinite(solution.values["gamma"])):
        gamma = float(solution.values["gamma"][0, 0])
    elif supply.kind == "l2" and not program.constant_data.get("gamma_var", True):
        gamma = -float(np.asarray(program.constant_data["J3"])[0, 0])
    statement = _statement(supply, gamma, uncertainty is not None)
    lit = getattr(literals, "literals", literals)
    try:
        exact = exact_system(system, literals)
        if K is not None:
            exact = exact.closed_loop(np.asarray(K, dtype=float))
        slot = exact_slot(supply, program.constant_data, lit)
        unc = exact_uncertainty(uncertainty, lit) if uncertainty is not None else None
    except NotProvable as exc:
        return GainProof(False, statement, None, f"the model is not exact: {exc}",
                         time.perf_counter() - t0, gamma, precision)
    values = {k: v for k, v in solution.values.items()
              if any(var.name == k for var in program.variables)}
    cert = prove_program(program, values, data, ProofContext(exact, slot, unc),
                         decimal_fraction(r), T, precision=precision)
    msg = ("every block proved in ball arithmetic on the exact model" if cert.proved
           else cert.message)
    return GainProof(cert.proved, statement, cert, msg, time.perf_counter() - t0, gamma,
                     precision)
