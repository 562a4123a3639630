"""Where the bundled ontologies, shapes, rules, queries and examples are.

The files live at the top of the repository (``ontologies/``, ``shapes/``,
``rules/``, ``examples/``), where authors expect them, and the wheel ships them
as ``robethichor/_data/<kind>``. An installed package finds them in
``_data``; an editable install or a checkout falls back to the repository
folders. SPARQL queries are part of the code and live beside it in
``robethichor/ontology/queries``.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["data_dir", "query_path", "QUERIES_DIR"]

_PACKAGE = Path(__file__).resolve().parent
QUERIES_DIR = _PACKAGE / "ontology" / "queries"


def data_dir(kind: str) -> Path:
    """Return the folder of bundled ``kind`` files: ontologies, shapes, rules or examples."""
    if kind not in {"ontologies", "shapes", "rules", "examples"}:
        raise ValueError(f"unknown data kind {kind!r}")
    installed = _PACKAGE / "_data" / kind
    if installed.is_dir():
        return installed
    return _PACKAGE.parent / kind


def query_path(name: str) -> Path:
    """Return the path of the SPARQL query ``name`` (without ``.rq``)."""
    return QUERIES_DIR / f"{name}.rq"
