"""Exact block structure of the stability LMIs: common invariant subspaces of the data.

The LMIs (49), (52) are invariant under a change of state coordinates x = T y, any real
invertible T: the certificate (P, Q, R, S, U) of the system (T^{-1} A1 T, T^{-1} A2 T,
T^{-1} A3 (I (x) T)) gives the certificate

    P = T^{-T} P_y T^{-1},  Q = T^{-T} Q_y (I_rho (x) T^{-1}),
    R = (I_rho (x) T^{-1})^T R_y (I_rho (x) T^{-1}),  S, U as P,

of the original one (a congruence of every block).  When T makes all the data block
diagonal at once, the LMIs of the whole system hold iff those of every diagonal block hold:

* *if*: block-diagonal certificates of the blocks are a certificate of the whole (every
  matrix of (49), (52) is then a permutation of a block-diagonal matrix);
* *only if*: the principal submatrices of a whole certificate on one block's coordinates
  (rows and columns (k, i) of the basis-major layout, i in the block) are a certificate of
  that block, because with block-diagonal data the corresponding principal submatrix of
  every LMI is that block's LMI at the restricted variables.

So a system made of decoupled parts, or with a symmetry (identical agents on a graph:
A = I (x) a + L (x) b, split by the eigenvectors of L), is decided *exactly* by several
small programs in place of one large one; the interior-point cost of a dense LMI of order
N grows like N^6 (the scaled Newton system of its cone), so p blocks of order N/p cost
about p^-5 of the whole.  There is no price in conservatism: the feasible sets agree.

How the blocks are found.  The common invariant subspaces of a set of matrices {A_j} are
the eigenspaces of the elements of their commutant {X : X A_j = A_j X for all j}: each A_j
maps every generalised eigenspace of such an X into itself.  :func:`find_blocks` computes
the commutant (the null space of the stacked (A_j^T (x) I - I (x) A_j)), takes one
pseudo-random element of it (fixed seed: every call and every thread gets the same T),
groups its eigenvalues (a complex pair stays together: T is real) and takes an orthonormal
basis of each group's invariant subspace from a reordered real Schur form.  The blocks are
then *verified*: the off-diagonal blocks of T^{-1} A_j T must vanish to 1e-11 relative, else
no structure is reported.  Nothing downstream trusts T either: the assembled certificate is
re-checked on the original system (:mod:`krasovskii._tasks.stability`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._threads import with_single_threaded_blas

__all__ = ["StateBlocks", "find_blocks", "block_data", "assemble_certificate",
           "MAX_STATES"]

#: the largest state dimension for which the commutant is computed (n^2 unknowns: an
#: eigendecomposition of order n^2, ~0.5 s at n = 32)
MAX_STATES = 32

#: relative size of the off-diagonal blocks of T^{-1} A T accepted as zero
RESIDUAL_TOL = 1e-11

#: largest condition number of T accepted (the certificate is re-checked anyway; an
#: ill-conditioned T would only waste the block solves)
COND_LIMIT = 1e6


@dataclass(frozen=True, eq=False)
class StateBlocks:
    """A real change of coordinates x = T y making every matrix block diagonal.

    Attributes
    ----------
    T, Tinv : ndarray (n, n)
    blocks : tuple of tuple of int
        The coordinates of y of each diagonal block, in order (contiguous).
    residual : float
        The largest off-diagonal block of T^{-1} A T over the matrices, relative to |A|.
    """

    T: np.ndarray
    Tinv: np.ndarray
    blocks: tuple
    residual: float

    @property
    def sizes(self) -> tuple:
        return tuple(len(b) for b in self.blocks)

    @property
    def n(self) -> int:
        return self.T.shape[0]

    def block_matrix(self, A: np.ndarray, i: int) -> np.ndarray:
        """The diagonal block i of T^{-1} A T."""
        idx = list(self.blocks[i])
        return self.Tinv[idx, :] @ A @ self.T[:, idx]


def _commutant(mats, n):
    """An orthonormal basis (list of n x n matrices) of {X : X A = A X for all A}.

    vec(X A - A X) = K_A vec(X), K_A = A^T (x) I - I (x) A (column-major vec).  The
    candidates come from the eigenvectors of G = sum K_A^T K_A, formed from its Kronecker
    terms (A A^T (x) I + I (x) A^T A - A (x) A - A^T (x) A^T: O(n^4), not the O(n^6) of
    stacking and multiplying the K_A), with eigenvalues up to 1e-12 |G| (G squares the
    singular values, so float64 cannot separate them further); the null space is then
    decided on those few candidates by the singular values of the stacked K_A applied to
    them, to 1e-10 relative.
    """
    I = np.eye(n)
    G = np.zeros((n * n, n * n))
    for A in mats:
        G += (np.kron(A @ A.T, I) + np.kron(I, A.T @ A) - np.kron(A, A)
              - np.kron(A.T, A.T))
    w, U = np.linalg.eigh(0.5 * (G + G.T))
    top = max(float(w[-1]), 1e-300)
    cand = U[:, w <= 1e-12 * top]
    if cand.shape[1] <= 1:
        return [cand[:, k].reshape(n, n, order="F") for k in range(cand.shape[1])]
    KC = np.vstack([np.kron(A.T, I) @ cand - np.kron(I, A) @ cand for A in mats])
    scale = max(1.0, max(float(np.abs(A).max()) for A in mats))
    _, s, Vt = np.linalg.svd(KC, full_matrices=False)
    null = cand @ Vt[s <= 1e-10 * scale * n].T
    return [null[:, k].reshape(n, n, order="F") for k in range(null.shape[1])]


def _groups(eigs, tol):
    """Eigenvalues grouped: the connected components of "within ``tol`` of each other or
    of a conjugate" (so a complex pair is one group)."""
    from scipy.sparse.csgraph import connected_components
    z = np.asarray(eigs, dtype=complex)
    near = ((np.abs(z[:, None] - z[None, :]) <= tol)
            | (np.abs(np.conj(z)[:, None] - z[None, :]) <= tol))
    count, label = connected_components(near, directed=False)
    return [list(z[label == k]) for k in range(count)]


@with_single_threaded_blas  # order-n^2 eigenproblems: BLAS threads only thrash here
def find_blocks(matrices, *, seed: int = 20261224):
    """The finest verified block-diagonal form of ``matrices`` (square n x n, common T).

    Parameters
    ----------
    matrices : sequence of ndarray (n, n)
    seed : int
        Seed of the random element of the commutant (fixed: the same T every call).

    Returns
    -------
    StateBlocks or None
        None when there is no split into two or more blocks (or n > :data:`MAX_STATES`,
        or the split did not verify).
    """
    mats = [np.asarray(A, dtype=float) for A in matrices]
    if not mats:
        return None
    n = mats[0].shape[0]
    if n < 2 or n > MAX_STATES or any(A.shape != (n, n) for A in mats):
        return None
    mats = [A for A in mats if np.any(A)]
    if not mats:
        return None
    if not all(np.all(np.isfinite(A)) for A in mats):
        return None
    for recursive in (True, False):  # the finest split, else the first level's
        got = _verified(mats, _split(mats, n, seed, 0, recursive))
        if got is not None:
            return got
    return None


def _verified(mats, parts):
    """The :class:`StateBlocks` of the column bases ``parts``, if T is well conditioned
    and makes every matrix block diagonal to :data:`RESIDUAL_TOL`; else None."""
    if len(parts) < 2:
        return None
    blocks, cols = [], []
    for V in parts:
        blocks.append(tuple(range(len(cols), len(cols) + V.shape[1])))
        cols.extend(V.T)
    T = np.array(cols).T
    if np.linalg.cond(T) > COND_LIMIT:
        return None
    Tinv = np.linalg.inv(T)
    res = 0.0
    for A in mats:
        B = Tinv @ A @ T
        off = B.copy()
        for b in blocks:
            off[np.ix_(b, b)] = 0.0
        res = max(res, float(np.abs(off).max()) / max(1e-300, float(np.abs(A).max())))
    if res > RESIDUAL_TOL:
        return None
    return StateBlocks(T=T, Tinv=Tinv, blocks=tuple(blocks), residual=res)


#: random elements of the commutant tried per block: one of a pair of isomorphic parts
#: (two identical agents' modes) splits them only when its eigenvalues on them are real,
#: which a Gaussian 2 x 2 draw gives with probability 1/sqrt(2)
TRIES = 6


def _split(mats, n, seed, depth, recursive=True):
    """Column bases (n x k each) of a split of R^n into common invariant subspaces: the
    eigenspaces of a random element of the commutant, each split again (recursively,
    with other draws) until it does not split."""
    basis = _commutant(mats, n)
    if len(basis) <= 1 or depth > 8:
        return [np.eye(n)]  # only multiples of the identity: no invariant split
    from scipy.linalg import schur
    for attempt in range(TRIES):
        rng = np.random.default_rng(seed + 7919 * attempt + 104729 * depth)
        X = sum(c * B for c, B in zip(rng.standard_normal(len(basis)), basis))
        X = X / max(1e-300, float(np.linalg.norm(X)))
        groups = _groups(list(np.linalg.eigvals(X)), 1e-6)
        if len(groups) < 2:
            continue
        parts = []
        for g in groups:
            centre = np.array(g)

            def pick(re, im=None, centre=centre):
                z = re + 1j * im if im is not None else re
                return bool(np.min(np.minimum(np.abs(centre - z),
                                              np.abs(centre - np.conj(z)))) <= 1e-6)

            _, Z, sdim = schur(X, output="real", sort=pick)
            if sdim != len(g):
                parts = None  # the grouping and the Schur reordering disagree
                break
            parts.append(Z[:, :sdim])
        if parts is None:
            continue
        T = np.hstack(parts)
        if np.linalg.cond(T) > COND_LIMIT:
            continue
        Tinv = np.linalg.inv(T)
        out, k = [], 0
        for V in parts:
            m = V.shape[1]
            W = Tinv[k:k + m, :]
            k += m
            if m == 1 or not recursive:
                out.append(V)
                continue
            sub = _split([W @ A @ V for A in mats], m, seed, depth + 1, True)
            out.extend(V @ S for S in sub)
        return out
    return [np.eye(n)]


def _kron_factor(K, n):
    """F from F (x) I_n (exact: every n-th entry)."""
    return np.asarray(K, dtype=float)[::n, ::n]


def block_data(data: dict, sb: StateBlocks, i: int, rho: int) -> dict:
    """The per-solve LMI data of diagonal block ``i`` from the whole system's ``data``
    (keys r, M0, Mr, Mhat, A3, C3, Fk of :class:`~krasovskii._lmi.data.WindowData`, each
    possibly suffixed ``@j``: the data at several delays of one program); other keys are
    passed on unchanged."""
    n = sb.n
    idx = list(sb.blocks[i])
    ni = len(idx)
    I = np.eye(ni)
    kron = (lambda X: np.asarray(X, float)) if ni == 1 else (lambda X: np.kron(X, I))  # noqa: E731
    V, W = sb.T[:, idx], sb.Tinv[idx, :]
    out = {}
    for key, val in data.items():
        base = key.split("@", 1)[0]
        if base == "A3":
            A3 = np.asarray(val, dtype=float)
            out[key] = (np.hstack([W @ A3[:, k * n:(k + 1) * n] @ V for k in range(rho)])
                        if rho else np.zeros((ni, 0)))
        elif base == "C3":
            C3 = np.asarray(val, dtype=float)
            out[key] = (np.hstack([C3[:, k * n:(k + 1) * n] @ V for k in range(rho)])
                        if rho else np.zeros((C3.shape[0], 0)))
        elif base in ("M0", "Mr"):
            out[key] = kron(np.asarray(val, float)[::n, :1])
        elif base in ("Mhat", "Fk"):
            out[key] = kron(_kron_factor(val, n))
        else:
            out[key] = val
    return out


def assemble_certificate(values: list, sb: StateBlocks, rho: int) -> dict:
    """The certificate of the whole system from those of its blocks (module docstring).

    Parameters
    ----------
    values : list of dict
        Per block, P, Q, R, S, U (the block's sizes).
    """
    n = sb.n
    P, S, U = (np.zeros((n, n)) for _ in range(3))
    Q = np.zeros((n, n * rho))
    R = np.zeros((n * rho, n * rho))
    for vals, b in zip(values, sb.blocks):
        idx = np.array(b)
        ni = len(b)
        ix = np.ix_(idx, idx)
        P[ix], S[ix], U[ix] = vals["P"], vals["S"], vals["U"]
        for k in range(rho):
            Q[np.ix_(idx, k * n + idx)] = vals["Q"][:, k * ni:(k + 1) * ni]
            for m in range(rho):
                R[np.ix_(k * n + idx, m * n + idx)] = \
                    vals["R"][k * ni:(k + 1) * ni, m * ni:(m + 1) * ni]
    Ti = sb.Tinv
    Tk = np.kron(np.eye(rho), Ti)

    out = {"P": Ti.T @ P @ Ti, "Q": Ti.T @ Q @ Tk, "R": Tk.T @ R @ Tk,
           "S": Ti.T @ S @ Ti, "U": Ti.T @ U @ Ti}
    for k in ("P", "R", "S", "U"):
        out[k] = 0.5 * (out[k] + out[k].T)
    return out
