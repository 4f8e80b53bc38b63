"""Shared algebra of the paper's matrix inequalities, written once for several back ends.

Every function takes an array module ``xp`` (:data:`NUMPY`, :data:`CVXPY`, :data:`BATCH`
or :data:`ARB`) so that the same formula builds the cvxpy constraint, the coefficient
matrices of the direct conic form, the float64 matrix rebuilt from the solver's variables
for the certificate check, and the ball-arithmetic matrix of the rigorous check
(:mod:`krasovskii._proofs`): the proof cannot drift from what was solved.
"""

from __future__ import annotations

import numpy as np

__all__ = ["NUMPY", "CVXPY", "sy", "bmat", "zeros", "eye", "dsum", "kron_eye", "f_kron"]


class _Numpy:
    name = "numpy"

    @staticmethod
    def bmat(rows):
        arrs = [[np.asarray(b, dtype=float) for b in row] for row in rows]
        if all(a.ndim == 2 for row in arrs for a in row):
            # np.block's result for 2-D blocks (a copy, bit for bit) without its checks,
            # which cost more than the copy for the small blocks of the certificate checks
            try:
                return np.concatenate([np.concatenate(row, axis=1) for row in arrs], axis=0)
            except ValueError:
                pass  # mismatched shapes: np.block's own message
        return np.block(arrs)

    @staticmethod
    def transpose(x):
        return np.asarray(x).T

    @staticmethod
    def kron_left_identity(k, X):
        """I_k (x) X."""
        return np.kron(np.eye(k), X)

    @staticmethod
    def hstack(xs):
        return np.hstack(xs)

    @staticmethod
    def trace(x):
        return np.trace(np.asarray(x), axis1=-2, axis2=-1)

    @staticmethod
    def vstack(xs):
        return np.vstack(xs)


class _Cvxpy:
    name = "cvxpy"

    @staticmethod
    def bmat(rows):
        import cvxpy as cp
        return cp.bmat(rows)

    @staticmethod
    def transpose(x):
        return x.T

    @staticmethod
    def kron_left_identity(k, X):
        import cvxpy as cp
        if k == 1:
            return X
        return cp.kron(np.eye(k), X)

    @staticmethod
    def hstack(xs):
        import cvxpy as cp
        return cp.hstack(xs)

    @staticmethod
    def trace(x):
        import cvxpy as cp
        return cp.trace(x)

    @staticmethod
    def vstack(xs):
        import cvxpy as cp
        return cp.vstack(xs)


NUMPY = _Numpy()
CVXPY = _Cvxpy()


def sy(X, xp):
    """Sy(X) = X + X^T (paper notation)."""
    return X + xp.transpose(X)


def zeros(r, c):
    return np.zeros((r, c))


def eye(k):
    return np.eye(k)


def bmat(rows, xp):
    """Block matrix; ``None`` entries are zero blocks sized from their row and column."""
    heights = []
    for row in rows:
        h = None
        for b in row:
            if b is not None:
                h = b.shape[-2]
                break
        heights.append(h)
    widths = []
    for j in range(len(rows[0])):
        w = None
        for row in rows:
            if row[j] is not None:
                w = row[j].shape[-1]
                break
        widths.append(w)
    filled = [[(b if b is not None else np.zeros((heights[i], widths[j])))
               for j, b in enumerate(row)] for i, row in enumerate(rows)]
    return xp.bmat(filled)


def dsum(blocks, xp):
    """Direct sum (block diagonal) of square blocks."""
    k = len(blocks)
    rows = [[blocks[i] if i == j else None for j in range(k)] for i in range(k)]
    return bmat(rows, xp)


def kron_eye(k, X, xp):
    """I_k (x) X."""
    return xp.kron_left_identity(k, X)


class _Batch:
    """Back end for stacked float arrays (..., rows, cols): evaluates an affine builder at
    every unit vector of the decision variables at once, which gives the coefficient
    matrices of the LMI without any modelling layer."""

    name = "batch"

    @staticmethod
    def bmat(rows):
        batch = None
        for row in rows:
            for b in row:
                if np.ndim(b) == 3:
                    batch = b.shape[0]
                    break
            if batch is not None:
                break
        out_rows = []
        for row in rows:
            blocks = []
            for b in row:
                b = np.asarray(b, dtype=float)
                if batch is not None and b.ndim == 2:
                    b = np.broadcast_to(b, (batch,) + b.shape)
                blocks.append(b)
            out_rows.append(np.concatenate(blocks, axis=-1))
        return np.concatenate(out_rows, axis=-2)

    @staticmethod
    def transpose(x):
        return np.swapaxes(np.asarray(x), -1, -2)

    @staticmethod
    def kron_left_identity(k, X):
        X = np.asarray(X)
        if k == 1:
            return X
        a, b = X.shape[-2:]
        out = np.einsum("ij,...ab->...iajb", np.eye(k), X)
        return out.reshape(X.shape[:-2] + (k * a, k * b))

    @staticmethod
    def hstack(xs):
        return _Batch.bmat([list(xs)])

    @staticmethod
    def trace(x):
        return np.trace(np.asarray(x), axis1=-2, axis2=-1)

    @staticmethod
    def vstack(xs):
        return _Batch.bmat([[x] for x in xs])


BATCH = _Batch()
__all__.append("BATCH")


def f_kron(d, X, xp):
    """F (x) X = (F (x) I_n)(I_rho (x) X), with ``d["Fk"]`` = F (x) I_n of the window data.

    In the basis orthonormal on [-r, 0] F is the identity up to rounding; it is kept exact
    (computed in extended precision when the Gram matrix is ill-conditioned, see
    :mod:`krasovskii._lmi.data`) so that certificates never rest on F = I.
    """
    return d["Fk"] @ kron_eye(d["rho"], X, xp)


class _Arb:
    """Back end for numpy *object* arrays whose entries are python-flint ``arb`` balls
    (mixed with exact floats and ints): every sum and product is a ball operation, so
    the matrix a builder returns encloses the exact one.  Nothing here converts an entry
    to float; the builders only call ``float`` on free parameters (tuning factors),
    which are exact binary rationals.
    """

    name = "arb"

    @staticmethod
    def _obj(b):
        return b if isinstance(b, np.ndarray) and b.dtype == object else \
            np.asarray(b, dtype=float).astype(object)

    @staticmethod
    def bmat(rows):
        return np.block([[_Arb._obj(b) for b in row] for row in rows])

    @staticmethod
    def transpose(x):
        return np.asarray(x).T

    @staticmethod
    def kron_left_identity(k, X):
        X = _Arb._obj(X)
        if k == 1:
            return X
        a, b = X.shape
        out = np.zeros((k * a, k * b), dtype=object)
        out[...] = 0.0
        for i in range(k):
            out[i * a:(i + 1) * a, i * b:(i + 1) * b] = X
        return out

    @staticmethod
    def hstack(xs):
        return np.hstack([_Arb._obj(x) for x in xs])

    @staticmethod
    def trace(x):
        x = np.asarray(x)
        return sum((x[i, i] for i in range(x.shape[0])), 0.0)

    @staticmethod
    def vstack(xs):
        return np.vstack([_Arb._obj(x) for x in xs])


ARB = _Arb()
__all__.append("ARB")
