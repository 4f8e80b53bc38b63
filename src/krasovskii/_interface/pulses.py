"""Disturbances for time responses: smooth pulses, one channel after the other.

:func:`pulse` and :func:`staggered_pulses` are the ``w=`` of :func:`krasovskii.simulate`
used by the figures (:mod:`.figures`), the report and the docs.
"""

from __future__ import annotations

import numpy as np

__all__ = ["pulse", "staggered_pulses"]


def pulse(amplitude, *, width=4.0, start=0.0):
    """A smooth disturbance pulse w(t) = amplitude sin^2(pi (t - start) / width) on
    [start, start + width], zero elsewhere (continuous with its derivative).

    Parameters
    ----------
    amplitude : float or array_like
        The peak, one entry per disturbance channel.
    width : float
        The pulse's duration.
    start : float
        When it starts.

    Returns
    -------
    callable
        ``w(t)``, an array of the channels' values (the ``w=`` of :func:`simulate`), with a
        ``description``.

    Examples
    --------
    >>> w = pulse([1.0, 0.5], width=2.0)
    >>> w(1.0).tolist(), w(3.0).tolist()
    ([1.0, 0.5], [0.0, 0.0])
    """
    amp = np.atleast_1d(np.asarray(amplitude, dtype=float))

    def w(t):
        s = t - start
        return amp * (np.sin(np.pi * s / width) ** 2 if 0.0 <= s <= width else 0.0)

    shown = "[" + ", ".join(f"{v:.5g}" for v in amp) + "]"
    w.description = (f"pulse {shown} sin^2(pi t/{width:g}) on "
                     f"[{start:g}, {start + width:g}]")
    return w


def staggered_pulses(q, *, width=4.0, gap=1.0):
    """The default disturbance: a unit :func:`pulse` on each channel in turn (channel j on
    [j (width + gap), j (width + gap) + width]), so that every channel's effect is seen.

    Parameters
    ----------
    q : int
        The number of disturbance channels.
    width, gap : float
        Each pulse's duration, and the pause between two.

    Returns
    -------
    callable
        ``w(t)`` (the ``w=`` of :func:`simulate`), with a ``description`` and ``end`` (when
        the last pulse ends).

    Examples
    --------
    >>> w = staggered_pulses(2)
    >>> w.end, w(2.0).tolist(), w(7.0).tolist()
    (9.0, [1.0, 0.0], [0.0, 1.0])
    """
    parts = [pulse(np.eye(q)[j], width=width, start=j * (width + gap)) for j in range(q)]

    def w(t):
        return sum(f(t) for f in parts)

    w.description = (f"unit sin^2 pulses of width {width:g}, one channel after the other "
                     f"(every {width + gap:g})")
    w.end = q * (width + gap) - gap
    return w
