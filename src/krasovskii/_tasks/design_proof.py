"""The proof that a designed gain meets its bound: gamma proved an upper bound on the
closed loop's (robust) L2 gain, by a slack-free analysis of that very K re-checked in ball
arithmetic (:mod:`krasovskii._proofs`)."""

from __future__ import annotations

import time
from typing import Optional

import numpy as np

from .._errors import SolverFailure
from .._lmi.augmented import augmented_system
from .._lmi.data import window_data
from .._lmi.dissipative import dissipativity_program
from .._lmi.robust import robust_analysis_program, uncertainty_H_rows
from .._model.supply import SupplyRate
from .._model.system import DelaySystem
from .dissipativity import solve_certified

__all__ = ["prove_design"]


def prove_design(system: DelaySystem, r: float, K, gamma: Optional[float], *,
                 supply: Optional[SupplyRate] = None, uncertainty=None, literals=None,
                 solver=None, degree: int = 0, multipliers: str = "block"):
    """Prove that the closed loop of the open-loop ``system`` under u = K x has L2 gain at
    most ``gamma`` (for every admissible Delta with ``uncertainty``; for a supply rate
    other than an L2 gain: that it is dissipative for it).

    The certificate is the slack-free analysis (33)+(49) (or (67)+(59)) of that very K,
    the floats as implemented: first the analysis that minimises gamma (as
    :func:`~krasovskii._tasks.synthesis.synthesize` re-analyses its gains), whose bound
    gamma* <= ``gamma`` proves ``gamma`` a fortiori; otherwise the analysis at the fixed
    ``gamma``.  The certificate is then re-checked in ball arithmetic on the exact model
    (:func:`krasovskii._proofs.prove_dissipativity_solution`).

    Parameters
    ----------
    system : DelaySystem
        The open loop.
    r : float
        The delay (validated here).
    K : (p, n) array_like
        The gain.
    gamma : float or None
        The bound to prove (an L2 supply); None: nothing to prove.
    supply : SupplyRate, optional
        Default: L2 gain.
    uncertainty : Uncertainty, optional
        Prove the robust bound (67)+(59) over every admissible Delta.
    literals : dict or ExactSystem, optional
        The exact model (a system file's literals).
    solver : SolverOptions or str, optional
        The solver of the analysis (:class:`~krasovskii._tasks.options.SolverOptions`).
    degree : int
        The Legendre degree of the analysis (that of the design).
    multipliers : {"block", "single"}
        As in the robust analysis.

    Returns
    -------
    GainProof
        ``gamma`` the bound of the certificate proved (<= the ``gamma`` asked).
    """
    from .._proofs import GainProof, prove_dissipativity_solution
    from .checks import check_delay
    from .options import SolverOptions
    t0 = time.perf_counter()
    r, opts = check_delay(r), SolverOptions.parse(solver)
    K = np.asarray(K, dtype=float)
    supply = supply or SupplyRate.l2_gain()
    if not system.single_delay:  # several delays: (33) + (49) per segment of the history
        data, T, factory = _several_delays(system, r, K, degree, uncertainty)
    else:
        wd = window_data(system, r, degree=degree)
        data, T = wd.as_dict(), wd.T
        lsys = augmented_system(system, degree)
        if uncertainty is None:
            cl = lsys.closed_loop(K)
            factory = lambda sup, b: dissipativity_program(cl, sup, margin_bound=b)  # noqa: E731
        else:
            factory = lambda sup, b: robust_analysis_program(  # noqa: E731
                lsys, sup, uncertainty, K, margin_bound=b, multipliers=multipliers)
            data["unc_H"] = uncertainty_H_rows(
                factory(supply, None).constant_data["unc_blocks"], wd.T, system.n,
                added=wd.added)
    what = ("robust " if uncertainty is not None else "") + "L2 gain"
    statement = (f"gamma = {gamma!r} is an upper bound on the {what}" if supply.kind == "l2"
                 else f"the closed loop is dissipative for {supply.describe()}")
    if supply.kind == "l2" and gamma is None:
        return GainProof(False, statement, None, "no gamma to prove", 0.0, None)
    tries = []
    if supply.kind == "l2":
        tries.append(SupplyRate.l2_gain())  # gamma minimised: its bound proves gamma a fortiori
        tries.append(SupplyRate.l2_gain(gamma))
    else:
        tries.append(supply)
    why = "no certified solution of the analysis LMIs at this gamma"
    for sup in tries:
        try:
            prog, sol, _ = solve_certified(factory, sup, data, **opts.keywords)
        except SolverFailure as exc:
            why = f"the analysis solve failed: {exc}"
            continue
        if not sol.certified:
            continue
        if sup.minimizes_gamma and not float(sol.values["gamma"][0, 0]) <= gamma:
            continue  # its bound is above the gamma to prove
        got = prove_dissipativity_solution(system, r, prog, sol, sup, data=data, T=T,
                                           literals=literals, K=K, uncertainty=uncertainty)
        if got.proved:
            return GainProof(True, statement, got.certificate,
                             got.message + (f"; the certificate's bound is gamma* = {got.gamma!r}"
                                            if got.gamma is not None and got.gamma != gamma
                                            else ""),
                             time.perf_counter() - t0, got.gamma)
        why = got.message
    return GainProof(False, statement, None, why, time.perf_counter() - t0, gamma)


def _several_delays(system, r, K, degree, uncertainty):
    """(data, T, program factory) of the analysis of the closed loop under K of a system
    with several delays: its segment data (u(t - h_k) = K x(t - h_k) a state delay) and
    (33) + (49) per segment; T the :class:`~krasovskii._proofs.segments.SegmentWindows`
    the proof rebuilds the data from."""
    from .._lmi.multi_delay import multi_dissipativity_program
    from .._lmi.segments import segment_data
    from .._proofs.segments import SegmentWindows
    if uncertainty is not None:
        system.require_single_delay("the proofs of robust bounds")
    cl = system.closed_loop(K)
    sd = segment_data(cl, r, degree=int(degree))
    sig = sd.signature(with_w=True)

    def factory(sup, bound):
        return multi_dissipativity_program(cl, sup, sig, margin_bound=bound)
    return sd.as_dict(), SegmentWindows(cl, sd), factory
