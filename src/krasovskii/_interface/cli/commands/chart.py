"""``krasovskii chart``: a 2-D stability chart over (r, one matrix entry), on Dask."""

from ..arguments import (add_common, add_degree, add_gain, check_output, check_store,
                         degree_policy, gain, load, progress, solver_options, wrote)
from ..dask_options import PLACEMENT_FIELDS, add_dask_options, dask_options


def _chunks(text):
    import argparse
    try:
        a, b = (int(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected two positive integers R,P such as 100,1, got {text!r}") from None
    if a < 1 or b < 1:
        raise argparse.ArgumentTypeError(f"expected two positive integers, got {text!r}")
    return a, b


def register(sub):
    sp = sub.add_parser("chart", help="stability chart over the delay and one matrix entry",
                        description="The spectral abscissa (and the LMI-certified cells) on a "
                                    "grid of delays x values of one matrix entry, computed in "
                                    "chunks on Dask and stored in zarr as they finish; the "
                                    "same command again resumes.")
    add_common(sp, delay=False)
    add_gain(sp)
    sp.add_argument("--delay", required=True, metavar="A:B:N",
                    help="N delays from A to B, both included (required)")
    sp.add_argument("--param", required=True, metavar="'X[i,j]=LO:HI:M'",
                    help="the entry varied, M values from LO to HI: a matrix of the file "
                         "(A1 ... D2) or of the gain K, indices from 0, e.g. "
                         "'A1[0,0]=0.195:0.595:101' or 'K[0,1]=-8:-4:41' (required)")
    sp.add_argument("--judge", choices=("spectral", "lmi", "both"), default="spectral",
                    help="spectral: the characteristic roots; lmi: the LMIs (49)+(52); both "
                         "(default: spectral)")
    add_degree(sp, budget=False)  # as every command: exactly N, or auto up to --max-degree
    sp.add_argument("--out", required=True, metavar="X.zarr",
                    help="the zarr store; the same command again resumes it (required)")
    sp.add_argument("--plot", metavar="X.png", help="draw the chart (default: no plot)")
    sp.add_argument("--chunks", type=_chunks, default=None, metavar="R,P",
                    help="points per chunk along r and along the parameter (default: about "
                         "400 points a chunk for the roots, 50-100 with the LMIs)")
    add_dask_options(sp)


def run(args):
    from ...._studies.chart import chart_study
    from ...._studies.options import StudyOptions
    from ...._studies.spec import parse_delays, parse_param
    check_output(args.plot, "--plot", plot=True)
    check_store(args.out)
    rs = parse_delays(args.delay, "--delay")
    entry, values = parse_param(args.param, "--param")
    sf = load(args)
    g = gain(args, sf.system)
    study = StudyOptions(store=args.out, chunks=args.chunks,
                         fields={"param": "--param", "delays": "--delay", "values": "--param",
                                 "grid": "--delay x --param", "gain": "--gain",
                                 "degree": "--degree", "max_degree": "--max-degree",
                                 "store": "--out", **PLACEMENT_FIELDS},
                         **dask_options(args))
    res = chart_study(sf.system, rs, entry, values, judge=args.judge,
                      gain=None if g is None else g.K, degree=degree_policy(args),
                      solver=solver_options(args), study=study, progress=progress(args))
    payload = res.to_dict()
    text = str(res)
    if args.plot:
        from ...chart_plot import plot_chart
        plot_chart(res.dataset, path=args.plot)
        payload["plot"] = args.plot
        wrote(args.plot, "the chart")
    return payload, text
