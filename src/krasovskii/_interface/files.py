"""System files (TOML) in, JSON out.

A system file::

    [system]            # required: A1; optional: A2 B1 B2 C1 C2 D1 D2
    A1 = [[0.395]]
    [kernel]            # the distributed term: a basis and its coefficients
    basis = ["1", "sin(12*tau)", "cos(12*tau)"]
    A3 = [[0, 0, -5]]   # n x (n rho); C3 likewise when there is an output
    # or the kernels themselves (Remark 11):  A3_tau = [["-5*cos(12*tau)"]]
    [[delay]]           # optional, repeatable: at = 1.5 or "r/2" (affine in r); A C B1 B2 D1
    [[kernel]]          # instead of [kernel], repeatable: window = ["-r", "-r/2"], basis, A3
                        #           C3 (or A3_tau, C3_tau); see .delay_tables for the mapping
    [supply]            # optional: type = "l2" | "passivity" | "sector", alpha, beta,
                        #           or explicit J1inv, J2, J3
    [[uncertainty]]     # optional, repeatable: on = "A1", G, H, F, Xi, Lambda, Gamma
                        #           or norm_bound = true
    [analysis]          # optional: delay = 1.0 (a default for --delay)
    [measurement]       # optional: the measured output y of an estimator (issue 18):
                        #           C1 C2 C3 D2, shaped as z's (see _model.measurement)

Every error is a :class:`~krasovskii._errors.SystemFileError` or a validation error with
a one-line message naming the section and field.  The documented limits of
:mod:`krasovskii._limits` are checked on the way in, before any work: the file size
(``file_size``) and the nesting of its arrays and tables (``file_nesting``, read off the
text before the TOML parser, whose recursion would otherwise overflow), then everything
:class:`~krasovskii._model.system.DelaySystem` and the expression parser check (n, rho,
entry magnitudes, expression length, depth and nesting).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Optional

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

from .. import _limits as limits
from .._display import one_line
from .._validate import short_repr
from .._errors import KrasovskiiError, SystemFileError, ValidationError
from .._limits import LimitError
from .._model.basis import KernelBasis
from .._model.supply import SupplyRate
from .._model.system import DelaySystem, system_from_kernels
from .._model.uncertainty import Uncertainty
from .delay_tables import kernel_tables, read_delays, read_segments
from .toml_scan import data_nesting, text_nesting

__all__ = ["SystemFile", "read_system_file", "parse_system", "parse_system_text",
           "example_path", "to_json"]

_SYSTEM_KEYS = {"A1", "A2", "B1", "B2", "C1", "C2", "D1", "D2"}
_KERNEL_KEYS = {"basis", "A3", "C3", "A3_tau", "C3_tau"}
_TOP_KEYS = {"system", "kernel", "delay", "supply", "uncertainty", "analysis", "measurement"}


@dataclass(frozen=True, eq=False)
class SystemFile:
    """What a system file holds: the model and the optional specifications.

    Attributes
    ----------
    system : DelaySystem
        The model (``[system]`` and ``[kernel]``).
    supply : SupplyRate or None
        ``[supply]``, when the file has one.
    uncertainty : Uncertainty or None
        The ``[[uncertainty]]`` blocks, when the file has them.
    delay : float or None
        ``[analysis] delay``, a default delay.
    source : str
        Where the file was read from (its path), or ``""``.
    raw : dict
        The parsed TOML document.
    literals : dict or None
        The document again with every float literal an exact ``Fraction``, for the proofs
        (carried by :attr:`problem` to :func:`analyze_stability` and the other tasks).
    """

    system: DelaySystem
    supply: Any = None  # SupplyRate or None
    uncertainty: Any = None  # Uncertainty or None
    delay: Optional[float] = None
    source: str = ""
    raw: dict = field(default_factory=dict, repr=False)
    #: the document again with every float literal kept exact (a ``Fraction``: the
    #: rational the decimal spells), for the proofs (:mod:`krasovskii._proofs`); None when
    #: the file was not read from text
    literals: Optional[dict] = field(default=None, repr=False)
    #: ``[measurement]``: the measured output y of an estimator (a
    #: :class:`~krasovskii._model.measurement.Measurement`), when the file has one
    measurement: Any = None

    @property
    def problem(self):
        """The file as a :class:`~krasovskii._tasks.options.Problem` (system, supply,
        uncertainty, exact literals, delay): what the tasks read.  ``SystemFile`` stays
        the record of the *file* (source, parsed document)."""
        from .._tasks.options import Problem
        return Problem(self.system, supply=self.supply, uncertainty=self.uncertainty,
                       literals=self.literals, delay=self.delay, measurement=self.measurement)


def example_path(name: str) -> Path:
    """The path of a system file shipped with the package.

    Parameters
    ----------
    name : str
        The example's name, with or without ``.toml`` (``krasovskii examples`` lists them).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    SystemFileError
        No shipped example has that name.

    Examples
    --------
    >>> example_path("example_4_1").name
    'example_4_1.toml'
    """
    base = resources.files("krasovskii") / "examples"
    p = Path(str(base / (name if name.endswith(".toml") else name + ".toml")))
    if not p.exists():
        raise SystemFileError(f"no shipped example named {name!r}")
    return p


def read_system_file(path) -> SystemFile:
    """Read and validate a TOML system file.

    Parameters
    ----------
    path : str or path-like
        The file (README "System files" describes the format).

    Returns
    -------
    SystemFile
        The system, its supply rate, uncertainty and default delay, and the file's exact
        literals.

    Raises
    ------
    SystemFileError
        Missing or unreadable file, malformed TOML, unknown or missing sections.
    LimitError
        The file is larger than ``file_size`` or nested deeper than ``file_nesting``, or
        its model exceeds another documented limit (:mod:`krasovskii._limits`).
    ValidationError
        Wrong shapes, non-numeric or non-finite entries, an inadmissible basis, ...

    Every message starts with the path and is one line.

    Examples
    --------
    >>> f = read_system_file(example_path("example_4_2_1"))
    >>> f.system.n, f.system.p, f.delay
    (2, 1, 1.0)
    """
    try:
        p = Path(path)
    except TypeError:
        raise SystemFileError(f"expected a path, got {type(path).__name__}") from None
    shown = str(p) if str(p).isprintable() and len(str(p)) <= 200 else short_repr(str(p), 80)
    try:
        exists, is_file = p.exists(), p.is_file()
        size = p.stat().st_size if is_file else 0
    except (OSError, ValueError) as exc:  # a name too long, a null byte, permissions
        raise SystemFileError(f"{shown}: cannot read "
                              f"({getattr(exc, 'strerror', None) or exc})") from None
    if not exists:
        raise SystemFileError(f"{shown}: no such file")
    if not is_file:
        raise SystemFileError(f"{shown}: not a file")
    limits.check("file_size", size, shown)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise SystemFileError(f"{shown}: cannot read ({exc.strerror or exc})") from None
    try:
        return parse_system_text(raw, source=shown)
    except KrasovskiiError as exc:
        if str(exc).startswith(f"{shown}: "):  # a limit on the text names the file already
            raise
        raise _prefixed(exc, f"{shown}: ") from None


def _prefixed(exc: KrasovskiiError, prefix: str) -> KrasovskiiError:
    """The same error (same class, same limit data) with ``prefix`` before its message."""
    msg = prefix + str(exc)
    if isinstance(exc, LimitError):
        return type(exc)(msg, limit=exc.limit, observed=exc.observed)
    try:
        return type(exc)(msg)
    except TypeError:  # pragma: no cover - a subclass with another signature
        return SystemFileError(msg)


def parse_system_text(text, *, source: str = "") -> SystemFile:
    """Read a system file from its text (``str``, or UTF-8 ``bytes``).

    The limits ``file_size`` and ``file_nesting`` are checked on the text before the
    TOML parser sees it; then :func:`parse_system`.

    Parameters
    ----------
    text : str or bytes
        The TOML document.
    source : str
        A name for the messages and :attr:`SystemFile.source`.

    Returns
    -------
    SystemFile

    Raises
    ------
    SystemFileError, ValidationError, LimitError
        As :func:`read_system_file`.

    Examples
    --------
    >>> parse_system_text("[system]\\nA1 = [[-1.0]]\\n").system.A1
    array([[-1.]])
    """
    where = source or "system file"
    if isinstance(text, (bytes, bytearray)):
        limits.check("file_size", len(text), where)
        try:
            text = bytes(text).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise SystemFileError(f"cannot read: not UTF-8 text ({exc.reason} at byte "
                                  f"{exc.start})") from None
    if not isinstance(text, str):
        raise SystemFileError(f"expected the text of a system file, got {type(text).__name__}")
    limits.check("file_size", len(text.encode("utf-8", "surrogatepass")), where)
    depth = text_nesting(text)
    limits.check("file_nesting", depth, where, shown=f"arrays/tables nested {depth} deep")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SystemFileError(f"malformed TOML: {one_line(exc)}") from None
    except RecursionError:  # pragma: no cover - bounded by text_nesting
        raise LimitError(f"arrays or tables nested too deeply for the TOML reader (limit "
                         f"{limits.value('file_nesting'):g})",
                         limit=limits.LIMITS["file_nesting"]) from None
    sf = parse_system(data, source=source)
    from dataclasses import replace
    return replace(sf, literals=tomllib.loads(text, parse_float=_exact_float))


def _exact_float(text: str):
    """A TOML float literal as the rational it spells (inf and nan stay floats)."""
    from fractions import Fraction
    try:
        return Fraction(text.replace("_", ""))
    except (ValueError, ZeroDivisionError):
        return float(text)


def parse_system(data: dict, *, source: str = "") -> SystemFile:
    """Build a :class:`SystemFile` from an already parsed TOML document.

    The nesting of the document is bounded as for a file (``file_nesting``, plus the two
    levels of the document and its sections), then every section is validated.
    """
    if not isinstance(data, dict):
        raise SystemFileError(f"expected a TOML document (a table), got {type(data).__name__}")
    depth = data_nesting(data) - 2
    limits.check("file_nesting", depth, "system data", shown=f"arrays/tables nested {depth} deep")
    try:
        return _parse(data, source)
    except RecursionError:  # pragma: no cover - every known recursion is bounded before
        raise LimitError("the system is nested too deeply to read (see the limits "
                         "file_nesting, expression_depth)") from None


def _names(keys) -> str:
    """Unknown keys for a message: at most five, each cut short."""
    keys = sorted(map(str, keys))
    shown = ", ".join(short_repr(k, 40) for k in keys[:5])
    return f"[{shown}{', ...' if len(keys) > 5 else ''}]"


def _parse(data: dict, source: str) -> SystemFile:
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise SystemFileError(f"unknown section(s) {_names(unknown)}; expected {sorted(_TOP_KEYS)}")
    sysd = data.get("system")
    if not isinstance(sysd, dict):
        raise SystemFileError("missing [system] section")
    bad = set(sysd) - _SYSTEM_KEYS
    if bad:
        raise SystemFileError(f"[system]: unknown field(s) {_names(bad)}; expected some of "
                              f"{sorted(_SYSTEM_KEYS)} (A3, C3 belong to [kernel])")
    if "A1" not in sysd:
        raise SystemFileError("[system]: missing required field A1")
    paper, seg_tables = kernel_tables(data.get("kernel"))
    kern, klabel = paper if paper is not None else ({}, "[kernel]")
    bad = set(kern) - _KERNEL_KEYS
    if bad:
        raise SystemFileError(f"{klabel}: unknown field(s) {_names(bad)}; expected some of "
                              f"{sorted(_KERNEL_KEYS)}")
    delay = _analysis_delay(data.get("analysis", {}))
    mats = {k: sysd[k] for k in sysd}
    if klabel == "[kernel]":
        system = _paper_system(mats, kern, klabel)
    else:  # one [[kernel]] table on [-r, 0]: [system] first, so its errors name [system]
        DelaySystem(**mats)
        try:
            system = _paper_system(mats, kern, klabel)
        except KrasovskiiError as exc:
            raise _table_error(exc, klabel) from None
    if "delay" in data or seg_tables:
        system = _with_delays(system, mats, data.get("delay"), seg_tables)
    supply = None
    if "supply" in data:
        supply = SupplyRate.from_dict(data["supply"], m=system.m, q=system.q)
    uncertainty = None
    if "uncertainty" in data:
        uncertainty = Uncertainty.from_dicts(data["uncertainty"], system)
    measurement = None
    if "measurement" in data:
        from .._model.measurement import Measurement
        measurement = Measurement.from_dict(data["measurement"], system)
    return SystemFile(system=system, supply=supply, uncertainty=uncertainty, delay=delay,
                      source=source, raw=data, measurement=measurement)


def _analysis_delay(an) -> Optional[float]:
    """``[analysis] delay``, or None."""
    if not isinstance(an, dict):
        raise SystemFileError("[analysis]: expected a table")
    bad = set(an) - {"delay"}
    if bad:
        raise SystemFileError(f"[analysis]: unknown field(s) {_names(bad)}; expected 'delay'")
    if "delay" not in an:
        return None
    d = an["delay"]
    try:
        ok = not isinstance(d, bool) and isinstance(d, (int, float)) and \
            math.isfinite(float(d)) and d > 0
    except OverflowError:
        ok = False
    if not ok:
        raise ValidationError(f"[analysis] delay: expected a positive number, got "
                              f"{short_repr(d)}")
    limits.check("delay", float(d), "[analysis] delay")
    return float(d)


def _paper_system(mats: dict, kern: dict, label: str) -> DelaySystem:
    """[system] with the paper's distributed term on [-r, 0] (``[kernel]``)."""
    if "A3_tau" in kern or "C3_tau" in kern:
        if "A3" in kern or "C3" in kern:
            raise SystemFileError(f"{label}: give either A3/C3 coefficients (with a basis) "
                                  "or the kernels A3_tau/C3_tau, not both")
        # kernels as expressions (Remark 11), with an optional basis: the kernels are then
        # written in it exactly (needed when uncertainty blocks on A3 / C3 refer to the
        # coordinates of a given basis)
        basis = KernelBasis.from_expressions(kern["basis"]) if "basis" in kern else None
        return system_from_kernels(A3_tau=kern.get("A3_tau"), C3_tau=kern.get("C3_tau"),
                                   basis=basis, **mats)
    basis = None
    if "basis" in kern:
        basis = KernelBasis.from_expressions(kern["basis"])
    elif "A3" in kern or "C3" in kern:
        raise SystemFileError(f"{label}: A3/C3 given without a basis")
    return DelaySystem(**mats, A3=kern.get("A3"), C3=kern.get("C3"), basis=basis)


def _table_error(exc: KrasovskiiError, label: str) -> KrasovskiiError:
    """An error of the single ``[[kernel]]`` table, its message led by ``kernel[0]``."""
    msg = str(exc)
    if msg.startswith(label):
        return exc
    lead = msg.split(":", 1)[0]
    if lead.split("[", 1)[0].split(" ", 1)[0] in _KERNEL_KEYS:
        return _prefixed(exc, f"{label}.")
    return _prefixed(exc, f"{label}: ")


def _with_delays(system: DelaySystem, mats: dict, delays, seg_tables) -> DelaySystem:
    """The system with its ``[[delay]]`` and ``[[kernel]]`` segment tables.

    The output dimension m is read off ``[system]`` / ``[kernel]`` as for the paper's
    model; when neither has an output, the first delay's ``C`` / ``D1`` or segment's
    ``C3`` / ``C3_tau`` fixes it (``C1`` is then zero).
    """
    import numpy as np

    n = system.n
    terms = read_delays(delays, n)
    m, m_from = (system.m, "C1") if system.m else (None, None)
    if m is None:
        m, m_from = _output_rows(delays, seg_tables)
    segments = read_segments(seg_tables, n=n, m=m, m_from=m_from)
    if not system.m and m:
        mats = dict(mats, C1=np.zeros((m, n)))
    return DelaySystem(**dict(mats, **{"A3": system.A3, "C3": system.C3 if system.m else None,
                                       "basis": system.basis}),
                       delays=terms, segments=segments)


def _output_rows(delays, seg_tables):
    """(m, field) from the first delay matrix or segment kernel on the output, or (None,
    None)."""
    from .._validate import as_matrix
    tables = delays if isinstance(delays, list) else [delays] if isinstance(delays, dict) else []
    for k, t in enumerate(tables):
        for name in ("C", "D1"):
            if isinstance(t, dict) and name in t:
                return as_matrix(t[name], f"delay[{k}].{name}").shape[0], f"delay[{k}].{name}"
    for j, t in enumerate(seg_tables):
        for name in ("C3", "C3_tau"):
            if name in t and isinstance(t[name], list):
                return len(t[name]), f"kernel[{j}].{name}"
    return None, None


def _default(o):
    import numpy as np
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.bool_,)):
        return bool(o)
    if isinstance(o, complex):
        return [o.real, o.imag]
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def to_json(obj) -> str:
    """Serialise a result's ``to_dict()`` as JSON: arrays as lists, non-finite floats as
    null (valid JSON), complex numbers as ``[re, im]``.

    Parameters
    ----------
    obj : dict, list or scalar
        JSON-like data, possibly holding numpy arrays and scalars.

    Returns
    -------
    str

    Examples
    --------
    >>> import numpy as np
    >>> to_json({"x": np.array([1.0, np.inf]), "z": 1 + 2j})
    '{"x": [1.0, null], "z": [1.0, 2.0]}'
    """
    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        return v
    return json.dumps(clean(json.loads(json.dumps(obj, default=_default))))
