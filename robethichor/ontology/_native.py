"""The native SPARQL engine (pyoxigraph) under pySHACL: the store it validates in place.

pyshacl stays the SHACL engine of record; what changes is the graph it walks.
Its SPARQL constraints and targets used to run in rdflib's evaluator, written
in Python (two thirds of a profile's validation: hundreds of milliseconds at
n = 300); pyshacl runs them on oxigraph when the data graph is an oxigraph
store, parsing each text in Rust in microseconds, and evaluates SHACL Core on
the same store. Every verdict stays pyshacl's (``tests/ontology/test_shapes_truth.py``
holds each bundled example and persona to plain pyshacl on rdflib's store).

The pyshacl internals this relies on (its data graph over an oxigraph store,
shapes read once per digest) are in ``_engines``, the one door to the
libraries' internals, with version ceilings in ``pyproject.toml`` and a
contract test; ``harvest`` and ``run_pyshacl_native`` hand on to it.

Terms cross from rdflib to oxigraph through ``_sparql.native`` (IRIs kept:
a domain's recur in every document laid over it).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING

import pyoxigraph as ox
from rdflib import Graph
from rdflib.term import Node

if TYPE_CHECKING:  # imported where a run starts: an agent validates only on upload (issue 20)
    from pyshacl import ShapesGraph

from ._engines import read_shapes, validate_store
from ._sparql import Triple, native_quads_of, native_triples

__all__ = ["NativeQuad", "NativeStore", "graph_quads", "harvest", "native_quads",
           "run_pyshacl_native", "subject_marks"]

#: An oxigraph quad, as the validating store holds them (callers never import pyoxigraph).
NativeQuad = ox.Quad


def native_quads(triples: Iterable[Triple]) -> list[ox.Quad]:
    """Oxigraph quads (default graph) for rdflib triples."""
    quad = ox.Quad
    return [quad(s, p, o) for s, p, o in native_triples(triples)]


def graph_quads(graph: Graph) -> list[ox.Quad]:
    """Oxigraph quads (default graph) of a whole graph, converted once with its query copy."""
    return native_quads_of(graph)


def subject_marks(quads: Iterable[ox.Quad], predicate: Node, value: Node) -> list[ox.Quad]:
    """``(s, predicate, value)`` for every distinct subject of ``quads``, natively.

    Read from the quads already converted, so marking a document's subjects
    converts no rdflib term again.
    """
    [mark] = native_quads([(predicate, predicate, value)])
    quad, p, o = ox.Quad, mark.predicate, mark.object
    return [quad(s, p, o) for s in {q.subject for q in quads}]


class NativeStore:
    """An oxigraph store that pyshacl validates in place (see the module docstring)."""

    def __init__(self) -> None:
        self.store = ox.Store()

    def extend(self, quads: list[ox.Quad]) -> None:
        self.store.extend(quads)

    def remove(self, quads: Iterable[ox.Quad]) -> None:
        remove = self.store.remove
        for quad in quads:
            remove(quad)

    def __contains__(self, quad: ox.Quad) -> bool:
        return quad in self.store

    def __len__(self) -> int:
        return len(self.store)

    def quads(self) -> set[ox.Quad]:
        """Every quad (for tests that check a run left the store as it found it)."""
        return set(self.store)


def harvest(shapes: Graph) -> ShapesGraph:
    """pyshacl's reading of ``shapes``, made once and handed to every run over them."""
    return read_shapes(shapes)


def run_pyshacl_native(data: NativeStore, shapes: Graph, harvested: ShapesGraph | None,
                       options: Mapping[str, object]) -> Graph:
    """pyshacl over ``data`` with ``shapes`` (read once as ``harvested`` when given): the report."""
    return validate_store(data.store, shapes, harvested, options)
