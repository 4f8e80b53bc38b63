"""``krasovskii reproduce --report DIR``: a Markdown report with the tables and figures.

The figures (PNG, next to ``report.md``):

* ``figure1_stability_diagram.png`` -- the paper's Figure 1 as the spectral abscissa of
  (69) against r, the LMI-certified windows shaded (:func:`.figures.plot_abscissa_chart`);
* ``roots_4_2_1_closed_loop.png`` -- the rightmost closed-loop roots of 4.2.1;
* ``sigma_4_2_1.png``, ``sigma_4_2_2.png`` -- sigma_max G(i w) of the closed loops with
  the certified gamma and the floor sigma_max(D2) (4.2.2: the band of sampled admissible
  Deltas) (:func:`.figures.sigma_figure`);
* ``response_4_2_1.png``, ``response_4_2_2.png`` -- the closed loops' outputs under a
  disturbance drawn above them (4.2.2: the band of sampled admissible Deltas)
  (:func:`.figures.plot_disturbance_response`).
"""

from __future__ import annotations

import datetime as _dt
import platform
from pathlib import Path

from .._errors import KrasovskiiError

__all__ = ["write_report", "environment", "md_escape"]

#: how many admissible uncertainties are sampled for the bands of the robust figures
BAND_SAMPLES = 12


def md_escape(text) -> str:
    """``text`` safe inside a Markdown table cell or list item: ``\\ | * _ ` <`` escaped,
    line breaks turned into spaces (a cell is one line)."""
    s = " ".join(str(text).split())
    for ch in ("\\", "|", "*", "_", "`", "<"):
        s = s.replace(ch, "\\" + ch)
    return s


def _version(dist):
    from importlib import metadata
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


def environment(solver: str = "CLARABEL") -> dict:
    """What produced a report: krasovskii's version, the date (UTC), the SDP solver and
    the versions that matter for its numbers."""
    from .. import __version__
    return {"krasovskii": __version__,
            "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "solver": str(solver).upper(),
            "solver_version": _version(str(solver).lower()),
            "cvxpy": _version("cvxpy"), "numpy": _version("numpy"),
            "scipy": _version("scipy"), "python": platform.python_version()}


def write_report(rep, directory, *, ctx1, ctx2, ctx3, say=None) -> Path:
    """Write ``report.md`` and the PNG figures into ``directory``; return the report path.

    ``ctx1`` = (system 4.1, LMI sweep, spectral sweep), ``ctx2`` = (system 4.2.1, its
    Theorem 1 design, the tuned design as a dict or None), ``ctx3`` = (system file 4.2.2's
    system, its Theorem 2 design); the uncertainty of 4.2.2 is read from its example file.
    ``say(msg)``, when given, is told before each figure.
    """
    say = say or (lambda msg: None)
    from . import figures
    from .files import example_path, read_system_file
    from .plot import plot_roots
    from .._judges.spectrum import spectrum
    from .. import _paper as paper

    out = Path(directory)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise KrasovskiiError(f"--report: cannot create {out}: {exc}") from None
    figs = []
    s41, lmi, _spec = ctx1
    say("figure 1 (spectral abscissa against r)")
    figures.plot_abscissa_chart(
        s41, lmi.a, lmi.b, windows=lmi.intervals, degree=getattr(lmi, "degree", 0),
        path=out / "figure1_stability_diagram.png",
        title="Example 4.1 (Figure 1 as a chart)")
    figs.append(("Figure 1 redrawn: the spectral abscissa of (69) against r, the "
                 "LMI-certified windows shaded", "figure1_stability_diagram.png"))
    s421, d421, _tuned = ctx2
    cl = s421.closed_loop(d421.K)
    say("closed-loop roots of 4.2.1")
    roots = spectrum(cl, d421.r, count=12)
    plot_roots(roots, path=out / "roots_4_2_1_closed_loop.png",
               title=(f"Example 4.2.1: rightmost closed-loop roots, K = "
                      f"{figures.format_gain(d421.K)}, r = {d421.r:g}\n"
                      f"(spectral abscissa {roots.abscissa:+.4f})"))
    figs.append(("Example 4.2.1: rightmost closed-loop roots", "roots_4_2_1_closed_loop.png"))
    s422, d422 = ctx3
    unc = read_system_file(example_path(paper.EXAMPLE_4_2_2["file"])).uncertainty
    say("sigma plots")
    figures.sigma_figure(s421, d421.r, K=d421.K, gamma=d421.gamma, path=out / "sigma_4_2_1.png",
                         title="Example 4.2.1, Theorem 1")
    figs.append(("Example 4.2.1: sigma_max of the closed loop, the certified gamma and the "
                 "floor sigma_max(D2)", "sigma_4_2_1.png"))
    figures.sigma_figure(s422, d422.r, K=d422.K, gamma=d422.gamma, uncertainty=unc,
                         samples=BAND_SAMPLES, path=out / "sigma_4_2_2.png",
                         title="Example 4.2.2, Theorem 2")
    figs.append(("Example 4.2.2: sigma_max of the nominal closed loop, the band of "
                 f"{BAND_SAMPLES} sampled admissible Deltas and the certified robust gamma",
                 "sigma_4_2_2.png"))
    say("disturbance responses")
    figures.plot_disturbance_response(s421, d421.r, d421.K, path=out / "response_4_2_1.png",
                                      title="Example 4.2.1, Theorem 1")
    figs.append(("Example 4.2.1: closed-loop output under a disturbance pulse on each "
                 "channel", "response_4_2_1.png"))
    figures.plot_disturbance_response(s422, d422.r, d422.K, uncertainty=unc,
                                      samples=BAND_SAMPLES, path=out / "response_4_2_2.png",
                                      title="Example 4.2.2, Theorem 2")
    figs.append(("Example 4.2.2: closed-loop output under the same disturbance, with the "
                 f"band of {BAND_SAMPLES} sampled admissible Deltas", "response_4_2_2.png"))
    rep.figures = figs
    path = out / "report.md"
    path.write_text(rep.markdown(), encoding="utf-8")
    return path
