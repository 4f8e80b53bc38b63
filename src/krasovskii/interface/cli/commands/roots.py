"""``krasovskii roots``: the rightmost characteristic roots at one delay."""

from ..arguments import add_common, count, delay, load


def register(sub):
    sp = sub.add_parser("roots", help="rightmost characteristic roots at a delay")
    add_common(sp, solver=False)
    sp.add_argument("--count", type=count, default=6, metavar="K")
    sp.add_argument("--plot", metavar="FILE.png", help="draw the roots in the complex plane")


def run(args):
    from ....judges.spectrum import spectrum
    sf = load(args)
    res = spectrum(sf.system, delay(args, sf), count=args.count)
    if args.plot:
        from ...plot import plot_roots
        plot_roots(res, path=args.plot)
    return res.to_dict(), str(res)
