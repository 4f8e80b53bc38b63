"""The size of an LMI program, estimated before anything large is allocated.

The direct engine evaluates every block builder on the stacked unit vectors of the
decision variables: a block of order k costs (N + 1) k^2 floats for N decision variables,
and the unit vectors themselves (N + 1) sum(rows x cols) floats; the conic matrix A is
built dense (rows x N).  Measured with :mod:`tracemalloc` on the stability program (49) +
(52) of random systems with rho = 3, n = 8 and n = 10 (600 and 930 decision variables),
the peak was 8 (N + 1) (sum rows x cols + 3.4 sum k^2) bytes within 1 %; the estimate
below uses 4 in place of 3.4, and adds 32 bytes per entry of the conic matrix (rows x N)
for the solver's copies and factorisation, which :mod:`tracemalloc` does not see.
Checked against the resident memory of a whole run: a 40 x 40 system without kernel
(rho = 1, 4,880 decision variables, blocks up to order 120), run with ``--force``, peaked
at 6.3 GB of RSS (7 min; ~0.3 GB of it the interpreter), estimate 6.0e9 bytes.  With
rho = 3 (14,520 decision variables, a block of order 200) the estimate is 5.1e10 bytes:
refused by the limit ``sdp_memory`` in a line, and beyond the machine's memory refused
even with ``--force``, instead of being killed at 24 GB.

The cvxpy engine's compilation is of the same order (its coefficient tensors have a
column per decision variable and a row per entry of every block), so the same estimate is
checked for both engines.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ... import _limits as limits
from ..blocks import NUMPY
from ..program import LMIProgram

__all__ = ["SDPSize", "sdp_size", "check_sdp_size"]

#: floats per entry of a block in the batch evaluation (temporaries included), measured
_BLOCK_FACTOR = 4.0
#: bytes per entry of the (dense) conic matrix A, rows x N: our dense copy (8), the
#: solver's sparse copy with its indices (16) and its KKT factorisation (~8)
_SOLVER_BYTES = 32.0


@dataclass(frozen=True)
class SDPSize:
    """The estimated size of one LMI program.

    Attributes
    ----------
    variables : int
        Scalar decision variables N (the paper's NDV).
    block_orders : tuple of int
        The order k of every matrix inequality.
    rows : int
        Conic rows, sum of k (k + 1) / 2.
    memory_bytes : float
        Estimated peak memory of building the program's conic data.
    """

    variables: int
    block_orders: tuple
    rows: int
    memory_bytes: float


def _block_orders(program: LMIProgram, data: dict) -> tuple:
    """The order of every block, from a float64 evaluation at zero variables (cheap:
    one k x k matrix per block)."""
    zeros = {v.name: np.zeros(v.shape) for v in program.variables}
    dd = {**program.constant_data, **data}
    out = []
    for blk in program.blocks:
        B = np.asarray(blk.builder(zeros, dd, NUMPY), dtype=float)
        out.append(int(B.shape[0]) if B.ndim else 1)
    return tuple(out)


def sdp_size(program: LMIProgram, data: dict) -> SDPSize:
    """Estimate the size of ``program`` for the per-solve ``data`` (see the module)."""
    N = program.decision_variables
    orders = _block_orders(program, data)
    rows = sum(k * (k + 1) // 2 for k in orders)
    entries = sum(int(np.prod(v.shape)) for v in program.variables)
    mem = 8.0 * (N + 1) * (entries + _BLOCK_FACTOR * sum(k * k for k in orders)) \
        + _SOLVER_BYTES * rows * (N + 1)
    return SDPSize(variables=N, block_orders=orders, rows=rows, memory_bytes=mem)


def _describe(program: LMIProgram) -> str:
    eq = f" {program.equations}" if program.equations else ""
    return f"the {program.name} LMIs{eq}"


def check_variables(program: LMIProgram) -> None:
    """Raise :class:`~krasovskii._limits.LimitError` if the program has more decision
    variables than the limit ``sdp_variables`` (needs no data)."""
    limits.check("sdp_variables", program.decision_variables,
                 f"{_describe(program)}: decision variables")


def check_sdp_size(program: LMIProgram, data: dict) -> SDPSize:
    """Check the limits ``sdp_variables`` and ``sdp_memory`` before building the program.

    Returns
    -------
    SDPSize

    Raises
    ------
    LimitError
        One line naming the program, its size and the limit (both limits are soft:
        ``--force`` / :func:`krasovskii._limits.lifted` lifts them); and, lifted or not,
        when the estimate exceeds the machine's physical memory.
    """
    check_variables(program)
    size = sdp_size(program, data)
    field = (f"{_describe(program)} ({size.variables} decision variables, largest block of "
             f"order {max(size.block_orders, default=0)}): estimated memory")
    limits.check("sdp_memory", size.memory_bytes, field, shown=f"{size.memory_bytes:.3g}")
    ram = _physical_memory()
    if ram and size.memory_bytes > ram:  # cannot finish here, --force or not
        raise limits.LimitError(
            f"{field}: {size.memory_bytes:.3g} bytes exceeds this machine's memory "
            f"({ram:.3g} bytes); no flag lifts that", limit=limits.LIMITS["sdp_memory"],
            observed=size.memory_bytes)
    return size


def _physical_memory() -> float:
    """Total physical memory in bytes (0 when unknown)."""
    import os
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):  # pragma: no cover - not POSIX
        return 0.0
