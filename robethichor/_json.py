"""The JSON documents the library writes: one type for every ``to_json``/``as_json``.

``JsonOut`` is what ``json.dumps`` takes. Its containers are the read-only
``Sequence`` and ``Mapping``, so a ``list[str]``, a ``tuple[int, ...]`` or a
``dict[str, float]`` already is one (``list`` and ``dict`` are invariant and
would refuse them); ``JsonObject`` is the ``dict`` a ``to_json`` returns, so its
caller may still add a key before it writes it. What the library *reads* is
``object`` narrowed with ``isinstance`` where it is checked, never this type.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TypeAlias

__all__ = ["JsonObject", "JsonOut"]

#: A JSON value as the library writes it.
JsonOut: TypeAlias = (
    "str | int | float | bool | None | Sequence[JsonOut] | Mapping[str, JsonOut]")
#: A JSON object as a ``to_json`` returns it.
JsonObject: TypeAlias = dict[str, JsonOut]
