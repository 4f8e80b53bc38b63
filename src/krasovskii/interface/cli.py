"""The ``krasovskii`` command line.

Every command prints a readable table, or with ``--json`` exactly one JSON object on
stdout.  Bad input gives a one-line ``krasovskii: error: ...`` on stderr and exit code 2;
never a traceback.
"""

from __future__ import annotations

import os

# The matrices here are small: a multi-threaded BLAS only adds synchronisation cost (20x
# on a loaded 2-core machine).  Set before numpy is first imported; a user's explicit
# setting wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402

__all__ = ["main", "build_parser"]


class CLIError(Exception):
    """A usage error detected after parsing (bad flag value)."""


def _number(kind, check, expected):
    """An argparse converter: ``kind(text)`` that must satisfy ``check`` (argparse prefixes
    the message with the flag's name)."""
    def conv(text):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected {'an integer' if kind is int else 'a number'}, got {text!r}") from None
        if not check(v):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return v
    return conv


_positive = _number(float, lambda v: math.isfinite(v) and v > 0, "a positive finite number")
_finite = _number(float, math.isfinite, "a finite number")
_count = _number(int, lambda v: v >= 1, "a positive integer")


def _json_matrix(flag):
    def conv(text):
        try:
            v = json.loads(text)
        except json.JSONDecodeError:
            raise argparse.ArgumentTypeError(
                f"expected a JSON array such as '[[1.7839, -6.3792]]', got {text!r}") from None
        if not isinstance(v, (list, int, float)) or isinstance(v, bool):
            raise argparse.ArgumentTypeError(f"expected a JSON array, got {text!r}")
        return v
    return conv


def _floats(flag):
    def conv(text):
        try:
            vals = [float(x) for x in text.split(",") if x.strip()]
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected comma-separated numbers such as 0,0.5,0, got {text!r}") from None
        if not vals or not all(math.isfinite(v) for v in vals):
            raise argparse.ArgumentTypeError(f"expected finite numbers, got {text!r}")
        return vals
    return conv


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.exit(2, f"krasovskii: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="krasovskii", description=(
        "Linear time-delay systems with distributed delays: Liapunov-Krasovskii LMIs "
        "(Feng & Nguang) checked against characteristic roots and simulation."))
    from .. import __version__
    p.add_argument("--version", action="version", version=f"krasovskii {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    def common(sp, delay=True, solver=True):
        sp.add_argument("file", metavar="FILE", help="TOML system file")
        if delay:
            sp.add_argument("--delay", type=_positive, metavar="R",
                            help="the delay r > 0 (default: [analysis] delay of the file)")
        if solver:
            sp.add_argument("--solver", default="CLARABEL", metavar="NAME",
                            help="SDP solver: CLARABEL (default), SCS, or any solver cvxpy has")
        sp.add_argument("--json", action="store_true", help="print one JSON object")

    sp = sub.add_parser("stability", help="stability LMIs (49)+(52) at a delay")
    common(sp)
    sp = sub.add_parser("roots", help="rightmost characteristic roots at a delay")
    common(sp, solver=False)
    sp.add_argument("--count", type=_count, default=6, metavar="K")
    sp.add_argument("--plot", metavar="FILE.png", help="draw the roots in the complex plane")
    sp = sub.add_parser("sweep", help="stability intervals in the delay")
    common(sp, delay=False)
    sp.add_argument("--from", dest="a", type=_positive, required=True, metavar="A")
    sp.add_argument("--to", dest="b", type=_positive, required=True, metavar="B")
    sp.add_argument("--judge", choices=("lmi", "spectral"), default="lmi")
    sp.add_argument("--tol", type=_positive, default=1e-5, metavar="T")
    sp.add_argument("--grid", type=_count, default=None, metavar="N",
                    help="coarse grid points (default: spacing 0.01)")
    sp.add_argument("--jobs", type=_count, default=1, metavar="N",
                    help="worker processes (default 1: serial)")
    sp.add_argument("--plot", metavar="FILE.png", help="draw the stability diagram")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")
    sp = sub.add_parser("dissipativity", help="dissipativity LMIs (33)+(49) of a system")
    common(sp)
    sp.add_argument("--gain", type=_json_matrix("--gain"), metavar="K_JSON",
                    help="analyse the closed loop under u = K x, K as a JSON array")
    sp = sub.add_parser("synthesize", help="state-feedback synthesis (Theorem 1 / 2)")
    common(sp)
    sp.add_argument("--eta1", type=_finite, default=None, metavar="X")
    sp.add_argument("--eta2", type=_finite, default=None, metavar="Y")
    sp.add_argument("--eps", type=_floats("--eps"), default=None, metavar="a,b,c")
    sp.add_argument("--tune", action="store_true", help="search the tuning factors and re-certify")
    sp.add_argument("--robust", action="store_true", help="Theorem 2 with the file's [[uncertainty]]")
    sp = sub.add_parser("simulate", help="time response from an initial history")
    common(sp, solver=False)
    sp.add_argument("--until", type=_positive, required=True, metavar="T")
    sp.add_argument("--gain", type=_json_matrix("--gain"), metavar="K_JSON")
    sp.add_argument("--history", type=_json_matrix("--history"), metavar="JSON",
                    help="constant initial history, e.g. '[1, -1]' (default: ones)")
    sp.add_argument("--disturbance", metavar="EXPR",
                    help="JSON list of expressions in t, one per disturbance component")
    sp.add_argument("--plot", metavar="FILE.png", help="draw the response")
    sp = sub.add_parser("reproduce", help="the paper's Section 4, paper vs ours")
    sp.add_argument("--json", action="store_true")
    sp.add_argument("--report", metavar="DIR", help="write a Markdown report with figures")
    sp.add_argument("--quick", action="store_true", help="skip the slow tuned designs")
    return p


def _load(args):
    from .files import read_system_file
    return read_system_file(args.file)


def _delay(args, sf):
    r = getattr(args, "delay", None)
    if r is None:
        r = sf.delay
    if r is None:
        raise CLIError("--delay: required (the file has no [analysis] delay)")
    return r


def cmd_stability(args):
    from ..tasks.stability import analyze_stability
    sf = _load(args)
    res = analyze_stability(sf.system, _delay(args, sf), solver=args.solver)
    return res.to_dict(), str(res)


def cmd_roots(args):
    from ..judges.spectrum import spectrum
    sf = _load(args)
    res = spectrum(sf.system, _delay(args, sf), count=args.count)
    if args.plot:
        from .plot import plot_roots
        plot_roots(res, path=args.plot)
    return res.to_dict(), str(res)


def cmd_sweep(args):
    from ..tasks.sweep import make_judge, stability_intervals
    sf = _load(args)
    if args.b <= args.a:
        raise CLIError(f"--to: expected a number greater than --from={args.a:g}, got {args.b:g}")
    judge = make_judge(sf.system, args.judge, solver=args.solver)
    executor = None
    if args.jobs > 1:
        from concurrent.futures import ProcessPoolExecutor
        executor = ProcessPoolExecutor(args.jobs)
    try:
        res = stability_intervals(judge, args.a, args.b, tol=args.tol, grid=args.grid,
                                  executor=executor,
                                  progress=not (args.json or args.no_progress))
    finally:
        if executor is not None:
            executor.shutdown()
    if args.plot:
        from .plot import plot_stability_diagram
        plot_stability_diagram(sf.system, res, path=args.plot)
    return res.to_dict(), str(res)


def cmd_dissipativity(args):
    from ..tasks.dissipativity import analyze_dissipativity
    sf = _load(args)
    system = sf.system
    if args.gain is not None:
        system = system.closed_loop(args.gain)
    res = analyze_dissipativity(system, _delay(args, sf), supply=sf.supply, solver=args.solver)
    return res.to_dict(), str(res)


def cmd_synthesize(args):
    from ..tasks.synthesis import synthesize
    sf = _load(args)
    if args.robust and sf.uncertainty is None:
        raise CLIError("--robust: the file has no [[uncertainty]] blocks")
    res = synthesize(sf.system, _delay(args, sf), supply=sf.supply,
                     uncertainty=sf.uncertainty if args.robust else None,
                     eta1=args.eta1, eta2=args.eta2, eps=args.eps, tune=args.tune,
                     solver=args.solver)
    return res.to_dict(), str(res)


def cmd_simulate(args):
    import numpy as np
    from ..judges.simulation import disturbance_from_expressions, simulate
    sf = _load(args)
    w = None
    if args.disturbance is not None:
        try:
            exprs = json.loads(args.disturbance)
        except json.JSONDecodeError:
            raise CLIError("--disturbance: expected a JSON list of expressions in t, "
                           "e.g. '[\"sin(t)\", \"0\"]'") from None
        w = disturbance_from_expressions(exprs, q=sf.system.q)
    history = args.history if args.history is not None else np.ones(sf.system.n)
    res = simulate(sf.system, _delay(args, sf), args.until, K=args.gain, history=history, w=w)
    if args.plot:
        res.plot(path=args.plot)
    return res.to_dict(), str(res)


def cmd_reproduce(args):
    from .reproduce import reproduce
    rep = reproduce(report_dir=args.report, quick=args.quick, progress=not args.json)
    return rep.to_dict(), str(rep)


_COMMANDS = {"stability": cmd_stability, "roots": cmd_roots, "sweep": cmd_sweep,
             "dissipativity": cmd_dissipativity, "synthesize": cmd_synthesize,
             "simulate": cmd_simulate, "reproduce": cmd_reproduce}


def main(argv=None) -> int:
    """Entry point of the ``krasovskii`` command."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # usage errors (already printed as one line) and --help
        return int(exc.code or 0)
    if not args.command:
        parser.print_help()
        return 2
    from ..errors import KrasovskiiError
    try:
        payload, text = _COMMANDS[args.command](args)
    except (KrasovskiiError, CLIError, ValueError) as exc:
        msg = " ".join(str(exc).split())
        sys.stderr.write(f"krasovskii: error: {msg}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("krasovskii: interrupted\n")
        return 130
    if getattr(args, "json", False):
        from .files import to_json
        sys.stdout.write(to_json(payload) + "\n")
    else:
        sys.stdout.write(text + "\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
