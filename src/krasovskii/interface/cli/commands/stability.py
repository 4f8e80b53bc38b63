"""``krasovskii stability``: the LMIs (49)+(52) at one delay."""

from ..arguments import add_common, add_degree, delay, load, max_degree


def register(sub):
    sp = sub.add_parser("stability", help="stability LMIs (49)+(52) at a delay")
    add_common(sp)
    add_degree(sp)


def run(args):
    from ....tasks.stability import analyze_stability
    sf = load(args)
    res = analyze_stability(sf.system, delay(args, sf), solver=args.solver,
                            degree=args.degree, max_degree=max_degree(args),
                            time_budget=args.time_budget)
    return res.to_dict(), str(res)
