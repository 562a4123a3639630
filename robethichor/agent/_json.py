"""What the agent's views answer: JSON objects that are read back.

``Agent``'s views (``health``, ``negotiations``, a record's ``to_json``...)
return plain JSON, which the connector's pydantic models (``_schemas``) check
field by field, the companion app reads and indexes, and the records file
stores as it is. Unlike ``robethichor._json.JsonObject`` (the documents the
library only writes, typed ``JsonOut`` all the way down), a view is read back
by its callers, key by key, so its values stay untyped here and each answer is
typed by its model instead.
"""

from __future__ import annotations

from typing import Any, TypeAlias

__all__ = ["JsonView"]

#: A view's JSON object; each answer's fields are typed by its model in ``_schemas``.
JsonView: TypeAlias = dict[str, Any]  # Any: JSON values of any type, which the callers index
