"""``krasovskii reproduce``: the paper's Section 4, paper vs ours."""


def register(sub):
    sp = sub.add_parser("reproduce", help="the paper's Section 4, paper vs ours")
    sp.add_argument("--json", action="store_true")
    sp.add_argument("--report", metavar="DIR", help="write a Markdown report with figures")
    sp.add_argument("--quick", action="store_true", help="skip the slow tuned designs")


def run(args):
    from ...reproduce import reproduce
    rep = reproduce(report_dir=args.report, quick=args.quick, progress=not args.json)
    return rep.to_dict(), str(rep)
