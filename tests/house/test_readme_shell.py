"""Every shell line of the README runs verbatim and exits 0 (issue 9: a fresh clone).

The lines are taken from the README's code blocks (indented blocks and ``sh``/``bash``
fences): every line that starts with ``krasovskii`` or ``python``.  They run with bash in a
temporary copy of the repository (what a fresh clone holds: no ``.git``, no caches, no
build output), in README order, with ``krasovskii`` on PATH as a wrapper of
``python -W error::DeprecationWarning -m krasovskii`` for the copied tree (a command
that leans on a deprecated path fails; ``PYTHONWARNINGS`` says the same to the ``python``
lines).  Three parts of lines are CI's own job and
left out: ``python -m pip install ...``, ``python -m pytest`` (the suite that runs this
test) and ``bash docs/build.sh`` (the docs build); a line with such a part must appear
verbatim in ``.ci/run``, and what remains of it runs here.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
SKIPPED_PARTS = (re.compile(r"^python -m pip install\b"), re.compile(r"^python -m pytest\b"),
                 re.compile(r"^bash docs/build\.sh\b"))
#: what a fresh clone does not have (when git cannot list the tracked files)
NOT_IN_A_CLONE = shutil.ignore_patterns(".git", ".ci-venv", ".hypothesis", ".pytest_cache",
                                        ".benchmarks", "__pycache__", "*.egg-info", "_site")


def _copy_clone(root: Path) -> None:
    """The repository's tracked files (what a clone holds) into ``root``."""
    try:
        names = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z"], capture_output=True,
                               check=True, timeout=60).stdout.decode().split("\0")
    except (OSError, subprocess.SubprocessError):
        names = []
    names = [n for n in names if n and (ROOT / n).is_file()]
    if not names:
        shutil.copytree(ROOT, root, ignore=NOT_IN_A_CLONE, symlinks=True)
        return
    for n in names:
        (root / n).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / n, root / n)
#: lines that take a while and depend on no other line: run beside the others
SLOW = re.compile(r"^krasovskii reproduce\b")


def shell_lines(text: str) -> list:
    """The shell lines of the README's code blocks, in order."""
    lines, fence = [], None
    for raw in text.splitlines():
        m = re.match(r"^```(\w*)", raw)
        if m:
            fence = None if fence is not None else m.group(1)
            continue
        if fence is not None:
            code = raw if fence in ("sh", "bash", "shell", "console") else None
        else:
            code = raw[4:] if raw.startswith("    ") and raw.strip() else None
        if code is not None:
            code = code.strip()
            if code.startswith("$ "):
                code = code[2:]
            if re.match(r"^(krasovskii|python)\b", code):
                lines.append(code)
    return lines


def runnable(line: str) -> str:
    """The line without the parts CI runs itself (install, the test suite)."""
    parts = [p.strip() for p in line.split("&&")]
    keep = [p for p in parts if not any(rx.match(p) for rx in SKIPPED_PARTS)]
    return " && ".join(keep)


def inline_commands(text: str) -> list:
    """The command lines the README's prose shows as inline code: ``krasovskii COMMAND
    ...`` with a real command and no placeholder (an upper-case word such as FILE), the
    bare command only where it needs no argument."""
    from krasovskii._interface.cli import build_parser
    commands = set(build_parser()._subparsers._group_actions[0].choices)
    prose = re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)
    prose = "\n".join(ln for ln in prose.splitlines() if not ln.startswith("    "))
    out = []
    for span in re.findall(r"`(krasovskii [^`]+)`", prose):
        words = span.split()
        if words[1] not in commands or any(w.isupper() for w in words):
            continue
        if len(words) > 2 or words[1] in ("examples", "reproduce"):
            out.append(" ".join(words))
    return out


_TEXT = README.read_text(encoding="utf-8")
LINES = shell_lines(_TEXT)
LINES += [ln for ln in dict.fromkeys(inline_commands(_TEXT)) if ln not in LINES]


def test_the_readme_has_the_lines_the_issue_names():
    cli = [ln for ln in LINES if ln.startswith("krasovskii ")]
    assert len(cli) >= 10
    commands = {ln.split()[1] for ln in cli}
    assert {"examples", "stability", "roots", "sweep", "dissipativity", "synthesize",
            "simulate", "l2gain", "reproduce"} <= commands
    assert "python -m krasovskii --help" in LINES
    # the install lines are there, and only their pip / pytest parts are left to CI
    assert runnable('python -m pip install ".[test]" && python -m pytest') == ""
    assert runnable('python -m pip install ".[plot]" && krasovskii reproduce') == \
        "krasovskii reproduce"


def test_the_parts_left_out_are_run_by_ci():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    for ln in LINES:
        if runnable(ln) != ln and any(rx.match(p.strip()) for p in ln.split("&&")
                                      for rx in SKIPPED_PARTS[1:]):
            assert ln in ci, f"{ln!r} is left out here but .ci/run does not run it"


@pytest.fixture(scope="module")
def fresh_clone(tmp_path_factory):
    """A folder like a fresh clone's root (top-level files, no examples/), and a PATH with a
    ``krasovskii`` that runs the tree under test."""
    root = tmp_path_factory.mktemp("clone") / "krasovskii"
    _copy_clone(root)
    assert not (root / "examples").exists() and (root / "src" / "krasovskii").is_dir()
    bindir = tmp_path_factory.mktemp("bin")
    wrapper = bindir / "krasovskii"
    wrapper.write_text(f'#!/bin/sh\nexec "{sys.executable}" -W error::DeprecationWarning '
                       f'-m krasovskii "$@"\n')
    wrapper.chmod(0o755)
    pydir = Path(sys.executable).parent
    env = dict(os.environ)
    env["PATH"] = f"{bindir}{os.pathsep}{pydir}{os.pathsep}{env.get('PATH', '')}"
    env["PYTHONPATH"] = os.pathsep.join([str(root / "src")] +
                                        [p for p in [env.get("PYTHONPATH")] if p])
    env["MPLBACKEND"] = "Agg"
    env["PYTHONWARNINGS"] = "error::DeprecationWarning"  # the `python ...` lines too
    return root, env


def _run(line, root, env):
    cmd = runnable(line)
    if not cmd:
        return line, 0, "", ""
    p = subprocess.run(["bash", "-c", cmd], cwd=root, env=env, capture_output=True,
                       text=True, timeout=600, stdin=subprocess.DEVNULL)
    return line, p.returncode, p.stdout, p.stderr


def test_every_readme_shell_line_exits_0(fresh_clone):
    root, env = fresh_clone
    slow = [ln for ln in LINES if SLOW.match(runnable(ln))]
    results, threads = {}, []
    for ln in slow:  # independent of the other lines: beside them, one thread each
        t = threading.Thread(target=lambda ln=ln: results.__setitem__(ln, _run(ln, root, env)))
        t.start()
        threads.append(t)
    failed = []
    for ln in LINES:
        if ln in slow:
            continue
        line, code, out, err = _run(ln, root, env)
        if code != 0:
            failed.append(f"{line!r} -> exit {code}: {err.strip()[-300:]}")
    for t in threads:
        t.join()
    for line, code, out, err in results.values():
        if code != 0:
            failed.append(f"{line!r} -> exit {code}: {err.strip()[-300:]}")
    assert not failed, "README lines that fail as written:\n" + "\n".join(failed)
    # what the lines wrote is where they said
    assert (root / "K.json").is_file() and (root / "sigma.png").stat().st_size > 10_000
    assert (root / "roots.png").is_file() and (root / "report" / "report.md").is_file()
