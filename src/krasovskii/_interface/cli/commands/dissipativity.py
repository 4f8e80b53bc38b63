"""``krasovskii dissipativity``: the LMIs (33)+(49) of a system or a closed loop."""

from ..arguments import (add_common, add_degree, add_gain, add_prove, check_outputs, closed_loop,
                         degree_policy, delay, load, solver_options)
from ._common import answer, gain_proof_verdict, proof_model


def register(sub):
    sp = sub.add_parser("dissipativity", help="dissipativity LMIs (33)+(49) of a system",
                        description="Solve the dissipativity LMIs (33)+(49) for the file's "
                                    "[supply] (default: L2 gain, gamma minimised) at one "
                                    "delay, open loop or closed loop.")
    add_common(sp)
    add_gain(sp)
    add_degree(sp)
    add_prove(sp, "the certificate (gamma an upper bound on the L2 gain)",
              keys="JSON: proved, proof, proof_verdict 'proved' or 'undecided', proof_message")


def run(args):
    from ...._tasks.dissipativity import analyze_dissipativity
    from ...._tasks.options import ProofOptions
    check_outputs(args)
    sf = load(args)
    system, g = closed_loop(args, sf)
    res = analyze_dissipativity(system, delay(args, sf, g), supply=sf.supply,
                                solver=solver_options(args), degree=degree_policy(args),
                                prove=ProofOptions(bool(args.prove), proof_model(args, sf, g)))
    payload, text = answer(res, g, gain_proof_verdict(res.to_dict()))
    return payload, text
