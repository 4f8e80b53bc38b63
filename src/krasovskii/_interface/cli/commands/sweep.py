"""``krasovskii sweep``: stability intervals in the delay."""

from ..arguments import (CLIError, add_common, add_degree, add_gain, add_prove, check_outputs,
                         closed_loop, count, load, max_degree, positive, progress, wrote)
from ._common import answer, proof_model, render_hints


def register(sub):
    sp = sub.add_parser("sweep", help="stability intervals in the delay",
                        description="Stability intervals in r over [A, B].  --judge "
                                    "spectral: every imaginary-axis crossing of the roots "
                                    "(no grid), the roots counted once per piece between "
                                    "them.  --judge lmi: a coarse grid, then bisection of "
                                    "every change of verdict down to --tol; the intervals are "
                                    "certified at the sampled delays only (--prove proves "
                                    "them) and cut where the roots change stability.")
    add_common(sp, delay=False)
    add_gain(sp)
    sp.add_argument("--from", dest="a", type=positive, required=True, metavar="A",
                    help="smallest delay of the sweep, > 0 (required)")
    sp.add_argument("--to", dest="b", type=positive, required=True, metavar="B",
                    help="largest delay of the sweep, > A (required)")
    sp.add_argument("--judge", choices=("lmi", "spectral"), default="lmi",
                    help="lmi: the LMIs (49)+(52), a certificate at each sampled delay; "
                         "spectral: the imaginary-axis crossings of the characteristic roots "
                         "(default: lmi)")
    sp.add_argument("--tol", type=positive, default=1e-5, metavar="T",
                    help="width of the final bisection brackets (default: 1e-5)")
    sp.add_argument("--grid", type=count, default=None, metavar="N",
                    help="coarse grid points of --judge lmi (default: spacing 0.01, at least "
                         "101 points; the spectral judge needs none)")
    sp.add_argument("--jobs", type=count, default=1, metavar="N",
                    help="worker processes (default: 1, serial)")
    sp.add_argument("--plot", metavar="FILE.png",
                    help="draw the spectral abscissa against r, the LMI-certified windows shaded "
                         "(with --judge lmi) (default: no plot)")
    add_degree(sp)
    add_prove(sp, "each interval stable for every delay in it",
              keys="JSON: proofs, per interval: proven, proven_fraction, proof, proof_verdict")


def run(args):
    from ...._tasks.sweep import make_judge, stability_intervals
    check_outputs(args)
    if args.b <= args.a:
        raise CLIError(f"--to: expected a number greater than --from={args.a:g}, got {args.b:g}")
    if args.judge != "lmi" and args.degree != 0:
        raise CLIError("--degree: only for --judge lmi (the roots never see the added functions)")
    sf = load(args)
    system, g = closed_loop(args, sf)
    # serial sweeps re-check the last certificate at the next delay before solving
    judge = make_judge(system, args.judge, solver=args.solver, degree=args.degree,
                       max_degree=max_degree(args), reuse=args.jobs == 1)
    executor = None
    if args.jobs > 1:
        from concurrent.futures import ProcessPoolExecutor
        executor = ProcessPoolExecutor(args.jobs)
    try:
        res = stability_intervals(judge, args.a, args.b, tol=args.tol, grid=args.grid,
                                  executor=executor, progress=progress(args),
                                  prove=args.prove, literals=proof_model(args, sf, g))
    finally:
        if executor is not None:
            executor.shutdown()
    payload, text = render_hints(res, *answer(res, g))
    if args.plot:  # Figure 1 as a chart: the abscissa itself, the LMI windows shaded
        from ...figures import format_gain, plot_abscissa_chart
        lmi = args.judge == "lmi"
        title = "Spectral abscissa against the delay" + (
            "" if g is None else f", closed loop K = {format_gain(g.K)}")
        deg = payload.get("degree") or 0
        if deg == "auto":  # name the degrees the windows were certified with
            used = sorted(int(k) for k in (payload.get("degrees_used") or {}))
            deg = "auto" + (f" ({', '.join(map(str, used))})" if used else "")
        plot_abscissa_chart(system, res.a, res.b, windows=res.intervals if lmi else None,
                            degree=deg, path=args.plot, title=title)
        wrote(args.plot, "the stability chart")
    return payload, text
