"""Every query and rule gives oxigraph's rows exactly as rdflib gave them.

The selection, the rules and the situation queries run in oxigraph
(``_sparql``). Each call they make while real situations are derived
(bundled personas in the airport and the hospital, the observations
examples that fire the bundled rules, the campus, service and
self-negotiation domains, the legacy export) is evaluated a second time,
at the moment of the call, by rdflib's own SPARQL engine over the same
graphs with the same bindings (``initBindings``), and the two answers must
be the same multiset of rows (blank nodes compared by position only, numbers
by value: see ``_term``).
"""

from __future__ import annotations

from collections import Counter
from decimal import Decimal
from pathlib import Path

import pytest
from rdflib import BNode, Literal
from rdflib.namespace import XSD
from rdflib.plugins.sparql import prepareQuery

from robethichor._resources import data_dir
from robethichor.ontology import (
    Situation,
    _domain,
    _export,
    _loading,
    _observations,
    _rules,
    _selection,
    _situation,
    _sparql,
    load_context,
    load_domain,
    load_observations,
    load_profile,
    load_status,
)
from robethichor.ontology._export import legacy_active_profile, legacy_export
from robethichor.ontology._selection import weights_by_single_query

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
PERSONAS = EXAMPLES / "replication" / "personas"
FORK = ROOT / "tests" / "data" / "self_negotiation"
MODULES = (_domain, _export, _loading, _observations, _rules, _selection, _situation)


def _flat(graphs) -> list:  # noqa: ANN001 (a graph or a list of graphs and views)
    parts = []
    for graph in [graphs] if hasattr(graphs, "triples") and not isinstance(graphs, list) \
            else graphs:
        parts.extend(getattr(graph, "graphs", None) or [graph])
    return parts


_NUMERIC = {XSD.integer, XSD.decimal, XSD.int, XSD.double, XSD.float}


def _term(term):  # noqa: ANN001, ANN202
    if isinstance(term, BNode):
        return "_:"
    if isinstance(term, Literal) and term.datatype in _NUMERIC:
        # rdflib types a product of two integers xsd:decimal; SPARQL (op:numeric-multiply)
        # and oxigraph say xsd:integer: the same number either way
        return ("number", Decimal(str(term.toPython())))
    return term


def _canonical(row: tuple) -> tuple:
    return tuple(_term(term) for term in row)


class Recorder:
    """Wraps ``select`` and ``construct``: each call is checked against rdflib there and then."""

    def __init__(self) -> None:
        self.calls: Counter = Counter()

    def _rdflib(self, query, graphs, bindings, form: str) -> Counter:  # noqa: ANN001
        prepared = prepareQuery(_sparql.query_text(query), initNs=_sparql.INIT_NS)
        view = _sparql.union(_flat(graphs))
        result = view.query(prepared, initBindings=dict(bindings or {}))
        if form == "construct":
            return Counter(_canonical(t) for t in result)
        names = [str(v) for v in result.vars]
        keep = [i for i, n in enumerate(names) if not bindings or n not in bindings]
        return Counter(_canonical(tuple(row[i] for i in keep)) for row in result)

    def wrap(self, real, form: str):  # noqa: ANN001, ANN201
        def checked(query, graphs, bindings=None):  # noqa: ANN001, ANN202
            expected = self._rdflib(query, graphs, bindings, form)
            rows = real(query, graphs, bindings)
            got = Counter(_canonical(tuple(r)) for r in rows)
            name = query.name if isinstance(query, Path) else query
            assert got == expected, (name, bindings, got - expected, expected - got)
            self.calls[name] += 1
            return rows
        return checked


@pytest.fixture
def recorder(monkeypatch) -> Recorder:
    found = Recorder()
    for module in MODULES:
        for name, form in (("select", "select"), ("construct", "construct")):
            if hasattr(module, name):
                monkeypatch.setattr(module, name, found.wrap(getattr(_sparql, name), form))
    return found


def _explain(situation: Situation) -> None:
    """What ``explain`` derives: classes, attributes, conditions, profile, weights, facts."""
    situation.context_classes  # noqa: B018
    situation.context_attributes  # noqa: B018
    situation.conditions  # noqa: B018
    situation.observed_facts  # noqa: B018
    if situation.active_profile is not None:
        situation.graded_set()


@pytest.mark.slow  # rdflib's evaluator beside every call
def test_the_bundled_domain_personas_and_observations_give_rdflibs_rows(recorder):
    # A domain of its own, not the process-wide bundled one: the situation's per-domain
    # answers (``_DomainAnswers``) would otherwise hold rows that earlier tests in this
    # worker asked for, and the recorder would never see those queries run.
    domain = load_domain(_domain.bundled_ontology_paths()[1:], validate=False)
    contexts = {place: load_context(EXAMPLES / "replication" / place / "context.ttl",
                                    domain=domain) for place in ("airport", "hospital")}
    for persona in "ABC":
        profile = load_profile(PERSONAS / persona / "ethic_profiles.ttl", domain=domain)
        for place, context in contexts.items():
            status = load_status(PERSONAS / persona / f"user_status_{place}.ttl", domain=domain)
            situation = Situation(domain, profile=profile, status=status, context=context)
            _explain(situation)
            legacy_active_profile(situation)
            active = situation.active_profile
            weights_by_single_query(domain, profile, active.context_profile,
                                    domain.default_tasks)
    observed = EXAMPLES / "observations"
    bob = (load_context(observed / "bob_context.ttl", domain=domain),
           load_status(observed / "bob_status.ttl", domain=domain))
    profile = load_profile(PERSONAS / "B" / "ethic_profiles.ttl", domain=domain)
    for name in ("bob_airport.ttl", "hospital_fever.ttl"):
        observations = load_observations(observed / name, domain=domain)
        context = (load_context(observed / "hospital_context.ttl", domain=domain)
                   if name.startswith("hospital") else bob[0])
        _explain(Situation(domain, profile=profile, status=bob[1], context=context,
                           observations=observations))
    legacy_export(domain)
    for needed in ("active_profile", "context_classes", "context_facts", "status_assertions",
                   "context_profile_grades", "profile_selection", "observation_nodes",
                   "condition_weights", "condition_activations", "find_profiles"):
        assert recorder.calls[needed] >= 1, needed
    fired = {name for name in recorder.calls if name.endswith(".rq")}
    assert {"context_from_location.rq", "boarding_emergency.rq",
            "infectious_symptoms.rq"} <= fired, recorder.calls


@pytest.mark.slow
def test_the_campus_service_and_fork_domains_give_rdflibs_rows(recorder):
    paper = data_dir("ontologies") / "paper.ttl"
    campus = load_domain([paper, EXAMPLES / "campus" / "campus.ttl"])
    users = EXAMPLES / "campus" / "users"
    _explain(Situation(
        campus, profile=load_profile(users / "dana_profile.ttl", domain=campus),
        status=load_status(users / "dana_status.ttl", domain=campus),
        context=load_context(EXAMPLES / "campus" / "context.ttl", domain=campus),
        observations=load_observations(EXAMPLES / "campus" / "observations.ttl",
                                       domain=campus)))
    assert recorder.calls["late_for_exam.rq"] >= 1
    service = load_domain([EXAMPLES / "service" / "service.ttl"])
    svc = EXAMPLES / "service" / "users"
    for status in ("status_near_end.ttl", "status_starting.ttl"):
        _explain(Situation(
            service, profile=load_profile(svc / "ann" / "profile.ttl", domain=service),
            status=load_status(svc / "ann" / status, domain=service),
            context=load_context(EXAMPLES / "service" / "context.ttl", domain=service)))
    fork = load_domain([FORK / "disposition_activation.json", FORK / "ethical_implications.json"])
    for user in "AB":
        _explain(Situation(
            fork, profile=load_profile(FORK / user / "ethic_profiles.json", domain=fork),
            status=load_status(FORK / user / "user_status.json", domain=fork),
            context=load_context(FORK / user / "context.json", domain=fork)))
    assert sum(recorder.calls.values()) >= 30


def test_a_rule_is_read_without_a_python_parser():
    """What a bundled rule concludes and reads comes from its text and oxigraph alone."""
    rules = {rule.name: rule for rule in _rules.load_rules()}
    air = "https://w3id.org/robethichor/airport#"
    assert rules["boarding_emergency"].concludes == (
        ("condition", air + "boarding_emergency"),)
    assert rules["context_from_location"].concludes == ()  # ?ctx a ?contextClass
    assert {air + "boardingTime", air + "gateChanged",
            "https://w3id.org/robethichor/core#observedAt"} <= rules["boarding_emergency"].reads
    assert air + "boarding_emergency" not in rules["boarding_emergency"].reads  # the template's


def test_a_counted_graph_edited_after_a_query_is_answered_anew():
    """A graph on a ``CountedStore`` tells a change by its version, never by its size.

    One triple swapped for another (the size unchanged) must change the answer, and
    so must an addition. A converted document's graph (``PendingStore``) is copied
    from its N-Triples text without filling rdflib's indexes, answered from that
    copy while unchanged and anew after a write.
    """
    from rdflib import Graph, URIRef

    from robethichor.ontology._engines import CountedStore, PendingStore

    ex = "urn:test:counted:"
    text = f"SELECT ?o WHERE {{ <{ex}s> <{ex}p> ?o }}"
    graph = Graph(store=CountedStore(), bind_namespaces="none")
    first = (URIRef(ex + "s"), URIRef(ex + "p"), URIRef(ex + "a"))
    graph.add(first)

    def answer() -> set[str]:
        rows = _sparql._GRAPHS.store.query(text, default_graph=_sparql._names(graph))
        return {row[0].value for row in rows}

    assert answer() == {ex + "a"}
    graph.remove(first)
    graph.add((URIRef(ex + "s"), URIRef(ex + "p"), URIRef(ex + "b")))
    assert answer() == {ex + "b"}  # same size, other triple
    graph += [(URIRef(ex + "s"), URIRef(ex + "p"), URIRef(ex + "c"))]
    assert answer() == {ex + "b", ex + "c"}

    pending = Graph(store=PendingStore(), bind_namespaces="none")
    pending.store.defer([(URIRef(ex + "s"), URIRef(ex + "p"), URIRef(ex + "d"))])
    graph = pending
    assert answer() == {ex + "d"}  # from its N-Triples text
    assert pending.store.pending() is not None  # rdflib's indexes still unfilled
    assert answer() == {ex + "d"}
    pending.set((URIRef(ex + "s"), URIRef(ex + "p"), URIRef(ex + "e")))
    assert pending.store.pending() is None
    assert answer() == {ex + "e"}
