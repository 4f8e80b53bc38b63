"""``krasovskii reproduce``: the paper's Section 4, paper vs ours, side by side.

Reference numbers come from :mod:`krasovskii._paper` (the paper and independent
computations), never from this library's own output.
"""

from __future__ import annotations

from .._threads import with_single_threaded_blas

import sys
import time
from dataclasses import dataclass, field

import numpy as np

from .. import _paper as paper
from .files import example_path, read_system_file

__all__ = ["Report", "reproduce"]


@dataclass
class Section:
    title: str
    headers: list
    rows: list
    notes: list = field(default_factory=list)

    def text(self) -> str:
        cols = [self.headers] + [[str(c) for c in r] for r in self.rows]
        widths = [max(len(str(r[i])) for r in cols) for i in range(len(self.headers))]
        line = lambda r: "  ".join(str(c).ljust(w) for c, w in zip(r, widths))  # noqa: E731
        out = [self.title, "=" * len(self.title), line(self.headers),
               line(["-" * w for w in widths])]
        out += [line(r) for r in cols[1:]]
        out += [f"  note: {n}" for n in self.notes]
        return "\n".join(out)

    def markdown(self) -> str:
        """The section as GitHub-flavoured Markdown: a heading, a table, the notes; every
        cell escaped (``|`` in a header such as ``|LMI-exact|`` would split the cell)."""
        from .report import md_escape
        row = lambda cells: "| " + " | ".join(md_escape(c) for c in cells) + " |"  # noqa: E731
        out = [f"## {md_escape(self.title)}", "", row(self.headers),
               "|" + "---|" * len(self.headers)]
        out += [row(r) for r in self.rows]
        if self.notes:
            out += [""] + [f"- {md_escape(n)}" for n in self.notes]
        return "\n".join(out) + "\n"


@dataclass
class Report:
    """The paper's Section 4 against ours (:func:`reproduce`).

    Attributes
    ----------
    sections : list
        One per example: its rows, paper value beside ours.
    data : dict
        The numbers (``to_dict`` / ``--json``).
    wall_time_s : float
    figures : list of (title, file name)
        The figures written with ``report_dir``.
    environment : dict
        What produced the report: versions, date, solver.
    """

    sections: list
    data: dict
    wall_time_s: float
    figures: list = field(default_factory=list)
    #: what produced the report: versions, date, solver (:func:`.report.environment`)
    environment: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {**self.data, "wall_time_s": self.wall_time_s, "figures": self.figures,
                "environment": self.environment}

    def __str__(self):
        head = "krasovskii reproduce: Feng & Nguang, Section 4 (paper vs ours)\n"
        return head + "\n\n".join(s.text() for s in self.sections) + \
            f"\n\ntotal time {self.wall_time_s:.1f} s"

    def markdown(self) -> str:
        from .report import md_escape
        env = self.environment
        out = ["# krasovskii: reproduction of Feng & Nguang, Section 4", "",
               "Paper values against ours; reference numbers from the paper and from "
               "independent computations (`krasovskii._paper`).", ""]
        if env:
            out += [f"krasovskii {md_escape(env['krasovskii'])}, {md_escape(env['date'])}; "
                    f"SDP solver {md_escape(env['solver'])} {md_escape(env['solver_version'])} "
                    f"(cvxpy {md_escape(env['cvxpy'])}, numpy {md_escape(env['numpy'])}, "
                    f"scipy {md_escape(env['scipy'])}, Python {md_escape(env['python'])}); "
                    f"computed in {self.wall_time_s:.1f} s.", ""]
        out += [s.markdown() for s in self.sections]
        if self.figures:
            out += ["## Figures", ""]
        for title, fname in self.figures:
            out += [f"### {md_escape(title)}", "", f"![{md_escape(title)}]({fname})", ""]
        return "\n".join(out)


class _Steps:
    """Progress of ``reproduce``: a bar on stderr when it is a terminal, each step naming
    what runs next; silent otherwise or when not ``enabled``."""

    def __init__(self, total, enabled):
        from .._display import progress_bar
        self.enabled = bool(enabled)
        self.bar = progress_bar(total, "reproduce", enabled=enabled, unit="step")
        self.started = False

    def __bool__(self):
        return self.enabled

    def say(self, msg):
        if self.started:
            self.bar.update()
        self.started = True
        self.bar.set_description_str(f"reproduce: {msg}")

    def close(self):
        if self.started:
            self.bar.update()
        self.bar.close()


def _say(progress, msg):
    if isinstance(progress, _Steps):
        progress.say(msg)
    elif progress:
        sys.stderr.write(f"[reproduce] {msg}\n")
        sys.stderr.flush()


def _gain(K) -> str:
    """A gain as the paper prints it, ``[1.7839, -6.3792]`` (rows joined by ``;``)."""
    rows = ["[" + ", ".join(f"{v:.4f}" for v in row) + "]" for row in np.atleast_2d(K)]
    return rows[0] if len(rows) == 1 else "[" + "; ".join(rows) + "]"


def _fmt(x, d=4):
    return "-" if x is None else f"{x:.{d}f}"


def _example_4_1(progress, data):
    from .._judges.spectrum import spectral_abscissa
    from .._tasks.sweep import LMIJudge, SpectralJudge, stability_intervals
    ref = paper.EXAMPLE_4_1
    s = read_system_file(example_path(ref["file"])).system
    a, b = ref["sweep"]
    _say(progress, "Example 4.1: LMI sweep (49)+(52)")
    lmi = stability_intervals(LMIJudge(s), a, b, tol=1e-5)
    _say(progress, "Example 4.1: spectral sweep")
    spec = stability_intervals(SpectralJudge(s), a, b, tol=1e-5)
    exact = paper.exact_intervals_4_1(5)
    rows = []
    for k in range(max(5, len(lmi.intervals), len(spec.intervals))):
        p = ref["intervals_paper"][k] if k < 5 else None
        e = exact[k] if k < len(exact) else None
        li = lmi.intervals[k] if k < len(lmi.intervals) else None
        si = spec.intervals[k] if k < len(spec.intervals) else None
        f = lambda iv, d: "-" if iv is None else f"({iv[0]:.{d}f}, {iv[1]:.{d}f})"  # noqa: E731
        err = lambda iv: "-" if iv is None or e is None else f"{max(abs(iv[0]-e[0]), abs(iv[1]-e[1])):.1e}"  # noqa: E731
        rows.append([k + 1, f(p, 4), f(e, 6), f(li, 6), err(li), f(si, 6), err(si)])
    from .._tasks.stability import StabilityTest
    test = StabilityTest(s)
    sec = Section("Example 4.1 (eq 69): stability intervals in r over (0.01, 2.6]",
                  ["#", "paper", "exact (sin 12r = 0.948)", "LMI (49)+(52), ours", "|LMI-exact|",
                   "spectral, ours", "|spec-exact|"], rows)
    sec.notes.append(f"decision variables: paper {ref['decision_variables_paper']}, "
                     f"ours {test.decision_variables}")
    absc = {r: spectral_abscissa(s, r) for r in ref["abscissa"]}
    for r, v in ref["abscissa"].items():
        sec.notes.append(f"rightmost root at r = {r}: independent {v:+.8f}, ours {absc[r]:+.8f}")
    sec.notes.append(f"LMI sweep: {lmi.evaluations} solves in {lmi.wall_time_s:.2f} s; "
                     f"spectral sweep: {spec.evaluations} root computations in "
                     f"{spec.wall_time_s:.2f} s")
    data["example_4_1"] = {"lmi": lmi.to_dict(), "spectral": spec.to_dict(),
                           "exact": [list(e) for e in exact],
                           "paper": [list(p) for p in ref["intervals_paper"]],
                           "decision_variables": test.decision_variables,
                           "abscissa": {str(k): v for k, v in absc.items()}}
    return sec, (s, lmi, spec)


def _example_4_2_1(progress, data, quick):
    from .._tasks.dissipativity import analyze_dissipativity
    from .._judges.frequency import l2_gain
    from .._judges.spectrum import spectral_abscissa
    from .._tasks.synthesis import synthesize
    ref = paper.EXAMPLE_4_2_1
    s = read_system_file(example_path(ref["file"])).system
    r = ref["r"]
    _say(progress, "Example 4.2.1: Theorem 1")
    res = synthesize(s, r)
    Kp = np.array(ref["K_paper"])
    clp = s.closed_loop(Kp)
    ol = spectral_abscissa(s, r)
    ap = spectral_abscissa(clp, r)
    gp = l2_gain(clp, r).gain
    anp = analyze_dissipativity(clp, r)
    rows = [["open-loop spectral abscissa", "unstable", f"{ol:+.4f}"],
             ["gamma, Theorem 1 (eta1=1, eta2=eps=0)", f"{ref['gamma_paper']:.4f}", _fmt(res.gamma_design)],
             ["K", str(ref["K_paper"][0]), _gain(res.K)],
             ["closed-loop abscissa", f"{ref['closed_loop_abscissa_paper']:+.4f}",
              f"{res.closed_loop_abscissa:+.4f} (paper's K: {ap:+.4f})"],
             ["true closed-loop L2 gain", "-", f"{res.closed_loop_l2_gain:.5f} (paper's K: {gp:.5f})"],
             ["gamma re-certified by (33)+(49)", "-", f"{_fmt(res.gamma_analysis, 5)} (paper's K: {_fmt(anp.gamma, 5)})"]]
    d = {"design": res.to_dict(), "open_loop_abscissa": ol, "paper_K_abscissa": ap,
         "paper_K_l2_gain": gp, "paper_K_reanalysis_gamma": anp.gamma}
    sec = Section("Example 4.2.1 (eqs 71-73, r = 1): L2 synthesis, Theorem 1",
                  ["quantity", "paper", "ours"], rows)
    D2 = np.linalg.norm(s.D2, 2)
    if not quick:
        _say(progress, "Example 4.2.1: tuned design (beyond the paper)")
        tuned = synthesize(s, r, tune=True)
        ratio = tuned.gamma / tuned.closed_loop_l2_gain
        rows += [["tuned + re-certified gamma (beyond)", "-", f"{tuned.gamma:.5f}"],
                 ["  its K", "-", _gain(tuned.K)],
                 ["  its true L2 gain / gamma gap", "-",
                  f"{tuned.closed_loop_l2_gain:.5f} / {100 * (ratio - 1):.2f}%"]]
        d["tuned"] = tuned.to_dict()
        sec.notes.append(f"no controller can beat sigma_max(D2) = {D2:.5f} (the gain as w -> inf); "
                         f"the paper's 0.3468 is {100 * (ref['gamma_paper'] / D2 - 1):.1f}% above it")
    data["example_4_2_1"] = d
    return sec, (s, res, d.get("tuned"))


def _example_4_2_2(progress, data, quick):
    from .._judges.frequency import l2_gain
    from .._judges.spectrum import spectral_abscissa
    from .._tasks.options import TuningOptions
    from .._tasks.synthesis import synthesize
    ref = paper.EXAMPLE_4_2_2
    sf = read_system_file(example_path(ref["file"]))
    s, unc, r = sf.system, sf.uncertainty, ref["r"]
    _say(progress, "Example 4.2.2: Theorem 2")
    res = synthesize(s, r, uncertainty=unc,
                     tune=TuningOptions(search=False, multipliers="single"))  # the paper's one kappa
    Kp = np.array(ref["K_paper"])
    ap = spectral_abscissa(s.closed_loop(Kp), r)
    rows = [["gamma, Theorem 2", f"{ref['gamma_paper']:.2f}", _fmt(res.gamma_design)],
             ["K", str(ref["K_paper"][0]), _gain(res.K)],
             ["nominal closed-loop abscissa", f"{ref['nominal_closed_loop_abscissa_paper']:+.4f}",
              f"{res.closed_loop_abscissa:+.4f} (paper's K: {ap:+.4f})"],
             ["nominal closed-loop L2 gain", "-", _fmt(res.closed_loop_l2_gain, 5)],
             ["robust gamma re-certified by (67)", "-", _fmt(res.gamma_analysis, 5)]]
    d = {"design": res.to_dict(), "paper_K_abscissa": ap}
    # sampled admissible uncertainties on the boundary of the set
    rng = np.random.default_rng(0)
    worst_a, worst_g = -np.inf, 0.0
    for _ in range(20):
        sp = unc.perturbed(s, unc.sample(rng)).closed_loop(res.K)
        a = spectral_abscissa(sp, r)
        worst_a = max(worst_a, a)
        if a < 0:
            worst_g = max(worst_g, l2_gain(sp, r).gain)
    rows.append(["worst of 20 sampled boundary Deltas: abscissa / L2 gain", "-",
                 f"{worst_a:+.4f} / {worst_g:.4f}"])
    d["sampled_worst_abscissa"], d["sampled_worst_l2_gain"] = worst_a, worst_g
    sec = Section("Example 4.2.2: robust L2 synthesis, Theorem 2", ["quantity", "paper", "ours"], rows)
    if not quick:
        _say(progress, "Example 4.2.2: tuned robust design (beyond the paper)")
        tuned = synthesize(s, r, uncertainty=unc, tune=True)
        rows += [["tuned + re-certified robust gamma (beyond, per block)", "-",
                  _fmt(tuned.gamma, 5)],
                 ["  its K", "-", _gain(tuned.K)]]
        d["tuned"] = tuned.to_dict()
    sec.notes.append("robust gamma holds for every Delta in the set (56); the nominal L2 gain is smaller")
    sec.notes.append("Theorem 2 and (67) with the paper's single multiplier kappa (synthesize "
                     "--robust --multipliers single)" + ("" if quick else
                     "; the tuned design with one multiplier per uncertainty block (synthesize "
                     "--robust --tune, the default multipliers)"))
    data["example_4_2_2"] = d
    return sec, (s, res)


def _hierarchy(progress, data, quick):
    """Beyond the paper: the Legendre hierarchy of the classic benchmark (our Table 2)."""
    from .._tasks.hierarchy import margin_hierarchy
    ref = paper.CLASSIC_GKC
    s = read_system_file(example_path(ref["file"])).system
    exact = paper.exact_margin_gkc()
    degrees = range(4 if quick else 6)
    _say(progress, f"Classic benchmark: certified margin, degrees 0..{degrees[-1]}")
    rows_ = margin_hierarchy(s, degrees, lo=1.0, hi=7.0, tol=1e-7)
    proto = ref["margins_prototype"]
    rows = [[r.degree, r.decision_variables, f"{r.margin:.7f}", f"{exact - r.margin:.1e}",
             f"{proto[r.degree]}" if r.degree in proto else "-", f"{r.ms_per_solve:.1f}"]
            for r in rows_]
    sec = Section("Beyond the paper: the Legendre hierarchy of the classic benchmark "
                  "(Gu, Kharitonov & Chen), our Table 2",
                  ["degree", "NDV", "certified margin", "gap to exact", "issue 8 prototype",
                   "ms per solve"], rows)
    sec.notes.append(f"exact margin (pi - arccos 0.9)/sqrt(0.19) = {exact:.7f}; degree 0 is the "
                     f"paper's functional (20) with m = [1] (literature: "
                     f"{ref['margin_degree_0_literature']})")
    sec.notes.append("degree d: basis [m; 1 if absent; l_1 ... l_d] on [-r, 0] with zero "
                     "kernel coefficients; the feasible sets are nested, the margins converge "
                     "from below")
    data["hierarchy"] = {"exact_margin": exact, "rows": [r.to_dict() for r in rows_]}
    return sec


@with_single_threaded_blas
def reproduce(*, report_dir=None, quick: bool = False, progress: bool = True) -> Report:
    """Run the paper's examples and compare with the paper.

    Parameters
    ----------
    report_dir : path, optional
        Write ``report.md`` and PNG figures there (needs matplotlib).
    quick : bool
        Skip the tuned designs (beyond the paper).
    progress : bool
        A progress bar on stderr.

    Returns
    -------
    Report
        ``str(report)`` is the table of paper against ours; ``report.to_dict()`` the
        numbers.
    """
    t0 = time.perf_counter()
    data = {}
    sections = []
    # steps: 2 sweeps, 2 designs (+ 2 tuned ones), the figures and report.md
    progress = _Steps(5 + (0 if quick else 2) + (5 if report_dir is not None else 0), progress)
    s1, ctx1 = _example_4_1(progress, data)
    sections.append(s1)
    s2, ctx2 = _example_4_2_1(progress, data, quick)
    sections.append(s2)
    s3, ctx3 = _example_4_2_2(progress, data, quick)
    sections.append(s3)
    sections.append(_hierarchy(progress, data, quick))
    from .report import environment
    rep = Report(sections=sections, data=data, wall_time_s=time.perf_counter() - t0,
                 environment=environment(ctx2[1].solver or "CLARABEL"))
    if report_dir is not None:
        from .report import write_report
        write_report(rep, report_dir, ctx1=ctx1, ctx2=ctx2, ctx3=ctx3,
                     say=lambda msg: _say(progress, msg))
    progress.close()
    return rep
