"""The picture of a stability chart (matplotlib, the optional ``plot`` extra).

A filled contour of the spectral abscissa over (r, parameter) on a diverging scale centred
at 0 (blue: stable, red: unstable), the zero level drawn as a black line (the stability
boundary), the LMI-certified cells hatched, cells whose abscissa is unknown in grey.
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
    from matplotlib import colors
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
        lim_lo = min(lo, -1e-9)
        lim_hi = max(hi, 1e-9)
        norm = colors.TwoSlopeNorm(vmin=lim_lo, vcenter=0.0, vmax=lim_hi)
        levels = np.unique(np.concatenate([np.linspace(lim_lo, 0, 11), np.linspace(0, lim_hi, 11)]))
        cs = ax.contourf(rs, ps, np.ma.masked_invalid(a), levels=levels, cmap="RdBu_r",
                         norm=norm)
        cb = ax.figure.colorbar(cs, ax=ax)
        cb.set_label("spectral abscissa max Re s")
        if lo < 0 < hi:
            ax.contour(rs, ps, np.ma.masked_invalid(a), levels=[0.0], colors="k",
                       linewidths=1.2)
            handles.append(Line2D([], [], color="k", lw=1.2, label="abscissa = 0"))
    elif finite.size:
        ax.pcolormesh(_edges(rs), _edges(ps), np.ma.masked_invalid(a), cmap="RdBu_r",
                      norm=colors.CenteredNorm(0.0))
    if np.any(cert):
        # each certified cell (the area nearer its grid point than any other) hatched
        pc = ax.pcolor(_edges(rs), _edges(ps), np.ma.masked_where(~cert, np.ones(a.shape)),
                       hatch="////", facecolor="none", edgecolor="0.1", linewidth=0.0)
        pc.set_facecolor("none")
        degs = ds["degree"].transpose(param, "r").values[cert] if "degree" in ds else []
        used = sorted({int(d) for d in degs if d >= 0})
        deg = ("" if not used else f", degree {used[0]}" if len(used) == 1
               else ", degrees " + ", ".join(map(str, used)))
        handles.append(Patch(facecolor="none", edgecolor="k", hatch="///",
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
    if handles:
        ax.legend(handles=handles, loc="upper right", fontsize=8, framealpha=0.9)
    return finish_plot(ax, path)
