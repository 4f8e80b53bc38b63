"""``krasovskii simulate``: the time response from an initial history."""

import json

from ..arguments import CLIError, add_common, delay, json_matrix, load, positive


def register(sub):
    sp = sub.add_parser("simulate", help="time response from an initial history")
    add_common(sp, solver=False)
    sp.add_argument("--until", type=positive, required=True, metavar="T")
    sp.add_argument("--gain", type=json_matrix, metavar="K_JSON")
    sp.add_argument("--history", type=json_matrix, metavar="JSON",
                    help="constant initial history, e.g. '[1, -1]' (default: ones)")
    sp.add_argument("--disturbance", metavar="EXPR",
                    help="JSON list of expressions in t, one per disturbance component")
    sp.add_argument("--plot", metavar="FILE.png", help="draw the response")


def run(args):
    import numpy as np
    from ....judges.simulation import disturbance_from_expressions, simulate
    sf = load(args)
    w = None
    if args.disturbance is not None:
        try:
            exprs = json.loads(args.disturbance)
        except json.JSONDecodeError:
            raise CLIError("--disturbance: expected a JSON list of expressions in t, "
                           "e.g. '[\"sin(t)\", \"0\"]'") from None
        w = disturbance_from_expressions(exprs, q=sf.system.q)
    history = args.history if args.history is not None else np.ones(sf.system.n)
    res = simulate(sf.system, delay(args, sf), args.until, K=args.gain, history=history, w=w)
    if args.plot:
        res.plot(path=args.plot)
    return res.to_dict(), str(res)
