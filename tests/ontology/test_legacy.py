"""RobEthiChor-ROS JSON: import to Turtle and export back, without losing anything."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from rdflib import Graph

from robethichor._errors import InvalidInputError
from robethichor.ontology import (
    Situation,
    legacy_active_profile,
    legacy_domain_files,
    load_context,
    load_domain,
    load_profile,
    load_status,
)
from robethichor.ontology._legacy import json_kind, status_to_rdf

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "tests" / "data" / "replication" / "simulation"


@pytest.fixture(scope="module")
def domain():
    return load_domain()


def test_status_conversion_keeps_order_and_the_users_no(domain):
    path = SIM / "personas" / "B" / "user_status_airport.json"
    data = json.loads(path.read_text())
    graph, status, user, rows = status_to_rdf(data, path, domain=domain)
    assert [r[1].rsplit("#", 1)[1] for r in rows] == list(data)
    true_rows = [r for r in rows if r[2]]
    assert [r[3] for r in true_rows] == list(range(1, len(true_rows) + 1))
    assert all(r[3] is None for r in rows if not r[2])
    assert len([r for r in rows if not r[2]]) == len([v for v in data.values() if not v])


def test_json_kinds(tmp_path):
    cases = {
        "a.json": ({"location": "airport", "gate": "3"}, "context"),
        "b.json": ({"x": {"d1": 1}}, "profile"),
        "c.json": ({"x": True}, "status"),
        "my_activation.json": ({"x": ["d1"]}, "activations"),
        "my_implications.json": ({"t": ["d1"]}, "implications"),
    }
    for name, (data, kind) in cases.items():
        assert json_kind(data, tmp_path / name) == kind


@pytest.mark.parametrize("persona", ["A", "D", "I"])
@pytest.mark.parametrize("context", ["airport", "hospital"])
def test_the_exported_active_profile_is_the_published_one(domain, persona, context):
    published = json.loads((SIM / "personas" / persona / "ethic_profiles.json").read_text())
    situation = Situation(
        domain,
        profile=load_profile(SIM / "personas" / persona / "ethic_profiles.json", domain=domain),
        status=None,
        context=load_context(SIM / context / "context.json", domain=domain),
    )
    exported = legacy_active_profile(situation)
    assert exported == published[context]
    assert list(exported) == list(published[context])  # d1, d2, ..., d10: the ROS order


def test_no_active_profile_cannot_be_exported(domain, tmp_path):
    (tmp_path / "p.json").write_text(json.dumps({"hospital": {"d1": 1}}))
    situation = Situation(
        domain, profile=load_profile(tmp_path / "p.json", domain=domain), status=None,
        context=load_context(SIM / "airport" / "context.json", domain=domain))
    with pytest.raises(InvalidInputError, match="no active profile"):
        legacy_active_profile(situation)


def test_the_exported_domain_files_are_the_published_ones():
    json_domain = load_domain(
        [SIM / "disposition_activation.json", SIM / "ethical_implications.json"])
    activations, implications = legacy_domain_files(json_domain)
    assert activations == json.loads((SIM / "disposition_activation.json").read_text())
    assert implications == json.loads((SIM / "ethical_implications.json").read_text())


def test_the_bundled_domain_exports_inherited_activations(domain):
    activations, implications = legacy_domain_files(domain)
    published = json.loads((SIM / "disposition_activation.json").read_text())
    for condition, dispositions in published.items():
        assert activations[condition] == dispositions
    # A narrower condition activates what its broader one does (boarding_emergency
    # is an unseen_time_emergency): the flat ROS file must say so.
    assert activations["boarding_emergency"] == ["d11"]
    assert implications == json.loads((SIM / "ethical_implications.json").read_text())


def test_a_negative_implication_cannot_be_exported(domain):
    with pytest.raises(InvalidInputError, match="negative impact"):
        legacy_domain_files(domain, tasks=["https://w3id.org/robethichor/airport#takeElevator"])


def test_imported_turtle_reloads_to_the_same_weights(domain, tmp_path):
    from robethichor.cli import main

    sources = [SIM / "personas" / "E" / "ethic_profiles.json",
               SIM / "personas" / "E" / "user_status_hospital.json",
               SIM / "hospital" / "context.json"]
    assert main(["import", *map(str, sources), "--out", str(tmp_path),
                 "--base", "https://example.org/e"]) == 0
    turtle = [tmp_path / (p.stem + ".ttl") for p in sources]
    assert all(p.is_file() for p in turtle)
    assert "file://" not in turtle[0].read_text()
    Graph().parse(turtle[0], format="turtle")
    situations = [
        Situation(domain, profile=load_profile(p, domain=domain),
                  status=load_status(s, domain=domain), context=load_context(c, domain=domain))
        for p, s, c in (sources, turtle)
    ]
    assert dict(situations[0].graded_set().weights) == dict(situations[1].graded_set().weights)
    assert situations[0].conditions == situations[1].conditions
