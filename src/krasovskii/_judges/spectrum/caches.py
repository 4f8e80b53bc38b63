"""Caches shared by the spectrum modules: an LRU helper, per-basis and quadrature caches.

The quadrature rules on [-1, 1] (:func:`gauss`): Gauss-Legendre up to
:data:`_GAUSS_MAX` nodes (scipy's ``roots_legendre`` costs O(Q^2): 2 s at Q = 10^4, minutes
at 10^5), Clenshaw-Curtis with 2 Q intervals above (weights by one FFT, Waldvogel 2006,
O(Q log Q)): exact for polynomials of degree 2 Q, like Gauss with Q nodes, and as accurate
for the entire integrands used here.  The size is checked against the documented limit
``quadrature_size`` before anything is allocated.

Everything cached depends only on immutable inputs (a :class:`KernelBasis`, a delay, a
number of nodes or a quadrature order), so no entry is ever invalidated.  The per-basis
dictionaries live in a weak dictionary and disappear with their basis; the others are
bounded LRU dictionaries.
"""

from __future__ import annotations

import contextlib
import threading
import weakref
from collections import OrderedDict

import numpy as np

from ... import _limits as limits
from ..._model.basis import KernelBasis

class _Quiet(threading.local):
    depth = 0


_QUIET = _Quiet()
#: this thread's depth of :func:`quiet_numpy` (> 0: every floating-point error is ignored
#: already, so that a hot function needs no errstate of its own)
QUIET = _QUIET
_NO_CONTEXT = contextlib.nullcontext()


@contextlib.contextmanager
def quiet_numpy():
    """``np.errstate(all="ignore")`` around a whole computation (a spectrum), marked so
    that the hot functions inside skip their own (:func:`ignore_errors`): a nested
    errstate costs ~2 us, and a spectrum evaluates Delta, J and the bounds hundreds of
    times.  Per thread."""
    with np.errstate(all="ignore"):
        _QUIET.depth += 1
        try:
            yield
        finally:
            _QUIET.depth -= 1


def ignore_errors():
    """``np.errstate(all="ignore")``, or nothing inside :func:`quiet_numpy` (where every
    floating-point error is ignored already)."""
    return _NO_CONTEXT if _QUIET.depth else np.errstate(all="ignore")


_BASIS_CACHE: "weakref.WeakKeyDictionary[KernelBasis, OrderedDict]" = weakref.WeakKeyDictionary()
_CACHE_SIZE = 48


def lru_get(cache: OrderedDict, key, make, size=_CACHE_SIZE):
    try:
        val = cache[key]
        cache.move_to_end(key)
        return val
    except KeyError:
        val = make()
        cache[key] = val
        if len(cache) > size:
            cache.popitem(last=False)
        return val


def basis_cache(basis: KernelBasis) -> OrderedDict:
    try:
        return _BASIS_CACHE[basis]
    except KeyError:
        d = OrderedDict()
        _BASIS_CACHE[basis] = d
        return d


_GAUSS_CACHE: OrderedDict = OrderedDict()
_CC_CACHE: OrderedDict = OrderedDict()  # large rules: few kept


#: largest Gauss-Legendre rule; Clenshaw-Curtis above
_GAUSS_MAX = 1024


def gauss(Q: int, field: str = "quadrature"):
    """A rule on [-1, 1] as accurate as Gauss-Legendre with Q nodes (cached).

    Gauss-Legendre for Q <= :data:`_GAUSS_MAX`, Clenshaw-Curtis with 2 Q intervals above.
    Raises :class:`~krasovskii._limits.LimitError` (limit ``quadrature_size``) first when
    the rule would be too large.
    """
    limits.check("quadrature_size", Q, field, shown=f"{Q} nodes")
    if Q <= _GAUSS_MAX:
        return lru_get(_GAUSS_CACHE, Q, lambda: gauss_legendre(Q))
    return lru_get(_CC_CACHE, Q, lambda: _clenshaw_curtis(2 * Q), size=4)


def _clenshaw_curtis(n: int):
    """Clenshaw-Curtis nodes cos(k pi / n), k = 0..n, and weights (Waldvogel's FFT form)."""
    odd = np.arange(1, n, 2)
    l = odd.size
    m = n - l
    v0 = np.concatenate([2.0 / odd / (odd - 2), [1.0 / odd[-1]], np.zeros(m)])
    v2 = -v0[:-1] - v0[:0:-1]
    g0 = -np.ones(n)
    g0[l] += n
    g0[m] += n
    w = np.fft.ifft(v2 + g0 / (n * n - 1 + n % 2)).real
    w = np.append(w, w[0])
    x = np.cos(np.pi * np.arange(n + 1) / n)
    return x[::-1].copy(), w[::-1].copy()


def _legendre_and_derivative(Q: int, x):
    """P_Q(x) and P_Q'(x) by the three-term recurrence (|x| < 1)."""
    p0, p1 = np.ones_like(x), x.copy()
    for k in range(2, Q + 1):
        p0, p1 = p1, ((2 * k - 1) * x * p1 - (k - 1) * p0) / k
    return p1, Q * (x * p1 - p0) / (x * x - 1.0)


def gauss_legendre(Q: int):
    """Gauss-Legendre nodes and weights on [-1, 1], without scipy.special (~0.1 s to import).

    Golub-Welsch: the nodes are the eigenvalues of the Jacobi matrix (tridiagonal,
    off-diagonal k / sqrt(4 k^2 - 1)), polished by two Newton steps on P_Q; the weights
    are 2 / ((1 - x^2) P_Q'(x)^2).  Moments of degree < 2Q are integrated to ~1e-15
    (as accurate as ``scipy.special.roots_legendre``, which it replaces).
    """
    from scipy.linalg import eigh_tridiagonal
    Q = int(Q)
    if Q == 1:
        return np.zeros(1), np.full(1, 2.0)
    k = np.arange(1, Q)
    x = eigh_tridiagonal(np.zeros(Q), k / np.sqrt(4.0 * k * k - 1.0), eigvals_only=True)
    for _ in range(2):
        p, dp = _legendre_and_derivative(Q, x)
        x = x - p / dp
    x = 0.5 * (x - x[::-1])  # exactly symmetric
    _, dp = _legendre_and_derivative(Q, x)
    return x, 2.0 / ((1.0 - x * x) * dp * dp)


def round_up(Q: int, k: int = 16) -> int:
    return k * ((Q + k - 1) // k)
