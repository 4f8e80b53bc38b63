"""``krasovskii sweep``: stability intervals in the delay."""

from ..arguments import CLIError, add_common, add_prove, count, load, positive


def register(sub):
    sp = sub.add_parser("sweep", help="stability intervals in the delay")
    add_common(sp, delay=False)
    sp.add_argument("--from", dest="a", type=positive, required=True, metavar="A")
    sp.add_argument("--to", dest="b", type=positive, required=True, metavar="B")
    sp.add_argument("--judge", choices=("lmi", "spectral"), default="lmi")
    sp.add_argument("--tol", type=positive, default=1e-5, metavar="T")
    sp.add_argument("--grid", type=count, default=None, metavar="N",
                    help="coarse grid points (default: spacing 0.01)")
    sp.add_argument("--jobs", type=count, default=1, metavar="N",
                    help="worker processes (default 1: serial)")
    sp.add_argument("--plot", metavar="FILE.png", help="draw the stability diagram")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_prove(sp, "each interval stable for every delay in it")


def run(args):
    from ....tasks.sweep import make_judge, stability_intervals
    sf = load(args)
    if args.b <= args.a:
        raise CLIError(f"--to: expected a number greater than --from={args.a:g}, got {args.b:g}")
    judge = make_judge(sf.system, args.judge, solver=args.solver)
    executor = None
    if args.jobs > 1:
        from concurrent.futures import ProcessPoolExecutor
        executor = ProcessPoolExecutor(args.jobs)
    try:
        res = stability_intervals(judge, args.a, args.b, tol=args.tol, grid=args.grid,
                                  executor=executor,
                                  progress=not (args.json or args.no_progress),
                                  prove=args.prove, literals=sf.literals)
    finally:
        if executor is not None:
            executor.shutdown()
    if args.plot:
        from ...plot import plot_stability_diagram
        plot_stability_diagram(sf.system, res, path=args.plot)
    return res.to_dict(), str(res)
