"""``krasovskii dissipativity``: the LMIs (33)+(49) of a system or a closed loop."""

from ..arguments import add_common, delay, json_matrix, load


def register(sub):
    sp = sub.add_parser("dissipativity", help="dissipativity LMIs (33)+(49) of a system")
    add_common(sp)
    sp.add_argument("--gain", type=json_matrix, metavar="K_JSON",
                    help="analyse the closed loop under u = K x, K as a JSON array")


def run(args):
    from ....tasks.dissipativity import analyze_dissipativity
    sf = load(args)
    system = sf.system
    if args.gain is not None:
        system = system.closed_loop(args.gain)
    res = analyze_dissipativity(system, delay(args, sf), supply=sf.supply, solver=args.solver)
    return res.to_dict(), str(res)
