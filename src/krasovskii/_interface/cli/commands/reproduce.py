"""``krasovskii reproduce``: the paper's Section 4, paper vs ours."""

from ..arguments import add_output_options, check_outputs, progress, wrote


def register(sub):
    sp = sub.add_parser("reproduce", help="the paper's Section 4, paper vs ours",
                        description="Run the paper's Examples 4.1, 4.2.1 and 4.2.2 and print "
                                    "the paper's numbers next to ours.")
    add_output_options(sp)
    sp.add_argument("--report", metavar="DIR",
                    help="write report.md and PNG figures into DIR (created if its parent "
                         "exists) (default: no report)")
    sp.add_argument("--quick", action="store_true",
                    help="skip the slow tuned designs, beyond the paper (default: off)")


def run(args):
    from pathlib import Path

    from ...reproduce import reproduce
    check_outputs(args)
    rep = reproduce(report_dir=args.report, quick=args.quick, progress=progress(args))
    if args.report:
        wrote(Path(args.report) / "report.md", "the report")
        for _, fname in getattr(rep, "figures", []):
            wrote(Path(args.report) / fname, "a figure")
    return rep.to_dict(), str(rep)
