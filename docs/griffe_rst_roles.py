"""A griffe extension for the docs: Sphinx roles in docstrings as Markdown code.

The docstrings are numpydoc, written to read well in a terminal and under Sphinx; they
name other objects with roles such as ``:func:`spectrum``` or
``:class:`~krasovskii._model.system.DelaySystem```.  mkdocstrings renders Markdown, where a
role would show literally, so each is turned into inline code of the name it shows
(``~`` keeps the last component, as Sphinx does).
"""

from __future__ import annotations

import re

import griffe

_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|attr|data|exc|obj|const):`(~?)([^`]+)`")


def _show(match: re.Match) -> str:
    tilde, target = match.group(1), match.group(2)
    return f"`{target.rsplit('.', 1)[-1] if tilde else target}`"


class RstRoles(griffe.Extension):
    """Rewrite ``:role:`target``` into ``target`` as inline code in every docstring."""

    def on_object(self, *, obj, **kwargs) -> None:
        if obj.docstring is not None and ":`" in obj.docstring.value:
            obj.docstring.value = _ROLE.sub(_show, obj.docstring.value)
