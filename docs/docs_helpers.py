"""Helpers for the code blocks the docs run at build time (markdown-exec).

``cli(*args)`` runs ``krasovskii ARGS`` in-process and returns the command line and what
it printed, as a terminal would show it (the page's block prints it: markdown-exec
captures ``print`` of the block only); an unexpected exit code fails the build.
"""

from __future__ import annotations

import contextlib
import io
import shlex

from krasovskii._interface.files import example_path

EXAMPLES = "src/krasovskii/examples"
TUTORIAL = "docs/pages/tutorial/fading_memory.toml"


def example(name: str) -> str:
    """The path of a shipped example relative to the repository root (checked to exist)."""
    example_path(name)
    return f"{EXAMPLES}/{name}.toml"


def cli(*args, expect: int = 0) -> str:
    from krasovskii._interface.cli import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    lines = ["$ krasovskii " + " ".join(shlex.quote(str(a)) for a in args)]
    text = out.getvalue().rstrip("\n")
    if text:
        lines.append(text)
    if code != expect:
        raise RuntimeError(f"krasovskii {' '.join(map(str, args))} exited {code}, "
                           f"expected {expect}: {err.getvalue().strip()}")
    if code:
        lines += [err.getvalue().rstrip("\n"), f"(exit code {code})"]
    return "\n".join(lines)
