"""``krasovskii dissipativity``: the LMIs (33)+(49) of a system or a closed loop."""

from ..arguments import add_common, add_degree, delay, json_matrix, load, max_degree


def register(sub):
    sp = sub.add_parser("dissipativity", help="dissipativity LMIs (33)+(49) of a system")
    add_common(sp)
    sp.add_argument("--gain", type=json_matrix, metavar="K_JSON",
                    help="analyse the closed loop under u = K x, K as a JSON array")
    add_degree(sp)


def run(args):
    from ....tasks.dissipativity import analyze_dissipativity
    sf = load(args)
    system = sf.system
    if args.gain is not None:
        system = system.closed_loop(args.gain)
    res = analyze_dissipativity(system, delay(args, sf), supply=sf.supply, solver=args.solver,
                                degree=args.degree, max_degree=max_degree(args),
                                time_budget=args.time_budget)
    return res.to_dict(), str(res)
