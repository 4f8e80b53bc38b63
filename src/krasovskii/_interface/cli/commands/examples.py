"""``krasovskii examples``: the bundled system files (name, description, path).

Any command's FILE may be one of these names (``krasovskii stability example_4_1 --delay
0.13``); a path that exists always wins over a bundled name.
"""

from pathlib import Path

from ..arguments import add_output_options, bundled_examples


def register(sub):
    sp = sub.add_parser("examples", help="list the bundled example system files",
                        description="The system files shipped with krasovskii.  Any "
                                    "command's FILE may be one of these names; a path that "
                                    "exists wins over a bundled name.")
    add_output_options(sp)


def describe(path) -> str:
    """The first line of the file's leading comment block (its one-line description)."""
    for line in path.read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if not line:
            continue
        if not line.startswith("#"):
            break
        text = line.lstrip("#").strip()
        if text:
            return text
    return ""


def run(args):
    rows = [{"name": name, "description": describe(path), "path": str(path)}
            for name, path in bundled_examples().items()]
    w = max(len(r["name"]) for r in rows)
    lines = ["Bundled examples (use the name as FILE, e.g. "
             "'krasovskii stability example_4_1 --delay 0.13'):"]
    for r in rows:
        lines.append(f"  {r['name']:<{w}}  {r['description']}")
    lines.append(f"folder: {Path(rows[0]['path']).parent if rows else '-'}")
    return {"examples": rows}, "\n".join(lines)
