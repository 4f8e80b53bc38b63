"""How results are shown to a person: matrices as text that can be pasted back, progress.

* :func:`format_matrix` writes a gain ``K`` as ``[[1.7839, -6.3792]]`` -- a JSON array that
  ``--gain`` accepts as is (never a numpy repr such as ``[[ 1.78 -6.3571]]``);
* :func:`progress_bar` is a tqdm bar on stderr, shown only on a terminal and only once a job
  has run for about a second (tqdm's ``delay``); off entirely when ``enabled`` is false
  (``--json``, ``--no-progress``).  Without tqdm it is a silent stand-in.
"""

from __future__ import annotations

import math
import sys

__all__ = ["format_matrix", "format_number", "progress_bar"]

#: seconds a job runs before its bar appears (short jobs stay silent)
PROGRESS_DELAY_S = 1.0


def one_line(exc: BaseException) -> str:
    """An exception's message on one line (its type name when it has none)."""
    return " ".join(str(exc).split()) or type(exc).__name__


def format_number(x, digits: int = 6) -> str:
    """``x`` with ``digits`` significant digits, as JSON would read it (``inf``/``nan`` kept)."""
    x = float(x)
    if not math.isfinite(x):
        return str(x)
    s = f"{x:.{int(digits)}g}"
    return "0" if s == "-0" else s


def format_matrix(M, digits: int = 6) -> str:
    """A matrix (or vector) as a JSON-style nested list, e.g. ``[[1.7839, -6.3792]]``.

    Parameters
    ----------
    M : array_like
        A number, a vector or a matrix.
    digits : int
        Significant digits of each entry.
    """
    import numpy as np

    a = np.asarray(M, dtype=float)

    def rec(v):
        if v.ndim == 0:
            return format_number(v, digits)
        return "[" + ", ".join(rec(x) for x in v) + "]"

    return rec(a)


class _Silent:
    """What :func:`progress_bar` returns when no bar is shown: every method does nothing."""

    n = 0

    def update(self, k=1):
        self.n += k

    def set_description_str(self, *a, **k):
        pass

    def set_postfix_str(self, *a, **k):
        pass

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def progress_bar(total=None, desc: str = "", *, enabled: bool = True, unit: str = "it"):
    """A progress bar on stderr for a job that may take more than about a second.

    Shown only when ``enabled``, stderr is a terminal and tqdm is installed; it appears after
    :data:`PROGRESS_DELAY_S` seconds and is removed when closed.

    Parameters
    ----------
    total : int, optional
        The number of steps, when known.
    desc : str
        What is being done (e.g. ``"sweep: bisection"``).
    enabled : bool
        False for ``--json`` / ``--no-progress``.
    """
    if not enabled or not getattr(sys.stderr, "isatty", lambda: False)():
        return _Silent()
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return _Silent()
    return tqdm(total=total, desc=desc, file=sys.stderr, leave=False, delay=PROGRESS_DELAY_S,
                unit=unit, dynamic_ncols=True)
