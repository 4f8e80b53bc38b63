"""``krasovskii synthesize``: state feedback by Theorem 1, or Theorem 2 with ``--robust``."""

from ..arguments import CLIError, add_common, add_prove, delay, finite, floats, load


def register(sub):
    sp = sub.add_parser("synthesize", help="state-feedback synthesis (Theorem 1 / 2)")
    add_common(sp)
    sp.add_argument("--eta1", type=finite, default=None, metavar="X")
    sp.add_argument("--eta2", type=finite, default=None, metavar="Y")
    sp.add_argument("--eps", type=floats, default=None, metavar="a,b,c")
    sp.add_argument("--tune", action="store_true", help="search the tuning factors and re-certify")
    sp.add_argument("--robust", action="store_true", help="Theorem 2 with the file's [[uncertainty]]")
    add_prove(sp, "gamma an upper bound on the closed loop's L2 gain")


def run(args):
    from ....tasks.synthesis import synthesize
    sf = load(args)
    if args.robust and sf.uncertainty is None:
        raise CLIError("--robust: the file has no [[uncertainty]] blocks")
    res = synthesize(sf.system, delay(args, sf), supply=sf.supply,
                     uncertainty=sf.uncertainty if args.robust else None,
                     eta1=args.eta1, eta2=args.eta2, eps=args.eps, tune=args.tune,
                     solver=args.solver, prove=args.prove, literals=sf.literals)
    return res.to_dict(), str(res)
