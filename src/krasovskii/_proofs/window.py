"""The per-delay LMI data of :mod:`krasovskii._lmi.data` in ball arithmetic.

For a delay r, or every delay of an interval [a, b] at once, the data the builders read
(``r, M0, Mr, Mhat, A3, C3, Fk``) are enclosed rigorously, in the basis m~ = T m whose
change T is the solver's, read as the rational matrix it stores:

* M~ = T M T^{-1}, m~(0) = T m(0), A3 (T^{-1} (x) I), C3 (T^{-1} (x) I): exact rationals
  (balls at the working precision where the exact model has irrational entries, ``pi/3``);
* m~(-r) = e^{-M~ r} m~(0) and the Gram matrix G~ = int_{-r}^0 m~ m~^T dtau (eq 15) of the
  new basis: Van Loan's block exponential E = expm([[M~, m~0 m~0^T], [0, -M~^T]] r) as
  G~ = E22^T E12, m~(-r) = E22^T m~0, in arb (``arb_mat.exp`` is rigorous); for an
  interval, first-order Taylor models in r around its centre (:func:`_window_taylor`),
  which keep the correlation of all data through r (a ball per entry would lose it);
* F = G~^{-1} = (T G T^T)^{-1}, the exact inverse Gram matrix of the rounded basis (eq 15), by ball
  inversion.

Nothing is taken from the float data except T: the proof checks the rounded basis T m,
which is an exact equivalent of the user's (the change of basis of :mod:`krasovskii._lmi.data`).
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from .balls import Taylor1, arb_array, arb_of, fmpq_of, is_exact_irrational
from .exact import as_fmpq

__all__ = ["rigorous_window", "delay_ball"]


def delay_ball(r):
    """A ball containing the delay r (a number) or the interval r = (a, b)."""
    if isinstance(r, tuple):
        a, b = (arb_of(fmpq_of(x)) for x in r)
        return a.union(b)
    return arb_of(fmpq_of(r))


def kron_eye(X: np.ndarray, n: int) -> np.ndarray:
    """X (x) I_n for an object array."""
    if n == 1:
        return X
    r, c = X.shape
    out = np.empty((r * n, c * n), dtype=object)
    out[...] = 0  # an int: Fraction + 0 stays exact (0.0 would turn the sums into floats)
    for i in range(r):
        for j in range(c):
            for k in range(n):
                out[i * n + k, j * n + k] = X[i, j]
    return out


def _gram_and_end(blk, m0t, rho, r):
    """G~(r) and m~(-r) for a delay r: Van Loan's exponential at the exact number r."""
    from flint import arb_mat
    E = (arb_mat(blk) * arb_of(fmpq_of(r))).exp()
    E22t = arb_mat(rho, rho)
    E12 = arb_mat(rho, rho)
    for i in range(rho):
        for j in range(rho):
            E22t[i, j] = E[rho + j, rho + i]
            E12[i, j] = E[i, rho + j]
    return E22t * E12, E22t * arb_mat(m0t)


def _window_taylor(blk, Mt, m0t, rho, r):
    """G~^{-1} = F and m~(-r) over an interval r = c + h, h in [-eta, eta], as first-order
    Taylor models (:class:`~.balls.Taylor1`) around the centre c:

        m~(-r) = m~(-c) - h M~ m~(-c) + (h^2/2) M~^2 m~(-xi),
        F(r)   = F(c) - h F G~' F + (h^2/2) F''(xi),   G~' = m~(-r) m~(-r)^T,
        F''    = 2 F G~' F G~' F - F G~'' F,   G~'' = -(M~ m~) m~^T - m~ (M~ m~)^T,

    (dG~/dr = m~(-r) m~(-r)^T, dm~(-r)/dr = -M~ m~(-r)); the second derivatives are
    enclosed over the whole interval (G~ by its mean-value form), the rest at the point c.
    Returns (F, m~(-r)) as object arrays of Taylor models, and r itself as one.
    """
    from flint import arb, arb_mat
    a, b = fmpq_of(r[0]), fmpq_of(r[1])
    c, eta_q = (a + b) / 2, (b - a) / 2
    eta = arb_of(eta_q)
    H = arb(0, eta)
    quarter = eta * eta * 0.25
    HH = arb(0, quarter) + quarter  # [0, eta^2 / 2]: every h^2 / 2
    Gc, mc = _gram_and_end(blk, m0t, rho, c)
    try:
        Fc = Gc.inv()
        Ma = arb_mat(Mt)
        mI = (Ma * (-H)).exp() * mc  # m~(-r) for every r of the interval
        GI = Gc + (mI * mI.transpose()) * H
        FI = GI.inv()
    except ZeroDivisionError:
        from .symbolic import NotProvable
        raise NotProvable("the Gram matrix is not proved invertible over the delays "
                          "(interval too wide for the basis change)") from None
    Fc = (Fc + Fc.transpose()) * 0.5
    G1c = mc * mc.transpose()
    F1 = -(Fc * G1c * Fc)
    Mm = Ma * mI
    G1I = mI * mI.transpose()
    G2I = -(Mm * mI.transpose()) - mI * Mm.transpose()
    F2 = (FI * G1I * FI * G1I * FI) * 2 - FI * G2I * FI
    m1 = -(Ma * mc)
    m2 = Ma * Mm
    F = np.empty((rho, rho), dtype=object)
    m = np.empty((rho, 1), dtype=object)
    for i in range(rho):
        m[i, 0] = Taylor1(mc[i, 0], m1[i, 0], HH * m2[i, 0], eta)
        for j in range(rho):
            F[i, j] = Taylor1(Fc[i, j], 0.5 * (F1[i, j] + F1[j, i]),
                              HH * (0.5 * (F2[i, j] + F2[j, i])), eta)
    return F, m, Taylor1(arb_of(c), 1, 0, eta)


def _segment_taylor(blk, Mt, m0t, rho, Lc, at, ab, eta_q):
    """The data of one segment of the history over an interval of delays r = c + h,
    h in [-eta, eta], as first-order Taylor models in h (several delays, :mod:`.segments`).

    The basis is fixed in absolute time, u(sigma) = e^{M~ sigma} u0 with sigma measured
    from the segment's top at the centre; the segment is [-Lc + ab h, at h] (its edges
    affine in r with slopes ``at`` (top) and ``ab`` (bottom), exact).  Then

        f(0)  = u(at h),          d/dh = at M~ f(0),
        f(-L) = u(-Lc + ab h),    d/dh = ab M~ f(-L),
        G     = int u u^T,        G' = at f(0) f(0)^T - ab f(-L) f(-L)^T,
        G''   = at^2 (M~ f0 f0^T + f0 f0^T M~^T) - ab^2 (M~ fL fL^T + fL fL^T M~^T),
        F     = G^{-1},           F' = -F G' F,   F'' = 2 F G' F G' F - F G'' F,

    the second derivatives enclosed over the whole interval (G by its mean-value form),
    the rest at the centre; with at = 0, ab = -1 these are :func:`_window_taylor`'s.
    Returns (F, f(-L), f(0), L) as object arrays of Taylor models (L one model).
    """
    from flint import arb, arb_mat
    eta = arb_of(eta_q)
    H = arb(0, eta)
    quarter = eta * eta * 0.25
    HH = arb(0, quarter) + quarter  # [0, eta^2 / 2]: every h^2 / 2
    at_b, ab_b = arb_of(fmpq_of(at)), arb_of(fmpq_of(ab))
    Gc, bc = _gram_and_end(blk, m0t, rho, Lc)
    Ma = arb_mat(Mt)
    tc = arb_mat(m0t)
    try:
        Fc = Gc.inv()
        tI = (Ma * (at_b * H)).exp() * tc   # f(0) for every h of the interval
        bI = (Ma * (ab_b * H)).exp() * bc   # f(-L) likewise
        G1I = tI * tI.transpose() * at_b - bI * bI.transpose() * ab_b
        FI = (Gc + G1I * H).inv()
    except ZeroDivisionError:
        from .symbolic import NotProvable
        raise NotProvable("the Gram matrix of a segment is not proved invertible over the "
                          "delays (interval too wide for the basis change)") from None
    Fc = (Fc + Fc.transpose()) * 0.5
    G1c = tc * tc.transpose() * at_b - bc * bc.transpose() * ab_b
    F1 = -(Fc * G1c * Fc)
    Mt_I, Mb_I = Ma * tI, Ma * bI
    G2I = (Mt_I * tI.transpose() + tI * Mt_I.transpose()) * (at_b * at_b) \
        - (Mb_I * bI.transpose() + bI * Mb_I.transpose()) * (ab_b * ab_b)
    F2 = (FI * G1I * FI * G1I * FI) * 2 - FI * G2I * FI
    t1, b1 = (Ma * tc) * at_b, (Ma * bc) * ab_b
    t2, b2 = (Ma * Mt_I) * (at_b * at_b), (Ma * Mb_I) * (ab_b * ab_b)
    F = np.empty((rho, rho), dtype=object)
    fL = np.empty((rho, 1), dtype=object)
    f0 = np.empty((rho, 1), dtype=object)
    for i in range(rho):
        fL[i, 0] = Taylor1(bc[i, 0], b1[i, 0], HH * b2[i, 0], eta)
        f0[i, 0] = Taylor1(tc[i, 0], t1[i, 0], HH * t2[i, 0], eta)
        for j in range(rho):
            F[i, j] = Taylor1(Fc[i, j], 0.5 * (F1[i, j] + F1[j, i]),
                              HH * (0.5 * (F2[i, j] + F2[j, i])), eta)
    return F, fL, f0, Taylor1(arb_of(fmpq_of(Lc)), at_b - ab_b, 0, eta)


def rigorous_window(exact, r, T, float_data=None, *, slopes=None) -> dict:
    """The LMI data at delay ``r`` (a number, or an interval ``(a, b)``) in ball arithmetic.

    Parameters
    ----------
    exact : ExactSystem
    r : number or (number, number)
        Numbers are read exactly (floats as the binary rationals they store, Fractions
        as they are).
    T : (rho, rho) float array
        The solver's change of basis (``WindowData.T``).
    float_data : dict, optional
        The solved data (``WindowData.as_dict()``).  When their basis is larger than the
        kernel's (the Legendre-augmented functional of degree >= 1,
        :mod:`krasovskii._lmi.augmented`: [m~; added functions]), the basis the proof uses
        is u' = Mu u, u(0) = u0 with the kernel's rows exact (M~ = T M T^{-1}, zero
        coupling to the added functions, m~(0) = T m(0)) and the added functions' rows the
        binary rationals of the solved ones: any such functions give a valid functional,
        and the kernel coefficients [A3 (T^{-1} (x) I), 0] are exact for them.

    slopes : (at, ab, eta), optional
        A segment of the history over an interval of delays (several delays,
        :mod:`.segments`): ``r`` is then its length at the centre, ``at`` and ``ab`` the
        slopes in r of its top and bottom and ``eta`` the half width of the interval
        (exact); ``r``, ``M0``, ``Mr`` and ``Fk`` are returned as Taylor models
        (:func:`_segment_taylor`; ``r`` is the length).

    Returns
    -------
    dict
        ``r, M0, Mr, Mhat, A3, C3, Fk`` as object arrays of balls (``r`` a ball), and
        ``Tinv`` (fmpq_mat) for the uncertainty rows of blocks on A3 / C3.
    """
    from flint import arb_mat, fmpq_mat
    n, rho = exact.n, exact.rho
    Tq = as_fmpq(np.asarray(T, dtype=float).astype(object))
    Ti = Tq.inv()
    m0col = np.asarray(exact.m0, dtype=object).reshape(rho, 1)
    if _rational(exact.M) and _rational(m0col):
        Mt = Tq * as_fmpq(exact.M) * Ti
        m0t = Tq * as_fmpq(m0col)
    else:  # exact irrational entries (pi/3): balls at the working precision
        Mt = arb_mat(Tq) * _arb_mat(exact.M) * arb_mat(Ti)
        m0t = arb_mat(Tq) * _arb_mat(m0col)
    Mat = fmpq_mat if isinstance(Mt, fmpq_mat) else arb_mat
    added = 0
    if float_data is not None and "Mhat" in float_data:
        added = np.asarray(float_data["Mhat"]).shape[0] // n - rho
    if added:
        Mt, m0t = _augmented_basis(Mt, m0t, float_data, n, rho, added)
    rho_u = rho + added
    # Van Loan in the new basis itself: its Gram matrix T G T^T is read off directly, so
    # the (large) entries of T never multiply the radii of an interval's enclosure
    blk = Mat(2 * rho_u, 2 * rho_u)
    for i in range(rho_u):
        for j in range(rho_u):
            blk[i, j] = Mt[i, j]
            blk[i, rho_u + j] = m0t[i, 0] * m0t[j, 0]
            blk[rho_u + i, rho_u + j] = -Mt[j, i]
    m0_data = None
    if slopes is not None:
        F, mrt, m0_data, r_ball = _segment_taylor(blk, Mt, m0t, rho_u, r, *slopes)
    elif isinstance(r, tuple):
        F, mrt, r_ball = _window_taylor(blk, Mt, m0t, rho_u, r)
    else:
        Gt, mr_ = _gram_and_end(blk, m0t, rho_u, r)
        try:
            F = Gt.inv()
        except ZeroDivisionError:
            from .symbolic import NotProvable
            raise NotProvable("the Gram matrix is not proved invertible") from None
        F = arb_array((F + F.transpose()) * 0.5)
        mrt, r_ball = arb_array(mr_), delay_ball(r)
    TiK = kron_eye(fraction_array(Ti), n)
    pad = (lambda X: np.hstack([X, np.zeros((X.shape[0], n * added), dtype=object)])) \
        if added else (lambda X: X)
    out = {"r": r_ball,
           "M0": kron_eye(arb_array(m0t) if m0_data is None else m0_data, n),
           "Mr": kron_eye(mrt, n),
           "Mhat": kron_eye(arb_array(Mt), n),
           "Fk": kron_eye(F, n),
           "A3": pad(arb_array(exact["A3"].dot(TiK)) if exact["A3"].size else
                     np.zeros(exact["A3"].shape, dtype=object)),
           "C3": pad(arb_array(exact["C3"].dot(TiK)) if exact["C3"].size else
                     np.zeros(exact["C3"].shape, dtype=object)),
           "Tinv": Ti, "added": added}
    return out


def _rational(A) -> bool:
    """No entry is an exact irrational (``pi/3``) or a ball (a basis value m(theta) of a
    kernel segment, :mod:`.segments`)."""
    from flint import arb
    return not any(is_exact_irrational(x) or isinstance(x, arb)
                   for x in np.asarray(A, dtype=object).flat)


def _arb_mat(A):
    """An arb_mat of exact entries (Fractions, ints, exact sympy numbers)."""
    from flint import arb_mat
    A = np.asarray(A, dtype=object)
    out = arb_mat(A.shape[0], A.shape[1])
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            out[i, j] = arb_of(A[i, j])
    return out


def _augmented_basis(Mt, m0t, data, n, rho, added):
    """(Mu, u0) of the augmented basis [m~; added] (see :func:`rigorous_window`)."""
    from flint import arb, arb_mat, fmpq_mat
    from .balls import fmpq_of
    Mat = fmpq_mat if isinstance(Mt, fmpq_mat) else arb_mat
    conv = (lambda q: q) if Mat is fmpq_mat else arb
    from .symbolic import NotProvable
    Mu_f = np.asarray(data["Mhat"], dtype=float)[::n, ::n]
    u0_f = np.asarray(data["M0"], dtype=float)[::n, 0]
    rho_u = rho + added
    scale = 1.0 + float(np.max(np.abs(Mu_f)))
    if np.max(np.abs(Mu_f[:rho, rho:]), initial=0.0) > 1e-9 * scale:
        raise NotProvable("degree data: the kernel functions are coupled to the added ones")
    Mu = Mat(rho_u, rho_u)
    u0 = Mat(rho_u, 1)
    for i in range(rho_u):
        u0[i, 0] = m0t[i, 0] if i < rho else conv(fmpq_of(float(u0_f[i])))
        for j in range(rho_u):
            if i < rho:
                Mu[i, j] = Mt[i, j] if j < rho else 0
            else:
                Mu[i, j] = conv(fmpq_of(float(Mu_f[i, j])))
    return Mu, u0


def fraction_array(A) -> np.ndarray:
    out = np.empty((A.nrows(), A.ncols()), dtype=object)
    for i in range(A.nrows()):
        for j in range(A.ncols()):
            x = A[i, j]
            out[i, j] = Fraction(int(x.p), int(x.q))
    return out
