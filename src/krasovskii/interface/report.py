"""``krasovskii reproduce --report DIR``: a Markdown report with the tables and figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import KrasovskiiError

__all__ = ["write_report"]


def write_report(rep, directory, *, ctx1, ctx2, ctx3, say=None) -> Path:
    """Write ``report.md`` and the PNG figures into ``directory``; return the report path.

    Figures: Figure 1 redrawn (spectral sign with the LMI intervals), the rightmost roots of
    the closed loop of 4.2.1, and the closed-loop responses of 4.2.1 and 4.2.2 from the
    initial history [1, -1].  ``say(msg)``, when given, is told before each figure.
    """
    say = say or (lambda msg: None)
    from .._display import format_matrix
    from .plot import new_axes, plot_roots, plot_stability_diagram
    from ..judges.simulation import simulate
    from ..judges.spectrum import spectrum

    out = Path(directory)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise KrasovskiiError(f"--report: cannot create {out}: {exc}") from None
    figures = []
    s41, lmi, spec = ctx1
    say("figure 1 (stability diagram)")
    plot_stability_diagram(s41, spec, lmi_intervals=lmi.intervals, a=lmi.a, b=lmi.b,
                           path=out / "figure1_stability_diagram.png",
                           title="Example 4.1 (Figure 1 redrawn): spectral sign and LMI intervals")
    figures.append(("Figure 1 redrawn: stability diagram of (69)", "figure1_stability_diagram.png"))
    s421, d421, _tuned = ctx2
    cl = s421.closed_loop(d421.K)
    say("closed-loop roots of 4.2.1")
    plot_roots(spectrum(cl, d421.r, count=12), path=out / "roots_4_2_1_closed_loop.png",
               title="Example 4.2.1: rightmost closed-loop roots", K=d421.K)
    figures.append(("Example 4.2.1: rightmost closed-loop roots", "roots_4_2_1_closed_loop.png"))
    for label, (system, design), fname in (
            ("Example 4.2.1", (s421, d421), "response_4_2_1.png"),
            ("Example 4.2.2", ctx3, "response_4_2_2.png")):
        say(f"response of {label}")
        sim = simulate(system, design.r, 30.0, K=design.K, history=np.array([1.0, -1.0]))
        ax = new_axes(out / fname, (7, 3.6))
        sim.plot(ax=ax)
        ax.set_title(f"{label}: closed loop with K = {format_matrix(design.K, 5)}, "
                     "history [1, -1]")
        ax.figure.savefig(str(out / fname), dpi=130, bbox_inches="tight")
        figures.append((f"{label}: closed-loop response", fname))
    rep.figures = figures
    say("report.md")
    path = out / "report.md"
    path.write_text(rep.markdown())
    return path
