"""``krasovskii simulate``: the time response from an initial history."""

import json

from ..arguments import (CLIError, add_common, add_gain, check_outputs, delay, gain, json_matrix,
                         load, positive, wrote)
from ._common import answer


def register(sub):
    sp = sub.add_parser("simulate", help="time response from an initial history",
                        description="Integrate the system (open loop, or closed loop with "
                                    "--gain) from a constant initial history on [-H, 0], H "
                                    "the longest delay or kernel window edge (H = r for the "
                                    "paper's model); "
                                    "with --gain, u(t - h) = K x(t - h) reads that history; "
                                    "a delayed disturbance w(t - h) is zero for t < h.")
    add_common(sp, solver=False)
    sp.add_argument("--until", type=positive, required=True, metavar="T",
                    help="final time T > 0 (required)")
    add_gain(sp)
    sp.add_argument("--history", type=json_matrix, metavar="JSON",
                    help="constant initial history on [-H, 0] (H: the longest delay or window "
                         "edge), e.g. '[1, -1]' "
                         "(default: all ones)")
    sp.add_argument("--disturbance", metavar="EXPR",
                    help="JSON list of expressions in t, one per disturbance component, "
                         "e.g. '[\"sin(t)\", \"0\"]' (default: w = 0)")
    sp.add_argument("--plot", metavar="FILE.png", help="draw the response: the disturbance on its own panel, x and z, K and r in "
                         "the title; with --gain and a file with [[uncertainty]], a band of 12 "
                         "sampled admissible Delta (default: no plot)")


def run(args):
    import numpy as np
    from ...._judges.simulation import disturbance_from_expressions, simulate
    check_outputs(args)
    sf = load(args)
    g = gain(args, sf.system)
    w = None
    if args.disturbance is not None:
        try:
            exprs = json.loads(args.disturbance)
        except json.JSONDecodeError:
            raise CLIError("--disturbance: expected a JSON list of expressions in t, "
                           "e.g. '[\"sin(t)\", \"0\"]'") from None
        w = disturbance_from_expressions(exprs, q=sf.system.q)
    history = args.history if args.history is not None else np.ones(sf.system.n)
    r = delay(args, sf, g)
    res = simulate(sf.system, r, args.until, K=None if g is None else g.K, history=history, w=w)
    payload, text = answer(res, g)
    if args.plot:  # w, x, u = K x and z each on its own panel; a band of sampled
        # admissible Delta for a closed loop of a file with [[uncertainty]]
        from ...plot import plot_simulation
        plot_simulation(sf.system, r, res, K=None if g is None else g.K, w=w, history=history,
                        uncertainty=sf.uncertainty if g is not None else None, path=args.plot)
        wrote(args.plot, "the response plot")
    return payload, text
