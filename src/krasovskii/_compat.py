"""Deprecated import paths of the flat 0.1 layout, kept as aliases for one release.

Each old module (``krasovskii.spectrum``, ``krasovskii.io``, ...) is a two-line file that
calls :func:`alias`: the old name then *is* the new module (``sys.modules`` holds the same
object under both names), so every name, private ones included, and every monkeypatch reach
the same code.  A ``DeprecationWarning`` names the new path.  Removed in 0.3.

``krasovskii.kernels`` is the exception: its ``system_from_kernels`` moved to
``model.system``, so it is a module of re-exports (public names only) with the same warning.
"""

from __future__ import annotations

import importlib
import sys
import warnings

#: old module (under ``krasovskii``) -> its home in the layered layout
MOVED = {
    "expressions": "model.expressions", "basis": "model.basis", "kernels": "model.kernels",
    "system": "model.system", "supply": "model.supply", "uncertainty": "model.uncertainty",
    "solve": "lmi.solve",
    "results": "tasks.results", "stability": "tasks.stability",
    "dissipativity": "tasks.dissipativity", "synthesis": "tasks.synthesis",
    "sweep": "tasks.sweep",
    "spectrum": "judges.spectrum", "frequency": "judges.frequency",
    "simulate": "judges.simulation",
    "io": "interface.files", "cli": "interface.cli", "plot": "interface.plot",
    "report": "interface.report", "reproduce": "interface.reproduce",
}


def alias(old_name: str) -> None:
    """Make the module ``old_name`` (``krasovskii.<old>``) an alias of its new home."""
    short = old_name.rsplit(".", 1)[1]
    new_name = f"krasovskii.{MOVED[short]}"
    warnings.warn(f"{old_name} is deprecated: import from {new_name} "
                  f"(the old path is removed in krasovskii 0.3)",
                  DeprecationWarning, stacklevel=3)
    sys.modules[old_name] = importlib.import_module(new_name)
