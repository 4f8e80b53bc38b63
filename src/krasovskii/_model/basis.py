"""Kernel bases m(tau) with dm/dtau = M m (the paper's Assumption 1, eq 2).

A :class:`KernelBasis` is fully described by the matrix ``M`` and the value
``m(0)``: every other quantity follows exactly from them,

* m(tau) = expm(M tau) m(0)                       (evaluation, no table of samples),
* F^{-1} = int_{-r}^0 m m^T dtau                  (Gram matrix, eq 15, by Van Loan's block
  matrix exponential, no quadrature),
* int_{-r}^0 e^{s tau} m(tau) dtau                 (Laplace transform on the window, one block
  exponential, stable where sI + M is singular).

When the functions are known symbolically (constructed from expressions) they are kept
as sympy expressions for display and files.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from math import comb
from typing import Callable, Optional, Sequence

import numpy as np
import scipy.linalg as sla

from .. import _limits as limits
from .._validate import as_invertible, as_matrix, as_positive, check_magnitude, frozen
from .._errors import KernelError, ValidationError
from .._limits import KernelLimitError
from .closure import ExactBasis, build_from_expressions
from .numeric_expressions import LazyExpressions
from .windows import (below_growth_limit, check_growth, gram_mp, growth_modes, growth_upper,
                      laplace_window, van_loan_window, window_growth)

__all__ = ["KernelBasis"]


@dataclass(frozen=True, eq=False)
class KernelBasis:
    """The functions m(tau) in R^rho of Assumption 1, with dm/dtau = M m (eq 2).

    Parameters
    ----------
    M : (rho, rho) array_like
        The matrix of eq (2).
    m0 : (rho,) array_like
        The value m(0).
    expressions : tuple of sympy.Expr, optional
        The functions themselves, when known (display, files).
    name : str
        A short description.

    Notes
    -----
    Use the constructors :meth:`from_expressions`, :meth:`legendre` and
    :meth:`monomials` rather than the raw constructor when possible; they derive
    ``M`` and ``m0`` and check Assumption 1 (closure under d/dtau, linear independence).
    """

    M: np.ndarray
    m0: np.ndarray
    expressions: Optional[tuple] = None
    name: str = ""
    #: optional numerically stable evaluator tau-array -> (len, rho) values, equal to
    #: expm(M tau) m0 (e.g. Clenshaw for Legendre polynomials, where expm of the strongly
    #: non-normal M loses digits from degree ~12 on)
    evaluator: Optional[Callable] = field(default=None, repr=False, compare=False)
    #: the exact (M, m(0)) and the functions they are proved for
    #: (:class:`~krasovskii._model.closure.ExactBasis`), when known: set by
    #: :meth:`from_expressions`, :meth:`monomials` and the bases derived from kernels; the
    #: proofs use it instead of reading the floats back
    exact: Optional[ExactBasis] = field(default=None, repr=False, compare=False)
    # per-instance cache (Gram matrices, m(-r), ...): init=False so that
    # dataclasses.replace() gives the new basis its own, empty cache
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self):
        M = as_matrix(self.M, "basis.M")
        if M.shape[0] != M.shape[1] or M.shape[0] == 0:
            raise ValidationError(
                f"basis.M: expected a non-empty square matrix, got shape {M.shape}")
        rho = M.shape[0]
        limits.check("basis_size", rho, "basis", shown=f"rho = {rho}", error=KernelLimitError)
        check_magnitude(M, "basis.M")
        m0 = as_matrix(np.ravel(np.asarray(self.m0, dtype=object)) if np.ndim(self.m0) else [self.m0],
                       "basis.m0", (1, rho), allow_vector=True).ravel()
        check_magnitude(m0, "basis.m0")
        object.__setattr__(self, "M", M)
        object.__setattr__(self, "m0", frozen(m0))
        if self.expressions is not None:
            if len(self.expressions) != rho:
                raise ValidationError(
                    f"basis.expressions: expected {rho} expressions, got {len(self.expressions)}")
            if not isinstance(self.expressions, LazyExpressions):  # parsed when first read
                object.__setattr__(self, "expressions", tuple(self.expressions))
        if self.exact is not None and not (
                np.array_equal(self.exact.float_M(), M) and
                np.array_equal(self.exact.float_m0(), np.asarray(self.m0, dtype=float))):
            raise ValidationError("basis.exact: the exact (M, m(0)) do not round to M, m0")
        # Assumption 1 needs the functions to be linearly independent: c^T e^{M tau} m0 = 0
        # for all tau only for c = 0, i.e. the pair (M, m0) is controllable.  Checked by the
        # Popov-Belevitch-Hautus test rank [M - lambda I, m0] = rho at every eigenvalue,
        # which stays well conditioned where the Krylov matrix does not (tau^15, cos^12).
        if not _independent(M, m0):
            raise KernelError(
                "basis: the functions m_i(tau) are linearly dependent (rank [M - lambda I, m(0)] "
                "< rho for an eigenvalue lambda of M); remove the redundant functions")

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_expressions(cls, expressions: Sequence, *, name: str = "") -> "KernelBasis":
        """Build a basis from expressions in ``tau`` and derive ``M`` exactly (Remark 11).

        Each entry goes through the whitelist parser of :mod:`krasovskii.expressions`
        (never ``sympify``), its decimals read as the rationals they spell.  The basis is
        accepted only if closure under d/dtau is **proved**: every function and its
        derivative are decomposed exactly into modes tau^k e^{a tau} cos / sin(b tau) and
        m' = M m is solved in exact arithmetic in their coordinates
        (:mod:`~krasovskii._model.closure`).  The exact M (rationals, or exact numbers such
        as ``pi/3``) is kept in :attr:`exact` for the proofs; :attr:`M` is its rounding.
        Finally expm(M tau) m(0) is compared with the functions on [-1, 0] (a check of
        the float arithmetic, 1e-8 relative).

        Parameters
        ----------
        expressions : sequence of str or sympy.Expr
            For example ``["1", "sin(12*tau)", "cos(12*tau)"]`` (eq 70).

        Raises
        ------
        KernelError
            If the list is empty, contains a function that vanishes identically, is
            linearly dependent, is not closed under d/dtau (the message names the
            function and the term its derivative leaves over), or contains a function
            outside the exponential polynomials (no finite basis is closed then).
        ExpressionError
            If an entry is outside the expression grammar.
        """
        if isinstance(expressions, (str, bytes)) or not isinstance(expressions, Sequence):
            raise KernelError("basis: expected a list of expressions in tau")
        if len(expressions) == 0:
            raise KernelError("basis: expected at least one function")
        limits.check("basis_size", len(expressions), "basis",
                     shown=f"rho = {len(expressions)}", error=KernelLimitError)
        return build_from_expressions(cls, expressions, name)

    @classmethod
    def monomials(cls, degree: int) -> "KernelBasis":
        """The basis [1, tau, ..., tau^degree]."""
        from .expressions import TAU
        degree = _as_degree(degree)
        rho = degree + 1
        M = np.zeros((rho, rho))
        for k in range(1, rho):
            M[k, k - 1] = k
        m0 = np.zeros(rho)
        m0[0] = 1.0
        exprs = tuple(TAU ** k for k in range(rho))
        exact = ExactBasis(M=tuple(tuple(Fraction(int(x)) for x in row) for row in M),
                           m0=tuple(Fraction(int(x)) for x in m0), functions=exprs)
        return cls(M=M, m0=m0, expressions=exprs, name=f"monomials(degree={degree})",
                   exact=exact)

    @classmethod
    def legendre(cls, degree: int, r: float) -> "KernelBasis":
        """Legendre polynomials l_0..l_degree on [-r, 0] (eq 17).

        Their Gram matrix is diag(r / (2i + 1)) (Remark 2).
        """
        import sympy as sp

        from .expressions import TAU
        degree = _as_degree(degree)
        r = as_positive(r, "r")
        rho = degree + 1
        x = (TAU + r) / r
        exprs = []
        C = np.zeros((rho, rho))  # l_d = sum_k C[d, k] x^k
        for d in range(rho):
            for k in range(d + 1):
                C[d, k] = (-1) ** d * (-1) ** k * comb(d, k) * comb(d + k, k)
            exprs.append(sp.expand(sum(sp.Float(C[d, k]) * x ** k for k in range(d + 1))))
        # exact derivative recurrence of the shifted Legendre polynomials on [0, 1]:
        # P~_n' = sum_{k < n, n - k odd} 2 (2k + 1) P~_k, and d/dtau = (1/r) d/dx
        M = np.zeros((rho, rho))
        for nn in range(rho):
            for k in range(nn - 1, -1, -2):
                M[nn, k] = 2.0 * (2 * k + 1) / r
        m0 = np.ones(rho)  # P~_d(1) = 1
        from numpy.polynomial import legendre as _npleg
        eye = np.eye(rho)

        def evaluator(tau):
            t = np.atleast_1d(np.asarray(tau, dtype=float))
            return _npleg.legval(2.0 * (t + r) / r - 1.0, eye).T  # Clenshaw: stable

        return cls(M=M, m0=m0, expressions=tuple(exprs), evaluator=evaluator,
                   name=f"legendre(degree={degree}, r={r:g})")

    # ------------------------------------------------------------------ properties
    @property
    def rho(self) -> int:
        """The number of functions."""
        return self.M.shape[0]

    def _nilpotent(self) -> bool:
        hit = self._cache.get("nilpotent")
        if hit is None:
            scale = max(1.0, float(np.max(np.abs(self.M), initial=0.0)))
            P = np.linalg.matrix_power(self.M / scale, self.rho)
            hit = bool(np.max(np.abs(P), initial=0.0) < 1e-12)
            self._cache["nilpotent"] = hit
        return hit

    def __repr__(self):
        return f"KernelBasis({self.name or 'rho=%d' % self.rho})"

    def __getstate__(self):
        # the per-instance cache (windows, the growth bound's modes) is derived data: a
        # copy (a judge sent to a worker) starts with an empty one, whatever this one holds
        state = dict(self.__dict__)
        state["_cache"] = {}
        return state

    # ------------------------------------------------------------------ evaluation
    def __call__(self, tau):
        """m(tau) = expm(M tau) m(0): shape (rho,) for a scalar, (len(tau), rho) for an array."""
        tau_arr = np.asarray(tau, dtype=float)
        if self.evaluator is not None:
            vals = np.asarray(self.evaluator(tau_arr.ravel()), dtype=float)
            return vals.reshape(tau_arr.shape + (self.rho,))
        if tau_arr.ndim == 0:
            return sla.expm(self.M * float(tau_arr)) @ self.m0
        flat = tau_arr.ravel()
        E = sla.expm(flat[:, None, None] * self.M[None, :, :])
        return (E @ self.m0).reshape(tau_arr.shape + (self.rho,))

    def at_minus_r(self, r: float) -> np.ndarray:
        """m(-r) (shares the block exponential of :meth:`gram`)."""
        return self._window(r)[1]

    def gram(self, r: float) -> np.ndarray:
        """F^{-1} = int_{-r}^0 m(tau) m(tau)^T dtau, in closed form (eq 15).

        Van Loan's block exponential: with tau = -s, F^{-1} = int_0^r e^{-Ms} m0 m0^T
        e^{-M^T s} ds is read off E = expm([[M, m0 m0^T], [0, -M^T]] r) as E22^T E12; the same
        exponential gives m(-r) = E22^T m0.
        """
        return self._window(r)[0]

    def window_growth(self, r: float) -> float:
        """log10 of the growth max ||m(tau)|| / ||m(0)|| over [-r, 0] (cached per r).

        Read off 33 equispaced points of the window (with the exponential part taken out
        analytically, so the value is finite even where m(tau) overflows a float).
        """
        r = as_positive(r, "r")
        hit = self._cache.get(("growth", r))
        if hit is None:
            hit = window_growth(self.M, self.m0, r, evaluator=self.evaluator)
            if len(self._cache) > 1024:
                self._cache.clear()
            self._cache[("growth", r)] = hit
        return hit

    def check_window(self, r: float) -> float:
        """Raise :class:`~krasovskii._limits.KernelLimitError` (limit ``kernel_growth``)
        if the basis grows too much over [-r, 0] (see
        :func:`~krasovskii._model.windows.check_growth`); returns ``r`` as a float.

        Checked by every method that forms window data (:meth:`gram`, :meth:`at_minus_r`,
        :meth:`laplace`, :meth:`gram_mp`).
        """
        r = as_positive(r, "r")
        if not self.growth_settled(r):
            check_growth(self.window_growth(r), self.name or f"rho={self.rho}", r)
        return r

    def growth_settled(self, L: float, b: float = 0.0, norm_b: Optional[float] = None) -> bool:
        """True when the limit ``kernel_growth`` holds on the window [b - L, b] by the
        closed-form bound of :func:`~krasovskii._model.windows.growth_upper` (half the
        limit or less; the growth relative to m(b), ``norm_b`` = ||m(b)||, by default
        ||m(0)|| for b = 0): the sampled check would pass, so it need not be run.

        The bound is monotone in L and costs microseconds, so the fresh delays of a sweep
        skip the 33 matrix exponentials of :meth:`window_growth`; False for a basis without
        the bound (polynomials, a stable evaluator: they are sampled as before)."""
        if self.evaluator is not None:
            return False
        hit = self._cache.get("growth_modes")
        if hit is None:
            hit = (growth_modes(self.M, self.m0), float(np.linalg.norm(self.m0)))
            self._cache["growth_modes"] = hit
        return below_growth_limit(growth_upper(hit[0], float(L), float(b),
                                               hit[1] if norm_b is None else float(norm_b)))

    def _window(self, r: float):
        r = as_positive(r, "r")
        hit = self._cache.get(("window", r))
        if hit is not None:  # (checked against the limit kernel_growth when it was made)
            return hit
        r = self.check_window(r)
        rho = self.rho
        if self._nilpotent():
            # polynomial basis: Gauss-Legendre with rho + 1 nodes integrates m m^T (degree
            # <= 2 rho - 2) exactly; no exponential of the non-normal M is formed
            x, w = np.polynomial.legendre.leggauss(rho + 1)
            mv = self(0.5 * r * (x - 1.0))
            G = (mv * (0.5 * r * w)[:, None]).T @ mv
            out = (frozen(0.5 * (G + G.T)), frozen(self(-r)))
            self._cache[("window", r)] = out
            return out
        G, Em, cond = van_loan_window(self.M, self.m0, r)
        G = frozen(0.5 * (G + G.T))
        out = (G, frozen(Em @ self.m0 if self.evaluator is None else self(-r)))
        if len(self._cache) > 256:
            self._cache.clear()
        self._cache[("window", r)] = out
        self._cache[("cond", r)] = float(cond)
        return out

    def gram_condition(self, r: float) -> float:
        """The 2-norm condition number of the Gram matrix on [-r, 0] (cached)."""
        G = self._window(r)[0]
        c = self._cache.get(("cond", r))
        if c is None:
            with np.errstate(all="ignore"):
                c = float(np.linalg.cond(G))
            self._cache[("cond", r)] = c
        return c

    def gram_mp(self, r: float, dps: int = 40):
        """F^{-1} and m(-r) as mpmath matrices computed at ``dps`` digits (the Van Loan
        exponential of :meth:`gram` in extended precision), for ill-conditioned windows."""
        return gram_mp(self.M, self.m0, self.check_window(r), dps)

    def laplace(self, s, r: float, *, derivative: bool = False):
        """J(s) = int_{-r}^0 e^{s tau} m(tau) dtau, and optionally dJ/ds.

        Closed form through one block exponential of size rho + 2,
        expm([[-(sI + M), m0, 0], [0, 0, 1], [0, 0, 0]] r): stable also where sI + M is
        singular (s = -eig(M)), where naive formulas (sI + M)^{-1}(...) break down.

        Parameters
        ----------
        s : complex or array of complex
        r : float
        derivative : bool
            Also return dJ/ds = int tau e^{s tau} m dtau.

        Returns
        -------
        J : (..., rho) complex array
        dJ : (..., rho) complex array, if ``derivative``
        """
        return laplace_window(self.M, self.m0, s, self.check_window(r), derivative=derivative)

    # ------------------------------------------------------------------ changes of basis
    def transformed(self, T) -> "KernelBasis":
        """The equivalent basis m~ = T m (T invertible): M~ = T M T^{-1}, m~(0) = T m(0)."""
        T, Tinv = as_invertible(T, "T", (self.rho, self.rho))
        # the symbolic functions are not carried over: the transformed basis is a
        # numerical device (conditioning); its functions are T m(tau).
        ev = None
        if self.evaluator is not None:
            base = self.evaluator
            ev = lambda tau: np.asarray(base(tau)) @ T.T  # noqa: E731
        return KernelBasis(M=T @ self.M @ Tinv, m0=T @ self.m0, expressions=None,
                           evaluator=ev, name=f"T*{self.name}")

    def orthonormalizer(self, r: float) -> np.ndarray:
        """T such that m~ = T m is orthonormal on [-r, 0] (Remark 12): T = L^{-1}, F^{-1} = L L^T."""
        try:
            L = np.linalg.cholesky(self.gram(r))
        except np.linalg.LinAlgError:
            raise KernelError(f"basis {self.name}: the Gram matrix on [-{r:g}, 0] is not "
                              "numerically positive definite (nearly dependent functions)") from None
        return sla.solve_triangular(L, np.eye(self.rho), lower=True)

    def orthonormalized(self, r: float) -> "KernelBasis":
        """The equivalent orthonormal basis on [-r, 0] (its Gram matrix is the identity)."""
        return self.transformed(self.orthonormalizer(r))


def _independent(M: np.ndarray, m0: np.ndarray) -> bool:
    rho = M.shape[0]
    if not np.any(m0) and rho:
        return False
    scale = max(1.0, float(np.max(np.abs(M), initial=0.0)), float(np.max(np.abs(m0))))
    for lam in np.linalg.eigvals(M):
        B = np.hstack([M - lam * np.eye(rho), m0.reshape(-1, 1)])
        if np.linalg.svd(B, compute_uv=False)[-1] <= 1e-10 * scale:
            return False
    return True


def _as_degree(degree) -> int:
    if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)) or degree < 0:
        raise ValidationError(f"degree: expected a non-negative integer, got {degree!r}")
    return int(degree)
