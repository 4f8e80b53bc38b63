"""``krasovskii certify``: stability windows found by the roots (their imaginary-axis
crossings), sampled by the LMIs at the smallest Legendre degree that reaches them, and
certified where the ball-arithmetic proofs cover every delay."""

from ..arguments import CLIError, add_common, add_prove, count, load, number, positive, progress


def register(sub):
    sp = sub.add_parser("certify", help="stability windows by the roots, each sampled by the "
                                        "LMIs at the smallest degree that reaches it and "
                                        "certified where proved for every delay")
    add_common(sp, delay=False)
    sp.add_argument("--from", dest="a", type=positive, required=True, metavar="A",
                    help="smallest delay of the sweep, > 0 (required)")
    sp.add_argument("--to", dest="b", type=positive, required=True, metavar="B",
                    help="largest delay of the sweep, > A (required)")
    sp.add_argument("--tol", type=positive, default=1e-5, metavar="T",
                    help="a degree is enough when both sampled ends are within T of the "
                         "spectral ones (default: 1e-5)")
    sp.add_argument("--max-degree", type=number(int, lambda v: v >= 0, "a non-negative integer"),
                    default=None, metavar="D", help="highest Legendre degree tried (default: 6)")
    sp.add_argument("--grid", type=count, default=None, metavar="N",
                    help="kept for compatibility and ignored (default: none): the windows are "
                         "found by their crossings, without a grid")
    add_prove(sp, "each window stable for every delay in it -- always done now: 'certified' "
                  "is what the proofs cover",
              keys="JSON per window: sampled, certified, proven, proven_fraction, proof, "
                   "proof_verdict")


def run(args):
    from ...._tasks.certify import certify_windows
    from ..arguments import max_degree
    sf = load(args)
    if args.b <= args.a:
        raise CLIError(f"--to: expected a number greater than --from={args.a:g}, got {args.b:g}")
    res = certify_windows(sf.system, args.a, args.b, tol=args.tol, max_degree=max_degree(args),
                          grid=args.grid, solver=args.solver,
                          progress=progress(args), prove=args.prove, literals=sf.literals)
    return res.to_dict(), str(res)
