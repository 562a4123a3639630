"""Every constraint of the bundled SHACL shapes, with a conforming and a violating example.

Each case is a pair of small Turtle snippets validated over the bundled
ontologies: the conforming one must validate clean, the violating one must
produce a result of the named constraint component whose message names the
culprit term. The cases are written as pairs differing in the one fact at
fault, so a case cannot pass by accident (for example because the snippet is
ignored altogether).
"""

from __future__ import annotations

import dataclasses

import pytest
from rdflib import Graph, URIRef

from robethichor._resources import data_dir
from robethichor.ontology import ValidationReport, Violation
from robethichor.ontology._validation import load_shapes, validate

PREFIXES = """
@prefix re:    <https://w3id.org/robethichor/core#> .
@prefix paper: <https://w3id.org/robethichor/paper#> .
@prefix air:   <https://w3id.org/robethichor/airport#> .
@prefix hos:   <https://w3id.org/robethichor/hospital#> .
@prefix owl:   <http://www.w3.org/2002/07/owl#> .
@prefix rdfs:  <http://www.w3.org/2000/01/rdf-schema#> .
@prefix xsd:   <http://www.w3.org/2001/XMLSchema#> .
@prefix skos:  <http://www.w3.org/2004/02/skos/core#> .
@prefix ex:    <http://example.org/test#> .
@prefix legacy: <https://w3id.org/robethichor/legacy#> .
"""


@pytest.fixture(scope="module")
def ontology() -> Graph:
    graph = Graph()
    for name in ("core", "paper", "airport", "hospital"):
        graph.parse(data_dir("ontologies") / f"{name}.ttl", format="turtle")
    return graph


def parse(turtle: str) -> Graph:
    return Graph().parse(data=PREFIXES + turtle, format="turtle")


def grade(node: str, disposition: str = "paper:d1", value: str = "3") -> str:
    return f"{node} a re:Grade ; re:gradedDisposition {disposition} ; re:gradeValue {value} .\n"


PROFILE = (
    "ex:p a re:EthicalProfile ; re:profileOf ex:u ; re:hasContextProfile ex:cp .\n"
    "ex:cp a re:ContextProfile ; re:forContextClass air:Airport ; re:hasGrade ex:g1 .\n"
)


def profile_with(grade_text: str) -> str:
    return PROFILE + grade_text


ASSERTION = "ex:s a re:UserStatus ; re:statusOf ex:u ; re:hasAssertion ex:a .\n"


def assertion(body: str) -> str:
    return ASSERTION + f"ex:a a re:ConditionAssertion ; {body} .\n"


@dataclasses.dataclass(frozen=True)
class Case:
    name: str
    good: str
    bad: str
    constraint: str
    culprit: str  # a term (local name or literal) the message must name
    focus: str = ""  # local name the focus must end with; default: any
    severity: str = "Violation"


CASES = [
    # ---------------------------------------------------------------- grades
    Case(
        "grade value 'high' is not an integer",
        profile_with(grade("ex:g1", value="3")),
        profile_with(grade("ex:g1", value='"high"')),
        "DatatypeConstraintComponent",
        "high",
        focus="g1",
    ),
    Case(
        "grade -1 is below the scale",
        profile_with(grade("ex:g1", value="0")),
        profile_with(grade("ex:g1", value="-1")),
        "SPARQLConstraintComponent",
        "-1",
        focus="cp",
    ),
    Case(
        "grade 9 is above the scale 0..5",
        profile_with(grade("ex:g1", value="5")),
        profile_with(grade("ex:g1", value="9")),
        "SPARQLConstraintComponent",
        "9",
        focus="cp",
    ),
    Case(
        "grade names an unknown disposition",
        profile_with(grade("ex:g1", disposition="paper:d17")),
        profile_with(grade("ex:g1", disposition="paper:d99")),
        "OrConstraintComponent",
        "d99",
        focus="g1",
    ),
    Case(
        "grade of the paper's JSON names a disposition the domain does not know",
        profile_with(grade("ex:g1", disposition="paper:d17")),
        profile_with(grade("ex:g1", disposition="legacy:d99")),
        "OrConstraintComponent",
        "d99",
        focus="g1",
        severity="Warning",  # RobEthiChor-ROS ignores such a grade; so does the weight
    ),
    Case(
        "grade names no disposition",
        profile_with(grade("ex:g1")),
        profile_with("ex:g1 a re:Grade ; re:gradeValue 3 .\n"),
        "MinCountConstraintComponent",
        "g1",
        focus="g1",
    ),
    Case(
        "grade names two dispositions",
        profile_with(grade("ex:g1")),
        profile_with(grade("ex:g1") + "ex:g1 re:gradedDisposition paper:d2 .\n"),
        "MaxCountConstraintComponent",
        "g1",
        focus="g1",
    ),
    Case(
        "grade has no value",
        profile_with(grade("ex:g1")),
        profile_with("ex:g1 a re:Grade ; re:gradedDisposition paper:d1 .\n"),
        "MinCountConstraintComponent",
        "g1",
        focus="g1",
    ),
    Case(
        "grade has two values",
        profile_with(grade("ex:g1")),
        profile_with(grade("ex:g1") + "ex:g1 re:gradeValue 4 .\n"),
        "MaxCountConstraintComponent",
        "g1",
        focus="g1",
    ),
    # ------------------------------------------------------ context profiles
    Case(
        "two grades for one disposition",
        profile_with(grade("ex:g1") + "ex:cp re:hasGrade ex:g2 .\n" + grade("ex:g2", "paper:d2")),
        profile_with(grade("ex:g1") + "ex:cp re:hasGrade ex:g2 .\n" + grade("ex:g2", "paper:d1")),
        "SPARQLConstraintComponent",
        "d1",
        focus="cp",
    ),
    Case(
        "grade of a context profile is not typed re:Grade",
        profile_with(grade("ex:g1")),
        profile_with("ex:g1 re:gradedDisposition paper:d1 ; re:gradeValue 3 .\n"),
        "ClassConstraintComponent",
        "g1",
        focus="cp",
    ),
    Case(
        "context profile with no context class",
        profile_with(grade("ex:g1")),
        "ex:cp a re:ContextProfile ; re:hasGrade ex:g1 .\n" + grade("ex:g1"),
        "MinCountConstraintComponent",
        "cp",
        focus="cp",
    ),
    Case(
        "context profile with two context classes",
        profile_with(grade("ex:g1")),
        profile_with(grade("ex:g1") + "ex:cp re:forContextClass hos:Hospital .\n"),
        "MaxCountConstraintComponent",
        "cp",
        focus="cp",
    ),
    Case(
        "context profile bound to an unknown class",
        "ex:cp a re:ContextProfile ; re:forContextClass re:TransportHub .\n",
        "ex:cp a re:ContextProfile ; re:forContextClass ex:Spaceport .\n",
        "HasValueConstraintComponent",
        "Spaceport",
        focus="Spaceport",
    ),
    Case(
        "context profile bound to a class that is not a context class",
        "ex:cp a re:ContextProfile ; re:forContextClass hos:Hospital .\n",
        "ex:cp a re:ContextProfile ; re:forContextClass air:Gate .\n",
        "HasValueConstraintComponent",
        "Gate",
        focus="Gate",
    ),
    # ------------------------------------------------------ ethical profiles
    Case(
        "two context profiles for one class",
        PROFILE + grade("ex:g1") + "ex:p re:hasContextProfile ex:cp2 .\n"
        "ex:cp2 a re:ContextProfile ; re:forContextClass hos:Hospital .\n",
        PROFILE + grade("ex:g1") + "ex:p re:hasContextProfile ex:cp2 .\n"
        "ex:cp2 a re:ContextProfile ; re:forContextClass air:Airport .\n",
        "SPARQLConstraintComponent",
        "Airport",
        focus="p",
    ),
    Case(
        "profile of two users",
        PROFILE + grade("ex:g1"),
        PROFILE + grade("ex:g1") + "ex:p re:profileOf ex:v .\n",
        "MaxCountConstraintComponent",
        "p",
        focus="p",
    ),
    Case(
        "context profile of a profile is not typed",
        PROFILE + grade("ex:g1"),
        "ex:p a re:EthicalProfile ; re:hasContextProfile ex:cp .\n"
        "ex:cp re:forContextClass air:Airport .\n",
        "ClassConstraintComponent",
        "cp",
        focus="p",
    ),
    # -------------------------------------------------------------- statuses
    Case(
        "status value 'yes'",
        assertion("re:condition paper:injured ; re:holds true"),
        assertion('re:condition paper:injured ; re:holds "yes"'),
        "DatatypeConstraintComponent",
        "yes",
        focus="a",
    ),
    Case(
        "two holds values",
        assertion("re:condition paper:injured ; re:holds false"),
        assertion("re:condition paper:injured ; re:holds true, false"),
        "MaxCountConstraintComponent",
        "more than one value",
        focus="a",
    ),
    Case(
        "unknown condition",
        assertion("re:condition paper:elderly"),
        assertion("re:condition paper:levitating"),
        "OrConstraintComponent",
        "levitating",
        focus="levitating",
    ),
    Case(
        "condition of the paper's JSON unknown to the domain",
        assertion("re:condition paper:elderly"),
        assertion("re:condition legacy:levitating"),
        "OrConstraintComponent",
        "levitating",
        focus="levitating",
        severity="Warning",  # a status key unknown to the activation file: ROS ignores it
    ),
    Case(
        "condition that is a disposition, not a condition",
        assertion("re:condition air:boarding_emergency"),
        assertion("re:condition paper:d1"),
        "OrConstraintComponent",
        "d1",
        focus="d1",
    ),
    Case(
        "assertion without condition",
        assertion("re:condition paper:injured ; re:holds true"),
        assertion("re:holds true"),
        "MinCountConstraintComponent",
        "a",
        focus="a",
    ),
    Case(
        "assertion with two conditions",
        assertion("re:condition paper:injured"),
        assertion("re:condition paper:injured, paper:pregnant"),
        "MaxCountConstraintComponent",
        "a",
        focus="a",
    ),
    Case(
        "disclosable 'no'",
        assertion("re:condition paper:injured ; re:disclosable false"),
        assertion('re:condition paper:injured ; re:disclosable "no"'),
        "DatatypeConstraintComponent",
        "no",
        focus="a",
    ),
    Case(
        "two disclosable values",
        assertion("re:condition paper:injured ; re:disclosable true"),
        assertion("re:condition paper:injured ; re:disclosable true, false"),
        "MaxCountConstraintComponent",
        "a",
        focus="a",
    ),
    Case(
        "disclosure order 'first'",
        assertion("re:condition paper:injured ; re:disclosureOrder 1"),
        assertion('re:condition paper:injured ; re:disclosureOrder "first"'),
        "DatatypeConstraintComponent",
        "first",
        focus="a",
    ),
    Case(
        "disclosure order 0",
        assertion("re:condition paper:injured ; re:disclosureOrder 2"),
        assertion("re:condition paper:injured ; re:disclosureOrder 0"),
        "MinInclusiveConstraintComponent",
        "0",
        focus="a",
    ),
    Case(
        "two disclosure orders",
        assertion("re:condition paper:injured ; re:disclosureOrder 2"),
        assertion("re:condition paper:injured ; re:disclosureOrder 2, 3"),
        "MaxCountConstraintComponent",
        "a",
        focus="a",
    ),
    Case(
        "status of two users",
        assertion("re:condition paper:injured"),
        assertion("re:condition paper:injured") + "ex:s re:statusOf ex:v .\n",
        "MaxCountConstraintComponent",
        "s",
        focus="s",
    ),
    Case(
        "assertion of a status is not typed",
        assertion("re:condition paper:injured"),
        ASSERTION + "ex:a re:condition paper:injured .\n",
        "ClassConstraintComponent",
        "a",
        focus="s",
    ),
    # -------------------------------------------------------------- contexts
    Case(
        "context with no known class",
        "ex:ctx a air:Airport ; air:flightGate \"11\" .\n",
        "ex:ctx a ex:Spaceport ; air:flightGate \"11\" .\n",
        "SPARQLConstraintComponent",
        "Spaceport",
        focus="ctx",
    ),
    Case(
        "context with no class at all, located somewhere unknown",
        "ex:ctx re:locatedAt ex:g . ex:g a air:Gate .\n",
        "ex:ctx re:locatedAt ex:g . ex:g a ex:Dock .\n",
        "SPARQLConstraintComponent",
        "ctx",
        focus="ctx",
    ),
    Case(
        "context attribute of the wrong datatype",
        'ex:ctx a air:Airport ; air:gateChanged true ; hos:careDepartment "orthopedics"@en .\n',
        'ex:ctx a air:Airport ; air:gateChanged "yes" .\n',
        "SPARQLConstraintComponent",
        "gateChanged",
        focus="ctx",
    ),
    Case(
        "context dateTime attribute given as a plain string",
        'ex:ctx a air:Airport ; air:flightDepartureTime "2025-06-01T20:30:00"^^xsd:dateTime .\n',
        'ex:ctx a air:Airport ; air:flightDepartureTime "20:30" .\n',
        "SPARQLConstraintComponent",
        "20:30",
        focus="ctx",
    ),
    Case(
        "context located at an untyped location (a warning)",
        "ex:ctx a air:Airport ; re:locatedAt ex:g . ex:g a air:Gate .\n",
        "ex:ctx a air:Airport ; re:locatedAt ex:g .\n",
        "ClassConstraintComponent",
        "g",
        focus="ctx",
        severity="Warning",
    ),
    # --------------------------------------------------------------- domains
    Case(
        "condition activating nothing",
        "ex:c a owl:Class ; rdfs:subClassOf re:StatusCondition ; re:activates paper:d1 .\n",
        "ex:c a owl:Class ; rdfs:subClassOf re:StatusCondition .\n",
        "SPARQLConstraintComponent",
        "test#c",
        focus="c",
        severity="Warning",  # RobEthiChor-ROS accepts an empty activation list
    ),
    Case(
        "condition activating only through a broader condition conforms",
        "ex:c a owl:Class ; rdfs:subClassOf paper:injured .\n",
        "ex:c a owl:Class ; rdfs:subClassOf ex:b . ex:b rdfs:subClassOf re:StatusCondition .\n",
        "SPARQLConstraintComponent",
        "test#c",
        focus="c",
        severity="Warning",  # RobEthiChor-ROS accepts an empty activation list
    ),
    Case(
        "condition activating an unknown disposition",
        "ex:c rdfs:subClassOf re:StatusCondition ; re:activates paper:d2 .\n",
        "ex:c rdfs:subClassOf re:StatusCondition ; re:activates paper:d2, paper:d42 .\n",
        "SPARQLConstraintComponent",
        "d42",
        focus="c",
    ),
    Case(
        "disposition without description",
        'ex:d a re:Disposition ; rdfs:label "d" ; re:description "Give precedence to testers" .\n',
        'ex:d a re:Disposition ; rdfs:label "d" .\n',
        "MinCountConstraintComponent",
        "test#d",
        focus="d",
    ),
    Case(
        "disposition without label",
        'ex:d a re:Disposition ; rdfs:label "d" ; re:description "Give precedence to testers" .\n',
        'ex:d a re:Disposition ; re:description "Give precedence to testers" .\n',
        "MinCountConstraintComponent",
        "test#d",
        focus="d",
    ),
    Case(
        "implication without polarity",
        "ex:t a re:Task ; re:hasImplication ex:i .\n"
        "ex:i a re:EthicalImplication ; re:implicates paper:d1 ; re:polarity re:NegativeImpact .\n",
        "ex:t a re:Task ; re:hasImplication ex:i .\n"
        "ex:i a re:EthicalImplication ; re:implicates paper:d1 .\n",
        "MinCountConstraintComponent",
        "test#i",
        focus="i",
    ),
    Case(
        "implication with both polarities",
        "ex:i a re:EthicalImplication ; re:implicates paper:d1 ; re:polarity re:PositiveImpact .\n",
        "ex:i a re:EthicalImplication ; re:implicates paper:d1 ;"
        " re:polarity re:PositiveImpact, re:NegativeImpact .\n",
        "MaxCountConstraintComponent",
        "test#i",
        focus="i",
    ),
    Case(
        "implication with an unknown polarity",
        "ex:i a re:EthicalImplication ; re:implicates paper:d1 ; re:polarity re:PositiveImpact .\n",
        "ex:i a re:EthicalImplication ; re:implicates paper:d1 ; re:polarity ex:Neutral .\n",
        "InConstraintComponent",
        "Neutral",
        focus="i",
    ),
    Case(
        "implication of no disposition",
        "ex:i a re:EthicalImplication ; re:implicates paper:d1 ; re:polarity re:PositiveImpact .\n",
        "ex:i a re:EthicalImplication ; re:polarity re:PositiveImpact .\n",
        "MinCountConstraintComponent",
        "test#i",
        focus="i",
    ),
    Case(
        "implication of two dispositions",
        "ex:i a re:EthicalImplication ; re:implicates paper:d1 ; re:polarity re:PositiveImpact .\n",
        "ex:i a re:EthicalImplication ; re:implicates paper:d1, paper:d2 ;"
        " re:polarity re:PositiveImpact .\n",
        "MaxCountConstraintComponent",
        "test#i",
        focus="i",
    ),
    Case(
        "implication of an unknown disposition",
        "ex:i a re:EthicalImplication ; re:implicates paper:d3 ; re:polarity re:PositiveImpact .\n",
        "ex:i a re:EthicalImplication ; re:implicates paper:d30 ;"
        " re:polarity re:PositiveImpact .\n",
        "ClassConstraintComponent",
        "d30",
        focus="i",
    ),
    Case(
        "untyped implication of a task",
        "ex:t a re:Task ; re:hasImplication ex:i .\n"
        "ex:i a re:EthicalImplication ; re:implicates paper:d1 ; re:polarity re:PositiveImpact .\n",
        "ex:t a re:Task ; re:hasImplication ex:i .\n"
        "ex:i re:implicates paper:d1 ; re:polarity re:PositiveImpact .\n",
        "ClassConstraintComponent",
        "test#i",
        focus="t",
    ),
    Case(
        "default contended task flag 'yes'",
        "ex:t a re:Task ; re:isDefaultContendedTask false .\n",
        'ex:t a re:Task ; re:isDefaultContendedTask "yes" .\n',
        "DatatypeConstraintComponent",
        "yes",
        focus="t",
    ),
    Case(
        "two default contended task flags",
        "ex:t a re:Task ; re:isDefaultContendedTask true .\n",
        "ex:t a re:Task ; re:isDefaultContendedTask true, false .\n",
        "MaxCountConstraintComponent",
        "test#t",
        focus="t",
    ),
    Case(
        "grade scale without a minimum",
        "ex:sc a re:GradeScale ; re:minGrade 0 ; re:maxGrade 7 .\n",
        "ex:sc a re:GradeScale ; re:maxGrade 7 .\n",
        "MinCountConstraintComponent",
        "(found no value)",
        focus="sc",
    ),
    Case(
        "grade scale with a text maximum",
        "ex:sc a re:GradeScale ; re:minGrade 0 ; re:maxGrade 7 .\n",
        'ex:sc a re:GradeScale ; re:minGrade 0 ; re:maxGrade "seven" .\n',
        "DatatypeConstraintComponent",
        "seven",
        focus="sc",
    ),
    Case(
        "grade scale with a negative minimum",
        "ex:sc a re:GradeScale ; re:minGrade 0 ; re:maxGrade 7 .\n",
        "ex:sc a re:GradeScale ; re:minGrade -2 ; re:maxGrade 7 .\n",
        "MinInclusiveConstraintComponent",
        "-2",
        focus="sc",
    ),
    Case(
        "grade scale with minimum above maximum",
        "ex:sc a re:GradeScale ; re:minGrade 0 ; re:maxGrade 7 .\n",
        "ex:sc a re:GradeScale ; re:minGrade 8 ; re:maxGrade 7 .\n",
        "SPARQLConstraintComponent",
        "8",
        focus="sc",
    ),
    Case(
        "location class implying an unknown context class",
        "ex:Dock rdfs:subClassOf re:Location ; re:impliesContextClass re:TransportHub .\n",
        "ex:Dock rdfs:subClassOf re:Location ; re:impliesContextClass ex:Port .\n",
        "SPARQLConstraintComponent",
        "Port",
        focus="Dock",
    ),
]


def matching(report: ValidationReport, case: Case) -> list[Violation]:
    return [
        v
        for v in report.violations
        if v.constraint == case.constraint
        and v.severity == case.severity
        and v.focus.endswith(case.focus)
    ]


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_conforming_example(case: Case, ontology: Graph) -> None:
    report = validate(parse(case.good), ontology=ontology)
    assert report.conforms, report.text()
    assert not report.violations, report.text()


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_violating_example(case: Case, ontology: Graph) -> None:
    report = validate(parse(case.bad), ontology=ontology)
    found = matching(report, case)
    assert found, report.text()
    assert any(case.culprit in v.message for v in found), report.text()
    assert report.conforms is (case.severity != "Violation")


def test_negative_grade_without_any_scale() -> None:
    """With no grade scale in the ontologies a grade must still be non-negative."""
    core = Graph().parse(data_dir("ontologies") / "core.ttl", format="turtle")
    core += parse('ex:dx a re:Disposition ; rdfs:label "dx" ; re:description "Give precedence" .')
    hub = PROFILE.replace("air:Airport", "re:TransportHub")
    good = parse(hub + grade("ex:g1", disposition="ex:dx", value="70"))
    bad = parse(hub + grade("ex:g1", disposition="ex:dx", value="-3"))
    assert validate(good, ontology=core).conforms
    report = validate(bad, ontology=core)
    assert not report.conforms
    (v,) = report.violations
    assert v.constraint == "SPARQLConstraintComponent"
    assert "-3" in v.message and "non-negative" in v.message and "test#g1" in v.message
    assert v.focus.endswith("#cp")


def test_message_names_grade_and_scale_bounds(ontology: Graph) -> None:
    report = validate(parse(profile_with(grade("ex:g1", value="9"))), ontology=ontology)
    (v,) = report.violations
    assert v.focus == "http://example.org/test#cp"
    assert v.value == "9"
    assert "http://example.org/test#g1" in v.message
    assert "from 0 to 5" in v.message and "paper:scale" in v.message


def test_core_constraint_messages_have_their_placeholders_filled(ontology: Graph) -> None:
    report = validate(parse(profile_with(grade("ex:g1", value='"high"'))), ontology=ontology)
    (v,) = report.violations
    assert "{$" not in v.message and "{?" not in v.message
    assert "http://example.org/test#g1" in v.message and '"high"' in v.message
    assert v.path == "https://w3id.org/robethichor/core#gradeValue"


def test_validate_does_not_mutate_data(ontology: Graph) -> None:
    data = parse(profile_with(grade("ex:g1", value="9")))
    before = set(data)
    validate(data, ontology=ontology)
    assert set(data) == before


def test_ontology_is_needed_to_know_terms() -> None:
    """Without the ontology nothing is known: the disposition is reported unknown."""
    report = validate(parse(profile_with(grade("ex:g1"))))
    assert any(
        v.constraint == "OrConstraintComponent" and "paper:d1" in v.message
        for v in report.violations
    ), report.text()


def test_report_is_sorted_and_renders_text_and_json(ontology: Graph) -> None:
    data = parse(
        profile_with(grade("ex:g1", value="9"))
        + "ex:cp re:hasGrade ex:g0 .\n"
        + grade("ex:g0", disposition="legacy:d99")
        + "ex:ctx a air:Airport ; re:locatedAt ex:nowhere .\n"
    )
    first = validate(data, ontology=ontology)
    second = validate(data, ontology=ontology)
    assert first == second
    severities = [v.severity for v in first.violations]
    assert severities == sorted(severities, key=["Violation", "Warning", "Info"].index)
    assert [v.focus for v in first.violations if v.severity == "Violation"] == sorted(
        v.focus for v in first.violations if v.severity == "Violation"
    )
    lines = first.text(source="p.ttl").splitlines()
    assert len(lines) == len(first.violations) == 3
    assert lines[0].startswith("p.ttl: http://example.org/test#cp — SPARQLConstraintComponent — ")
    # warnings after violations, by focus: the unknown disposition, the untyped location
    assert lines[1].startswith("p.ttl: [warning] http://example.org/test#ctx — ")
    assert lines[2].startswith(
        "p.ttl: [warning] http://example.org/test#g0 — OrConstraintComponent — ")
    assert "legacy:d99" in lines[2]
    assert [v.focus for v in first.errors] == ["http://example.org/test#cp"]
    assert len(first.warnings) == 2
    as_json = first.as_json()
    assert as_json["conforms"] is False
    assert as_json["violations"][0]["value"] == "9"
    assert set(as_json["violations"][0]) == {
        "focus", "path", "value", "constraint", "message", "shape", "severity",
        "focus_short", "value_short",
    }


def test_clean_report_text(ontology: Graph) -> None:
    report = validate(parse(profile_with(grade("ex:g1"))), ontology=ontology)
    assert report == ValidationReport(conforms=True, violations=())
    assert report.text(source="x.ttl") == "x.ttl: conforms"


def test_custom_shapes_replace_the_bundled_ones(ontology: Graph) -> None:
    shapes = Graph().parse(
        data="""
        @prefix sh: <http://www.w3.org/ns/shacl#> .
        @prefix re: <https://w3id.org/robethichor/core#> .
        <urn:s> a sh:NodeShape ; sh:targetClass re:Grade ;
            sh:property [ sh:path re:gradeValue ; sh:maxInclusive 2 ;
                          sh:message "too high: {$value}" ] .
        """,
        format="turtle",
    )
    report = validate(parse(profile_with(grade("ex:g1", value="9"))), shapes=shapes)
    (v,) = report.violations
    assert v.constraint == "MaxInclusiveConstraintComponent" and v.message == 'too high: "9"'


def test_load_shapes_is_cached() -> None:
    assert load_shapes() is load_shapes()
    assert len(load_shapes()) > 100


def test_batch_of_many_profiles_attributes_each_result(ontology: Graph) -> None:
    """The experiments validate a directory in one call: 50 profiles x 17 grades."""
    text = ""
    for i in range(50):
        text += (
            f"ex:p{i} a re:EthicalProfile ; re:hasContextProfile ex:cp{i} .\n"
            f"ex:cp{i} a re:ContextProfile ; re:forContextClass air:Airport ;"
            + " re:hasGrade "
            + ", ".join(f"ex:g{i}-{d}" for d in range(1, 18))
            + " .\n"
        )
        text += "".join(grade(f"ex:g{i}-{d}", f"paper:d{d}", str(d % 6)) for d in range(1, 18))
    text += grade("ex:g7-3", "paper:d3", "6")  # second value: out of scale and MaxCount
    data = parse(text)
    report = validate(data, ontology=ontology)
    assert {(v.focus.rsplit("#", 1)[1], v.constraint) for v in report.violations} == {
        ("g7-3", "MaxCountConstraintComponent"),
        ("cp7", "SPARQLConstraintComponent"),
    }


def test_background_ontology_is_not_revalidated(ontology: Graph) -> None:
    """Domain checks apply to what ``data`` describes; the ontology is background knowledge."""
    broken_domain = Graph()
    broken_domain += ontology
    broken_domain += parse("ex:c a owl:Class ; rdfs:subClassOf re:StatusCondition .")
    # validated as data, the broken condition is reported ...
    as_data = validate(broken_domain)
    assert [v.focus for v in as_data.violations] == ["http://example.org/test#c"]
    # ... as background of a profile it is not, while the profile itself still is checked
    profile = parse(profile_with(grade("ex:g1", value="9")))
    report = validate(profile, ontology=broken_domain)
    assert [v.focus for v in report.violations] == ["http://example.org/test#cp"]
    # a term the data describes is checked even when the ontology also describes it
    touched = validate(parse('ex:c rdfs:label "c" .'), ontology=broken_domain)
    assert [v.focus for v in touched.violations] == ["http://example.org/test#c"]
    fixed = validate(parse("ex:c re:activates paper:d1 ."), ontology=broken_domain)
    assert fixed.conforms, fixed.text()


def test_bundled_shapes_work_with_plain_pyshacl() -> None:
    """Outside robethichor (no foreground marks) the shapes check every node."""
    import pyshacl

    data = Graph().parse(data_dir("ontologies") / "core.ttl", format="turtle")
    data += parse("ex:c a owl:Class ; rdfs:subClassOf re:StatusCondition .")
    conforms, results, _ = pyshacl.validate(
        data, shacl_graph=load_shapes(), inference="none", advanced=True
    )
    assert not conforms
    focus = set(results.objects(None, URIRef("http://www.w3.org/ns/shacl#focusNode")))
    assert focus == {URIRef("http://example.org/test#c")}
