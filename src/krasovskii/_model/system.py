"""Linear distributed-delay systems, eq (1) of the paper.

    x'(t) = A1 x(t) + A2 x(t-r) + int_{-r}^0 A3 (m(tau) (x) I_n) x(t+tau) dtau + B1 u + B2 w
    z(t)  = C1 x(t) + C2 x(t-r) + int_{-r}^0 C3 (m(tau) (x) I_n) x(t+tau) dtau + D1 u + D2 w

The delay r is not a field: every analysis takes it as an argument, because sweeps vary it.
:func:`system_from_kernels` builds a system from kernels written as expressions (Remark 11),
with the basis and coefficients of :func:`krasovskii._model.kernels.kernel_coefficients`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

from .. import _limits as limits
from .._validate import as_invertible, as_matrix, check_magnitude, frozen
from .basis import KernelBasis
from .delays import (DelayTerm, DiscreteTerm, DistributedTerm, KernelSegment,
                     UnsupportedModelError)
from .._errors import DimensionError, ValidationError
from . import statespace as _statespace

__all__ = ["DelaySystem", "system_from_kernels"]

_FIELDS = ("A1", "A2", "A3", "B1", "B2", "C1", "C2", "C3", "D1", "D2")


@dataclass(frozen=True, eq=False)
class DelaySystem:
    """A linear system with a discrete and a distributed delay (eq 1, Assumption 1).

    Parameters
    ----------
    A1 : (n, n) array_like
        Required.  All other matrices default to zero / absent.
    A2 : (n, n) array_like, optional
    A3 : (n, n*rho) array_like, optional
        Coefficients of the kernel: A3~(tau) = A3 (m(tau) (x) I_n).
    B1 : (n, p) array_like, optional
        Control input matrix (p = 0 when absent).
    B2 : (n, q) array_like, optional
        Disturbance input matrix (q = 0 when absent).
    C1, C2 : (m, n) array_like, optional
        Output matrices (m = 0 when there is no output).
    C3 : (m, n*rho) array_like, optional
    D1 : (m, p) array_like, optional
    D2 : (m, q) array_like, optional
    basis : KernelBasis, optional
        The functions m(tau).  Defaults to the constant basis [1] (with A3 = 0 when no
        distributed term is given).
    delays : sequence of DelayTerm, optional
        Further discrete delays h_k (numbers or affine expressions of r) with the matrices
        on x(t - h_k), u(t - h_k), w(t - h_k) (issue 17; the system file's ``[[delay]]``
        tables).  Two terms at the same delay are merged (their matrices added).
    segments : sequence of KernelSegment, optional
        Further distributed terms, each on its own window [a_j, b_j] of the history with
        its own basis (the system file's ``[[kernel]]`` tables).

    Notes
    -----
    Every matrix is validated on construction; errors name the field, the expected and
    the received shape.  Arrays are stored as read-only float64 copies.  The documented
    limits of :mod:`krasovskii._limits` are checked here, before any work: the state
    dimension n (``state_dimension``), the number of basis functions rho
    (``basis_size``) and the magnitude of every entry of every matrix
    (``entry_magnitude``; beyond it float64 LMIs and spectra are meaningless).  Each
    raises a :class:`~krasovskii._limits.LimitError` naming the field, e.g. ``A3[0][1]``.
    """

    A1: np.ndarray
    A2: Optional[np.ndarray] = None
    A3: Optional[np.ndarray] = None
    B1: Optional[np.ndarray] = None
    B2: Optional[np.ndarray] = None
    C1: Optional[np.ndarray] = None
    C2: Optional[np.ndarray] = None
    C3: Optional[np.ndarray] = None
    D1: Optional[np.ndarray] = None
    D2: Optional[np.ndarray] = None
    basis: Optional[KernelBasis] = None
    delays: tuple = ()
    segments: tuple = ()

    def __post_init__(self):
        A1 = _state_matrix(self.A1)
        n = A1.shape[0]
        basis = self.basis
        if basis is None:
            if self.A3 is not None and np.any(as_matrix(self.A3, "A3") != 0):
                raise ValidationError("basis: a distributed term A3 needs a kernel basis")
            basis = KernelBasis.from_expressions(["1"])
        if not isinstance(basis, KernelBasis):
            raise ValidationError(f"basis: expected a KernelBasis, got {type(basis).__name__}")
        rho = basis.rho

        def mat(name, shape, default_shape):
            v = getattr(self, name)
            if v is None:
                return as_matrix(np.zeros(default_shape), name)
            return as_matrix(v, name, shape)

        A2 = mat("A2", (n, n), (n, n))
        A3 = mat("A3", (n, n * rho), (n, n * rho))
        B1 = _optional_cols(self.B1, "B1", n)
        B2 = _optional_cols(self.B2, "B2", n)
        p, q = B1.shape[1], B2.shape[1]
        # the output: m is read off the first C/D matrix given
        m = None
        for name, cols in (("C1", n), ("C2", n), ("C3", n * rho), ("D1", p), ("D2", q)):
            v = getattr(self, name)
            if v is not None:
                arr = as_matrix(v, name, (None, cols))
                m = arr.shape[0]
                break
        m = 0 if m is None else m
        C1 = mat("C1", (m, n), (m, n))
        C2 = mat("C2", (m, n), (m, n))
        C3 = mat("C3", (m, n * rho), (m, n * rho))
        D1 = mat("D1", (m, p), (m, p))
        D2 = mat("D2", (m, q), (m, q))
        for name, val in zip(_FIELDS, (A1, A2, A3, B1, B2, C1, C2, C3, D1, D2)):
            check_magnitude(val, name)
            object.__setattr__(self, name, val)
        object.__setattr__(self, "basis", basis)
        object.__setattr__(self, "delays", _checked_delays(self.delays, n, m, p, q))
        object.__setattr__(self, "segments", _checked_segments(self.segments, n, m))

    # ------------------------------------------------------------------ sizes
    @property
    def n(self) -> int:
        """State dimension."""
        return self.A1.shape[0]

    @property
    def p(self) -> int:
        """Control input dimension."""
        return self.B1.shape[1]

    @property
    def q(self) -> int:
        """Disturbance dimension."""
        return self.B2.shape[1]

    @property
    def m(self) -> int:
        """Output dimension."""
        return self.C1.shape[0]

    @property
    def rho(self) -> int:
        """Number of kernel basis functions."""
        return self.basis.rho

    def __repr__(self):
        extra = ""
        if self.delays:
            extra += ", delays=[" + ", ".join(str(d.at) for d in self.delays) + "]"
        if self.segments:
            extra += ", segments=[" + ", ".join(
                f"[{s.window[0]}, {s.window[1]}]" for s in self.segments) + "]"
        return (f"DelaySystem(n={self.n}, p={self.p}, q={self.q}, m={self.m}, "
                f"rho={self.rho}, basis={self.basis!r}{extra})")

    # ------------------------------------------------------------------ several delays
    @property
    def single_delay(self) -> bool:
        """True for the paper's model: one discrete delay r and one kernel on [-r, 0]."""
        return not self.delays and not self.segments

    def require_single_delay(self, what: str) -> None:
        """Raise :class:`UnsupportedModelError` naming ``what`` when the system has further
        delays or kernel segments (for the methods that handle only the paper's model)."""
        if not self.single_delay:
            raise UnsupportedModelError(
                f"{what}: systems with further delays ([[delay]]) or kernel segments "
                "([[kernel]] with a window) are not supported by this method yet")

    def discrete_terms(self, r: float) -> tuple:
        """The discrete delays at the analysis delay r, each a :class:`DiscreteTerm`.

        The paper's x(t - r) (A2, C2) comes first when either is non-zero, then the
        ``delays`` in order.  Raises :class:`~krasovskii.ValidationError` naming the field
        (``delay[k].at``) if a delay is not > 0 at r.
        """
        r = float(r)
        n, m, p, q = self.n, self.m, self.p, self.q
        out = []
        if np.any(self.A2) or np.any(self.C2):
            out.append(DiscreteTerm(r, self.A2, self.C2, np.zeros((n, p)), np.zeros((n, q)),
                                    np.zeros((m, p)), "A2/C2"))
        for k, d in enumerate(self.delays):
            h = d.at.at(r)
            if not (math.isfinite(h) and h > 0):
                raise ValidationError(f"delay[{k}].at: {d.at} = {h:g} at r = {r:g}; "
                                      "expected a delay > 0")
            out.append(DiscreteTerm(h, d.A, d.C, d.B1, d.B2, d.D1, f"delay[{k}]"))
        return tuple(out)

    def distributed_terms(self, r: float) -> tuple:
        """The distributed terms at r, each a :class:`DistributedTerm` on its window.

        The paper's term on [-r, 0] (A3, C3) comes first when either is non-zero, then the
        ``segments``.  Raises :class:`~krasovskii.ValidationError` naming the field
        (``kernel[j].window``) if a window is empty, reaches beyond 0, or overlaps another.
        """
        r = float(r)
        out = []
        if np.any(self.A3) or np.any(self.C3):
            out.append(DistributedTerm(-r, 0.0, self.basis, self.A3, self.C3, "A3/C3"))
        for j, s in enumerate(self.segments):
            a, b = s.window[0].at(r), s.window[1].at(r)
            f = f"kernel[{j}].window"
            if not (math.isfinite(a) and math.isfinite(b)):
                raise ValidationError(f"{f}: not finite at r = {r:g}")
            if b > 0:
                raise ValidationError(f"{f}: [{s.window[0]}, {s.window[1]}] = [{a:g}, {b:g}] "
                                      f"at r = {r:g} reaches beyond 0 (the present)")
            if not a < b:
                raise ValidationError(f"{f}: [{s.window[0]}, {s.window[1]}] = [{a:g}, {b:g}] "
                                      f"at r = {r:g} is empty; expected a < b <= 0")
            out.append(DistributedTerm(a, b, s.basis, s.A3, s.C3, f"kernel[{j}]"))
        spans = sorted((t.a, t.b, t.source) for t in out)
        for (a0, b0, s0), (a1, b1, s1) in zip(spans, spans[1:]):
            if a1 < b0 - 1e-12 * max(1.0, abs(b0)):
                name = s1 if s1.startswith("kernel") else s0
                raise ValidationError(f"{name}.window: the windows of {s0} [{a0:g}, {b0:g}] "
                                      f"and {s1} [{a1:g}, {b1:g}] overlap at r = {r:g}")
        return tuple(out)

    def history_length(self, r: float) -> float:
        """The length of the history the system reads at r: the largest delay or window
        edge, and at least r."""
        hs = [t.h for t in self.discrete_terms(r)] + [-t.a for t in self.distributed_terms(r)]
        return max([float(r)] + hs)

    # ------------------------------------------------------------------ kernels
    def A3_tilde(self, tau):
        """A3~(tau) = A3 (m(tau) (x) I_n): (n, n) for a scalar tau, (k, n, n) for k taus."""
        return _kernel(self.A3, self.basis(tau), self.n)

    def C3_tilde(self, tau):
        """C3~(tau) = C3 (m(tau) (x) I_n): (m, n) for a scalar tau, (k, m, n) for k taus."""
        return _kernel(self.C3, self.basis(tau), self.n)

    def kernel_blocks(self, which: str = "A3") -> np.ndarray:
        """The coefficient blocks [X_1, ..., X_rho] of A3 or C3 as a (rho, rows, n) array."""
        X = getattr(self, which)
        return X.reshape(X.shape[0], self.rho, self.n).transpose(1, 0, 2)

    # ------------------------------------------------------------------ derived systems
    def closed_loop(self, K) -> "DelaySystem":
        """The closed loop (3) under u = K x: Pi1 = A1 + B1 K, Omega1 = C1 + D1 K.

        Raises :class:`~krasovskii._limits.LimitError` (``entry_magnitude``, field
        ``A1 + B1 K`` or ``C1 + D1 K``) if the closed-loop matrices are too large.
        """
        K = as_matrix(K, "K", (self.p, self.n))
        with np.errstate(all="ignore"):  # overflow is reported by the limit below
            Pi1, Om1 = self.A1 + self.B1 @ K, self.C1 + self.D1 @ K
        check_magnitude(Pi1, "A1 + B1 K")
        check_magnitude(Om1, "C1 + D1 K")
        # u(t - h) = K x(t - h): an input delay becomes a state delay of the closed loop
        delays = []
        for k, d in enumerate(self.delays):
            with np.errstate(all="ignore"):
                Ak, Ck = d.A + d.B1 @ K, d.C + d.D1 @ K
            check_magnitude(Ak, f"delay[{k}].A + delay[{k}].B1 K")
            check_magnitude(Ck, f"delay[{k}].C + delay[{k}].D1 K")
            delays.append(DelayTerm(at=d.at, A=Ak, C=Ck, B2=d.B2))
        return DelaySystem(A1=Pi1, A2=self.A2, A3=self.A3,
                           B1=np.zeros((self.n, 0)), B2=self.B2,
                           C1=Om1, C2=self.C2, C3=self.C3,
                           D1=np.zeros((self.m, 0)), D2=self.D2, basis=self.basis,
                           delays=tuple(delays), segments=self.segments)

    def with_basis(self, T) -> "DelaySystem":
        """The same system written in the equivalent basis m~ = T m (no change of the model).

        A3 (m (x) I) = A3 (T^{-1} (x) I)(m~ (x) I), so A3~ = A3 (T^{-1} (x) I_n), same for C3.
        """
        T, Tinv = as_invertible(T, "T", (self.rho, self.rho))
        Tk = np.kron(Tinv, np.eye(self.n))
        return replace(self, A3=self.A3 @ Tk, C3=self.C3 @ Tk, basis=self.basis.transformed(T))

    def without_output(self) -> "DelaySystem":
        """The system with no disturbance and no output (for plain stability analysis)."""
        return DelaySystem(A1=self.A1, A2=self.A2, A3=self.A3, B1=self.B1, basis=self.basis,
                           delays=tuple(DelayTerm(at=d.at, A=d.A, B1=d.B1) for d in self.delays),
                           segments=tuple(KernelSegment(s.window, s.basis, s.A3)
                                          for s in self.segments))

    def to_dict(self) -> dict:
        """The matrices as nested lists (JSON-ready); ``delays`` and ``segments`` only when
        the system has them."""
        out = {k: getattr(self, k).tolist() for k in _FIELDS}
        if self.delays:
            out["delays"] = [{"at": str(d.at), **{k: getattr(d, k).tolist()
                                                  for k in DelayTerm.MATRICES}}
                             for d in self.delays]
        if self.segments:
            out["segments"] = [{"window": [str(s.window[0]), str(s.window[1])],
                                "basis": list(s.basis.expressions) if s.basis.expressions
                                else repr(s.basis),
                                "A3": s.A3.tolist(), "C3": s.C3.tolist()}
                               for s in self.segments]
        return out

    @classmethod
    def from_kernels(cls, **kwargs) -> "DelaySystem":
        """The system with kernels written as expressions, A3~(tau), C3~(tau) (Remark 11).

        ``DelaySystem.from_kernels(A1=..., A3_tau=[["-5*cos(12*tau)"]], ...)`` derives the
        smallest basis m(tau) and the coefficients A3, C3; see
        :func:`system_from_kernels` for the arguments.
        """
        return system_from_kernels(**kwargs)

    # ------------------------------------------------------------------ python-control
    #: ``DelaySystem.from_statespace(ss, *, inputs, A2=None, A3=None, C2=None, C3=None,
    #: basis=None)``: see :func:`krasovskii._model.statespace.from_statespace`.
    from_statespace = classmethod(_statespace.from_statespace)
    #: ``DelaySystem.from_delay_lft(lft, tau, *, inputs)``: the LFT of exact delays
    #: (getDelayModel); see :func:`krasovskii._model.statespace.from_delay_lft`.
    from_delay_lft = classmethod(_statespace.from_delay_lft)
    #: ``system.to_statespace(pade=None)``: the delay-free part (A1, [B1 B2], C1, [D1 D2])
    #: as a ``control.StateSpace``, or with ``pade=(r, order)`` the Pade model; see
    #: :func:`krasovskii._model.statespace.to_statespace`.
    to_statespace = _statespace.to_statespace


def system_from_kernels(*, A3_tau=None, C3_tau=None, basis: Optional[KernelBasis] = None,
                        scale_on: Optional[float] = None, include_constant: bool = True,
                        **matrices):
    """A :class:`DelaySystem` from kernels written as expressions.

    The distributed terms are given as the kernels themselves, A3~(tau) (n x n) and
    C3~(tau) (m x n), instead of a basis and coefficients.  One basis m(tau) covering every
    entry of both is derived (:func:`~krasovskii._model.kernels.derive_basis`, Remark 11)
    and A3 = [A3_1 ... A3_rho], C3 likewise, are built so that
    A3~(tau) = A3 (m(tau) (x) I_n).

    Parameters
    ----------
    A3_tau : (n, n) nested list of str or number, optional
        The kernel of the state equation, e.g. ``[["-5*cos(12*tau)"]]`` (eq 69).
    C3_tau : (m, n) nested list of str or number, optional
        The kernel of the output equation.
    **matrices : array_like
        The lumped matrices ``A1`` (required), ``A2``, ``B1``, ``B2``, ``C1``, ``C2``,
        ``D1``, ``D2``, as in :class:`DelaySystem`; any other name is a
        :class:`~krasovskii.ValidationError` naming it.
    basis : KernelBasis, optional
        Use this basis instead of deriving one; every entry must lie in its span exactly
        (e.g. eq (70) for Example 4.1).  For an approximation use
        :func:`~krasovskii._model.kernels.project_onto_basis`.
    scale_on : float, optional
        Passed to :func:`~krasovskii._model.kernels.derive_basis` (scale the derived
        functions on [-r, 0]).
    include_constant : bool
        Passed to :func:`~krasovskii._model.kernels.derive_basis` (ignored with ``basis=``).

    Returns
    -------
    DelaySystem

    Raises
    ------
    KernelError
        An entry is not an exponential polynomial or not in the span of ``basis``; the
        message names the entry, e.g. ``A3_tau[0][1]``.  Also raised if the derived
        representation fails the numerical check (relative 1e-12 on a grid of [-10, 0]).
    ExpressionError
        An entry is outside the expression grammar (nothing in it is ever executed).
    DimensionError
        A kernel is ragged, or its shape does not match A1 (n) or the output matrices (m).

    Notes
    -----
    The basis and the coefficients come from
    :func:`~krasovskii._model.kernels.kernel_coefficients`, which checks the derived kernels
    A3 (m(tau) (x) I_n), evaluated through m(tau) = expm(M tau) m(0), against the parsed
    expressions on 201 points of [-10, 0] (see its Notes for the tolerance).
    """
    allowed = ("A1", "A2", "B1", "B2", "C1", "C2", "D1", "D2")
    unknown = sorted(set(matrices) - set(allowed))
    if unknown:
        hint = " (the distributed terms are given as A3_tau / C3_tau)" if (
            set(unknown) & {"A3", "C3"}) else ""
        raise ValidationError(f"{unknown[0]}: not a matrix of system_from_kernels; expected "
                              f"one of {', '.join(allowed)}{hint}")
    if "A1" not in matrices:
        raise ValidationError("A1: required (the state matrix)")
    n = _state_matrix(matrices["A1"]).shape[0]  # the limits on n and A1, before the derivation
    m_other, m_from = None, None
    for fname in ("C1", "C2", "D1", "D2"):
        val = matrices.get(fname)
        if val is not None:
            m_other, m_from = as_matrix(val, fname, (None, None)).shape[0], fname
            break
    from .kernels import kernel_coefficients  # sympy: loaded only for kernels as expressions
    the_basis, A3, C3 = kernel_coefficients(A3_tau=A3_tau, C3_tau=C3_tau, n=n, m=m_other,
                                            m_from=m_from, basis=basis, scale_on=scale_on,
                                            include_constant=include_constant)
    return DelaySystem(A3=A3, C3=C3, basis=the_basis, **matrices)


def _checked_delays(delays, n, m, p, q) -> tuple:
    """The further delays with every matrix coerced (zeros where absent), shapes named
    ``delay[k].A`` etc.; terms at the same delay merged."""
    if isinstance(delays, (str, bytes)) or not hasattr(delays, "__iter__"):
        raise ValidationError(f"delays: expected a sequence of DelayTerm, got "
                              f"{type(delays).__name__}")
    shapes = {"A": (n, n), "C": (m, n), "B1": (n, p), "B2": (n, q), "D1": (m, p)}
    merged = []
    for k, d in enumerate(delays):
        if isinstance(d, dict):
            try:
                d = DelayTerm(**d)
            except TypeError as exc:
                raise ValidationError(f"delay[{k}]: {exc}") from None
        if not isinstance(d, DelayTerm):
            raise ValidationError(f"delay[{k}]: expected a DelayTerm, got {type(d).__name__}")
        mats = {}
        for name, shape in shapes.items():
            v = getattr(d, name)
            field = f"delay[{k}].{name}"
            mats[name] = as_matrix(np.zeros(shape) if v is None else v, field, shape)
            check_magnitude(mats[name], field)
        if d.at.fixed and not d.at.offset > 0:
            raise ValidationError(f"delay[{k}].at: {d.at} is not a delay > 0")
        for j, other in enumerate(merged):
            if other.at.same_as(d.at):
                merged[j] = DelayTerm(at=other.at, **{nm: getattr(other, nm) + mats[nm]
                                                      for nm in shapes})
                break
        else:
            merged.append(DelayTerm(at=d.at, **mats))
    out = []
    for d in merged:
        for name in shapes:
            object.__setattr__(d, name, frozen(getattr(d, name)))
        out.append(d)
    return tuple(out)


def _checked_segments(segments, n, m) -> tuple:
    """The kernel segments with A3, C3 coerced to (n, n rho_j), (m, n rho_j)."""
    if isinstance(segments, (str, bytes)) or not hasattr(segments, "__iter__"):
        raise ValidationError(f"segments: expected a sequence of KernelSegment, got "
                              f"{type(segments).__name__}")
    out = []
    for j, s in enumerate(segments):
        if not isinstance(s, KernelSegment):
            raise ValidationError(f"kernel[{j}]: expected a KernelSegment, got "
                                  f"{type(s).__name__}")
        if not isinstance(s.basis, KernelBasis):
            raise ValidationError(f"kernel[{j}].basis: expected a KernelBasis, got "
                                  f"{type(s.basis).__name__}")
        rho = s.basis.rho
        A3 = as_matrix(np.zeros((n, n * rho)) if s.A3 is None else s.A3, f"kernel[{j}].A3",
                       (n, n * rho))
        C3 = as_matrix(np.zeros((m, n * rho)) if s.C3 is None else s.C3, f"kernel[{j}].C3",
                       (m, n * rho))
        check_magnitude(A3, f"kernel[{j}].A3")
        check_magnitude(C3, f"kernel[{j}].C3")
        a, b = s.window
        if a.fixed and b.fixed and not (a.offset < b.offset <= 0):
            raise ValidationError(f"kernel[{j}].window: [{a}, {b}]: expected a < b <= 0")
        if b.fixed and b.offset > 0 or (b.scale > 0 and b.offset >= 0):
            raise ValidationError(f"kernel[{j}].window: the edge {b} reaches beyond 0 "
                                  "(the present) for r > 0")
        seg = KernelSegment(window=(a, b), basis=s.basis, A3=A3, C3=C3)
        object.__setattr__(seg, "A3", frozen(A3))
        object.__setattr__(seg, "C3", frozen(C3))
        out.append(seg)
    return tuple(out)


def _state_matrix(A1) -> np.ndarray:
    """A1 coerced, square and non-empty, within the limits on n and on its entries."""
    A1m = as_matrix(A1, "A1")
    n = A1m.shape[0]
    if A1m.shape != (n, n) or n == 0:
        raise DimensionError(f"A1: expected a non-empty square matrix, got shape {A1m.shape}")
    limits.check("state_dimension", n, "A1", shown=f"n = {n}")
    check_magnitude(A1m, "A1")
    return A1m


def _optional_cols(v, name, n):
    if v is None:
        return as_matrix(np.zeros((n, 0)), name)
    return as_matrix(v, name, (n, None))


def _kernel(X, mvals, n):
    mvals = np.asarray(mvals)
    rows = X.shape[0]
    rho = mvals.shape[-1]
    blocks = X.reshape(rows, rho, n)  # rows x rho x n (works for rows = 0)
    if mvals.ndim == 1:
        return np.einsum("i,aib->ab", mvals, blocks)
    return np.einsum("ki,aib->kab", mvals, blocks)
