"""``krasovskii roots``: the rightmost characteristic roots at one delay."""

from ..arguments import (add_common, add_gain, check_outputs, closed_loop, count, delay, load,
                         wrote)
from ._common import answer, proof_model


def register(sub):
    sp = sub.add_parser("roots", help="rightmost characteristic roots at a delay",
                        description="The rightmost characteristic roots (Chebyshev collocation "
                                    "refined by Newton on the exact characteristic equation), "
                                    "open loop or closed loop.  Conjugate pairs are never cut: "
                                    "K roots, or K + 1 when the K-th root has its partner next.")
    add_common(sp, solver=False)
    add_gain(sp)
    sp.add_argument("--count", type=count, default=6, metavar="K",
                    help="how many roots, rightmost first, whole conjugate pairs (default: 6)")
    sp.add_argument("--plot", metavar="FILE.png",
                    help="draw the roots in the complex plane (default: no plot)")
    sp.add_argument("--no-validate", action="store_true",
                    help="skip the proof of each root on the exact characteristic equation "
                         "(default: validate; JSON: validated, enclosure_radius, "
                         "abscissa_validated, unvalidated)")


def whole_pairs(res, k: int):
    """The first ``k`` roots of ``res``, plus the partner of a cut conjugate pair.

    ``res`` must hold at least ``k + 1`` roots when available (its pairs are adjacent,
    positive imaginary part first).
    """
    from dataclasses import replace

    z = res.roots
    take = min(k, len(z))
    if 0 < take < len(z) and z[take - 1].imag > 0 and abs(z[take] - z[take - 1].conjugate()) <= \
            1e-8 * max(1.0, abs(z[take])):
        take += 1
    return replace(res, roots=z[:take], residuals=res.residuals[:take])


def run(args):
    from .... import _limits as limits
    from ...._judges.spectrum import spectrum
    limits.check("root_count", args.count, "--count")  # the count typed, before any work
    check_outputs(args)
    sf = load(args)
    system, g = closed_loop(args, sf)
    r = delay(args, sf, g)
    # one root more is asked for, within the limit, so that a conjugate pair is not cut
    # (at the limit itself the last pair may be)
    asked = min(args.count + 1, int(limits.value("root_count")))
    res = whole_pairs(spectrum(system, r, count=asked), args.count)
    if not args.no_validate:  # on the file's exact numbers, when the model can be made exact
        from ...._judges.spectrum.validate import validated_result
        from ...._proofs import characteristic_data
        res = validated_result(system, res, characteristic_data(system, r,
                                                                proof_model(args, sf, g)))
    payload, text = answer(res, g)
    if args.plot:
        from ...plot import plot_roots
        plot_roots(res, path=args.plot, K=None if g is None else g.K)
        wrote(args.plot, "the roots plot")
    return payload, text
