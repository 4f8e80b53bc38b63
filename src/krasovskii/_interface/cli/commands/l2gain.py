"""``krasovskii l2gain``: the true L2 gain sup_w sigma_max(G(i w)) of the channel w -> z.

JSON: ``l2_gain`` (inf -> null when not stable), ``peak_frequency`` (null when the
supremum is the limit w -> inf), ``limit_gain`` = sigma_max(D2) (the limit w -> inf),
``stable`` (by the characteristic roots), and the search's details.
"""

import math

from ..arguments import (add_common, add_gain, check_outputs, closed_loop, delay,
                         load, positive, wrote)
from ._common import answer, require_channel


def register(sub):
    sp = sub.add_parser("l2gain", help="true L2 gain sup sigma_max(G(iw)) of w -> z",
                        description="The L2 gain (H-infinity norm) sup_w sigma_max(G(i w)) of "
                                    "the disturbance channel w -> z, open loop or closed loop "
                                    "(--gain / --gain-file), decided stable by the "
                                    "characteristic roots first.")
    add_common(sp, solver=False)
    add_gain(sp)
    sp.add_argument("--gamma", type=positive, metavar="G",
                    help="a certified bound to draw on the plot (default: the gain file's "
                         "gamma, if any)")
    sp.add_argument("--plot", metavar="FILE.png",
                    help="draw sigma_max(G(iw)) over w (log axis) with the L2 gain, the "
                         "floor sigma_max(D2) and gamma as lines (default: no plot)")



def run(args):
    from ...._judges.frequency import l2_gain
    check_outputs(args)
    sf = load(args)
    system, g = closed_loop(args, sf)
    r = delay(args, sf, g)
    require_channel(system, "l2gain", "L2 gain")
    res = l2_gain(system, r)
    stable = res.status not in ("unstable", "stability unknown", "no root verified") and \
        res.abscissa < 0
    gamma = args.gamma if args.gamma is not None else (g.gamma if g is not None else None)
    payload = {"l2_gain": float(res.gain), "peak_frequency": float(res.peak_frequency),
               "limit_gain": float(res.limit), "stable": bool(stable), "status": res.status,
               "spectral_abscissa": float(res.abscissa), "delay": float(r),
               "tail_bound": float(res.tail_bound), "band": float(res.band),
               "evaluations": int(res.evaluations), "gamma": gamma}
    payload, text = answer(res, g, payload)
    if gamma is not None and math.isfinite(res.gain):
        text += (f"\n  gamma {gamma:.6g} {'>=' if gamma >= res.gain else '< (NOT a bound!)'} "
                 f"L2 gain {res.gain:.6g}")
    if args.plot:
        from ...plot import plot_sigma
        if not stable:
            text += "\n  no plot: the L2 gain is infinite (not exponentially stable)"
        else:
            plot_sigma(system, r, res, gamma=gamma, K=None if g is None else g.K,
                       path=args.plot)
            wrote(args.plot, "the sigma plot")
    return payload, text
