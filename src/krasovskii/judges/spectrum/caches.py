"""Caches shared by the spectrum modules: an LRU helper, per-basis and quadrature caches.

Everything cached depends only on immutable inputs (a :class:`KernelBasis`, a delay, a
number of nodes or a quadrature order), so no entry is ever invalidated.  The per-basis
dictionaries live in a weak dictionary and disappear with their basis; the others are
bounded LRU dictionaries.
"""

from __future__ import annotations

import weakref
from collections import OrderedDict

from scipy.special import roots_legendre

from ...model.basis import KernelBasis

_BASIS_CACHE: "weakref.WeakKeyDictionary[KernelBasis, OrderedDict]" = weakref.WeakKeyDictionary()
_CACHE_SIZE = 48


def _lru_get(cache: OrderedDict, key, make, size=_CACHE_SIZE):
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


def _basis_cache(basis: KernelBasis) -> OrderedDict:
    try:
        return _BASIS_CACHE[basis]
    except KeyError:
        d = OrderedDict()
        _BASIS_CACHE[basis] = d
        return d


_GAUSS_CACHE: OrderedDict = OrderedDict()


def _gauss(Q: int):
    """Gauss-Legendre nodes and weights on [-1, 1] (cached)."""
    return _lru_get(_GAUSS_CACHE, Q, lambda: roots_legendre(Q))


def _round_up(Q: int, k: int = 16) -> int:
    return k * ((Q + k - 1) // k)
