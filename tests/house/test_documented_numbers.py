"""Every number README.md and the docs pages state as a result is a fresh run's (issue 19).

The docs pages print most of their numbers from code run while the site is built
(markdown-exec); the numbers typed into the README and into the pages' prose are listed
here, each with the computation that produces it and the digits it is printed to.  One
``krasovskii reproduce`` (``kr.reproduce``) produces the paper's examples, so the README,
the docs and ``reproduce`` agree on every number they share; the other computations are
the commands or calls the text names.  Reference values of the paper itself come from
:mod:`krasovskii._paper` (the paper, closed forms), never from the code under test.

A second test reads the documents for numbers with three or more decimals: each is
either listed here or an input, a value of the paper, or a closed form (``NOT_RESULTS``,
each with its reason), so a new number typed into the text is caught until it is listed.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import krasovskii as kr
from krasovskii import _paper as paper

ROOT = Path(__file__).resolve().parents[2]
PAGES = ROOT / "docs" / "pages"
README = ROOT / "README.md"
#: the documents read here (the system-file reference and a several-delays page are kept
#: by others and state no results; the several-delays examples page checks its own typed
#: numbers: tests/sweeps/test_several_delays_examples.py; the speed page is benchmark
#: tables measured by hand on a stated day, whose results -- margins, gamma -- are
#: re-computed by tests/house/test_performance_page.py)
DOCUMENTS = [README] + sorted(p for p in PAGES.rglob("*.md")
                               if p.name not in ("system-files.md", "several-delays.md",
                                                 "several-delays-examples.md",
                                                 "performance.md"))


@dataclass(frozen=True)
class Typed:
    """A number typed into a document: ``text`` in ``file`` is ``value`` printed ``fmt``."""

    file: str
    text: str
    value: str
    fmt: str
    what: str


# file names relative to the repository root; values are keys of the `fresh` fixture
TYPED = [
    # ---- README: the Python example, the degree paragraph, the crossing example
    Typed("README.md", "-0.022080259", "ex41.abscissa.0.13", ".9f",
          "rightmost root of Ex. 4.1 at r = 0.13 (the first Python block's comment)"),
    Typed("README.md", "6.1725814", "gkc.exact", ".7f", "exact margin of classic_gkc"),
    Typed("README.md", "4.4721", "gkc.margin.0", ".4f",
          "classic_gkc certified margin at degree 0 (reproduce's table)"),
    Typed("README.md", "6.17256", "gkc.margin.4", ".5f",
          "classic_gkc certified margin at degree 4 (reproduce's table)"),
    Typed("README.md", "0.390342", "window.lo", ".6f",
          "left end of the unstable window of x' = -0.4165x - 5 int cos(12 tau) x"),
    Typed("README.md", "0.395056", "window.hi", ".6f", "its right end"),
    # ---- README: "What it reproduces"
    Typed("README.md", "0.3467", "ex421.gamma_design", ".4f", "Ex. 4.2.1 gamma of Theorem 1"),
    Typed("README.md", "−0.1605", "ex421.closed_loop_abscissa", "+.4f",
          "Ex. 4.2.1 closed-loop abscissa of the design"),
    Typed("README.md", "−0.1606", "ex421.paper_K_abscissa", "+.4f",
          "Ex. 4.2.1 closed-loop abscissa with the paper's K (also the paper's value)"),
    Typed("README.md", "0.27078", "ex421.gamma_analysis", ".5f",
          "Ex. 4.2.1 gamma re-certified by (33)+(49), the design's K"),
    Typed("README.md", "0.26778", "ex421.l2", ".5f", "true L2 gain of that closed loop"),
    Typed("README.md", "0.2705", "ex421.tuned.gamma", ".4f", "Ex. 4.2.1 tuned gamma"),
    Typed("README.md", "0.26775", "ex421.tuned.l2", ".5f", "true L2 gain of the tuned loop"),
    Typed("README.md", "0.26770", "ex421.floor", ".5f", "sigma_max(D2) of Ex. 4.2.1"),
    Typed("README.md", "0.6212", "ex422.single.gamma_design", ".4f",
          "Ex. 4.2.2 gamma of Theorem 2, the paper's single kappa"),
    Typed("README.md", "0.4578", "ex422.single.gamma_analysis", ".4f",
          "Ex. 4.2.2 robust gamma re-certified by (67), single kappa"),
    Typed("README.md", "0.6118", "ex422.block.gamma_design", ".4f",
          "Ex. 4.2.2 gamma of Theorem 2, one multiplier per block (the default)"),
    Typed("README.md", "0.4238", "ex422.block.gamma", ".4f",
          "Ex. 4.2.2 robust gamma re-certified by (67), per block"),
    Typed("README.md", "0.40565", "ex422.tuned.gamma", ".5f",
          "Ex. 4.2.2 tuned robust gamma, per block (reproduce)"),
    Typed("README.md", "0.32958", "ex422.block.floor", ".5f",
          "the worst admissible sigma_max(D2 + dD2) of Ex. 4.2.2"),
    # ---- docs: the examples' prose
    Typed("docs/pages/examples/example-4-2-1.md", "+0.7128", "ex421.open_loop_abscissa", "+.4f",
          "open-loop rightmost real root of Ex. 4.2.1 at r = 1"),
    Typed("docs/pages/examples/example-4-2-1.md", "29.5", "ex421.paper_gamma_over_floor", ".1f",
          "how far (%) the paper's gamma 0.3468 is above sigma_max(D2)"),
    Typed("docs/pages/examples/example-4-2-1.md", "0.2708", "ex421.gamma_analysis", ".4f",
          "the slack-free re-analysis of the design's K"),
    Typed("docs/pages/examples/example-4-2-1.md", "−0.1605", "ex421.closed_loop_abscissa", "+.4f",
          "rightmost pair of the designed closed loop, real part"),
    Typed("docs/pages/examples/example-4-2-1.md", "1.56i", "ex421.pair_imag", ".2f",
          "its imaginary part"),
    # ---- docs: "How the paper is read"
    Typed("docs/pages/paper.md", "−0.02208026", "ex41.abscissa.0.13", "+.8f",
          "Ex. 4.1 rightmost root at r = 0.13"),
    Typed("docs/pages/paper.md", "+0.52054906", "ex41.abscissa.0.3", "+.8f",
          "Ex. 4.1 rightmost root at r = 0.3"),
    Typed("docs/pages/paper.md", "0.3467", "ex421.gamma_design", ".4f",
          "Ex. 4.2.1 gamma of Theorem 1"),
    Typed("docs/pages/paper.md", "−0.1606", "ex421.paper_K_pair_real", "+.4f",
          "Ex. 4.2.1 rightmost pair with the paper's K, real part"),
    Typed("docs/pages/paper.md", "1.559i", "ex421.paper_K_pair_imag", ".3f",
          "its imaginary part"),
    Typed("docs/pages/paper.md", "0.621", "ex422.single.gamma_design", ".3f",
          "Ex. 4.2.2 gamma of Theorem 2, the paper's single kappa"),
    Typed("docs/pages/paper.md", "0.612", "ex422.block.gamma_design", ".3f",
          "Ex. 4.2.2 gamma of Theorem 2, one multiplier per block"),
    Typed("docs/pages/paper.md", "−0.1773", "ex422.paper_K_abscissa", "+.4f",
          "Ex. 4.2.2 nominal closed-loop abscissa with the paper's K"),
    Typed("docs/pages/paper.md", "6.66", "ex422.misread.gamma_design", ".2f",
          "Ex. 4.2.2 gamma of Theorem 2 with the printed matrices read as Xi^-1"),
]

#: numbers with three or more decimals in the documents that are not results of the
#: program: inputs, the paper's printed values, closed forms; each with its reason
NOT_RESULTS = {
    "0.395": "input: A1 of Example 4.1",
    "0.4165": "input: A1 of the crossing example",
    "0.295": "input: the chart's parameter range", "0.495": "input: the chart's range",
    "0.345": "input: a chart value", "0.445": "input: a chart value",
    "1.7839": "the paper's K of Ex. 4.2.1 (an input)", "6.3792": "the paper's K of Ex. 4.2.1",
    "3.2847": "the paper's K of Ex. 4.2.2 (an input)", "16.7739": "the paper's K of Ex. 4.2.2",
    "6.1725": "input: a delay near the margin", "0.948": "closed form: sin 12r at the ends",
    "0.104": "the paper's window end", "0.1578": "the paper's window end",
    "0.3468": "the paper's gamma of Theorem 1", "0.1606": "the paper's abscissa (Ex. 4.2.1)",
    "0.1773": "the paper's abscissa (Ex. 4.2.2)",
    "127.0.0.1": "an address",
}


def _fmt(value: float, fmt: str) -> str:
    return format(value, fmt)


def _norm(text: str) -> str:
    return text.replace("\u2212", "-").replace("i", "")


# ------------------------------------------------------------------ fresh runs
def _single_pair(system, r):
    """The rightmost root with a positive imaginary part (a complex pair's upper root)."""
    sp = kr.spectrum(system, r, count=12)
    z = [w for w in sp.roots if w.imag > 1e-9]
    return max(z, key=lambda w: w.real)


@pytest.fixture(scope="module")
def fresh():
    """The values the documents quote, computed now: one ``kr.reproduce`` (what
    ``krasovskii reproduce`` prints) and the calls the text names."""
    import dataclasses
    rep = kr.reproduce(progress=False).to_dict()
    v = {}
    e41, e421, e422, gkc = (rep[k] for k in ("example_4_1", "example_4_2_1", "example_4_2_2",
                                             "hierarchy"))
    v["ex41.abscissa.0.13"] = e41["abscissa"]["0.13"]
    v["ex41.abscissa.0.3"] = e41["abscissa"]["0.3"]
    for k in ("gamma_design", "gamma_analysis", "closed_loop_abscissa"):
        v[f"ex421.{k}"] = e421["design"][k]
    v["ex421.l2"] = e421["design"]["closed_loop_l2_gain"]
    v["ex421.paper_K_abscissa"] = e421["paper_K_abscissa"]
    v["ex421.open_loop_abscissa"] = e421["open_loop_abscissa"]
    v["ex421.tuned.gamma"] = e421["tuned"]["gamma"]
    v["ex421.tuned.l2"] = e421["tuned"]["closed_loop_l2_gain"]
    f421 = kr.read_system_file(kr.example_path("example_4_2_1"))
    floor = float(np.linalg.norm(f421.system.D2, 2))
    v["ex421.floor"] = floor
    v["ex421.paper_gamma_over_floor"] = 100 * (paper.EXAMPLE_4_2_1["gamma_paper"] / floor - 1)
    K421 = np.array(e421["design"]["K"])
    v["ex421.pair_imag"] = _single_pair(f421.system.closed_loop(K421), 1.0).imag
    pk = _single_pair(f421.system.closed_loop(np.array(paper.EXAMPLE_4_2_1["K_paper"])), 1.0)
    v["ex421.paper_K_pair_real"], v["ex421.paper_K_pair_imag"] = pk.real, pk.imag
    v["ex422.single.gamma_design"] = e422["design"]["gamma_design"]
    v["ex422.single.gamma_analysis"] = e422["design"]["gamma_analysis"]
    v["ex422.tuned.gamma"] = e422["tuned"]["gamma"]
    v["ex422.paper_K_abscissa"] = e422["paper_K_abscissa"]
    rows = {row["degree"]: row["margin"] for row in gkc["rows"]}
    v["gkc.margin.0"], v["gkc.margin.4"] = rows[0], rows[4]
    v["gkc.exact"] = paper.exact_margin_gkc()  # the closed form (independent)
    # `krasovskii synthesize example_4_2_2 --delay 1 --robust`: one multiplier per block
    f422 = kr.read_system_file(kr.example_path("example_4_2_2"))
    block = kr.synthesize(f422.problem, 1.0)
    v["ex422.block.gamma_design"], v["ex422.block.gamma"] = block.gamma_design, block.gamma
    v["ex422.block.floor"] = block.gamma_floor
    # the misreading of (55)/(56): the printed matrices as Xi^-1, the paper's single kappa
    unc = f422.uncertainty
    misread = dataclasses.replace(unc, blocks=tuple(
        dataclasses.replace(b, Xi=np.linalg.inv(b.Xi)) for b in unc.blocks))
    mis = kr.synthesize(f422.system, 1.0, uncertainty=misread,
                        tune=kr.TuningOptions(search=False, multipliers="single"))
    v["ex422.misread.gamma_design"] = mis.gamma_design
    # the crossing example: its unstable window in closed form (a real root at s = 0 where
    # 0.4165 + (5/12) sin 12r = 0) ...
    a = math.asin(0.4165 * 12 / 5)
    v["window.lo"], v["window.hi"] = (math.pi + a) / 12, (2 * math.pi - a) / 12
    v["_rep"] = rep
    return v


# ------------------------------------------------------------------ the tests
def _occurs(text: str, typed: str) -> bool:
    return re.search(r"(?<![\d.])" + re.escape(typed) + r"(?![\d])", text) is not None


def test_every_typed_number_is_in_its_document():
    for t in TYPED:
        text = (ROOT / t.file).read_text(encoding="utf-8")
        assert _occurs(text, t.text), f"{t.file} no longer states {t.text} ({t.what})"


def test_every_documented_number_is_a_fresh_runs(fresh):
    wrong = []
    for t in TYPED:
        got = _fmt(fresh[t.value], t.fmt)
        if _norm(got) != _norm(t.text):
            wrong.append(f"{t.file}: {t.text} ({t.what}) -- a fresh run prints {got}")
    assert not wrong, "documented numbers a fresh run disagrees with:\n" + "\n".join(wrong)


def test_the_claims_beside_the_numbers_hold(fresh):
    rep = fresh["_rep"]
    e41 = rep["example_4_1"]
    exact = paper.exact_intervals_4_1(5)
    for judge in ("lmi", "spectral"):  # README: five, ends within 1e-5 of the exact ends
        ivs = e41[judge]["intervals"]
        assert len(ivs) == 5
        assert max(max(abs(a - ea), abs(b - eb)) for (a, b), (ea, eb) in zip(ivs, exact)) < 1e-5
    assert e41["decision_variables"] == paper.EXAMPLE_4_1["decision_variables_paper"] == 12
    # README: the crossing example's window is found on [0.01, 1.2]
    basis = kr.KernelBasis.from_expressions(["1", "sin(12*tau)", "cos(12*tau)"])
    c3 = kr.DelaySystem(A1=[[-0.4165]], A3=[[0, 0, -5]], basis=basis)
    ivs = kr.stability_intervals(kr.SpectralJudge(c3), 0.01, 1.2).intervals
    gaps = [(a[1], b[0]) for a, b in zip(ivs, ivs[1:])]
    assert any(abs(lo - fresh["window.lo"]) < 1e-5 and abs(hi - fresh["window.hi"]) < 1e-5
               for lo, hi in gaps), gaps
    # paper.md: no further window of Ex. 4.1 in (2.6, 6]; Ex. 4.2.1 open loop unstable on
    # (0, 10]
    s41 = kr.read_system_file(kr.example_path("example_4_1")).system
    assert kr.stability_intervals(kr.SpectralJudge(s41), 2.6, 6.0).intervals == []
    s421 = kr.read_system_file(kr.example_path("example_4_2_1")).system
    assert kr.stability_intervals(kr.SpectralJudge(s421), 0.01, 10.0).intervals == []


def _documented_numbers(path: Path) -> list:
    """Numbers with three or more decimals in a document, outside the blocks the docs
    build runs (their output is computed) and the snippets it includes (system files)."""
    text = path.read_text(encoding="utf-8")
    text = re.sub(r"^```python exec=.*?^```", "", text, flags=re.S | re.M)
    text = re.sub(r'--8<-- "[^"]+"', "", text)
    text = re.sub(r"^\|.*\|\s*$", lambda m: m.group(0) if "`" not in m.group(0)[:4] else "",
                  text, flags=re.M)  # the limits table (its rows start with a `name`)
    return re.findall(r"(?<![\d.])\d+\.\d{3,}(?:\.\d+\.\d+)?(?![\d.])", text)


def test_every_number_with_three_decimals_is_listed():
    listed = {}
    for t in TYPED:
        listed.setdefault((ROOT / t.file).resolve(), set()).add(_norm(t.text).lstrip("+-"))
    unlisted = []
    for doc in DOCUMENTS:
        mine = listed.get(doc.resolve(), set())
        for num in _documented_numbers(doc):
            if num not in mine and num not in NOT_RESULTS:
                unlisted.append(f"{doc.relative_to(ROOT)}: {num}")
    assert not unlisted, ("numbers typed into the documents, neither listed with the run "
                          "that produces them (TYPED) nor an input/paper value "
                          "(NOT_RESULTS):\n" + "\n".join(sorted(set(unlisted))))
