"""Reading RDF files and in-memory documents: offline, bounded, errors naming source and line.

Whatever the format, a loader reads the named input and nothing else:

* **Size.** At most ``MAX_INPUT_BYTES`` are read from a file (``/dev/zero`` or
  an endless pipe ends in an error, not a ``MemoryError``); a ``Document``
  is held to the same limit.
* **No network, no other file.** A JSON-LD ``@context`` or ``@import`` that
  names a document (a URL, ``file:``, or a relative reference) is replaced by
  the bundled copy when one of ``contexts/`` stands for it
  (``bundled_contexts``, which the offline catalog ``_catalog`` hands on),
  and refused otherwise; rdflib's JSON-LD parser, which would fetch it, only ever
  sees inline contexts. RDF/XML with a DTD is refused before rdflib sees it
  (``defusedxml``): no entity expansion ("billion laughs"), no external
  entity -- except the plain namespace entities Protégé and the OWL API
  write (``<!ENTITY owl "http://...#">``), expanded as text within the size
  limit. Turtle and N-Triples have no way to include anything.
* **Depth and numbers.** JSON nested deeper than ``_json.MAX_DEPTH`` levels and
  integers longer than Python's 4,300-digit conversion limit are refused by
  name; a parser that still runs out of stack is reported as too deeply
  nested. Time is bounded by these: with no I/O beyond the bounded read and
  no expansion, parsing is linear in the input.

rdflib's Turtle parser raises ``BadSyntax`` with a 0-based line; JSON raises
``JSONDecodeError`` with a 1-based one; expat gives a line too. All become
``InputError`` (exit 2, HTTP 400/422) so a user sees ``file:line: what is
wrong`` and never a traceback.

A ``Document`` is a body held in memory (an upload, say): the loaders read it
exactly as they read a file, so nothing sensitive has to be written to disk
to be loaded.

Ontology files, read many times per process (every load of a domain, the
prefixes of its files, the imports they follow), are parsed once per
modification (``ontology_graph``). Turtle is read by oxigraph's parser (Rust,
several times faster than rdflib's, issue 20); a file it refuses is read again by
rdflib's, whose errors this module turns into messages, so a bad file's message and
a lenient reading rdflib allows stay as they were. This module imports nothing else
of ``robethichor.ontology`` but the term conversion of ``_sparql`` and the strict JSON
reader of ``_json``: the catalog, the validator and the domain loader all build on it.
"""

from __future__ import annotations

import contextlib
import difflib
import io
import json
import logging
import re
import warnings
import xml.sax
from collections.abc import Iterator
from dataclasses import KW_ONLY, dataclass, field
from functools import lru_cache
from pathlib import Path
from urllib.parse import quote
from xml.sax.handler import ContentHandler

import defusedxml
import pyoxigraph as ox
from defusedxml.expatreader import create_parser
from rdflib import Graph, Literal

from robethichor._errors import InputError
from robethichor._limits import MAX_INPUT_BYTES, read_bounded, regular_file

from ._engines import (
    ILL_TYPED_LOGGER,
    ILL_TYPED_MESSAGE,
    UNBOUND_PREFIX,
    WEIRD_BOOLEAN,
    syntax_problem,
)
from ._json import load_json, other_format_hint
from ._sparql import rdflib_triples

__all__ = [
    "DOCUMENT_FORMATS",
    "MAX_INPUT_BYTES",
    "RDF_FORMATS",
    "Document",
    "RefusedReference",
    "bundled_contexts",
    "document_text",
    "file_format",
    "ontology_graph",
    "parse_bytes",
    "parse_document",
    "parse_rdf",
    "read_bounded",
]

RDF_FORMATS = {".ttl": "turtle", ".jsonld": "json-ld", ".nt": "nt", ".rdf": "xml", ".owl": "xml"}

#: What ``Document.format`` may be: the RDF formats and the paper's JSON.
DOCUMENT_FORMATS = frozenset(RDF_FORMATS.values()) | {"json"}

#: Relative IRIs of an in-memory document resolve under this (rdflib needs a
#: hierarchical base; without one it would use the working directory).
_DOCUMENT_BASE = "https://w3id.org/robethichor/document/"

#: The bundled JSON-LD contexts: ``contexts/<name>.jsonld`` is ``<_CONTEXT_BASE><name>.jsonld``.
_CONTEXTS_DIR = Path(__file__).resolve().parent / "contexts"
_CONTEXT_BASE = "https://w3id.org/robethichor/"


class _IllTypedLiterals(logging.Filter):
    """Drop rdflib's warning, with its traceback, for a literal its lexical form does not fit.

    rdflib logs ``"1e400"^^xsd:integer`` at WARNING with the ``ValueError``'s
    traceback, which an unconfigured process prints on stderr, and warns
    (``UserWarning``) of a boolean such as ``"maybe"``. Both literals are kept
    as ill-typed, and ``_ill_typed`` refuses them with a message naming the
    file and the term: the traceback would tell the user nothing more. Only
    these records are dropped; rdflib's other warnings pass.
    """

    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.msg).startswith(ILL_TYPED_MESSAGE)


logging.getLogger(ILL_TYPED_LOGGER).addFilter(_IllTypedLiterals())
warnings.filterwarnings("ignore", message=WEIRD_BOOLEAN, category=UserWarning, module="rdflib")


class RefusedReference(InputError):
    """A document names another document to load (a JSON-LD context, a DTD): refused.

    Exit 2 like any unreadable input; over REST it is a 422, since the body
    was read and understood, and what it asks for is what is refused.
    """

    http_status = 422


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


def _text(data: bytes | str, source: str | Path, what: str) -> str:
    if isinstance(data, str):
        return data
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise InputError(f"cannot read {what}: not UTF-8 ({error.reason} at byte "
                         f"{error.start})", source=source) from None


def document_text(document: Document) -> str:
    """The body as text (UTF-8), or an ``InputError`` naming the document."""
    _check_size(document.data, document.source)
    return _text(document.data, document.source, "document")


def _check_size(data: bytes | str, source: str) -> None:
    size = len(data) if isinstance(data, bytes) else len(data.encode("utf-8", "replace"))
    if size > MAX_INPUT_BYTES:
        raise InputError(f"larger than {MAX_INPUT_BYTES} bytes, the limit for one input",
                         source=source)
    if not (data.strip() if isinstance(data, bytes) else data.strip()):
        raise InputError("the document is empty", source=source)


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
    head = read_bounded(path)[:4096].decode("utf-8", "replace").lstrip()
    if head[:1] in "{[":
        return "json-ld" if '"@context"' in head or '"@id"' in head else "json"
    if head.startswith("<?xml") or head.startswith("<rdf:RDF"):
        return "xml"
    return "turtle"


def _offline_jsonld(text: str, source: str | Path) -> str:
    """The JSON-LD ``text`` with every referenced context inlined from the offline catalog.

    A ``@context`` (or a context's ``@import``) given as a string names a
    document: it is replaced by the bundled copy when ``bundled_contexts``
    has it, and refused otherwise, whether it is a URL, a ``file:`` IRI or a
    relative reference, so rdflib never fetches or reads anything.
    """
    data = load_json(text, source)
    stack: list[object] = [data]
    while stack:
        node = stack.pop()
        if isinstance(node, list):
            stack.extend(node)
            continue
        if not isinstance(node, dict):
            continue
        if "@context" in node:
            node["@context"] = _inline_context(node["@context"], source)
        stack.extend(node.values())
    return json.dumps(data)


def _inline_context(value: object, source: str | Path) -> object:
    if isinstance(value, str):
        return _bundled_context(value, source)
    if isinstance(value, list):
        return [_inline_context(v, source) for v in value]
    if isinstance(value, dict) and "@import" in value:
        imported = value["@import"]
        if not isinstance(imported, str):
            raise InputError("JSON-LD @import must name a context", source=source)
        merged = _bundled_context(imported, source)
        if not isinstance(merged, dict):
            raise InputError(f"JSON-LD @import {imported!r} is not a single context",
                             source=source, term=imported)
        rest = {k: v for k, v in value.items() if k != "@import"}
        return {**merged, **rest}
    return value


@lru_cache(maxsize=1)
def bundled_contexts() -> dict[str, Path]:
    """Context IRI -> bundled file, for every ``contexts/*.jsonld`` (read from the folder)."""
    return {f"{_CONTEXT_BASE}{path.name}": path.resolve()
            for path in sorted(_CONTEXTS_DIR.glob("*.jsonld"))}


def _bundled_context(iri: str, source: str | Path) -> object:
    path = bundled_contexts().get(iri)
    if path is None:
        known = ", ".join(sorted(bundled_contexts())) or "none"
        raise RefusedReference(
            f"JSON-LD context {iri!r} is not in the offline catalog (bundled contexts: "
            f"{known}); robethichor never fetches a context from the network or reads it "
            "from another file: put the context inline in the document",
            source=source,
            term=iri,
        )
    bundled = json.loads(path.read_text(encoding="utf-8"))
    return bundled.get("@context", bundled) if isinstance(bundled, dict) else bundled


# -- RDF/XML ------------------------------------------------------------------------


#: A DOCTYPE whose internal subset declares only plain entities, as Protégé and the OWL
#: API write them (``<!ENTITY owl "http://www.w3.org/2002/07/owl#" >``).
_DOCTYPE = re.compile(rb"<!DOCTYPE\s+[\w:.-]+\s*\[(?P<subset>.*?)\]\s*>", re.S)
_PLAIN_ENTITY = re.compile(rb"<!ENTITY\s+(?P<name>[A-Za-z_][\w.-]*)\s+"
                           rb"(?P<q>[\"'])(?P<value>[^&%<\"']*)(?P=q)\s*>")
_COMMENT = re.compile(rb"<!--.*?-->", re.S)


def _expand_plain_entities(data: bytes, source: str | Path) -> bytes:
    """RDF/XML with Protégé's namespace entities expanded by text, the DOCTYPE removed.

    Only a DOCTYPE whose internal subset declares plain entities -- a name
    and a literal value with no entity reference, no parameter entity, no
    ``SYSTEM`` or ``PUBLIC`` -- is accepted, and the expanded document is held
    to ``MAX_INPUT_BYTES``: no nesting means no exponential expansion, and no
    external identifier means nothing else is read. Anything else in a DTD is
    refused by ``_refuse_dtd``.
    """
    match = _DOCTYPE.search(data[:65536])
    if match is None:
        return data
    subset = _COMMENT.sub(b"", match.group("subset"))
    entities = {m.group("name"): m.group("value") for m in _PLAIN_ENTITY.finditer(subset)}
    if _PLAIN_ENTITY.sub(b"", subset).strip():
        return data  # something other than plain entities: _refuse_dtd says what
    body = data[:match.start()] + data[match.end():]
    if not entities:
        return body
    names = b"|".join(re.escape(n) for n in entities)
    pattern = re.compile(rb"&(" + names + rb");")
    uses = len(pattern.findall(body))
    longest = max(len(v) for v in entities.values())
    if len(body) + uses * longest > MAX_INPUT_BYTES:
        raise RefusedReference(
            f"RDF/XML whose entities expand beyond {MAX_INPUT_BYTES} bytes is refused",
            source=source)
    return pattern.sub(lambda m: entities[m.group(1)], body)


def _refuse_dtd(data: bytes, source: str | Path) -> None:
    """Refuse RDF/XML with a DTD, entities or external references before rdflib reads it."""
    parser = create_parser(forbid_dtd=True, forbid_entities=True, forbid_external=True)
    parser.setContentHandler(ContentHandler())
    try:
        parser.parse(io.BytesIO(data))
    except defusedxml.DefusedXmlException as error:
        raise RefusedReference(
            f"RDF/XML with a DTD is refused ({type(error).__name__}) unless it only declares "
            "plain entities (as Protégé writes them): nested entities could expand without "
            "bound, and external ones read other files",
            source=source,
        ) from None
    except xml.sax.SAXParseException as error:
        raise InputError(f"malformed RDF/XML: {error.getMessage()}", source=source,
                         line=error.getLineNumber()) from None


# -- parsing ------------------------------------------------------------------------


def _parse_into(graph: Graph, data: bytes | str, fmt: str, *, source: str | Path,
                public: str, what: str) -> None:
    if fmt == "xml":
        raw = _expand_plain_entities(
            data.encode("utf-8") if isinstance(data, str) else data, source)
        _refuse_dtd(raw, source)
        data = raw
    text = _text(data, source, what)
    if fmt == "json-ld":
        text = _offline_jsonld(text, source)
    with _errors_named(source, fmt, what=what):
        if not (fmt == "turtle" and _native_turtle(graph, text, public)):
            graph.parse(data=text, format=fmt, publicID=public)
    _ill_typed(graph, source)


def _native_turtle(graph: Graph, text: str, public: str) -> bool:
    """Read Turtle ``text`` into ``graph`` with oxigraph's parser; False if it refuses it.

    Every triple is read before the first is added, so a refused file (or one with a
    literal its datatype cannot read) leaves ``graph`` as it was for rdflib to read and
    name the error; the prefixes are bound as rdflib's Turtle parser binds them. Nesting
    is no error here (rdflib's parser recursed and gave up at a few hundred levels): a
    deep document is bounded by the triple cap like any other.
    """
    parser = ox.parse(text, ox.RdfFormat.TURTLE, base_iri=public, rename_blank_nodes=True)
    try:
        triples = rdflib_triples(parser)
    except (SyntaxError, ValueError):
        return False
    if any(type(o) is Literal and o.ill_typed for _s, _p, o in triples):
        return False  # rdflib names it (a too long integer, a bad date) as it always has
    add = graph.add
    for triple in triples:
        add(triple)
    for prefix, namespace in parser.prefixes.items():
        graph.bind(prefix, namespace)
    return True


_XSD = "http://www.w3.org/2001/XMLSchema#"


def _ill_typed(graph: Graph, source: str | Path) -> None:
    """Refuse a literal whose lexical form its datatype cannot read (``"1e400"^^xsd:integer``).

    rdflib keeps such a literal with no value; SHACL would report some of them
    (a datatype the shapes constrain) and let the others through. An input
    error names the file, the term and the value instead.
    """
    for subject, predicate, value in graph:
        if isinstance(value, Literal) and value.ill_typed:
            datatype = str(value.datatype).replace(_XSD, "xsd:")
            lexical = str(value) if len(str(value)) <= 40 else str(value)[:40] + "..."
            what = (f"{lexical!r} is not a valid {datatype}" if datatype != "xsd:boolean"
                    else "an xsd:boolean other than true, false, 1 or 0")  # rdflib rewrote it
            raise InputError(f"{what} (the value of <{predicate}> on <{subject}>)",
                             source=source, term=lexical)


def parse_bytes(data: bytes | str, fmt: str, *, source: str | Path, public: str,
                into: Graph | None = None) -> Graph:
    """Parse ``data`` (read with ``read_bounded``) named ``source``, relative to ``public``."""
    graph = Graph() if into is None else into
    _parse_into(graph, data, fmt, source=source, public=public, what="file")
    return graph


def parse_rdf(path: Path, fmt: str, *, into: Graph | None = None) -> Graph:
    """Parse ``path`` (Turtle, JSON-LD, ...) into ``into`` or a new graph (offline, bounded)."""
    graph = Graph() if into is None else into
    data = read_bounded(path)
    _parse_into(graph, data, fmt, source=path, public=Path(path).resolve().as_uri(),
                what="file")
    return graph


def parse_document(document: Document, *, base: str | None = None,
                   into: Graph | None = None) -> Graph:
    """Parse an in-memory RDF ``document`` into ``into`` or a new graph.

    Relative IRIs resolve under an IRI derived from ``base`` (or, without
    one, from the document's ``source``): deterministic, and never the
    working directory rdflib would otherwise use.
    """
    graph = Graph() if into is None else into
    _check_size(document.data, document.source)
    public = _DOCUMENT_BASE + quote(base if base is not None else document.source, safe="") + "/"
    _parse_into(graph, document.data, document.format, source=document.source, public=public,
                what="document")
    return graph


@lru_cache(maxsize=64)
def _parsed(path: Path, mtime_ns: int, fmt: str) -> Graph:
    """Parse an ontology file once per modification (never mutate the result)."""
    return parse_rdf(path, fmt)


def ontology_graph(path: Path) -> Graph:
    """The graph of ontology file ``path``, parsed once per modification (read-only)."""
    regular_file(path)
    fmt = file_format(path)
    return _parsed(path.resolve(), path.stat().st_mtime_ns, fmt)


@contextlib.contextmanager
def _errors_named(source: str | Path, fmt: str, *, what: str) -> Iterator[None]:
    """Turn what rdflib raises for a bad document into an ``InputError`` naming ``source``."""
    try:
        yield
    except InputError:
        raise
    except RecursionError:
        raise InputError(f"malformed {fmt}: nested too deeply to read", source=source) from None
    except Exception as error:  # rdflib raises many types for bad documents
        raise _input_error(error, source, fmt, what) from None


def _prefix_hint(why: str, text: str) -> str:
    """``: did you mean museum:?`` for an unbound prefix close to one the file declares."""
    unbound = UNBOUND_PREFIX.match(why)
    if unbound is None:
        return ""
    declared = re.findall(r"(?im)^\s*@?prefix\s+([\w.-]*):", text)
    close = difflib.get_close_matches(unbound.group(1), declared, n=1, cutoff=0.6)
    return f": did you mean {close[0]}:?" if close else ": declare it with @prefix"


def _input_error(error: Exception, source: str | Path, fmt: str, what: str) -> InputError:
    problem = syntax_problem(error)
    if problem is not None:
        why = problem.why + _prefix_hint(problem.why, problem.text)
        if fmt == "turtle":
            why += other_format_hint(problem.text, expected="Turtle")
        return InputError(f"malformed {fmt}: {why}", source=source, line=problem.line)
    if isinstance(error, json.JSONDecodeError):
        hint = other_format_hint(error.doc, expected="JSON")
        return InputError(f"malformed JSON-LD: {error.msg}{hint}", source=source,
                          line=error.lineno)
    if isinstance(error, OSError | UnicodeDecodeError):
        return InputError(f"cannot read {what}: {error}", source=source)
    text = str(error)
    if len(text) > 300:
        text = text[:300] + "..."
    return InputError(f"malformed {fmt}: {text}", source=source)
