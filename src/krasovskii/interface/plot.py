"""Figures (matplotlib, an optional extra: ``pip install krasovskii[plot]``).

* :func:`plot_stability_diagram`: sign of the real part of the rightmost root versus r,
  as the paper's Figure 1, with the LMI-feasible intervals drawn over it;
* :func:`plot_roots`: rightmost characteristic roots in the complex plane;
* time responses: :meth:`krasovskii.simulate.SimulationResult.plot`.
"""

from __future__ import annotations

import numpy as np

from ..errors import KrasovskiiError

__all__ = ["plot_stability_diagram", "plot_roots", "new_axes"]


def new_axes(path=None, figsize=(7, 4)):
    """A new figure's axes: an Agg canvas when writing to a file (the global matplotlib
    back end is left alone), pyplot otherwise."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:  # pragma: no cover
        raise KrasovskiiError("plots need matplotlib: pip install 'krasovskii[plot]'") from None
    if path is not None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        fig = Figure(figsize=figsize)
        FigureCanvasAgg(fig)
        return fig.add_subplot(1, 1, 1)
    import matplotlib.pyplot as plt
    return plt.subplots(figsize=figsize)[1]


def _finish(ax, path):
    if path is not None:
        ax.figure.savefig(str(path), dpi=130, bbox_inches="tight")
    return ax


def plot_stability_diagram(system, sweep=None, *, lmi_intervals=None, a=None, b=None,
                           points: int = 600, path=None, ax=None, title=None):
    """Figure 1: sign(Re lambda_rightmost) against r, LMI-feasible intervals over it.

    Parameters
    ----------
    system : DelaySystem
    sweep : SweepResult, optional
        Its intervals are drawn (as LMI intervals if its judge is "lmi") and its range used.
    lmi_intervals : list of (lo, hi), optional
        LMI-feasible intervals to draw.
    a, b : float, optional
        The range of r (default: that of ``sweep``).
    points : int
        Grid for the spectral sign curve.
    """
    from ..judges.spectrum import spectral_abscissa
    if sweep is not None:
        a = sweep.a if a is None else a
        b = sweep.b if b is None else b
        if sweep.judge == "lmi" and lmi_intervals is None:
            lmi_intervals = sweep.intervals
    if a is None or b is None:
        raise KrasovskiiError("plot_stability_diagram: give a sweep or the range a, b")
    rs = np.linspace(a, b, int(points))
    sign = np.sign([spectral_abscissa(system, r) for r in rs])
    if ax is None:
        ax = new_axes(path, (8, 3.2))
    ax.step(rs, sign, where="mid", color="k", lw=1.2, label=r"sign Re $\lambda_{\max}$ (spectral)")
    for k, (lo, hi) in enumerate(lmi_intervals or []):
        ax.axvspan(lo, hi, color="tab:green", alpha=0.35, lw=0,
                   label="LMI (49)+(52) feasible" if k == 0 else None)
    ax.set_ylim(-1.4, 1.4)
    ax.set_yticks([-1, 0, 1])
    ax.set_xlabel("delay r")
    ax.set_ylabel(r"sign Re $\lambda$")
    ax.set_title(title or "Stability diagram")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, fontsize=8, frameon=False)
    ax.grid(alpha=0.3)
    return _finish(ax, path)


def plot_roots(result, *, path=None, ax=None, title=None):
    """Rightmost characteristic roots (a :class:`~krasovskii.spectrum.SpectrumResult`)."""
    if ax is None:
        ax = new_axes(path, (5, 4))
    z = np.asarray(result.roots)
    ax.axvline(0, color="0.5", lw=0.8)
    ax.scatter(z.real, z.imag, marker="x", color="tab:red")
    ax.set_xlabel("Re s")
    ax.set_ylabel("Im s")
    ax.set_title(title or f"rightmost roots, r = {result.r:g} (abscissa {result.abscissa:+.4g})")
    ax.grid(alpha=0.3)
    return _finish(ax, path)
