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

import re
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING

import pyoxigraph as ox
from rdflib import Graph, Literal, URIRef
from rdflib.namespace import RDF, SH
from rdflib.term import Node

if TYPE_CHECKING:  # imported where a run starts: an agent validates only on upload (issue 20)
    from pyshacl import ShapesGraph

from ._engines import read_shapes, validate_store
from ._report import Violation, compact
from ._sparql import Triple, native_quads_of, native_triples

__all__ = ["NativeQuad", "NativeStore", "graph_quads", "harvest", "native_quads",
           "report_violations", "run_pyshacl_native", "subject_marks"]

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

    def load(self, text: str) -> bool:
        """Add N-Triples ``text`` of checked terms (``_sparql.pending_text``), all or nothing:
        False (nothing added) if oxigraph refuses it."""
        try:
            self.store.load(text, format=ox.RdfFormat.N_TRIPLES, lenient=True)
        except SyntaxError:
            return False
        return True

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


_COUNT_WORDS = {
    "MaxCountConstraintComponent": "more than one value",
    "MinCountConstraintComponent": "no value",
}
_PLACEHOLDER = re.compile(r"\{[?$](this|value|path)\}")


def report_violations(results: Graph) -> list[Violation]:
    """The results of pyshacl's report graph ``results`` as ``Violation`` values, once each."""
    found: set[Violation] = set()
    for result in results.subjects(RDF.type, SH.ValidationResult):
        focus = results.value(result, SH.focusNode)
        path = results.value(result, SH.resultPath)
        value = results.value(result, SH.value)
        component = results.value(result, SH.sourceConstraintComponent)
        shape = results.value(result, SH.sourceShape)
        severity = results.value(result, SH.resultSeverity)
        messages = sorted(str(m) for m in results.objects(result, SH.resultMessage))
        focus_text = _term(focus) or ""
        path_text = _term(path) if isinstance(path, URIRef) else None
        value_text = _term(value)
        constraint = _local(component) if component is not None else ""
        message = "; ".join(messages) or f"{focus_text} does not conform to {_term(shape)}"
        message = _fill(
            message, this=focus_text, value=value, path=path_text, constraint=constraint
        )
        found.add(
            Violation(
                focus=focus_text,
                path=path_text,
                value=value_text,
                constraint=constraint,
                message=message,
                shape=str(shape) if isinstance(shape, URIRef) else None,
                severity=_local(severity) if severity is not None else "Violation",
            )
        )
    return list(found)


def _fill(
    message: str, *, this: str, value: Node | None, path: str | None, constraint: str
) -> str:
    """Substitute ``{$this}``/``{$value}``/``{$path}`` (pyshacl does so only for SPARQL results).

    A literal value is shown quoted, as the user wrote it; a count constraint
    has no value node, so ``{$value}`` says what was counted instead.
    """
    if value is None:
        shown = _COUNT_WORDS.get(constraint, "no value")
    elif isinstance(value, Literal):
        shown = f'"{value}"'
    else:
        shown = str(value)
    values = {"this": this, "value": shown, "path": path or ""}
    filled = _PLACEHOLDER.sub(lambda m: values[m.group(1)], message)
    return compact(filled)


def _term(node: Node | None) -> str | None:
    """An IRI as written, a literal by its lexical form (what a user typed)."""
    return None if node is None else str(node)


def _local(node: Node) -> str:
    text = str(node)
    for sep in ("#", "/"):
        if sep in text:
            return text.rsplit(sep, 1)[1]
    return text
