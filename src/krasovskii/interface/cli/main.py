"""The parser and the error boundary of the ``krasovskii`` command."""

from __future__ import annotations

import sys

from .arguments import CLIError, Parser
from .commands import COMMANDS


def build_parser() -> Parser:
    """The ``krasovskii`` argument parser (every command of :data:`commands.COMMANDS`)."""
    p = Parser(prog="krasovskii", description=(
        "Linear time-delay systems with distributed delays: Liapunov-Krasovskii LMIs "
        "(Feng & Nguang) checked against characteristic roots and simulation."))
    from ... import __version__
    p.add_argument("--version", action="version", version=f"krasovskii {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for command in COMMANDS.values():
        command.register(sub)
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
        return 2
    from ...errors import KrasovskiiError
    try:
        payload, text = COMMANDS[args.command].run(args)
    except (KrasovskiiError, CLIError, ValueError) as exc:
        msg = " ".join(str(exc).split())
        sys.stderr.write(f"krasovskii: error: {msg}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("krasovskii: interrupted\n")
        return 130
    if getattr(args, "json", False):
        from ..files import to_json
        sys.stdout.write(to_json(payload) + "\n")
    else:
        sys.stdout.write(text + "\n")
    return 0
