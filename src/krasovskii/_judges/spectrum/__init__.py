"""Characteristic roots of the open-loop system (u = w = 0).

The characteristic matrix of eq (1) is

    Delta(s) = s I - A1 - A2 e^{-s r} - sum_i J_i(s) A3_i,
    J(s) = int_{-r}^0 e^{s tau} m(tau) dtau,

(A3 = [A3_1, ..., A3_rho], the blocks of :meth:`DelaySystem.kernel_blocks`), and the
characteristic roots are the zeros of det Delta(s).  Chebyshev collocation of the
infinitesimal generator gives candidates, Newton's method on the exact equation refines
them, the number of nodes grows until a root bound says the collocation resolves every
root right of the last one reported, and the argument principle on det Delta counts the
roots there: the list is complete only when the count matches.

Modules, lowest first (each imports only modules above it in this list):

``caches``
    The LRU helper, the per-basis cache and the Gauss-Legendre cache.
``transform``
    The kernel transform: m(tau), J(s) and dJ/ds in closed form, one per (basis, r).
``collocation``
    Stage 1: Chebyshev nodes and differentiation matrix, kernel quadrature weights, and
    the number of nodes N against the resolved |s| r.
``norms``
    Scaled norms and overflow-safe arithmetic; the eigen-decomposition of A1 behind the
    Bauer-Fike root bound.
``characteristic``
    The problem object (one system at one delay): Delta(s) and Delta'(s), relative
    residuals, the root bound R(alpha), the collocation eigenvalues.
``refine``
    Stage 2: Newton refinement on det Delta(s) = 0, acceptance, dedupe and ordering.
``counting``
    The number of roots with Re s >= alpha: the winding number of det Delta along the
    boundary of the root bound's box, with adaptive, error-controlled sampling.
``evidence``
    The verdict of a list of roots from those counts (complete, abscissa known, stable).
``result``
    :class:`SpectrumResult`.
``roots``
    The public functions :func:`spectrum`, :func:`spectral_verdict`,
    :func:`spectral_abscissa` and :func:`characteristic_matrix`, and the loop that
    chooses N.
"""

from __future__ import annotations

from .result import SpectrumResult
from .roots import (SpectralVerdict, characteristic_matrix, spectral_abscissa,
                    spectral_verdict, spectrum)

__all__ = ["SpectrumResult", "SpectralVerdict", "spectrum", "spectral_abscissa",
           "spectral_verdict", "characteristic_matrix"]
