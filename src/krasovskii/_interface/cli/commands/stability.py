"""``krasovskii stability``: the LMIs (49)+(52) at one delay, open or closed loop."""

from ..arguments import (add_common, add_degree, add_gain, add_prove, check_outputs, closed_loop,
                         degree_policy, delay, load, solver_options)
from ._common import answer, proof_model, render_hints


def register(sub):
    sp = sub.add_parser("stability", help="stability LMIs (49)+(52) at a delay",
                        description="Solve the stability LMIs (49)+(52) at one delay, re-check "
                                    "the certificate in float64, and compare with the "
                                    "characteristic roots.")
    add_common(sp)
    add_gain(sp)
    add_degree(sp)
    add_prove(sp, "stable, unstable or undecided")


def run(args):
    from ...._tasks.options import ProofOptions
    from ...._tasks.stability import analyze_stability
    check_outputs(args)
    sf = load(args)
    system, g = closed_loop(args, sf)
    res = analyze_stability(system, delay(args, sf, g), solver=solver_options(args),
                            degree=degree_policy(args),
                            prove=ProofOptions(bool(args.prove), proof_model(args, sf, g)))
    return render_hints(res, *answer(res, g))
