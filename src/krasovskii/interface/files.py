"""System files (TOML) in, JSON out.

A system file::

    [system]            # required: A1; optional: A2 B1 B2 C1 C2 D1 D2
    A1 = [[0.395]]
    [kernel]            # the distributed term: a basis and its coefficients
    basis = ["1", "sin(12*tau)", "cos(12*tau)"]
    A3 = [[0, 0, -5]]   # n x (n rho); C3 likewise when there is an output
    # or the kernels themselves (Remark 11):  A3_tau = [["-5*cos(12*tau)"]]
    [supply]            # optional: type = "l2" | "passivity" | "sector", alpha, beta,
                        #           or explicit J1inv, J2, J3
    [[uncertainty]]     # optional, repeatable: on = "A1", G, H, F, Xi, Lambda, Gamma
                        #           or norm_bound = true
    [analysis]          # optional: delay = 1.0 (a default for --delay)

Every error is a :class:`~krasovskii.errors.SystemFileError` or a validation error with
a one-line message naming the section and field.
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

from ..model.basis import KernelBasis
from ..errors import SystemFileError, ValidationError
from ..model.system import DelaySystem, system_from_kernels

__all__ = ["SystemFile", "read_system_file", "parse_system", "example_path", "to_json"]

_SYSTEM_KEYS = {"A1", "A2", "B1", "B2", "C1", "C2", "D1", "D2"}
_KERNEL_KEYS = {"basis", "A3", "C3", "A3_tau", "C3_tau"}
_TOP_KEYS = {"system", "kernel", "supply", "uncertainty", "analysis"}


@dataclass(frozen=True, eq=False)
class SystemFile:
    """What a system file holds: the model and the optional specifications."""

    system: DelaySystem
    supply: Any = None  # SupplyRate or None
    uncertainty: Any = None  # Uncertainty or None
    delay: Optional[float] = None
    source: str = ""
    raw: dict = field(default_factory=dict, repr=False)
    #: the document again with every float literal kept exact (a ``Fraction``: the
    #: rational the decimal spells), for the proofs (:mod:`krasovskii.proofs`)
    literals: Optional[dict] = field(default=None, repr=False)


def example_path(name: str) -> Path:
    """The path of a shipped example, e.g. ``example_path("example_4_1")``."""
    base = resources.files("krasovskii") / "examples"
    p = Path(str(base / (name if name.endswith(".toml") else name + ".toml")))
    if not p.exists():
        raise SystemFileError(f"no shipped example named {name!r}")
    return p


def read_system_file(path) -> SystemFile:
    """Read and validate a TOML system file.

    Raises
    ------
    SystemFileError
        Missing or unreadable file, malformed TOML, unknown or missing sections.
    ValidationError
        Wrong shapes, non-numeric or non-finite entries, an inadmissible basis, ...
    """
    p = Path(path)
    if not p.exists():
        raise SystemFileError(f"{p}: no such file")
    if not p.is_file():
        raise SystemFileError(f"{p}: not a file")
    try:
        text = p.read_bytes().decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SystemFileError(f"{p}: cannot read ({exc})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SystemFileError(f"{p}: malformed TOML: {exc}") from None
    literals = tomllib.loads(text, parse_float=_exact_float)
    try:
        return parse_system(data, source=str(p), literals=literals)
    except (SystemFileError, ValidationError) as exc:
        raise type(exc)(f"{p}: {exc}") from None


def _exact_float(text: str):
    """A TOML float literal as the rational it spells (inf and nan stay floats)."""
    from fractions import Fraction
    try:
        return Fraction(text.replace("_", ""))
    except (ValueError, ZeroDivisionError):
        return float(text)


def parse_system(data: dict, *, source: str = "", literals: Optional[dict] = None) -> SystemFile:
    """Build a :class:`SystemFile` from an already parsed TOML document (``literals``: the
    same document with exact float literals, see :attr:`SystemFile.literals`)."""
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise SystemFileError(f"unknown section(s) {sorted(unknown)}; expected {sorted(_TOP_KEYS)}")
    sysd = data.get("system")
    if not isinstance(sysd, dict):
        raise SystemFileError("missing [system] section")
    bad = set(sysd) - _SYSTEM_KEYS
    if bad:
        raise SystemFileError(f"[system]: unknown field(s) {sorted(bad)}; expected some of "
                              f"{sorted(_SYSTEM_KEYS)} (A3, C3 belong to [kernel])")
    if "A1" not in sysd:
        raise SystemFileError("[system]: missing required field A1")
    kern = data.get("kernel", {})
    if not isinstance(kern, dict):
        raise SystemFileError("[kernel]: expected a table")
    bad = set(kern) - _KERNEL_KEYS
    if bad:
        raise SystemFileError(f"[kernel]: unknown field(s) {sorted(bad)}; expected some of "
                              f"{sorted(_KERNEL_KEYS)}")
    mats = {k: sysd[k] for k in sysd}
    if "A3_tau" in kern or "C3_tau" in kern:
        if "A3" in kern or "C3" in kern:
            raise SystemFileError("[kernel]: give either A3/C3 coefficients (with a basis) or "
                                  "the kernels A3_tau/C3_tau, not both")
        # kernels as expressions (Remark 11), with an optional basis: the kernels are then
        # written in it exactly (needed when uncertainty blocks on A3 / C3 refer to the
        # coordinates of a given basis)
        basis = KernelBasis.from_expressions(kern["basis"]) if "basis" in kern else None
        system = system_from_kernels(A3_tau=kern.get("A3_tau"), C3_tau=kern.get("C3_tau"),
                                     basis=basis, **mats)
    else:
        basis = None
        if "basis" in kern:
            basis = KernelBasis.from_expressions(kern["basis"])
        elif "A3" in kern or "C3" in kern:
            raise SystemFileError("[kernel]: A3/C3 given without a basis")
        system = DelaySystem(**mats, A3=kern.get("A3"), C3=kern.get("C3"), basis=basis)
    supply = None
    if "supply" in data:
        from ..model.supply import SupplyRate
        supply = SupplyRate.from_dict(data["supply"], m=system.m, q=system.q)
    uncertainty = None
    if "uncertainty" in data:
        from ..model.uncertainty import Uncertainty
        uncertainty = Uncertainty.from_dicts(data["uncertainty"], system)
    delay = None
    an = data.get("analysis", {})
    if not isinstance(an, dict):
        raise SystemFileError("[analysis]: expected a table")
    bad = set(an) - {"delay"}
    if bad:
        raise SystemFileError(f"[analysis]: unknown field(s) {sorted(bad)}; expected 'delay'")
    if "delay" in an:
        d = an["delay"]
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not math.isfinite(d) or d <= 0:
            raise ValidationError(f"[analysis] delay: expected a positive number, got {d!r}")
        delay = float(d)
    return SystemFile(system=system, supply=supply, uncertainty=uncertainty, delay=delay,
                      source=source, raw=data, literals=literals)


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
    """Serialise a result dict; non-finite floats become null (valid JSON)."""
    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        return v
    return json.dumps(clean(json.loads(json.dumps(obj, default=_default))))
