"""mkdocs hooks of the krasovskii docs: what is generated at build time.

* ``<!-- krasovskii:cli -->`` in a page becomes the command-line reference, read from the
  argparse parser (:func:`krasovskii._interface.cli.build_parser`): usage, description and
  a table of every option with its default, per command.
* ``<!-- krasovskii:limits -->`` becomes the table of documented limits
  (:func:`krasovskii._limits.describe`).
* ``figures/*.png`` are drawn by :mod:`krasovskii._interface.figures` from the shipped
  examples and the tutorial's system file, into a temporary folder, and added to the site
  (nothing is written into the sources).

The code blocks of the pages marked ``exec="on"`` are run by the markdown-exec plugin:
every number printed in the docs is computed by the build.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SRC = HERE.parent / "src"
os.environ.setdefault("MPLBACKEND", "Agg")

CLI_MARK = "<!-- krasovskii:cli -->"
LIMITS_MARK = "<!-- krasovskii:limits -->"
TUTORIAL_FILE = HERE / "pages" / "tutorial" / "fading_memory.toml"

_TMP = None
_TIMES = {}


# ------------------------------------------------------------------ the CLI reference
def _cell(text) -> str:
    from krasovskii._interface.report import md_escape
    return md_escape(text)


def _option_row(action) -> list:
    if action.option_strings:
        name = ", ".join(f"`{o}`" for o in action.option_strings)
        if action.nargs != 0:
            metavar = action.metavar or action.dest.upper()
            name += f" `{metavar}`"
    else:
        name = f"`{action.metavar or action.dest}`"
    default = action.default
    if action.option_strings and action.nargs == 0:
        shown = "off"
    elif default is None or default is argparse.SUPPRESS:
        shown = "required" if not action.option_strings and action.required else "–"
    else:
        shown = f"`{default}`"
    return [name, _cell(action.help or ""), shown]


def cli_reference(parser=None) -> str:
    """The command-line reference as Markdown, generated from the argparse parser."""
    if parser is None:
        from krasovskii._interface.cli import build_parser
        parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    helps = {c.dest: c.help for c in sub._choices_actions}
    out = ["```text", parser.format_usage().strip(), "```", "",
           _cell(parser.description or ""), "", "| command | what it does |", "|---|---|"]
    out += [f"| [`{name}`](#{name}) | {_cell(helps.get(name, ''))} |" for name in sub.choices]
    out += ["", _cell(parser.epilog or ""), ""]
    for name, sp in sub.choices.items():
        out += [f"## `krasovskii {name}` {{ #{name} }}", "", _cell(helps.get(name, "")), ""]
        if sp.description:
            out += [_cell(sp.description), ""]
        out += ["```text", sp.format_usage().strip(), "```", "",
                "| argument | meaning | default |", "|---|---|---|"]
        for action in sp._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            out.append("| " + " | ".join(_option_row(action)) + " |")
        if sp.epilog:
            out += ["", _cell(sp.epilog)]
        out.append("")
    return "\n".join(out)


# ------------------------------------------------------------------ figures
def _make_figures(folder: Path) -> list:
    """Draw every figure the pages show; return their file names."""
    import numpy as np

    from krasovskii import paper
    from krasovskii._interface import figures
    from krasovskii._interface.files import example_path, read_system_file
    from krasovskii._interface.plot import plot_roots
    from krasovskii._judges.spectrum import spectrum
    from krasovskii._tasks.sweep import LMIJudge, stability_intervals
    from krasovskii._tasks.synthesis import synthesize

    made = []

    def timed(name, fun):
        t0 = time.perf_counter()
        fun(folder / name)
        _TIMES[name] = time.perf_counter() - t0
        made.append(name)

    # Example 4.1: Figure 1 as a chart
    s41 = read_system_file(example_path("example_4_1")).system
    a, b = paper.EXAMPLE_4_1["sweep"]
    lmi = stability_intervals(LMIJudge(s41), a, b, tol=1e-5)
    timed("example_4_1_chart.png", lambda p: figures.plot_abscissa_chart(
        s41, a, b, windows=lmi.intervals, degree=0, path=p,
        title="Example 4.1 (Figure 1 as a chart)"))
    # Example 4.2.1: Theorem 1 at r = 1
    s421 = read_system_file(example_path("example_4_2_1")).system
    d421 = synthesize(s421, 1.0)
    timed("example_4_2_1_roots.png", lambda p: plot_roots(
        spectrum(s421.closed_loop(d421.K), 1.0, count=12), path=p,
        title="Example 4.2.1: closed-loop roots", K=d421.K))
    timed("example_4_2_1_sigma.png", lambda p: figures.sigma_figure(
        s421, 1.0, K=d421.K, gamma=d421.gamma, path=p, title="Example 4.2.1, Theorem 1"))
    timed("example_4_2_1_response.png", lambda p: figures.plot_disturbance_response(
        s421, 1.0, d421.K, path=p, title="Example 4.2.1, Theorem 1"))
    # Example 4.2.2: Theorem 2 at r = 1, bands of sampled admissible Deltas
    f422 = read_system_file(example_path("example_4_2_2"))
    d422 = synthesize(f422.system, 1.0, uncertainty=f422.uncertainty)
    timed("example_4_2_2_sigma.png", lambda p: figures.sigma_figure(
        f422.system, 1.0, K=d422.K, gamma=d422.gamma, uncertainty=f422.uncertainty,
        samples=8, path=p, title="Example 4.2.2, Theorem 2"))
    timed("example_4_2_2_response.png", lambda p: figures.plot_disturbance_response(
        f422.system, 1.0, d422.K, uncertainty=f422.uncertainty, samples=8, path=p,
        title="Example 4.2.2, Theorem 2"))
    # the tutorial: an oscillator with fading memory
    tut = read_system_file(TUTORIAL_FILE).system
    timed("tutorial_open_loop_chart.png", lambda p: figures.plot_abscissa_chart(
        tut, 0.05, 6.0, points=300, path=p, title="Oscillator with fading memory, open loop"))
    dt = synthesize(tut, 1.0)
    cl_lmi = stability_intervals(LMIJudge(tut.closed_loop(dt.K)), 0.05, 6.0, tol=1e-3,
                                 grid=60)
    timed("tutorial_closed_loop_chart.png", lambda p: figures.plot_abscissa_chart(
        tut, 0.05, 6.0, K=dt.K, windows=cl_lmi.intervals, points=300, path=p,
        title="Oscillator with fading memory"))
    timed("tutorial_sigma.png", lambda p: figures.sigma_figure(
        tut, 1.0, K=dt.K, gamma=dt.gamma, path=p, title="Oscillator with fading memory"))
    timed("tutorial_response.png", lambda p: figures.plot_disturbance_response(
        tut, 1.0, dt.K, T=12.0, path=p, title="Oscillator with fading memory"))
    del np
    return made


# ------------------------------------------------------------------ mkdocs events
def on_config(config):
    """Document the checked-out tree (src/ first on the path), and let the pages' code
    import docs_helpers (mkdocs restores sys.path after loading this file, so here)."""
    for p in (HERE, SRC):
        if str(p) not in sys.path:
            sys.path.insert(0, str(p))
    import krasovskii
    if Path(krasovskii.__file__).resolve().parent != SRC / "krasovskii":
        raise RuntimeError(f"the docs would document {krasovskii.__file__}, not {SRC}")
    return config


def on_files(files, config):
    """Draw the figures into a temporary folder and add them to the site as figures/*."""
    global _TMP
    from mkdocs.structure.files import File

    _TMP = tempfile.TemporaryDirectory(prefix="krasovskii-docs-")
    folder = Path(_TMP.name)
    for name in _make_figures(folder):
        files.append(File.generated(config, f"figures/{name}", abs_src_path=str(folder / name)))
    return files


def on_page_markdown(markdown, page, config, files):
    if CLI_MARK in markdown:
        markdown = markdown.replace(CLI_MARK, cli_reference())
    if LIMITS_MARK in markdown:
        from krasovskii import limits
        markdown = markdown.replace(LIMITS_MARK, limits.describe())
    return markdown


def on_post_build(config):
    if os.environ.get("KRASOVSKII_DOCS_TIMES"):
        for name, t in _TIMES.items():
            sys.stderr.write(f"  figure {name}: {t:.2f} s\n")
    if _TMP is not None:
        _TMP.cleanup()
