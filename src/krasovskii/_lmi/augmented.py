"""The Legendre-augmented functional: the degree of the LMIs as a property of their data.

Lemma 5 and everything after it hold for any basis with dm/dtau = M m, so the kernel
basis m(tau) of Assumption 1 may be enlarged by functions with zero kernel coefficients
without changing the system.  At degree d >= 1 the LMIs use the basis

    [m; 1 if absent; l_1 ... l_d]      (Legendre polynomials on [-r, 0], eq 17),

whose span is span(m) + P_d (P_d: polynomials of degree <= d).  Lower powers already in
span(m) are not added twice: span(m) contains exactly P_k for some k >= -1 (both spaces are
closed under d/dtau), and the functions l_{k+1} ... l_d are added.  The feasible set at
degree d contains the one at d - 1 (the functional at d - 1 is the one at d with zero
blocks), so certified margins and gamma converge as d grows.  Degree 0 is the paper.

Two objects carry the degree:

* :func:`augmented_system`: the same system written in the basis [m; tau^{k+1} ... tau^d]
  with zero coefficients (an exact, r-independent description; the programs are built
  from it, so every builder stays as it is);
* :func:`augmented_window_data`: the per-r data of the LMIs in the basis
  [m~; l~] orthonormal on [-r, 0], where m~ = T m is the kernel basis orthonormalised as
  at degree 0 and l~ the added Legendre functions orthonormalised against it.  The data of
  the Legendre functions are closed-form polynomials in r (no matrix exponential): with
  l^_j = sqrt((2j + 1)/r) l_j, Gram = I, l^_j(0) = sqrt((2j+1)/r), l^_j(-r) = (-1)^j l^_j(0),
  dl^_j/dtau = sum_{i < j, j - i odd} 2 sqrt((2j+1)(2i+1))/r l^_i.  Only their cross Gram
  matrix with a non-polynomial kernel basis needs one block exponential (Van Loan), in
  extended precision when it cancels.

The judges (spectrum, frequency response, simulation) never see the added functions:
they take the system itself.
"""

from __future__ import annotations

import numpy as np

from .. import _limits as limits
from .._errors import ValidationError
from .._model.basis import KernelBasis
from .._model.system import DelaySystem
from .legendre_window import assemble_float, assemble_mp, blocks, cross_gram, legendre_window

__all__ = ["as_degree", "polynomial_chain", "added_functions", "augmented_system",
           "augmented_window_data", "MAX_AUTO_DEGREE"]

#: default cap of ``degree="auto"`` (``--max-degree``)
MAX_AUTO_DEGREE = 6



def as_degree(degree, field: str = "degree", *, allow_auto: bool = True):
    """Validate a degree: an int >= 0, or ``"auto"`` (when allowed).

    Raises
    ------
    ValidationError
        For anything else (negative, fractional, a bool, another string), and
        :class:`~krasovskii._limits.LimitError` above the documented ``lmi_degree`` limit.
    """
    if allow_auto and isinstance(degree, str) and degree.strip().lower() == "auto":
        return "auto"
    ok = isinstance(degree, (int, np.integer)) and not isinstance(degree, bool)
    if isinstance(degree, float) and degree.is_integer():
        ok, degree = True, int(degree)
    if not ok or degree < 0:
        expected = "a non-negative integer or 'auto'" if allow_auto else "a non-negative integer"
        raise ValidationError(f"{field}: expected {expected}, got {degree!r}")
    degree = int(degree)
    limits.check("lmi_degree", degree, field)
    return degree


# ----------------------------------------------------------------------------- P_k in span(m)
#: a singular value of M (or a residual of the chain) counts as zero only at rounding level:
#: this many units of float64 rounding times rho times the largest entry of M
_ROUNDING_UNITS = 64.0


def polynomial_chain(basis: KernelBasis) -> tuple:
    """Coordinates of the powers of tau in span(m): ``c[p]`` with tau^p = c[p]^T m(tau).

    Algebraic, independent of r: the constant is in span(m) iff c^T M = 0 has a solution
    with c^T m(0) = 1; then tau^p is iff M^T c_p = p c_{p-1} has one with c_p^T m(0) = 0.
    The chain stops at the first power not in the span (its length is k + 1).

    Exact when the basis carries its exact (M, m(0)) (``basis.exact``: rationals, or exact
    sympy numbers such as pi/3): the linear systems are solved in exact arithmetic, so a
    slow mode exp(1e-6 tau) next to a fast one is never taken for the constant.  Otherwise
    (M given as floats, which then *are* the model) a zero counts only at rounding level,
    64 rho u max|M| with u the unit roundoff: the question is whether M has the exact
    eigenvalue 0 with the constant's structure, and an eigenvalue as small as 1e-6 next to
    modes of size 1e3 is separated from 0 by a gap of 1e-6, far above that rounding level
    (the former threshold 1e-11 max|M| took it for zero).  A wrongly found power would put
    a different function into the functional's derivative (52) than the basis holds.
    """
    hit = basis._cache.get("polynomial_chain")
    if hit is not None:
        return hit
    out = _exact_chain(basis)
    if out is None:
        out = _float_chain(basis)
    basis._cache["polynomial_chain"] = out
    return out


def _float_chain(basis) -> tuple:
    M, m0, rho = basis.M, basis.m0, basis.rho
    scale = max(1.0, float(np.max(np.abs(M), initial=0.0)))
    tol = _ROUNDING_UNITS * rho * np.finfo(float).eps
    chain = []
    U, s, Vt = np.linalg.svd(M.T)
    if s[-1] <= tol * scale:
        v = Vt[-1]
        if abs(v @ m0) > 1e-12 * max(1.0, float(np.abs(m0).max())):
            chain.append(v / (v @ m0))
    while chain and len(chain) < rho:
        p = len(chain)
        A = np.vstack([M.T, m0.reshape(1, -1)])
        rhs = np.concatenate([p * chain[-1], [0.0]])
        c, *_ = np.linalg.lstsq(A, rhs, rcond=None)
        res = float(np.abs(A @ c - rhs).max())
        if res > tol * (scale * float(np.abs(c).max()) + p * float(np.abs(chain[-1]).max())):
            break
        chain.append(c)
    return tuple(chain)


def _exact_chain(basis):
    """The chain in exact arithmetic from ``basis.exact`` (None when there is none or it
    cannot be used: then the float rule decides)."""
    ex = getattr(basis, "exact", None)
    if ex is None:
        return None
    try:
        from fractions import Fraction
        M = [list(row) for row in ex.M]
        m0 = list(ex.m0)
        rho = len(m0)
        rational = all(isinstance(x, (int, Fraction)) for row in M for x in row) and \
            all(isinstance(x, (int, Fraction)) for x in m0)
        if rational:
            solve = _solve_fraction
            zero, one = Fraction(0), Fraction(1)
        else:
            import sympy as sp
            M = [[sp.nsimplify(x) if isinstance(x, Fraction) else sp.sympify(x) for x in row]
                 for row in M]
            m0 = [sp.nsimplify(x) if isinstance(x, Fraction) else sp.sympify(x) for x in m0]
            solve = _solve_sympy
            zero, one = sp.Integer(0), sp.Integer(1)
        A = [[M[j][i] for j in range(rho)] for i in range(rho)] + [m0]  # [M^T; m0^T]
        chain = []
        c = solve(A, [zero] * rho + [one])
        while c is not None:
            chain.append(c)
            if len(chain) == rho:
                break
            p = len(chain)
            c = solve(A, [p * x for x in chain[-1]] + [zero])
        return tuple(np.array([float(x) for x in c_], dtype=float) for c_ in chain)
    except Exception:  # pragma: no cover - an exact number sympy cannot handle: float rule
        return None


def _solve_fraction(A, b):
    """The unique solution x of A x = b over the rationals, None if inconsistent."""
    from fractions import Fraction
    rows = [[Fraction(v) for v in row] + [Fraction(bi)] for row, bi in zip(A, b)]
    ncol = len(A[0])
    piv_cols, r = [], 0
    for col in range(ncol):
        piv = next((i for i in range(r, len(rows)) if rows[i][col] != 0), None)
        if piv is None:
            continue
        rows[r], rows[piv] = rows[piv], rows[r]
        pv = rows[r][col]
        rows[r] = [v / pv for v in rows[r]]
        for i in range(len(rows)):
            if i != r and rows[i][col] != 0:
                f = rows[i][col]
                rows[i] = [a - f * b_ for a, b_ in zip(rows[i], rows[r])]
        piv_cols.append(col)
        r += 1
    if any(all(v == 0 for v in row[:-1]) and row[-1] != 0 for row in rows):
        return None
    x = [Fraction(0)] * ncol  # unique when m is independent (full column rank)
    for i, col in enumerate(piv_cols):
        x[col] = rows[i][-1]
    return x


def _solve_sympy(A, b):
    import sympy as sp
    try:
        sol, params = sp.Matrix(A).gauss_jordan_solve(sp.Matrix(b))
    except ValueError:  # inconsistent
        return None
    if params.shape[0]:
        sol = sol.subs({t: 0 for t in params})
    return [sp.nsimplify(sp.simplify(x)) for x in sol]


def added_functions(basis: KernelBasis, degree: int) -> tuple:
    """The Legendre indices j added at ``degree``: (k + 1, ..., degree), none at degree 0."""
    if not degree:
        return ()
    k = len(polynomial_chain(basis)) - 1
    return tuple(range(k + 1, int(degree) + 1))


def augmented_system(system: DelaySystem, degree: int) -> DelaySystem:
    """``system`` in the basis [m; tau^{k+1}, ..., tau^d] with zero kernel coefficients.

    The same system (A3~ and C3~ are unchanged); the LMI programs of degree d are built
    from it.  Returns ``system`` itself when nothing is added.
    """
    if hasattr(system, "require_single_delay"):
        system.require_single_delay("the LMIs")
    J = added_functions(system.basis, degree)
    if not J:
        return system
    b = system.basis
    chain = polynomial_chain(b)
    rho, a = b.rho, len(J)
    M = np.zeros((rho + a, rho + a))
    M[:rho, :rho] = b.M
    m0 = np.concatenate([b.m0, np.zeros(a)])
    for t, j in enumerate(J):
        row = rho + t
        if j == 0:
            m0[row] = 1.0
        elif j - 1 < len(chain):  # d/dtau tau^j = j tau^{j-1}, tau^{j-1} in span(m)
            M[row, :rho] = j * chain[j - 1]
        else:
            M[row, row - 1] = j
    exprs = None
    if b.expressions is not None:
        from .._model.expressions import TAU
        exprs = tuple(b.expressions) + tuple(TAU ** j for j in J)
    basis = KernelBasis(M=M, m0=m0, expressions=exprs,
                        name=f"{b.name or 'm'} + polynomials to degree {int(degree)}")
    n = system.n
    pad = lambda X: np.hstack([X, np.zeros((X.shape[0], n * a))])  # noqa: E731
    from dataclasses import replace
    return replace(system, A3=pad(system.A3), C3=pad(system.C3), basis=basis)


def augmented_window_data(system: DelaySystem, r: float, degree: int, base) -> dict:
    """The per-r data of degree ``degree`` at delay ``r`` (see :func:`window_data
    <krasovskii._lmi.data.window_data>`, which wraps them in a ``WindowData``).

    The basis used is [m~; l~]: m~ = T m as at degree 0 (first rho functions, carrying the
    kernel coefficients A3 (T^{-1} (x) I)), then the added l^_j (j = k+1 ... d)
    orthonormalised against m~ with zero coefficients.  In [m~; l^_J] coordinates
    d/dtau = [[M~, 0], [Lambda, L_JJ]], Lambda holding the parts of dl^_j/dtau on the
    l^_i (i <= k) that lie in span(m~) (their coordinates F C_i, C = int m~ l^^T).  F is
    the exact inverse Gram matrix of the basis used, as at degree 0.

    Parameters
    ----------
    base : tuple
        :func:`~krasovskii._lmi.data.user_window` of ``system`` at ``r`` (degree 0).

    Returns
    -------
    dict
        ``T, M0, Mr, Mhat, F, A3, C3, Fk, degree, added`` (rho-level values expanded by
        (x) I_n as in the degree-0 data).
    """
    b = system.basis
    J = added_functions(b, degree)
    D, rho, a, n = int(degree), b.rho, len(J), system.n
    k = J[0] - 1
    T, Mt, m0t, mrt, A3t, C3t, Fm, Gm = base
    base_exact = Gm is None
    if Gm is None:
        Gm = np.linalg.inv(Fm)
    L, l0, lr = legendre_window(D, r)
    X, ok = cross_gram(b, r, D, L, l0, exact_needed=base_exact)
    poly = b._nilpotent()
    C = T @ X
    if poly:
        C[:, list(J)] = 0.0  # l^_j (j > k) is orthogonal to P_k = span(m): exactly zero
    coupling = [sum((L[j, i] * (Fm @ C[:, i]) for i in range(k + 1)), np.zeros(rho))
                for j in J]
    Mb, b0, br = blocks(Mt, m0t, mrt, coupling, L, l0, lr, J)
    out = assemble_float(Mb, b0, br, r, Fm, Gm, C[:, list(J)]) if (ok or poly) else None
    if out is None:  # cancellation in the exponential, or a nearly dependent window
        out = assemble_mp(Mb, b0, rho, r)
    Mu, b0, br, F = out
    I = np.eye(n)
    kron = (lambda Z: np.asarray(Z, float)) if n == 1 else (lambda Z: np.kron(Z, I))  # noqa: E731
    pad = lambda Z: np.hstack([Z, np.zeros((Z.shape[0], n * a))])  # noqa: E731
    F = 0.5 * (F + F.T)
    return dict(T=T, M0=kron(b0.reshape(-1, 1)), Mr=kron(br.reshape(-1, 1)), Mhat=kron(Mu),
                F=F, A3=pad(A3t), C3=pad(C3t), Fk=kron(F), degree=D, added=a)


