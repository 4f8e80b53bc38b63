"""The figures engineers read (matplotlib, the ``plot`` extra), for reports and the docs.

* :func:`plot_abscissa_chart` -- the paper's Figure 1 as the spectral abscissa against r:
  a continuous curve, the zero line, the LMI-certified windows shaded (the degree of the
  functional in the legend);
* :func:`plot_disturbance_response` -- the closed loop's response to a disturbance, the
  disturbance drawn above it and, for a robust design, the band swept by sampled
  admissible uncertainties;
* :func:`sigma_figure` -- sigma_max G(i w) over w (log axis) with the certified gamma and
  the floor sigma_max(D2) as lines (and the band of sampled uncertainties when given),
  drawn through the one sigma plot, :func:`krasovskii.plot_sigma`.

Every function returns the matplotlib Figure; with ``path`` it is written as a PNG (the
Agg canvas: the global matplotlib back end is left alone).
"""

from __future__ import annotations

import numpy as np

from .._errors import KrasovskiiError, ValidationError
from .pulses import pulse, staggered_pulses

__all__ = ["plot_abscissa_chart", "plot_disturbance_response", "sigma_figure",
           "pulse", "staggered_pulses", "format_gain"]

_DPI = 130


def _figure(rows=1, figsize=(8, 4), height_ratios=None):
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:  # pragma: no cover - depends on the environment
        raise KrasovskiiError("figures need matplotlib: pip install 'krasovskii[plot]'") from None
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    kw = {"height_ratios": height_ratios} if height_ratios else {}
    axes = fig.subplots(rows, 1, sharex=True, gridspec_kw=kw)
    return fig, np.atleast_1d(axes)


def _save(fig, path):
    if path is not None:
        fig.savefig(str(path), dpi=_DPI)
    return fig


def format_gain(K) -> str:
    """``K = [1.784, -6.379]`` (rows joined by ``;``) for titles and tables."""
    K = np.atleast_2d(np.asarray(K, dtype=float))
    rows = ["[" + ", ".join(f"{v:.5g}" for v in row) + "]" for row in K]
    return rows[0] if len(rows) == 1 else "[" + "; ".join(rows) + "]"


# ------------------------------------------------------------------ Figure 1 as a chart
def plot_abscissa_chart(system, a, b, *, windows=None, degree=0, K=None, points=800,
                        path=None, title=None):
    """The spectral abscissa max Re(lambda) against the delay r, LMI windows shaded.

    This is the paper's Figure 1 (which plots only sign Re lambda) with the value itself:
    how far from the boundary each r is, where the windows open and close.

    Parameters
    ----------
    system : DelaySystem
    a, b : float
        The range of r, 0 < a < b.
    windows : list of (float, float), optional
        Intervals of r certified by the LMIs (49)+(52) (e.g.
        ``stability_intervals(LMIJudge(system), a, b).intervals``), shaded.
    degree : int or str
        The degree of the Liapunov-Krasovskii functional the windows were certified with
        (0: the paper's functional), named in the legend as given (e.g. ``"auto: 0-2"``).
    K : (p, n) array_like, optional
        Chart the closed loop under u = K x (named in the title).
    points : int
        Grid of r for the curve (the window ends are added to it).

    Returns
    -------
    matplotlib.figure.Figure
        Where the roots could not be certified complete the abscissa is unknown (NaN):
        the curve has a gap there and the legend counts those points.
    """
    from .._judges.spectrum import spectral_abscissa
    if not (0 < a < b):
        raise ValidationError(f"range: expected 0 < a < b, got a={a!r}, b={b!r}")
    sysp = system if K is None else system.closed_loop(K)
    ends = [e for w in (windows or []) for e in w]
    rs = np.union1d(np.linspace(a, b, int(points)), np.clip(ends, a, b))
    absc = np.array([spectral_abscissa(sysp, r) for r in rs])
    fig, (ax,) = _figure(1, (8, 3.8))
    ax.plot(rs, absc, color="k", lw=1.4, zorder=3,
            label=r"spectral abscissa $\max\,\mathrm{Re}\,\lambda$")
    for k, (lo, hi) in enumerate(windows or []):
        ax.axvspan(lo, hi, color="tab:green", alpha=0.22, lw=0,
                   label=(f"certified stable by LMIs (49)+(52), degree {degree}"
                          + (" (the paper's functional)" if str(degree) == "0" else ""))
                   if k == 0 else None)
    ax.axhline(0.0, color="tab:red", lw=1.0, ls="--", label="Re s = 0 (stability boundary)")
    unknown = int(np.sum(~np.isfinite(absc)))
    if unknown:
        ax.plot([], [], " ", label=f"abscissa unknown at {unknown} of {rs.size} points (gaps)")
    ax.set_xlim(a, b)
    ax.set_xlabel("delay r")
    ax.set_ylabel(r"$\max\,\mathrm{Re}\,\lambda$")
    head = title or "Spectral abscissa against the delay"
    ax.set_title(head + ("" if K is None else f", closed loop K = {format_gain(K)}"))
    ax.grid(alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=2, fontsize=8,
              frameon=False)
    return _save(fig, path)


# ------------------------------------------------------------------ responses
def _sampled_systems(system, uncertainty, samples, seed):
    rng = np.random.default_rng(seed)
    return [uncertainty.perturbed(system, uncertainty.sample(rng)) for _ in range(int(samples))]


def plot_disturbance_response(system, r, K, *, w=None, T=None, uncertainty=None, samples=12,
                              seed=0, path=None, title=None):
    """The closed loop's output z(t) (the state when there is no output) under a disturbance.

    Two panels sharing the time axis: the disturbance w(t) on top, the response below,
    from the zero history (the response to w alone; :func:`~krasovskii._interface.plot.plot_simulation` draws a
    response from another initial function).
    With ``uncertainty`` the response of each of ``samples`` admissible Deltas drawn on
    the boundary of the set (56) is computed too, and the band between their smallest and
    largest values is shaded around the nominal curve.

    Parameters
    ----------
    system : DelaySystem
        The open loop (eq 1); the closed loop (3) is ``system.closed_loop(K)``.
    r : float
        The delay.
    K : (p, n) array_like
        The state-feedback gain (named in the title).
    w : callable, optional
        t -> (q,) disturbance; default :func:`staggered_pulses` (a unit pulse on each
        channel in turn).
    T : float, optional
        The horizon (default: 15 after the default disturbance ends, else 30).
    uncertainty : Uncertainty, optional
        Draw the band of sampled admissible uncertainties.
    samples, seed : int
        Number of sampled Deltas and the random seed (reproducible figures).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from .._judges.simulation import simulate
    from .._judges.simulation.options import IntegratorOptions
    if system.q == 0:
        raise ValidationError("plot_disturbance_response: the system has no disturbance w")
    if w is None:
        w = staggered_pulses(system.q)
        T = w.end + 15.0 if T is None else T
    T = 30.0 if T is None else float(T)
    t = np.linspace(0.0, T, 601)

    def response(sp, rtol):
        sim = simulate(sp, r, T, K=K, w=w, history=0.0, t_eval=t,
                       integrator=IntegratorOptions(rtol=rtol, atol=1e-10))
        return sim.z if sim.z is not None else sim.x

    nominal = response(system, 1e-9)
    band = None
    if uncertainty is not None:
        runs = np.stack([response(sp, 1e-7)
                         for sp in _sampled_systems(system, uncertainty, samples, seed)])
        band = runs.min(axis=0), runs.max(axis=0)
    fig, (ax_w, ax_z) = _figure(2, (8, 5), height_ratios=(1, 2.4))
    wv = np.array([np.atleast_1d(w(tt)) for tt in t])
    for j in range(wv.shape[1]):
        ax_w.plot(t, wv[:, j], lw=1.2, label=f"w{j + 1}")
    ax_w.set_ylabel("disturbance w")
    ax_w.grid(alpha=0.3)
    ax_w.legend(loc="upper right", fontsize=8)
    name = "z" if system.m else "x"
    colors = [f"C{k}" for k in range(nominal.shape[1])]
    for k in range(nominal.shape[1]):
        ax_z.plot(t, nominal[:, k], color=colors[k], lw=1.4, label=f"{name}{k + 1}" + (" (nominal)" if band is not None else ""))
        if band is not None:
            ax_z.fill_between(t, band[0][:, k], band[1][:, k], color=colors[k], alpha=0.22,
                              lw=0, label=f"{name}{k + 1}, {int(samples)} sampled admissible Δ")
    ax_z.axhline(0.0, color="0.6", lw=0.6)
    ax_z.set_xlabel("t")
    ax_z.set_ylabel("output z" if system.m else "state x")
    ax_z.set_xlim(0.0, float(T))
    ax_z.grid(alpha=0.3)
    ax_z.legend(loc="upper right", fontsize=8, ncol=2 if band is not None else 1)
    head = title or "Response to a disturbance"
    fig.suptitle(f"{head}: K = {format_gain(K)}, r = {r:g}", fontsize=11)
    return _save(fig, path)


def sigma_figure(system, r, *, K=None, gamma=None, uncertainty=None, samples=12, seed=0,
                 omegas=None, path=None, title=None):
    """sigma_max G(i w) of w -> z over w (log axis), with the certified gamma and the floor,
    as a figure of the report and the docs.

    It computes what the plot needs (the closed loop, its true L2 gain, the frequency
    grid) and draws through :func:`krasovskii.plot_sigma` (the curve, the L2 gain at its
    peak, the floor sigma_max(D2), gamma, the title with K and r); with ``uncertainty``
    it shades, below the curve, the band of sigma_max over ``samples`` sampled admissible
    Deltas on the same grid.

    Parameters
    ----------
    system : DelaySystem
        The open loop (eq 1); the closed loop is ``system.closed_loop(K)``.
    r : float
        The delay.
    K : (p, n) array_like, optional
        The closed loop under u = K x (named in the title).
    gamma : float, optional
        A certified bound on the L2 gain (drawn as a line; for a robust design it holds
        for every admissible Delta).
    uncertainty : Uncertainty, optional
        Shade the band of sigma_max over ``samples`` sampled admissible Deltas.
    samples : int
        Sampled Deltas of the band (on the boundary of the set (56)).
    seed : int
        Seed of the samples.
    omegas : array_like, optional
        The frequency grid (default :func:`~krasovskii._interface.plot.sigma_grid`; the
        peak is added).
    path : str or path-like, optional
        Write the figure there as a PNG.
    title : str, optional
        The first line of the title (default "Largest singular value of w -> z").

    Returns
    -------
    matplotlib.figure.Figure
        The true L2 gain (:func:`~krasovskii._judges.frequency.l2_gain`) is marked at its
        peak frequency (or named as the limit w -> inf when the floor is the supremum).
    """
    from .._judges.frequency import l2_gain
    from .plot import plot_sigma, sigma_curve, sigma_grid
    sysp = system if K is None else system.closed_loop(K)
    if sysp.m == 0 or sysp.q == 0:
        raise ValidationError("sigma_figure: the system needs a disturbance w and an output z")
    lg = l2_gain(sysp, r)
    w = sigma_grid(r, lg, omegas=omegas)
    fig, (ax,) = _figure(1, (8.5, 4))
    band = None
    if uncertainty is not None:
        runs = np.stack([sigma_curve(sp.closed_loop(K) if K is not None else sp, r, w)
                         for sp in _sampled_systems(system, uncertainty, samples, seed)])
        band = (runs.min(axis=0), runs.max(axis=0))
        ax.fill_between(w, band[0], band[1], color="tab:blue", alpha=0.2, lw=0,
                        label=f"{int(samples)} sampled admissible Δ")
    g = float(gamma) if gamma is not None and np.isfinite(gamma) else None
    plot_sigma(sysp, r, lg, gamma=g, K=K, ax=ax, omegas=w,
               title=title or "Largest singular value of w → z")
    if band is not None:  # the curve and the lines are the nominal loop's; gamma is robust
        for line in ax.get_lines():
            text = line.get_label()
            if text.startswith("certified"):
                line.set_label(text + " (every admissible Δ)")
            elif not text.startswith("_"):
                line.set_label(text + " (nominal)")
        lo, hi = ax.get_ylim()
        top = float(np.nanmax(band[1]))
        ax.set_ylim(min(lo, float(np.nanmin(band[0]))), max(hi, top + 0.05 * (top - lo)))
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    return _save(fig, path)
