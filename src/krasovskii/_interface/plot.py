"""Figures (matplotlib, an optional extra: ``pip install krasovskii[plot]``).

* Figure 1 as a chart: :func:`krasovskii._interface.figures.plot_abscissa_chart`;
* :func:`plot_roots`: rightmost characteristic roots in the complex plane (whole pairs);
* :func:`plot_sigma`: sigma_max(G(i w)) over w with the L2 gain, the floor and gamma;
* :func:`plot_simulation`: a simulation, each signal (w, x, u = K x, z) on its own panel;
* time responses: :meth:`krasovskii.SimulationResult.plot`.
"""

from __future__ import annotations

import numpy as np

from .._errors import KrasovskiiError

__all__ = ["plot_roots", "plot_sigma", "sigma_curve", "sigma_grid", "new_axes",
           "plot_simulation"]


def new_axes(path=None, figsize=(7, 4)):
    """A new figure's axes: an Agg canvas when writing to a file (the global matplotlib
    back end is left alone), pyplot otherwise."""
    import importlib.util
    if importlib.util.find_spec("matplotlib") is None:  # pragma: no cover
        raise KrasovskiiError("plots need matplotlib: pip install 'krasovskii[plot]'") from None
    if path is not None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        fig = Figure(figsize=figsize)
        FigureCanvasAgg(fig)
        return fig.add_subplot(1, 1, 1)
    import matplotlib.pyplot as plt
    return plt.subplots(figsize=figsize)[1]


def finish_plot(ax, path):
    if path is not None:
        ax.figure.savefig(str(path), dpi=130, bbox_inches="tight")
    return ax


def _conjugate_pairs(z):
    """``z`` with the conjugate of every complex root whose partner is missing (the roots of
    a real system come in conjugate pairs, so the plot never shows half a pair)."""
    z = list(np.asarray(z, dtype=complex).ravel())
    extra = []
    for w in z:
        if w.imag != 0 and not any(abs(v - w.conjugate()) <= 1e-8 * max(1.0, abs(w))
                                   for v in z + extra):
            extra.append(w.conjugate())
    return np.array(z + extra, dtype=complex)


def _gain_text(K):
    if K is None:
        return ""
    from .._display import format_matrix
    return f", K = {format_matrix(K, 5)}"


def plot_roots(result, *, path=None, ax=None, title=None, K=None):
    """Rightmost characteristic roots in the complex plane: whole conjugate pairs, the
    spectral abscissa as a dashed line and in the title, with r and the gain K (when given)
    of the closed loop.

    Parameters
    ----------
    result : SpectrumResult
        From :func:`krasovskii.spectrum`.
    path : str or path-like, optional
        Write the figure there (PNG, SVG or PDF by the suffix).
    ax : matplotlib.axes.Axes, optional
        Draw into these axes (default: a new figure).
    title : str, optional
    K : (p, n) array_like, optional
        The gain of the closed loop, named in the title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    if ax is None:
        ax = new_axes(path, (6, 4.5))
    z = _conjugate_pairs(result.roots)
    a = float(result.abscissa)
    ax.axvline(0, color="0.3", lw=0.9)
    ax.axhline(0, color="0.7", lw=0.6)
    # the verdict is the judge's (complete spectrum, verified and validated roots), never
    # the sign of a number: an incomplete or unvalidated list says "unknown"
    verdict = getattr(result, "verdict", None) or "unknown"
    if getattr(result, "abscissa_validated", None) is False and verdict == "stable":
        verdict = "unknown"
    if a == a:
        ax.axvline(a, color="tab:red", lw=0.9, ls="--",
                   label=f"spectral abscissa {a:+.4g} ({verdict})")
    else:
        ax.plot([], [], " ", label=f"spectral abscissa unknown ({verdict})")
    ax.scatter(z.real, z.imag, marker="x", color="tab:red", s=36, zorder=3,
               label=f"{len(z)} rightmost roots")
    ax.set_xlabel("Re s")
    ax.set_ylabel("Im s")
    loop = "closed-loop" if K is not None else "characteristic"
    sub = f"r = {result.r:g}{_gain_text(K)}, abscissa {a:+.4g}"
    ax.set_title(f"{title}\n{sub}" if title else f"rightmost {loop} roots\n{sub}", fontsize=10)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, fontsize=8,
              frameon=False)
    ax.grid(alpha=0.3)
    return finish_plot(ax, path)


def sigma_curve(system, r, w):
    """sigma_max(G(i w)) of the channel w -> z at the frequencies ``w``."""
    from .._judges.frequency import transfer_function
    G = transfer_function(system, r, 1j * np.asarray(w, dtype=float))
    return np.linalg.svd(G, compute_uv=False)[..., 0]


def _frequency_grid(r, lo, top, points, cap=40000):
    """Geometric from ``lo``, linear (12 points per period 2 pi / r of e^{-i w r}) where
    that is finer, so the fast ripple of sigma_max at high frequency is not aliased."""
    w = np.geomspace(lo, top, points)
    step = np.pi / (6.0 * r)
    start = step / (np.log(top / lo) / (points - 1))  # where the geometric step exceeds it
    if start < top:
        lin = np.arange(start, top, max(step, (top - start) / cap))
        w = np.union1d(w, lin)
    return w


def sigma_grid(r, l2, points: int = 3000, omegas=None):
    """The frequencies :func:`plot_sigma` draws sigma_max at: ``omegas`` (or, by default,
    geometric from 1e-3 to max(100, 30 / r, 10 x the peak), linear where the ripple of
    e^{-i w r} needs it), with the peak frequency of ``l2`` added.

    Parameters
    ----------
    r : float
        The delay.
    l2 : L2GainResult
        Its peak frequency is added to the grid (and sets the default top).
    points : int
        Points of the default geometric grid.
    omegas : array_like, optional
        The grid to use instead of the default one.

    Returns
    -------
    ndarray
        Increasing frequencies > 0.
    """
    import math
    peak = float(l2.peak_frequency)
    if omegas is None:
        top = max(1e2, 30.0 / r, 10 * peak if math.isfinite(peak) else 0.0)
        w = _frequency_grid(r, 1e-3, top, int(points))
    else:
        w = np.asarray(omegas, dtype=float).ravel()
        if w.size < 2 or not np.all(np.isfinite(w)) or np.any(w <= 0):
            from .._errors import ValidationError
            raise ValidationError("omegas: expected at least two finite frequencies > 0")
    if math.isfinite(peak) and peak > 0:
        w = np.append(w, peak)
    return np.unique(w)


def _zoom_near_floor(ins, w, sig, l2, gamma):
    """A panel of the frequencies where sigma_max comes near the gain, for when the L2 gain
    and the floor sigma_max(D2) are too close to tell apart at full scale."""
    import math
    gap = max(float(l2.gain - l2.limit), 1e-12 * max(1.0, float(l2.gain)))
    near = sig >= l2.limit - 4 * gap
    w0 = float(w[np.argmax(near)]) if np.any(near) else float(w[0])
    keep = w >= w0
    ins.semilogx(w[keep], sig[keep], color="k", lw=0.9)
    ins.axhline(l2.gain, color="tab:blue", lw=0.9, ls=":")
    ins.axhline(l2.limit, color="tab:gray", lw=1.0, ls="--")
    peak = float(l2.peak_frequency)
    if math.isfinite(peak) and peak > 0:
        ins.plot([peak], [l2.gain], "o", color="tab:blue", ms=3)
    top = l2.gain + 1.5 * gap
    if gamma is not None and gamma <= l2.gain + 6 * gap:
        ins.axhline(gamma, color="tab:red", lw=1.2)
        top = max(top, gamma + 0.5 * gap)
    ins.set_xlim(w0, w[-1])
    ins.set_ylim(l2.limit - 4 * gap, top)
    ins.tick_params(labelsize=8)
    ins.set_xlabel(r"frequency $\omega$", fontsize=9)
    ins.set_ylabel("zoom", fontsize=9)
    ins.set_title(f"near the top: L2 gain - floor = {l2.gain - l2.limit:.2g}", fontsize=9)
    ins.grid(alpha=0.3, which="both")


def plot_sigma(system, r, l2, *, gamma=None, K=None, path=None, ax=None, title=None,
               points: int = 3000, omegas=None):
    """sigma_max(G(i w)) over w on a log axis, with the L2 gain (its peak), the floor
    sigma_max(D2) (the limit w -> inf) and the certified gamma (when known) as lines.

    The one sigma plot of the library: :func:`~krasovskii._interface.figures.sigma_figure`
    (the report's and the docs' figure) draws through it, adding the band of sampled
    uncertainties.

    Parameters
    ----------
    system : DelaySystem
        The system whose channel w -> z is drawn (a closed loop: apply ``closed_loop``).
    r : float
        The delay.
    l2 : L2GainResult
        From :func:`krasovskii.l2_gain` of ``system`` at ``r`` (gain, peak, floor).
    gamma : float, optional
        A certified bound (e.g. from the design) drawn as a line.
    K : (p, n) array_like, optional
        The gain of the closed loop, named in the title (``system`` is already closed).
    path : str or path-like, optional
        Write the figure there (PNG, SVG or PDF by the suffix).
    ax : matplotlib.axes.Axes, optional
        Draw into these axes (default: a new figure, with a zoom panel below when the
        gain and the floor are too close to tell apart).
    title : str, optional
        The first line of the title (the second names r and K).
    points : int
        Points of the default frequency grid (:func:`sigma_grid`).
    omegas : array_like, optional
        The frequency grid instead of the default one (the peak is added to it).

    Returns
    -------
    matplotlib.axes.Axes
    """
    import math
    peak = float(l2.peak_frequency)
    w = sigma_grid(r, l2, points, omegas)
    sig = sigma_curve(system, r, w)
    zoom = None
    if ax is None:
        ax = new_axes(path, (7.5, 4.2))
        lo = min(float(np.nanmin(sig)), float(l2.limit))
        hi = max(float(np.nanmax(sig)), gamma or 0.0)
        if math.isfinite(float(l2.gain)) and l2.gain - l2.limit < 0.03 * (hi - lo):
            fig = ax.figure  # a second panel below: the gain and the floor apart
            fig.set_size_inches(7.5, 6.4)
            ax.set_subplotspec(fig.add_gridspec(2, 1, height_ratios=[2.2, 1], hspace=0.55)[0])
            zoom = fig.add_subplot(ax.get_subplotspec().get_gridspec()[1])
    ax.semilogx(w, sig, color="k", lw=1.1, label=r"$\sigma_{\max}(G(i\omega))$")
    if math.isfinite(float(l2.gain)):
        where = (f"at $\\omega$ = {peak:.4g}" if math.isfinite(peak) else r"as $\omega\to\infty$")
        ax.axhline(l2.gain, color="tab:blue", lw=0.9, ls=":",
                   label=f"L2 gain {l2.gain:.5g} {where}")
        if math.isfinite(peak) and peak > 0:
            ax.plot([peak], [l2.gain], "o", color="tab:blue", ms=4)
    ax.axhline(l2.limit, color="tab:gray", lw=1.0, ls="--",
               label=rf"floor $\sigma_{{\max}}(D_2)$ = {l2.limit:.5g}")
    if gamma is not None:
        ax.axhline(gamma, color="tab:red", lw=1.2, label=rf"certified $\gamma$ = {gamma:.5g}")
    ax.set_xlabel(r"frequency $\omega$ (rad per unit time)")
    ax.set_ylabel(r"$\sigma_{\max}(G(i\omega))$")
    ax.set_xlim(w[0], w[-1])
    lo = min(float(np.nanmin(sig)), float(l2.limit))
    hi = max(float(np.nanmax(sig)), gamma or 0.0)
    ax.set_ylim(max(0.0, lo - 0.08 * (hi - lo)), hi + 0.12 * (hi - lo))
    if zoom is not None:
        _zoom_near_floor(zoom, w, sig, l2, gamma)
    sub = f"r = {r:g}{_gain_text(K)}"
    ax.set_title(f"{title}\n{sub}" if title else
                 f"largest singular value of the channel w -> z\n{sub}", fontsize=10)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    ax.grid(alpha=0.3, which="both")
    return finish_plot(ax, path)


# ------------------------------------------------------------------ simulate --plot
#: the panels of :func:`plot_simulation`, top to bottom: (key, y label, relative height)
SIMULATION_PANELS = (("w", "disturbance w", 1.0), ("x", "state x", 2.0),
                     ("u", "control u = K x", 1.4), ("z", "output z", 2.0))


def _short_gain(K) -> str:
    K = np.atleast_2d(np.asarray(K, dtype=float))
    rows = ["[" + ", ".join(f"{v:.5g}" for v in row) + "]" for row in K]
    return rows[0] if len(rows) == 1 else "[" + "; ".join(rows) + "]"


def plot_simulation(system, r, result, *, K=None, w=None, history=1.0, uncertainty=None,
                    samples=12, seed=0, path=None):
    """The figure of ``krasovskii simulate --plot``: every signal on a panel of its own.

    Top to bottom, sharing the time axis: the disturbance w(t) (when there is one), the
    state x(t), the control u(t) = K x(t) (for a closed loop), the output z(t) (when
    there is one).  Each panel has its own scale, so a large control or output never
    flattens the state.  K and r are in the title; with ``uncertainty``, every panel but
    w shows the band of ``samples`` sampled admissible Delta around the nominal curves
    (a sample the integrator cannot follow is left out, and the label says so).

    Parameters
    ----------
    system : DelaySystem
        The open loop (eq 1); ``result`` is its response under u = K x.
    r : float
    result : SimulationResult
        From :func:`~krasovskii._judges.simulation.simulate` (its ``t``, ``x``, ``z``).
    K : (p, n) array_like, optional
        The gain (None: the open loop, no control panel).
    w : callable, optional
        t -> (q,) disturbance used for ``result``.
    history : as in :func:`~krasovskii._judges.simulation.simulate`
        The initial function used for ``result`` (for the band's runs).
    uncertainty : Uncertainty, optional
        Draw the band of sampled admissible uncertainties.
    samples, seed : int
        Number of sampled Deltas and the random seed.
    path : str or Path, optional
        Write the figure there.

    Returns
    -------
    matplotlib.figure.Figure
        Its axes are the panels, top to bottom; each panel's y label names its signal.
    """
    from .._errors import KrasovskiiError as _Error
    from .._judges import simulation as sim_mod
    from .._judges.simulation.options import IntegratorOptions
    import importlib.util
    if importlib.util.find_spec("matplotlib") is None:  # pragma: no cover
        raise _Error("plots need matplotlib: pip install 'krasovskii[plot]'")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    t = np.asarray(result.t)
    x = np.asarray(result.x)
    Kmat = None if K is None else np.atleast_2d(np.asarray(K, dtype=float))
    signals = {"x": x}
    if w is not None:
        signals["w"] = np.array([np.atleast_1d(w(tt)) for tt in t], dtype=float)
    if Kmat is not None and Kmat.size:
        signals["u"] = x @ Kmat.T
    if result.z is not None and np.asarray(result.z).size:
        signals["z"] = np.asarray(result.z)
    panels = [p for p in SIMULATION_PANELS if p[0] in signals]
    fig = Figure(figsize=(8, 1.0 + 1.15 * sum(h for _, _, h in panels)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(len(panels), 1, sharex=True,
                                      gridspec_kw={"height_ratios": [h for _, _, h in panels]}))
    bands = {}
    if uncertainty is not None:
        rng = np.random.default_rng(seed)
        runs = []
        for _ in range(int(samples)):
            sp = uncertainty.perturbed(system, uncertainty.sample(rng))
            try:  # a sample that diverges or defeats the integrator is left out, and counted
                s = sim_mod.simulate(sp, r, float(t[-1]), K=Kmat, w=w, history=history,
                                     t_eval=t, integrator=IntegratorOptions(rtol=1e-7,
                                                                            atol=1e-10))
            except _Error:
                continue
            run = {"x": np.asarray(s.x)}
            if "u" in signals:
                run["u"] = run["x"] @ Kmat.T
            if "z" in signals:
                run["z"] = np.asarray(s.z)
            if all(np.all(np.isfinite(v)) for v in run.values()):
                runs.append(run)
        shown = f"{len(runs)} of {int(samples)}" if len(runs) < int(samples) else f"{int(samples)}"
        bands = {"runs": runs, "shown": shown}
    for ax, (key, label, _) in zip(axes, panels):
        v = signals[key]
        for j in range(v.shape[1]):
            ax.plot(t, v[:, j], lw=1.3, color=f"C{j}", label=f"{key}{j + 1}")
        if bands and key != "w":
            if bands["runs"]:
                stack = np.array([run[key] for run in bands["runs"]])
                lo, hi = stack.min(axis=0), stack.max(axis=0)
                for j in range(v.shape[1]):
                    ax.fill_between(t, lo[:, j], hi[:, j], lw=0, alpha=0.2, color=f"C{j}",
                                    label=f"{key}{j + 1}, {bands['shown']} sampled "
                                          "admissible Δ")
            else:
                ax.plot([], [], " ", label=f"no band: all {int(samples)} sampled Δ failed")
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    axes[-1].set_xlim(float(t[0]), float(t[-1]))
    axes[-1].set_xlabel("t")
    loop = "open loop" if Kmat is None else f"closed loop K = {_short_gain(Kmat)}"
    fig.suptitle(f"Simulation, {loop}, r = {r:g}", fontsize=11)
    if path is not None:
        fig.savefig(str(path), dpi=130)
    return fig
