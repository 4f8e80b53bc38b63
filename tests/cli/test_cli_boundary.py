"""The command line's error boundary: one line on stderr and a documented exit code for
every exception, including BaseExceptions from native code."""

import pytest

from krasovskii._interface.cli import main
from krasovskii._interface.cli import commands as cmds
from krasovskii._interface.files import example_path

EX41 = str(example_path("example_4_1"))


class PanicException(BaseException):
    """What pyo3 raises for a Rust panic (Clarabel): a BaseException, not an Exception."""


def _raiser(exc):
    def run(args):
        raise exc
    return run


@pytest.mark.parametrize("exc, code", [
    (PanicException("called `Option::unwrap()` on a `None` value"), 1),
    (RecursionError("maximum recursion depth exceeded"), 1),
    (MemoryError(), 1),
    (ZeroDivisionError("division by zero"), 1),
    (ValueError("some numpy text"), 1),
    (KeyboardInterrupt(), 130),
])
def test_every_exception_is_one_line_and_an_exit_code(monkeypatch, capsys, exc, code):
    monkeypatch.setattr(cmds.COMMANDS["stability"], "run", _raiser(exc))
    assert main(["stability", EX41, "--delay", "0.13"]) == code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("krasovskii: ")
    if code == 1:
        assert type(exc).__name__ in err and "--debug" in err


def test_debug_shows_the_traceback(monkeypatch, capsys):
    monkeypatch.setattr(cmds.COMMANDS["stability"], "run", _raiser(ZeroDivisionError("x")))
    assert main(["stability", EX41, "--delay", "0.13", "--debug"]) == 1
    assert "Traceback" in capsys.readouterr().err


def test_limit_errors_are_bad_input_and_force_lifts_soft_limits(monkeypatch, capsys):
    from krasovskii import limits

    def run(args):
        limits.check("grid_points", 1e9, "--grid")
        return {}, "ran"
    monkeypatch.setattr(cmds.COMMANDS["stability"], "run", run)
    assert main(["stability", EX41, "--delay", "0.13"]) == 2
    err = capsys.readouterr().err
    assert "--grid" in err and "100000" in err and "--force" in err
    assert main(["stability", EX41, "--delay", "0.13", "--force"]) == 0
    assert capsys.readouterr().out.strip() == "ran"


def test_runtime_warnings_do_not_reach_the_user(monkeypatch, capsys):
    import warnings

    def run(args):
        warnings.warn("overflow encountered in exp", RuntimeWarning)
        return {}, "ran"
    monkeypatch.setattr(cmds.COMMANDS["stability"], "run", run)
    assert main(["stability", EX41, "--delay", "0.13"]) == 0
    assert capsys.readouterr().err == ""
