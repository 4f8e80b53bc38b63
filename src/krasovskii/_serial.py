"""``to_dict`` generated from a result's fields: one serialiser for the result family.

A result class (a frozen dataclass, or a ``NamedTuple``) inherits :class:`Serialised` and
declares, in one :class:`JsonLayout` held by its class attribute ``_json``, only what is
*not* the default:

* ``keys``: JSON key renames (field -> key), e.g. ``{"r": "delay"}``;
* ``omit``: fields left out (large or internal data: ``variables``, ``dataset``, ...);
  fields whose name starts with ``_`` are always left out;
* ``omit_none``: fields (or extra keys) left out when their value is None (the key is then
  absent, not ``null``);
* ``convert``: per-field conversions ``f(value, result)``; return :data:`OMIT` to leave the
  key out;
* ``extra``: computed keys after the fields, each an attribute name (a property) or a
  callable ``f(result)`` (:data:`OMIT` leaves the key out);
* ``merge``: fields whose value (a result with ``to_dict``, or a dict) is merged into the
  top level; a merged key never replaces a key of the layout's own (a proof's ``status``
  does not overwrite the result's);
* ``status``: the key of the result's :class:`~krasovskii._status.Status` (default
  ``"status"``, read from the attribute of that name; ``L2GainResult`` says
  ``"answer_status"``), written last with ``"why"``; None for a value that is no answer.

Every value goes through :func:`plain`: numpy arrays and scalars become lists and Python
numbers, complex numbers ``[re, im]``, enums their value, nested results their own
``to_dict()``, tuples lists.  A field annotated ``float``, ``int`` or ``bool`` (or
``Optional`` of one) is coerced to that type, so an integer delay is written ``1.0``
as the hand-written dictionaries did.  The JSON the command line prints is a contract:
keys and values stay as they were (``tests/house/test_result_family.py`` checks the
layouts against their fields).
"""

from __future__ import annotations

import dataclasses
import re
from enum import Enum
from typing import Callable, Mapping, Optional

import numpy as np

__all__ = ["OMIT", "JsonLayout", "Serialised", "serial_dict", "plain", "field_names"]


class _Omit:
    """The sentinel a conversion returns to leave its key out."""

    def __repr__(self):
        return "OMIT"


#: returned by a ``convert`` or ``extra`` function: leave this key out of the dict
OMIT = _Omit()


@dataclasses.dataclass(frozen=True)
class JsonLayout:
    """How a result's fields become its ``to_dict()`` (see the module docstring).

    Parameters
    ----------
    keys : mapping of str to str
        Field name -> JSON key, for the fields whose key differs from their name.
    omit : tuple of str
        Fields left out.
    omit_none : tuple of str
        Fields or extra keys left out when their value is None.
    convert : mapping of str to callable
        Field name -> ``f(value, result)`` giving the JSON value (or :data:`OMIT`).
    extra : mapping of str to str or callable
        JSON key -> an attribute name or ``f(result)``: computed keys, after the fields.
    merge : tuple of str
        Fields whose ``to_dict()`` (or dict) is merged into the top level.
    status : str or None
        The key (and attribute) of the result's Status, written last with ``"why"``.
    """

    keys: Mapping[str, str] = dataclasses.field(default_factory=dict)
    omit: tuple = ()
    omit_none: tuple = ()
    convert: Mapping[str, Callable] = dataclasses.field(default_factory=dict)
    extra: Mapping[str, object] = dataclasses.field(default_factory=dict)
    merge: tuple = ()
    status: Optional[str] = "status"


_DEFAULT = JsonLayout()


def field_names(obj_or_cls) -> tuple:
    """The fields of a dataclass or NamedTuple (class or instance), in order, with their
    annotation strings: ``((name, annotation), ...)``."""
    cls = obj_or_cls if isinstance(obj_or_cls, type) else type(obj_or_cls)
    if dataclasses.is_dataclass(cls):
        return tuple((f.name, f.type if isinstance(f.type, str) else getattr(
            f.type, "__name__", str(f.type))) for f in dataclasses.fields(cls))
    if hasattr(cls, "_fields"):
        ann = getattr(cls, "__annotations__", {})
        return tuple((n, ann.get(n, "") if isinstance(ann.get(n, ""), str)
                      else getattr(ann.get(n), "__name__", "")) for n in cls._fields)
    raise TypeError(f"{cls.__name__}: not a dataclass or NamedTuple")


_OPTIONAL = re.compile(r"^(?:Optional\[(\w+)\]|(\w+) \| None)$")
_COERCE = {"float": float, "int": int, "bool": bool}


def _coerce(value, annotation):
    """``value`` as its annotation's scalar type (``float``, ``Optional[int]``, ...)."""
    if value is None or not annotation:
        return value
    m = _OPTIONAL.match(annotation)
    kind = _COERCE.get((m.group(1) or m.group(2)) if m else annotation)
    if kind is None or isinstance(value, (Enum, str)):
        return value
    try:
        return kind(value)
    except (TypeError, ValueError):
        return value


def plain(value):
    """``value`` as JSON-ready Python data (see the module docstring); the non-finite
    floats stay floats (:func:`krasovskii.to_json` writes them as null)."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, Enum):
        return value.value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, (complex, np.complexfloating)):
        return [float(value.real), float(value.imag)]
    if isinstance(value, np.ndarray):
        if np.iscomplexobj(value):
            return [plain(v) for v in value]
        return value.tolist()
    if isinstance(value, Mapping):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if hasattr(value, "to_dict"):
        return plain(value.to_dict())
    return value


def serial_dict(obj, layout: Optional[JsonLayout] = None) -> dict:
    """The JSON-ready dict of a dataclass or NamedTuple ``obj`` by its ``layout`` (default
    ``type(obj)._json``, else the fields as they are)."""
    lay = layout or getattr(type(obj), "_json", None) or _DEFAULT
    out, merged = {}, []
    for name, annotation in field_names(obj):
        if name.startswith("_") or name in lay.omit:
            continue
        value = getattr(obj, name)
        if name in lay.merge:
            if value is not None:
                merged.append(value)
            continue
        if name in lay.omit_none and value is None:
            continue
        if name in lay.convert:
            value = lay.convert[name](value, obj)
            if value is OMIT:
                continue
        else:
            value = _coerce(value, annotation)
        out[lay.keys.get(name, name)] = plain(value)
    for key, how in lay.extra.items():
        value = getattr(obj, how) if isinstance(how, str) else how(obj)
        if value is OMIT or (value is None and key in lay.omit_none):
            continue
        out[key] = plain(value)
    for m in merged:  # the layout's own keys win
        d = m.to_dict() if hasattr(m, "to_dict") else dict(m)
        for k, v in d.items():
            if k not in out and k not in (lay.status, "why"):
                out[k] = plain(v)
    if lay.status is not None:
        out[lay.status] = plain(getattr(obj, lay.status))
        out["why"] = obj.why
    return out


class Serialised:
    """Mixin of the result family: ``to_dict()`` from the fields by the class's ``_json``
    :class:`JsonLayout`."""

    __slots__ = ()

    def to_dict(self) -> dict:
        """The result as JSON-ready data: its fields (renamed, converted or left out as
        its layout says), computed keys, then ``status`` and ``why``."""
        return serial_dict(self)
