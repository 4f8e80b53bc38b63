"""The parser and the error boundary of the ``krasovskii`` command.

Exit codes (documented in the README and in ``krasovskii --help``):

* 0 -- an answer was printed (also when the answer is "infeasible", "unstable" or
  "unknown": those are answers);
* 1 -- an internal error: an exception that is not a krasovskii error (a bug, or a crash
  in native code); one line, ``--debug`` shows the traceback;
* 2 -- bad input: a usage error, a malformed file, a value outside a documented limit;
* 130 -- interrupted (Ctrl-C).

Nothing else escapes: any exception, including ``BaseException`` subclasses raised by
native extensions (e.g. a Rust panic surfacing as ``PanicException``), becomes one line on
stderr.  ``RuntimeWarning``s from numerical code are not shown (numerical trouble is a
status in the result), nor any other library warning (a solver's "inaccurate" is read
into its status); ``--debug`` shows them.
"""

from __future__ import annotations

import sys
import warnings

from ..._display import one_line
from .arguments import CLIError, Parser
from .commands import COMMANDS

EXIT_OK, EXIT_INTERNAL, EXIT_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130

EPILOG = """\
exit codes: 0 answer printed (also "infeasible"/"unstable"/"unknown"), 1 internal error
(please report; --debug shows the traceback), 2 bad input or a documented limit exceeded
(--force lifts the soft limits), 130 interrupted.
System files: TOML; the format reference is README.md "System files".
Examples: 'krasovskii examples' lists the bundled files; FILE may be a bundled name,
e.g. 'krasovskii stability example_4_1 --delay 0.13'.  COMMAND --help lists every
option with its default."""


def build_parser() -> Parser:
    """The ``krasovskii`` argument parser (every command of :data:`commands.COMMANDS`)."""
    import argparse

    p = Parser(prog="krasovskii", description=(
        "Linear time-delay systems with distributed delays: Liapunov-Krasovskii LMIs "
        "(Feng & Nguang) checked against characteristic roots and simulation."),
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    from ... import __version__
    p.add_argument("--version", action="version", version=f"krasovskii {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for command in COMMANDS.values():
        command.register(sub)
    for sp in sub.choices.values():
        sp.add_argument("--debug", action="store_true",
                        help="show the traceback of an internal error, and numerical warnings")
        sp.add_argument("--force", action="store_true",
                        help="lift the soft limits on work and memory (see README 'Limits')")
    return p


def main(argv=None) -> int:
    """Entry point of the ``krasovskii`` command; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # usage errors (already printed as one line) and --help
        return int(exc.code or 0)
    if not args.command:
        parser.print_help()
        return EXIT_INPUT
    debug = getattr(args, "debug", False)
    try:
        return _run(args, debug)
    except KeyboardInterrupt:
        sys.stderr.write("krasovskii: interrupted\n")
        return EXIT_INTERRUPTED


_DEPRECATIONS = ("DeprecationWarning", "PendingDeprecationWarning", "FutureWarning")


def _deprecations_as_asked() -> None:
    """Keep ``-W error::DeprecationWarning`` (or ``PYTHONWARNINGS``) an error inside the
    command: the test suite and the docs build run every documented command so, and a
    command that leans on a deprecated path fails there (one line, exit 1) instead of
    breaking later.  Only ``error`` actions of the deprecation categories are honoured;
    every other warning stays silent without ``--debug``."""
    import builtins
    for opt in sys.warnoptions:
        parts = (opt.split(":") + ["", "", ""])[:3]
        if parts[0] == "error" and parts[2] in _DEPRECATIONS:
            warnings.simplefilter("error", getattr(builtins, parts[2]))


def _run(args, debug: bool) -> int:
    from ... import _limits as limits
    from ..._errors import KrasovskiiError

    try:
        with warnings.catch_warnings():
            if not debug:
                # numerical trouble is a status in the result; a solver's own warnings
                # ("Solution may be inaccurate") are read into its status too
                warnings.simplefilter("ignore")
                _deprecations_as_asked()
            if getattr(args, "force", False):
                with limits.lifted():
                    payload, text = COMMANDS[args.command].run(args)
            else:
                payload, text = COMMANDS[args.command].run(args)
    except (KrasovskiiError, CLIError) as exc:
        if debug:
            import traceback
            traceback.print_exc()
        sys.stderr.write(f"krasovskii: error: {one_line(exc)}\n")
        return EXIT_INPUT
    except (KeyboardInterrupt, SystemExit, GeneratorExit):
        raise
    except BaseException as exc:  # noqa: BLE001 -- the boundary: nothing escapes
        if debug:
            import traceback
            traceback.print_exc()
        where = f" in '{args.command}'"
        sys.stderr.write(f"krasovskii: internal error{where}: {type(exc).__name__}: "
                         f"{one_line(exc)[:300]} (please report; --debug shows the "
                         f"traceback)\n")
        return EXIT_INTERNAL
    if getattr(args, "json", False):
        from ..files import to_json
        sys.stdout.write(to_json(payload) + "\n")
    else:
        sys.stdout.write(text + "\n")
    return EXIT_OK
