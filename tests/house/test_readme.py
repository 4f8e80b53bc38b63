"""The README's Python examples run as written (and its CLI lines name real commands).

Each ``python`` block runs in a fresh interpreter, ``python -W error::DeprecationWarning``,
in an empty folder: a block that leans on a deprecated path, or on a name defined by an
earlier test, fails here.
"""

import re
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[2] / "README.md"


def blocks():
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def run_block(code, cwd) -> str:
    """Run one block as a script with DeprecationWarning an error; its stdout."""
    proc = subprocess.run([sys.executable, "-W", "error::DeprecationWarning", "-c", code],
                          cwd=cwd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    return [run_block(code, tmp_path_factory.mktemp(f"block{k}"))
            for k, code in enumerate(blocks())]


def test_python_blocks_use_only_the_public_surface():
    for code in blocks():
        imports = re.findall(r"^\s*(?:from|import)\s+(krasovskii\S*)", code, flags=re.M)
        assert imports == ["krasovskii"], imports  # `import krasovskii as kr`, nothing deeper
        assert "import krasovskii as kr" in code


def test_python_blocks_run(outputs):
    assert len(outputs) == len(blocks()) >= 2
    for out in outputs:
        assert out  # every block prints something


def test_first_block_prints_what_its_comments_say(outputs):
    lines = outputs[0].splitlines()
    assert lines[0] == "True True 12"
    assert lines[1].startswith("-0.02208025")
    assert lines[2].count("(") == 5  # five intervals


def test_synthesis_block_writes_a_gain_file_that_reads_back(outputs):
    import numpy as np
    lines = outputs[1].splitlines()
    gamma_design, gamma = (float(x) for x in lines[0].split()[:2])
    assert abs(gamma_design - 0.3468) < 2e-4  # the paper's gamma of Theorem 1
    assert gamma <= gamma_design
    K_design = np.array(re.findall(r"-?\d+\.\d+", lines[0].split("[[")[1].split("]]")[0]),
                        dtype=float)
    K_read = np.array(re.findall(r"-?\d+\.\d+", lines[-1]), dtype=float)
    assert K_read.shape == (2,) and np.array_equal(K_read, K_design)


def test_cli_lines_use_existing_commands():
    from krasovskii._interface.cli import build_parser
    parser = build_parser()
    commands = set(parser._subparsers._group_actions[0].choices)
    used = set(re.findall(r"^\s+krasovskii (\w+)", README.read_text(), flags=re.M))
    assert used and used <= commands
    assert "python -m pip install \".[test]\" && python -m pytest" in README.read_text()
    assert "krasovskii reproduce" in README.read_text()
