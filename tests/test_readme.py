"""The README's Python examples run as written (and its CLI lines name real commands)."""

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def blocks():
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


@pytest.mark.parametrize("code", blocks(), ids=lambda c: c.splitlines()[0][:40])
def test_python_blocks_run(code, capsys):
    exec(compile(code, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert out  # every block prints something


def test_first_block_prints_what_its_comments_say(capsys):
    exec(compile(blocks()[0], "README.md", "exec"), {})
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "True True 12"
    assert lines[1].startswith("-0.02208025")
    assert lines[2].count("(") == 5  # five intervals


def test_cli_lines_use_existing_commands():
    from krasovskii.interface.cli import build_parser
    parser = build_parser()
    commands = set(parser._subparsers._group_actions[0].choices)
    used = set(re.findall(r"^\s+krasovskii (\w+)", README.read_text(), flags=re.M))
    assert used and used <= commands
    assert "python -m pip install \".[test]\" && python -m pytest" in README.read_text()
    assert "krasovskii reproduce" in README.read_text()
