"""The float64 re-check of a certificate.

After every solve the blocks are rebuilt in float64 from the returned variables with the
very builders that defined them, symmetrised, and their eigenvalues checked: only a
program whose every strict block holds with a positive margin is *certified*.
"""

from __future__ import annotations

import numpy as np

from ..blocks import NUMPY
from ..program import LMIProgram
from .solution import BlockCheck

__all__ = ["check_certificate"]


def check_certificate(program: LMIProgram, values: dict, data: dict, *,
                      rel_tol: float = 1e-10) -> tuple:
    """Rebuild every block from ``values`` in float64 and return its eigenvalue check.

    The returned ``min_eigenvalue`` is that of ``sign * B`` minus ``rel_tol * max(1, |B|)``,
    so a block *holds* only with that margin.
    """
    dd = {**program.constant_data, **data}
    return tuple(block_check(blk, np.asarray(blk.builder(values, dd, NUMPY), dtype=float), rel_tol)
                 for blk in program.blocks)


def block_check(blk, B, rel_tol):
    if B.shape == (1, 1):
        return _scalar_check(blk, float(B[0, 0]), rel_tol)
    D = B - B.T
    asym = float(np.abs(D).max()) if D.size else 0.0
    Bs = (0.5 * blk.sign) * (B + B.T)
    scale = max(1.0, float(np.abs(Bs).max())) if Bs.size else 1.0
    ev = float(np.linalg.eigvalsh(Bs)[0]) if Bs.size else np.inf
    if asym > 1e-8 * scale:
        ev = -np.inf  # a builder that is not symmetric is a bug, never a certificate
    return BlockCheck(blk.name, blk.equation, blk.sign,
                      ev - (rel_tol * scale if blk.strict else 0.0), asym, B.shape[0])


def _scalar_check(blk, b, rel_tol):
    """:func:`block_check` of a 1 x 1 block [[b]], in float arithmetic: the same IEEE
    operations on the one entry, and the eigenvalue of [[c]] is c itself (LAPACK's
    ``syevd`` returns A(1, 1) for order 1)."""
    asym = abs(b - b)
    bs = float((0.5 * blk.sign) * (b + b))
    scale = max(1.0, abs(bs))
    ev = bs
    if asym > 1e-8 * scale:
        ev = -np.inf  # a builder that is not symmetric is a bug, never a certificate
    return BlockCheck(blk.name, blk.equation, blk.sign,
                      ev - (rel_tol * scale if blk.strict else 0.0), asym, 1)
