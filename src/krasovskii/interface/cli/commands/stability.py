"""``krasovskii stability``: the LMIs (49)+(52) at one delay."""

from ..arguments import add_common, add_prove, delay, load


def register(sub):
    sp = sub.add_parser("stability", help="stability LMIs (49)+(52) at a delay")
    add_common(sp)
    add_prove(sp, "stable, unstable or undecided")


def run(args):
    from ....tasks.stability import analyze_stability
    sf = load(args)
    res = analyze_stability(sf.system, delay(args, sf), solver=args.solver,
                            prove=args.prove, literals=sf.literals)
    return res.to_dict(), str(res)
