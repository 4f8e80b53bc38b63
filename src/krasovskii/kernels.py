"""Deprecated path of :mod:`krasovskii.model.kernels` (moved in 0.2, removed in 0.3).

Not an alias of one module like the other old paths (:mod:`krasovskii._compat`): the old
module's ``system_from_kernels`` now lives in :mod:`krasovskii.model.system`, which
:mod:`krasovskii.model.kernels` does not import.  This module re-exports the old public
names from their new homes, with the same ``DeprecationWarning`` as the aliases.
"""

import warnings

from ._compat import MOVED

warnings.warn(f"{__name__} is deprecated: import from krasovskii.{MOVED['kernels']} "
              f"(the old path is removed in krasovskii 0.3)",
              DeprecationWarning, stacklevel=2)

from .model.kernels import (SUPPORTED, Projection, derive_basis,  # noqa: E402
                            project_onto_basis)
from .model.system import system_from_kernels  # noqa: E402

__all__ = ["derive_basis", "system_from_kernels", "project_onto_basis", "Projection",
           "SUPPORTED"]
