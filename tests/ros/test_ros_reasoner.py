"""The reasoner that replaces RobEthiChor-ROS's context and ethics managers, without a network.

Expectations come from the ROS code's own rules applied to the test's input:
the Ethics Manager publishes ``json.dumps(profile[context["location"]])`` and
the Context Manager answers ``user_status_service`` with ``json.dumps(status)``.
"""

from __future__ import annotations

import json
from datetime import UTC, datetime
from pathlib import Path

import pytest

from robethichor.ros import RosReasoner, load_bridge_domain

SIMULATION = Path(__file__).parent.parent / "data" / "replication" / "simulation"
PERSONAS = sorted(p.name for p in (SIMULATION / "personas").iterdir())
NOW = datetime(2025, 6, 1, 16, 40, tzinfo=UTC)


def persona_text(persona: str, name: str) -> str:
    return (SIMULATION / "personas" / persona / name).read_text()


def ros_active_profile(profile_text: str, context: dict) -> str:
    """What the ROS Ethics Manager publishes: the profile for the context's location."""
    return json.dumps(json.loads(profile_text)[context["location"]])


def bob_status_without_time_emergency() -> str:
    """Bob's airport status, minus his "no" to unseen_time_emergency.

    The replication file says false, and the user's own word wins over any
    inference; in the paper's scenario Bob says nothing of it and his robot
    finds out from the flight information.
    """
    status = json.loads(persona_text("B", "user_status_airport.json"))
    del status["unseen_time_emergency"]
    return json.dumps(status)


BOARDING = {"gate_changed": True, "boarding_time": "2025-06-01T18:50:00+02:00",
            "observed_at": "2025-06-01T18:40:00+02:00"}


@pytest.fixture(scope="module")
def domain():
    return load_bridge_domain()


@pytest.mark.parametrize("persona", PERSONAS)
def test_active_profile_is_what_the_ros_ethics_manager_publishes(domain, persona):
    reasoner = RosReasoner(domain, name=f"/robot_{persona}")
    profile = persona_text(persona, "ethic_profiles.json")
    assert reasoner.on_ethic_profile(profile).report is None
    for scenario in ("airport", "hospital"):
        status = persona_text(persona, f"user_status_{scenario}.json")
        context = json.loads((SIMULATION / scenario / "context.json").read_text())
        assert reasoner.on_user_status(status).report is None
        outcome = reasoner.on_monitored_properties(json.dumps(context), now=NOW)
        assert outcome.report is None
        assert outcome.text("active_profile") == ros_active_profile(profile, context)
        assert json.loads(outcome.text("current_context"))["location"] == context["location"]
        # Nothing inferred: the service answers exactly what the Context Manager would.
        assert reasoner.user_status_reply() == json.dumps(json.loads(status))


def test_boarding_emergency_is_inferred_from_monitored_flight_properties(domain):
    reasoner = RosReasoner(domain, name="/bob")
    reasoner.on_ethic_profile(persona_text("B", "ethic_profiles.json"))
    status = bob_status_without_time_emergency()
    reasoner.on_user_status(status)
    reasoner.on_monitored_properties('{"location": "airport", "flight_gate": "B12"}', now=NOW)
    assert "boarding_emergency" not in json.loads(reasoner.user_status_reply())
    outcome = reasoner.on_monitored_properties(json.dumps(BOARDING), now=NOW)
    assert outcome.report is None
    reply = json.loads(reasoner.user_status_reply())
    # The user's own conditions first, in their order, then the inference.
    assert list(reply)[:-1] == list(json.loads(status))
    assert list(reply.items())[-1] == ("boarding_emergency", True)
    # Still the airport profile: conditions do not change which profile is active.
    assert outcome.text("active_profile") is None
    assert reasoner.active_profile == json.dumps(
        json.loads(persona_text("B", "ethic_profiles.json"))["airport"])


def test_without_observed_at_the_bridges_clock_is_now(domain):
    reasoner = RosReasoner(domain, name="/bob")
    reasoner.on_user_status(bob_status_without_time_emergency())
    flight = {"location": "airport", "gate_changed": True,
              "boarding_time": "2025-06-01T18:50:00+02:00"}
    reasoner.on_monitored_properties(json.dumps(flight), now=NOW)  # 18:40 at the gate
    assert json.loads(reasoner.user_status_reply())["boarding_emergency"] is True
    later = datetime(2025, 6, 1, 17, 30, tzinfo=UTC)  # boarding has started: no emergency
    outcome = reasoner.on_monitored_properties(json.dumps(flight), now=later)
    assert outcome.published == ()  # the same properties: no new current_context
    assert "boarding_emergency" not in json.loads(reasoner.user_status_reply())


def test_the_users_no_beats_the_inference(domain):
    reasoner = RosReasoner(domain, name="/bob")
    reasoner.on_ethic_profile(persona_text("B", "ethic_profiles.json"))
    status = persona_text("B", "user_status_airport.json")  # unseen_time_emergency: false
    reasoner.on_user_status(status)
    reasoner.on_monitored_properties(json.dumps({"location": "airport", **BOARDING}), now=NOW)
    assert reasoner.user_status_reply() == json.dumps(json.loads(status))


def test_boarding_far_ahead_infers_nothing(domain):
    reasoner = RosReasoner(domain, name="/bob")
    reasoner.on_user_status(bob_status_without_time_emergency())
    late = {**BOARDING, "observed_at": "2025-06-01T16:00:00+02:00"}
    reasoner.on_monitored_properties(json.dumps({"location": "airport", **late}), now=NOW)
    assert "boarding_emergency" not in json.loads(reasoner.user_status_reply())


def test_a_profile_upload_merges_contexts_as_the_ros_node_does(domain):
    reasoner = RosReasoner(domain, name="/a")
    profile = json.loads(persona_text("A", "ethic_profiles.json"))
    reasoner.on_ethic_profile(json.dumps(profile))
    reasoner.on_monitored_properties('{"location": "airport"}', now=NOW)
    new_hospital = {k: 0 for k in profile["hospital"]}
    outcome = reasoner.on_ethic_profile(json.dumps({"hospital": new_hospital}))
    # The active context profile is re-published on every upload (the ROS refresh).
    assert outcome.text("active_profile") == json.dumps(profile["airport"])
    outcome = reasoner.on_monitored_properties('{"location": "hospital"}', now=NOW)
    assert outcome.text("active_profile") == json.dumps(new_hospital)


def test_a_profile_after_the_context_takes_effect_at_once(domain):
    reasoner = RosReasoner(domain, name="/a")
    outcome = reasoner.on_monitored_properties('{"location": "hospital"}', now=NOW)
    assert outcome.text("current_context") is not None and outcome.text("active_profile") is None
    profile = persona_text("A", "ethic_profiles.json")
    outcome = reasoner.on_ethic_profile(profile)
    assert outcome.text("active_profile") == json.dumps(json.loads(profile)["hospital"])


def test_properties_without_a_location_wait_for_one(domain):
    reasoner = RosReasoner(domain, name="/a")
    reasoner.on_ethic_profile(persona_text("A", "ethic_profiles.json"))
    assert reasoner.on_monitored_properties('{"flight_gate": "B12"}', now=NOW).published == ()
    outcome = reasoner.on_monitored_properties('{"location": "airport"}', now=NOW)
    assert json.loads(outcome.text("current_context"))["flight_gate"] == "B12"


def test_unchanged_properties_publish_nothing(domain):
    reasoner = RosReasoner(domain, name="/a")
    reasoner.on_ethic_profile(persona_text("A", "ethic_profiles.json"))
    reasoner.on_monitored_properties('{"location": "airport"}', now=NOW)
    assert reasoner.on_monitored_properties('{"location": "airport"}', now=NOW).published == ()


BAD_PROFILES = [
    ("{not json", "unreadable"),
    ('{"airport": {"d1": 1, "d1": 2}}', "unreadable"),  # a duplicate key loses data
    ('{"airport": {"d1": "high"}}', "unreadable"),
    ('{"airport": {"d1": 9}}', "invalid"),  # outside the 0..5 scale (SHACL)
    ('["airport"]', "unreadable"),
]


@pytest.mark.parametrize(("text", "error"), BAD_PROFILES)
def test_a_bad_profile_is_reported_and_changes_nothing(domain, text, error):
    reasoner = RosReasoner(domain, name="/a")
    profile = persona_text("A", "ethic_profiles.json")
    reasoner.on_ethic_profile(profile)
    reasoner.on_monitored_properties('{"location": "airport"}', now=NOW)
    before = reasoner.active_profile
    outcome = reasoner.on_ethic_profile(text)
    assert outcome.published == ()
    assert outcome.report is not None and outcome.report.error == error
    report = json.loads(outcome.report.to_json())
    assert report["topic"] == "ethic_profile" and report["accepted"] is False
    assert reasoner.active_profile == before
    # The previous profile is the one in force at the next context change too.
    outcome = reasoner.on_monitored_properties('{"location": "hospital"}', now=NOW)
    assert outcome.text("active_profile") == json.dumps(json.loads(profile)["hospital"])


def test_a_bad_status_keeps_the_previous_one(domain):
    reasoner = RosReasoner(domain, name="/a")
    status = persona_text("A", "user_status_airport.json")
    reasoner.on_user_status(status)
    outcome = reasoner.on_user_status('{"injured": "yes"}')
    assert outcome.report is not None and outcome.report.topic == "user_status"
    assert not outcome.report.accepted
    assert reasoner.user_status_reply() == json.dumps(json.loads(status))


def test_an_unknown_condition_is_accepted_with_a_warning(domain):
    """As in RobEthiChor-ROS it weighs 0; the uploader is told which one it is."""
    reasoner = RosReasoner(domain, name="/a")
    outcome = reasoner.on_user_status('{"injured": true, "not_a_condition": true}')
    report = json.loads(outcome.report.to_json())
    assert report["accepted"] is True and report["error"] == "warning"
    assert "not_a_condition" in report["message"] and "kept" not in report
    assert reasoner.user_status_reply() == '{"injured": true, "not_a_condition": true}'


def test_a_context_the_ontologies_do_not_know_keeps_the_previous_context(domain):
    reasoner = RosReasoner(domain, name="/a")
    profile = persona_text("A", "ethic_profiles.json")
    reasoner.on_ethic_profile(profile)
    reasoner.on_monitored_properties('{"location": "airport"}', now=NOW)
    outcome = reasoner.on_monitored_properties('{"location": "library"}', now=NOW)
    assert outcome.report is not None and outcome.report.error == "unreadable"
    assert "library" in outcome.report.message
    assert json.loads(reasoner.current_context)["location"] == "airport"
    outcome = reasoner.on_monitored_properties('{"gate_changed": {"at": "B12"}}', now=NOW)
    assert outcome.report is not None and outcome.report.error == "unreadable"
    assert reasoner.active_profile == json.dumps(json.loads(profile)["airport"])


def test_with_free_contexts_a_context_with_no_profile_is_refused_too():
    domain = load_bridge_domain(free_context_names=True)
    reasoner = RosReasoner(domain, name="/a")
    profile = persona_text("A", "ethic_profiles.json")
    reasoner.on_ethic_profile(profile)
    reasoner.on_monitored_properties('{"location": "airport"}', now=NOW)
    outcome = reasoner.on_monitored_properties('{"location": "library"}', now=NOW)
    assert outcome.report is not None and outcome.report.error == "invalid"
    assert "no active profile" in outcome.report.message
    assert json.loads(reasoner.current_context)["location"] == "airport"


def test_merging_cannot_grow_the_state_without_end(domain):
    reasoner = RosReasoner(domain, name="/a")
    reasoner.on_monitored_properties('{"location": "airport"}', now=NOW)
    flood = json.dumps({f"reading_{i}": i for i in range(300)})
    outcome = reasoner.on_monitored_properties(flood, now=NOW)
    assert outcome.report is not None and "at most 256" in outcome.report.message
    assert json.loads(reasoner.current_context) == {"location": "airport"}
