"""The picture of a stability chart (matplotlib, the optional ``plot`` extra).

A filled contour of the spectral abscissa over (r, parameter) on a diverging scale centred
at 0 (blue: stable, red: unstable; white at 0), its levels and colourbar ticks round
numbers over the abscissa's range (each side of 0 its own levels, so a chart with a small
stable region still shows it in full colour; an all-stable chart is all blue, its ticks
distinct), the zero level drawn as a black line (the stability boundary), the
LMI-certified cells lightly hatched over the colours, cells whose abscissa is unknown in
grey; the legend below the axes, off the data.
"""

from __future__ import annotations

import numpy as np

from .plot import finish_plot, new_axes

__all__ = ["plot_chart"]


def _edges(x):
    x = np.asarray(x, dtype=float)
    if x.size == 1:
        return np.array([x[0] - 0.5, x[0] + 0.5])
    mid = 0.5 * (x[1:] + x[:-1])
    return np.concatenate([[x[0] - (mid[0] - x[0])], mid, [x[-1] + (x[-1] - mid[-1])]])


def _levels(lo: float, hi: float) -> np.ndarray:
    """Round contour levels covering [lo, hi]; 0 is one of them when lo < 0 < hi, and each
    side of 0 has levels of its own step (about eight)."""
    from matplotlib.ticker import MaxNLocator
    if lo < 0.0 < hi:
        neg = MaxNLocator(nbins=8).tick_values(lo, 0.0)
        pos = MaxNLocator(nbins=8).tick_values(0.0, hi)
        levels = np.concatenate([neg[neg < 0.0], [0.0], pos[pos > 0.0]])
    else:
        levels = MaxNLocator(nbins=10).tick_values(lo, hi)
    levels = np.unique(levels)
    if levels.size < 2 or levels[0] > lo or levels[-1] < hi:  # a flat field
        pad = max(abs(lo), abs(hi), 1.0) * 1e-3
        levels = np.array([lo - pad, hi + pad])
    return levels


def _norm(levels):
    """Blue below 0, red above, white at 0: both halves in full colour when the levels
    straddle 0, else the one side from white (|abscissa| = 0) to full (the largest)."""
    from matplotlib import colors
    lo, hi = float(levels[0]), float(levels[-1])
    if lo < 0.0 < hi:
        return colors.TwoSlopeNorm(vmin=lo, vcenter=0.0, vmax=hi)
    m = max(abs(lo), abs(hi))
    return colors.Normalize(vmin=-m, vmax=m)


HATCH_COLOR = (0.1, 0.1, 0.1, 0.55)


def _hatch_certified(ax, rs, ps, a, cert):
    """Hatch the LMI-certified part of the chart, lightly (the colours beneath stay
    readable).  On a 2-D grid: the region of the certified grid points as the contours
    draw it (halfway to the next point), clipped to where the abscissa is negative -- a
    certificate lies inside the stable region, and so does its hatch; on one row or
    column: the cells nearest the certified points."""
    if rs.size > 1 and ps.size > 1:
        hatch = ax.contourf(rs, ps, cert.astype(float), levels=[0.5, 1.5], colors="none",
                            hatches=["//"])
        finite = a[np.isfinite(a)]
        if finite.size and np.min(finite) < 0.0 < np.max(finite):
            stable = ax.contourf(rs, ps, np.ma.masked_invalid(a),
                                 levels=[float(np.min(finite)) - 1.0, 0.0], alpha=0.0)
            paths = stable.get_paths()
            if paths:
                hatch.set_clip_path(paths[0], ax.transData)
            stable.remove()
    else:
        hatch = ax.pcolor(_edges(rs), _edges(ps), np.ma.masked_where(~cert, np.ones(a.shape)),
                          hatch="//", facecolor="none", linewidth=0.0)
        hatch.set_facecolor("none")
    hatch.set_edgecolor(HATCH_COLOR)
    if hasattr(hatch, "set_hatchcolor"):  # matplotlib >= 3.10 keeps it apart from the edge
        hatch.set_hatchcolor(HATCH_COLOR)
    hatch.set_linewidth(0.0)
    if hasattr(hatch, "set_hatch_linewidth"):
        hatch.set_hatch_linewidth(0.6)
    return hatch


def plot_chart(ds, *, path=None, title=None):
    """Draw the chart Dataset ``ds`` (see :func:`krasovskii._studies.stability_chart`).

    Parameters
    ----------
    ds : xarray.Dataset
        Dimensions ``r`` and the parameter; variables ``abscissa`` and ``certified``.
    path : str, optional
        Write a PNG there.

    Returns
    -------
    matplotlib.axes.Axes
    """
    from matplotlib.patches import Patch
    from matplotlib.lines import Line2D
    param = [d for d in ds["abscissa"].dims if d != "r"][0]
    rs, ps = ds["r"].values, ds[param].values
    a = ds["abscissa"].transpose(param, "r").values
    cert = ds["certified"].transpose(param, "r").values
    ax = new_axes(path, figsize=(8, 5))
    ax.set_facecolor("0.8")  # unknown (NaN) cells show the background
    handles = []
    finite = a[np.isfinite(a)]
    if finite.size and rs.size > 1 and ps.size > 1:
        lo, hi = float(np.min(finite)), float(np.max(finite))
        levels = _levels(lo, hi)
        cs = ax.contourf(rs, ps, np.ma.masked_invalid(a), levels=levels, cmap="RdBu_r",
                         norm=_norm(levels))
        cb = ax.figure.colorbar(cs, ax=ax, ticks=levels)
        cb.set_label("spectral abscissa max Re s  (< 0 stable, > 0 unstable)")
        if lo < 0 < hi:
            ax.contour(rs, ps, np.ma.masked_invalid(a), levels=[0.0], colors="k",
                       linewidths=1.2)
            handles.append(Line2D([], [], color="k", lw=1.2, label="abscissa = 0"))
    elif finite.size:
        levels = _levels(float(np.min(finite)), float(np.max(finite)))
        mesh = ax.pcolormesh(_edges(rs), _edges(ps), np.ma.masked_invalid(a), cmap="RdBu_r",
                             norm=_norm(levels))
        cb = ax.figure.colorbar(mesh, ax=ax, ticks=levels)
        cb.set_label("spectral abscissa max Re s  (< 0 stable, > 0 unstable)")
    if np.any(cert):
        _hatch_certified(ax, rs, ps, a, cert)
        degs = ds["degree"].transpose(param, "r").values[cert] if "degree" in ds else []
        used = sorted({int(d) for d in degs if d >= 0})
        deg = ("" if not used else f", degree {used[0]}" if len(used) == 1
               else ", degrees " + ", ".join(map(str, used)))
        handles.append(Patch(facecolor="none", edgecolor=HATCH_COLOR, hatch="//",
                             label=f"LMI certified (49)+(52){deg}"))
    if np.any(~np.isfinite(a)) and finite.size:
        handles.append(Patch(facecolor="0.8", edgecolor="0.5", label="abscissa unknown"))
    ax.set_xlabel("delay r")
    ax.set_ylabel(param)
    if rs.size > 1:
        ax.set_xlim(rs[0], rs[-1])
    if ps.size > 1:
        ax.set_ylim(ps[0], ps[-1])
    default = (f"Stability chart: spectral abscissa over (r, {param})" if finite.size else
               f"Stability chart: LMI-certified cells over (r, {param}), roots not computed")
    ax.set_title(title or default)
    if handles:  # below the axes: the data, the boundary above all, stay uncovered
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.12),
                  ncol=min(3, len(handles)), fontsize=8, frameon=False)
    return finish_plot(ax, path)
