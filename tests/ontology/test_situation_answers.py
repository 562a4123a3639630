"""Answers kept between situations are the answers a fresh query gives.

A robot's context updates reuse what depends only on the domain and a few
triples (``_situation._DomainAnswers``, the active-profile rows kept on the
profile, the SPARQL-target rows kept by the validation graph until it
changes). Each test changes exactly what a kept answer must not ignore, or
only what it may ignore, and checks the result against the inputs.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from rdflib import Graph, Literal, URIRef
from rdflib.namespace import RDF, XSD

from robethichor.ontology import (
    Observations,
    Situation,
    load_context,
    load_domain,
    load_observations,
    load_profile,
)
from robethichor.ontology._namespaces import HOS, PAPER, RE
from robethichor.ontology._selection import select_active_profile

ROOT = Path(__file__).resolve().parents[2]
PROFILE = ROOT / "examples" / "replication" / "personas" / "B" / "ethic_profiles.ttl"
OBSERVATIONS = ROOT / "examples" / "observations"
PATIENT = URIRef("https://w3id.org/robethichor/examples/observations/hospital#patient")


@pytest.fixture(scope="module")
def domain():
    return load_domain()


@pytest.fixture(scope="module")
def profile(domain):
    return load_profile(PROFILE, domain=domain)


@pytest.fixture(scope="module")
def hospital(domain):
    return load_context(OBSERVATIONS / "hospital_context.ttl", domain=domain)


def _with_temperature(fever: Observations, degrees: str) -> Observations:
    """The fever observations with another body temperature (the same nodes and predicates)."""
    graph = Graph()
    for s, p, o in fever.graph:
        if p == HOS.bodyTemperature:
            o = Literal(degrees, datatype=XSD.decimal)
        graph.add((s, p, o))
    return Observations(graph=graph, source=f"<{degrees} degrees>")


def test_observations_that_differ_in_a_value_keep_their_nodes_and_their_own_value(
        domain, profile, hospital):
    fever = load_observations(OBSERVATIONS / "hospital_fever.ttl", domain=domain)
    feverish = Situation(domain, profile=profile, status=None, context=hospital,
                         observations=fever)
    healthy = Situation(domain, profile=profile, status=None, context=hospital,
                        observations=_with_temperature(fever, "36.6"))
    assert feverish._observation_roles == healthy._observation_roles
    assert (PATIENT, "user") in healthy._observation_roles
    assert [c.term for c in feverish.conditions] == [str(PAPER.infectious_symptoms)]
    assert healthy.conditions == ()


def test_observations_with_another_node_get_their_own_roles(domain, profile, hospital):
    fever = load_observations(OBSERVATIONS / "hospital_fever.ttl", domain=domain)
    graph = Graph()
    graph += fever.graph
    graph.add((URIRef("urn:test:visitor"), RDF.type, RE.User))
    visited = Situation(domain, profile=profile, status=None, context=hospital,
                        observations=Observations(graph=graph, source="<visitor>"))
    alone = Situation(domain, profile=profile, status=None, context=hospital,
                      observations=fever)
    assert (URIRef("urn:test:visitor"), "user") in visited._observation_roles
    assert (URIRef("urn:test:visitor"), "user") not in alone._observation_roles


def test_a_context_declaring_its_own_class_gets_its_own_asserted_classes(domain, tmp_path):
    def context(body: str):
        path = tmp_path / "context.ttl"
        path.write_text("@prefix re: <https://w3id.org/robethichor/core#> .\n"
                        "@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .\n"
                        "@prefix : <https://example.org/answers#> .\n" + body)
        return load_context(path, domain=domain, validate=False)

    profile = load_profile(PROFILE, domain=domain)
    plain = context(":ctx a :Lab ; re:locatedAt :bench .")
    declared = context(":Lab rdfs:subClassOf re:Context .\n:ctx a :Lab ; re:locatedAt :bench .")
    first = Situation(domain, profile=profile, status=None, context=plain)
    second = Situation(domain, profile=profile, status=None, context=declared)
    assert first.asserted_context_classes == ()
    assert second.asserted_context_classes == ("https://example.org/answers#Lab",)


def test_the_selected_profile_is_the_same_for_any_context_node_and_follows_the_classes(
        domain, profile):
    hospital = select_active_profile(domain, profile, ctx="urn:test:a",
                                     classes=[str(HOS.Hospital)], extra=None)
    again = select_active_profile(domain, profile, ctx="urn:test:b",
                                  classes=[str(HOS.Hospital)], extra=None)
    assert again == hospital
    assert hospital[0] is not None and hospital[0].context_class == str(HOS.Hospital)
    nowhere = select_active_profile(domain, profile, ctx="urn:test:a",
                                    classes=["urn:test:Nowhere"], extra=None)
    assert nowhere[0] is None
