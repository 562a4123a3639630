"""Prepared SPARQL queries and rules, read once from their ``.rq`` files.

Parsing a query with rdflib costs milliseconds, far more than running it on a
small graph, so every query is prepared on first use and kept. Inputs reach a
query only through ``initBindings``: no IRI or user string is ever pasted into
query text.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

from rdflib import Graph
from rdflib.graph import ReadOnlyGraphAggregate
from rdflib.namespace import NamespaceManager
from rdflib.plugins.sparql import prepareQuery
from rdflib.plugins.sparql.sparql import Query

from robethichor._resources import query_path

from ._namespaces import OWL, PAPER, RDF, RDFS, RE, SKOS, XSD

__all__ = ["INIT_NS", "prepared", "prepared_file", "scratch", "union"]

INIT_NS = {
    "re": RE,
    "paper": PAPER,
    "rdf": RDF,
    "rdfs": RDFS,
    "owl": OWL,
    "xsd": XSD,
    "skos": SKOS,
}


@cache
def prepared_file(path: Path) -> Query:
    """Prepare the query in ``path`` once (rules and queries alike)."""
    return prepareQuery(path.read_text(encoding="utf-8"), initNs=INIT_NS)


def prepared(name: str) -> Query:
    """The prepared package query ``robethichor/ontology/queries/<name>.rq``."""
    return prepared_file(query_path(name))


_QUIET = NamespaceManager(Graph(bind_namespaces="none"), bind_namespaces="none")


def scratch() -> Graph:
    """A working graph for derived triples.

    rdflib binds some thirty prefixes on a new graph the first time anything
    asks for its namespaces (every query does), which costs about 2 ms: more
    than the queries on the hot path. Working graphs bind none.
    """
    return Graph(bind_namespaces="none")


def union(graphs: list[Graph]) -> ReadOnlyGraphAggregate:
    """A read-only view over ``graphs`` without copying them (and without prefix set-up)."""
    view = ReadOnlyGraphAggregate(graphs)
    view.namespace_manager = _QUIET
    return view
