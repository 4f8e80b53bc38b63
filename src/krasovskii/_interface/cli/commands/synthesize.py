"""``krasovskii synthesize``: state feedback by Theorem 1, or Theorem 2 with ``--robust``."""

from ..arguments import (CLIError, add_common, add_degree, add_prove, check_outputs,
                         degree_policy, delay, finite, floats, load, positive, progress,
                         solver_options, wrote)
from ._common import gain_proof_verdict


def register(sub):
    sp = sub.add_parser("synthesize", help="state-feedback synthesis (Theorem 1 / 2)",
                        description="Design u = K x by Theorem 1 (or Theorem 2 with --robust), "
                                    "re-certify gamma by the slack-free analysis, and check "
                                    "the closed loop's roots and true L2 gain.  --save writes K "
                                    "for --gain-file.  With --json, solver_calls is the number "
                                    "of SDP solves made and phase_times_s the seconds of each "
                                    "phase (floors, setup, design, tuning, analysis, judges, "
                                    "proof, other, total; degree_search spans the phases of "
                                    "--degree auto).")
    add_common(sp)
    sp.add_argument("--eta1", type=finite, default=None, metavar="X",
                    help="tuning factor eta1 of (23) (default: 1, as in the paper)")
    sp.add_argument("--eta2", type=finite, default=None, metavar="Y",
                    help="tuning factor eta2 of (23) (default: 0)")
    sp.add_argument("--eps", type=floats, default=None, metavar="a,b,c",
                    help="tuning factors epsilon of (23), one per basis function "
                         "(default: all 0)")
    sp.add_argument("--tune", action="store_true",
                    help="search the tuning factors (Nelder-Mead, 40 solves) then alternate "
                         "analysis and redesign, and re-certify; with --degree auto the "
                         "search is 12 solves at the first degree and each later degree "
                         "starts from the best gain so far (default: off)")
    sp.add_argument("--robust", action="store_true",
                    help="Theorem 2 with the file's [[uncertainty]] blocks (default: off, "
                         "Theorem 1)")
    sp.add_argument("--save", metavar="K.json",
                    help="write K, gamma and the delay to a JSON file for --gain-file "
                         "(default: not written)")
    add_degree(sp)
    sp.add_argument("--multipliers", choices=("block", "single"), default="block",
                    help="Lemma 6 with one multiplier per uncertainty block, or the paper's "
                         "single kappa (default: block)")
    add_prove(sp, "gamma an upper bound on the closed loop's L2 gain",
              keys="JSON: proved, proof, proof_verdict 'proved' or 'undecided', proof_message")
    sp.add_argument("--output-feedback", action="store_true",
                    help="observer-based output feedback u = K x^: K by Theorem 1, the "
                         "estimator of the file's [measurement] ('estimate'), and the loop "
                         "of plant and observer (2n states) judged by its roots, its true L2 "
                         "gain and its own certificate (33)+(49); prints K, L, "
                         "closed_loop_abscissa, l2_gain with --json (default: off)")
    sp.add_argument("--gain-bound", type=positive, default=None, metavar="KAPPA",
                    help="with --output-feedback: keep the estimator's ||L||_2 < KAPPA "
                         "(default: no bound)")
    sp.add_argument("--plot", metavar="FILE.png",
                    help="with --output-feedback: draw a simulation of the 2n-state loop, "
                         "each state with its estimate on a panel, the error on a log panel "
                         "(plant history 1, estimate 0, a unit pulse on every w) (default: no "
                         "plot)")
    sp.add_argument("--h2", action="store_true",
                    help="design K minimising the certified H2 bound of w -> z instead of "
                         "gamma (needs D2 = 0; --tune, --eta1, --eta2, --eps, --degree apply; "
                         "JSON: K, h2_bound, h2_bound_design, closed_loop_h2_norm, "
                         "closed_loop_abscissa, certified) (default: off, L2)")


def run(args):
    from dataclasses import replace

    if args.output_feedback:
        return _output_feedback(args)
    if args.gain_bound is not None:
        raise CLIError("--gain-bound: only with --output-feedback (or 'estimate')")
    if getattr(args, "plot", None):
        raise CLIError("--plot: only with --output-feedback (the closed loop's response: "
                       "'simulate --gain-file K.json --plot FILE.png')")

    from ...._tasks.meter import metered
    from ...._tasks.options import TuningOptions
    from ...._tasks.synthesis import synthesize
    check_outputs(args)
    sf = load(args)
    if args.h2:
        return _run_h2(args, sf)
    if args.robust and sf.uncertainty is None:
        raise CLIError("--robust: the file has no [[uncertainty]] blocks")
    # the file's problem (supply, literals); its uncertainty only with --robust
    problem = sf.problem if args.robust else replace(sf.problem, uncertainty=None)
    tuning = TuningOptions(search=bool(args.tune), eta1=args.eta1, eta2=args.eta2,
                           eps=args.eps, multipliers=args.multipliers)
    with metered() as meter:  # JSON solver_calls (SDP solves), phase_times_s (seconds)
        res = synthesize(problem, delay(args, sf), tune=tuning, solver=solver_options(args),
                         degree=degree_policy(args), prove=bool(args.prove),
                         progress=progress(args))
    payload, text = gain_proof_verdict(res.to_dict()), str(res)
    payload.update(meter.to_dict())
    if args.save and res.K is None:  # an infeasible design is an answer, not an error
        import sys
        sys.stderr.write(f"krasovskii: --save: nothing written, no gain ({res.message})\n")
    elif args.save:
        from ...._errors import SystemFileError
        from ...gain_file import write_gain_file
        try:
            write_gain_file(args.save, res, source=str(sf.source))
        except SystemFileError as exc:
            raise CLIError(f"--save: {exc}") from None
        wrote(args.save, "the gain")
        payload["saved"] = str(args.save)
    return payload, text


def _run_h2(args, sf):
    """``synthesize --h2``: :func:`~krasovskii._tasks.h2.synthesize_h2` (nominal, no proof)."""
    from ...._tasks.h2 import synthesize_h2
    from ...._tasks.options import TuningOptions
    for flag, on in (("--robust", args.robust), ("--prove", args.prove)):
        if on:
            raise CLIError(f"{flag}: not available with --h2 (the H2 design is nominal and "
                           "its bound is certified in float64, not proved)")
    tuning = TuningOptions(search=bool(args.tune), eta1=args.eta1, eta2=args.eta2,
                           eps=args.eps)
    res = synthesize_h2(sf.problem, delay(args, sf), tune=tuning, solver=solver_options(args),
                        degree=degree_policy(args))
    payload, text = res.to_dict(), str(res)
    if args.save and res.K is None:
        import sys
        sys.stderr.write(f"krasovskii: --save: nothing written, no gain ({res.message})\n")
    elif args.save:
        from ...._errors import SystemFileError
        from ...gain_file import write_gain_file
        try:
            write_gain_file(args.save, res.K, delay=res.r, source=str(sf.source),
                            h2_bound=res.h2_bound, certified=bool(res.certified),
                            equations=res.equations)
        except SystemFileError as exc:
            raise CLIError(f"--save: {exc}") from None
        wrote(args.save, "the gain")
        payload["saved"] = str(args.save)
    return payload, text


def _output_feedback(args):
    """``--output-feedback``: u = K x^ from Theorem 1 and the estimator, the 2n loop judged."""
    from ...._tasks.options import TuningOptions
    from ...._tasks.output_feedback import design_output_feedback
    for flag, given in (("--robust", args.robust), ("--prove", args.prove),
                        ("--save", args.save), ("--h2", getattr(args, "h2", False))):
        if given:
            raise CLIError(f"{flag}: not available with --output-feedback")
    check_outputs(args)
    sf = load(args)
    if sf.measurement is None:
        raise CLIError("--output-feedback: the file has no [measurement] table (the measured "
                       "output y: C1, C2, C3, D2, shaped as z's); add one")
    tuning = TuningOptions(search=bool(args.tune), eta1=args.eta1, eta2=args.eta2,
                           eps=args.eps, multipliers=args.multipliers)
    res = design_output_feedback(sf.problem, delay(args, sf), solver=solver_options(args),
                                 degree=degree_policy(args), tune=tuning,
                                 gain_bound=args.gain_bound)
    if args.plot:
        if res.loop is None:
            import sys
            sys.stderr.write("krasovskii: --plot: not written, the design gave no loop\n")
        else:
            from ...plot import plot_estimate
            plot_estimate(res, path=args.plot)
            wrote(args.plot, "the estimate plot")
    return res.to_dict(), str(res)
