"""The house rules: no import cycles, layers that point one way, rooms of a readable size.

The imports are read from the source (``ast``), function-level imports included: a lazy
import is still an arrow.
"""

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "krasovskii"

#: layer of each top-level part; an import may only point to a layer of lower or equal rank
#: (equal: within the same subpackage, or a task using another task)
LAYERS = {"errors": 0, "_validate": 0, "_threads": 0, "_display": 0, "paper": 0, "limits": 0,
          "model": 1, "lmi": 2, "judges": 2, "proofs": 2.5, "tasks": 3, "studies": 3.5,
          "interface": 4}
MAX_LINES = 400
WHOLE = "reads better whole"  # the reason a module above MAX_LINES must give at its top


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
    assert "krasovskii.model.basis" in GRAPH["krasovskii.model.system"]
    assert "krasovskii.errors" in GRAPH["krasovskii.model.expressions"]
    assert any(t.startswith("krasovskii.judges.spectrum")
               for t in GRAPH["krasovskii.tasks.checks"])  # a function-level import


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


def test_modules_are_rooms_of_a_readable_size():
    big = []
    for name, path in MODULES.items():
        text = path.read_text()
        lines = text.count("\n")
        doc = ast.get_docstring(ast.parse(text)) or ""
        if lines > MAX_LINES and WHOLE not in doc:
            big.append(f"{name}: {lines} lines")
    assert not big, f"modules over {MAX_LINES} lines without a reason at the top:\n" + \
        "\n".join(big)
