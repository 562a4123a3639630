"""What the agent's views answer: JSON objects.

``Agent``'s views (``health``, ``negotiations``, a record's ``to_json``...)
return plain JSON, which the connector's pydantic models (``_schemas``) read
and check field by field, and which the records file stores as it is.
"""

from __future__ import annotations

from typing import Any, TypeAlias

__all__ = ["JsonObject"]

#: A JSON object. Any: a JSON value may be of any of JSON's types; each answer's
#: fields are typed by its model in ``_schemas``.
JsonObject: TypeAlias = dict[str, Any]
