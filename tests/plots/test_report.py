"""`krasovskii reproduce --report DIR`: the report renders with the right numbers."""

import re

import pytest

from krasovskii._interface.cli import main
from krasovskii._paper import EXAMPLE_4_1, EXAMPLE_4_2_1, EXAMPLE_4_2_2, exact_intervals_4_1

pytestmark = pytest.mark.plot

pytest.importorskip("matplotlib")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    code = main(["reproduce", "--quick", "--report", str(out), "--json"])
    assert code == 0
    return out


def test_report_files_exist(report):
    for name in ("report.md", "figure1_stability_diagram.png", "roots_4_2_1_closed_loop.png",
                 "response_4_2_1.png", "response_4_2_2.png", "sigma_4_2_1.png",
                 "sigma_4_2_2.png"):
        f = report / name
        assert f.exists() and f.stat().st_size > 1000, name
        if name.endswith(".png"):
            assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_report_tables_hold_the_right_numbers(report):
    md = (report / "report.md").read_text()
    # Example 4.1: the five intervals, compared with the exact ends from the paper notes
    rows = re.findall(r"^\| ([1-5]) \| \(([\d.]+), ([\d.]+)\) \| \(([\d.]+), ([\d.]+)\) \| "
                      r"\(([\d.]+), ([\d.]+)\) \|", md, flags=re.M)
    assert len(rows) == 5
    for (k, p_lo, p_hi, e_lo, e_hi, l_lo, l_hi), exact, printed in zip(
            rows, exact_intervals_4_1(5), EXAMPLE_4_1["intervals_paper"]):
        assert (float(p_lo), float(p_hi)) == printed
        assert abs(float(e_lo) - exact[0]) < 1e-6 and abs(float(e_hi) - exact[1]) < 1e-6
        assert abs(float(l_lo) - exact[0]) < 1e-4 and abs(float(l_hi) - exact[1]) < 1e-4
    assert "decision variables: paper 12, ours 12" in md
    # Example 4.2.1 gamma of Theorem 1
    m = re.search(r"\| gamma, Theorem 1 \(eta1=1, eta2=eps=0\) \| 0.3468 \| ([\d.]+) \|", md)
    assert m and abs(float(m.group(1)) - EXAMPLE_4_2_1["gamma_independent"]) < 1e-3
    m = re.search(r"\| gamma, Theorem 2 \| 0.62 \| ([\d.]+) \|", md)
    assert m and abs(float(m.group(1)) - EXAMPLE_4_2_2["gamma_independent"]) < 5e-3
    assert "figure1_stability_diagram.png" in md


def _tables(md_text):
    """(tables, line ranges) of report.md as a CommonMark + GFM-table parser reads it."""
    from markdown_it import MarkdownIt
    tokens = MarkdownIt("commonmark").enable("table").parse(md_text)
    tables, cur = [], None
    for tok in tokens:
        if tok.type == "table_open":
            cur = {"map": tok.map, "rows": [], "row": None}
        elif cur is not None and tok.type == "tr_open":
            cur["row"] = []
        elif cur is not None and tok.type == "inline" and cur["row"] is not None:
            cur["row"].append(tok.content)
        elif cur is not None and tok.type == "tr_close":
            cur["rows"].append(cur["row"])
            cur["row"] = None
        elif tok.type == "table_close":
            tables.append(cur)
            cur = None
    return tables, tokens


def test_report_renders_every_table_as_a_table(report):
    """Parsed with a Markdown parser: every line that starts with | lies in a table, and
    every row of a table has as many cells as its header (an unescaped | would add one)."""
    text = (report / "report.md").read_text(encoding="utf-8")
    tables, tokens = _tables(text)
    assert len(tables) == 4  # Example 4.1, 4.2.1, 4.2.2 and the degree hierarchy (Table 2)
    covered = set()
    for t in tables:
        covered.update(range(*t["map"]))
        header, body = t["rows"][0], t["rows"][1:]
        assert body, "a table without rows"
        for row in body:
            assert len(row) == len(header), (header, row)
    for k, line in enumerate(text.splitlines()):
        if line.lstrip().startswith("|"):
            assert k in covered, f"line {k + 1} looks like a table row but is not in a table"
    # the header cells that need escaping are read back as written
    assert tables[0]["rows"][0] == ["#", "paper", "exact (sin 12r = 0.948)",
                                    "LMI (49)+(52), ours", "|LMI-exact|", "spectral, ours",
                                    "|spec-exact|"]
    # the images point at the files written
    images = [c.attrs["src"] for tok in tokens if tok.type == "inline"
              for c in (tok.children or []) if c.type == "image"]
    assert len(images) == 6
    for src in images:
        assert (report / src).exists(), src


def test_report_names_version_date_and_solver(report):
    import datetime
    import krasovskii
    text = (report / "report.md").read_text(encoding="utf-8")
    today = datetime.datetime.now(datetime.timezone.utc).date()
    dates = re.findall(r"(\d{4}-\d{2}-\d{2}) \d{2}:\d{2} UTC", text)
    assert dates and abs((datetime.date.fromisoformat(dates[0]) - today).days) <= 1
    assert f"krasovskii {krasovskii.__version__}," in text
    import clarabel
    assert f"SDP solver CLARABEL {clarabel.__version__}" in text
