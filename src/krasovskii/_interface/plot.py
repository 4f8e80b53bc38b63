"""Figures (matplotlib, an optional extra: ``pip install krasovskii[plot]``).

* Figure 1 as a chart: :func:`krasovskii._interface.figures.plot_abscissa_chart`;
* :func:`plot_roots`: rightmost characteristic roots in the complex plane (whole pairs);
* :func:`plot_sigma`: sigma_max(G(i w)) over w with the L2 gain, the floor and gamma;
* :func:`plot_simulation`: a simulation, each signal (w, x, u = K x, z) on its own panel;
* :func:`plot_h2`: ||G(i w)||_F^2 over w with the H2 energy shaded;
* :func:`plot_estimate`: the states against their estimates in simulation (issue 18);
* time responses: :meth:`krasovskii.SimulationResult.plot`.
"""

from __future__ import annotations

import numpy as np

from .._errors import KrasovskiiError

__all__ = ["plot_roots", "plot_sigma", "sigma_curve", "sigma_grid", "new_axes",
           "plot_simulation", "plot_h2", "h2_grid", "plot_estimate"]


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


# ------------------------------------------------------------------ h2norm --plot
def _frobenius2(system, r, w):
    """||G(i w)||_F^2 of the channel w -> z at the frequencies ``w`` (in chunks)."""
    from .._judges.frequency import transfer_function
    out = np.empty(w.size)
    for i in range(0, w.size, 4096):
        G = transfer_function(system, r, 1j * w[i:i + 4096])
        out[i:i + 4096] = np.sum(G.real ** 2 + G.imag ** 2, axis=(-2, -1))
    return out


def h2_grid(r, h2, points: int = 4000, omegas=None):
    """The frequencies :func:`plot_h2` draws ||G(i w)||_F^2 at: ``omegas``, or geometric
    from 1e-4 (linear where the ripple of e^{-i w r} needs it) up to where the energy left
    beyond the grid is about 1e-4 of ||G||_2^2 (from the closed-form tail of ``h2``:
    it decays like 1 / w), at least the band of ``h2``'s quadrature and 100 / r.

    Parameters
    ----------
    r : float
        The delay.
    h2 : H2NormResult
        The exact norm (its ``band`` W and ``tail`` share beyond W set the top).
    points : int
        Points of the geometric part of the default grid.
    omegas : array_like, optional
        The grid to use instead (finite, > 0, at least two).

    Returns
    -------
    ndarray
        Increasing frequencies > 0.
    """
    import math
    if omegas is not None:
        w = np.unique(np.asarray(omegas, dtype=float).ravel())
        if w.size < 2 or not np.all(np.isfinite(w)) or np.any(w <= 0):
            from .._errors import ValidationError
            raise ValidationError("omegas: expected at least two finite frequencies > 0")
        return w
    W = float(h2.band) if math.isfinite(float(h2.band)) and h2.band > 0 else 1e2
    top = max(W, 100.0 / r, 1e2)
    n2 = float(h2.h2_norm) ** 2 if math.isfinite(float(h2.h2_norm)) else 0.0
    if n2 > 0 and h2.tail > 0:  # the tail beyond w decays like c / w: c = W tail
        top = max(top, W * float(h2.tail) / (1e-4 * n2))
    return _frequency_grid(r, 1e-4, min(top, 1e6), int(points), cap=60000)


def plot_h2(system, r, *, K=None, bound=None, h2=None, points: int = 4000, omegas=None,
            path=None, ax=None, title=None):
    """||G(i w)||_F^2 over w on a log axis with the area under it shaded: the H2 energy,
    ||G||_2^2 = (1/pi) int_0^inf ||G(i w)||_F^2 dw.

    The legend (outside the data) gives the exact norm (:func:`krasovskii.h2_norm`, with
    its error estimate), the share of ||G||_2^2 the shaded area holds ((1/pi) x the area
    over the drawn grid, by the trapezoid rule, which is also the polygon drawn) and, when
    given, the certified bound of the functional.

    Parameters
    ----------
    system : DelaySystem
        The open loop (or a closed loop; see ``K``), channel w -> z with D2 = 0.
    r : float
        The delay.
    K : (p, n) array_like, optional
        A state-feedback gain: draw the closed loop u = K x (default: taken from
        ``bound`` when that is an :class:`~krasovskii.H2SynthesisResult`).
    bound : float, H2BoundResult or H2SynthesisResult, optional
        The certified upper bound on ||G||_2 (its ``h2_bound``), drawn in the legend.
    h2 : H2NormResult, optional
        The exact norm of the drawn system (computed when not given).
    points : int
        Points of the default frequency grid (:func:`h2_grid`).
    omegas : array_like, optional
        The frequency grid instead of the default one.
    path : str or path-like, optional
        Write the figure there (PNG, SVG or PDF by the suffix).
    ax : matplotlib.axes.Axes, optional
        Draw into these axes (default: a new figure).
    title : str, optional
        The first line of the title (the second names r, K and the norm).

    Returns
    -------
    matplotlib.axes.Axes
        Its first collection is the shaded polygon (the energy), its first line the curve.

    Raises
    ------
    KrasovskiiError
        When the norm is not finite (D2 != 0, unstable, unknown): there is no energy to
        shade; the message says why.
    """
    import math
    from .._judges.frequency.h2 import h2_norm
    from .._validate import as_matrix
    if bound is not None and not isinstance(bound, (int, float)):
        if K is None and getattr(bound, "K", None) is not None:
            K = bound.K
        bound = getattr(bound, "h2_bound", None)
    if K is not None:
        K = as_matrix(K, "K", (system.p, system.n))
        system = system.closed_loop(K)
    if h2 is None:
        h2 = h2_norm(system, r)
    if not (h2.outcome in ("ok", "inaccurate") and math.isfinite(float(h2.h2_norm))):
        raise KrasovskiiError(f"plot_h2: no finite H2 norm to shade ({h2.outcome}: "
                              f"{h2.reason})")
    w = h2_grid(r, h2, points, omegas)
    f = _frobenius2(system, r, w)
    norm = float(h2.h2_norm)
    shown = float(np.trapezoid(f, w)) / math.pi if hasattr(np, "trapezoid") else \
        float(np.trapz(f, w)) / math.pi
    if ax is None:
        ax = new_axes(path, (7.5, 4.2))
    ax.fill_between(w, 0.0, f, color="tab:blue", alpha=0.3, lw=0,
                    label=(rf"H2 energy $\frac{{1}}{{\pi}}\int$ shaded = {shown:.6g}"
                           f"\n= {shown / norm ** 2:.5f} of " + r"$\|G\|_2^2$"
                           f" on [{w[0]:.2g}, {w[-1]:.3g}]") if norm > 0 else "H2 energy")
    ax.semilogx(w, f, color="k", lw=1.1, label=r"$\|G(i\omega)\|_F^2$")
    ax.plot([], [], " ", label=rf"exact $\|G\|_2$ = {norm:.10g} ± {h2.h2_error_estimate:.1g}"
                               rf", $\|G\|_2^2$ = {norm ** 2:.8g}")
    if bound is not None and math.isfinite(float(bound)):
        ax.plot([], [], " ", label=rf"certified bound {float(bound):.6g} "
                                   f"(bound / exact - 1 = {float(bound) / norm - 1:.3g})"
                if norm > 0 else f"certified bound {float(bound):.6g}")
    ax.set_xlabel(r"frequency $\omega$ (rad per unit time)")
    ax.set_ylabel(r"$\|G(i\omega)\|_F^2$")
    ax.set_xlim(w[0], w[-1])
    ax.set_ylim(0.0, 1.08 * float(np.nanmax(f)) if np.nanmax(f) > 0 else 1.0)
    sub = f"r = {r:g}{_gain_text(K)}, " + r"$\|G\|_2$" + f" = {norm:.6g}"
    if bound is not None and math.isfinite(float(bound)):
        sub += f" (certified ≤ {float(bound):.6g})"
    ax.set_title(f"{title}\n{sub}" if title else
                 f"H2 energy of the channel w -> z\n{sub}", fontsize=10)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    ax.grid(alpha=0.3, which="both")
    return finish_plot(ax, path)


# ------------------------------------------------------------------ estimate --plot
def plot_estimate(result, problem=None, *, T=None, w=None, history=1.0,
                  estimate_history=0.0, path=None):
    """The estimate against the state in simulation: a panel per state x_i with its
    estimate x^_i, and a last panel of the error ||x - x^|| (log scale) beside the decay
    e^{alpha t} of the error system's spectral abscissa alpha.

    The plant and the observer (E2) are simulated together, as the 2n-state loop of
    :func:`krasovskii.observer_loop` (u = K x^ for an output-feedback design, u = 0 for an
    estimator alone), from the plant's constant initial history ``history`` and the
    observer's ``estimate_history``, under the disturbance ``w``.

    Parameters
    ----------
    result : OutputFeedbackResult or EstimatorResult
        A design with its gain(s) (``design_output_feedback`` / ``design_estimator``).
    problem : Problem, optional
        For an :class:`~krasovskii.EstimatorResult`: the plant and its ``[measurement]``
        (a system file's ``.problem``); not needed for an output-feedback result.
    T : float, optional
        The final time (default 8 / |alpha| of the slowest design, between 2 and 20).
    w : callable, optional
        The disturbance t -> (q,) (default: a unit :func:`krasovskii.pulse` on every channel
        over the first quarter of [0, T]).
    history, estimate_history : float or (n,) array_like
        The constant initial histories of the plant (default 1) and the observer (default
        0: it knows nothing).
    path : str or path-like, optional
        Write the figure there.

    Returns
    -------
    matplotlib.figure.Figure
        Axes top to bottom: x_1 with x^_1, ..., x_n with x^_n, then ||x - x^||; the
        figure's ``simulation`` attribute is the SimulationResult of the 2n states.
    """
    import math
    import importlib.util
    from .._errors import ValidationError
    from .._judges.simulation import simulate
    from .._tasks.output_feedback import observer_loop
    from .pulses import pulse
    if importlib.util.find_spec("matplotlib") is None:  # pragma: no cover
        raise KrasovskiiError("plots need matplotlib: pip install 'krasovskii[plot]'")
    if getattr(result, "loop", None) is not None:  # output feedback
        loop, alpha_e = result.loop, result.error_abscissa
        slow, what = result.closed_loop_abscissa, f"u = K x^, K = {_short_gain(result.K)}"
    elif getattr(result, "L", None) is not None and hasattr(result, "error_system"):
        if problem is None or getattr(problem, "measurement", None) is None:
            raise ValidationError("problem: an estimator's plot needs the plant and its "
                                  "[measurement] (a system file's .problem)")
        plant = problem.system
        loop = observer_loop(plant, problem.measurement, np.zeros((plant.p, plant.n)),
                             result.L)
        alpha_e = slow = result.error_abscissa
        what = "estimator, u = 0"
    else:
        raise ValidationError("result: expected a design with its gains (an "
                              "OutputFeedbackResult or EstimatorResult with L)")
    n, r = loop.n // 2, float(result.r)
    if T is None:
        T = min(20.0, max(2.0, 8.0 / abs(slow))) if slow and slow < 0 else 10.0
    T = float(T)
    if w is None and loop.q:
        w = pulse(np.ones(loop.q), width=T / 4)
    h = np.concatenate([np.broadcast_to(np.asarray(history, float), (n,)),
                        np.broadcast_to(np.asarray(estimate_history, float), (n,))])
    t_eval = np.linspace(0.0, T, 801)
    sim = simulate(loop, r, T, w=w, history=h, t_eval=t_eval)
    t, X = np.asarray(sim.t), np.asarray(sim.x)
    x, xh = X[:, :n], X[:, n:]
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(8, 1.2 + 1.7 * (n + 1)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(n + 1, 1, sharex=True))
    for i in range(n):
        ax = axes[i]
        ax.plot(t, x[:, i], color=f"C{i}", lw=1.4, label=f"state $x_{i + 1}$")
        ax.plot(t, xh[:, i], color=f"C{i}", lw=1.4, ls="--",
                label=rf"estimate $\hat x_{i + 1}$")
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_ylabel(rf"$x_{i + 1}$, $\hat x_{i + 1}$")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    e = np.linalg.norm(x - xh, axis=1)
    ax = axes[-1]
    ax.semilogy(t, np.maximum(e, 1e-300), color="k", lw=1.2, label=r"$\|x - \hat x\|$")
    if alpha_e is not None and math.isfinite(float(alpha_e)) and e[0] > 0:
        ax.semilogy(t, e[0] * np.exp(float(alpha_e) * t), color="tab:red", lw=0.9, ls=":",
                    label=rf"$\|e(0)\|\,e^{{\alpha t}}$, error abscissa $\alpha$ = {alpha_e:.4g}")
    ax.set_ylim(max(float(np.min(e[e > 0])) if np.any(e > 0) else 1e-16,
                    1e-12 * float(np.max(e)) if np.max(e) > 0 else 1e-16) / 3,
                3 * float(np.max(e)) if np.max(e) > 0 else 1.0)
    ax.set_ylabel(r"error $\|x - \hat x\|$")
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    axes[-1].set_xlim(0.0, T)
    axes[-1].set_xlabel("t")
    wdesc = getattr(w, "description", "given w") if w is not None else "w = 0"
    fig.suptitle(f"State and estimate ({what}), r = {r:g}, L = {_short_gain(result.L)}\n"
                 f"x(θ) = {np.asarray(history).tolist()}, x^(θ) = "
                 f"{np.asarray(estimate_history).tolist()} on [-r, 0]; {wdesc}", fontsize=10)
    fig.simulation = sim
    if path is not None:
        fig.savefig(str(path), dpi=130)
    return fig
