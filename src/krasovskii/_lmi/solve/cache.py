"""When compiled state can be reused.

- :func:`same_data`: equality of the data a program was compiled for, shared by the
  direct engine (its per-block parameter tables) and the :class:`Solver` front (when to
  recompile the cvxpy problem).
- :class:`ProgramCache` and its one process-wide instance :data:`COMPILED`: the compiled
  programs (stability tests, judges' tests) of this process by key, built once per key
  and shared by every thread (Dask workers are threads; a compiled
  :class:`~krasovskii._lmi.solve.Solver` compiles one engine per thread by itself).
"""

from __future__ import annotations

import threading
import weakref
from collections import OrderedDict

import numpy as np

__all__ = ["same_data", "ProgramCache", "COMPILED"]


class ProgramCache:
    """A thread-safe, bounded (least recently used out) cache of compiled programs.

    Parameters
    ----------
    maxsize : int
        Entries kept per owner (and for the entries without owner).

    Notes
    -----
    :meth:`get` builds a missing entry once, however many threads ask for it at the
    same moment (the others wait for that build and share it); builds of different keys
    run in parallel.  An ``owner`` (e.g. the system a program was compiled for) is held
    weakly: its entries go with it.
    """

    def __init__(self, maxsize: int = 16):
        self.maxsize = int(maxsize)
        self._lock = threading.Lock()
        self._plain: OrderedDict = OrderedDict()
        self._owned = weakref.WeakKeyDictionary()
        self._building = {}
        self.builds = 0  # how many entries were built (for tests and benchmarks)

    def _table(self, owner, create: bool):
        if owner is None:
            return self._plain
        table = self._owned.get(owner)
        if table is None and create:
            table = self._owned[owner] = OrderedDict()
        return table

    def _lookup(self, owner, key):
        table = self._table(owner, False)
        if table is not None and key in table:
            table.move_to_end(key)
            return True, table[key]
        return False, None

    def get(self, key, build, *, owner=None):
        """The entry of ``key`` (of ``owner``), ``build()`` the first time.

        Parameters
        ----------
        key : hashable
        build : callable
            ``build()`` -> the compiled program; an exception it raises is passed on and
            nothing is cached.
        owner : object, optional
            Held weakly; ``key`` is looked up among its entries.
        """
        with self._lock:
            hit, value = self._lookup(owner, key)
            if hit:
                return value
            slot = (None if owner is None else id(owner), key)
            lock = self._building.setdefault(slot, threading.Lock())
        with lock:
            with self._lock:
                hit, value = self._lookup(owner, key)
            if hit:
                return value
            try:
                value = build()
            except BaseException:
                with self._lock:
                    self._building.pop(slot, None)
                raise
            with self._lock:  # cached before the build slot goes: no second build
                table = self._table(owner, True)
                table[key] = value
                self.builds += 1
                while len(table) > self.maxsize:
                    table.popitem(last=False)
                self._building.pop(slot, None)
            return value

    def peek(self, key, *, owner=None):
        """The entry of ``key`` if cached, else None (no build)."""
        with self._lock:
            return self._lookup(owner, key)[1]

    def __getitem__(self, key):
        value = self.peek(key)
        if value is None:
            raise KeyError(key)
        return value

    def __len__(self):
        with self._lock:
            return len(self._plain) + sum(len(t) for t in self._owned.values())

    def clear(self) -> None:
        with self._lock:
            self._plain.clear()
            self._owned.clear()


#: the compiled programs of this process (stability tests by system, degree and solver
#: options; the LMI judges' tests by judge token and degree)
COMPILED = ProgramCache()


def same_data(fixed, data):
    for k, v in fixed.items():
        w = data.get(k)
        if isinstance(v, np.ndarray) or isinstance(w, np.ndarray):
            if not (isinstance(v, np.ndarray) and isinstance(w, np.ndarray)
                    and v.shape == w.shape and np.array_equal(v, w)):
                return False
        elif isinstance(v, tuple) and isinstance(w, tuple):
            if len(v) != len(w) or not all(
                    a[0] == b[0] and np.array_equal(a[1], b[1]) for a, b in zip(v, w)):
                return False
        elif v != w:
            return False
    return True
