"""Two agent processes of different vocabularies negotiate over Zenoh (agent --mapping).

Ada's robot runs the hospital module 1.0, Ben's 2.0 (examples/interop/);
both read the other's terms through hospital-v1-v2.ttl. As with
``robethichor negotiate`` (tests/ontology/test_interop.py), Ben's robot reads Ada's
fracture and 'after anaesthesia' in its own terms and Ada wins, whoever the
handshake draws to start.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from agent_support import READY_S, peer_record

from robethichor.agent import spawn_pair

pytestmark = [pytest.mark.network, pytest.mark.slow]  # agent processes, Zenoh, seconds

INTEROP = Path(__file__).resolve().parents[2] / "examples" / "interop"
USERS = INTEROP / "users"
HOS = "https://w3id.org/robethichor/hospital#"


def _args(version: str, mapped: bool) -> list[str]:
    args = ["--log-level", "warning", "--domain", str(INTEROP / f"hospital-{version}.ttl")]
    return args + (["--mapping", str(INTEROP / "hospital-v1-v2.ttl")] if mapped else [])


def _configure(agent, user: str, status: str) -> None:  # noqa: ANN001
    agent.expect(agent.put_file("/profile", USERS / f"{user}-profile.ttl"))
    agent.expect(agent.put_file("/status", USERS / status))
    agent.expect(agent.put_file("/context", INTEROP / "context-hospital.ttl"))


@pytest.mark.parametrize("mapped", [True, False])
def test_agents_of_two_versions_read_each_other_through_the_mapping(mapped: bool) -> None:
    a, b = spawn_pair(("ada-robot", "ben-robot"), args=_args("v1", mapped),
                      second_args=_args("v2", mapped), ready_timeout=READY_S)
    try:
        _configure(a, "ada", "ada-v1.ttl")
        _configure(b, "ben", "ben-v2.ttl")
        mine = a.expect(a.http().post("/negotiations", json={
            "peer": "ben-robot", "tasks": [HOS + "traverseCorridor", HOS + "accompanyToRoom"]}))
        theirs = peer_record(b, mine["id"])
        health = a.expect(a.http().get("/health"))
    finally:
        a.stop()
        b.stop()
    # Each record names the ontologies both robots named in their signed handshakes.
    v1 = {"ontology": "https://example.org/interop/hospital",
          "version": "https://example.org/interop/hospital/1.0"}
    v2 = {**v1, "version": "https://example.org/interop/hospital/2.0"}
    assert v1 in mine["ontologies"] and v2 in mine["peer_ontologies"]
    assert v2 in theirs["ontologies"] and v1 in theirs["peer_ontologies"]
    assert v2 not in mine["ontologies"]
    assert health["ontologies"] == mine["ontologies"]  # /health, with the token
    if mapped:
        assert (mine["decision"], theirs["decision"]) == ("proceed", "wait")
        assert mine["fallback"] is False and mine["rounds"] in (3, 4)
    else:  # nothing either reads weighs anything: first come, first served
        assert mine["fallback"] is True and mine["rounds"] == 6


def test_a_vendor_robot_and_a_robethichor_robot_through_sssom() -> None:
    # Carla's Acme robot asks about its own task, acme:liftRide; Dan's robot (the bundled
    # domain) reads it as take the elevator through the SSSOM file, and Carla's 'senior
    # passenger' as elderly: Carla wins, whoever starts.
    acme = ["--log-level", "warning", "--domain", str(INTEROP / "acme-airport.ttl")]
    robethichor = ["--log-level", "warning", "--mapping",
                   str(INTEROP / "acme-robethichor.sssom.tsv")]
    a, b = spawn_pair(("carla-robot", "dan-robot"), args=acme, second_args=robethichor,
                      ready_timeout=READY_S)
    try:
        for agent, user, status in ((a, "carla", "carla-acme.ttl"), (b, "dan", "dan-airport.ttl")):
            agent.expect(agent.put_file("/profile", USERS / f"{user}-profile.ttl"))
            agent.expect(agent.put_file("/status", USERS / status))
            agent.expect(agent.put_file("/context", INTEROP / "context-airport.ttl"))
        mine = a.expect(a.http().post("/negotiations", json={
            "peer": "dan-robot", "tasks": ["https://example.org/acme/airport#liftRide"]}))
        theirs = peer_record(b, mine["id"])
    finally:
        a.stop()
        b.stop()
    assert (mine["decision"], theirs["decision"]) == ("proceed", "wait")
    assert mine["fallback"] is False and mine["rounds"] in (1, 2)
    (task,) = theirs["translations"]
    assert (task["offered"], task["understood_as"], task["via"]) == (
        "https://example.org/acme/airport#liftRide",
        "https://w3id.org/robethichor/airport#takeElevator", "sssom:exactMatch")
    assert task["source"].endswith("acme-robethichor.sssom.tsv:16")
    assert "read the contended task liftRide as takeElevator (sssom:exactMatch" \
        in theirs["explanation"]
    assert mine["translations"] == []
