"""The house rules: no import cycles, layers that point one way, no module reaching into
another module's private names.

The imports are read from the source (``ast``), function-level imports included: a lazy
import is still an arrow.
"""

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / "src" / "krasovskii"

#: layer of each top-level part; an import may only point to a layer of lower or equal rank
#: (equal: within the same subpackage, or a task using another task)
LAYERS = {"_errors": 0, "_validate": 0, "_threads": 0, "_display": 0, "_paper": 0, "_limits": 0, "_status": 0,
          "_serial": 0,
          "_model": 1, "_lmi": 2, "_judges": 2, "_proofs": 2.5, "_tasks": 3, "_studies": 3.5,
          "_interface": 4}


def _modules():
    mods = {}
    for path in SRC.rglob("*.py"):
        rel = path.relative_to(SRC).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        name = ".".join(["krasovskii", *parts])
        mods[name] = path
    return mods


MODULES = _modules()


def _is_package(name):
    return MODULES[name].name == "__init__.py"


def _targets(name, path):
    """Modules of the package that ``name`` imports (at any depth of the file)."""
    pkg = name if _is_package(name) else name.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("krasovskii"):
                    out.add(a.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if not mod.startswith("krasovskii"):
                continue
            subs = [f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in MODULES]
            out.update(subs if subs else [mod])
            if subs and len(subs) < len(node.names):
                out.add(mod)
    return {t for t in out if t in MODULES and t != name}


GRAPH = {name: _targets(name, path) for name, path in MODULES.items()}


def _layer(name):
    parts = name.split(".")
    return None if len(parts) < 2 else LAYERS.get(parts[1])


def test_the_import_walk_sees_the_known_arrows():
    # a check of the checker: arrows that exist must be found
    assert "krasovskii._model.basis" in GRAPH["krasovskii._model.system"]
    assert "krasovskii._errors" in GRAPH["krasovskii._model.expressions"]
    assert any(t.startswith("krasovskii._judges.spectrum")
               for t in GRAPH["krasovskii._tasks.checks"])  # a function-level import


def test_no_import_cycles():
    WHITE, GREY, BLACK = 0, 1, 2
    colour = dict.fromkeys(GRAPH, WHITE)
    cycles = []

    def visit(v, stack):
        colour[v] = GREY
        stack.append(v)
        for w in sorted(GRAPH[v]):
            if w not in GRAPH:
                continue
            if colour[w] == GREY:
                cycles.append(stack[stack.index(w):] + [w])
            elif colour[w] == WHITE:
                visit(w, stack)
        stack.pop()
        colour[v] = BLACK

    for v in sorted(GRAPH):
        if colour[v] == WHITE:
            visit(v, [])
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_layers_point_one_way():
    wrong = []
    for name, targets in GRAPH.items():
        src = _layer(name)
        if src is None:
            continue
        for t in targets:
            dst = _layer(t)
            if dst is not None and dst > src:
                wrong.append(f"{name} -> {t}")
            # lmi and judges are siblings: neither imports the other
            if dst is not None and {name.split(".")[1], t.split(".")[1]} == {"lmi", "judges"}:
                wrong.append(f"{name} -> {t}")
    assert not wrong, "imports against the layers:\n" + "\n".join(sorted(wrong))


def _is_private(attr):
    return attr.startswith("_") and not (attr.startswith("__") and attr.endswith("__"))


def _private_uses(name, path):
    """``(line, text)`` of each private name of another module that ``name`` reaches.

    Three shapes: ``from M import _x`` (single- or multi-line; a private *submodule*
    such as ``_validate`` is a module, not a name, and is allowed), ``import M`` / ``from P
    import M [as alias]`` followed by ``M._x`` or ``alias._x``, and ``import a.b`` followed
    by ``a.b._x``. Dunders (``__name__``) are not private names.
    """
    pkg = name if _is_package(name) else name.rsplit(".", 1)[0]
    tree = ast.parse(path.read_text())
    found = []
    bound = {}  # local name -> module of the package it is bound to

    def resolve(node):
        if node.level:
            base = pkg.split(".")
            base = base[: len(base) - (node.level - 1)]
            return ".".join(base + ([node.module] if node.module else []))
        return node.module or ""

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name in MODULES:
                    bound[a.asname or a.name] = a.name
        elif isinstance(node, ast.ImportFrom):
            mod = resolve(node)
            if not mod.startswith("krasovskii"):
                continue
            for a in node.names:
                sub = f"{mod}.{a.name}"
                if sub in MODULES:
                    bound[a.asname or a.name] = sub
                elif _is_private(a.name):
                    found.append((node.lineno, f"from {mod} import {a.name}"))

    def dotted(node):
        if isinstance(node, ast.Name):
            return node.id
        if isinstance(node, ast.Attribute):
            head = dotted(node.value)
            return None if head is None else f"{head}.{node.attr}"
        return None

    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _is_private(node.attr):
            head = dotted(node.value)
            mod = bound.get(head) if head else None
            if mod is None and head in MODULES and head.split(".")[0] in bound:
                mod = head  # ``import krasovskii.a.b`` then ``krasovskii.a.b._x``
            if mod is not None and mod != name and f"{mod}.{node.attr}" not in MODULES:
                found.append((node.lineno, f"{mod}.{node.attr}"))
    return sorted(set(found))


PRIVATE_USES = {name: _private_uses(name, path) for name, path in MODULES.items()}

#: private uses allowed on purpose, each exact (module, what it reaches); none today.  The
#: test fails when an entry no longer occurs, so the list only holds what is still there.
ALLOWED_PRIVATE_USES: set = set()


def test_the_private_name_finder_sees_each_shape(tmp_path, monkeypatch):
    # a check of the checker, on a made-up module beside a real one
    src = """
from .basis import (
    Basis,
    _hidden,
)
from .basis import _also
from . import basis as b
from . import basis
import krasovskii._model.basis
from krasovskii import _validate


def f():
    return b._one, basis._two, krasovskii._model.basis._three, b.__name__, _validate.check
"""
    fake = tmp_path / "fake.py"
    fake.write_text(src)
    monkeypatch.setitem(MODULES, "krasovskii._model.fake", fake)
    uses = {text for _, text in _private_uses("krasovskii._model.fake", fake)}
    assert uses == {"from krasovskii._model.basis import _hidden",
                    "from krasovskii._model.basis import _also",
                    "krasovskii._model.basis._one", "krasovskii._model.basis._two",
                    "krasovskii._model.basis._three"}


def test_no_module_imports_another_modules_private_names():
    # a name another module needs is part of its module's interface: no underscore.
    # Tests may import privates; this rule is for the package only.
    wrong = [f"{name}:{line}: {text}" for name, uses in PRIVATE_USES.items()
             for line, text in uses if (name, text) not in ALLOWED_PRIVATE_USES]
    assert not wrong, f"{len(wrong)} private names reached from another module:\n" + \
        "\n".join(sorted(wrong))
    stale = {a for a in ALLOWED_PRIVATE_USES
             if a not in {(n, t) for n, uses in PRIVATE_USES.items() for _, t in uses}}
    assert not stale, f"allowed private uses that are gone (remove them): {sorted(stale)}"
