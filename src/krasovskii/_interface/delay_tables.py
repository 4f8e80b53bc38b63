"""The ``[[delay]]`` and ``[[kernel]]`` tables of a system file (issue 17).

::

    [[delay]]                 # any number of further discrete delays
    at = "r/2"                # a number or an affine expression of r
    A  = [[...]]              # x(t - at) in x'     (each matrix optional, zero when absent)
    C  = [[...]]              # x(t - at) in z
    B1 = [[...]]              # u(t - at) in x'     (an input delay)
    B2 = [[...]]              # w(t - at) in x'
    D1 = [[...]]              # u(t - at) in z

    [[kernel]]                # a distributed term on its own window of the history
    window = ["-r", "-r/2"]   # a < b <= 0, numbers or affine expressions of r
    basis  = [...]            # functions of tau itself on the window (not shifted)
    A3 = [[...]]              # n x n rho; C3 likewise (optional)
    # or the kernels themselves: A3_tau = [[...]], C3_tau = [[...]] (Remark 11)

How the kernel tables map onto the model (:class:`~krasovskii.DelaySystem`):

* today's single ``[kernel]`` table is the paper's term on [-r, 0] (``A3``, ``C3``,
  ``basis``), as before;
* a ``[[kernel]]`` array holding **one** table whose window is [-r, 0] (written so, or
  without ``window``) is that same paper's term: the file is the paper's model;
* otherwise every ``[[kernel]]`` table is a segment, ``kernel[j]`` in file order (the
  model's ``segments[j]``, so that the messages at analysis time name the file's table).

Windows and delays that are fixed numbers are checked here (a delay > 0; a < b <= 0;
fixed windows that overlap); those that move with r are checked where r is known, by
:meth:`DelaySystem.discrete_terms` and :meth:`DelaySystem.distributed_terms`, with a
one-line :class:`~krasovskii.ValidationError` naming ``delay[k].at`` or
``kernel[j].window``.  Used by :mod:`.files`; written back by :mod:`.system_writer`.
"""

from __future__ import annotations

import re

from .._errors import KrasovskiiError, SystemFileError, ValidationError
from .._limits import LimitError
from .._model.basis import KernelBasis
from .._model.delays import DelayTerm, KernelSegment, Lag
from .._validate import short_repr

__all__ = ["DELAY_KEYS", "KERNEL_KEYS", "kernel_tables", "read_delays", "read_segments",
           "paper_window"]

DELAY_KEYS = ("at",) + DelayTerm.MATRICES
KERNEL_KEYS = ("window", "basis", "A3", "C3", "A3_tau", "C3_tau")
_FIELD_LEAD = re.compile(r"^(basis|A3_tau|C3_tau|A3|C3)[\[:. ]")


def _names(keys) -> str:
    keys = sorted(map(str, keys))
    shown = ", ".join(short_repr(k, 40) for k in keys[:5])
    return f"[{shown}{', ...' if len(keys) > 5 else ''}]"


def _prefixed(exc: KrasovskiiError, field: str) -> KrasovskiiError:
    """The same error, its message led by ``field`` (``kernel[1].A3_tau[0][0]: ...`` when
    the message starts with a field of the table, else ``kernel[1]: ...``)."""
    msg = str(exc)
    if _FIELD_LEAD.match(msg):
        msg = f"{field}.{msg}"
    else:
        msg = f"{field}: {msg}"
    if isinstance(exc, LimitError):
        return type(exc)(msg, limit=exc.limit, observed=exc.observed)
    try:
        return type(exc)(msg)
    except TypeError:  # pragma: no cover - a subclass with another signature
        return ValidationError(msg)


def _window(table, field):
    """The window of a ``[[kernel]]`` table as two Lags (default [-r, 0])."""
    w = table.get("window", ["-r", 0])
    if isinstance(w, (str, bytes)) or not isinstance(w, (list, tuple)) or len(w) != 2:
        raise ValidationError(f"{field}: expected two edges [a, b] such as [\"-r\", \"-r/2\"], "
                              f"got {short_repr(w)}")
    a, b = Lag.parse(w[0], field), Lag.parse(w[1], field)
    return a, b


def paper_window(a: Lag, b: Lag) -> bool:
    """True when [a, b] is the paper's window [-r, 0]."""
    return a.scale == -1.0 and a.offset == 0.0 and b.scale == 0.0 and b.offset == 0.0


def kernel_tables(value):
    """``(paper, segments)`` of the document's ``kernel`` key: the table of the paper's term
    (or None) with its label for messages, and the list of segment tables."""
    if value is None:
        return None, []
    if isinstance(value, dict):
        return (value, "[kernel]"), []
    if not isinstance(value, list):
        raise SystemFileError("[kernel]: expected a table ([kernel]) or tables ([[kernel]])")
    for j, t in enumerate(value):
        if not isinstance(t, dict):
            raise SystemFileError(f"kernel[{j}]: expected a table ([[kernel]]), got "
                                  f"{short_repr(t)}")
        bad = set(t) - set(KERNEL_KEYS)
        if bad:
            raise SystemFileError(f"kernel[{j}]: unknown field(s) {_names(bad)}; expected "
                                  f"some of {list(KERNEL_KEYS)}")
    if len(value) == 1 and paper_window(*_window(value[0], "kernel[0].window")):
        table = {k: v for k, v in value[0].items() if k != "window"}
        return (table, "kernel[0]"), []
    return None, list(value)


def read_delays(value, n: int):
    """The ``[[delay]]`` tables as :class:`DelayTerm` s (matrices as written; shapes are
    checked by :class:`DelaySystem`, naming ``delay[k].A`` etc.)."""
    if value is None:
        return ()
    if isinstance(value, dict):
        value = [value]  # a single [delay] table reads like one [[delay]]
    if not isinstance(value, list):
        raise SystemFileError("[[delay]]: expected tables ([[delay]] with at = ...)")
    out = []
    for k, t in enumerate(value):
        field = f"delay[{k}]"
        if not isinstance(t, dict):
            raise SystemFileError(f"{field}: expected a table ([[delay]]), got {short_repr(t)}")
        bad = set(t) - set(DELAY_KEYS)
        if bad:
            hint = " (a kernel belongs to [[kernel]])" if bad & {"A3", "C3", "basis"} else ""
            raise SystemFileError(f"{field}: unknown field(s) {_names(bad)}; expected some "
                                  f"of {list(DELAY_KEYS)}{hint}")
        if "at" not in t:
            raise SystemFileError(f"{field}: missing required field at (the delay: a number "
                                  "or an affine expression of r such as \"r/2\")")
        at = Lag.parse(t["at"], f"{field}.at")
        if at.scale <= 0 and at.offset <= 0:
            raise ValidationError(f"{field}.at: {at} is not a delay > 0"
                                  + ("" if at.fixed else " for any r > 0"))
        out.append(DelayTerm(at=at, **{k2: t[k2] for k2 in DelayTerm.MATRICES if k2 in t}))
    return tuple(out)


def read_segments(tables, *, n: int, m, m_from):
    """The segment tables as :class:`KernelSegment` s, the fixed windows checked."""
    from .._model.kernels import kernel_coefficients  # sympy only for kernels as expressions

    out, spans = [], []
    for j, t in enumerate(tables):
        field = f"kernel[{j}]"
        a, b = _window(t, f"{field}.window")
        if a.fixed and b.fixed and not a.offset < b.offset:
            raise ValidationError(f"{field}.window: [{a}, {b}] is empty; expected a < b <= 0")
        if (a.scale - b.scale) >= 0 and (a.offset - b.offset) >= 0:
            raise ValidationError(f"{field}.window: [{a}, {b}] is empty for every r > 0; "
                                  "expected a < b <= 0")
        if (b.scale >= 0 and b.offset > 0) or (b.scale > 0 and b.offset >= 0):
            raise ValidationError(f"{field}.window: the edge {b} reaches beyond 0 (the "
                                  "present) for r > 0")
        if not any(k in t for k in ("A3", "C3", "A3_tau", "C3_tau")):
            raise SystemFileError(f"{field}: expected A3/C3 with a basis, or the kernels "
                                  "A3_tau/C3_tau")
        try:
            if "A3_tau" in t or "C3_tau" in t:
                if "A3" in t or "C3" in t:
                    raise SystemFileError("give either A3/C3 coefficients (with a basis) or "
                                          "the kernels A3_tau/C3_tau, not both")
                basis = KernelBasis.from_expressions(t["basis"]) if "basis" in t else None
                basis, A3, C3 = kernel_coefficients(A3_tau=t.get("A3_tau"),
                                                    C3_tau=t.get("C3_tau"), n=n, m=m,
                                                    m_from=m_from, basis=basis)
            else:
                if "basis" not in t:
                    raise SystemFileError("A3/C3 given without a basis")
                basis = KernelBasis.from_expressions(t["basis"])
                A3, C3 = t.get("A3"), t.get("C3")
        except KrasovskiiError as exc:
            raise _prefixed(exc, field) from None
        out.append(KernelSegment(window=(a, b), basis=basis, A3=A3, C3=C3))
        if a.fixed and b.fixed:
            for j0, (a0, b0) in spans:
                if max(a0, a.offset) < min(b0, b.offset):
                    raise ValidationError(f"{field}.window: [{a}, {b}] overlaps the window "
                                          f"of kernel[{j0}] [{a0:g}, {b0:g}]")
            spans.append((j, (a.offset, b.offset)))
    return tuple(out)
