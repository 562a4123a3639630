"""Active-profile selection along the class hierarchy and the graded-set semantics."""

from __future__ import annotations

from pathlib import Path

import pytest

from robethichor._errors import InputError, InvalidInputError
from robethichor.ontology import Situation, load_context, load_domain, load_profile, load_status
from robethichor.ontology._selection import weights_by_single_query

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "replication"
EX = "https://example.org/sel#"

PREFIXES = """
@prefix :     <https://example.org/sel#> .
@prefix re:   <https://w3id.org/robethichor/core#> .
@prefix paper: <https://w3id.org/robethichor/paper#> .
@prefix air:  <https://w3id.org/robethichor/airport#> .
@prefix hos:  <https://w3id.org/robethichor/hospital#> .
@prefix owl:  <http://www.w3.org/2002/07/owl#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
"""

# A small domain that exercises every part of the weight formula: a condition
# hierarchy, two tasks, a negative implication and an ungraded disposition.
DOMAIN = PREFIXES + """
:d1 a re:Disposition ; rdfs:label "d1" ; re:description "Give precedence to d1" .
:d2 a re:Disposition ; rdfs:label "d2" ; re:description "Give precedence to d2" .
:d3 a re:Disposition ; rdfs:label "d3" ; re:description "Give precedence to d3" .
:mobility a owl:Class ; rdfs:subClassOf re:StatusCondition ; rdfs:label "mobility" ;
    re:activates :d1 .
:wheel a owl:Class ; rdfs:subClassOf :mobility ; rdfs:label "wheel" ; re:activates :d2 .
:both a owl:Class ; rdfs:subClassOf re:StatusCondition ; rdfs:label "both" ;
    re:activates :d1, :d3 .
:idle a owl:Class ; rdfs:subClassOf re:StatusCondition ; rdfs:label "idle" ;
    re:activates :d3 .
:t1 a re:Task ; rdfs:label "t1" ; re:isDefaultContendedTask true ;
    re:hasImplication :t1-d1, :t1-d2, :t1-d3 .
:t1-d1 a re:EthicalImplication ; re:implicates :d1 ; re:polarity re:PositiveImpact .
:t1-d2 a re:EthicalImplication ; re:implicates :d2 ; re:polarity re:NegativeImpact .
:t1-d3 a re:EthicalImplication ; re:implicates :d3 ; re:polarity re:PositiveImpact .
:t2 a re:Task ; rdfs:label "t2" ; re:isDefaultContendedTask false ; re:hasImplication :t2-d1 .
:t2-d1 a re:EthicalImplication ; re:implicates :d1 ; re:polarity re:PositiveImpact .
:Mall a owl:Class ; rdfs:subClassOf re:PublicSpace ; rdfs:label "mall" .
:scale a re:GradeScale ; re:minGrade 0 ; re:maxGrade 5 .
"""


def _write(tmp_path: Path, name: str, body: str) -> Path:
    path = tmp_path / name
    path.write_text(body)
    return path


def _profile_ttl(*entries: tuple[str, str, dict[str, int]]) -> str:
    lines = [PREFIXES, ":user a re:User .", ":profile a re:EthicalProfile ; re:profileOf :user ."]
    for name, cls, grades in entries:
        lines.append(f":profile re:hasContextProfile :{name} .")
        lines.append(f":{name} a re:ContextProfile ; re:forContextClass {cls} .")
        for d, value in grades.items():
            lines.append(f":{name} re:hasGrade :{name}-{d} .")
            lines.append(f":{name}-{d} a re:Grade ; re:gradedDisposition {d} ; "
                         f"re:gradeValue {value} .")
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def bundled():
    return load_domain()


def _situation(domain, tmp_path, profile: str, context: str) -> Situation:
    return Situation(
        domain,
        profile=load_profile(_write(tmp_path, "profile.ttl", profile), domain=domain),
        status=None,
        context=load_context(_write(tmp_path, "context.ttl", PREFIXES + context), domain=domain),
    )


def test_the_profile_for_the_context_class_is_active(bundled, tmp_path):
    s = _situation(bundled, tmp_path, _profile_ttl(
        ("hub", "re:TransportHub", {"paper:d1": 1}), ("air", "air:Airport", {"paper:d1": 4})),
        ":ctx a air:Airport .")
    assert s.active_profile.context_profile == EX + "air"
    assert "a class of the context" in s.active_profile_reason
    assert s.graded_set().weight("https://w3id.org/robethichor/paper#injured") == 4


def test_a_broader_class_profile_applies_when_there_is_none_for_the_class(bundled, tmp_path):
    s = _situation(bundled, tmp_path, _profile_ttl(
        ("public", "re:PublicSpace", {"paper:d1": 1}), ("hub", "re:TransportHub", {"paper:d1": 3}),
        ("hospital", "hos:Hospital", {"paper:d1": 5})),
        ":ctx a air:Airport .")
    assert s.active_profile.context_profile == EX + "hub"
    assert s.active_profile.context_class == "https://w3id.org/robethichor/core#TransportHub"
    assert "re:TransportHub" in s.active_profile_reason
    assert "broader" in s.active_profile_reason
    assert s.graded_set().weight("https://w3id.org/robethichor/paper#injured") == 3


def test_two_equally_specific_profiles_are_an_error_naming_both(bundled, tmp_path):
    s = _situation(bundled, tmp_path, _profile_ttl(
        ("air", "air:Airport", {"paper:d1": 1}), ("hos", "hos:Hospital", {"paper:d1": 2})),
        ":ctx a air:Airport, hos:Hospital .")
    with pytest.raises(InvalidInputError) as caught:
        s.active_profile  # noqa: B018
    assert EX + "air" in str(caught.value) and EX + "hos" in str(caught.value)
    assert caught.value.exit_code == 1


def test_several_types_of_one_context_do_not_multiply_a_profile(bundled, tmp_path):
    s = _situation(bundled, tmp_path, _profile_ttl(("hub", "re:TransportHub", {"paper:d1": 2})),
                   ":ctx a air:Airport, re:TransportHub, re:PublicSpace .")
    assert s.active_profile.context_profile == EX + "hub"
    assert s.graded_set().weight("https://w3id.org/robethichor/paper#injured") == 2


def test_no_applicable_profile_is_explicit_not_an_exception(bundled, tmp_path):
    s = _situation(bundled, tmp_path, _profile_ttl(("hos", "hos:Hospital", {"paper:d1": 2})),
                   ":ctx a air:Airport .")
    assert s.active_profile is None
    assert "no context profile" in s.active_profile_reason
    graded = s.graded_set()
    assert graded.profile is None
    assert graded.knows("https://w3id.org/robethichor/paper#injured")
    assert set(graded.weights.values()) == {0}


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    folder = tmp_path_factory.mktemp("domain")
    return load_domain([_write(folder, "domain.ttl", DOMAIN)])


def _small_situation(small, tmp_path):
    return _situation(small, tmp_path, _profile_ttl(
        ("mall", ":Mall", {":d1": 3, ":d2": 5})), ":ctx a :Mall .")


def test_weights_follow_the_semantics(small, tmp_path):
    s = _small_situation(small, tmp_path)
    graded = s.graded_set()
    assert graded.tasks == frozenset({EX + "t1"})
    assert dict(graded.weights) == {
        EX + "mobility": 3,  # d1 through t1
        EX + "wheel": 3 - 5,  # d2 negative, plus d1 inherited from :mobility
        EX + "both": 3 + 0,  # d3 is ungraded (N/A): 0, but the condition is kept
        EX + "idle": 0,
    }
    idle = graded.contributions[EX + "idle"]
    assert [(c.disposition, c.grade, c.value) for c in idle] == [(EX + "d3", None, 0)]
    wheel = {(c.disposition, c.sign, c.grade) for c in graded.contributions[EX + "wheel"]}
    assert wheel == {(EX + "d1", 1, 3), (EX + "d2", -1, 5)}
    assert graded.label(EX + "wheel") == "wheel"


def test_every_contended_task_counts(small, tmp_path):
    s = _small_situation(small, tmp_path)
    both = s.graded_set([EX + "t1", "t2"])
    assert both.weight(EX + "mobility") == 6
    assert both.weight(EX + "wheel") == 1
    assert s.graded_set(["t2"]).weight(EX + "wheel") == 3


def test_an_unknown_task_is_an_input_error_naming_it(small, tmp_path):
    s = _small_situation(small, tmp_path)
    with pytest.raises(InputError, match="unknown task 'fly'"):
        s.graded_set(["fly"])


def test_the_fast_path_matches_the_single_sparql_query(small, bundled, tmp_path):
    s = _small_situation(small, tmp_path)
    for tasks in ({EX + "t1"}, {EX + "t1", EX + "t2"}):
        tasks = frozenset(tasks)
        expected = weights_by_single_query(small, s.profile, s.active_profile.context_profile,
                                           tasks)
        assert dict(s.graded_set(tasks).weights) == expected
    persona = Situation(
        bundled,
        profile=load_profile(EXAMPLES / "personas" / "H" / "ethic_profiles.ttl", domain=bundled),
        status=load_status(EXAMPLES / "personas" / "H" / "user_status_hospital.ttl",
                           domain=bundled),
        context=load_context(EXAMPLES / "hospital" / "context.ttl", domain=bundled),
    )
    tasks = bundled.default_tasks
    assert dict(persona.graded_set().weights) == weights_by_single_query(
        bundled, persona.profile, persona.active_profile.context_profile, tasks)


def test_a_context_change_reuses_the_cached_weights(bundled, tmp_path):
    profile = load_profile(EXAMPLES / "personas" / "A" / "ethic_profiles.ttl", domain=bundled)
    airport = load_context(EXAMPLES / "airport" / "context.ttl", domain=bundled)
    hospital = load_context(EXAMPLES / "hospital" / "context.ttl", domain=bundled)
    s = Situation(bundled, profile=profile, status=None, context=airport)
    at_airport = s.graded_set()
    moved = s.with_context(hospital)
    assert moved.active_profile.context_class.endswith("#Hospital")
    back = moved.with_context(airport)
    assert back is not s
    assert back.graded_set() is at_airport
    assert moved.graded_set() is not at_airport
    assert s.graded_set() is at_airport  # the original situation is unchanged


def test_a_situation_cannot_be_changed_in_place(bundled):
    profile = load_profile(EXAMPLES / "personas" / "A" / "ethic_profiles.ttl", domain=bundled)
    airport = load_context(EXAMPLES / "airport" / "context.ttl", domain=bundled)
    s = Situation(bundled, profile=profile, status=None, context=airport)
    with pytest.raises(AttributeError, match="immutable"):
        s.context = airport
    assert s.with_context(airport).context is airport
