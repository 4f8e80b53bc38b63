"""Honest edges of the command line (issue 19).

A command whose quantity does not exist says so in one line and exits 2 (it printed
"0 at w = 0 [no channel]" and exited 0); a limit names the number the user typed (``roots
--count 1000`` said 1001) and the flag it came from.
"""

from __future__ import annotations

import pytest

from krasovskii._interface.cli import main


def _run(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_l2gain_without_a_channel_is_one_line_and_exit_2(capsys):
    code, out, err = _run(capsys, "l2gain", "example_4_1", "--delay", "0.13")
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("krasovskii: error: l2gain: ")
    assert "no disturbance w" in err and "no output z" in err and "no L2 gain" in err
    code, out, err = _run(capsys, "l2gain", "example_4_1", "--delay", "0.13", "--json")
    assert code == 2 and out == ""


def test_l2gain_with_a_channel_still_answers(capsys):
    code, out, err = _run(capsys, "l2gain", "example_4_2_1", "--delay", "1", "--gain",
                          "[[1.7839, -6.3792]]")
    assert code == 0 and out.startswith("L2 gain at r = 1: 0.26777")


@pytest.mark.parametrize("count", [201, 1000])
def test_roots_count_limit_names_the_count_typed(capsys, count):
    code, out, err = _run(capsys, "roots", "example_4_1", "--delay", "0.13", "--count",
                          str(count))
    assert code == 2 and out == ""
    assert err.startswith(f"krasovskii: error: --count: {count} exceeds the limit 200"), err
    assert str(count + 1) not in err


def test_roots_at_the_count_limit_asks_for_no_more_than_the_limit(capsys, monkeypatch):
    """One root more is asked for (a pair is not cut), but never beyond the limit."""
    import krasovskii._judges.spectrum as spectrum_pkg
    asked = []

    class Asked(Exception):
        pass

    def spy(system, r, count=None, **kw):
        asked.append(count)
        raise Asked
    monkeypatch.setattr(spectrum_pkg, "spectrum", spy)
    for count in ("200", "12"):  # the spy's exception ends the command (exit 1)
        assert main(["roots", "example_4_1", "--delay", "0.13", "--count", count]) == 1
    capsys.readouterr()
    assert asked == [200, 13]


def test_the_delay_limit_names_the_flag(capsys):
    code, out, err = _run(capsys, "stability", "example_4_1", "--delay", "20000")
    assert code == 2 and err.startswith("krasovskii: error: --delay: 20000 exceeds the limit")
