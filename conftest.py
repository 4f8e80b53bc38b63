"""Loaded by pytest before any test module imports numpy.

The matrices in this project are small; a multi-threaded BLAS only adds synchronisation
cost (measured 20x slower expm on a loaded 2-core machine).  A user's explicit setting wins.
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
