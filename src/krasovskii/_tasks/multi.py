"""The programs of a system with several delays, one per structure of its cut history.

The history of such a system is cut at every delay and window edge
(:mod:`krasovskii._lmi.segments`); how many segments there are and how many basis functions
each carries (the *signature*) can change with r where two delays cross.  The LMI program
of each signature is built and compiled once (:class:`MultiDelayPrograms`), so that a sweep
re-solves the same compiled program for every r of one structure.
"""

from __future__ import annotations

import threading

from .._lmi.multi_delay import multi_stability_program
from .._lmi.segments import reference_signature
from .._lmi.solve import Solver

__all__ = ["MultiDelayPrograms"]


class MultiDelayPrograms:
    """Compiled stability programs of one system with several delays, by signature.

    Parameters
    ----------
    system : DelaySystem
    degree : int
    opts : SolverOptions

    Notes
    -----
    Thread-safe: the table is built under a lock; each :class:`~krasovskii._lmi.solve.Solver`
    compiles one engine per thread.
    """

    def __init__(self, system, degree: int, opts):
        self.system, self.degree, self.opts = system, int(degree), opts
        self._lock = threading.Lock()
        self._table = {}

    def reference_program(self):
        """The program of the largest structure among a few delays (for sizes and limits
        before any r is given)."""
        sig = reference_signature(self.system, self.degree)
        if sig is None:
            sig = (1, (self.degree + 1,))
        return self.program(sig)

    def program(self, sig):
        return self._entry(sig)[0]

    def solver(self, sig):
        """(program, Solver) of ``sig``, compiled on first use."""
        return self._entry(sig)

    def _entry(self, sig):
        sig = (int(sig[0]), tuple(int(x) for x in sig[1]))
        with self._lock:
            hit = self._table.get(sig)
            if hit is None:
                prog = multi_stability_program(self.system, sig)
                hit = self._table[sig] = (prog, None)
            prog, solver = hit
        if solver is None:
            solver = Solver(prog, reuse=True, **self.opts.keywords)
            with self._lock:
                prog, old = self._table[sig]
                if old is None:
                    self._table[sig] = (prog, solver)
                else:
                    solver = old
        return prog, solver
