"""The offline catalog: which local file stands for an ontology IRI or a JSON-LD context.

Nothing robethichor loads ever reaches the network or a file the user did not
name. An ``owl:imports`` or a JSON-LD ``@context`` names a document by IRI, so
the loaders look that IRI up here instead of fetching it:

* the **bundled catalog** maps every bundled ontology's IRI and version IRI
  (``https://w3id.org/robethichor/paper``, ``…/paper/0.1.0``, ``…/core``, ...)
  to its file, read from the ``owl:Ontology`` header of each file in
  ``ontologies/`` (so it cannot drift from the files), and the bundled JSON-LD
  contexts (``robethichor/ontology/contexts/<name>.jsonld``) to their IRI
  ``https://w3id.org/robethichor/<name>.jsonld``;
* a **catalog file** ``catalog-v001.xml`` beside an ontology, the OASIS XML
  catalog that Protégé and the OWL API write (``<uri name="IRI" uri="file"/>``,
  possibly inside ``<group xml:base="...">``), maps further IRIs to local
  files, relative to the catalog; an ontology authored in Protégé therefore
  loads unchanged.

``resolve_imports`` follows ``owl:imports`` transitively with these, plus
plain local files (an import of ``<paper.ttl>`` resolves relative to the
importing file, as rdflib resolves any relative IRI). An import that none of
them resolves is an ``InputError`` naming the import and the importing file:
a missing module must never silently become a smaller domain. JSON-LD
contexts are resolved from the bundled catalog only, because an uploaded
document must not be able to make the agent read any other file.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from urllib.parse import unquote, urljoin, urlsplit

import defusedxml
import defusedxml.ElementTree as SafeET
from rdflib import Graph, URIRef
from rdflib.namespace import OWL, RDF

from robethichor._errors import InputError
from robethichor._resources import data_dir

from ._parse import bundled_contexts, file_format, ontology_graph, parse_rdf, read_bounded

__all__ = [
    "CATALOG_FILE",
    "Catalog",
    "bundled_catalog",
    "bundled_ontology_paths",
    "catalog_beside",
    "read_catalog",
    "resolve_imports",
]

#: The file name Protégé and the OWL API look for beside an ontology.
CATALOG_FILE = "catalog-v001.xml"

_OASIS = "urn:oasis:names:tc:entity:xmlns:xml:catalog"
_XML_BASE = "{http://www.w3.org/XML/1998/namespace}base"
#: How many catalogs ``nextCatalog`` may chain (a loop must not hang a load).
_MAX_CATALOGS = 16


def _key(iri: str) -> str:
    """IRIs compare without a trailing ``#`` (``…/paper#`` and ``…/paper`` are one ontology)."""
    return iri[:-1] if iri.endswith("#") else iri


@dataclass(frozen=True)
class Catalog:
    """IRI -> local file, for ontologies (``ontologies``) and JSON-LD contexts (``contexts``).

    ``sources`` names the catalog files it was read from (empty for the
    bundled one). ``merged`` puts another catalog in front of this one, so
    an author's entry wins over a bundled one of the same IRI.
    """

    ontologies: Mapping[str, Path] = field(default_factory=dict)
    contexts: Mapping[str, Path] = field(default_factory=dict)
    sources: tuple[str, ...] = ()

    def resolve(self, iri: str) -> Path | None:
        """The local file that stands for ontology ``iri``, or None."""
        return self.ontologies.get(_key(str(iri)))

    def merged(self, front: Catalog) -> Catalog:
        """This catalog with ``front``'s entries taking precedence."""
        return Catalog(
            ontologies={**self.ontologies, **front.ontologies},
            contexts={**self.contexts, **front.contexts},
            sources=(*front.sources, *self.sources),
        )


def _ontology_iris(path: Path) -> list[str]:
    """The ontology IRI and version IRIs a file declares (its ``owl:Ontology`` header)."""
    graph = parse_rdf(path, file_format(path))
    iris: list[str] = []
    for ontology in graph.subjects(RDF.type, OWL.Ontology):
        if isinstance(ontology, URIRef):
            iris.append(str(ontology))
            iris += [str(v) for v in graph.objects(ontology, OWL.versionIRI)]
    return iris


def bundled_ontology_paths() -> list[Path]:
    """core.ttl first, then every other bundled ontology."""
    folder = data_dir("ontologies")
    core = folder / "core.ttl"
    return [core, *sorted(p for p in folder.glob("*.ttl") if p != core)]


@lru_cache(maxsize=1)
def bundled_catalog() -> Catalog:
    """The bundled ontologies and JSON-LD contexts, by IRI (read from the files themselves).

    The contexts are the parser's own table (``_parse.bundled_contexts``):
    the parser inlines them, and this catalog shows them beside the ontologies.
    """
    ontologies: dict[str, Path] = {}
    for path in bundled_ontology_paths():
        for iri in _ontology_iris(path):
            ontologies.setdefault(_key(iri), path.resolve())
    return Catalog(ontologies=ontologies, contexts=dict(bundled_contexts()))


def _local_file(uri: str, base: str) -> Path | None:
    """``uri`` (absolute, or relative to ``base``) as a local path, or None when not a file."""
    absolute = urljoin(base, uri)
    parts = urlsplit(absolute)
    if parts.scheme != "file" or parts.netloc not in ("", "localhost"):
        return None
    return Path(unquote(parts.path))


def read_catalog(path: str | Path) -> Catalog:
    """Read an OASIS XML catalog (Protégé's ``catalog-v001.xml``) into a ``Catalog``.

    Understood: ``uri`` entries (``name`` -> ``uri``), ``group`` with
    ``xml:base``, and ``nextCatalog`` (chained, at most 16 catalogs). The XML
    may carry no DTD (``defusedxml`` refuses one), so a catalog can expand no
    entity and fetch nothing. Entries whose target is not a local file are
    ignored: a catalog redirects to files, never to the web.
    """
    entries: dict[str, Path] = {}
    sources: list[str] = []
    pending = [Path(path)]
    while pending:
        current = pending.pop(0).resolve()
        if str(current) in sources:
            continue
        if len(sources) >= _MAX_CATALOGS:
            raise InputError(f"more than {_MAX_CATALOGS} chained catalogs", source=current)
        sources.append(str(current))
        root = _parse_catalog_xml(current)
        base = current.as_uri()
        _walk_catalog(root, base, entries, pending)
    return Catalog(ontologies=entries, sources=tuple(sources))


def _parse_catalog_xml(path: Path) -> ET.Element:
    data = read_bounded(path)
    try:
        root: ET.Element = SafeET.fromstring(data, forbid_dtd=True)  # defusedxml: untyped
        return root
    except defusedxml.DefusedXmlException as error:
        raise InputError(f"catalog refused: {error}", source=path) from None
    except ET.ParseError as error:
        line = error.position[0] if error.position else None
        raise InputError(f"malformed XML catalog: {error}", source=path, line=line) from None


def _walk_catalog(element: ET.Element, base: str, entries: dict[str, Path],
                  pending: list[Path]) -> None:
    base = urljoin(base, element.get(_XML_BASE, ""))
    for child in element:
        tag = child.tag.split("}", 1)[-1] if isinstance(child.tag, str) else ""
        if tag == "group":
            _walk_catalog(child, base, entries, pending)
        elif tag == "uri":
            name, target = child.get("name"), child.get("uri")
            if not name or not target:
                continue
            local = _local_file(target, urljoin(base, child.get(_XML_BASE, "")))
            if local is not None:
                entries.setdefault(_key(name), local)
        elif tag == "nextCatalog":
            target = child.get("catalog")
            local = None if not target else _local_file(target, base)
            if local is not None:
                pending.append(local)


def catalog_beside(path: str | Path) -> Catalog:
    """The bundled catalog, with ``catalog-v001.xml`` beside ``path`` (if any) in front."""
    folder = Path(path).resolve().parent
    candidate = folder / CATALOG_FILE
    if candidate.is_file():
        return bundled_catalog().merged(read_catalog(candidate))
    return bundled_catalog()


def _imports_of(graph: Graph) -> list[str]:
    return sorted({str(o) for o in graph.objects(None, OWL.imports) if isinstance(o, URIRef)})


def resolve_imports(
    roots: Iterable[str | Path],
    *,
    parse: Callable[[Path], Graph] = ontology_graph,
    catalog: Catalog | None = None,
) -> list[Path]:
    """Every file the ontologies ``roots`` import, transitively, in a stable order.

    ``parse(path)`` returns the rdflib graph of one file (default:
    ``_parse.ontology_graph``, cached per file and modification time). Each
    import is looked up in ``catalog`` (default: the catalog beside the
    importing file, i.e. its ``catalog-v001.xml`` in front of the
    bundled one), then taken as a local file relative to the importing file.
    The roots themselves are not in the result; a file imported twice
    appears once. Raises ``InputError`` naming the import and the importing
    file when neither resolves it; nothing is ever fetched.
    """
    seen = {Path(r).resolve() for r in roots}
    queue = [Path(r).resolve() for r in roots]
    found: list[Path] = []
    while queue:
        current = queue.pop(0)
        lookup = catalog if catalog is not None else catalog_beside(current)
        for iri in _imports_of(parse(current)):
            target = lookup.resolve(iri)
            if target is None:
                local = _local_file(iri, current.as_uri())
                target = local if local is not None and local.is_file() else None
            if target is None:
                raise InputError(
                    f"cannot resolve owl:imports <{iri}>: it is neither a bundled ontology, "
                    f"nor listed in a {CATALOG_FILE} beside the file, nor a local file; "
                    "robethichor never fetches imports from the network (add "
                    f'<uri name="{iri}" uri="FILE"/> to {CATALOG_FILE}, or import the file '
                    "by its relative path)",
                    source=current,
                    term=iri,
                )
            if not target.is_file():
                raise InputError(
                    f"owl:imports <{iri}> maps to {target}, which does not exist",
                    source=current,
                    term=iri,
                )
            target = target.resolve()
            if target not in seen:
                seen.add(target)
                found.append(target)
                queue.append(target)
    return found
