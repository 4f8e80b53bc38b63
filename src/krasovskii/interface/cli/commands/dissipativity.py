"""``krasovskii dissipativity``: the LMIs (33)+(49) of a system or a closed loop."""

from ..arguments import add_common, add_prove, delay, json_matrix, load


def register(sub):
    sp = sub.add_parser("dissipativity", help="dissipativity LMIs (33)+(49) of a system")
    add_common(sp)
    sp.add_argument("--gain", type=json_matrix, metavar="K_JSON",
                    help="analyse the closed loop under u = K x, K as a JSON array")
    add_prove(sp, "the certificate (gamma an upper bound on the L2 gain)")


def run(args):
    from ....tasks.dissipativity import analyze_dissipativity
    sf = load(args)
    system = sf.system
    literals = sf.literals
    if args.gain is not None:
        system = system.closed_loop(args.gain)
        if args.prove:  # the exact closed loop of the file's numbers and the gain
            from ....proofs import closed_loop_model
            literals = closed_loop_model(sf.system, sf.literals, args.gain)
    res = analyze_dissipativity(system, delay(args, sf), supply=sf.supply, solver=args.solver,
                                prove=args.prove, literals=literals)
    return res.to_dict(), str(res)
