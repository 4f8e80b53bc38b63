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
                l2_supply: bool = False) -> str:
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
    if np.any(system.A3) or (system.m and np.any(system.C3)):
        lines.append("")
        lines.append("[kernel]")
        basis = _basis_strings(system, basis_strings)
        lines.append("basis = [" + ", ".join('"' + b.replace('"', "") + '"' for b in basis) + "]")
        lines.append(f"A3 = {_matrix(system.A3)}")
        if system.m:
            lines.append(f"C3 = {_matrix(system.C3)}")
    if l2_supply:
        lines += ["", "[supply]", 'type = "l2"']
    if delay is not None:
        lines += ["", "[analysis]", f"delay = {_num(delay)}"]
    text = "\n".join(lines) + "\n"
    _check_round_trip(text, system)
    return text


def _check_round_trip(text, system):
    from .files import parse_system
    back = parse_system(tomllib.loads(text)).system
    for name in ("A1", "A2", "A3", "B1", "B2", "C1", "C2", "C3", "D1", "D2"):
        a, b = getattr(system, name), getattr(back, name)
        if a.shape != b.shape or not np.array_equal(a, b):
            raise SystemFileError(f"the written system file would not reproduce {name}")
    if not (np.allclose(back.basis.M, system.basis.M, rtol=1e-13, atol=1e-13)
            and np.allclose(back.basis.m0, system.basis.m0, rtol=1e-13, atol=1e-13)):
        raise SystemFileError("the written system file would not reproduce the kernel basis")


def write_system_file(path, system: DelaySystem, **kwargs) -> str:
    """Write a system as a system file that reads back to the same floats.

    Parameters
    ----------
    path : str or path-like
    system : DelaySystem
    **kwargs
        ``delay``, ``header``, ``basis_strings``, ``l2_supply`` of :func:`system_toml`.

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
