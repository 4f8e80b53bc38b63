"""The documented limits on input and work: one table, checked before any work starts.

Every limit has a name, a value, a sentence saying what it bounds and whether it is
*hard* (beyond it the numerics are meaningless in float64, or the work cannot finish) or
*soft* (beyond it the work is legitimate but large: memory or hours).  A soft limit is
lifted by ``--force`` on the command line and by :func:`lifted` in Python::

    from krasovskii import limits
    with limits.lifted():
        stability_intervals(judge, 0.01, 5000.0)      # more grid points than the default

A limit that fires raises :class:`LimitError` (a :class:`ValidationError`, so a
``ValueError``) whose one-line message names the field, the value and the limit, and for
a soft limit the flag that lifts it::

    --grid: 1e+12 grid points exceed the limit 100000 (coarse grid points of a sweep); pass --force to lift it

Limits on an expression raise :class:`ExpressionLimitError` and limits on a kernel basis
:class:`KernelLimitError`: both are LimitErrors and also the ExpressionError / KernelError
that callers of the model layer already catch.

The table is printed by ``python -c "from krasovskii import limits; print(limits.describe())"``
and listed in the README.  :func:`lifted` uses a :mod:`contextvars` variable, so it is
local to the thread (and task) that sets it: a Dask worker thread never sees another
thread's override.
"""

from __future__ import annotations

import contextlib
import contextvars
from dataclasses import dataclass

from ._errors import ExpressionError, KernelError, ValidationError

__all__ = ["Limit", "LimitError", "ExpressionLimitError", "KernelLimitError", "LIMITS",
           "check", "check_at_least", "lifted", "is_lifted", "describe", "value"]


class LimitError(ValidationError):
    """A documented limit was exceeded (the message names field, value, limit, remedy)."""

    def __init__(self, message: str, *, limit: "Limit" = None, observed=None):
        super().__init__(message)
        self.limit = limit
        self.observed = observed


class ExpressionLimitError(LimitError, ExpressionError):
    """An expression exceeds a limit (length, depth, function nesting): both kinds."""


class KernelLimitError(LimitError, KernelError):
    """A kernel basis exceeds a limit (size, growth over the window): both kinds."""


@dataclass(frozen=True)
class Limit:
    """One documented limit.

    Attributes
    ----------
    name : str
        Key in :data:`LIMITS`.
    value : float
        The bound (inclusive).
    what : str
        What it bounds, in a few words (used in messages).
    soft : bool
        Soft limits are lifted by ``--force`` / :func:`lifted`; hard ones never.
    unit : str
        Appended to the value in messages (e.g. ``" bytes"``).
    """

    name: str
    value: float
    what: str
    soft: bool
    unit: str = ""


_TABLE = [
    # ---- the model (checked when a system or a file is read)
    Limit("state_dimension", 30, "the state dimension n", soft=True),
    Limit("entry_magnitude", 1e8,
          "the magnitude of a model entry: A1..D2, A1 + B1 K, the basis M and m(0), kernel "
          "coefficients and rates, uncertainty matrices, supply J matrices and sector bounds",
          soft=True),
    Limit("basis_size", 40, "kernel basis functions rho (given or derived)", soft=True),
    Limit("kernel_growth", 1e12,
          "the growth max ||m(tau)|| / ||m(0)|| of the kernel basis over [-r, 0] (33 points), "
          "checked when window data for r are formed", soft=False),
    Limit("expression_length", 4000, "the length of one expression", soft=False,
          unit=" characters"),
    Limit("expression_depth", 40,
          "nesting depth of one expression (brackets, signs, operators; a chain a + b - c "
          "or a * b / c counts once)", soft=False),
    Limit("function_nesting", 8, "functions nested inside functions (sin(cos(...)) is 2)",
          soft=False),
    Limit("file_nesting", 8,
          "nesting depth of arrays and tables in a system file, read off the text before "
          "the TOML parser ([[uncertainty]] is 2; dotted tables a.b.c count each level)",
          soft=False),
    Limit("file_size", 1_000_000, "size of a system file", soft=False, unit=" bytes"),
    # ---- the delay and the grids
    Limit("delay", 1e4, "the delay r", soft=False),
    Limit("grid_points", 100_000, "coarse grid points of a sweep", soft=True),
    Limit("chart_points", 1_000_000, "grid points of a stability chart (delays x values)",
          soft=True),
    Limit("montecarlo_samples", 100_000, "samples of a Monte Carlo robustness study",
          soft=True),
    Limit("bisection_tol", 1e-13, "--tol relative to the sweep interval (|B| + |A|)",
          soft=False),
    Limit("root_count", 200, "characteristic roots asked for (--count)", soft=False),
    Limit("collocation_size", 4000, "the collocation matrix order n (N + 1)", soft=True),
    Limit("collocation_memory", 4e9,
          "estimated memory of one collocation eigenvalue problem, 24 (n (N + 1))^2",
          soft=False, unit=" bytes"),
    Limit("quadrature_size", 200_000,
          "quadrature nodes of one kernel integral on [-r, 0] (about 2 r max|eig M| + N)",
          soft=True),
    Limit("frequency_points", 2_000_000, "frequencies evaluated by one L2-gain search",
          soft=True),
    Limit("simulation_horizon", 1e5, "the simulated time T (--until)", soft=True),
    Limit("simulation_delays", 2e4, "delay intervals simulated, T / r", soft=True),
    Limit("simulation_steps", 1e6,
          "least explicit solver steps of one simulation, ||A_aug|| T / 6 (stiff data)",
          soft=True),
    # ---- the SDP
    Limit("lmi_degree", 20, "the Legendre degree of the LMI functional (--degree, --max-degree)",
          soft=True),
    Limit("sdp_variables", 20_000, "decision variables of one LMI program", soft=True),
    Limit("sdp_memory", 4e9, "estimated memory of one LMI program", soft=True,
          unit=" bytes"),
    Limit("scs_solve_time", 5, "time one SCS solve may take: SCS stops there and the float64 "
          "re-check of its answer decides (not a failure)", soft=True, unit=" s"),
]

#: every limit by name
LIMITS = {lim.name: lim for lim in _TABLE}

_LIFTED: contextvars.ContextVar[bool] = contextvars.ContextVar("krasovskii_limits_lifted",
                                                              default=False)


@contextlib.contextmanager
def lifted():
    """Lift every *soft* limit inside the ``with`` block (this thread / context only)."""
    token = _LIFTED.set(True)
    try:
        yield
    finally:
        _LIFTED.reset(token)


def is_lifted() -> bool:
    """True inside :func:`lifted`."""
    return _LIFTED.get()


def value(name: str) -> float:
    """The bound of the limit ``name``."""
    return LIMITS[name].value


def _fmt(x) -> str:
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e15:
        x = int(x)
    if isinstance(x, int):
        return f"{x}" if abs(x) < 1e7 else f"{x:.3g}"
    return f"{x:.4g}"


def _fail(name, field, observed, relation, how_many=None, error=None):
    lim = LIMITS[name]
    shown = _fmt(observed) if how_many is None else how_many
    msg = (f"{field}: {shown}{lim.unit} {relation} the limit {_fmt(lim.value)}{lim.unit} "
           f"({lim.what})")
    if lim.soft:
        msg += "; pass --force (Python: krasovskii._limits.lifted()) to lift it"
    raise (error or LimitError)(msg, limit=lim, observed=observed)


def check(name: str, observed, field: str, *, shown: str = None, error: type = None) -> None:
    """Raise :class:`LimitError` if ``observed`` exceeds the limit ``name``.

    Parameters
    ----------
    name : str
        A key of :data:`LIMITS`.
    observed : float
        The value to check (NaN counts as exceeding).
    field : str
        The field or flag named in the message (``"--grid"``, ``"A1[0][1]"``).
    shown : str, optional
        How to show the value in the message (default: the number).
    error : type, optional
        A subclass of :class:`LimitError` to raise (e.g. :class:`ExpressionLimitError`,
        which callers catching :class:`~krasovskii._errors.ExpressionError` also see).
    """
    lim = LIMITS[name]
    if lim.soft and is_lifted():
        return
    if not (observed <= lim.value):  # also catches NaN
        _fail(name, field, observed, "exceeds", shown, error)


def check_at_least(name: str, observed, field: str, *, shown: str = None) -> None:
    """Raise :class:`LimitError` if ``observed`` is *below* the limit ``name``
    (for lower bounds such as the relative bisection tolerance)."""
    lim = LIMITS[name]
    if lim.soft and is_lifted():
        return
    if not (observed >= lim.value):
        _fail(name, field, observed, "is below", shown)


def describe() -> str:
    """The table of limits as Markdown (the README's list is this table)."""
    rows = ["| limit | value | bounds | lifted by --force |", "|---|---|---|---|"]
    for lim in _TABLE:
        what = lim.what.replace("|", "\\|")
        rows.append(f"| `{lim.name}` | {_fmt(lim.value)}{lim.unit} | {what} | "
                    f"{'yes' if lim.soft else 'no'} |")
    return "\n".join(rows)
