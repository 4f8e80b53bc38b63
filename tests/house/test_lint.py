"""The linter is part of the suite: pyflakes reports nothing on the package.

(Unused imports, undefined names and redefinitions are how dead code and broken
re-exports start; a name a module offers on purpose is listed in its ``__all__``.)
"""

from __future__ import annotations

import io
from pathlib import Path

from pyflakes.api import checkRecursive
from pyflakes.reporter import Reporter

SRC = Path(__file__).resolve().parents[2] / "src" / "krasovskii"


def test_pyflakes_reports_nothing_on_the_package():
    out, err = io.StringIO(), io.StringIO()
    count = checkRecursive([str(SRC)], Reporter(out, err))
    assert count == 0 and not err.getvalue(), out.getvalue() + err.getvalue()
