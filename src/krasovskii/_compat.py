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
import types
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

#: names an old module offered that now live elsewhere: old module -> {name: new module}
#: (``system_from_kernels`` moved next to ``DelaySystem``, which breaks the old
#: kernels <-> system import cycle)
EXTRA = {"kernels": {"system_from_kernels": "model.system"}}


class _AliasLoader(importlib.abc.Loader):
    def __init__(self, new_name: str, extra: dict):
        self.new_name = new_name
        self.extra = extra

    def create_module(self, spec):
        homes = ", ".join([self.new_name] + [f"{_PREFIX}{m} ({n})"
                                             for n, m in self.extra.items()])
        warnings.warn(f"{spec.name} is deprecated: import from {homes} "
                      f"(the old path is removed in krasovskii 0.3)",
                      DeprecationWarning, stacklevel=2)
        module = importlib.import_module(self.new_name)
        if not self.extra:
            return module
        # a thin re-export: the new module's public names plus the ones that moved apart
        alias = types.ModuleType(spec.name, module.__doc__)
        public = getattr(module, "__all__", None) or [
            n for n in vars(module) if not n.startswith("_")]
        for name in public:
            setattr(alias, name, getattr(module, name))
        for name, home in self.extra.items():
            setattr(alias, name, getattr(importlib.import_module(_PREFIX + home), name))
        alias.__all__ = sorted(set(public) | set(self.extra))
        return alias

    def exec_module(self, module):
        pass  # the new module is already executed


class _AliasFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        if not fullname.startswith(_PREFIX):
            return None
        new = MOVED.get(fullname[len(_PREFIX):])
        if new is None:
            return None
        short = fullname[len(_PREFIX):]
        return importlib.util.spec_from_loader(
            fullname, _AliasLoader(_PREFIX + new, EXTRA.get(short, {})))


def install() -> None:
    """Put the alias finder on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _AliasFinder) for f in sys.meta_path):
        sys.meta_path.append(_AliasFinder())
