"""The ``krasovskii`` command line.

Every command prints a readable table, or with ``--json`` exactly one JSON object on
stdout.  Bad input gives a one-line ``krasovskii: error: ...`` on stderr and exit code 2;
never a traceback.

Layout: ``arguments`` (converters and options shared by the commands), ``commands/`` (one
module per command, each with ``register(subparsers)`` and ``run(args)``), ``main``
(the parser and the boundary that turns errors into one line and an exit code).  A new
command is a new module in ``commands/`` listed in ``commands.COMMANDS``.
"""

import os

# The matrices here are small: a multi-threaded BLAS only adds synchronisation cost (20x
# on a loaded 2-core machine).  Set before numpy is first imported; a user's explicit
# setting wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from .main import build_parser, main  # noqa: E402

__all__ = ["main", "build_parser"]
