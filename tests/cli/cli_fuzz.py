"""Generators of hostile and ordinary command lines and system files, and the harness
that runs one case in-process and judges it.  Used by tests/test_fuzz_cli.py (a bounded
number of cases in CI) and by benchmarks/fuzz_cli.py (thousands, run by hand).

A case is (file text, argv).  Its judgement:

* the exit code is 0 (an answer) or 2 (bad input / a limit), never 1 (internal error) or
  anything else; a hang guard interrupts a case after ``HANG_S`` seconds (exit 130);
* stderr is empty or one line starting ``krasovskii:``;
* with ``--json``, stdout is one JSON object, and a ``stable: true`` (roots) or a certified
  verdict (stability) comes with a complete judge and a negative abscissa.
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import signal
import time

from hypothesis import strategies as st

HANG_S = 30.0


class HangGuard(KeyboardInterrupt):
    """Raised by the alarm: a KeyboardInterrupt, so the CLI boundary lets it through."""


@contextlib.contextmanager
def hang_guard(seconds: float = HANG_S):
    def fire(signum, frame):
        raise HangGuard()
    old = signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


# ----------------------------------------------------------------------- numbers
ORDINARY = st.floats(min_value=-3, max_value=3, allow_nan=False).map(lambda x: round(x, 3))
EXTREME = st.sampled_from([0.0, 1e-300, -1e-300, 1e-12, 1e5, -1e5, 1e12, 1e100, -1e100,
                           1e300, 1e308, -1e308])
TOKENS = st.sampled_from(["nan", "inf", "-inf", "1e400", "true", '"x"', "[]", "[[1]]"])


def _number_text(draw, hostile):
    kind = draw(st.integers(0, 9 if hostile else 59))
    if hostile and kind == 0:
        return draw(TOKENS)
    if kind <= 2:  # hostile files: 3 entries in 10 extreme; ordinary files: 1 in 20
        return repr(draw(EXTREME))
    return repr(draw(ORDINARY))


def _matrix(draw, rows, cols, hostile):
    if hostile and draw(st.integers(0, 19)) == 0:  # a ragged or wrongly shaped matrix
        cols = max(cols + draw(st.sampled_from([-1, 1])), 0)
    return "[" + ", ".join("[" + ", ".join(_number_text(draw, hostile) for _ in range(cols))
                           + "]" for _ in range(rows)) + "]"


BASIS_POOL = ["1", "tau", "tau^2", "sin(12*tau)", "cos(12*tau)", "exp(-tau)", "exp(tau)",
              "exp(-800*tau)", "tau*exp(-2*tau)", "10*exp(tau)*sin(20*tau)",
              "10*exp(tau)*cos(20*tau)"]
HOSTILE_EXPRESSIONS = [
    "+".join(["1"] * 1000) + "+tau",
    "-" * 3000 + "tau",
    "sin(" * 199 + "tau" + ")" * 199,
    "tau**100000", "exp(1e6*tau)", "__import__('os')", "tau.real", "", "1/0", "(" * 500,
    "sin(tau)^13", "cos(" * 9 + "tau" + ")" * 9,
]


@st.composite
def system_file(draw):
    """The text of a system file: mostly well-formed, sometimes hostile."""
    hostile = draw(st.integers(0, 3)) == 0
    n = draw(st.sampled_from([1, 1, 2, 2, 3] + ([0, 40] if hostile else [])))
    lines = ["[system]", f"A1 = {_matrix(draw, n, n, hostile)}"]
    if draw(st.booleans()):
        lines.append(f"A2 = {_matrix(draw, n, n, hostile)}")
    p = draw(st.sampled_from([0, 1, 1, 2]))
    q = draw(st.sampled_from([0, 1, 2]))
    m = draw(st.sampled_from([0, 1, 2])) if q else 0
    if p:
        lines.append(f"B1 = {_matrix(draw, n, p, hostile)}")
    if q:
        lines.append(f"B2 = {_matrix(draw, n, q, hostile)}")
    if m:
        lines.append(f"C1 = {_matrix(draw, m, n, hostile)}")
        lines.append(f"D2 = {_matrix(draw, m, q, hostile)}")
        if p:
            lines.append(f"D1 = {_matrix(draw, m, p, hostile)}")
    kernel = draw(st.sampled_from(["none", "basis", "basis", "expr"]))
    if kernel == "basis":
        basis = draw(st.lists(st.sampled_from(BASIS_POOL), min_size=1, max_size=4, unique=True))
        rho = len(basis)
        lines += ["[kernel]", "basis = " + json.dumps(basis),
                  f"A3 = {_matrix(draw, n, n * rho, hostile)}"]
    elif kernel == "expr":
        pool = BASIS_POOL + (HOSTILE_EXPRESSIONS if hostile else [])
        entries = [[draw(st.sampled_from(pool)) for _ in range(n)] for _ in range(n)]
        lines += ["[kernel]", "A3_tau = " + json.dumps(entries)]
    if m and draw(st.booleans()):
        lines += ["[supply]", 'type = ' + json.dumps(draw(st.sampled_from(
            ["l2", "l2", "passivity", "bogus"])))]
    if hostile and draw(st.integers(0, 4)) == 0:
        depth = draw(st.sampled_from([20, 500]))
        lines.append("X = " + "[" * depth + "1" + "]" * depth)
    if hostile and draw(st.integers(0, 4)) == 0:
        lines.append("[unknown_table]\nfoo = 1")
    return "\n".join(lines) + "\n"


DELAYS = ["0.13", "1", "0.3", "2.5", "0.13", "1", "0.5", "1e-3", "1e5", "1e12", "-1", "nan", "foo",
          "0"]


@st.composite
def command_line(draw, path: str, out_dir: str):
    """argv for one command on the file ``path`` (outputs go to ``out_dir``)."""
    cmd = draw(st.sampled_from(["stability", "roots", "sweep", "dissipativity",
                                "synthesize", "simulate"]))
    argv = [cmd, path]
    if cmd != "sweep":
        argv += ["--delay", draw(st.sampled_from(DELAYS))]
    if cmd == "roots":
        argv += ["--count", draw(st.sampled_from(["1", "6", "12", "100000", "0"]))]
    if cmd == "sweep":
        a = draw(st.sampled_from(["0.01", "0.1", "1"]))
        b = draw(st.sampled_from(["0.5", "2.6", "1e6", "0.05"]))
        argv += ["--from", a, "--to", b, "--judge", draw(st.sampled_from(["lmi", "spectral"]))]
        if draw(st.booleans()):
            argv += ["--tol", draw(st.sampled_from(["1e-3", "1e-17", "0.5"]))]
        if draw(st.booleans()):
            argv += ["--grid", draw(st.sampled_from(["10", "40", "1000000000000"]))]
    if cmd == "simulate":
        argv += ["--until", draw(st.sampled_from(["1", "5", "1e9"]))]
    if cmd in ("dissipativity", "simulate") and draw(st.booleans()):
        argv += ["--gain", draw(st.sampled_from(["[[1, -1]]", "[[1]]", "[1e100]", "x"]))]
    if cmd in ("stability", "sweep", "dissipativity", "synthesize") and \
            draw(st.integers(0, 5)) == 0:
        argv += ["--solver", draw(st.sampled_from(["SCS", "OSQP", "NOPE"]))]
    if cmd == "synthesize" and draw(st.integers(0, 3)) == 0:
        argv += ["--eta1", draw(st.sampled_from(["-1", "0", "2"]))]
    if cmd in ("roots", "sweep", "simulate") and draw(st.integers(0, 9)) == 0:
        argv += ["--plot", draw(st.sampled_from([f"{out_dir}/x.png",
                                                 "/nonexistent/dir/x.png"]))]
    if draw(st.integers(0, 3)):
        argv.append("--json")
    return argv


# ----------------------------------------------------------------------- the harness
def run_case(argv):
    """Run the CLI in-process: (exit code, stdout, stderr, seconds)."""
    from krasovskii._interface.cli import main
    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), hang_guard():
            code = main(argv)
    except HangGuard:
        code = "hang"
    return code, out.getvalue(), err.getvalue(), time.perf_counter() - t0


LIMIT_RE = re.compile(r"the limit [^ ]+ \(([^)]*)\)")


def judge_case(argv, code, out, err):
    """The list of problems with one case's outcome (empty: it passed)."""
    problems = []
    if code not in (0, 2):
        problems.append(f"exit {code}")
    if err and (err.count("\n") != 1 or not err.startswith("krasovskii: ")):
        problems.append(f"stderr is not one line: {err[:200]!r}")
    if code == 0 and "--json" in argv:
        try:
            d = json.loads(out)
        except ValueError:
            problems.append("stdout is not one JSON object")
            return problems
        if argv[0] == "roots" and d.get("stable") is True:
            if not d.get("complete", False) or not d["abscissa"] < 0:
                problems.append("roots: stable without a complete judge")
        if argv[0] == "stability" and d.get("certified"):
            # the LMI certificate is a proof of its own; the spectral judge may be unknown
            # (then the message says so), but never contradict it
            a = d.get("spectral_abscissa")
            if a is None:
                if "spectrum unknown" not in d.get("message", ""):
                    problems.append("stability certified, spectrum missing without a reason")
            elif not a < 0:
                problems.append(f"stability certified with spectral abscissa {a}")
    return problems
