"""Writing a :class:`DelaySystem` as a system file (TOML) that reads back to the same floats.

Every matrix entry is written by ``repr`` (the shortest string that reads back to the same
float64), the kernel basis by its expressions, and the text is read back with
:func:`~krasovskii._interface.files.parse_system` and compared before the file is written:
a file that would not reproduce the system is never written.
"""

from __future__ import annotations

import os

import numpy as np

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

from .._errors import SystemFileError
from .._model.delays import DelayTerm, KernelSegment, Lag
from .._model.system import DelaySystem

__all__ = ["system_toml", "write_system_file"]

_ORDER = ("A1", "A2", "B1", "B2", "C1", "C2", "D1", "D2")


def _num(x) -> str:
    x = float(x)
    if not np.isfinite(x):
        raise SystemFileError(f"cannot write the non-finite entry {x!r}")
    return repr(x)


def _matrix(M) -> str:
    rows = ["[" + ", ".join(_num(v) for v in row) + "]" for row in np.asarray(M)]
    if len(rows) == 1:
        return "[" + rows[0] + "]"
    return "[" + (",\n" + " " * 6).join(rows) + "]"


def _basis_strings(system: DelaySystem, basis_strings=None):
    if basis_strings is not None:
        return [str(s) for s in basis_strings]
    exprs = system.basis.expressions
    if exprs is None:
        raise SystemFileError("cannot write the system: its kernel basis has no expressions "
                              "(a transformed or numeric basis)")
    return [str(e) for e in exprs]  # sympy's str: + - * / ** and the whitelisted functions


def system_toml(system: DelaySystem, *, delay=None, header=(), basis_strings=None,
                l2_supply: bool = False, measurement=None) -> str:
    """The TOML text of ``system``, checked to read back to the same floats.

    Parameters
    ----------
    system : DelaySystem
        Its kernel basis must have expressions (or give ``basis_strings``).
    delay : float, optional
        Written as ``[analysis] delay``.
    header : sequence of str
        Comment lines at the top.
    basis_strings : sequence of str, optional
        The basis as written in the original file (default: the basis' expressions).
    l2_supply : bool
        Add ``[supply] type = "l2"``.
    measurement : Measurement, optional
        The measured output y of an estimator, written as ``[measurement]`` (its C1, and
        C2, C3, D2 where non-zero; C3 in the system's basis).

    Returns
    -------
    str
        The system file's text.

    Raises
    ------
    SystemFileError
        An entry is not finite, the basis has no expressions, or the text would not read
        back to the same system.

    Examples
    --------
    >>> import krasovskii as kr
    >>> print(system_toml(kr.DelaySystem(A1=[[-1.0]]), delay=0.5), end="")
    [system]
    A1 = [[-1.0]]
    A2 = [[0.0]]
    <BLANKLINE>
    [analysis]
    delay = 0.5
    """
    lines = [f"# {h}" for h in header]
    lines.append("[system]")
    for name in _ORDER:
        M = getattr(system, name)
        if M.size == 0:
            continue
        lines.append(f"{name} = {_matrix(M)}")
    paper_kernel = bool(np.any(system.A3) or (system.m and np.any(system.C3)))
    if paper_kernel and not system.segments:
        lines.append("")
        lines.append("[kernel]")
        lines += _kernel_lines(system.basis, system.A3, system.C3, system.m,
                               _basis_strings(system, basis_strings))
    for d in system.delays:
        lines += ["", "[[delay]]", f"at = {_lag(d.at)}"]
        for name in DelayTerm.MATRICES:
            M = getattr(d, name)
            if M.size and np.any(M):
                lines.append(f"{name} = {_matrix(M)}")
    if system.segments:
        # TOML has no [kernel] next to [[kernel]]: the paper's term (if any) is the first
        # segment, on ["-r", "0"] (an equivalent system; read back, it is kernel[0])
        if paper_kernel:
            lines += ["", "[[kernel]]", 'window = ["-r", "0"]']
            lines += _kernel_lines(system.basis, system.A3, system.C3, system.m,
                                   _basis_strings(system, basis_strings))
        for j, seg in enumerate(system.segments):
            lines += ["", "[[kernel]]",
                      f"window = [{_lag(seg.window[0], True)}, {_lag(seg.window[1], True)}]"]
            lines += _kernel_lines(seg.basis, seg.A3, seg.C3, system.m,
                                   _segment_basis(seg.basis, j), zero_C3=False)
    if measurement is not None:
        measurement = measurement.for_system(system)  # shapes checked, zeros filled in
        lines += ["", "[measurement]"]
        for name in ("C1", "C2", "C3", "D2"):
            M = getattr(measurement, name)
            if M.size and (name == "C1" or np.any(M)):
                lines.append(f"{name} = {_matrix(M)}")
    if l2_supply:
        lines += ["", "[supply]", 'type = "l2"']
    if delay is not None:
        lines += ["", "[analysis]", f"delay = {_num(delay)}"]
    text = "\n".join(lines) + "\n"
    _check_round_trip(text, system, measurement)
    return text


def _lag(lag, quoted_always: bool = False) -> str:
    """A delay or a window edge as written in the file: its text (quoted), or the number."""
    if lag.fixed and not quoted_always:
        return _num(lag.offset)
    text = str(lag)
    if Lag.parse(text).same_as(lag) and '"' not in text and "\\" not in text:
        return f'"{text}"'
    # a Lag made in Python without a readable text: write it from scale and offset
    text = f"{lag.scale!r}*r + {lag.offset!r}" if not lag.fixed else repr(lag.offset)
    return f'"{text}"'


def _segment_basis(basis, j):
    if basis.expressions is None:
        raise SystemFileError(f"cannot write the system: the basis of kernel[{j}] has no "
                              "expressions (a transformed or numeric basis)")
    return [str(e) for e in basis.expressions]


def _kernel_lines(basis, A3, C3, m, strings, zero_C3: bool = True):
    out = ["basis = [" + ", ".join('"' + b.replace('"', "") + '"' for b in strings) + "]",
           f"A3 = {_matrix(A3)}"]
    if m and (zero_C3 or np.any(C3)):
        out.append(f"C3 = {_matrix(C3)}")
    return out


def _same_basis(a, b) -> bool:
    return (a.M.shape == b.M.shape
            and np.allclose(a.M, b.M, rtol=1e-13, atol=1e-13)
            and np.allclose(a.m0, b.m0, rtol=1e-13, atol=1e-13))


def _check_round_trip(text, system, measurement=None):
    from .files import parse_system
    parsed = parse_system(tomllib.loads(text))
    back = parsed.system
    if measurement is not None:
        got = parsed.measurement
        for name in ("C1", "C2", "C3", "D2"):
            a = getattr(measurement, name)
            b = None if got is None else getattr(got, name)
            if b is None or a.shape != b.shape or not np.array_equal(a, b):
                raise SystemFileError(f"the written system file would not reproduce "
                                      f"measurement.{name}")
    segments = list(system.segments)
    paper = (system.A3, system.C3, system.basis)
    if segments and (np.any(system.A3) or (system.m and np.any(system.C3))):
        # written as the first [[kernel]] table: compare it there
        segments = [KernelSegment(("-r", 0), system.basis, system.A3, system.C3)] + segments
        paper = (np.zeros_like(back.A3), np.zeros_like(back.C3), back.basis)
    names = ("A1", "A2", "B1", "B2", "C1", "C2", "D1", "D2")
    for name in names:
        a, b = getattr(system, name), getattr(back, name)
        if a.shape != b.shape or not np.array_equal(a, b):
            raise SystemFileError(f"the written system file would not reproduce {name}")
    for name, a, b in (("A3", paper[0], back.A3), ("C3", paper[1], back.C3)):
        if a.shape != b.shape or not np.array_equal(a, b):
            raise SystemFileError(f"the written system file would not reproduce {name}")
    if not _same_basis(back.basis, paper[2]):
        raise SystemFileError("the written system file would not reproduce the kernel basis")
    if len(back.delays) != len(system.delays):
        raise SystemFileError("the written system file would not reproduce the delays")
    for k, (d, e) in enumerate(zip(system.delays, back.delays)):
        if not d.at.same_as(e.at):
            raise SystemFileError(f"the written system file would not reproduce delay[{k}].at")
        for name in DelayTerm.MATRICES:
            if not np.array_equal(getattr(d, name), getattr(e, name)):
                raise SystemFileError(f"the written system file would not reproduce "
                                      f"delay[{k}].{name}")
    if len(back.segments) != len(segments):
        raise SystemFileError("the written system file would not reproduce the kernels")
    for j, (s, t) in enumerate(zip(segments, back.segments)):
        if not (s.window[0].same_as(t.window[0]) and s.window[1].same_as(t.window[1])):
            raise SystemFileError(f"the written system file would not reproduce "
                                  f"kernel[{j}].window")
        for name in ("A3", "C3"):
            a = np.asarray(getattr(s, name) if getattr(s, name) is not None else 0.0)
            b = getattr(t, name)
            if name == "C3" and not system.m:
                continue
            if a.shape != b.shape or not np.array_equal(a, b):
                raise SystemFileError(f"the written system file would not reproduce "
                                      f"kernel[{j}].{name}")
        if not _same_basis(s.basis, t.basis):
            raise SystemFileError(f"the written system file would not reproduce the basis "
                                  f"of kernel[{j}]")


def write_system_file(path, system: DelaySystem, **kwargs) -> str:
    """Write a system as a system file that reads back to the same floats.

    Parameters
    ----------
    path : str or path-like
    system : DelaySystem
    **kwargs
        ``delay``, ``header``, ``basis_strings``, ``l2_supply``, ``measurement`` of
        :func:`system_toml`.

    Returns
    -------
    str
        The path written.

    Raises
    ------
    SystemFileError
        As :func:`system_toml` (checked before anything is written), or the file cannot be
        written.
    """
    text = system_toml(system, **kwargs)
    path = os.fspath(path)
    try:
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(text)
    except OSError as exc:
        raise SystemFileError(f"{path}: cannot write ({exc.strerror or exc})") from None
    return path
