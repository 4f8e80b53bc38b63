"""``krasovskii synthesize``: state feedback by Theorem 1, or Theorem 2 with ``--robust``."""

from ..arguments import (CLIError, add_common, add_degree, add_prove, check_outputs,
                         degree_policy, delay, finite, floats, load, progress, solver_options,
                         wrote)
from ._common import gain_proof_verdict


def register(sub):
    sp = sub.add_parser("synthesize", help="state-feedback synthesis (Theorem 1 / 2)",
                        description="Design u = K x by Theorem 1 (or Theorem 2 with --robust), "
                                    "re-certify gamma by the slack-free analysis, and check "
                                    "the closed loop's roots and true L2 gain.  --save writes K "
                                    "for --gain-file.")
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
                         "analysis and redesign, and re-certify (default: off)")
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


def run(args):
    from dataclasses import replace

    from ...._tasks.options import TuningOptions
    from ...._tasks.synthesis import synthesize
    check_outputs(args)
    sf = load(args)
    if args.robust and sf.uncertainty is None:
        raise CLIError("--robust: the file has no [[uncertainty]] blocks")
    # the file's problem (supply, literals); its uncertainty only with --robust
    problem = sf.problem if args.robust else replace(sf.problem, uncertainty=None)
    tuning = TuningOptions(search=bool(args.tune), eta1=args.eta1, eta2=args.eta2,
                           eps=args.eps, multipliers=args.multipliers)
    res = synthesize(problem, delay(args, sf), tune=tuning, solver=solver_options(args),
                     degree=degree_policy(args), prove=bool(args.prove),
                     progress=progress(args))
    payload, text = gain_proof_verdict(res.to_dict()), str(res)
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
