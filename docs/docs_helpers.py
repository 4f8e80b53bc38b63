"""Helpers for the code blocks the docs run at build time (markdown-exec).

``cli(*args)`` runs ``krasovskii ARGS`` and returns the command line and what it printed,
as a terminal would show it (the page's block prints it: markdown-exec captures ``print``
of the block only); an unexpected exit code fails the build.  The command runs exactly as
the page shows it, in a fresh empty folder (so a page never shows a path that works only
from the repository root: the bundled examples are named, ``example("example_4_1")`` is
``example_4_1``; the tutorial's file is copied into the folder, as a reader who
downloaded it has it), with DeprecationWarning an error (``-W error::DeprecationWarning``,
which the command honours).
"""

from __future__ import annotations

import contextlib
import io
import os
import shlex
import shutil
import sys
import tempfile
from pathlib import Path

from krasovskii._interface.files import example_path

HERE = Path(__file__).resolve().parent
#: the tutorial's system file, as the page offers it for download (copied into the folder)
TUTORIAL = "fading_memory.toml"
TUTORIAL_FILE = HERE / "pages" / "tutorial" / TUTORIAL
#: files a command may name, and where they come from
FILES = {TUTORIAL: TUTORIAL_FILE}


_READER = []


def enter_reader_folder(*names) -> str:
    """Work, from here on, in a fresh folder holding the files ``names`` (of :data:`FILES`),
    as a reader who downloaded them does: a page's snippets then name them as the reader
    would (``kr.read_system_file("fading_memory.toml")``).  The page's first block calls
    this on a hidden line, its last block :func:`leave_reader_folder`."""
    folder = tempfile.mkdtemp(prefix="krasovskii-docs-reader-")
    for name in names:
        shutil.copy(FILES[name], Path(folder) / name)
    _READER.append((os.getcwd(), folder))
    os.chdir(folder)
    return folder


def leave_reader_folder() -> None:
    """Back to the folder before :func:`enter_reader_folder` (the fresh one removed)."""
    old, folder = _READER.pop()
    os.chdir(old)
    shutil.rmtree(folder, ignore_errors=True)


def example(name: str) -> str:
    """A shipped example by its bundled name (checked to exist), which works from any folder."""
    example_path(name)
    return name


@contextlib.contextmanager
def _fresh_folder(args):
    old = os.getcwd()
    with tempfile.TemporaryDirectory(prefix="krasovskii-docs-cli-") as folder:
        for a in args:
            if str(a) in FILES:
                shutil.copy(FILES[str(a)], Path(folder) / str(a))
        os.chdir(folder)
        try:
            yield folder
        finally:
            os.chdir(old)


@contextlib.contextmanager
def _deprecations_as_errors():
    """``-W error::DeprecationWarning`` for the command (it reads ``sys.warnoptions``)."""
    sys.warnoptions.append("error::DeprecationWarning")
    try:
        yield
    finally:
        sys.warnoptions.remove("error::DeprecationWarning")


def cli(*args, expect: int = 0) -> str:
    from krasovskii._interface.cli import main
    out, err = io.StringIO(), io.StringIO()
    with _fresh_folder(args), _deprecations_as_errors(), contextlib.redirect_stdout(out), \
            contextlib.redirect_stderr(err):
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
