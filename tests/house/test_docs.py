"""The docs site's sources hang together (the site itself is built, strict, by
``bash docs/build.sh``; that build runs every code block and draws every figure).

Here, quickly: the command-line reference generated from argparse names every command and
every option and renders as tables; every page in the navigation exists; every figure a
page shows is drawn by the build hook; every snippet a page includes exists; every Python
block of the pages (other than the CLI calls) imports only ``krasovskii as kr`` and runs,
session by session, with ``-W error::DeprecationWarning``.
"""

import argparse
import importlib.util
import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
PAGES = DOCS / "pages"


@pytest.fixture(scope="module")
def hooks():
    spec = importlib.util.spec_from_file_location("krasovskii_docs_hooks", DOCS / "hooks.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_cli_reference_covers_every_command_and_option(hooks):
    from markdown_it import MarkdownIt

    from krasovskii._interface.cli import build_parser
    parser = build_parser()
    text = hooks.cli_reference(parser)
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert sub.choices
    for name, sp in sub.choices.items():
        assert f"## `krasovskii {name}`" in text
        for action in sp._actions:
            for opt in action.option_strings:
                if opt not in ("-h", "--help"):
                    assert f"`{opt}`" in text, (name, opt)
    tokens = MarkdownIt("commonmark").enable("table").parse(text)
    tables = [t for t in tokens if t.type == "table_open"]
    assert len(tables) == len(sub.choices) + 1  # the command list, then one per command
    # every table line is inside a table (no row broken by an unescaped |)
    covered = set()
    for t in tables:
        covered.update(range(*t.map))
    for k, line in enumerate(text.splitlines()):
        if line.startswith("|"):
            assert k in covered, line


def test_every_page_in_the_navigation_exists():
    nav = re.findall(r":\s*([\w/.-]+\.md)\s*$", (DOCS / "mkdocs.yml").read_text(), flags=re.M)
    assert len(nav) >= 15
    for page in nav:
        assert (PAGES / page).is_file(), page
    on_disk = {str(p.relative_to(PAGES)) for p in PAGES.rglob("*.md")}
    assert on_disk == set(nav), on_disk ^ set(nav)


def test_every_figure_shown_is_drawn_by_the_hook():
    drawn = set(re.findall(r'timed\("([\w.]+\.png)"', (DOCS / "hooks.py").read_text()))
    shown = set()
    for page in PAGES.rglob("*.md"):
        shown |= set(re.findall(r"\]\((?:\.\./)?figures/([\w.]+\.png)\)", page.read_text()))
    assert shown and shown == drawn, shown ^ drawn


def test_every_included_snippet_exists():
    bases = [PAGES, ROOT / "src" / "krasovskii" / "examples"]
    for page in PAGES.rglob("*.md"):
        for snip in re.findall(r'--8<-- "([^"]+)"', page.read_text()):
            assert any((b / snip).is_file() for b in bases), (page.name, snip)


def test_build_script_is_strict_and_executable():
    script = DOCS / "build.sh"
    assert os.access(script, os.X_OK)
    text = script.read_text()
    assert "--strict" in text and "mkdocs build" in text
    assert re.search(r"^strict: true$", (DOCS / "mkdocs.yml").read_text(), flags=re.M)


# ------------------------------------------------------------------ the pages' Python
def _python_blocks():
    """``(page, session, code)`` of every executed Python block that is not a CLI call
    (those go through ``docs_helpers.cli``; the CLI has its own tests)."""
    out = []
    for page in sorted(PAGES.rglob("*.md")):
        for opts, code in re.findall(r"^```python([^\n]*)\n(.*?)^```", page.read_text(),
                                     flags=re.S | re.M):
            if re.search(r"^from docs_helpers import .*\bcli\b", code, flags=re.M):
                continue  # a CLI call: run by the build, in a fresh folder (docs_helpers.cli)
            session = re.search(r'session="([^"]+)"', opts)
            out.append((page.relative_to(PAGES).as_posix(),
                        session.group(1) if session else None, code))
    return out


def _sessions():
    """The blocks joined as markdown-exec runs them: one script per page and session."""
    scripts = {}
    for k, (page, session, code) in enumerate(_python_blocks()):
        key = f"{page}:{session}" if session else f"{page}:{k}"
        scripts[key] = scripts.get(key, "") + code + "\n"
    return scripts


def _shown(code: str) -> str:
    """The code as the page shows it (markdown-exec leaves out ``# markdown-exec: hide``
    lines: the build's own set-up, such as entering the reader's folder)."""
    return "\n".join(ln for ln in code.splitlines() if "markdown-exec: hide" not in ln)


def test_page_snippets_use_only_the_public_surface():
    blocks = _python_blocks()
    assert len(blocks) >= 15
    for page, _, code in blocks:
        code = _shown(code)
        assert "docs_helpers" not in code, page  # the helpers only on hidden lines
        imports = re.findall(r"^\s*(?:from|import)\s+(krasovskii\S*)", code, flags=re.M)
        assert set(imports) <= {"krasovskii"}, (page, imports)
        assert not re.search(r"^\s*from krasovskii\b", code, flags=re.M), page
    for key, script in _sessions().items():
        assert "import krasovskii as kr" in script, key


@pytest.mark.parametrize("key", sorted(_sessions()))
def test_page_snippets_run_without_deprecation_warnings(key, tmp_path):
    """Each session runs as a reader runs it: in a fresh empty folder (a page that needs a
    file enters a folder holding it, on a hidden line), DeprecationWarning an error."""
    import subprocess
    import sys
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(DOCS), str(ROOT / "src")] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    proc = subprocess.run([sys.executable, "-W", "error::DeprecationWarning", "-c",
                           _sessions()[key]], cwd=tmp_path, capture_output=True, text=True,
                          timeout=900, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.strip()  # every session prints what the page shows
