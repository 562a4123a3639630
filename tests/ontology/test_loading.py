"""Loading Turtle and the paper's JSON files: same RDF path, same weights, named errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from robethichor._errors import InputError, InvalidInputError
from robethichor.ontology import (
    Document,
    Situation,
    load_context,
    load_domain,
    load_observations,
    load_profile,
    load_profiles,
    load_status,
    load_statuses,
)
from robethichor.ontology._namespaces import AIR, PAPER, RE

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "tests" / "data" / "replication" / "simulation"
EXAMPLES = ROOT / "examples" / "replication"
PERSONAS = "ABCDEFGHIJ"
CONTEXTS = ("airport", "hospital")


@pytest.fixture(scope="module")
def domain():
    return load_domain()


def _expected_weights(persona: str, context: str) -> dict[str, int]:
    """An oracle independent of RDF: the published JSON files, every activation counted."""
    activations = json.loads((SIM / "disposition_activation.json").read_text())
    implications = json.loads((SIM / "ethical_implications.json").read_text())
    grades = json.loads((SIM / "personas" / persona / "ethic_profiles.json").read_text())[context]
    implicated = [d for ds in implications.values() for d in ds]
    return {
        str(PAPER[c]): sum(grades.get(d, 0) * implicated.count(d) for d in ds)
        for c, ds in activations.items()
    }


def test_bundled_domain_maps_legacy_names(domain):
    assert str(PAPER.injured) in domain.conditions
    assert domain.default_tasks == frozenset({str(PAPER.t1)})
    assert domain.legacy_term("context", "airport") == AIR.Airport
    assert domain.legacy_term("disposition", "d11") == PAPER.d11
    assert domain.broader[str(AIR.boarding_emergency)] == frozenset(
        {str(AIR.boarding_emergency), str(PAPER.unseen_time_emergency)}
    )


@pytest.mark.slow  # seconds
def test_all_personas_from_json_and_turtle_give_the_published_weights(domain):
    json_profiles = load_profiles(
        [SIM / "personas" / p / "ethic_profiles.json" for p in PERSONAS], domain=domain
    )
    ttl_profiles = load_profiles(
        [EXAMPLES / "personas" / p / "ethic_profiles.ttl" for p in PERSONAS], domain=domain
    )
    json_statuses = load_statuses(
        [SIM / "personas" / p / f"user_status_{c}.json" for p in PERSONAS for c in CONTEXTS],
        domain=domain,
    )
    ttl_statuses = load_statuses(
        [EXAMPLES / "personas" / p / f"user_status_{c}.ttl" for p in PERSONAS for c in CONTEXTS],
        domain=domain,
    )
    json_contexts = {c: load_context(SIM / c / "context.json", domain=domain) for c in CONTEXTS}
    ttl_contexts = {c: load_context(EXAMPLES / c / "context.ttl", domain=domain) for c in CONTEXTS}
    checked = 0
    for i, persona in enumerate(PERSONAS):
        for j, ctx_name in enumerate(CONTEXTS):
            json_ctx, ttl_ctx = json_contexts[ctx_name], ttl_contexts[ctx_name]
            from_json = Situation(domain, profile=json_profiles[i],
                                  status=json_statuses[2 * i + j], context=json_ctx)
            from_ttl = Situation(domain, profile=ttl_profiles[i],
                                 status=ttl_statuses[2 * i + j], context=ttl_ctx)
            g_json, g_ttl = from_json.graded_set(), from_ttl.graded_set()
            assert dict(g_json.weights) == dict(g_ttl.weights), (persona, ctx_name)
            expected = _expected_weights(persona, ctx_name)
            assert {c: g_json.weight(c) for c in expected} == expected, (persona, ctx_name)
            status = json.loads(
                (SIM / "personas" / persona / f"user_status_{ctx_name}.json").read_text()
            )
            declared = [str(PAPER[k]) for k, v in status.items() if v]
            assert [c.term for c in from_json.conditions] == declared
            assert [c.term for c in from_ttl.conditions] == declared
            assert [c.order for c in from_json.conditions] == list(range(1, len(declared) + 1))
            checked += 1
    assert checked == 20


def test_loading_a_json_file_twice_does_not_duplicate_nodes(domain):
    path = SIM / "personas" / "A" / "ethic_profiles.json"
    first = load_profile(path, domain=domain, validate=False)
    second = load_profile(path, domain=domain, validate=False)
    merged = first.graph + second.graph
    assert len(merged) == len(first.graph)
    assert first.iri == second.iri
    assert not any(type(s).__name__ == "BNode" for s in first.graph.subjects())


def test_json_kinds_are_detected_by_shape_not_name(domain, tmp_path):
    status = tmp_path / "anything.json"
    status.write_text(json.dumps({"injured": True, "elderly": False}))
    loaded = load_status(status, domain=domain)
    assert [a.condition for a in loaded.assertions if a.holds] == [str(PAPER.injured)]
    profile = tmp_path / "other.json"
    profile.write_text(json.dumps({"airport": {"d1": 3}}))
    assert load_profile(profile, domain=domain).iri.endswith("#profile")
    with pytest.raises(InputError, match="expected a profile file, but this looks like a status"):
        load_profile(status, domain=domain)


def test_context_json_location_and_attributes(domain, tmp_path):
    path = tmp_path / "context.json"
    path.write_text(json.dumps({"location": "airport", "flight_gate": "11"}))
    ctx = load_context(path, domain=domain)
    assert (None, None, AIR.Airport) in ctx.graph
    attribute = PAPER.flight_gate
    assert (attribute, None, RE.contextAttribute) in ctx.graph


def test_unknown_context_name_is_an_error_listing_the_known_ones(domain, tmp_path):
    (tmp_path / "c.json").write_text(json.dumps({"location": "airprot"}))
    with pytest.raises(InputError) as caught:
        load_context(tmp_path / "c.json", domain=domain)
    assert caught.value.term == "airprot"
    assert "airport" in str(caught.value) and "hospital" in str(caught.value)
    assert "--free-contexts" in str(caught.value)


def test_free_context_names_become_a_context_class_the_profile_can_use(tmp_path):
    domain = load_domain(free_context_names=True)
    (tmp_path / "p.json").write_text(json.dumps({"mall": {"d1": 4}}))
    (tmp_path / "c.json").write_text(json.dumps({"location": "mall"}))
    (tmp_path / "s.json").write_text(json.dumps({"injured": True}))
    situation = Situation(
        domain,
        profile=load_profile(tmp_path / "p.json", domain=domain),
        status=load_status(tmp_path / "s.json", domain=domain),
        context=load_context(tmp_path / "c.json", domain=domain),
    )
    assert situation.active_profile is not None
    assert situation.active_profile.context_class == str(PAPER.mall)
    assert situation.graded_set().weight(str(PAPER.injured)) == 4


def test_json_domain_pair_gives_the_same_weights_as_the_bundled_domain(domain):
    json_domain = load_domain(
        [SIM / "disposition_activation.json", SIM / "ethical_implications.json"]
    )
    assert len(json_domain.conditions) == 27
    assert json_domain.default_tasks == frozenset({str(PAPER.t1)})
    profile = SIM / "personas" / "C" / "ethic_profiles.json"
    status = SIM / "personas" / "C" / "user_status_airport.json"
    context = SIM / "airport" / "context.json"
    weights = []
    for d in (json_domain, domain):
        situation = Situation(d, profile=load_profile(profile, domain=d),
                              status=load_status(status, domain=d),
                              context=load_context(context, domain=d))
        weights.append({c: situation.graded_set().weight(c) for c in json_domain.conditions})
    assert weights[0] == weights[1] == _expected_weights("C", "airport")


# -- bad input ---------------------------------------------------------------------


def test_malformed_turtle_names_file_and_line(domain, tmp_path):
    bad = tmp_path / "bad.ttl"
    bad.write_text(
        '@prefix re: <https://w3id.org/robethichor/core#> .\n\n:p a re:X ;\n  re:y "open .\n'
    )
    with pytest.raises(InputError) as caught:
        load_profile(bad, domain=domain)
    assert caught.value.source == str(bad)
    assert caught.value.line == 3
    assert f"{bad}:3:" in str(caught.value)


def test_malformed_json_names_file_and_line(domain, tmp_path):
    bad = tmp_path / "ethic_profiles.json"
    bad.write_text('{\n  "airport": {\n    "d1": 2,\n  }\n}\n')
    with pytest.raises(InputError) as caught:
        load_profile(bad, domain=domain)
    assert caught.value.line == 4
    assert str(bad) in str(caught.value)


@pytest.mark.parametrize("value", ["high", 2.5, True, "n/a"])
def test_a_grade_that_is_not_an_integer_is_unreadable(domain, tmp_path, value):
    bad = tmp_path / "ethic_profiles.json"
    bad.write_text(json.dumps({"airport": {"d1": 2, "d2": value}}))
    with pytest.raises(InputError) as caught:
        load_profile(bad, domain=domain)
    assert caught.value.term == "airport.d2"
    assert "'d2'" in str(caught.value) and str(bad) in str(caught.value)


@pytest.mark.parametrize("value", [-1, 9])
def test_a_grade_outside_the_scale_does_not_conform(domain, tmp_path, value):
    bad = tmp_path / "ethic_profiles.json"
    bad.write_text(json.dumps({"airport": {"d1": 2, "d3": value}}))
    with pytest.raises(InvalidInputError) as caught:
        load_profile(bad, domain=domain)
    message = str(caught.value)
    assert str(bad) in message
    assert "cp-airport-d3" in message and str(value) in message
    assert "cp-airport-d1" not in message


def test_an_unknown_disposition_is_a_warning_and_counts_for_nothing(domain, tmp_path):
    odd = tmp_path / "ethic_profiles.json"
    odd.write_text(json.dumps({"airport": {"d1": 2, "d99": 3}}))
    profile = load_profile(odd, domain=domain)
    [warning] = profile.warnings
    assert warning.severity == "Warning" and "legacy:d99" in warning.message


@pytest.mark.parametrize("no_grade", ["N/A", None])
def test_na_and_null_grades_mean_no_grade(domain, tmp_path, no_grade):
    path = tmp_path / "ethic_profiles.json"
    path.write_text(json.dumps({"airport": {"d1": 2, "d2": no_grade}}))
    profile = load_profile(path, domain=domain)
    assert not profile.warnings
    grades = {str(o) for o in profile.graph.objects(None, RE.gradedDisposition)}
    assert grades == {str(PAPER.d1)}


def test_an_empty_json_status_is_a_status_with_no_conditions(domain, tmp_path):
    path = tmp_path / "user_status.json"
    path.write_text("{}")
    assert load_status(path, domain=domain).assertions == ()


def test_a_status_value_yes_is_unreadable(domain, tmp_path):
    bad = tmp_path / "user_status.json"
    bad.write_text(json.dumps({"injured": True, "elderly": "yes"}))
    with pytest.raises(InputError) as caught:
        load_status(bad, domain=domain)
    assert caught.value.term == "elderly"
    assert 'has value "yes"' in str(caught.value) and str(bad) in str(caught.value)


def test_an_unknown_condition_is_a_warning(domain, tmp_path):
    odd = tmp_path / "user_status.json"
    odd.write_text(json.dumps({"injured": True, "flying_high": True}))
    [warning] = load_status(odd, domain=domain).warnings
    assert "legacy:flying_high" in warning.message and warning.severity == "Warning"


def test_a_repeated_json_key_is_unreadable(domain, tmp_path):
    bad = tmp_path / "user_status.json"
    bad.write_text('{"injured": true, "injured": false}')
    with pytest.raises(InputError, match="'injured' appears twice"):
        load_status(bad, domain=domain)


def test_batch_validation_names_only_the_file_at_fault(domain, tmp_path):
    good = tmp_path / "good.json"
    good.write_text(json.dumps({"airport": {"d1": 2}}))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"airport": {"d1": 7}}))
    with pytest.raises(InvalidInputError) as caught:
        load_profiles([good, bad], domain=domain)
    message = str(caught.value)
    assert str(bad) in message
    assert str(good) not in message
    assert load_profiles([good], domain=domain)[0].source == str(good)


def test_missing_file_is_unreadable(domain, tmp_path):
    with pytest.raises(InputError, match="no such file"):
        load_status(tmp_path / "absent.ttl", domain=domain)


def test_json_ld_loads_like_turtle(domain, tmp_path):
    from rdflib import Graph

    source = EXAMPLES / "personas" / "A" / "ethic_profiles.ttl"
    target = tmp_path / "alice.jsonld"
    target.write_text(Graph().parse(source, format="turtle").serialize(format="json-ld"))
    context = load_context(EXAMPLES / "airport" / "context.ttl", domain=domain)
    weights = [
        dict(Situation(domain, profile=load_profile(p, domain=domain), status=None,
                       context=context).graded_set().weights)
        for p in (source, target)
    ]
    assert weights[0] == weights[1]
    assert weights[0][str(PAPER.unaccompanied_minor)] == 5


def test_malformed_json_ld_names_file_and_line(domain, tmp_path):
    bad = tmp_path / "profile.jsonld"
    bad.write_text('{"@context": {},\n "@id": "urn:x",\n "urn:p": [1,\n}')
    with pytest.raises(InputError) as caught:
        load_profile(bad, domain=domain)
    assert caught.value.source == str(bad) and caught.value.line == 4


# -- in-memory documents -----------------------------------------------------------


def _weights(domain, profile, status, context) -> dict[str, int]:
    situation = Situation(domain, profile=profile, status=status, context=context)
    return dict(situation.graded_set().weights)


@pytest.mark.parametrize("fmt", ["turtle", "json-ld", "json"])
def test_in_memory_documents_load_like_the_same_files(domain, tmp_path, fmt):
    from rdflib import Graph

    if fmt == "json":
        files = [SIM / "personas" / "B" / "ethic_profiles.json",
                 SIM / "personas" / "B" / "user_status_airport.json",
                 SIM / "airport" / "context.json"]
    else:
        files = [EXAMPLES / "personas" / "B" / "ethic_profiles.ttl",
                 EXAMPLES / "personas" / "B" / "user_status_airport.ttl",
                 EXAMPLES / "airport" / "context.ttl"]
        if fmt == "json-ld":
            converted = []
            for path in files:
                target = tmp_path / (path.stem + ".jsonld")
                target.write_text(Graph().parse(path, format="turtle").serialize(format="json-ld"))
                converted.append(target)
            files = converted
    loaders = (load_profile, load_status, load_context)
    from_files = [load(path, domain=domain) for load, path in zip(loaders, files, strict=True)]
    # bytes for two of them and str for the third: both are accepted.
    bodies = [files[0].read_bytes(), files[1].read_text(encoding="utf-8"), files[2].read_bytes()]
    from_memory = [
        load(Document(body, format=fmt, source=f"uploaded {load.__name__}"), domain=domain)
        for load, body in zip(loaders, bodies, strict=True)
    ]
    expected = _weights(domain, *from_files)
    assert expected and any(expected.values())
    assert _weights(domain, *from_memory) == expected
    assert [c.term for c in Situation(domain, profile=from_memory[0], status=from_memory[1],
                                      context=from_memory[2]).conditions] == [
        c.term for c in Situation(domain, profile=from_files[0], status=from_files[1],
                                  context=from_files[2]).conditions
    ]
    assert [d.source for d in from_memory] == [
        "uploaded load_profile", "uploaded load_status", "uploaded load_context"
    ]


def test_in_memory_json_mints_iris_from_the_base_or_the_source(domain):
    body = (SIM / "personas" / "A" / "ethic_profiles.json").read_bytes()
    with_base = [
        load_profile(Document(body, format="json", source=source), domain=domain,
                     base="urn:robethichor:agent:robot:profile")
        for source in ("request body", "another body")
    ]
    # A fixed base gives the same IRIs on every upload (as the agent needs) ...
    assert {p.iri for p in with_base} == {"urn:robethichor:agent:robot:profile#profile"}
    assert set(with_base[0].graph) == set(with_base[1].graph)
    # ... without one the source decides: deterministic, and distinct per source.
    first, again, other = (
        load_profile(Document(body, format="json", source=source), domain=domain)
        for source in ("upload 1", "upload 1", "upload 2")
    )
    assert first.iri == again.iri != other.iri
    assert not any(type(s).__name__ == "BNode" for s in first.graph.subjects())
    assert {s for s in first.graph.subjects() if str(s).startswith("urn:robethichor:document:")}
    assert not {s for s in first.graph.subjects()} & {s for s in other.graph.subjects()
                                                      if "document" in str(s)}


def test_in_memory_relative_iris_resolve_deterministically(domain):
    body = (
        "@prefix re: <https://w3id.org/robethichor/core#> .\n"
        "@prefix air: <https://w3id.org/robethichor/airport#> .\n"
        "<here> re:locatedAt <gate-b12> .\n<gate-b12> a air:Gate .\n"
    )
    loaded = [
        load_observations(Document(body, format="turtle", source="request body"),
                          domain=domain, base=base)
        for base in ("urn:robethichor:agent:a:observations",) * 2 + ("urn:other",)
    ]
    subjects = [{str(s) for s in o.graph.subjects() if str(s).endswith("/here")}
                for o in loaded]
    assert subjects[0] == subjects[1] and subjects[0] != subjects[2]
    assert not any(s.startswith("file:") for s in subjects[0])


def test_malformed_in_memory_turtle_names_the_source_and_line(domain):
    body = b'@prefix re: <https://w3id.org/robethichor/core#> .\n\n:p a re:X ;\n  re:y "open .\n'
    with pytest.raises(InputError) as caught:
        load_profile(Document(body, format="turtle", source="request body"), domain=domain)
    assert caught.value.source == "request body" and caught.value.line == 3
    assert str(caught.value).startswith("request body:3: malformed turtle")


@pytest.mark.parametrize(
    ("fmt", "body", "line"),
    [
        ("json", '{\n  "airport": {\n    "d1": 2,\n  }\n}\n', 4),
        ("json-ld", '{"@context": {},\n "@id": "urn:x",\n "urn:p": [1,\n}', 4),
    ],
)
def test_malformed_in_memory_json_names_the_source_and_line(domain, fmt, body, line):
    with pytest.raises(InputError) as caught:
        load_profile(Document(body, format=fmt, source="request body"), domain=domain)
    assert caught.value.source == "request body" and caught.value.line == line
    assert str(caught.value).startswith(f"request body:{line}: malformed JSON")


def test_in_memory_errors_without_a_line_name_the_source(domain):
    with pytest.raises(InputError, match=r"^request body: cannot read document"):
        load_status(Document(b"\xff\xfe{}", format="json", source="request body"),
                    domain=domain)
    with pytest.raises(InputError, match=r"^request body: status condition 'injured'"):
        load_status(Document('{"injured": "yes"}', format="json", source="request body"),
                    domain=domain)
    with pytest.raises(InvalidInputError, match=r"^request body: does not conform"):
        load_profile(Document('{"airport": {"d1": 9}}', format="json",
                              source="request body"), domain=domain)
    with pytest.raises(InputError, match="observations must be Turtle or JSON-LD"):
        load_observations(Document("{}", format="json", source="request body"), domain=domain)


def test_a_document_needs_a_known_format_and_hides_its_body():
    with pytest.raises(ValueError, match="unknown document format"):
        Document(b"", format="yaml", source="x")
    secret = Document(b"@prefix : <urn:secret#> .", format="turtle", source="request body")
    assert "secret" not in repr(secret) and "request body" in repr(secret)
