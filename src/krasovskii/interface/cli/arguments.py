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


def add_prove(sp, what="the verdict"):
    """``--prove``: re-check ``what`` in ball arithmetic on the file's exact numbers."""
    sp.add_argument("--prove", action="store_true",
                    help=f"prove {what} in ball arithmetic on the file's exact numbers "
                         "(JSON: proved, proof, proof_verdict)")
