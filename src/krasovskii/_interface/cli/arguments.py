"""Argument converters and options shared by the commands.

Converters raise ``argparse.ArgumentTypeError``; argparse prefixes the message with the
flag's name, so every usage error reads ``krasovskii: error: argument --delay: ...``.
Checks made after parsing raise :class:`CLIError` with a message that starts with the flag.

Shared pieces:

* FILE: a path, or the name of a bundled example (:func:`resolve_system_file`);
* ``--gain K_JSON`` / ``--gain-file K.json``: the closed loop u = K x (:func:`closed_loop`);
  the gain file is the JSON written by ``synthesize --save`` (:data:`GAIN_FILE_FORMAT`);
* output paths (``--plot``, ``--save``, ``--report``) checked before any work
  (:func:`check_outputs`), and reported on stderr once written (:func:`wrote`);
* ``--no-progress`` and :func:`progress`.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path


from .errors import CLIError  # noqa: E402  (re-exported: commands import it from here)
from .outputs import (PLOT_FORMATS, check_output, check_outputs,  # noqa: E402,F401
                      check_store, wrote)


#: what the commands import from here (``CLIError`` and the output checks re-exported)
__all__ = ["CLIError", "PLOT_FORMATS", "check_output", "check_outputs", "check_store", "wrote",
           "Parser", "number", "positive", "finite", "count", "degree", "add_degree",
           "max_degree", "degree_policy", "solver_options", "json_matrix", "floats",
           "FILE_HELP", "add_common",
           "add_output_options", "bundled_examples", "resolve_system_file", "load", "delay",
           "GAIN_FILE_FORMAT", "add_gain", "gain", "closed_loop", "progress", "add_prove"]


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


def add_degree(sp, *, budget: bool = True):
    """``--degree N|auto`` and ``--max-degree D`` (the Legendre degree of the LMIs), and
    ``--time-budget S`` unless ``budget`` is false (a chart decides per cell)."""
    sp.add_argument("--degree", type=degree, default=0, metavar="N|auto",
                    help="Legendre degree of the LMI functional: 0 (default, the paper's), "
                         "N >= 1 adds l_1..l_N on [-r, 0] (and the constant if absent) with "
                         "zero kernel coefficients; auto: 0, 1, ... until certified "
                         "(default: 0)")
    sp.add_argument("--max-degree", type=number(int, lambda v: v >= 0, "a non-negative integer"),
                    default=None, metavar="D",
                    help="cap of --degree auto (default: 6)")
    if budget:
        sp.add_argument("--time-budget", type=positive, default=None, metavar="S",
                        help="--degree auto starts no new degree after S seconds (default: "
                             "no budget)")


def max_degree(args):
    """``--max-degree``, or the default cap of ``--degree auto``; both flags checked
    against the documented ``lmi_degree`` limit (the message names the flag)."""
    from ... import _limits as limits
    from ..._lmi.augmented import MAX_AUTO_DEGREE
    d = getattr(args, "degree", 0)
    if d != "auto":
        limits.check("lmi_degree", d, "--degree")
    v = getattr(args, "max_degree", None)
    v = MAX_AUTO_DEGREE if v is None else v
    limits.check("lmi_degree", v, "--max-degree")
    return v


def degree_policy(args):
    """The :class:`~krasovskii._tasks.options.DegreePolicy` of ``--degree``,
    ``--max-degree`` and ``--time-budget`` (built once per command; the flags checked by
    :func:`max_degree`)."""
    from ..._tasks.options import DegreePolicy
    return DegreePolicy(getattr(args, "degree", 0), max_degree(args),
                        getattr(args, "time_budget", None))


def solver_options(args):
    """The :class:`~krasovskii._tasks.options.SolverOptions` of ``--solver`` (built once per
    command)."""
    from dataclasses import replace
    from ..._tasks.options import SolverOptions
    opts = SolverOptions.parse(getattr(args, "solver", None))
    structure = getattr(args, "structure", None)
    return opts if structure in (None, opts.structure) else replace(opts, structure=structure)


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


# ------------------------------------------------------------------ FILE
FILE_HELP = ("TOML system file (format: README 'System files'), or the name of a bundled "
             "example such as example_4_1 ('krasovskii examples' lists them)")


def add_common(sp, *, delay=True, solver=True):
    """The options every system command has: FILE, ``--delay``, ``--solver``, ``--json``,
    ``--no-progress``."""
    sp.add_argument("file", metavar="FILE", help=FILE_HELP)
    if delay:
        sp.add_argument("--delay", type=positive, metavar="R",
                        help="the delay r > 0 (default: the gain file's delay, else the "
                             "system file's [analysis] delay)")
    if solver:
        sp.add_argument("--solver", default="CLARABEL", metavar="NAME",
                        help="SDP solver (default: CLARABEL; SCS or any solver cvxpy knows)")
        sp.add_argument("--structure", choices=("auto", "full"), default="auto",
                        help="auto: solve the stability LMIs of a system whose data split "
                             "into decoupled blocks (after a change of coordinates) block "
                             "by block, exactly; full: always as one program (default: "
                             "auto)")
    add_output_options(sp)


def add_output_options(sp):
    """``--json`` and ``--no-progress`` (for commands without a FILE, too)."""
    sp.add_argument("--json", action="store_true",
                    help="print one JSON object on stdout instead of a table (no progress "
                         "bar) (default: off)")
    sp.add_argument("--no-progress", action="store_true",
                    help="no progress bar on stderr (default: a bar for jobs over ~1 s when "
                         "stderr is a terminal)")


def bundled_examples() -> dict:
    """name -> path of every example shipped with the package (sorted by name)."""
    from importlib import resources
    base = Path(str(resources.files("krasovskii") / "examples"))
    return {p.stem: p for p in sorted(base.glob("*.toml"))}


def resolve_system_file(text: str) -> Path:
    """FILE as given: an existing path first, then the name of a bundled example.

    ``example_4_1`` and ``example_4_1.toml`` both name the bundled file; a path that exists
    always wins over a bundled name.
    """
    p = Path(text)
    if p.exists():
        return p
    name = p.name[:-5] if p.name.endswith(".toml") else p.name
    examples = bundled_examples()
    if str(p.parent) in ("", ".") and name in examples:
        return examples[name]
    raise CLIError(f"{text}: no such file, nor a bundled example of that name (bundled: "
                   f"{', '.join(examples)}; 'krasovskii examples' lists them)")


def load(args):
    """The system file named by ``args.file`` (a path or a bundled example's name)."""
    from ..files import read_system_file
    return read_system_file(resolve_system_file(args.file))


def delay(args, sf, gain=None):
    """``--delay``, else the delay of the ``--gain-file``, else the file's ``[analysis] delay``."""
    r = getattr(args, "delay", None)
    if r is None and gain is not None:
        r = gain.delay
    if r is None:
        r = sf.delay
    if r is None:
        raise CLIError("--delay: required (the file has no [analysis] delay)")
    from ... import _limits as limits
    limits.check("delay", r, "--delay" if getattr(args, "delay", None) is not None else
                 ("the gain file's delay" if gain is not None and gain.delay == r
                  else "[analysis] delay"))
    return r


# ------------------------------------------------------------------ gains
#: the JSON object written by ``synthesize --save`` and read by ``--gain-file`` (its one
#: home is :mod:`krasovskii._interface.gain_file`)
from ..gain_file import GAIN_FILE_FORMAT  # noqa: E402,F401


def add_gain(sp, *, required=False):
    """``--gain K_JSON`` or ``--gain-file K.json`` (one of them)."""
    g = sp.add_mutually_exclusive_group(required=required)
    g.add_argument("--gain", type=json_matrix, metavar="K_JSON",
                   help="analyse the closed loop u = K x, K a JSON array (inputs x states) "
                        "such as '[[1.7839, -6.3792]]' (default: the open loop)")
    g.add_argument("--gain-file", metavar="K.json",
                   help="like --gain, K read from a JSON file written by 'synthesize --save' "
                        "(its delay is the default --delay)")


def gain(args, system):
    """The gain of ``--gain`` / ``--gain-file`` checked against ``system``, or None.

    Returns
    -------
    GainFile or None
        K, and for a gain file its certified gamma, design delay and path
        (:class:`~krasovskii._interface.gain_file.GainFile`).

    Raises
    ------
    CLIError
        The file is missing or not JSON, K is not numeric, or its shape is not
        (inputs, states) of the system; the message names the flag.
    """
    from ..._errors import KrasovskiiError
    from ..gain_file import GainFile, as_gain, read_gain_file

    text = getattr(args, "gain", None)
    path = getattr(args, "gain_file", None)
    if text is None and path is None:
        return None
    try:
        if path is not None:
            if system.p == 0:
                as_gain([], system, field="--gain-file")  # no input: the same message
            return read_gain_file(path, system)
        return GainFile(as_gain(text, system, field="--gain"))
    except KrasovskiiError as exc:
        msg = str(exc)
        raise CLIError(msg if msg.startswith("--gain") else f"--gain-file: {msg}") from None


def closed_loop(args, sf):
    """``(system, gain)``: the closed loop of ``--gain``/``--gain-file``, or the open loop."""
    g = gain(args, sf.system)
    if g is None:
        return sf.system, None
    return sf.system.closed_loop(g.K), g


# ------------------------------------------------------------------ outputs
def progress(args) -> bool:
    """Whether a progress bar may be shown (not with ``--json`` or ``--no-progress``; the bar
    itself also stays off when stderr is not a terminal)."""
    return not (getattr(args, "json", False) or getattr(args, "no_progress", False))


def add_prove(sp, what="the verdict", keys="JSON: proved, proof, proof_verdict"):
    """``--prove``: re-check ``what`` in ball arithmetic on the file's exact numbers; the
    help names the JSON ``keys`` the proof adds (a test runs the command and finds them)."""
    sp.add_argument("--prove", action="store_true",
                    help=f"prove {what} in ball arithmetic on the file's exact numbers "
                         f"({keys})")
