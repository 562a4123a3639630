"""Profile selection survives OWL: reflexive rdfs:subClassOf and cycles (real files).

In OWL every class is a subclass of itself, and classes on a cycle of
``rdfs:subClassOf`` are equivalent. Both are treated as the one class they
are: a reflexive axiom changes nothing, and a context of a class equivalent
to the one a context profile is bound to selects that context profile. The
domains are the bundled ones plus the axiom, in ``tests/data/owl``.
"""

from __future__ import annotations

import random
from pathlib import Path

from rdflib import Graph, URIRef

from robethichor.negotiation import Party, negotiate
from robethichor.ontology import (
    Context,
    Situation,
    load_context,
    load_domain,
    load_profile,
    load_status,
)
from robethichor.ontology._namespaces import HOS, PAPER, RDF, RE

ROOT = Path(__file__).resolve().parents[2]
OWL = ROOT / "tests" / "data" / "owl"
PERSONAS = ROOT / "examples" / "replication" / "personas"
HOSPITAL = ROOT / "examples" / "replication" / "hospital" / "context.ttl"


def _party(domain, persona: str) -> tuple[Party, Situation]:
    situation = Situation(
        domain,
        profile=load_profile(PERSONAS / persona / "ethic_profiles.ttl", domain=domain),
        status=load_status(PERSONAS / persona / "user_status_hospital.ttl", domain=domain),
        context=load_context(HOSPITAL, domain=domain),
    )
    return Party(persona, situation.graded_set(), situation.conditions), situation


def _outcome(domain) -> tuple[int | None, int]:
    a, _ = _party(domain, "A")
    b, _ = _party(domain, "B")
    result = negotiate(a, b, starter=1, rng=random.Random(0))
    return result.winner, result.rounds


def test_a_reflexive_subclass_axiom_changes_no_selection_and_no_outcome():
    plain = load_domain()
    reflexive = load_domain([OWL / "reflexive.ttl"])
    assert (HOS.Hospital, URIRef("http://www.w3.org/2000/01/rdf-schema#subClassOf"),
            HOS.Hospital) in reflexive.graph
    _, situation = _party(reflexive, "A")
    assert situation.active_profile is not None
    assert situation.active_profile.context_class == str(HOS.Hospital)
    # hospital A-B: A wins, with or without the axiom
    assert _outcome(reflexive) == _outcome(plain)
    assert _outcome(reflexive)[0] == 1


def test_equivalent_context_classes_are_one_class():
    cyclic = load_domain([OWL / "cycle.ttl"])
    plain = load_domain()
    profile = PERSONAS / "A" / "ethic_profiles.ttl"
    graph = Graph()
    graph.add((URIRef("urn:test:ctx"), RDF.type, RE.HealthcareFacility))
    context = Context(graph=graph, iri="urn:test:ctx", source="<test>")
    for domain, expected in ((plain, None), (cyclic, str(HOS.Hospital))):
        situation = Situation(domain, profile=load_profile(profile, domain=domain), status=None,
                              context=context)
        active = situation.active_profile
        assert (None if active is None else active.context_class) == expected
    # the ordinary hospital context still selects the Hospital context profile
    _, situation = _party(cyclic, "A")
    assert situation.active_profile.context_class == str(HOS.Hospital)


def test_equivalent_conditions_share_their_activations():
    cyclic = load_domain([OWL / "cycle.ttl"])
    injured, needs = str(PAPER.injured), str(PAPER.generic_medical_needs)
    assert cyclic.broader[injured] >= {injured, needs}
    assert cyclic.broader[needs] >= {injured, needs}
    _, situation = _party(cyclic, "A")
    graded = situation.graded_set()
    assert graded.weight(injured) == graded.weight(needs)
