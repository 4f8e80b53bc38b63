"""One piece of an interval proof: its certificate accepted, its proof recorded (shared by
the proofs for one delay, :mod:`.interval`, and for segments, :mod:`.segment_interval`)."""

from __future__ import annotations

__all__ = ["piece_certificate", "record_piece_proof"]


def piece_certificate(solver, data, state, rel_tol: float):
    """The certificate of one piece: ``solver.solve(data)`` when it is certified in
    float64 with t* above ``rel_tol`` of the data and the solver solved it; else None
    (a crash is a failed piece, never a proof; the reason goes to ``state``).  Counts the
    solve in ``state["solves"]``."""
    from .._lmi.solve import SolverStatus
    try:
        sol = solver.solve(data)
    except Exception:  # noqa: BLE001 - a solver crash is a failed piece, never a proof
        sol = None
    state["solves"] += 1
    if not (sol is not None and sol.certified
            and sol.margin > sol.margin_threshold(rel_tol)
            and sol.status in (SolverStatus.SOLVED, SolverStatus.INACCURATE)):
        state["reasons"].add("LMIs not certified near the ends")
        return None
    return sol


def record_piece_proof(state, pr) -> bool:
    """Fold one piece's proof ``pr`` into ``state`` (smallest pivot, precision, or the
    reason it failed); whether it proved the piece."""
    if pr.proved:
        state["low"] = min(state["low"], pr.min_pivot_lower_bound)
        state["bits"] = max(state["bits"], pr.precision_bits)
    else:
        state["reasons"].add("certificates not proved on wider pieces")
    return pr.proved
