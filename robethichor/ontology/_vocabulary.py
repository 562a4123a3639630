"""A closed vocabulary for the project's own namespaces, generated from the loaded ontologies.

SHACL checks the shape of what a document says, but an RDF predicate nobody
declared is simply another predicate: ``re:hasContextProfil`` (one letter
short) validates, and the profile then has no context profile at all. In the
namespaces robethichor owns -- ``re:``, ``paper:``, ``air:``, ``hos:`` -- every
term is declared by an ontology, so a term there that no loaded ontology (nor
the document itself) declares can only be a typo. This check lists them,
each with the closest declared term of the same kind ("did you mean
re:hasContextProfile?").

What counts as declared is read from the graphs, never from a list kept
here: every IRI that is the subject of a triple of the domain graph or of
the document. What is checked is every predicate and every class position
(the object of ``rdf:type``, ``rdfs:subClassOf``, ``re:forContextClass``,
``re:condition``, ``re:impliesContextClass``) in those namespaces.
Individuals, such as a disposition named by a grade, are left to SHACL,
which reports an unknown one as a warning (RobEthiChor-ROS compatibility).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from functools import lru_cache

from rdflib import Graph, URIRef

from ._namespaces import AIR, HOS, OWL, PAPER, RDF, RDFS, RE
from ._report import Violation

__all__ = ["CLOSED_NAMESPACES", "CONSTRAINT", "undeclared_terms"]

#: The namespaces whose every term a loaded ontology declares.
CLOSED_NAMESPACES = (str(RE), str(PAPER), str(AIR), str(HOS))

#: The ``Violation.constraint`` of this check's results.
CONSTRAINT = "ClosedVocabularyConstraint"

_CLASS_POSITIONS = (RDF.type, RDFS.subClassOf, RE.forContextClass, RE.condition,
                    RE.impliesContextClass)
_PROPERTY_TYPES = (RDF.Property, OWL.ObjectProperty, OWL.DatatypeProperty,
                   OWL.AnnotationProperty)


def _closed(term: object) -> bool:
    return isinstance(term, URIRef) and str(term).startswith(CLOSED_NAMESPACES)


@lru_cache(maxsize=16)
def _declared(domain_graph: Graph) -> tuple[frozenset[str], tuple[str, ...], tuple[str, ...]]:
    """Declared terms of ``domain_graph``: all, properties, classes (cached per graph)."""
    subjects = frozenset(str(s) for s in domain_graph.subjects() if _closed(s))
    properties = {str(s) for t in _PROPERTY_TYPES for s in domain_graph.subjects(RDF.type, t)}
    properties |= {str(s) for s in domain_graph.subjects(RDFS.subPropertyOf) if _closed(s)}
    classes = {str(s) for s in domain_graph.subjects(RDF.type, OWL.Class)}
    classes |= {str(s) for s in domain_graph.subjects(RDFS.subClassOf) if _closed(s)}
    return (subjects, tuple(sorted(p for p in properties if p in subjects)),
            tuple(sorted(c for c in classes if c in subjects)))


def _short(iri: str) -> str:
    for namespace, prefix in ((RE, "re:"), (PAPER, "paper:"), (AIR, "air:"), (HOS, "hos:")):
        if iri.startswith(str(namespace)):
            return prefix + iri[len(str(namespace)):]
    return iri


def _closest(term: str, candidates: Iterable[str]) -> str | None:
    pool = list(candidates)
    by_short = {_short(c): c for c in pool}
    found = difflib.get_close_matches(_short(term), list(by_short), n=1, cutoff=0.6)
    return by_short[found[0]] if found else None


def undeclared_terms(graphs: Iterable[Graph], domain_graph: Graph) -> list:
    """A ``Violation`` for each undeclared term of a closed namespace that ``graphs`` use.

    The focus of each result is the subject of a triple using the term, so
    the result is attributed to the document that wrote it.
    """
    graphs = list(graphs)
    declared, properties, classes = _declared(domain_graph)
    own: set[str] = set()
    for graph in graphs:
        own.update(str(s) for s in graph.subjects() if _closed(s))
    known = declared | own
    found: dict[tuple[str, str], Violation] = {}
    for graph in graphs:
        for s, p, o in graph:
            uses = [(p, "property")]
            if p in _CLASS_POSITIONS:
                uses.append((o, "class"))
            for term, kind in uses:
                if not _closed(term) or str(term) in known:
                    continue
                pool = properties if kind == "property" else classes
                guess = _closest(str(term), pool) or _closest(str(term), declared)
                hint = f": did you mean {_short(guess)}?" if guess else ""
                message = (f"{_short(str(term))} is not a {kind} declared by the loaded ontologies "
                           f"(used by {_short(str(s))}){hint}")
                key = (str(s), str(term))
                found.setdefault(key, Violation(
                    focus=str(s), path=str(p), value=str(term), constraint=CONSTRAINT,
                    message=message, shape=None, severity="Violation",
                ))
    return list(found.values())
