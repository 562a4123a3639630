"""Prepared SPARQL queries and rules, read once from their ``.rq`` files.

Parsing a query with rdflib costs milliseconds, far more than running it on a
small graph, so every query is prepared on first use and kept. Inputs reach a
query only through ``initBindings``: no IRI or user string is ever pasted into
query text.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from rdflib.plugins.sparql import prepareQuery
from rdflib.plugins.sparql.sparql import Query

from robethichor._resources import query_path

from ._namespaces import OWL, PAPER, RDF, RDFS, RE, SKOS, XSD

__all__ = ["INIT_NS", "prepared", "prepared_file"]

INIT_NS = {
    "re": RE,
    "paper": PAPER,
    "rdf": RDF,
    "rdfs": RDFS,
    "owl": OWL,
    "xsd": XSD,
    "skos": SKOS,
}


@lru_cache(maxsize=None)
def prepared_file(path: Path) -> Query:
    """Prepare the query in ``path`` once (rules and queries alike)."""
    return prepareQuery(path.read_text(encoding="utf-8"), initNs=INIT_NS)


def prepared(name: str) -> Query:
    """The prepared package query ``robethichor/ontology/queries/<name>.rq``."""
    return prepared_file(query_path(name))
