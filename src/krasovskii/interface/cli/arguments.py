"""Argument converters and options shared by the commands.

Converters raise ``argparse.ArgumentTypeError``; argparse prefixes the message with the
flag's name, so every usage error reads ``krasovskii: error: argument --delay: ...``.
"""

from __future__ import annotations

import argparse
import json
import math


class CLIError(Exception):
    """A usage error detected after parsing (bad flag value)."""


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose usage errors are one line and exit code 2."""

    def error(self, message):
        self.exit(2, f"krasovskii: error: {message}\n")


def number(kind, check, expected):
    """An argparse converter: ``kind(text)`` that must satisfy ``check``."""
    def conv(text):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected {'an integer' if kind is int else 'a number'}, got {text!r}") from None
        if not check(v):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return v
    return conv


positive = number(float, lambda v: math.isfinite(v) and v > 0, "a positive finite number")
finite = number(float, math.isfinite, "a finite number")
count = number(int, lambda v: v >= 1, "a positive integer")


def degree(text):
    """``--degree``: a non-negative integer or ``auto``."""
    t = text.strip().lower()
    if t == "auto":
        return "auto"
    try:
        v = int(t)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a non-negative integer or 'auto', got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(
            f"expected a non-negative integer or 'auto', got {text!r}")
    return v


def add_degree(sp):
    """``--degree N|auto`` and ``--max-degree D`` (the Legendre degree of the LMIs)."""
    sp.add_argument("--degree", type=degree, default=0, metavar="N|auto",
                    help="Legendre degree of the LMI functional: 0 (default, the paper's), "
                         "N >= 1 adds l_1..l_N on [-r, 0] (and the constant if absent) with "
                         "zero kernel coefficients; auto: 0, 1, ... until certified")
    sp.add_argument("--max-degree", type=number(int, lambda v: v >= 0, "a non-negative integer"),
                    default=None, metavar="D",
                    help="cap of --degree auto (default 6)")
    sp.add_argument("--time-budget", type=positive, default=None, metavar="S",
                    help="--degree auto starts no new degree after S seconds")


def max_degree(args):
    """``--max-degree``, or the default cap of ``--degree auto``; both flags checked
    against the documented ``lmi_degree`` limit (the message names the flag)."""
    from ... import limits
    from ...lmi.augmented import MAX_AUTO_DEGREE
    d = getattr(args, "degree", 0)
    if d != "auto":
        limits.check("lmi_degree", d, "--degree")
    v = getattr(args, "max_degree", None)
    v = MAX_AUTO_DEGREE if v is None else v
    limits.check("lmi_degree", v, "--max-degree")
    return v


def json_matrix(text):
    """A JSON array (or number) such as ``'[[1.7839, -6.3792]]'``."""
    try:
        v = json.loads(text)
    except json.JSONDecodeError:
        raise argparse.ArgumentTypeError(
            f"expected a JSON array such as '[[1.7839, -6.3792]]', got {text!r}") from None
    if not isinstance(v, (list, int, float)) or isinstance(v, bool):
        raise argparse.ArgumentTypeError(f"expected a JSON array, got {text!r}")
    return v


def floats(text):
    """Comma-separated finite numbers such as ``0,0.5,0``."""
    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers such as 0,0.5,0, got {text!r}") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"expected finite numbers, got {text!r}")
    return vals


def add_common(sp, *, delay=True, solver=True):
    """The options every system command has: FILE, ``--delay``, ``--solver``, ``--json``."""
    sp.add_argument("file", metavar="FILE", help="TOML system file")
    if delay:
        sp.add_argument("--delay", type=positive, metavar="R",
                        help="the delay r > 0 (default: [analysis] delay of the file)")
    if solver:
        sp.add_argument("--solver", default="CLARABEL", metavar="NAME",
                        help="SDP solver: CLARABEL (default), SCS, or any solver cvxpy has")
    sp.add_argument("--json", action="store_true", help="print one JSON object")


def load(args):
    """The system file named by ``args.file``."""
    from ..files import read_system_file
    return read_system_file(args.file)


def delay(args, sf):
    """``--delay``, or the file's ``[analysis] delay``."""
    r = getattr(args, "delay", None)
    if r is None:
        r = sf.delay
    if r is None:
        raise CLIError("--delay: required (the file has no [analysis] delay)")
    return r
