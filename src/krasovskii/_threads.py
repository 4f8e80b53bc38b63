"""BLAS threads off for the many tiny matrix operations of sweeps and searches.

On small matrices (the LMIs and collocation matrices here are tens of rows) a
multi-threaded BLAS only adds synchronisation: measured on a loaded 2-core machine, a 6x6
``expm`` took 1.8 ms with OpenBLAS threads and 0.08 ms without.  The limit is applied
as a context around long loops (restored on exit; no global state is changed), using
threadpoolctl when it is installed.
"""

from __future__ import annotations

import contextlib
import threading

__all__ = ["single_threaded_blas", "mpmath_workdps", "MPMATH_LOCK", "arb_precision"]

#: mpmath keeps its working precision in one global context (``mpmath.mp``): two threads
#: that change it at once corrupt each other's digits.  Every extended-precision block of
#: the library holds this lock (re-entrant: such blocks nest).
MPMATH_LOCK = threading.RLock()


@contextlib.contextmanager
def mpmath_workdps(dps: int):
    """``mpmath.workdps(dps)`` holding :data:`MPMATH_LOCK` (thread-safe precision)."""
    import mpmath
    with MPMATH_LOCK, mpmath.workdps(dps):
        yield


@contextlib.contextmanager
def single_threaded_blas():
    """Limit BLAS/OpenMP pools to one thread inside the block (no-op without threadpoolctl)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover
        yield
        return
    with threadpool_limits(limits=1):
        yield


def with_single_threaded_blas(fn):
    """Decorator: run ``fn`` inside :func:`single_threaded_blas`."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with single_threaded_blas():
            return fn(*args, **kwargs)
    return wrapper


#: python-flint keeps its working precision in one process-wide context (``flint.ctx``):
#: every ball computation (proofs, root validation) holds this lock while it runs at its
#: own precision, so threads never see each other's setting (the serial answer).
_ARB_LOCK = threading.RLock()


@contextlib.contextmanager
def arb_precision(bits: int):
    """Run the block with python-flint's working precision set to ``bits`` (restored on
    exit), holding the lock that serialises every ball computation of the package."""
    import flint
    with _ARB_LOCK:
        old = flint.ctx.prec
        flint.ctx.prec = int(bits)
        try:
            yield
        finally:
            flint.ctx.prec = old
