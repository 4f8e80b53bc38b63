"""When compiled state can be reused: equality of the data a program was compiled for.

Shared by the direct engine (its per-block parameter tables) and the :class:`Solver`
front (when to recompile the cvxpy problem).
"""

from __future__ import annotations

import numpy as np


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
