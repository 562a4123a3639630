"""The namespaces of the bundled ontologies (see docs/architecture.md)."""

from __future__ import annotations

from rdflib import Namespace
from rdflib.namespace import OWL, RDF, RDFS, SH, SKOS, XSD

__all__ = [
    "AIR", "HOS", "LEGACY", "OWL", "PAPER", "RDF", "RDFS", "RE", "SH", "SKOS", "XSD", "bind_all",
]

RE = Namespace("https://w3id.org/robethichor/core#")
PAPER = Namespace("https://w3id.org/robethichor/paper#")
AIR = Namespace("https://w3id.org/robethichor/airport#")
HOS = Namespace("https://w3id.org/robethichor/hospital#")
#: Where a RobEthiChor-ROS name the domain does not know is minted (a status key
#: missing from the activation file, a grade for a disposition the domain does
#: not name): outside the closed vocabulary of the project's own namespaces, so
#: it is reported as the warning RobEthiChor-ROS compatibility asks for.
LEGACY = Namespace("https://w3id.org/robethichor/legacy#")


def bind_all(graph):  # type: ignore[no-untyped-def]
    """Bind the project's prefixes on ``graph`` so serialized Turtle reads well."""
    for prefix, ns in (("re", RE), ("paper", PAPER), ("air", AIR), ("hos", HOS),
                       ("legacy", LEGACY), ("skos", SKOS)):
        graph.bind(prefix, ns)
    return graph
