"""Mapping sets: the alignments a robot reads other vocabularies with (docs/interop.md).

A robot that meets a robot of another vendor, or of another version of its
own domain, is offered terms its ontologies do not declare. What it may make
of them is what its own files assert: alignment axioms in its loaded
ontologies, and mapping sets given to it (``--robot-mapping N FILE``,
``agent --mapping FILE``). A mapping set is either

* Turtle (or any RDF format) with OWL or SKOS mapping axioms
  (``owl:equivalentClass``, ``owl:sameAs``, ``skos:exactMatch``,
  ``skos:broadMatch``, ``skos:narrowMatch``, ``rdfs:subClassOf``): only those
  triples are kept, so a mapping file may carry labels and comments too; or
* an SSSOM TSV file (``.sssom.tsv`` or ``.tsv``): the YAML metadata block in
  ``#`` lines (its ``curie_map`` expands the CURIEs) and one mapping per row.
  It is read with the ``csv`` module and PyYAML rather than sssom-py, which
  pulls in pandas and LinkML for what is a tab-separated table here
  (docs/decisions.md).

Every kept triple remembers the relation that asserted it and where (file and
line), so an explanation can say why a term was understood as it was.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from rdflib import Graph, URIRef

from robethichor._errors import InputError

from ._namespaces import OWL, PREFIXES, RDFS, SKOS
from ._parse import _text, file_format, ontology_graph, read_bounded
from ._sparql import scratch

__all__ = ["RELATIONS", "MappingSet", "Row", "load_mappings"]

#: The mapping relations translation uses, with how messages name them.
RELATIONS: dict[URIRef, str] = {
    OWL.equivalentClass: "owl:equivalentClass",
    OWL.sameAs: "owl:sameAs",
    SKOS.exactMatch: "skos:exactMatch",
    RDFS.subClassOf: "rdfs:subClassOf",
    SKOS.broadMatch: "skos:broadMatch",
    SKOS.narrowMatch: "skos:narrowMatch",
}

#: SSSOM predicates read but not used to translate (they say too little to weigh a term).
_LOOSE = {str(SKOS.closeMatch), str(SKOS.relatedMatch), str(OWL.Ontology)}
_SSSOM_PREFIXES = {
    "skos": str(SKOS), "owl": str(OWL), "rdfs": str(RDFS),
    "semapv": "https://w3id.org/semapv/vocab/", "sssom": "https://w3id.org/sssom/",
}
_SSSOM_COLUMNS = ("subject_id", "predicate_id", "object_id")


@dataclass(frozen=True)
class Row:
    """One mapping as its file states it, for ``validate --mapping`` and explanations."""

    subject: str
    predicate: str
    object: str
    via: str
    source: str
    line: int | None

    @property
    def where(self) -> str:
        return self.source if self.line is None else f"{self.source}:{self.line}"


@dataclass
class MappingSet:
    """The alignment triples of one robot's mapping files, with where each was asserted.

    ``graph`` holds only mapping triples (``RELATIONS``); ``rows`` the same
    mappings in file order; ``skipped`` the SSSOM rows not used (a negated
    mapping, a loose predicate) with why, for ``validate --mapping``.
    """

    graph: Graph = field(default_factory=scratch)
    rows: list[Row] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)
    sources: tuple[str, ...] = ()
    _where: dict[tuple[str, str, str], Row] = field(default_factory=dict, repr=False)

    def add(self, row: Row) -> None:
        key = (row.subject, row.predicate, row.object)
        if key not in self._where:
            self._where[key] = row
            self.graph.add((URIRef(row.subject), URIRef(row.predicate), URIRef(row.object)))
        self.rows.append(row)

    def row_for(self, subject: str, predicate: str, obj: str) -> Row | None:
        """The first row that asserted the triple, if one of these files did."""
        return self._where.get((subject, predicate, obj))


def load_mappings(paths: Iterable[str | Path]) -> MappingSet:
    """Read ``paths`` (Turtle/RDF or SSSOM TSV) into one ``MappingSet``.

    A file that is not readable, an SSSOM table without its columns or with
    a CURIE of an undeclared prefix is an ``InputError`` naming file and line.
    """
    mappings = MappingSet()
    sources = []
    for raw in paths:
        path = Path(raw)
        sources.append(str(path))
        if _is_sssom(path):
            _read_sssom(path, mappings)
        else:
            if file_format(path) == "json":
                raise InputError("a mapping set must be Turtle/RDF with OWL or SKOS mapping "
                                 "axioms or an SSSOM TSV file (.sssom.tsv)", source=path)
            _read_rdf(path, mappings)
    mappings.sources = tuple(sources)
    return mappings


def _is_sssom(path: Path) -> bool:
    return path.name.lower().endswith((".sssom.tsv", ".tsv"))


# -- RDF ------------------------------------------------------------------------------


def _read_rdf(path: Path, mappings: MappingSet) -> None:
    graph = ontology_graph(path)
    lines = _text(read_bounded(path), path, "mapping set").splitlines()
    spelled = _spellings(graph)
    for predicate, via in RELATIONS.items():
        for s, o in sorted(graph.subject_objects(predicate)):
            if not isinstance(s, URIRef) or not isinstance(o, URIRef):
                continue  # an OWL restriction (a blank node) is not an alignment
            mappings.add(Row(str(s), str(predicate), str(o), via, str(path),
                             _line_of(lines, spelled(s), spelled(o))))


def _spellings(graph: Graph) -> Callable[[URIRef], tuple[str, ...]]:
    """A function giving the ways a file may write an IRI: ``<iri>`` and ``prefix:local``."""
    namespaces = [(p, str(ns)) for p, ns in graph.namespaces()]

    def spelled(iri: URIRef) -> tuple[str, ...]:
        text = str(iri)
        out = [f"<{text}>"]
        for prefix, ns in namespaces:
            if text.startswith(ns) and len(text) > len(ns):
                out.append(f"{prefix}:{text[len(ns):]}")
        return tuple(out)

    return spelled


def _line_of(lines: Sequence[str], subject: tuple[str, ...], obj: tuple[str, ...]) -> int | None:
    """The 1-based line that writes the object after the subject (a best reading of Turtle)."""
    start = None
    for number, line in enumerate(lines, 1):
        if start is None and any(_mentions(line, s) for s in subject):
            start = number
        if start is not None and any(_mentions(line, o) for o in obj):
            return number
    return start


def _mentions(line: str, spelling: str) -> bool:
    at = line.find(spelling)
    while at >= 0:
        end = at + len(spelling)
        before = line[at - 1] if at else " "
        after = line[end] if end < len(line) else " "
        if not (before.isalnum() or before in "_-:") and not (after.isalnum() or after in "_-"):
            return True
        at = line.find(spelling, at + 1)
    return False


# -- SSSOM TSV ------------------------------------------------------------------------


def _read_sssom(path: Path, mappings: MappingSet) -> None:
    import yaml

    text = _text(read_bounded(path), path, "SSSOM mapping set")
    lines = text.splitlines()
    header = [line[1:] for line in lines if line.startswith("#")]
    first = next((i for i, line in enumerate(lines) if line.strip() and
                  not line.startswith("#")), None)
    if first is None:
        raise InputError("no mapping table: an SSSOM file needs a header row (subject_id, "
                         "predicate_id, object_id, ...) after its # metadata", source=path)
    try:
        metadata = yaml.safe_load("\n".join(header)) if header else {}
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        raise InputError(f"the # metadata block is not YAML: {getattr(error, 'problem', error)}",
                         source=path, line=None if mark is None else mark.line + 1) from None
    if metadata is not None and not isinstance(metadata, dict):
        raise InputError("the # metadata block must be a YAML mapping (curie_map: ...)",
                         source=path, line=1)
    curie_map = dict(_SSSOM_PREFIXES)
    curie_map.update({p: str(ns) for p, ns in PREFIXES})
    declared = (metadata or {}).get("curie_map") or {}
    if not isinstance(declared, dict):
        raise InputError("curie_map must map prefixes to IRIs", source=path)
    curie_map.update({str(k): str(v) for k, v in declared.items()})
    reader = csv.reader(io.StringIO("\n".join(lines[first:])), delimiter="\t")
    columns = next(reader)
    missing = [c for c in _SSSOM_COLUMNS if c not in columns]
    if missing:
        raise InputError(f"the mapping table lacks column(s) {', '.join(missing)} (found: "
                         f"{', '.join(columns) or 'none'})", source=path, line=first + 1)
    at = {name: columns.index(name) for name in columns}
    for offset, cells in enumerate(reader, start=first + 2):
        if not any(c.strip() for c in cells):
            continue
        if len(cells) < len(columns):
            cells = cells + [""] * (len(columns) - len(cells))
        value = {name: cells[i].strip() for name, i in at.items()}
        where = f"{path}:{offset}"
        if value.get("predicate_modifier", "").lower() == "not":
            mappings.skipped.append((where, "a negated mapping (predicate_modifier Not)"))
            continue
        subject, predicate, obj = (_expand(value[c], curie_map, path, offset)
                                   for c in _SSSOM_COLUMNS)
        if URIRef(predicate) not in RELATIONS:
            why = "a loose match, not used to weigh a term" if predicate in _LOOSE else \
                "a predicate translation does not use"
            mappings.skipped.append((where, f"{value['predicate_id']}: {why}"))
            continue
        local = RELATIONS[URIRef(predicate)].split(":", 1)[1]
        mappings.add(Row(subject, predicate, obj, f"sssom:{local}", str(path), offset))


def _expand(curie: str, curie_map: dict[str, str], path: Path, line: int) -> str:
    if not curie:
        raise InputError("an empty identifier in a mapping row", source=path, line=line)
    if curie.startswith(("http://", "https://", "urn:")):
        return curie
    if curie.startswith("<") and curie.endswith(">"):
        return curie[1:-1]
    prefix, sep, local = curie.partition(":")
    if not sep or prefix not in curie_map:
        known = ", ".join(sorted(k for k in curie_map if k not in _SSSOM_PREFIXES)) or "none"
        raise InputError(f"{curie!r}: prefix {prefix!r} is not in the curie_map (declared: "
                         f"{known})", source=path, line=line, term=curie)
    return curie_map[prefix] + local
