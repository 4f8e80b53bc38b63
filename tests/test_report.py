"""`krasovskii reproduce --report DIR`: the report renders with the right numbers."""

import re

import pytest

from krasovskii.interface.cli import main
from krasovskii.paper import EXAMPLE_4_1, EXAMPLE_4_2_1, EXAMPLE_4_2_2, exact_intervals_4_1

pytest.importorskip("matplotlib")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    code = main(["reproduce", "--quick", "--report", str(out), "--json"])
    assert code == 0
    return out


def test_report_files_exist(report):
    for name in ("report.md", "figure1_stability_diagram.png", "roots_4_2_1_closed_loop.png",
                 "response_4_2_1.png", "response_4_2_2.png"):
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
