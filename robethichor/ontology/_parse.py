"""Reading RDF files with errors that name the file and line.

rdflib's Turtle parser raises ``BadSyntax`` with a 0-based line; JSON-LD
raises ``JSONDecodeError`` with a 1-based one. Both become ``InputError``
(exit 2) so a user sees ``file:line: what is wrong`` and never a traceback.
"""

from __future__ import annotations

import json
from pathlib import Path

from rdflib import Graph
from rdflib.plugins.parsers.notation3 import BadSyntax

from robethichor._errors import InputError

__all__ = ["RDF_FORMATS", "file_format", "parse_rdf"]

RDF_FORMATS = {".ttl": "turtle", ".jsonld": "json-ld", ".nt": "nt", ".rdf": "xml", ".owl": "xml"}


def file_format(path: Path) -> str:
    """``"json"`` for RobEthiChor-ROS JSON, else the rdflib format of ``path``.

    The extension decides; an unknown extension is sniffed from the first
    character (``{`` or ``[`` is JSON-LD when it has ``@context``, else ROS JSON).
    """
    suffix = path.suffix.lower()
    if suffix == ".json":
        return "json"
    if suffix in RDF_FORMATS:
        return RDF_FORMATS[suffix]
    try:
        head = path.read_text(encoding="utf-8")[:4096].lstrip()
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(f"cannot read file: {error}", source=path) from None
    if head[:1] in "{[":
        return "json-ld" if '"@context"' in head or '"@id"' in head else "json"
    return "turtle"


def parse_rdf(path: Path, fmt: str, *, into: Graph | None = None) -> Graph:
    """Parse ``path`` (Turtle, JSON-LD, ...) into ``into`` or a new graph."""
    graph = Graph() if into is None else into
    if not path.is_file():
        raise InputError("no such file", source=path)
    try:
        graph.parse(path, format=fmt)
    except BadSyntax as error:
        why = getattr(error, "_why", "") or "syntax error"
        line = getattr(error, "lines", None)
        raise InputError(
            f"malformed {fmt}: {why}", source=path, line=None if line is None else line + 1
        ) from None
    except json.JSONDecodeError as error:
        message = f"malformed JSON-LD: {error.msg}"
        raise InputError(message, source=path, line=error.lineno) from None
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(f"cannot read file: {error}", source=path) from None
    except Exception as error:  # rdflib raises many types for bad documents
        raise InputError(f"malformed {fmt}: {error}", source=path) from None
    return graph
