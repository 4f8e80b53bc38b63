"""Every JSON key a ``--help`` text or the README names is in the JSON the command prints.

The help texts name keys as ``(JSON: a, b, c)`` or ``(JSON per window: a, b)``; each such
option has a run below that exercises it, and every key it names must be a key of that
run's ``--json`` object (at any depth: "per window" keys sit in the windows).  A new help
text that names keys without a run here fails the coverage test.  The README's
command-line section names keys too; those are checked against runs of the commands it
describes (issue 19: ``synthesize --help`` promised ``proof_verdict`` and printed
``proof_message`` only).
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[2] / "README.md"

#: (command, option) -> the arguments of a run that exercises the option
RUNS = {
    ("stability", "--prove"): ["stability", "example_4_1", "--delay", "0.13", "--prove"],
    ("roots", "--no-validate"): ["roots", "example_4_1", "--delay", "0.3", "--count", "2"],
    ("sweep", "--prove"): ["sweep", "example_4_1", "--from", "0.1", "--to", "0.2", "--prove"],
    ("certify", "--prove"): ["certify", "example_4_1", "--from", "0.1", "--to", "0.2"],
    ("dissipativity", "--prove"): ["dissipativity", "example_4_2_1", "--delay", "1",
                                   "--gain", "[[1.7839, -6.3792]]", "--prove"],
    ("synthesize", "--prove"): ["synthesize", "example_4_2_1", "--delay", "1", "--prove"],
    ("h2norm", "description"): ["h2norm", "h2_scalar"],
    ("h2norm", "--lmi"): ["h2norm", "h2_scalar", "--lmi", "--degree", "auto"],
    ("synthesize", "--h2"): ["synthesize", "example_4_2_1_h2", "--h2", "--degree", "1"],
}

#: README: the keys its command-line section names, and a run that prints them
README_KEYS = {
    "l2gain": (["l2gain", "example_4_2_1", "--delay", "1", "--gain", "[[1.7839, -6.3792]]"],
               ["l2_gain", "peak_frequency", "limit_gain", "stable"]),
    "roots": (RUNS[("roots", "--no-validate")],
              ["validated", "enclosure_radius", "abscissa_validated", "counted",
               "count_alpha"]),
    "sweep": (["sweep", "example_4_1", "--from", "0.1", "--to", "0.7", "--judge", "spectral"],
              ["crossings", "delay", "frequency", "direction", "roots"]),
    "sweep --prove": (RUNS[("sweep", "--prove")], ["proven", "proven_fraction",
                                                     "proof_verdict"]),
    "certify": (RUNS[("certify", "--prove")],
                ["windows", "spectral", "sampled", "certified", "proven", "proven_fraction",
                 "degree", "decision_variables", "time_s"]),
    "stability --prove": (RUNS[("stability", "--prove")], ["proof_verdict"]),
    "synthesize --prove": (RUNS[("synthesize", "--prove")], ["proof_verdict"]),
}

_KEY_LIST = re.compile(r"JSON[^:()]*:\s*([^)]*)\)")


def help_keys(text: str) -> list:
    """The JSON keys a help text names: ``JSON: a, b 'x' or 'y', per window: c``."""
    keys = []
    for group in _KEY_LIST.findall(" ".join(text.split())):
        for item in group.split(","):
            item = re.sub(r"^\s*per \w+:\s*", "", item.strip())
            m = re.match(r"[a-z][a-z0-9_]*", item)
            if m:
                keys.append(m.group(0))
    return keys


def _named():
    """``{(command, option): keys}`` of every help text that names JSON keys."""
    from krasovskii._interface.cli import build_parser
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    out = {}
    for name, sp in sub.choices.items():
        for where, text in [("description", sp.description), ("epilog", sp.epilog)] + \
                [(a.option_strings[0] if a.option_strings else a.dest, a.help)
                 for a in sp._actions]:
            keys = help_keys(text or "")
            if keys:
                out[(name, where)] = keys
    return out


def all_keys(obj) -> set:
    """Every dict key of a JSON value, at any depth."""
    if isinstance(obj, dict):
        return set(obj) | set().union(*(all_keys(v) for v in obj.values()))
    if isinstance(obj, list):
        return set().union(*(all_keys(v) for v in obj)) if obj else set()
    return set()


_CACHE = {}


def run_json(args) -> dict:
    """The JSON object ``krasovskii ARGS --json`` prints (run in-process, once per args)."""
    key = tuple(args)
    if key not in _CACHE:
        import contextlib
        import io

        from krasovskii._interface.cli import main
        out = io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
            code = main(list(args) + ["--json"])
        assert code == 0, (args, code)
        _CACHE[key] = json.loads(out.getvalue())
    return _CACHE[key]


def test_the_help_parser_reads_the_forms_used():
    assert help_keys("x (default: validate; JSON: validated, enclosure_radius)") == \
        ["validated", "enclosure_radius"]
    assert help_keys("(JSON per window: sampled, proof_verdict)") == ["sampled", "proof_verdict"]
    assert help_keys("(JSON: proofs, per interval: proven, proof_verdict 'proved' or "
                     "'undecided', proof_message)") == \
        ["proofs", "proven", "proof_verdict", "proof_message"]


def test_every_help_text_naming_keys_has_a_run():
    named = _named()
    assert {("synthesize", "--prove"), ("dissipativity", "--prove"),
            ("stability", "--prove")} <= set(named)
    assert set(named) <= set(RUNS), sorted(set(named) - set(RUNS))


@pytest.mark.parametrize("where", sorted(RUNS))
def test_every_key_a_help_text_names_is_printed(where):
    keys = _named()[where]
    printed = all_keys(run_json(RUNS[where]))
    missing = [k for k in keys if k not in printed]
    assert not missing, f"krasovskii {where[0]} {where[1]} --help names {missing}, " \
                        f"not in its --json output"


def test_gain_proofs_have_a_verdict_beside_their_message():
    for where in (("synthesize", "--prove"), ("dissipativity", "--prove")):
        d = run_json(RUNS[where])
        assert d["proved"] is True and d["proof_verdict"] == "proved"
        assert d["proof_message"]  # kept: JSON keys are added, never renamed


@pytest.mark.parametrize("what", sorted(README_KEYS))
def test_every_key_the_readme_names_is_printed(what):
    args, keys = README_KEYS[what]
    text = README.read_text(encoding="utf-8")
    for k in keys:
        assert f"`{k}`" in text, f"README no longer names `{k}`: update README_KEYS"
    printed = all_keys(run_json(args))
    missing = [k for k in keys if k not in printed]
    assert not missing, f"README names {missing} for {what}; --json lacks them"
