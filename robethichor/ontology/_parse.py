"""Reading RDF files and in-memory documents with errors that name the source and line.

rdflib's Turtle parser raises ``BadSyntax`` with a 0-based line; JSON-LD
raises ``JSONDecodeError`` with a 1-based one. Both become ``InputError``
(exit 2) so a user sees ``file:line: what is wrong`` and never a traceback.

A ``Document`` is a body held in memory (an upload, say): the loaders read it
exactly as they read a file, so nothing sensitive has to be written to disk
to be loaded.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator
from dataclasses import KW_ONLY, dataclass, field
from pathlib import Path
from urllib.parse import quote

from rdflib import Graph
from rdflib.plugins.parsers.notation3 import BadSyntax

from robethichor._errors import InputError

__all__ = [
    "DOCUMENT_FORMATS",
    "RDF_FORMATS",
    "Document",
    "document_text",
    "file_format",
    "parse_document",
    "parse_rdf",
]

RDF_FORMATS = {".ttl": "turtle", ".jsonld": "json-ld", ".nt": "nt", ".rdf": "xml", ".owl": "xml"}

#: What ``Document.format`` may be: the RDF formats and the paper's JSON.
DOCUMENT_FORMATS = frozenset(RDF_FORMATS.values()) | {"json"}

#: Relative IRIs of an in-memory document resolve under this (rdflib needs a
#: hierarchical base; without one it would use the working directory).
_DOCUMENT_BASE = "https://w3id.org/robethichor/document/"


@dataclass(frozen=True, slots=True)
class Document:
    """A document held in memory: its body, its format and the name errors give it.

    ``format`` is ``"turtle"``, ``"json-ld"`` or ``"json"`` (the paper's JSON;
    also ``"nt"`` or ``"xml"``). ``source`` stands for the file name in every
    message (``"request body"``, say) and, with the loader's ``base``, decides
    the IRIs minted for the paper's JSON. The body is left out of ``repr`` so
    a profile never ends up in a log or a traceback.
    """

    data: bytes | str = field(repr=False)
    _: KW_ONLY
    format: str
    source: str

    def __post_init__(self) -> None:
        if self.format not in DOCUMENT_FORMATS:
            known = ", ".join(sorted(DOCUMENT_FORMATS))
            raise ValueError(f"unknown document format {self.format!r}; expected one of {known}")
        if not isinstance(self.data, bytes | str):
            raise TypeError(f"document data must be bytes or str, not {type(self.data).__name__}")


def document_text(document: Document) -> str:
    """The body as text (UTF-8), or an ``InputError`` naming the document."""
    if isinstance(document.data, str):
        return document.data
    try:
        return document.data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise InputError(f"cannot read document: {error}", source=document.source) from None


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
    with _errors_named(path, fmt, what="file"):
        graph.parse(path, format=fmt)
    return graph


def parse_document(document: Document, *, base: str | None = None,
                   into: Graph | None = None) -> Graph:
    """Parse an in-memory RDF ``document`` into ``into`` or a new graph.

    Relative IRIs resolve under an IRI derived from ``base`` (or, without
    one, from the document's ``source``): deterministic, and never the
    working directory rdflib would otherwise use.
    """
    graph = Graph() if into is None else into
    text = document_text(document)
    public = _DOCUMENT_BASE + quote(base if base is not None else document.source, safe="") + "/"
    with _errors_named(document.source, document.format, what="document"):
        graph.parse(data=text, format=document.format, publicID=public)
    return graph


@contextlib.contextmanager
def _errors_named(source: str | Path, fmt: str, *, what: str) -> Iterator[None]:
    """Turn what rdflib raises for a bad document into an ``InputError`` naming ``source``."""
    try:
        yield
    except Exception as error:  # rdflib raises many types for bad documents
        raise _input_error(error, source, fmt, what) from None


def _input_error(error: Exception, source: str | Path, fmt: str, what: str) -> InputError:
    if isinstance(error, BadSyntax):
        why = getattr(error, "_why", "") or "syntax error"
        line = getattr(error, "lines", None)
        return InputError(
            f"malformed {fmt}: {why}", source=source, line=None if line is None else line + 1
        )
    if isinstance(error, json.JSONDecodeError):
        return InputError(f"malformed JSON-LD: {error.msg}", source=source, line=error.lineno)
    if isinstance(error, OSError | UnicodeDecodeError):
        return InputError(f"cannot read {what}: {error}", source=source)
    return InputError(f"malformed {fmt}: {error}", source=source)
