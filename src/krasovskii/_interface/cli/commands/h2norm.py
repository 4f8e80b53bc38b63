"""``krasovskii h2norm``: the exact H2 norm of the channel w -> z, and with ``--lmi`` a
certified upper bound from the Liapunov-Krasovskii functional.

JSON: ``h2_norm`` (null when infinite or undefined), ``h2_error_estimate``, ``stable``
(by the characteristic roots; null when unknown), ``outcome``, ``status``, ``why``; with
``--lmi`` also ``h2_bound`` (null when not certified), ``certified``, ``degree``,
``degrees_tried``, ``degree_history``, ``lmi_status``, ``lmi_message``.
"""

from ..arguments import (add_common, add_degree, add_gain, check_outputs,
                         closed_loop, degree_policy, delay, load, solver_options, wrote)
from ._common import require_channel


def register(sub):
    sp = sub.add_parser("h2norm", help="exact H2 norm of w -> z (and an LMI bound)",
                        description="The H2 norm (1/pi int_0^inf ||G(iw)||_F^2 dw)^(1/2) of "
                                    "the disturbance channel w -> z, open loop or closed loop "
                                    "(--gain / --gain-file), to a relative accuracy of 1e-8 "
                                    "with an error estimate, decided stable by the "
                                    "characteristic roots first (D2 != 0: infinite; unstable: "
                                    "undefined) (JSON: h2_norm, h2_error_estimate, stable, "
                                    "outcome, spectral_abscissa, status, why).")
    add_common(sp)
    add_gain(sp)
    sp.add_argument("--lmi", action="store_true",
                    help="also certify an upper bound sqrt(trace(B2^T P B2)) by the LMIs "
                         "(49), (H4), (H6) at --degree (JSON: h2_bound, certified, degree, "
                         "degrees_tried, lmi_status, lmi_message)")
    add_degree(sp)
    sp.add_argument("--plot", metavar="FILE.png",
                    help="draw ||G(iw)||_F^2 over w with the H2 energy shaded, the exact norm "
                         "and (with --lmi) the certified bound in the legend (default: no "
                         "plot)")



def run(args):
    from ...._judges.frequency.h2 import h2_norm
    check_outputs(args)
    sf = load(args)
    system, g = closed_loop(args, sf)
    r = delay(args, sf, g)
    require_channel(system, "h2norm", "H2 norm")
    res = h2_norm(system, r)
    payload = res.to_dict()
    payload["spectral_abscissa"] = payload.pop("abscissa")
    text = str(res)
    if args.lmi:
        from ...._tasks.h2 import analyze_h2
        lmi = analyze_h2(system, r, solver=solver_options(args), degree=degree_policy(args))
        payload.update({"h2_bound": lmi.h2_bound, "certified": bool(lmi.certified),
                        "degree": int(lmi.degree), "degrees_tried": list(lmi.degrees_tried),
                        "degree_history": list(lmi.degree_history),
                        "decision_variables": int(lmi.decision_variables),
                        "lmi_status": lmi.status.value, "lmi_message": lmi.message})
        text += "\n" + str(lmi)
        if lmi.certified and res.outcome == "ok":
            text += (f"\n  bound / exact - 1 = {lmi.h2_bound / res.h2_norm - 1:.3g}"
                     if res.h2_norm > 0 else "")
    if getattr(args, "plot", None):
        _plot(args, system, r, res, lmi.h2_bound if args.lmi else None, g)
    if g is not None:
        from ._common import gain_lines
        payload["K"] = g.K.tolist()
        text += gain_lines(g)
    return payload, text


def _plot(args, system, r, res, bound, g):
    """``--plot``: the shaded H2 energy (a note on stderr instead when there is none)."""
    import sys
    from ...plot import plot_h2
    if not (res.outcome in ("ok", "inaccurate") and res.h2_norm == res.h2_norm):
        sys.stderr.write(f"krasovskii: --plot: not written, no finite H2 norm to shade "
                         f"({res.outcome}: {res.reason})\n")
        return
    title = None
    if g is not None:
        from ...._display import format_matrix
        title = f"H2 energy of w -> z, closed loop K = {format_matrix(g.K, 5)}"
    plot_h2(system, r, bound=bound, h2=res, path=args.plot, title=title)
    wrote(args.plot, "the H2 plot")
