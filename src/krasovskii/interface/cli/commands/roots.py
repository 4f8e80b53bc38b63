"""``krasovskii roots``: the rightmost characteristic roots at one delay."""

from ..arguments import add_common, count, delay, load


def register(sub):
    sp = sub.add_parser("roots", help="rightmost characteristic roots at a delay")
    add_common(sp, solver=False)
    sp.add_argument("--count", type=count, default=6, metavar="K")
    sp.add_argument("--plot", metavar="FILE.png", help="draw the roots in the complex plane")
    sp.add_argument("--no-validate", action="store_true",
                    help="skip the proof of each root on the exact characteristic equation "
                         "(JSON: validated, enclosure_radius, abscissa_validated)")


def run(args):
    from ....judges.spectrum import spectrum
    sf = load(args)
    r = delay(args, sf)
    exact = None
    if not args.no_validate:  # the file's exact numbers, when the model can be made exact
        from ....proofs import characteristic_data
        exact = characteristic_data(sf.system, r, sf.literals)
    res = spectrum(sf.system, r, count=args.count, validate=not args.no_validate, exact=exact)
    if args.plot:
        from ...plot import plot_roots
        plot_roots(res, path=args.plot)
    return res.to_dict(), str(res)
