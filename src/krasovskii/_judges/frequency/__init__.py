"""Frequency response and L2 gain (H-infinity norm) of the disturbance channel w -> z.

With u = 0 (apply :meth:`DelaySystem.closed_loop` first for a closed loop) the transfer
function is G(s) = C(s) (s I - A(s))^{-1} B2 + D2, and for an exponentially stable system
the L2 gain is sup_w sigma_max(G(i w)).

Modules:

``transfer``
    The channel w -> z at one delay (batched G(s), the high-frequency envelope and tail
    bound) and :func:`transfer_function`.
``result``
    :class:`L2GainResult` (gain, status and the reason when it is not "ok").
``l2gain``
    The search for the peak of sigma_max G(i w): :func:`l2_gain`.
``response``
    :func:`frequency_response`: every input channel [u; w] -> z on a frequency grid, as
    an array or a python-control ``FrequencyResponseData``.
"""

from __future__ import annotations

from .l2gain import l2_gain
from .response import frequency_response
from .result import L2GainResult
from .transfer import transfer_function

__all__ = ["transfer_function", "l2_gain", "L2GainResult", "frequency_response"]
