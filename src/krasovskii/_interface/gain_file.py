"""Gain files: a designed state feedback u = K x as JSON, written and read back.

The format (``"format": "krasovskii-gain/1"``) is what ``krasovskii synthesize --save``
writes and ``--gain-file`` reads::

    {"format": "krasovskii-gain/1", "K": [[1.7839, -6.3792]], "gamma": 0.2705,
     "delay": 1.0, "file": "example_4_2_1.toml", "robust": false, "certified": true,
     "equations": "...", "supply": "l2"}

Only ``K`` is required (a bare JSON array is read as K, too); ``gamma`` (the certified
bound of the design) and ``delay`` (the design delay, the default ``--delay``) must be
finite numbers or null; every other key is kept in :attr:`GainFile.meta`.  This module is
the one home of the format: the command line and Python users read and write it here.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from .._errors import DimensionError, SystemFileError, ValidationError

__all__ = ["GAIN_FILE_FORMAT", "GainFile", "as_gain", "gain_file_payload", "read_gain_file",
           "write_gain_file"]

#: the value of the ``"format"`` key of a gain file
GAIN_FILE_FORMAT = "krasovskii-gain/1"

_EXAMPLE = '{"K": [[1.7839, -6.3792]]}'


@dataclass(frozen=True)
class GainFile:
    """A gain K with what its file said about it.

    Attributes
    ----------
    K : (p, n) ndarray
        The state-feedback gain of u = K x (inputs x states).
    gamma : float or None
        The certified bound of the design (``"gamma"``), when the file has one.
    delay : float or None
        The delay the gain was designed for (``"delay"``), when the file has one.
    source : str
        Where K came from: the file's path, or ``"command line"``.
    meta : dict
        The file's other keys (``format``, ``file``, ``robust``, ``certified``, ...).
    """

    K: object  # (p, n) ndarray
    gamma: Optional[float] = None
    delay: Optional[float] = None
    source: str = "command line"
    meta: dict = field(default_factory=dict, repr=False, compare=False)


def _numbers_only(v) -> bool:
    """True when every leaf of the nested lists is a JSON number (no strings, booleans)."""
    if isinstance(v, list):
        return all(_numbers_only(x) for x in v)
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _example_gain(p, n):
    return "[" + ", ".join("[" + ", ".join(["0"] * n) + "]" for _ in range(p)) + "]"


def as_gain(raw, system=None, *, field: str = "K"):
    """A gain given as JSON data (nested lists of numbers) as a checked (p, n) ndarray.

    Parameters
    ----------
    raw : list or ndarray
        K, inputs x states; a flat list is a row when the system has one input (or when
        no system is given).
    system : DelaySystem, optional
        When given, K must be (p, n) of this system, and the system must have an input.
    field : str
        The name that starts every error message (e.g. ``"--gain"``, ``"K.json: K"``).

    Returns
    -------
    ndarray
        K as float64, shape (p, n).

    Raises
    ------
    ValidationError
        K is not numeric, not finite, or the system has no control input.
    DimensionError
        K has the wrong shape.

    Examples
    --------
    >>> as_gain([1.7839, -6.3792]).shape
    (1, 2)
    """
    import numpy as np

    p, n = (system.p, system.n) if system is not None else (None, None)
    if p == 0:
        raise ValidationError(f"{field}: the system has no control input (no B1), so u = K x "
                              "has no effect; give B1 in [system]")
    want = f"{p} x {n} " if p is not None else ""
    example = _example_gain(p, n) if p is not None else "[[1.7839, -6.3792]]"
    try:
        if not (_numbers_only(raw) or (isinstance(raw, np.ndarray)
                                        and np.issubdtype(raw.dtype, np.number))):
            raise TypeError
        K = np.array(raw, dtype=float)
    except (TypeError, ValueError):
        shown = json.dumps(raw)[:80] if not isinstance(raw, np.ndarray) else repr(raw)[:80]
        raise ValidationError(f"{field}: expected a numeric {want}matrix (inputs x states) "
                              f"such as {example}, got {shown}") from None
    if K.ndim == 1 and p in (1, None):
        K = K.reshape(1, -1)  # a row given as a flat list
    if (p is not None and K.shape != (p, n)) or K.ndim != 2:
        raise DimensionError(f"{field}: expected a {want or '2-D '}matrix (inputs x states) "
                             f"such as {example}, got shape "
                             f"{' x '.join(map(str, K.shape)) or 'scalar'}")
    if not np.all(np.isfinite(K)):
        raise ValidationError(f"{field}: expected finite entries, got "
                              f"{json.dumps(K.tolist())[:80]}")
    return K


def _optional_float(meta, key, shown):
    v = meta.get(key)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise SystemFileError(f"{shown}: \"{key}\" must be a finite number or null, got {v!r}")
    return float(v)


def read_gain_file(path, system=None) -> GainFile:
    """Read a gain file (the JSON written by :func:`write_gain_file` / ``synthesize --save``).

    Parameters
    ----------
    path : str or path-like
        A JSON object with the key ``"K"`` (or a bare JSON array, read as K).
    system : DelaySystem, optional
        When given, K is checked to be (inputs x states) of this system.

    Returns
    -------
    GainFile
        K as a (p, n) ndarray, the file's ``gamma`` and ``delay`` (or None), its path as
        ``source`` and its other keys as ``meta``.

    Raises
    ------
    SystemFileError
        The file is missing, unreadable, not JSON, has no ``"K"``, or its ``gamma`` /
        ``delay`` is not a finite number or null.
    ValidationError, DimensionError
        K is not a finite numeric matrix of the system's shape.

    Every message starts with the path and is one line.

    Examples
    --------
    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "K.json")
    >>> _ = write_gain_file(path, [[1.7839, -6.3792]], gamma=0.2705, delay=1.0)
    >>> g = read_gain_file(path)
    >>> g.K.tolist(), g.gamma, g.delay
    ([[1.7839, -6.3792]], 0.2705, 1.0)
    """
    shown = os.fspath(path) if isinstance(path, (str, os.PathLike)) else None
    if shown is None:
        raise SystemFileError(f"expected a path, got {type(path).__name__}")
    p = Path(shown)
    try:
        exists, is_file = p.exists(), p.is_file()
    except (OSError, ValueError) as exc:
        raise SystemFileError(f"{shown}: cannot read "
                              f"({getattr(exc, 'strerror', None) or exc})") from None
    if not exists:
        raise SystemFileError(f"{shown}: no such file")
    if not is_file:
        raise SystemFileError(f"{shown}: not a file")
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise SystemFileError(f"{shown}: cannot read ({exc})") from None
    except json.JSONDecodeError as exc:
        raise SystemFileError(f"{shown}: not JSON ({exc}); expected the object written by "
                              f"'synthesize --save', e.g. {_EXAMPLE}") from None
    except RecursionError:
        raise SystemFileError(f"{shown}: not JSON (nested too deeply)") from None
    if isinstance(data, list):
        raw, meta = data, {}
    elif isinstance(data, dict) and "K" in data:
        raw, meta = data["K"], data
    else:
        raise SystemFileError(f"{shown}: expected a JSON object with a key \"K\" (as written "
                              f"by 'synthesize --save'), e.g. {_EXAMPLE}")
    K = as_gain(raw, system, field=f"{shown}: K")
    return GainFile(K, gamma=_optional_float(meta, "gamma", shown),
                    delay=_optional_float(meta, "delay", shown), source=shown,
                    meta={k: v for k, v in meta.items() if k not in ("K", "gamma", "delay")})


def gain_file_payload(design, *, gamma=None, delay=None, source: str = "", **meta) -> dict:
    """The JSON object of a gain file (format :data:`GAIN_FILE_FORMAT`).

    Parameters
    ----------
    design : SynthesisResult or array_like
        A design (its ``K``, ``gamma``, ``r``, ``robust``, ``certified``, ``equations`` and
        ``supply`` are written), or the gain K itself.
    gamma, delay : float, optional
        The certified bound and the design delay (default: the design's own).
    source : str
        The system file the design was made for (the key ``"file"``).
    **meta
        Further keys (JSON values) written as given.

    Returns
    -------
    dict
        ``{"format": ..., "K": ..., "gamma": ..., "delay": ..., "file": ..., ...}``.

    Examples
    --------
    >>> gain_file_payload([[1.0, 2.0]], delay=1)["K"]
    [[1.0, 2.0]]
    """
    import numpy as np

    for key, v in (("gamma", gamma), ("delay", delay)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))
                              or not math.isfinite(v)):
            raise ValidationError(f"{key}: expected a finite number or None, got {v!r}")
    is_design = hasattr(design, "K") and not isinstance(design, np.ndarray)
    K = design.K if is_design else design
    if K is None:
        raise ValidationError("K: expected a gain matrix (p, n), got None (no design?)")
    payload = {"format": GAIN_FILE_FORMAT, "K": as_gain(K).tolist()}
    if is_design:
        gamma = design.gamma if gamma is None else gamma
        delay = design.r if delay is None else delay
    payload["gamma"] = None if gamma is None or not math.isfinite(gamma) else float(gamma)
    payload["delay"] = None if delay is None else float(delay)
    payload["file"] = source
    if is_design:
        payload.update({"robust": bool(design.robust), "certified": bool(design.certified),
                        "equations": design.equations, "supply": design.supply})
    payload.update(meta)
    return payload


def write_gain_file(path, design, *, gamma=None, delay=None, source: str = "", **meta) -> str:
    """Write a gain file that :func:`read_gain_file` (and ``--gain-file``) reads back.

    Parameters
    ----------
    path : str or path-like
    design : SynthesisResult or array_like
        See :func:`gain_file_payload` (as are ``gamma``, ``delay``, ``source``, ``meta``).

    Returns
    -------
    str
        The path written.

    Raises
    ------
    SystemFileError
        The file cannot be written.
    ValidationError
        The design has no gain, or K is not a finite numeric matrix.
    """
    from .files import to_json
    text = to_json(gain_file_payload(design, gamma=gamma, delay=delay, source=source,
                                     **meta)) + "\n"
    path = os.fspath(path)
    try:
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(text)
    except OSError as exc:
        raise SystemFileError(f"{path}: cannot write ({exc.strerror or exc})") from None
    return path
