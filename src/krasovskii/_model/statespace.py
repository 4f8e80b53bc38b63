"""python-control interop for :class:`~krasovskii._model.system.DelaySystem`.

The delay-free part of eq (1) is an ordinary state-space system

    x' = A1 x + [B1 B2] [u; w],      z = C1 x + [D1 D2] [u; w],

which python-control holds as a ``control.StateSpace``.  These two functions are bound to
:class:`DelaySystem` as :meth:`~DelaySystem.from_statespace` (a classmethod) and
:meth:`~DelaySystem.to_statespace`.  A state-space object is read by duck typing (its
``A``, ``B``, ``C``, ``D`` and ``dt`` attributes), so python-control is imported only when
a ``control.StateSpace`` is built (``pip install 'krasovskii[control]'``).
"""

from __future__ import annotations

import numbers

import numpy as np

from .._validate import as_matrix
from .._errors import DimensionError, KrasovskiiError, ValidationError

__all__ = ["from_statespace", "to_statespace"]


def _require_control():
    try:
        import control
    except ImportError:  # pragma: no cover - depends on the environment
        raise KrasovskiiError("python-control interop needs the control package: "
                              "pip install 'krasovskii[control]'") from None
    return control


def from_statespace(cls, ss, *, inputs, A2=None, A3=None, C2=None, C3=None, basis=None):
    """The delay system whose delay-free part is the state-space system ``ss``.

    ``ss`` is read as (A1, [B1 B2], C1, [D1 D2]): its first ``inputs`` inputs are the
    control u, the others the disturbance w.  The delay terms of eq (1) are added from the
    keyword arguments.

    Parameters
    ----------
    ss : control.StateSpace or any object with ``A``, ``B``, ``C``, ``D``
        A continuous-time system (``dt`` 0 or None when it has one).
    inputs : int
        How many of the inputs of ``ss`` are the control input u (0 <= inputs <= ninputs).
    A2 : (n, n) array_like, optional
        The discrete-delay term A2 x(t - r).
    A3 : (n, n rho) array_like, optional
        The kernel coefficients, A3~(tau) = A3 (m(tau) (x) I_n); needs ``basis``.
    C2, C3 : array_like, optional
        The same for the output equation.
    basis : KernelBasis, optional
        The kernel functions m(tau).

    Returns
    -------
    DelaySystem

    Raises
    ------
    ValidationError
        ``ss`` lacks a state-space matrix, is discrete-time, or ``inputs`` is not an
        integer in [0, ninputs].
    DimensionError
        The matrices do not fit together (the message names the field).

    Examples
    --------
    >>> import control
    >>> from krasovskii import DelaySystem
    >>> ss = control.ss([[0.0, 1.0], [-2.0, -1.0]], [[0.0, 0.0], [1.0, 0.5]],
    ...                 [[1.0, 0.0]], [[0.0, 0.0]])
    >>> DelaySystem.from_statespace(ss, inputs=1, A2=[[0, 0], [-0.5, 0]])
    DelaySystem(n=2, p=1, q=1, m=1, rho=1, basis=KernelBasis([1]))
    """
    mats = {}
    for name in "ABCD":
        if not hasattr(ss, name):
            raise ValidationError(f"ss: expected a state-space system with A, B, C, D, got "
                                  f"{type(ss).__name__} without {name}")
        mats[name] = np.asarray(getattr(ss, name))
    dt = getattr(ss, "dt", 0)
    if dt not in (0, None) and dt is not False:
        raise ValidationError(f"ss: expected a continuous-time system (dt = 0), got dt = {dt!r}")
    A = as_matrix(mats["A"], "ss.A")
    n = A.shape[0]
    B = as_matrix(_empty_as(mats["B"], (n, 0)), "ss.B", (n, None))
    C = as_matrix(_empty_as(mats["C"], (0, n)), "ss.C", (None, n))
    nin, nout = B.shape[1], C.shape[0]
    D = as_matrix(_empty_as(mats["D"], (nout, nin)), "ss.D", (nout, nin))
    if isinstance(inputs, bool) or not isinstance(inputs, numbers.Integral) \
            or not 0 <= int(inputs) <= nin:
        raise ValidationError(f"inputs: expected an integer in [0, {nin}] (the number of "
                              f"control inputs u among the {nin} inputs of ss), got {inputs!r}")
    p = int(inputs)
    if nout == 0 and (C2 is not None or C3 is not None):
        raise DimensionError("C2/C3: the state-space system has no output to add them to")
    kwargs = dict(A1=A, A2=A2, A3=A3, B1=B[:, :p], B2=B[:, p:], basis=basis)
    if nout:
        kwargs.update(C1=C, C2=C2, C3=C3, D1=D[:, :p], D2=D[:, p:])
    return cls(**kwargs)


def _empty_as(X, shape):
    """An empty matrix (python-control stores "no inputs" as ``[]``) in its 2-D shape."""
    return np.zeros(shape) if X.size == 0 and 0 in shape else X


def to_statespace(self):
    """The delay-free part of eq (1) as a ``control.StateSpace``: (A1, [B1 B2], C1, [D1 D2]).

    The delay terms A2, A3, C2, C3 are left out (a state-space system cannot hold them);
    :func:`krasovskii._judges.frequency.frequency_response` evaluates the whole system.
    Inputs are labelled ``u[i]`` then ``w[j]``, outputs ``z[k]``, states ``x[i]``, so that
    ``DelaySystem.from_statespace(sys.to_statespace(), inputs=sys.p, A2=sys.A2, ...)``
    gives back the same system.

    Returns
    -------
    control.StateSpace
        Continuous-time (dt = 0).

    Raises
    ------
    KrasovskiiError
        python-control is not installed.
    ValidationError
        python-control refuses the matrices (version 0.10 cannot hold a one-state system
        without inputs).
    """
    control = _require_control()
    B = np.hstack([self.B1, self.B2])
    D = np.hstack([self.D1, self.D2])
    labels = {"inputs": [f"u[{i}]" for i in range(self.p)] + [f"w[{j}]" for j in range(self.q)],
              "outputs": [f"z[{k}]" for k in range(self.m)],
              "states": [f"x[{i}]" for i in range(self.n)]}
    # python-control misreads an empty label list as a size: give labels only where present
    labels = {k: v for k, v in labels.items() if v}
    try:
        return control.StateSpace(np.array(self.A1), B, np.array(self.C1), D, dt=0, **labels)
    except (ValueError, TypeError) as exc:  # e.g. python-control 0.10 and a 1 x 0 matrix B
        raise ValidationError(f"to_statespace: python-control cannot hold this system "
                              f"(n={self.n}, {B.shape[1]} inputs, {self.m} outputs): "
                              f"{' '.join(str(exc).split())}") from None
