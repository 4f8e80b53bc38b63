"""python-control interop for :class:`~krasovskii._model.system.DelaySystem`.

The delay-free part of eq (1) is an ordinary state-space system

    x' = A1 x + [B1 B2] [u; w],      z = C1 x + [D1 D2] [u; w],

which python-control holds as a ``control.StateSpace``.  These functions are bound to
:class:`DelaySystem` as :meth:`~DelaySystem.from_statespace` (a classmethod),
:meth:`~DelaySystem.from_delay_lft` (a classmethod: the LFT form of MATLAB's
``getDelayModel``, ControlSystems.jl's ``DelayLtiSystem`` and python-control's proposed
``DelayLTI``, exact delays) and :meth:`~DelaySystem.to_statespace` (the delay-free part,
or with ``pade=(r, order)`` every discrete delay replaced by its Pade approximation).  A state-space object is read by duck typing (its
``A``, ``B``, ``C``, ``D`` and ``dt`` attributes), so python-control is imported only when
a ``control.StateSpace`` is built (``pip install 'krasovskii[control]'``).
"""

from __future__ import annotations

import numbers

import numpy as np

from .._validate import as_matrix
from .._errors import DimensionError, KrasovskiiError, ValidationError

__all__ = ["from_statespace", "to_statespace", "from_delay_lft", "pade_coefficients"]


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


def to_statespace(self, *, pade=None, delay_free: bool = False):
    """Eq (1) as a ``control.StateSpace``, only where that is the system or asked for by name:
    with ``pade=(r, order)`` the whole system with every discrete delay approximated; with
    ``delay_free=True`` the delay-free part (A1, [B1 B2], C1, [D1 D2]).

    A state-space system cannot hold the delay terms (A2, A3, C2, C3, the further delays and
    kernel segments).  A system that has any is therefore refused unless one of the two
    approximations is named; ``delay_free=True`` then leaves them out with a
    :class:`~krasovskii.ApproximationWarning` saying which.  A system without delay terms
    converts exactly, with neither.
    :func:`krasovskii._judges.frequency.frequency_response` evaluates the whole system.
    With ``pade=(r, order)`` every discrete delay h_k at the analysis delay r (the paper's
    x(t - r) and each :class:`~krasovskii.DelayTerm`) is replaced by the [order/order] Pade
    approximation of e^{-s h_k} (:func:`pade_coefficients`, the same as
    ``control.pade(h_k, order)``) on each delayed channel (the columns of x, u, w that the
    delay's matrices use), giving a rational model of n + (channels x order) states.
    Inputs are labelled ``u[i]`` then ``w[j]``, outputs ``z[k]``, states ``x[i]``, so that
    ``DelaySystem.from_statespace(sys.to_statespace(delay_free=True), inputs=sys.p,
    A2=sys.A2, ...)`` gives back the same system.

    Parameters
    ----------
    pade : (float, int), optional
        ``(r, order)``: the analysis delay r (it fixes every delay that moves with r) and the
        order of the Pade approximation (1 to 10).
    delay_free : bool
        Return the delay-free part even though the system has delay terms (they are left
        out, with an :class:`~krasovskii.ApproximationWarning`).

    Returns
    -------
    control.StateSpace
        Continuous-time (dt = 0).  With ``pade``, the states are x then the states of the
        approximations, labelled ``pade{k}[i]``.

    Raises
    ------
    KrasovskiiError
        python-control is not installed.
    ValidationError
        The system has delay terms and neither ``pade`` nor ``delay_free`` was given;
        python-control refuses the matrices (version 0.10 cannot hold a one-state system
        without inputs); both ``pade`` and ``delay_free`` are given; ``pade`` is malformed, a delay is not > 0 at r, or the system has a
        distributed term (a Pade approximation replaces discrete delays only).

    Examples
    --------
    >>> import krasovskii as kr
    >>> plant = kr.DelaySystem(A1=[[-1.0]], B1=[[0.0]], C1=[[1.0]],
    ...                        delays=[kr.DelayTerm("r", B1=[[1.0]])])
    >>> plant.to_statespace(pade=(0.5, 3)).nstates
    4
    """
    if pade is not None and delay_free:
        raise ValidationError("to_statespace: give pade=(r, order) or delay_free=True, not both")
    dropped = _delay_terms(self)
    if dropped and pade is None and not delay_free:
        raise ValidationError(
            f"to_statespace: the system has delay terms ({', '.join(dropped)}) that a "
            "state-space model cannot hold; ask for an approximation by name: "
            "pade=(r, order) (every discrete delay by its Pade approximation) or "
            "delay_free=True (the delay-free part, the delay terms left out)")
    control = _require_control()
    if pade is not None:
        return _pade_statespace(self, control, pade)
    if dropped:
        import warnings
        from .._errors import ApproximationWarning
        warnings.warn(f"to_statespace(delay_free=True): the delay terms {', '.join(dropped)} "
                      "are left out of the StateSpace", ApproximationWarning, stacklevel=2)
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


def _delay_terms(system) -> list:
    """The names of the non-zero delay terms of ``system`` (empty: delay-free)."""
    names = [k for k in ("A2", "A3", "C2", "C3") if np.any(getattr(system, k))]
    names += [f"delay[{k}]" for k in range(len(system.delays))]
    names += [f"kernel[{j}]" for j in range(len(system.segments))]
    return names


# ------------------------------------------------------------------ Pade
def pade_coefficients(T: float, order: int):
    """The [order/order] Pade approximation of e^{-s T}: numerator and denominator
    coefficients, highest power first, the leading one 1 (as ``control.pade``).

    num(s) = sum_k c_k (-T s)^k, den(s) = sum_k c_k (T s)^k with
    c_k = (2N - k)! N! / ((2N)! k! (N - k)!), N = order.

    Parameters
    ----------
    T : float
        The delay, >= 0.
    order : int
        N >= 0.

    Returns
    -------
    num, den : list of float

    Examples
    --------
    >>> pade_coefficients(1.0, 2)
    ([1.0, -6.0, 12.0], [1.0, 6.0, 12.0])
    """
    from math import factorial
    N = int(order)
    T = float(T)
    if T == 0 or N == 0:
        return [1.0], [1.0]
    c = [factorial(2 * N - k) * factorial(N) / (factorial(2 * N) * factorial(k)
                                                * factorial(N - k)) for k in range(N + 1)]
    num = [c[k] * (-T) ** k for k in range(N + 1)][::-1]
    den = [c[k] * T ** k for k in range(N + 1)][::-1]
    lead = den[0]
    return [x / lead for x in num], [x / lead for x in den]


def _pade_block(h, order):
    """(Ap, Bp, Cp, Dp) of one scalar channel delayed by h: a realisation of num/den."""
    num, den = pade_coefficients(h, order)
    N = len(den) - 1
    # controllable canonical form of num/den (both monic-normalised, degree N)
    a = np.array(den[1:])
    b = np.array(num)
    Dp = np.array([[b[0]]])
    Ap = np.zeros((N, N))
    Ap[0, :] = -a
    Ap[1:, :-1] = np.eye(N - 1)
    Bp = np.zeros((N, 1))
    Bp[0, 0] = 1.0
    Cp = (b[1:] - b[0] * a).reshape(1, N)
    return Ap, Bp, Cp, Dp


def _pade_statespace(system, control, pade):
    if isinstance(pade, (str, bytes)) or not hasattr(pade, "__len__") or len(pade) != 2:
        raise ValidationError(f"pade: expected (r, order), got {pade!r}")
    r, order = pade
    if isinstance(r, bool) or not isinstance(r, numbers.Real) or not np.isfinite(r) or r <= 0:
        raise ValidationError(f"pade: the delay r must be a number > 0, got {r!r}")
    if isinstance(order, bool) or not isinstance(order, numbers.Integral) \
            or not 1 <= int(order) <= 10:
        raise ValidationError(f"pade: the order must be an integer in [1, 10], got {order!r}")
    if system.distributed_terms(r):
        raise ValidationError("pade: the system has a distributed term (A3/C3 or a "
                              "[[kernel]] segment); a Pade approximation replaces discrete "
                              "delays only")
    n, p, q, m = system.n, system.p, system.q, system.m
    A = [np.array(system.A1)]
    B = np.hstack([system.B1, system.B2])
    C = [np.array(system.C1)]
    D = np.hstack([system.D1, system.D2])
    # the signal zeta = [x; u; w] = Sx x + Sv [u; w]
    Sx = np.vstack([np.eye(n), np.zeros((p + q, n))])
    Sv = np.vstack([np.zeros((n, p + q)), np.eye(p + q)])
    blocks = []  # (M rows into x', N rows into z, selected columns, Ap, Bp, Cp, Dp)
    for term in system.discrete_terms(r):
        M = np.hstack([term.A, term.B1, term.B2])
        Nz = np.hstack([term.C, term.D1, np.zeros((m, q))])
        cols = [j for j in range(n + p + q) if np.any(M[:, j]) or np.any(Nz[:, j])]
        if not cols:
            continue
        Ap, Bp, Cp, Dp = _pade_block(term.h, int(order))
        c = len(cols)
        I = np.eye(c)
        blocks.append((M[:, cols], Nz[:, cols], cols, np.kron(I, Ap), np.kron(I, Bp),
                       np.kron(I, Cp), np.kron(I, Dp)))
    nx = n + sum(b[3].shape[0] for b in blocks)
    Afull = np.zeros((nx, nx))
    Bfull = np.zeros((nx, p + q))
    Cfull = np.zeros((m, nx))
    Dfull = D.copy()
    Afull[:n, :n] = A[0]
    Bfull[:n] = B
    Cfull[:, :n] = C[0]
    off = n
    for M, Nz, cols, Ap, Bp, Cp, Dp in blocks:
        k = Ap.shape[0]
        Sxk, Svk = Sx[cols], Sv[cols]
        # xi' = Ap xi + Bp zeta, delayed zeta = Cp xi + Dp zeta
        Afull[off:off + k, off:off + k] = Ap
        Afull[off:off + k, :n] += Bp @ Sxk
        Bfull[off:off + k] += Bp @ Svk
        Afull[:n, off:off + k] += M @ Cp
        Afull[:n, :n] += M @ Dp @ Sxk
        Bfull[:n] += M @ Dp @ Svk
        Cfull[:, off:off + k] += Nz @ Cp
        Cfull[:, :n] += Nz @ Dp @ Sxk
        Dfull += Nz @ Dp @ Svk
        off += k
    states = [f"x[{i}]" for i in range(n)]
    for k, b in enumerate(blocks):
        states += [f"pade{k}[{i}]" for i in range(b[3].shape[0])]
    labels = {"inputs": [f"u[{i}]" for i in range(p)] + [f"w[{j}]" for j in range(q)],
              "outputs": [f"z[{i}]" for i in range(m)], "states": states}
    labels = {k: v for k, v in labels.items() if v}
    try:
        return control.StateSpace(Afull, Bfull, Cfull, Dfull, dt=0, **labels)
    except (ValueError, TypeError) as exc:
        raise ValidationError(f"to_statespace: python-control cannot hold this system "
                              f"({nx} states, {p + q} inputs, {m} outputs): "
                              f"{' '.join(str(exc).split())}") from None


# ------------------------------------------------------------------ the LFT of exact delays
_LFT_BLOCKS = ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21", "D22")


def from_delay_lft(cls, lft, tau, *, inputs):
    """The delay system of an LFT with exact delays (MATLAB ``getDelayModel``,
    ControlSystems.jl ``DelayLtiSystem``, python-control's proposed ``DelayLTI``).

    The LFT is

        x' = A x + B1 v + B2 d,      y = C1 x + D11 v + D12 d,
        e  = C2 x + D21 v + D22 d,   d_i(t) = e_i(t - tau_i)   (one delay per channel i)

    with the external input v and output y (MATLAB's u and y, and its internal w, z are
    d, e here).  With D22 = 0 it is the retarded system

        x' = A x + B1 v + sum_i B2_i (C2_i x(t - tau_i) + D21_i v(t - tau_i)),
        y  = C1 x + D11 v + sum_i D12_i (C2_i x(t - tau_i) + D21_i v(t - tau_i)),

    returned with one :class:`~krasovskii.DelayTerm` per channel (channels with the same
    delay merged; a delay 0 folds into the delay-free part).  As in
    :meth:`DelaySystem.from_statespace`, the first ``inputs`` entries of v are the control
    u of krasovskii, the others the disturbance w; y is the output z.

    Parameters
    ----------
    lft : control.StateSpace, mapping or sequence of nine arrays
        Either a state-space system (an object with ``A``, ``B``, ``C``, ``D``, as
        ``getDelayModel``'s H) whose last ``len(tau)`` inputs are d and last ``len(tau)``
        outputs are e; or the blocks ``{"A", "B1", "B2", "C1", "C2", "D11", "D12", "D21",
        "D22"}`` (absent ones zero, D22 may be omitted), or those nine in that order.
    tau : sequence of (float or str)
        The delay of each channel: numbers >= 0, or affine expressions of the analysis
        delay r such as ``"r"`` (:class:`~krasovskii.Lag`).
    inputs : int
        How many entries of v are the control input u (0 <= inputs <= len(v)).

    Returns
    -------
    DelaySystem

    Raises
    ------
    ValidationError
        D22 is not zero (the loop d(t) = e(t - tau) through D22 is neutral, or algebraic at
        tau = 0: not a retarded system); a delayed disturbance reaches the output
        (D12_i D21_i on w is not zero: the model has no w(t - h) in z); a delay is negative,
        not finite, or not affine in r; ``inputs`` is out of range.
    DimensionError
        The blocks do not fit together (the message names the block).

    Examples
    --------
    >>> import krasovskii as kr
    >>> sys = kr.DelaySystem.from_delay_lft(
    ...     {"A": [[-1.0]], "B1": [[0.0]], "B2": [[1.0]], "C1": [[1.0]], "C2": [[0.0]],
    ...      "D21": [[1.0]]}, tau=[0.5], inputs=1)    # x' = -x + u(t - 0.5), z = x
    >>> sys.delays[0].B1, sys.delays[0].at.at(1.0)
    (array([[1.]]), 0.5)
    """
    from .delays import DelayTerm, Lag

    if isinstance(tau, (str, bytes)) or not hasattr(tau, "__len__"):
        tau = [tau]
    lags = [Lag.parse(t, f"tau[{i}]") for i, t in enumerate(tau)]
    for i, lag in enumerate(lags):
        if lag.fixed and lag.offset < 0:
            raise ValidationError(f"tau[{i}]: {lag} is negative; expected a delay >= 0")
        if not lag.fixed and lag.scale <= 0 and lag.offset <= 0:
            raise ValidationError(f"tau[{i}]: {lag} is not a delay > 0 for any r > 0")
    nd = len(lags)
    blk = _lft_blocks(lft, nd)
    A = blk["A"]
    nv = blk["B1"].shape[1]
    if isinstance(inputs, bool) or not isinstance(inputs, numbers.Integral) \
            or not 0 <= int(inputs) <= nv:
        raise ValidationError(f"inputs: expected an integer in [0, {nv}] (the number of "
                              f"control inputs u among the {nv} external inputs), got "
                              f"{inputs!r}")
    p = int(inputs)
    if np.any(blk["D22"]):
        raise ValidationError("D22: must be zero; a direct path from the delayed channels to "
                              "their own inputs makes d(t) = e(t - tau) a neutral loop (an "
                              "algebraic loop at tau = 0), which krasovskii does not handle "
                              "(retarded systems only)")
    A1 = A.copy()
    B = blk["B1"].copy()
    C1 = blk["C1"].copy()
    D = blk["D11"].copy()
    terms = []
    for i, lag in enumerate(lags):
        b2, c2 = blk["B2"][:, i:i + 1], blk["C2"][i:i + 1, :]
        d12, d21 = blk["D12"][:, i:i + 1], blk["D21"][i:i + 1, :]
        if lag.fixed and lag.offset == 0:  # no delay: e feeds d at once (D22 = 0)
            A1 += b2 @ c2
            B += b2 @ d21
            C1 += d12 @ c2
            D += d12 @ d21
            continue
        if np.any(d12 @ d21[:, p:]):
            raise ValidationError(f"D12, D21: channel {i} carries the disturbance w(t - tau) "
                                  "to the output; the model has no delayed w in z")
        terms.append(DelayTerm(at=lag, A=b2 @ c2, C=d12 @ c2, B1=b2 @ d21[:, :p],
                               B2=b2 @ d21[:, p:], D1=d12 @ d21[:, :p]))
    ny = C1.shape[0]
    kwargs = dict(A1=A1, B1=B[:, :p], B2=B[:, p:], delays=tuple(terms))
    if ny:
        kwargs.update(C1=C1, D1=D[:, :p], D2=D[:, p:])
    else:
        terms = [DelayTerm(at=t.at, A=t.A, B1=t.B1, B2=t.B2) for t in terms]
        kwargs["delays"] = tuple(terms)
    return cls(**kwargs)


def _lft_blocks(lft, nd):
    """The nine blocks of the LFT as float matrices of consistent shapes."""
    if all(hasattr(lft, k) for k in "ABCD") and not isinstance(lft, (dict, list, tuple)):
        dt = getattr(lft, "dt", 0)
        if dt not in (0, None) and dt is not False:
            raise ValidationError(f"lft: expected a continuous-time system (dt = 0), got "
                                  f"dt = {dt!r}")
        A = as_matrix(np.asarray(lft.A), "lft.A")
        n = A.shape[0]
        Bm = as_matrix(_empty_as(np.asarray(lft.B), (n, 0)), "lft.B", (n, None))
        Cm = as_matrix(_empty_as(np.asarray(lft.C), (0, n)), "lft.C", (None, n))
        Dm = as_matrix(_empty_as(np.asarray(lft.D), (Cm.shape[0], Bm.shape[1])), "lft.D",
                       (Cm.shape[0], Bm.shape[1]))
        ni, no = Bm.shape[1], Cm.shape[0]
        if nd > min(ni, no):
            raise DimensionError(f"tau: {nd} delayed channels, but the system has {ni} "
                                 f"inputs and {no} outputs (the channels are the last "
                                 "inputs and outputs)")
        nv, ny = ni - nd, no - nd
        return {"A": A, "B1": Bm[:, :nv], "B2": Bm[:, nv:], "C1": Cm[:ny], "C2": Cm[ny:],
                "D11": Dm[:ny, :nv], "D12": Dm[:ny, nv:], "D21": Dm[ny:, :nv],
                "D22": Dm[ny:, nv:]}
    if isinstance(lft, (list, tuple)):
        if len(lft) not in (8, 9):
            raise ValidationError(f"lft: expected the nine blocks {', '.join(_LFT_BLOCKS)} "
                                  f"(D22 may be left out), got {len(lft)} items")
        lft = dict(zip(_LFT_BLOCKS, lft))
    if not isinstance(lft, dict):
        raise ValidationError(f"lft: expected a state-space system or the blocks "
                              f"{', '.join(_LFT_BLOCKS)}, got {type(lft).__name__}")
    unknown = sorted(set(lft) - set(_LFT_BLOCKS))
    if unknown:
        raise ValidationError(f"lft: unknown block {unknown[0]!r}; expected some of "
                              f"{', '.join(_LFT_BLOCKS)}")
    if lft.get("A") is None:
        raise ValidationError("A: required (the state matrix of the LFT)")
    A = as_matrix(lft["A"], "A")
    n = A.shape[0]
    if A.shape != (n, n) or n == 0:
        raise DimensionError(f"A: expected a non-empty square matrix, got shape {A.shape}")

    def rows_of(*names):
        for nm in names:
            if lft.get(nm) is not None:
                return as_matrix(lft[nm], nm).shape[0]
        return None

    def cols_of(*names):
        for nm in names:
            if lft.get(nm) is not None:
                return as_matrix(lft[nm], nm).shape[1]
        return None

    nv = cols_of("B1", "D11", "D21")
    ny = rows_of("C1", "D11", "D12")
    nv = 0 if nv is None else nv
    ny = 0 if ny is None else ny
    shapes = {"B1": (n, nv), "B2": (n, nd), "C1": (ny, n), "C2": (nd, n), "D11": (ny, nv),
              "D12": (ny, nd), "D21": (nd, nv), "D22": (nd, nd)}
    out = {"A": A}
    for nm, shape in shapes.items():
        v = lft.get(nm)
        out[nm] = np.zeros(shape) if v is None else np.array(as_matrix(v, nm, shape))
    return out
