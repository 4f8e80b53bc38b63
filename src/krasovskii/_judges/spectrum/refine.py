"""Stage 2: Newton refinement of the collocation candidates on the exact equation.

Every candidate is refined on det Delta(s) = 0,
s <- s - 1 / trace(Delta(s)^{-1} Delta'(s)), with J(s) and dJ/ds in closed form (no
quadrature).  A root is reported only if its relative residual
sigma_min(Delta(s)) / scale(s) is at rounding level (:data:`RESIDUAL_TOL`) and Newton
stayed near the collocation eigenvalue it started from; the rest are counted as spurious.
Refined roots are merged when they coincide and ordered rightmost first.
"""

from __future__ import annotations

import numpy as np

from .caches import QUIET, quiet_numpy
from .characteristic import CharacteristicProblem
from .collocation import resolved_rho


#: relative residual sigma_min(Delta) / scale below which a point is a root
RESIDUAL_TOL = 1e-9
_NEWTON_MAXIT = 40
_NEWTON_STEP_TOL = 1e-13


def _newton(P: CharacteristicProblem, s0: np.ndarray, cap: np.ndarray):
    """Vectorised Newton on det Delta = 0 from s0.

    Iterates s <- s - 1 / trace(Delta(s)^{-1} Delta'(s)) until the correction is below
    1e-13 (1 + |s|) (the last correction is applied; the residual reported is the one at
    the point before it, an upper bound at quadratic convergence), or the iterate leaves
    the disc of radius ``cap`` around s0, or becomes non-finite.

    Returns
    -------
    s : the last iterates
    res : relative residuals (inf where not converged)
    conv, div : bool arrays (converged, diverged)
    """
    if not QUIET.depth:  # (errors ignored: inside quiet_numpy, without a nested errstate)
        with quiet_numpy():
            return _newton(P, s0, cap)
    k = s0.size
    s = s0.copy()
    res = np.empty(k)
    res.fill(np.inf)
    conv = np.zeros(k, bool)
    div = np.zeros(k, bool)
    n = P.n
    # the iterates still running, compacted: their indices, values, starts, caps, and
    # whether they are real (each element's arithmetic is the same as one by one)
    idx = np.arange(k)
    si, s0i, capi, real = s0.copy(), s0, cap, s0.imag == 0
    # (np.count_nonzero of a bool array for .any() / .all(): the same truth, cheaper)
    count = np.count_nonzero
    any_real = count(real)
    for _ in range(_NEWTON_MAXIT):
        if idx.size == 0:
            break
        D, Dp, J = P.delta(si, derivative=True)
        if n == 1:
            step = D[:, 0, 0] / Dp[:, 0, 0]
        else:
            step = _newton_steps(D, Dp)
        snew = si - step
        if any_real:
            snew[real] = snew[real].real
        bad = ~np.isfinite(snew) | (np.abs(snew - s0i) > capi)
        ok = ~bad & (np.abs(step) <= _NEWTON_STEP_TOL * (1.0 + np.abs(si)))
        n_ok, n_bad = count(ok), count(bad)
        if n_ok == idx.size:  # all converged (no selection needed: the same numbers)
            res[idx] = P.residual_of(D, si, J)
            conv[idx] = True
            s[idx] = snew
            break
        if n_ok:
            res[idx[ok]] = P.residual_of(D[ok], si[ok], None if J is None else J[ok])
            conv[idx[ok]] = True
        if n_bad:
            div[idx[bad]] = True
            good = ~bad
            s[idx[good]] = snew[good]
        else:
            s[idx] = snew
        if n_ok or n_bad:  # (some stopped: the others go on)
            if n_ok + n_bad == idx.size:
                break
            go = ~(bad | ok)
            idx, snew, s0i, capi, real = idx[go], snew[go], s0i[go], capi[go], real[go]
            any_real = count(real)
        si = snew
    return s, res, conv, div


def _newton_steps(D, Dp):
    """1 / trace(D^{-1} Dp) for a stack of n x n matrices (0 where D is exactly singular)."""
    step = np.empty(D.shape[0], complex)
    fin = np.isfinite(D).all(axis=(1, 2)) & np.isfinite(Dp).all(axis=(1, 2))
    step[~fin] = np.nan
    if np.count_nonzero(fin):
        try:
            t = np.trace(np.linalg.solve(D[fin], Dp[fin]), axis1=1, axis2=2)
            step[fin] = 1.0 / t
        except np.linalg.LinAlgError:
            st = []
            for Di, Dpi in zip(D[fin], Dp[fin]):
                try:
                    st.append(1.0 / np.trace(np.linalg.solve(Di, Dpi)))
                except np.linalg.LinAlgError:
                    st.append(0.0)  # Delta exactly singular: a root
            step[fin] = st
    return step


def refine_roots(P: CharacteristicProblem, lam: np.ndarray, ev_all: np.ndarray):
    """Refine collocation eigenvalues lam (Im >= 0); return (roots, residuals, accepted)."""
    # distance to the nearest other collocation eigenvalue (incl. conjugates)
    d = np.abs(lam[:, None] - ev_all[None, :])
    d[d == 0] = np.inf  # the eigenvalue itself (exact duplicates are harmless)
    dnn = np.min(d, axis=1) if ev_all.size > 1 else np.full(lam.shape, np.inf)
    scale = 1.0 + np.abs(lam)
    near = np.maximum(np.minimum(0.75 * dnn, 0.2 * scale), 1e-8 * scale)
    s, res, conv, div = _newton(P, lam, 2.0 * near)
    nc = ~conv & ~div  # ran out of iterations (e.g. a multiple root): judge the residual
    if np.count_nonzero(nc):
        res[nc] = P.residual(s[nc])
    acc = ~div & (res <= RESIDUAL_TOL) & (np.abs(s - lam) <= near)
    # Newton failed: keep the collocation value only if it is itself a root
    fb = ~acc
    if np.count_nonzero(fb):
        res_l = P.residual(lam[fb])
        keep = res_l <= RESIDUAL_TOL
        idx = np.flatnonzero(fb)[keep]
        s[idx] = lam[idx]
        res[idx] = res_l[keep]
        acc[idx] = True
    # a real root: drop an imaginary part at rounding level
    tiny = acc & (s.imag != 0) & (np.abs(s.imag) <= 1e-9 * (1.0 + np.abs(s)))
    if np.count_nonzero(tiny):
        sr = s[tiny].real.astype(complex)
        rr = P.residual(sr)
        idx = np.flatnonzero(tiny)[rr <= RESIDUAL_TOL]
        s[idx] = s[idx].real
        res[idx] = rr[rr <= RESIDUAL_TOL]
    return s, res, acc


def order_roots(z: np.ndarray) -> np.ndarray:
    """Rightmost first; for equal real parts the positive imaginary part first."""
    return np.lexsort((-z.imag, -z.real.round(12)))  # (ndarray.round is np.round)


def dedupe(roots, res):
    """Merge refined roots that coincide (several candidates -> one root)."""
    keep_r, keep_e = [], []
    for z, e in zip(roots, res):
        for j, y in enumerate(keep_r):
            if abs(z - y) <= 1e-7 * (1.0 + abs(z)):
                keep_e[j] = min(keep_e[j], e)
                break
        else:
            keep_r.append(z)
            keep_e.append(e)
    return np.array(keep_r, complex), np.array(keep_e, float)


def with_conjugates(roots, res):
    cz = roots[roots.imag > 0].conj()
    ce = res[roots.imag > 0]
    z = np.concatenate([roots, cz])
    e = np.concatenate([res, ce])
    o = order_roots(z)
    return z[o], e[o]


def roots_at(P: CharacteristicProblem, N: int, count: int, trusted_only: bool = True):
    """Refined rightmost roots from the collocation with N intervals.

    Returns (roots incl. conjugates, residuals, dropped, alpha_covered) where every root with
    Re s > alpha_covered within the resolved disc was examined.
    """
    ev = P.collocation_eigenvalues(N)
    rho_max = resolved_rho(N)
    cand = ev[ev.imag >= 0]
    if trusted_only:  # eigenvalues beyond the resolved disc are discretisation artefacts
        cand = cand[np.abs(cand) * P.H <= 1.25 * rho_max]
    cand = cand[np.argsort(-cand.real, kind="stable")]
    found_r = np.zeros(0, complex)
    found_e = np.zeros(0)
    dropped = 0
    pos = 0
    batch = count
    z = e = None
    while pos < cand.size:
        lam = cand[pos:pos + batch]
        pos += lam.size
        s, res, acc = refine_roots(P, lam, ev)
        dropped += int(np.count_nonzero(~acc))
        found_r = np.concatenate([found_r, s[acc]])
        found_e = np.concatenate([found_e, res[acc]])
        found_r, found_e = dedupe(found_r, found_e)
        z, e = with_conjugates(found_r, found_e)
        if z.size >= count:
            # stop once the next candidate is clearly to the left of the count-th root
            last = z[count - 1]
            if pos >= cand.size or cand[pos].real < last.real - 1e-3 * (1 + abs(last)):
                break
        batch = max(batch, 2 * lam.size)
    if z is None:  # (no candidate: the loop did not run)
        z, e = with_conjugates(found_r, found_e)
    return z, e, dropped, rho_max
