"""How deep a TOML document nests, read off its text before the TOML parser sees it.

The TOML parser recurses into nested arrays and tables, so a hostile file could overflow
the stack; :func:`text_nesting` bounds the depth first (the ``file_nesting`` limit of
:mod:`krasovskii._limits`) by a scan without recursion, and :func:`data_nesting` measures a
parsed document the same way.  Used by :mod:`.files`.
"""

from __future__ import annotations

import re

__all__ = ["text_nesting", "data_nesting"]

_TOKEN = re.compile(r"[#\"'\[\]{}]")
_IN_BASIC = re.compile(r'[\\"\n]')
_IN_LITERAL = re.compile(r"['\n]")


def text_nesting(text: str) -> int:
    """The deepest nesting of ``[ ]`` and ``{ }`` in TOML text, outside strings and comments.

    A scan of the text (no recursion, jumping from one interesting character to the next):
    basic "..." and literal '...' strings, their multi-line forms and comments are skipped,
    so brackets inside them do not count.  Table headers count too (``[[uncertainty]]``
    is 2 deep).
    """
    depth = best = 0
    i, n = 0, len(text)
    while True:
        m = _TOKEN.search(text, i)
        if m is None:
            return best
        i = m.start()
        c = text[i]
        if c == "#":
            j = text.find("\n", i)
            i = n if j < 0 else j + 1
        elif c in "\"'":
            i = _skip_string(text, i, c)
        elif c in "[{":
            depth += 1
            best = max(best, depth)
            i += 1
        else:
            depth = max(depth - 1, 0)
            i += 1


def _skip_string(text: str, i: int, quote: str) -> int:
    """The index after the string that starts at ``text[i] == quote``."""
    n = len(text)
    triple = text.startswith(quote * 3, i)
    i += 3 if triple else 1
    stops = _IN_BASIC if quote == '"' else _IN_LITERAL
    while True:
        m = stops.search(text, i)
        if m is None:
            return n
        i = m.start()
        ch = text[i]
        if ch == "\\":
            i += 2
        elif ch == "\n":
            if not triple:  # an unterminated one-line string: the TOML parser reports it
                return i + 1
            i += 1
        elif triple:
            if text.startswith(quote * 3, i):
                i += 3
                extra = 0
                while i < n and text[i] == quote and extra < 2:  # """a"""" is legal TOML
                    i += 1
                    extra += 1
                return i
            i += 1
        else:
            return i + 1


def data_nesting(data) -> int:
    """How deep lists and dicts nest inside ``data`` (iterative; the document is 0)."""
    best = 0
    stack = [(data, 0)]
    while stack:
        v, d = stack.pop()
        best = max(best, d)
        if isinstance(v, dict):
            stack.extend((x, d + 1) for x in v.values())
        elif isinstance(v, (list, tuple)):
            stack.extend((x, d + 1) for x in v)
    return best
