"""Which solvers can do the job: a solver name is checked before any work starts.

Every program here is a semidefinite program: its matrix inequalities need the cone of
positive semidefinite matrices (PSD), besides the nonnegative orthant.  A solver that
has no PSD cone (OSQP, SCIPY, HIGHS, ECOS, ...) cannot answer, so it is refused up front,
with the names of the installed solvers that can; a sweep never answers "none found"
without a single solve.

Which solver supports which cone is read from cvxpy's solver classes
(:mod:`cvxpy.reductions.solvers.defines`: the ``SUPPORTED_CONSTRAINTS`` of each conic
solver, where the PSD cone is ``PSD`` or its vectorised form ``SvecPSD``); CLARABEL is
also available without cvxpy through the direct engine.
"""

from __future__ import annotations

import functools
import threading

from ..._errors import ValidationError

__all__ = ["check_solver", "sdp_solvers", "solver_accuracy", "DEFAULT_SOLVER",
           "REQUIRED_CONE"]

DEFAULT_SOLVER = "CLARABEL"
#: the cone every LMI program needs (besides the nonnegative orthant)
REQUIRED_CONE = "PSD"
_PSD_NAMES = ("PSD", "SvecPSD")
_LOCK = threading.Lock()


@functools.lru_cache(maxsize=1)
def _catalogue():
    """(installed, {conic solver: its cones}, {other solver: what it solves}) from cvxpy's
    solver tables."""
    try:
        from cvxpy.reductions.solvers import defines
    except Exception:  # pragma: no cover - cvxpy missing or broken: the direct engine only
        return ("CLARABEL",) if _clarabel_importable() else (), {"CLARABEL": ("PSD",)}, {}
    cones = {}
    for name, inst in defines.SOLVER_MAP_CONIC.items():
        cones[name] = tuple(c.__name__ for c in getattr(inst, "SUPPORTED_CONSTRAINTS", ()))
    other = {n: "quadratic programs" for n in getattr(defines, "SOLVER_MAP_QP", {})
             if n not in cones}
    other.update({n: "nonlinear programs" for n in getattr(defines, "SOLVER_MAP_NLP", {})
                  if n not in cones and n not in other})
    installed = tuple(defines.installed_solvers())
    if "CLARABEL" not in installed and _clarabel_importable():
        installed = installed + ("CLARABEL",)
    return installed, cones, other


def _clarabel_importable() -> bool:
    import importlib.util
    try:
        return importlib.util.find_spec("clarabel") is not None
    except (ImportError, ValueError):  # pragma: no cover
        return False


def _has_psd(cones) -> bool:
    return any(c in _PSD_NAMES for c in cones or ())


def sdp_solvers() -> tuple:
    """The installed solvers that can solve semidefinite programs (have the PSD cone)."""
    with _LOCK:
        installed, cones, _ = _catalogue()
    return tuple(sorted(n for n in installed if _has_psd(cones.get(n))))


def check_solver(solver, field: str = "solver") -> str:
    """The upper-case name of ``solver`` if it is installed and can solve an SDP.

    Parameters
    ----------
    solver : str or None
        A solver name (case-insensitive); None means :data:`DEFAULT_SOLVER`.
    field : str
        The field named in messages.

    Returns
    -------
    str

    Raises
    ------
    ValidationError
        One line: a non-string name; a solver without the PSD cone (naming the cone the
        programs need and the installed solvers that have it); a solver that is not
        installed or unknown (listing the installed SDP solvers).
    """
    if solver is None:
        return DEFAULT_SOLVER
    if not isinstance(solver, str):
        raise ValidationError(
            f"{field}: expected a solver name such as 'CLARABEL' or 'SCS', got {solver!r}")
    name = solver.strip().upper()
    if name == DEFAULT_SOLVER and _clarabel_importable():
        return name  # the direct engine's solver: no need for cvxpy's tables (~1 s import)
    with _LOCK:
        installed, cones, other = _catalogue()
    have = ", ".join(sdp_solvers()) or "none"
    if not name:
        raise ValidationError(
            f"{field}: expected a solver name such as 'CLARABEL' or 'SCS', got {solver!r}")
    if name in cones and not _has_psd(cones[name]):
        kinds = ", ".join(cones[name]) or "none"
        raise ValidationError(
            f"{field}: {name} cannot solve these LMIs: they need the {REQUIRED_CONE} cone "
            f"(semidefinite programs) and {name} supports only the cones {kinds}; "
            f"installed solvers with the {REQUIRED_CONE} cone: {have}")
    if name in other:
        raise ValidationError(
            f"{field}: {name} cannot solve these LMIs: they need the {REQUIRED_CONE} cone "
            f"(semidefinite programs) and {name} solves {other[name]} only; installed "
            f"solvers with the {REQUIRED_CONE} cone: {have}")
    if name not in installed:
        what = "not installed" if name in cones else "not installed (cvxpy knows no such solver)"
        raise ValidationError(
            f"{field} {name!r}: {what}; installed solvers with the {REQUIRED_CONE} cone "
            f"(semidefinite programs): {have}")
    return name


#: first-order solvers: (their accuracy options, the value cvxpy uses when none is given).
#: Their answer is accurate to about that tolerance relative to the data, far from the
#: ~1e-10 of an interior-point method; PAPER-NOTES: SCS at its defaults calls strict LMIs
#: "feasible" where they are not (t* ~ 2e-7 at a clearly unstable delay of a 4-state
#: system whose Clarabel t* is -1e-9).
FIRST_ORDER = {"SCS": (("eps_abs", "eps_rel", "eps"), 1e-5)}


def solver_accuracy(solver: str, options=None) -> float:
    """The relative accuracy of ``solver``'s answer with ``options``: for a first-order
    method (SCS) the largest of its stopping tolerances (cvxpy's default 1e-5 when none is
    given), 0 for interior-point solvers (whose accuracy, ~1e-10 relative, is below the
    callers' margin tolerances).  Used by
    :meth:`~krasovskii._lmi.solve.solution.Solution.margin_threshold`."""
    spec = FIRST_ORDER.get(str(solver).upper())
    if spec is None:
        return 0.0
    keys, default = spec
    given = [float(v) for k, v in (options or {}).items() if k in keys
             and isinstance(v, (int, float))]
    return max(given) if given else default
