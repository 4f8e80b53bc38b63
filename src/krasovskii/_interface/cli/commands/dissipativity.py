"""``krasovskii dissipativity``: the LMIs (33)+(49) of a system or a closed loop."""

from ..arguments import (CLIError, add_common, add_degree, add_gain, add_prove, check_outputs,
                         closed_loop, degree_policy, delay, load, solver_options)
from ._common import answer, gain_proof_verdict, proof_model


def register(sub):
    sp = sub.add_parser("dissipativity", help="dissipativity LMIs (33)+(49) of a system",
                        description="Solve the dissipativity LMIs (33)+(49) for the file's "
                                    "[supply] (default: L2 gain, gamma minimised) at one "
                                    "delay, open loop or closed loop.")
    add_common(sp)
    add_gain(sp)
    add_degree(sp)
    sp.add_argument("--robust", action="store_true",
                    help="robust analysis (Remark 9: (67) with Lemma 6) of the closed loop of "
                         "--gain (or the open loop) for every Delta of the file's "
                         "[[uncertainty]] blocks (default: off, the nominal system)")
    sp.add_argument("--multipliers", choices=("block", "single"), default="block",
                    help="with --robust: Lemma 6 with one multiplier per uncertainty block, or "
                         "the paper's single kappa (default: block)")
    add_prove(sp, "the certificate (gamma an upper bound on the L2 gain)",
              keys="JSON: proved, proof, proof_verdict 'proved' or 'undecided', proof_message")


def run(args):
    from ...._tasks.dissipativity import analyze_dissipativity
    from ...._tasks.options import ProofOptions
    check_outputs(args)
    sf = load(args)
    if args.robust:
        return _run_robust(args, sf)
    system, g = closed_loop(args, sf)
    res = analyze_dissipativity(system, delay(args, sf, g), supply=sf.supply,
                                solver=solver_options(args), degree=degree_policy(args),
                                prove=ProofOptions(bool(args.prove), proof_model(args, sf, g)))
    payload, text = answer(res, g, gain_proof_verdict(res.to_dict()))
    return payload, text


def _run_robust(args, sf):
    """``--robust``: (67) with Lemma 6 for the file's uncertainty, open loop and K given."""
    from ...._tasks.dissipativity import analyze_robust_dissipativity
    from ...._tasks.options import ProofOptions
    from ..arguments import gain
    if sf.uncertainty is None:
        raise CLIError("--robust: the file has no [[uncertainty]] blocks")
    g = gain(args, sf.system)
    res = analyze_robust_dissipativity(sf.system, delay(args, sf, g), sf.uncertainty,
                                       K=None if g is None else g.K, supply=sf.supply,
                                       solver=solver_options(args), degree=degree_policy(args),
                                       multipliers=args.multipliers,
                                       prove=ProofOptions(bool(args.prove), sf.literals))
    return answer(res, g, gain_proof_verdict(res.to_dict()))
