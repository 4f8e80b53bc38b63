"""Deprecated alias of :mod:`krasovskii.tasks.synthesis` (moved in 0.2, removed in 0.3)."""

from ._compat import alias

alias(__name__)
