"""Every command the docs pages show runs as written, from a fresh folder (issue 19).

The pages' executed blocks (``docs_helpers.cli``) are run by the docs build, each in a
fresh empty folder with DeprecationWarning an error.  Here: the commands the pages show
without running them -- inline code such as ``krasovskii chart example_4_1 ...`` and the
lines of ``bash``/``text`` blocks -- run with bash in an empty folder (holding the
tutorial's file, which the tutorial asks the reader to download), with ``krasovskii`` a
wrapper of ``python -W error::DeprecationWarning -m krasovskii``.  ``python -m pip
install`` is CI's own job (``.ci/run``) and left out; a bare ``krasovskii COMMAND`` that
only names a command is not a command line.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = ROOT / "docs" / "pages"
#: pages other helpers keep (their commands are theirs to test)
NOT_HERE = {"system-files.md"}
TUTORIAL_FILE = PAGES / "tutorial" / "fading_memory.toml"
#: commands that need no argument: their bare name is a command line
NO_ARGUMENTS = {"examples", "reproduce", "--help", "--version"}
#: commands on Dask (the studies extra): marked dask
DASK = {"chart", "montecarlo"}


def _commands():
    """``(page, line)`` of every command shown and not executed by the build."""
    out = []
    for page in sorted(PAGES.rglob("*.md")):
        if page.name in NOT_HERE:
            continue
        text = page.read_text(encoding="utf-8")
        # executed blocks are the build's; other fenced blocks are read line by line
        for fence, body in re.findall(r"^```(\w*)([^\n]*\n.*?)^```", text, flags=re.S | re.M):
            if fence in ("bash", "sh", "shell", "console", "text") and "exec=" not in \
                    body.splitlines()[0]:
                for ln in body.splitlines()[1:]:
                    ln = re.sub(r"\s+#.*$", "", ln.strip())
                    if ln.startswith(("krasovskii ", "python -m krasovskii")):
                        out.append((page.name, ln))
        prose = re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)
        for span in re.findall(r"`(krasovskii [^`]+)`", prose):
            line = " ".join(span.split())
            words = line.split()
            if len(words) > 2 or words[1] in NO_ARGUMENTS:
                out.append((page.name, line))
    seen, unique = set(), []
    for page, line in out:  # each command line once (the first page that shows it)
        if line not in seen:
            seen.add(line)
            unique.append((page, line))
    return unique


COMMANDS = _commands()


def test_the_pages_show_the_commands_the_issue_names():
    lines = [ln for _, ln in COMMANDS]
    assert any(ln.startswith("krasovskii chart example_4_1") for ln in lines)
    assert any(ln.startswith("krasovskii synthesize fading_memory.toml") for ln in lines)
    assert any(ln.startswith("krasovskii sweep example_4_1") and "--prove" in ln
               for ln in lines)
    assert "krasovskii --help" in lines
    # no page shows a path that works only from the repository root
    for page, ln in COMMANDS:
        assert "src/krasovskii/examples" not in ln and "docs/pages" not in ln, (page, ln)


@pytest.fixture(scope="module")
def reader(tmp_path_factory):
    """A ``krasovskii`` on PATH that runs the tree under test, deprecations as errors."""
    bindir = tmp_path_factory.mktemp("bin")
    wrapper = bindir / "krasovskii"
    wrapper.write_text(f'#!/bin/sh\nexec "{sys.executable}" -W error::DeprecationWarning '
                       f'-m krasovskii "$@"\n')
    wrapper.chmod(0o755)
    env = dict(os.environ)
    env["PATH"] = f"{bindir}{os.pathsep}{Path(sys.executable).parent}{os.pathsep}" \
                  f"{env.get('PATH', '')}"
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src")] +
                                        [p for p in [env.get("PYTHONPATH")] if p])
    env["MPLBACKEND"] = "Agg"
    env["PYTHONWARNINGS"] = "error::DeprecationWarning"
    return env


def _param(page, line):
    marks = [pytest.mark.dask] if line.split()[1] in DASK else []
    return pytest.param(page, line, marks=marks, id=f"{page}: {line[:60]}")


@pytest.mark.parametrize("page, line", [_param(p, ln) for p, ln in COMMANDS])
def test_every_command_a_page_shows_runs_from_a_fresh_folder(page, line, reader, tmp_path):
    if line.split()[1] in DASK:
        pytest.importorskip("distributed")
    shutil.copy(TUTORIAL_FILE, tmp_path / TUTORIAL_FILE.name)
    proc = subprocess.run(["bash", "-c", line + " --no-progress" * _takes_no_progress(line)],
                          cwd=tmp_path, env=reader, capture_output=True, text=True,
                          timeout=900, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, f"{page}: {line!r} -> exit {proc.returncode}: " \
                                 f"{proc.stderr.strip()[-500:]}"
    assert proc.stdout.strip()


def _takes_no_progress(line: str) -> bool:
    """Quiet the progress bar (stderr is a pipe here anyway) where the command has it."""
    words = line.split()
    return words[0] == "krasovskii" and words[1] not in ("--help", "--version", "examples")
