"""The frequency response of every input channel, [u; w] -> z, on a grid of frequencies.

    H(s) = C(s) (s I - A(s))^{-1} [B1 B2] + [D1 D2],

with A(s), C(s) as in :mod:`.transfer` (the delay e^{-s r} and the kernel's J(s) in closed
form).  With further delays h_k the input matrices are B1 + sum_k B1_k e^{-s h_k},
B2 + sum_k B2_k e^{-s h_k} and the feedthrough D1 + sum_k D1_k e^{-s h_k}.  Under a gain K (u = K x) the closed loop (3) has only the disturbance w as input.
``as_control=True`` returns python-control's ``FrequencyResponseData`` (python-control is
imported only then).
"""

from __future__ import annotations

import numpy as np

from ..._validate import as_positive
from ..._errors import KrasovskiiError, ValidationError
from ..._model.system import DelaySystem
from ..spectrum.characteristic import check_system
from .transfer import Channel

__all__ = ["frequency_response"]


def frequency_response(system: DelaySystem, r, omegas, *, K=None, as_control: bool = False):
    """H(i omega) of eq (1) from the inputs [u; w] to the output z, at each omega.

    Parameters
    ----------
    system : DelaySystem
    r : float
        The delay, r > 0.
    omegas : float or 1-D array_like of float
        Frequencies in rad per unit time (finite).
    K : (p, n) array_like, optional
        A state-feedback gain: the response of the closed loop (3) under u = K x, whose
        only input is w.
    as_control : bool
        Return a ``control.FrequencyResponseData`` (python-control) instead of an array.

    Returns
    -------
    ndarray of complex, shape (len(omegas), m, p + q)
        Axis order (omega, outputs, inputs), never squeezed; the inputs are u then w
        (only w under a gain).  NaN where i omega is a characteristic root.
    control.FrequencyResponseData
        With ``as_control=True``: the same data, inputs labelled ``u[i]``, ``w[j]`` and
        outputs ``z[k]`` as in :meth:`DelaySystem.to_statespace`.

    Raises
    ------
    ValidationError
        Not a DelaySystem, r not positive, non-finite or complex frequencies; with
        ``as_control``, a system without an input or an output.
    DimensionError
        K of the wrong shape.

    Notes
    -----
    The response exists whether or not the system is stable; it is the L2 gain only for
    an exponentially stable system (:func:`~krasovskii._judges.frequency.l2_gain`).
    """
    check_system(system)
    r = as_positive(r, "r")
    try:
        w = np.asarray(omegas, dtype=float)
    except (TypeError, ValueError):
        raise ValidationError(f"omegas: expected real frequencies, got {omegas!r}"[:200]) from None
    if w.ndim > 1:
        raise ValidationError(f"omegas: expected a 1-D array of frequencies, got shape {w.shape}")
    w = np.atleast_1d(w)
    if not np.all(np.isfinite(w)):
        raise ValidationError("omegas: expected finite frequencies, got NaN or inf")
    plant = system if K is None else system.closed_loop(K)
    p, q = plant.p, plant.q
    if plant.m == 0 or p + q == 0:
        H = np.zeros((w.size, plant.m, p + q), complex)
    else:
        H = Channel(plant, r, all_inputs=True).G(1j * w)
    if not as_control:
        return H
    if H.shape[1] == 0 or H.shape[2] == 0:
        raise ValidationError(f"as_control: the system has {plant.m} outputs and {p + q} "
                              "inputs; a frequency response needs at least one of each")
    try:
        import control
    except ImportError:  # pragma: no cover - depends on the environment
        raise KrasovskiiError("as_control=True needs python-control: "
                              "pip install 'krasovskii[control]'") from None
    inputs = [f"u[{i}]" for i in range(p)] + [f"w[{j}]" for j in range(q)]
    outputs = [f"z[{k}]" for k in range(plant.m)]
    return control.FrequencyResponseData(np.transpose(H, (1, 2, 0)), w,
                                         inputs=inputs, outputs=outputs)
