"""The namespaces of the bundled ontologies (see docs/architecture.md)."""

from __future__ import annotations

from rdflib import Namespace
from rdflib.namespace import OWL, RDF, RDFS, SH, SKOS, XSD

__all__ = ["AIR", "HOS", "OWL", "PAPER", "RDF", "RDFS", "RE", "SH", "SKOS", "XSD", "bind_all"]

RE = Namespace("https://w3id.org/robethichor/core#")
PAPER = Namespace("https://w3id.org/robethichor/paper#")
AIR = Namespace("https://w3id.org/robethichor/airport#")
HOS = Namespace("https://w3id.org/robethichor/hospital#")


def bind_all(graph):  # type: ignore[no-untyped-def]
    """Bind the project's prefixes on ``graph`` so serialized Turtle reads well."""
    for prefix, ns in (("re", RE), ("paper", PAPER), ("air", AIR), ("hos", HOS), ("skos", SKOS)):
        graph.bind(prefix, ns)
    return graph
