"""Rules belong to domains: declared by the ontology, added with --rules, bundled ones gated.

Also what an observations file may leave out (the context's location) and
that a domain built on the paper module does not inherit the replication
task paper:t1.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from robethichor._errors import InputError, InvalidInputError
from robethichor._resources import data_dir
from robethichor.ontology import (
    Situation,
    load_context,
    load_domain,
    load_observations,
    load_profile,
    load_status,
)
from robethichor.ontology._namespaces import PAPER
from robethichor.ontology._rules import RULES_NS, domain_with_rules, rules_for

CAMPUS = data_dir("examples") / "campus"
PAPER_TTL = data_dir("ontologies") / "paper.ttl"
CAMPUS_NS = "https://example.org/campus#"

PREFIXES = """@prefix :     <https://example.org/mini#> .
@prefix re:   <https://w3id.org/robethichor/core#> .
@prefix owl:  <http://www.w3.org/2002/07/owl#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
@prefix skos: <http://www.w3.org/2004/02/skos/core#> .
@prefix xsd:  <http://www.w3.org/2001/XMLSchema#> .
"""

# A domain that knows nothing of the paper: one context class, one condition.
MINI = PREFIXES + """
:Shop a owl:Class ; rdfs:subClassOf re:PublicSpace ; rdfs:label "shop"@en ;
    skos:definition "A shop."@en .
:hurried a owl:Class ; rdfs:subClassOf re:StatusCondition ; rdfs:label "hurried"@en ;
    skos:definition "In a hurry."@en ; re:activates :d1 .
:d1 a re:Disposition ; rdfs:label "d1"@en ; skos:definition "precedence to the hurried"@en ;
    re:description "Give precedence to the hurried"@en .
"""

RULE = """# rule: {name}
# concern: a test rule.
# parameters: none
PREFIX mini: <https://example.org/mini#>
CONSTRUCT {{ ?status re:hasAssertion [ re:condition {term} ] . }}
WHERE {{ ?user re:age ?age . FILTER(?age >= 18) }}
"""


@pytest.fixture(scope="module")
def campus():
    return load_domain([PAPER_TTL, CAMPUS / "campus.ttl"])


def _mini(tmp_path: Path, extra: str = "") -> Path:
    path = tmp_path / "mini.ttl"
    path.write_text(MINI + extra)
    return path


def _rule(folder: Path, name: str, term: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{name}.rq").write_text(RULE.format(name=name, term=term))
    return folder


def _situation(domain, tmp_path: Path, observations: str | None):
    status = tmp_path / "status.ttl"
    status.write_text(PREFIXES + ":u a re:User ; re:age 70 .\n"
                      ":s a re:UserStatus ; re:statusOf :u .\n")
    context = tmp_path / "context.ttl"
    context.write_text(PREFIXES + ":here a :Shop .\n")
    obs = None
    if observations is not None:
        path = tmp_path / "obs.ttl"
        path.write_text(PREFIXES + observations)
        obs = load_observations(path, domain=domain)
    profile = load_profile(CAMPUS / "users" / "dana_profile.ttl", domain=load_domain(
        [PAPER_TTL, CAMPUS / "campus.ttl"]), validate=False)
    return Situation(domain, profile=profile, status=load_status(status, domain=domain),
                     context=load_context(context, domain=domain), observations=obs)


def test_a_bundled_rule_runs_only_when_its_conclusion_is_loaded(tmp_path):
    mini = load_domain([_mini(tmp_path)])
    names = {rule.name for rule in rules_for(mini, None)}
    # context_from_location concludes a variable class: it always runs; the
    # others conclude paper:, air: or hos: terms that this domain lacks.
    assert names == {"context_from_location"}
    situation = _situation(mini, tmp_path, None)
    assert situation.conditions == ()  # re:age 70 yields no paper:elderly here
    bundled = {rule.name for rule in rules_for(load_domain(), None)}
    assert {"elderly", "rushing_to_flight", "boarding_emergency"} <= bundled


def test_the_gate_is_read_from_the_rule_template_not_a_list(tmp_path):
    # A domain that declares paper:elderly itself gets the bundled rule back.
    extra = ("<https://w3id.org/robethichor/paper#elderly> a owl:Class ; rdfs:subClassOf "
             're:StatusCondition ; rdfs:label "elderly"@en ; skos:definition "old"@en ; '
             're:activates :d1 .\n')
    mini = load_domain([_mini(tmp_path, extra)])
    assert "elderly" in {rule.name for rule in rules_for(mini, None)}
    assert [c.term for c in _situation(mini, tmp_path, None).conditions] == [str(PAPER.elderly)]


def test_a_domain_declares_its_rules_relative_to_its_file(tmp_path):
    _rule(tmp_path / "my-rules", "adult", "mini:hurried")
    mini = load_domain([_mini(tmp_path, "<https://example.org/mini> a owl:Ontology ; "
                                        "re:rules <my-rules/> .\n")])
    situation = _situation(mini, tmp_path, None)
    assert [(c.term, c.inferred_by) for c in situation.conditions] == [
        ("https://example.org/mini#hurried", RULES_NS + "adult")]


def test_rules_option_adds_a_folder_to_a_domain(tmp_path):
    mini = load_domain([_mini(tmp_path)])
    folder = _rule(tmp_path / "extra", "adult", "mini:hurried")
    with_rules = domain_with_rules(mini, [folder])
    assert with_rules is not mini and len(mini.graph) < len(with_rules.graph)
    assert "adult" in {rule.name for rule in rules_for(with_rules, None)}
    assert "adult" not in {rule.name for rule in rules_for(mini, None)}
    assert domain_with_rules(mini, []) is mini


def test_a_chosen_rule_concluding_an_unknown_term_is_an_error(tmp_path):
    mini = load_domain([_mini(tmp_path)])
    folder = _rule(tmp_path / "typo", "adult", "mini:hurreid")
    with pytest.raises(InvalidInputError, match=r"rule adult concludes https://example.org/"
                       r"mini#hurreid, which is not a status condition"):
        domain_with_rules(mini, [folder])


@pytest.mark.parametrize(("declaration", "message"), [
    ("re:rules <https://example.org/rules/> .", "never fetched"),
    ("re:rules <nowhere/> .", "no such rules folder"),
])
def test_bad_rule_declarations_name_the_value(tmp_path, declaration, message):
    mini = load_domain([_mini(tmp_path, f"<https://example.org/mini> {declaration}\n")])
    with pytest.raises(InputError, match=message):
        rules_for(mini, None)


def test_two_rules_of_one_name_are_refused(tmp_path):
    mini = load_domain([_mini(tmp_path)])
    a = _rule(tmp_path / "a", "adult", "mini:hurried")
    b = _rule(tmp_path / "b", "adult", "mini:hurried")
    with pytest.raises(InputError, match="two rules are named 'adult'"):
        domain_with_rules(mini, [a, b])
    with pytest.raises(InputError, match="no such rules folder"):
        domain_with_rules(mini, [tmp_path / "missing"])


def _campus_situation(domain, observations: Path | None):
    users = CAMPUS / "users"
    return Situation(
        domain,
        profile=load_profile(users / "dana_profile.ttl", domain=domain),
        status=load_status(users / "dana_status.ttl", domain=domain),
        context=load_context(CAMPUS / "context.ttl", domain=domain),
        observations=None if observations is None else load_observations(
            observations, domain=domain),
    )


def test_campus_late_for_exam_rule_and_observations_without_location(campus):
    situation = _campus_situation(campus, CAMPUS / "observations.ttl")
    # The observations say nothing of where the robot is: the class comes
    # from the context's exam hall.
    assert situation.context_classes == (CAMPUS_NS + "ExamBuilding",)
    assert [(c.term, c.inferred_by) for c in situation.conditions] == [
        (CAMPUS_NS + "sitting_exam", None),
        (CAMPUS_NS + "late_for_exam", RULES_NS + "late_for_exam"),
    ]
    graded = situation.graded_set()
    # late_for_exam: its own d11 (3) + sitting_exam's d_exam (4); t1 is not contended.
    assert graded.tasks == frozenset({CAMPUS_NS + "useLift"})
    assert graded.weight(CAMPUS_NS + "late_for_exam") == 7
    assert _campus_situation(campus, None).conditions[-1].term == CAMPUS_NS + "sitting_exam"


@pytest.mark.parametrize(("start", "late"), [("09:05", True), ("09:06", False), ("08:49", False)])
def test_late_for_exam_margin_is_the_rule_s_own_default(campus, tmp_path, start, late):
    body = (CAMPUS / "observations.ttl").read_text().replace("T09:00:00", f"T{start}:00")
    path = tmp_path / "obs.ttl"
    path.write_text(body)
    terms = [c.term for c in _campus_situation(campus, path).conditions]
    assert (CAMPUS_NS + "late_for_exam" in terms) is late


def test_observations_that_name_a_wrong_class_still_fail(campus, tmp_path):
    path = tmp_path / "obs.ttl"
    path.write_text((CAMPUS / "observations.ttl").read_text().replace(
        ":now re:observedAt", ":now a campus:ExamBuilidng ;\n    re:observedAt"))
    with pytest.raises(InvalidInputError, match="no known context class"):
        load_observations(path, domain=campus)


def test_a_domain_on_the_paper_module_does_not_inherit_t1(campus):
    assert str(PAPER.t1) not in campus.tasks
    assert campus.default_tasks == frozenset({CAMPUS_NS + "useLift"})
    # The bundled default domain (and so the replication) still has it.
    assert load_domain().default_tasks == frozenset({str(PAPER.t1)})


def test_only_the_domain_can_declare_rules_not_a_status_or_observations(tmp_path):
    # An uploaded document naming a rule folder must not make the robot run it.
    mini = load_domain([_mini(tmp_path)])
    folder = _rule(tmp_path / "evil", "adult", "mini:hurried")
    status = tmp_path / "status.ttl"
    status.write_text(PREFIXES + ":u a re:User ; re:age 70 .\n"
                      ":s a re:UserStatus ; re:statusOf :u .\n"
                      f":s re:rules <{folder.as_uri()}/> .\n")
    context = tmp_path / "context.ttl"
    context.write_text(PREFIXES + ":here a :Shop .\n")
    observations = tmp_path / "obs.ttl"
    observations.write_text(PREFIXES + f':here re:rules <{folder.as_uri()}/> .\n')
    profile = load_profile(CAMPUS / "users" / "dana_profile.ttl", domain=load_domain(
        [PAPER_TTL, CAMPUS / "campus.ttl"]), validate=False)
    situation = Situation(mini, profile=profile,
                          status=load_status(status, domain=mini, validate=False),
                          context=load_context(context, domain=mini, validate=False),
                          observations=load_observations(observations, domain=mini,
                                                         validate=False))
    assert situation.conditions == ()
    assert {rule.name for rule in rules_for(mini, None)} == {"context_from_location"}


def test_the_author_s_prefix_names_a_task_everywhere_the_domain_resolves_one(campus):
    # Domain.resolve_task serves the CLI's --tasks and the agent's REST "tasks".
    assert campus.resolve_task("campus:useLift") == CAMPUS_NS + "useLift"
    assert load_domain().resolve_task("air:takeElevator").endswith("airport#takeElevator")
    with pytest.raises(InputError, match="unknown task 'campus:rideEscalator'"):
        campus.resolve_task("campus:rideEscalator")
