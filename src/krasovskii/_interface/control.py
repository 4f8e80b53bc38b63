"""python-control at the edge: a designed gain as a ``control.StateSpace``.

The model and the judges read and build python-control objects where the interop is
theirs (:meth:`DelaySystem.from_statespace`, :meth:`DelaySystem.to_statespace`,
:func:`~krasovskii._judges.frequency.frequency_response` with ``as_control=True``); what
is left for the user's side of a design lives here.  Needs the ``control`` extra
(``pip install 'krasovskii[control]'``).
"""

from __future__ import annotations

import numpy as np

from .._validate import as_matrix
from .._errors import KrasovskiiError, ValidationError

__all__ = ["gain_as_statespace"]


def gain_as_statespace(K):
    """The state feedback u = K x as a static ``control.StateSpace`` (no states, D = K).

    Parameters
    ----------
    K : (p, n) array_like, or a result with a ``K`` attribute
        A gain, e.g. ``synthesize(...).K``, or the :class:`SynthesisResult` itself.

    Returns
    -------
    control.StateSpace
        Continuous-time (dt = 0), inputs ``x[i]`` and outputs ``u[j]``, so that
        ``control.feedback(plant, gain_as_statespace(K), sign=1)`` closes u = K x around
        a plant whose outputs are its states.

    Raises
    ------
    ValidationError, DimensionError
        K is not a finite numeric matrix (or the result has no gain).
    KrasovskiiError
        python-control is not installed.

    Examples
    --------
    >>> gain_as_statespace([[1.7839, -6.3792]]).D
    array([[ 1.7839, -6.3792]])
    """
    try:
        import control
    except ImportError:  # pragma: no cover - depends on the environment
        raise KrasovskiiError("gain_as_statespace needs python-control: "
                              "pip install 'krasovskii[control]'") from None
    if hasattr(K, "K") and not isinstance(K, (np.ndarray, list, tuple)):
        K = K.K
    if K is None:
        raise ValidationError("K: expected a gain matrix (p, n), got None (no design?)")
    Km = as_matrix(K, "K", allow_vector=True)
    p, n = Km.shape
    return control.StateSpace(np.zeros((0, 0)), np.zeros((0, n)), np.zeros((p, 0)),
                              np.array(Km), dt=0,
                              inputs=[f"x[{i}]" for i in range(n)],
                              outputs=[f"u[{j}]" for j in range(p)])
