"""The libraries' internals ``robethichor.ontology._engines`` relies on, as it relies on them.

Each test holds one thing the adapter reads beyond rdflib's or pyshacl's
documented surface to the behaviour the package builds on, with the real
libraries: when an upgrade renames a private attribute, rewords a log record
or changes what pyshacl's data graph over an oxigraph store reports, one of
these fails and names what to re-check, before a user meets a traceback or a
silent verdict change. The version ceilings in ``pyproject.toml`` keep an
untested upgrade from being installed at all.
"""

from __future__ import annotations

import logging
import warnings

import pyoxigraph as ox
import pytest
from rdflib import XSD, Graph, Literal, Namespace, URIRef
from rdflib.namespace import RDF, SH

from robethichor.ontology import _engines

EX = Namespace("http://example.org/contract#")

SHAPES = """
@prefix sh: <http://www.w3.org/ns/shacl#> .
@prefix ex: <http://example.org/contract#> .
ex:ThingShape a sh:NodeShape ;
    sh:targetClass ex:Thing ;
    sh:property [ sh:path ex:name ; sh:minCount 1 ] ;
    sh:sparql [ sh:message "a thing marked bad" ;
                sh:select "SELECT $this WHERE { $this <http://example.org/contract#bad> true }" ] .
"""

_OPTIONS = {"inference": "none", "advanced": True, "inplace": True, "abort_on_first": False}


def _turtle_error(text: str) -> Exception:
    try:
        Graph().parse(data=text, format="turtle")
    except Exception as error:  # noqa: BLE001 (the test asserts which type below)
        return error
    raise AssertionError("rdflib parsed a malformed document")


def test_bad_syntax_carries_the_reason_text_and_line():
    error = _turtle_error("@prefix ex: <http://e/> .\nex:a ex:b ex:c .\nex:a ex:b .\n")
    problem = _engines.syntax_problem(error)
    assert problem is not None, f"rdflib raised {type(error).__name__}, not BadSyntax"
    assert problem.line == 3
    assert problem.why and problem.why != "syntax error"  # rdflib's own reason was read
    assert "ex:a ex:b ." in problem.text


def test_an_unbound_prefix_reads_as_unbound_prefix_does():
    error = _turtle_error("@prefix museum: <http://e/> .\nmusuem:a museum:b museum:c .\n")
    problem = _engines.syntax_problem(error)
    assert problem is not None and problem.line == 2
    found = _engines.UNBOUND_PREFIX.match(problem.why)
    assert found is not None, f"rdflib now words an unbound prefix as {problem.why!r}"
    assert found.group(1) == "musuem"


def test_other_errors_are_no_syntax_problem():
    assert _engines.syntax_problem(ValueError("x")) is None


def test_an_ill_typed_literal_is_logged_as_the_filter_expects(monkeypatch):
    seen: list[logging.LogRecord] = []

    class Keep(logging.Filter):
        def filter(self, record: logging.LogRecord) -> bool:
            seen.append(record)
            return False

    logger = logging.getLogger(_engines.ILL_TYPED_LOGGER)
    monkeypatch.setattr(logger, "filters", [Keep()])  # only this run's records, kept here
    literal = Literal("1e400", datatype=XSD.integer)
    assert literal.ill_typed is True
    assert any(str(r.msg).startswith(_engines.ILL_TYPED_MESSAGE) for r in seen), \
        f"rdflib logged {[str(r.msg)[:60] for r in seen]} on {_engines.ILL_TYPED_LOGGER}"


def test_a_weird_boolean_warns_as_the_filter_expects():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        literal = Literal("maybe", datatype=XSD.boolean)
    assert literal.ill_typed is True
    assert any(str(w.message).startswith(_engines.WEIRD_BOOLEAN) for w in caught
               if issubclass(w.category, UserWarning))


class _Counting(_engines.MemoryStore):
    def __init__(self) -> None:
        super().__init__()
        self.adds = 0

    def add(self, triple, context, quoted=False):  # noqa: ANN001 (rdflib's signature)
        self.adds += 1
        super().add(triple, context, quoted)


@pytest.mark.parametrize("fmt, text", [
    ("turtle", "@prefix ex: <http://e/> .\nex:a ex:b ex:c , ex:d , ex:e ."),
    ("nt", "<http://e/a> <http://e/b> <http://e/c> .\n<http://e/a> <http://e/b> <http://e/d> .\n"
           "<http://e/a> <http://e/b> <http://e/e> .\n"),
    ("json-ld", '{"@id": "http://e/a", "http://e/b": [{"@id": "http://e/c"}, '
                '{"@id": "http://e/d"}, {"@id": "http://e/e"}]}'),
], ids=["turtle", "nt", "json-ld"])
def test_every_parser_fills_the_memory_store_one_add_per_triple(fmt, text):
    store = _Counting()
    graph = Graph(store=store)
    graph.parse(data=text, format=fmt)
    assert len(graph) == 3
    assert store.adds == 3  # the triples cap (_limits.CappedStore) counts here


def test_add_n_reaches_the_memory_store_add():
    store = _Counting()
    graph = Graph(store=store)
    graph.addN((EX[f"s{i}"], EX.p, EX.o, graph) for i in range(4))
    assert store.adds == 4


def test_every_write_to_a_counted_graph_changes_its_version():
    """``CountedStore``: parse, add, addN, ``+=``, set, remove and ``-=`` each stamp anew."""
    graph = Graph(store=_engines.CountedStore(), bind_namespaces="none")
    seen = [_engines.version_of(graph)]

    def wrote() -> bool:
        seen.append(_engines.version_of(graph))
        return seen[-1] not in seen[:-1]

    graph.parse(data="@prefix ex: <http://e/> .\nex:a ex:b ex:c .", format="turtle")
    assert wrote()
    graph.add((EX.s, EX.p, EX.o))
    assert wrote()
    graph.addN([(EX.s, EX.p, EX.o2, graph)])
    assert wrote()
    graph += [(EX.s, EX.p, EX.o3)]
    assert wrote()
    graph.set((EX.s, EX.p, EX.only))
    assert wrote()
    graph.remove((EX.s, None, None))
    assert wrote()
    graph -= [(URIRef("http://e/a"), URIRef("http://e/b"), URIRef("http://e/c"))]
    assert wrote() and len(graph) == 0
    assert _engines.version_of(Graph()) is None  # any other store: counted by size


_READS = {
    "iter": lambda g: sorted(g),
    "len": len,
    "contains": lambda g: (EX.s, EX.p, Literal(1)) in g,
    "subjects": lambda g: sorted(g.subjects()),
    "objects": lambda g: sorted(g.objects(EX.s, EX.p)),
    "triples": lambda g: sorted(g.triples((None, EX.q, None))),
    "choices": lambda g: sorted(g.triples_choices((EX.s, [EX.p, EX.q], None))),
    "value": lambda g: g.value(EX.t, EX.q),
    "sparql": lambda g: sorted(tuple(row) for row in g.query("SELECT ?s ?o WHERE { ?s ?p ?o }")),
    "serialize": lambda g: sorted(g.serialize(format="nt").splitlines()),
}


def _pending(held: list[tuple[URIRef, URIRef, object]]) -> Graph:
    graph = Graph(store=_engines.PendingStore(), bind_namespaces="none")
    graph.add((EX.t, EX.q, EX.o))  # already in the store: held with the list
    graph.store.defer(held)
    return graph


@pytest.mark.parametrize("read", sorted(_READS))
def test_every_read_of_a_pending_graph_answers_as_a_filled_graph(read):
    """``PendingStore``: each way rdflib reads a graph reaches a method it fills rdflib's
    indexes in first, so no read ever sees the list's triples missing."""
    held = [(EX.s, EX.p, Literal(1)), (EX.s, EX.p, Literal(2)), (EX.s, EX.q, EX.o),
            (EX.s, EX.p, Literal(1))]  # once each, as rdflib's store holds them
    plain = Graph(bind_namespaces="none")
    for triple in [(EX.t, EX.q, EX.o), *held]:
        plain.add(triple)
    graph = _pending(held)
    assert graph.store.pending() is not None and len(graph) == 4  # counted from the list
    assert _READS[read](graph) == _READS[read](plain)


def test_every_write_to_a_pending_graph_fills_it_first():
    """A write after ``defer`` keeps the list's triples and stamps a new version."""
    for write in (lambda g: g.add((EX.s, EX.p, EX.new)), lambda g: g.remove((EX.t, None, None)),
                  lambda g: g.addN([(EX.s, EX.p, EX.new, g)]),
                  lambda g: g.set((EX.t, EX.q, EX.new))):
        graph = _pending([(EX.s, EX.p, Literal(1))])
        before = _engines.version_of(graph)
        write(graph)
        assert graph.store.pending() is None and _engines.version_of(graph) != before
        assert (EX.s, EX.p, Literal(1)) in graph


def _store(triples: list[tuple[URIRef, URIRef, object]]) -> ox.Store:
    graph = Graph()
    for triple in triples:
        graph.add(triple)
    store = ox.Store()
    store.load(graph.serialize(format="nt").encode(), ox.RdfFormat.N_TRIPLES)
    return store


def _results(report: Graph) -> set[tuple[str, str]]:
    return {(str(report.value(r, SH.focusNode)), str(report.value(r, SH.sourceConstraintComponent)))
            for r in report.subjects(RDF.type, SH.ValidationResult)}


@pytest.mark.parametrize("read_once", [False, True])
def test_pyshacl_validates_an_oxigraph_store_in_place(read_once):
    shapes = Graph().parse(data=SHAPES, format="turtle")
    harvested = _engines.read_shapes(shapes) if read_once else None
    bad = _store([(EX.a, RDF.type, EX.Thing), (EX.a, EX.bad, Literal(True)),
                  (EX.b, RDF.type, EX.Thing), (EX.b, EX.name, Literal("b"))])
    report = _engines.validate_store(bad, shapes, harvested, _OPTIONS)
    assert (report.value(predicate=RDF.type, object=SH.ValidationReport) is not None)
    assert _results(report) == {
        (str(EX.a), str(SH.MinCountConstraintComponent)),
        (str(EX.a), str(SH.SPARQLConstraintComponent)),
    }
    good = _store([(EX.b, RDF.type, EX.Thing), (EX.b, EX.name, Literal("b"))])
    report = _engines.validate_store(good, shapes, harvested, _OPTIONS)
    assert _results(report) == set()
    assert Literal(True) in set(report.objects(None, SH.conforms))


def test_the_validator_holds_the_shapes_reading_it_replaces():
    from pyshacl import ShapesGraph, Validator
    from pyshacl.graph_abstraction import DataGraph

    shapes = Graph().parse(data=SHAPES, format="turtle")
    validator = Validator(DataGraph.from_oxigraph_store(ox.Store()), shacl_graph=shapes,
                          options=dict(_OPTIONS))
    assert isinstance(validator.shacl_graph, ShapesGraph)  # what validate_store swaps
    assert isinstance(_engines.read_shapes(shapes), ShapesGraph)
    assert len(validator.run()) == 3  # conforms, report graph, text
