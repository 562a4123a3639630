"""Every rule in rules/, its boundary, its options, and the user's word beating it."""

from __future__ import annotations

from datetime import timedelta
from decimal import Decimal
from pathlib import Path

import pytest

from robethichor.ontology import (
    RuleOptions,
    Situation,
    load_context,
    load_domain,
    load_observations,
    load_profile,
    load_rules,
    load_status,
)
from robethichor.ontology._namespaces import AIR, HOS, PAPER, RE
from robethichor.ontology._rules import RULES_NS

ROOT = Path(__file__).resolve().parents[2]
PROFILE = ROOT / "examples" / "replication" / "personas" / "B" / "ethic_profiles.ttl"
OBSERVATIONS = ROOT / "examples" / "observations"

PREFIXES = """
@prefix :     <https://example.org/test#> .
@prefix re:   <https://w3id.org/robethichor/core#> .
@prefix paper: <https://w3id.org/robethichor/paper#> .
@prefix air:  <https://w3id.org/robethichor/airport#> .
@prefix hos:  <https://w3id.org/robethichor/hospital#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
@prefix xsd:  <http://www.w3.org/2001/XMLSchema#> .
"""
NOW = "2025-06-01T18:00:00Z"


@pytest.fixture(scope="module")
def domain():
    return load_domain()


@pytest.fixture(scope="module")
def profile(domain):
    return load_profile(PROFILE, domain=domain)


def _write(tmp_path: Path, name: str, body: str) -> Path:
    path = tmp_path / name
    path.write_text(PREFIXES + body)
    return path


def _situation(domain, profile, tmp_path, *, context: str, observations: str = "",
               status: str = "", options: RuleOptions | None = None) -> Situation:
    # These inputs are valid by construction; SHACL has its own tests, and
    # skipping it here keeps the rule tests fast.
    ctx = load_context(_write(tmp_path, "context.ttl", context), domain=domain, validate=False)
    stat = load_status(_write(tmp_path, "status.ttl", ":user a re:User .\n:status a "
                              "re:UserStatus ; re:statusOf :user .\n" + status),
                       domain=domain, validate=False)
    obs = None
    if observations:
        obs = load_observations(_write(tmp_path, "obs.ttl", observations), domain=domain,
                                validate=False)
    return Situation(domain, profile=profile, status=stat, context=ctx, observations=obs,
                     rule_options=options)


def _inferred(situation: Situation) -> dict[str, str]:
    return {c.term: c.inferred_by for c in situation.conditions if c.inferred_by}


def _at(minutes: int) -> str:
    from datetime import datetime

    base = datetime.fromisoformat(NOW.replace("Z", "+00:00"))
    return (base + timedelta(minutes=minutes)).isoformat()


AIRPORT = f':ctx a air:Airport ; re:observedAt "{NOW}"^^xsd:dateTime .\n'


def test_rule_files_are_documented_and_prepared():
    rules = load_rules()
    names = {r.name for r in rules}
    assert names >= {"context_from_location", "rushing_to_flight", "boarding_emergency",
                     "elderly", "infectious_symptoms"}
    for rule in rules:
        assert rule.iri == RULES_NS + rule.name
        assert rule.description.startswith(f"rule: {rule.name}")
        assert "concern:" in rule.description
    margins = {r.name: dict(r.parameters) for r in rules}
    assert margins["rushing_to_flight"] == {"margin": "rushing_margin"}
    assert margins["elderly"] == {"threshold": "elderly_age"}
    readme = (ROOT / "rules" / "README.md").read_text()
    for name in names:
        assert f"{name}.rq" in readme


@pytest.mark.parametrize(
    ("location_class", "expected"),
    [("air:Gate", AIR.Airport), ("air:Terminal", AIR.Airport), ("hos:Ward", HOS.Hospital),
     ("hos:Department", HOS.Hospital)],
)
def test_context_class_from_location(domain, profile, tmp_path, location_class, expected):
    s = _situation(domain, profile, tmp_path,
                   context=f":ctx re:locatedAt :here .\n:here a {location_class} .\n")
    assert s.context_classes == (str(expected),)
    assert [(i.predicate.endswith("#type"), i.object, i.rule) for i in s.inferences] == [
        (True, str(expected), RULES_NS + "context_from_location")
    ]
    # The inferred class selects the matching context profile of persona B.
    assert s.active_profile is not None and s.active_profile.context_class == str(expected)


def test_context_class_from_a_subclass_of_a_location_class(domain, profile, tmp_path):
    s = _situation(domain, profile, tmp_path, context=(
        ":JetBridge rdfs:subClassOf air:Gate .\n:ctx re:locatedAt :b7 .\n:b7 a :JetBridge .\n"))
    assert str(AIR.Airport) in s.context_classes


def test_an_asserted_context_class_is_not_reported_as_inferred(domain, profile, tmp_path):
    s = _situation(domain, profile, tmp_path,
                   context=":ctx a air:Airport ; re:locatedAt :g .\n:g a air:Gate .\n")
    assert s.context_classes == (str(AIR.Airport),)
    assert s.inferences == ()


@pytest.mark.parametrize(("minutes", "inferred"), [(45, True), (30, True), (0, True),
                                                   (46, False), (-5, False)])
def test_rushing_to_flight_boundary(domain, profile, tmp_path, minutes, inferred):
    s = _situation(domain, profile, tmp_path, context=AIRPORT + (
        f':ctx air:flightDepartureTime "{_at(minutes)}"^^xsd:dateTime .\n'))
    expected = {str(PAPER.rushing_to_flight): RULES_NS + "rushing_to_flight"} if inferred else {}
    assert _inferred(s) == expected


def test_rushing_margin_is_an_option(domain, profile, tmp_path):
    context = AIRPORT + f':ctx air:flightDepartureTime "{_at(50)}"^^xsd:dateTime .\n'
    wide = RuleOptions(rushing_margin=timedelta(minutes=60))
    assert str(PAPER.rushing_to_flight) in _inferred(
        _situation(domain, profile, tmp_path, context=context, options=wide))
    assert _inferred(_situation(domain, profile, tmp_path, context=context)) == {}


@pytest.mark.parametrize(("changed", "minutes", "inferred"),
                         [("true", 20, True), ("true", 5, True), ("true", 21, False),
                          ("false", 5, False), ("true", -1, False)])
def test_boarding_emergency_boundary(domain, profile, tmp_path, changed, minutes, inferred):
    s = _situation(domain, profile, tmp_path, context=AIRPORT + (
        f':ctx air:gateChanged {changed} ; air:boardingTime "{_at(minutes)}"^^xsd:dateTime .\n'))
    assert (str(AIR.boarding_emergency) in _inferred(s)) is inferred


def test_boarding_margin_is_an_option(domain, profile, tmp_path):
    context = AIRPORT + (
        f':ctx air:gateChanged true ; air:boardingTime "{_at(15)}"^^xsd:dateTime .\n')
    narrow = RuleOptions(boarding_margin=timedelta(minutes=10))
    assert _inferred(_situation(domain, profile, tmp_path, context=context, options=narrow)) == {}


@pytest.mark.parametrize(("age", "inferred"), [(65, True), (90, True), (64, False)])
def test_elderly_from_age(domain, profile, tmp_path, age, inferred):
    s = _situation(domain, profile, tmp_path, context=AIRPORT, status=f":user re:age {age} .\n")
    assert (_inferred(s) == {str(PAPER.elderly): RULES_NS + "elderly"}) is inferred


def test_elderly_threshold_is_an_option(domain, profile, tmp_path):
    s = _situation(domain, profile, tmp_path, context=AIRPORT, status=":user re:age 67 .\n",
                   options=RuleOptions(elderly_age=70))
    assert _inferred(s) == {}


@pytest.mark.parametrize(("temperature", "inferred"), [("38.0", True), ("39.5", True),
                                                       ("37.9", False)])
def test_infectious_symptoms_from_fever(domain, profile, tmp_path, temperature, inferred):
    s = _situation(domain, profile, tmp_path, context=":ctx a hos:Hospital .\n",
                   status=f":user hos:bodyTemperature {temperature} .\n")
    assert (str(PAPER.infectious_symptoms) in _inferred(s)) is inferred


def test_fever_threshold_is_an_option(domain, profile, tmp_path):
    s = _situation(domain, profile, tmp_path, context=":ctx a hos:Hospital .\n",
                   status=":user hos:bodyTemperature 38.2 .\n",
                   options=RuleOptions(fever_celsius=Decimal("38.5")))
    assert _inferred(s) == {}


def test_the_users_no_wins_over_a_rule(domain, profile, tmp_path):
    s = _situation(domain, profile, tmp_path, context=AIRPORT, status=(
        ":user re:age 80 .\n:status re:hasAssertion :no .\n"
        ":no a re:ConditionAssertion ; re:condition paper:elderly ; re:holds false .\n"))
    assert s.conditions == ()
    assert s.inferences == ()


def test_a_no_to_a_broader_condition_blocks_a_narrower_inference(domain, profile, tmp_path):
    s = _situation(domain, profile, tmp_path, context=AIRPORT + (
        f':ctx air:gateChanged true ; air:boardingTime "{_at(5)}"^^xsd:dateTime .\n'), status=(
        ":status re:hasAssertion :no .\n:no a re:ConditionAssertion ; "
        "re:condition paper:unseen_time_emergency ; re:holds false .\n"))
    assert _inferred(s) == {}


def test_an_asserted_condition_is_not_duplicated_by_a_rule(domain, profile, tmp_path):
    s = _situation(domain, profile, tmp_path, context=AIRPORT, status=(
        ":user re:age 80 .\n:status re:hasAssertion :yes .\n:yes a re:ConditionAssertion ; "
        "re:condition paper:elderly ; re:disclosureOrder 1 ; re:disclosable false .\n"))
    assert [(c.term, c.inferred_by, c.disclosable) for c in s.conditions] == [
        (str(PAPER.elderly), None, False)
    ]


def test_inferred_conditions_follow_the_asserted_ones(domain, profile, tmp_path):
    s = _situation(domain, profile, tmp_path, context=AIRPORT, status=(
        ":user re:age 70 .\n:status re:hasAssertion :a1, :a2 .\n"
        ":a1 a re:ConditionAssertion ; re:condition paper:injured ; re:disclosureOrder 1 .\n"
        ":a2 a re:ConditionAssertion ; re:condition paper:is_lost ; re:disclosureOrder 2 .\n"))
    assert [(c.term, c.order) for c in s.conditions] == [
        (str(PAPER.injured), 1), (str(PAPER.is_lost), 2), (str(PAPER.elderly), 3)]
    [inference] = [i for i in s.inferences if i.predicate == str(RE.condition)]
    assert inference.subject == "https://example.org/test#status-inferred-elderly"


def test_rules_run_to_a_fixpoint(domain, profile, tmp_path):
    folder = tmp_path / "rules"
    folder.mkdir()
    for rule in load_rules():
        if rule.name == "elderly":
            (folder / "elderly.rq").write_text(rule.path.read_text())
    (folder / "companion.rq").write_text(
        "# rule: companion\n# concern: a test rule fed by another rule's output.\n"
        "CONSTRUCT { ?status re:hasAssertion [ re:condition paper:anxiety ] . }\n"
        "WHERE { ?status re:hasAssertion ?a . ?a re:condition paper:elderly . }\n")
    s = _situation(domain, profile, tmp_path, context=AIRPORT, status=":user re:age 70 .\n",
                   options=RuleOptions(rules_dir=folder))
    assert _inferred(s) == {str(PAPER.elderly): RULES_NS + "elderly",
                            str(PAPER.anxiety): RULES_NS + "companion"}


def test_bobs_observations_infer_his_conditions(domain, profile):
    s = Situation(
        domain, profile=profile,
        status=load_status(OBSERVATIONS / "bob_status.ttl", domain=domain),
        context=load_context(OBSERVATIONS / "bob_context.ttl", domain=domain),
        observations=load_observations(OBSERVATIONS / "bob_airport.ttl", domain=domain),
    )
    assert s.context_classes == (str(AIR.Airport),)
    assert [c.term for c in s.conditions] == [
        str(PAPER.non_native_speaker), str(AIR.boarding_emergency), str(PAPER.elderly),
        str(PAPER.rushing_to_flight)]
    assert str(AIR.flightDepartureTime) in s.context_attributes
    # The rule's conditions count in the graded set like asserted ones.
    assert s.graded_set().weight(str(AIR.boarding_emergency)) > 0


def test_with_observations_returns_a_new_situation(domain, profile):
    base = Situation(
        domain, profile=profile,
        status=load_status(OBSERVATIONS / "bob_status.ttl", domain=domain),
        context=load_context(OBSERVATIONS / "bob_context.ttl", domain=domain),
    )
    observed = base.with_observations(
        load_observations(OBSERVATIONS / "bob_airport.ttl", domain=domain))
    assert [c.term for c in base.conditions] == [str(PAPER.non_native_speaker)]
    assert len(observed.conditions) == 4


def test_observations_alone_name_the_user_rules_apply_to(domain, tmp_path):
    from rdflib import Graph

    from robethichor.ontology import Profile

    context = load_context(OBSERVATIONS / "hospital_context.ttl", domain=domain)
    fever = load_observations(OBSERVATIONS / "hospital_fever.ttl", domain=domain)
    with_profile = Situation(domain, profile=load_profile(PROFILE, domain=domain), status=None,
                             context=context, observations=fever)
    assert with_profile.user == "https://w3id.org/robethichor/examples/personas/B#user"
    nobody = Profile(graph=Graph(), iri="urn:test:no-profile", user=None, source="<none>")
    alone = Situation(domain, profile=nobody, status=None, context=context, observations=fever)
    assert alone.user == "https://w3id.org/robethichor/examples/observations/hospital#patient"
    for s in (with_profile, alone):
        assert [(c.term, c.inferred_by) for c in s.conditions] == [
            (str(PAPER.infectious_symptoms), RULES_NS + "infectious_symptoms")]
        assert s.context_classes == (str(HOS.Hospital),)
    assert alone.active_profile is None


def test_a_missing_rules_folder_is_an_input_error(tmp_path):
    from robethichor._errors import InputError

    with pytest.raises(InputError, match="no such rules folder"):
        load_rules(RuleOptions(rules_dir=tmp_path / "absent"))


def test_a_malformed_rule_names_its_file(tmp_path):
    from robethichor._errors import InputError

    (tmp_path / "broken.rq").write_text("# rule: broken\nCONSTRUCT { ?a ?b } WHERE {")
    with pytest.raises(InputError) as caught:
        load_rules(RuleOptions(rules_dir=tmp_path))
    assert caught.value.source == str(tmp_path / "broken.rq")
