"""Deprecated import paths of the flat 0.1 layout, kept as aliases for one release.

``import krasovskii.spectrum`` (and every other old flat module of :data:`MOVED`) still
works: a finder on ``sys.meta_path``, installed by ``krasovskii/__init__.py``, answers
those names with the module at its new home, so the old name *is* the new module
(``sys.modules`` holds the same object under both names) and every public name and every
monkeypatch reach the same code.  A ``DeprecationWarning`` names the new path.  No file
is left behind at the old place, so the package root shows only the layers.  Removed in
krasovskii 0.3.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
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

_PREFIX = "krasovskii."


class _AliasLoader(importlib.abc.Loader):
    def __init__(self, new_name: str):
        self.new_name = new_name

    def create_module(self, spec):
        warnings.warn(f"{spec.name} is deprecated: import from {self.new_name} "
                      f"(the old path is removed in krasovskii 0.3)",
                      DeprecationWarning, stacklevel=2)
        return importlib.import_module(self.new_name)

    def exec_module(self, module):
        pass  # the new module is already executed


class _AliasFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        if not fullname.startswith(_PREFIX):
            return None
        new = MOVED.get(fullname[len(_PREFIX):])
        if new is None:
            return None
        return importlib.util.spec_from_loader(fullname, _AliasLoader(_PREFIX + new))


def install() -> None:
    """Put the alias finder on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _AliasFinder) for f in sys.meta_path):
        sys.meta_path.append(_AliasFinder())
