"""``krasovskii estimate``: an H-infinity estimator of the file's ``[measurement]`` (issue 18).

The design L minimises the certified L2 gain from w to z - z^ by the LMIs (49)+(E5)
(``docs/pages/estimators.md``); the error system is judged by its characteristic roots
and its true L2 gain.  ``--json`` prints ``L``, ``gamma``, ``certified``,
``error_abscissa``, ``error_l2_gain``, ``degree`` and the design's details.
"""

from ..arguments import (CLIError, add_common, add_degree, check_outputs, degree_policy, delay,
                         load, positive, solver_options, wrote)


def register(sub):
    sp = sub.add_parser("estimate", help="H-infinity estimator of the [measurement] (issue 18)",
                        description="Design the gain L of the estimator x^' = A1 x^ + "
                                    "A2 x^(t-r) + int A3~ x^ + B1 u + L (y - y^) minimising "
                                    "the certified L2 gain from w to z - z^ (LMIs (49)+(E5)), "
                                    "re-certify it by the slack-free analysis of the error "
                                    "system, and check the error system's roots and true L2 "
                                    "gain.  The file needs a [measurement] table (C1, C2, C3, "
                                    "D2 of y).  With --json: L, gamma, certified, "
                                    "error_abscissa, error_l2_gain, degree and more.")
    add_common(sp)
    add_degree(sp)
    sp.add_argument("--tune", action="store_true",
                    help="search the tuning factors (Nelder-Mead, 40 solves) then alternate "
                         "analysis and redesign with matrix factors (default: off)")
    sp.add_argument("--gain-bound", type=positive, default=None, metavar="KAPPA",
                    help="keep ||L||_2 < KAPPA (LMI (E8)); without measurement noise the best "
                         "gamma is often reached only as L grows without bound (default: no "
                         "bound)")
    sp.add_argument("--plot", metavar="FILE.png",
                    help="draw a simulation of the plant (u = 0) and the estimator: each state "
                         "with its estimate on a panel, the error on a log panel (plant "
                         "history 1, estimate 0, a unit pulse on every w) (default: no plot)")


def run(args):
    from ...._tasks.estimator import design_estimator
    check_outputs(args)
    sf = load(args)
    if sf.measurement is None:
        raise CLIError("estimate: the file has no [measurement] table (the measured output "
                       "y: C1, C2, C3, D2, shaped as z's); add one")
    res = design_estimator(sf.problem, delay(args, sf), solver=solver_options(args),
                           degree=degree_policy(args), tune=bool(args.tune),
                           gain_bound=args.gain_bound)
    if getattr(args, "plot", None):
        if res.L is None:
            import sys
            sys.stderr.write("krasovskii: --plot: not written, the design gave no L\n")
        else:
            from ...plot import plot_estimate
            plot_estimate(res, sf.problem, path=args.plot)
            wrote(args.plot, "the estimate plot")
    return res.to_dict(), str(res)
