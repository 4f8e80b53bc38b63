"""The best L2(-r, 0) approximation of kernel entries in the span of a given basis.

For kernels outside the exponential-polynomial class of Remark 11 (see
:mod:`krasovskii._model.derived_basis`), or to use a smaller basis than the derived one, the
entries are projected onto span m(tau) with the Gram matrix F^{-1} of eq (15).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
import sympy as sp

from .._validate import as_positive
from .basis import KernelBasis
from .._errors import KernelError, ValidationError
from .expressions import TAU
from .exppoly import to_expr

__all__ = ["project_onto_basis", "Projection"]


@dataclass(frozen=True)
class Projection:
    """The least-squares projection of kernel entries onto a basis on [-r, 0].

    Attributes
    ----------
    coefficients : (entries, rho) ndarray
        ``f_i(tau) ~ coefficients[i] @ basis(tau)``.
    l2_error : (entries,) ndarray
        ||f_i - projection||_{L2(-r, 0)} (the exact error of the best approximation, up to
        quadrature accuracy).
    relative_error : (entries,) ndarray
        l2_error / ||f_i||_{L2(-r, 0)} (0 where f_i = 0).
    basis : KernelBasis
    r : float
    """

    coefficients: np.ndarray
    l2_error: np.ndarray
    relative_error: np.ndarray
    basis: KernelBasis
    r: float

    def __str__(self):
        lines = [f"projection onto {self.basis.name or self.basis!r} on [-{self.r:g}, 0]:"]
        for i, (e, rel) in enumerate(zip(self.l2_error, self.relative_error)):
            lines.append(f"  entry {i}: L2 error {e:.3e} (relative {rel:.3e})")
        return "\n".join(lines)


def project_onto_basis(entries: Sequence, basis: KernelBasis, r: float, *,
                       names: Optional[Sequence[str]] = None) -> Projection:
    """Best L2(-r, 0) approximation of kernel entries in the span of ``basis``.

    For kernels outside the exponential-polynomial class (or to use a smaller basis than
    Remark 11 would derive), the coefficients c_i = F int_{-r}^0 m(tau) f_i(tau) dtau,
    with F^{-1} the Gram matrix of eq (15), give the closest element of span m; the
    returned L2 error is exact for that approximation up to the quadrature (composite
    Gauss-Legendre, refined until two levels agree to 1e-12).

    Parameters
    ----------
    entries : sequence of str, number or sympy.Expr
        Functions of ``tau`` finite on [-r, 0] (any expression of the grammar).
    basis : KernelBasis
    r : float
        The delay: the window is [-r, 0].
    names : sequence of str, optional
        For error messages.

    Returns
    -------
    Projection
    """
    r = as_positive(r, "r")
    if not isinstance(basis, KernelBasis):
        raise ValidationError(f"basis: expected a KernelBasis, got {type(basis).__name__}")
    basis.check_window(r)  # the limit kernel_growth, before the basis is sampled
    if isinstance(entries, (str, bytes)) or not isinstance(entries, (Sequence, np.ndarray)):
        raise KernelError("entries: expected a list of expressions in tau")
    entries = list(entries)
    names = list(names) if names is not None else [f"entries[{i}]" for i in range(len(entries))]
    exprs = [to_expr(e, nm) for e, nm in zip(entries, names)]
    for ex, nm in zip(exprs, names):
        free = ex.free_symbols - {TAU}
        if free:
            raise KernelError(f"{nm}: unknown symbols {sorted(map(str, free))} in {ex}")
    funcs = [sp.lambdify(TAU, ex, "numpy") for ex in exprs]
    xg, wg = np.polynomial.legendre.leggauss(16)

    def moments(panels):
        edges = np.linspace(-r, 0.0, panels + 1)
        h = np.diff(edges) / 2
        taus = ((edges[:-1] + h)[:, None] + h[:, None] * xg[None, :]).ravel()
        w = (h[:, None] * wg[None, :]).ravel()
        mv = basis(taus)
        with np.errstate(all="ignore"):
            F = np.column_stack([np.broadcast_to(np.asarray(f(taus), dtype=float), taus.shape)
                                 for f in funcs]) if funcs else np.zeros((len(taus), 0))
        if not np.all(np.isfinite(F)):
            bad = int(np.argwhere(~np.all(np.isfinite(F), axis=0))[0][0])
            raise KernelError(f"{names[bad]}: {exprs[bad]} is not finite on [-{r:g}, 0]")
        return (mv * w[:, None]).T @ F, (F * F * w[:, None]).sum(axis=0), (mv, F, w)

    panels = 16
    b, ff, _ = moments(panels)
    for _ in range(8):
        panels *= 2
        b2, ff2, nodes = moments(panels)
        done = (np.all(np.abs(b2 - b) <= 1e-12 * (np.abs(b2) + np.sqrt(ff2 + 1e-300)))
                and np.all(np.abs(ff2 - ff) <= 1e-12 * ff2 + 1e-300))
        b, ff = b2, ff2
        if done:
            break
    G = basis.gram(r)
    try:
        coef = np.linalg.solve(G, b).T                  # (entries, rho)
    except np.linalg.LinAlgError:
        raise KernelError(f"basis {basis.name}: the Gram matrix on [-{r:g}, 0] is singular "
                          "(nearly dependent functions)") from None
    # the error from the residual itself (ff - b.c would cancel catastrophically)
    mv, F, w = nodes
    resid = F - mv @ coef.T
    err = np.sqrt((resid * resid * w[:, None]).sum(axis=0))
    norm = np.sqrt(ff)
    rel = np.where(norm > 0, err / np.where(norm > 0, norm, 1.0), 0.0)
    return Projection(coefficients=coef, l2_error=err, relative_error=rel, basis=basis, r=r)
