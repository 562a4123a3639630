"""The bundled ontologies and replication examples: valid, documented, and as published.

The published values are read from the replication package's JSON (the copy
under tests/data/replication) and compared with the Turtle, so a typo in a
grade, an activation or a disclosure order fails here.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from rdflib import Graph, Literal, URIRef
from rdflib.namespace import OWL, RDF, RDFS, SKOS

from robethichor._resources import data_dir
from robethichor.ontology._namespaces import AIR, HOS, PAPER, RE
from robethichor.ontology._validation import validate

REPLICATION = Path(__file__).parent.parent / "data" / "replication" / "simulation"
EXAMPLES = data_dir("examples") / "replication"
ONTOLOGY_FILES = ("core", "paper", "replication", "airport", "hospital")
PERSONAS = sorted(p.name for p in (REPLICATION / "personas").iterdir())
CONTEXT_CLASS = {"airport": AIR.Airport, "hospital": HOS.Hospital}


@pytest.fixture(scope="module")
def ontology() -> Graph:
    graph = Graph()
    for name in ONTOLOGY_FILES:
        graph.parse(data_dir("ontologies") / f"{name}.ttl", format="turtle")
    return graph


def load_json(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))


def test_the_core_namespace_lists_exactly_the_terms_core_ttl_declares():
    core = Graph().parse(data_dir("ontologies") / "core.ttl", format="turtle")
    declared = {str(s) for s in core.subjects()
                if isinstance(s, URIRef) and str(s).startswith(str(RE)) and str(s) != str(RE)}
    listed = {str(RE[name]) for name in RE.__annotations__ if not name.startswith("_")}
    assert listed == declared, (f"only in RE: {sorted(listed - declared)}; "
                                f"only in core.ttl: {sorted(declared - listed)}")


def test_a_misspelt_core_term_fails_where_it_is_written():
    with pytest.raises(AttributeError, match="hasGrades"):
        RE.hasGrades  # noqa: B018


def persona_ns(persona: str) -> str:
    return f"https://w3id.org/robethichor/examples/personas/{persona}#"


# ---------------------------------------------------------------- validity


def test_bundled_ontologies_conform_without_warnings(ontology: Graph) -> None:
    report = validate(ontology)
    assert report.conforms, report.text()
    assert report.violations == (), report.text()


EXAMPLE_FILES = sorted(EXAMPLES.rglob("*.ttl"))


def test_every_persona_and_context_is_bundled() -> None:
    names = {str(p.relative_to(EXAMPLES)) for p in EXAMPLE_FILES}
    expected = {
        f"personas/{p}/{f}.ttl"
        for p in PERSONAS
        for f in ("ethic_profiles", "user_status_airport", "user_status_hospital")
    } | {"airport/context.ttl", "hospital/context.ttl"}
    assert names == expected
    assert len(PERSONAS) == 10


@pytest.mark.parametrize(
    "path", EXAMPLE_FILES, ids=[str(p.relative_to(EXAMPLES)) for p in EXAMPLE_FILES]
)
def test_example_conforms(path: Path, ontology: Graph) -> None:
    data = Graph().parse(path, format="turtle")
    report = validate(data, ontology=ontology)
    assert report.conforms, report.text(source=str(path))
    assert report.violations == (), report.text(source=str(path))


def test_all_examples_conform_in_one_batch(ontology: Graph) -> None:
    data = Graph()
    for path in EXAMPLE_FILES:
        data.parse(path, format="turtle")
    report = validate(data, ontology=ontology)
    assert report.conforms, report.text()


def test_notice_keeps_the_licence_and_names_alice_and_bob() -> None:
    notice = (EXAMPLES / "NOTICE").read_text(encoding="utf-8")
    assert "Apache License, Version 2.0" in notice
    assert "https://doi.org/10.5281/zenodo.17449923" in notice
    assert "Persona A is the paper's Alice" in notice and "persona B is the paper's Bob" in notice


# ------------------------------------------------------------ documentation


def declared_terms(graph: Graph) -> set[URIRef]:
    kinds = {
        OWL.Ontology, OWL.Class, OWL.ObjectProperty, OWL.DatatypeProperty,
        OWL.AnnotationProperty, OWL.NamedIndividual, OWL.FunctionalProperty,
        RE.Disposition, RE.Task, RE.EthicalImplication, RE.GradeScale, RE.Polarity,
    }
    terms = {s for kind in kinds for s in graph.subjects(RDF.type, kind)}
    terms |= set(graph.subjects(RDFS.subClassOf, None))
    terms |= set(graph.subjects(RDFS.subPropertyOf, None))
    return {t for t in terms if isinstance(t, URIRef) and str(t).startswith(
        ("https://w3id.org/robethichor/",))}


@pytest.mark.parametrize("name", ONTOLOGY_FILES)
def test_every_declared_term_has_label_and_definition(name: str) -> None:
    graph = Graph().parse(data_dir("ontologies") / f"{name}.ttl", format="turtle")
    terms = declared_terms(graph)
    assert len(terms) > 10
    missing = sorted(
        str(t) for t in terms
        if graph.value(t, RDFS.label) is None or graph.value(t, SKOS.definition) is None
    )
    assert missing == []


@pytest.mark.parametrize("name", ONTOLOGY_FILES)
def test_every_label_definition_and_description_is_in_english_and_italian(name: str) -> None:
    """One of each per language: the app picks by the user's language (issue 22)."""
    graph = Graph().parse(data_dir("ontologies") / f"{name}.ttl", format="turtle")
    problems = []
    for predicate in (RDFS.label, SKOS.definition, RE.description):
        for term in set(graph.subjects(predicate, None)):
            langs = sorted(str(v.language) for v in graph.objects(term, predicate))
            if langs != ["en", "it"]:
                problems.append(f"{term} {predicate}: {langs}")
    assert problems == []


def test_the_domains_tables_stay_english_beside_the_italian_labels() -> None:
    """The CLI, exports and explanations read the domain's tables: English, never at random."""
    from robethichor.ontology import load_domain

    domain = load_domain()
    assert domain.dispositions[str(PAPER.d3)] == ("d3: precedence to elderly",
                                                  "Give precedence to the elderly")
    assert domain.labels[str(PAPER.pregnant)] == "pregnant"


@pytest.mark.parametrize(
    ("name", "imports"),
    [("core", set()), ("paper", {"core"}), ("replication", {"paper"}), ("airport", {"paper"}),
     ("hospital", {"paper"})],
)
def test_each_file_is_a_versioned_ontology_with_its_imports(name: str, imports: set[str]) -> None:
    graph = Graph().parse(data_dir("ontologies") / f"{name}.ttl", format="turtle")
    iri = URIRef(f"https://w3id.org/robethichor/{name}")
    assert (iri, RDF.type, OWL.Ontology) in graph
    assert graph.value(iri, OWL.versionIRI) == URIRef(f"https://w3id.org/robethichor/{name}/0.1.0")
    assert set(graph.objects(iri, OWL.imports)) == {
        URIRef(f"https://w3id.org/robethichor/{i}") for i in imports
    }


def test_terms_the_rules_use_exist(ontology: Graph) -> None:
    classes = [AIR.Gate, AIR.Terminal, HOS.Ward, HOS.Department]
    for location in classes:
        assert (location, RDFS.subClassOf, RE.Location) in ontology
    assert ontology.value(AIR.Gate, RE.impliesContextClass) == AIR.Airport
    assert ontology.value(AIR.Terminal, RE.impliesContextClass) == AIR.Airport
    assert ontology.value(HOS.Ward, RE.impliesContextClass) == HOS.Hospital
    assert ontology.value(HOS.Department, RE.impliesContextClass) == HOS.Hospital
    for prop, domain, datatype in [
        (AIR.flightDepartureTime, AIR.Airport, "dateTime"),
        (AIR.flightGate, AIR.Airport, "string"),
        (AIR.boardingTime, AIR.Airport, "dateTime"),
        (AIR.gateChanged, AIR.Airport, "boolean"),
        (HOS.appointmentSlot, HOS.Hospital, "dateTime"),
        (HOS.careDepartment, HOS.Hospital, "string"),
    ]:
        assert (prop, RDFS.subPropertyOf, RE.contextAttribute) in ontology
        assert ontology.value(prop, RDFS.domain) == domain
        assert str(ontology.value(prop, RDFS.range)).endswith("#" + datatype)
    assert ontology.value(HOS.bodyTemperature, RDFS.domain) == RE.User
    assert str(ontology.value(HOS.bodyTemperature, RDFS.range)).endswith("#decimal")
    for term in (RE.age, RE.observedAt, RE.locatedAt, PAPER.rushing_to_flight, PAPER.elderly,
                 PAPER.infectious_symptoms):
        assert ontology.value(term, RDFS.label) is not None, term
    assert (AIR.Airport, RDFS.subClassOf, RE.TransportHub) in ontology
    assert (HOS.Hospital, RDFS.subClassOf, RE.HealthcareFacility) in ontology
    assert ontology.value(AIR.Airport, RE.legacyName) == Literal("airport")
    assert ontology.value(HOS.Hospital, RE.legacyName) == Literal("hospital")


# ------------------------------------------------------- published content


def test_the_27_activations_are_exactly_the_published_ones(ontology: Graph) -> None:
    published = load_json(REPLICATION / "disposition_activation.json")
    assert len(published) == 27
    legacy = {
        str(ontology.value(c, RE.legacyName)): c
        for c in ontology.subjects(RDFS.subClassOf, RE.StatusCondition)
    }
    assert set(legacy) == set(published)
    for key, dispositions in published.items():
        condition = legacy[key]
        assert condition == PAPER[key]
        assert set(ontology.objects(condition, RE.activates)) == {PAPER[d] for d in dispositions}
    # every class activating anything is one of the 27: the narrower conditions add nothing
    activating = {c for c in ontology.subjects(RE.activates, None)}
    assert activating == {PAPER[k] for k in published}


@pytest.mark.parametrize(
    ("narrower", "broader", "disposition"),
    [
        (PAPER.wheelchair_user, PAPER.disabled, PAPER.d12),
        (AIR.boarding_emergency, PAPER.unseen_time_emergency, PAPER.d11),
        (HOS.reduced_oxygen, PAPER.generic_medical_needs, PAPER.d6),
    ],
)
def test_narrower_conditions_inherit_their_broader_activation(
    ontology: Graph, narrower: URIRef, broader: URIRef, disposition: URIRef
) -> None:
    assert (narrower, RDFS.subClassOf, broader) in ontology
    assert list(ontology.objects(narrower, RE.activates)) == []
    inherited = {
        d for c in ontology.transitive_objects(narrower, RDFS.subClassOf)
        for d in ontology.objects(c, RE.activates)
    }
    assert inherited == {disposition}


def test_dispositions_carry_the_paper_descriptions(ontology: Graph) -> None:
    dispositions = set(ontology.subjects(RDF.type, RE.Disposition))
    assert dispositions == {PAPER[f"d{i}"] for i in range(1, 18)}
    expected_start = {
        1: "the injured", 2: "the pregnant", 3: "the elderly", 4: "the children",
        6: "one with general medical needs", 7: "the non-native speaker",
        9: "one traveling with a pet", 14: "one experiencing emotional distress",
        16: "one needing urgent diagnostic access", 17: "one recovering from surgery",
    }
    for i in range(1, 18):
        d = PAPER[f"d{i}"]
        description = str(ontology.value(d, RE.description))
        assert description.startswith("Give precedence to "), description
        if i in expected_start:
            assert description.startswith("Give precedence to " + expected_start[i]), description
        assert ontology.value(d, RE.legacyName) == Literal(f"d{i}")


def test_replication_task_implicates_all_17_positively(ontology: Graph) -> None:
    published = load_json(REPLICATION / "ethical_implications.json")
    implications = list(ontology.objects(PAPER.t1, RE.hasImplication))
    assert len(implications) == 17
    implicated = {}
    for implication in implications:
        assert implication == PAPER[f"t1-{local(ontology.value(implication, RE.implicates))}"]
        assert ontology.value(implication, RE.polarity) == RE.PositiveImpact
        implicated[ontology.value(implication, RE.implicates)] = implication
    assert set(implicated) == {PAPER[d] for d in published["t1"]}
    defaults = set(ontology.subjects(RE.isDefaultContendedTask, Literal(True)))
    assert defaults == {PAPER.t1}
    assert ontology.value(PAPER.scale, RE.minGrade) == Literal(0)
    assert ontology.value(PAPER.scale, RE.maxGrade) == Literal(5)


def test_scenario_tasks_have_both_polarities(ontology: Graph) -> None:
    polarities = set()
    for task in (AIR.navigateToGate, AIR.takeElevator, HOS.accompanyToRoom, HOS.traverseCorridor):
        assert (task, RDF.type, RE.Task) in ontology
        implications = list(ontology.objects(task, RE.hasImplication))
        assert implications, task
        polarities |= {ontology.value(i, RE.polarity) for i in implications}
    assert polarities == {RE.PositiveImpact, RE.NegativeImpact}


def local(term: object) -> str:
    return str(term).rsplit("#", 1)[1]


@pytest.mark.parametrize("persona", PERSONAS)
def test_persona_grades_equal_the_published_profile(persona: str) -> None:
    published = load_json(REPLICATION / "personas" / persona / "ethic_profiles.json")
    graph = Graph().parse(EXAMPLES / "personas" / persona / "ethic_profiles.ttl", format="turtle")
    ns = persona_ns(persona)
    profile = URIRef(ns + "profile")
    assert graph.value(profile, RE.profileOf) == URIRef(ns + "user")
    context_profiles = set(graph.objects(profile, RE.hasContextProfile))
    assert context_profiles == {URIRef(ns + c) for c in published}
    for context, grades in published.items():
        cp = URIRef(ns + context)
        assert graph.value(cp, RE.forContextClass) == CONTEXT_CLASS[context]
        found = {}
        for grade in graph.objects(cp, RE.hasGrade):
            disposition = local(graph.value(grade, RE.gradedDisposition))
            assert grade == URIRef(f"{ns}{context}-{disposition}")
            found[disposition] = graph.value(grade, RE.gradeValue).toPython()
        assert found == grades
        assert len(found) == 17


@pytest.mark.parametrize("context", ["airport", "hospital"])
@pytest.mark.parametrize("persona", PERSONAS)
def test_persona_status_equals_the_published_status(persona: str, context: str) -> None:
    published = load_json(REPLICATION / "personas" / persona / f"user_status_{context}.json")
    graph = Graph().parse(
        EXAMPLES / "personas" / persona / f"user_status_{context}.ttl", format="turtle"
    )
    ns = persona_ns(persona)
    status = URIRef(f"{ns}status-{context}")
    assert graph.value(status, RE.statusOf) == URIRef(ns + "user")
    true_ordered: list[tuple[int, str]] = []
    false: set[str] = set()
    for assertion in graph.objects(status, RE.hasAssertion):
        condition = local(graph.value(assertion, RE.condition))
        assert assertion == URIRef(f"{ns}status-{context}-{condition}")
        holds = graph.value(assertion, RE.holds)
        if holds is None or holds.toPython() is True:
            assert graph.value(assertion, RE.disclosable).toPython() is True
            true_ordered.append((graph.value(assertion, RE.disclosureOrder).toPython(), condition))
        else:
            assert graph.value(assertion, RE.disclosureOrder) is None
            false.add(condition)
    true_ordered.sort()
    assert [order for order, _ in true_ordered] == list(range(1, len(true_ordered) + 1))
    assert [c for _, c in true_ordered] == [k for k, v in published.items() if v]
    assert false == {k for k, v in published.items() if not v}


@pytest.mark.parametrize("context", ["airport", "hospital"])
def test_contexts_are_typed_with_their_class(context: str) -> None:
    published = load_json(REPLICATION / context / "context.json")
    assert published == {"location": context}
    graph = Graph().parse(EXAMPLES / context / "context.ttl", format="turtle")
    node = URIRef(f"https://w3id.org/robethichor/examples/replication/{context}#context")
    assert set(graph.objects(node, RDF.type)) == {CONTEXT_CLASS[context]}
