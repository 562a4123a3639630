"""The REST connector's HTTP rules, in process: FastAPI's TestClient and a fake transport.

The app is the one ``robethichor agent`` serves (``create_app``) around a real
``Agent``, real loading and real SHACL validation against the bundled domain;
only Zenoh is replaced, by a transport that opens no socket and records what
the agent asks of it. Each test gets its own agent, so none depends on what
another uploaded. The same rules are checked end to end, through uvicorn and a
real agent process, in test_agent_http.py.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from typing import Any

import pytest
from agent_support import OBSERVED_AT_GATE, OBSERVED_IN_WARD, persona_file
from fastapi.testclient import TestClient

from robethichor.agent import Agent, create_app
from robethichor.negotiation import Decision
from robethichor.ontology import load_domain
from robethichor.transport import EndReason, SessionResult, SessionRole

TOKEN = "connector-test-token-" + "x" * 24
MAX_BODY = 64 * 1024
AIRPORT = "https://w3id.org/robethichor/airport#Airport"
HOSPITAL = "https://w3id.org/robethichor/hospital#Hospital"
TURTLE = {"Content-Type": "text/turtle"}


class FakeTransport:
    """Stands in for the Zenoh transport: no socket; every peer is out of reach.

    ``negotiate`` records its call and ends as a session whose peer never
    answered (deadline, no starter drawn, no round played), which the connector
    reports as 504. Drop counters and live peers are fixed values the health
    route must pass through.
    """

    authenticated = True
    protocol = "robethichor"

    def __init__(self) -> None:
        self.dropped = {"malformed": 2, "forged": 1}
        self.calls: list[dict[str, Any]] = []

    def alive_peers(self) -> set[str]:
        return {"robot-peer"}

    def negotiate(self, peer: str, **kwargs: Any) -> SessionResult:
        self.calls.append({"peer": peer, **kwargs})
        now = time.time()
        return SessionResult(
            session_id="s-1", me="robot-t", peer=peer, outcome=None, decision=Decision.WAIT,
            fallback=True, reason=EndReason.DEADLINE, rounds=0, starter_is_me=None,
            transcript=(), dropped={}, first_come=None, started_at=now, ended_at=now,
            role=SessionRole.INITIATOR, authenticated=False,
        )


@pytest.fixture(scope="module")
def domain():
    return load_domain()


@pytest.fixture
def robot(domain) -> Iterator[tuple[TestClient, FakeTransport]]:
    """A fresh agent (nothing uploaded yet) behind the connector, and its fake transport."""
    transport = FakeTransport()
    agent = Agent(name="robot-t", domain=domain, transport=transport)
    try:
        client = TestClient(create_app(agent, token=TOKEN, max_body=MAX_BODY),
                            headers={"Authorization": f"Bearer {TOKEN}"})
        with client:
            yield client, transport
    finally:
        agent.close()


@pytest.fixture
def client(robot) -> TestClient:
    return robot[0]


def _configure(client: TestClient) -> None:
    for route, name in (("/profile", "ethic_profiles.ttl"), ("/status", "user_status_airport.ttl")):
        response = client.put(route, content=persona_file("A", name).read_bytes(), headers=TURTLE)
        assert response.status_code == 200, response.text
    response = client.post("/observations", content=OBSERVED_AT_GATE, headers=TURTLE)
    assert response.status_code == 200, response.text


NO_TOKEN = {"Authorization": ""}  # replaces the client's token header: none at all


# -- 401 ------------------------------------------------------------------------------------


@pytest.mark.parametrize("route", ["/profile/active", "/context", "/negotiations",
                                   "/negotiations/nope", "/openapi.json"])
@pytest.mark.parametrize("authorization", ["", "Bearer not-the-token", f"Basic {TOKEN}",
                                           f"Bearer {TOKEN}x"])
def test_a_missing_or_wrong_token_is_401(client, route, authorization):
    response = client.get(route, headers={"Authorization": authorization})
    assert response.status_code == 401, response.text
    assert response.headers["www-authenticate"] == "Bearer"


def test_an_upload_without_the_token_is_401_and_changes_nothing(client):
    body = persona_file("A", "ethic_profiles.ttl").read_bytes()
    response = client.put("/profile", content=body, headers={**TURTLE, **NO_TOKEN})
    assert response.status_code == 401
    assert client.get("/profile/active").json() == {"active": None,
                                                    "missing": ["profile", "status", "context"]}


def test_health_without_the_token_says_only_ok_and_with_it_what_the_transport_reports(client):
    assert client.get("/health", headers=NO_TOKEN).json() == {"status": "ok"}
    full = client.get("/health").json()
    assert full["name"] == "robot-t" and full["authenticated"] is True
    assert full["peers"] == ["robot-peer"]
    assert full["dropped"]["malformed"] == 2 and full["dropped"]["total"] == 3
    assert full["ready"] is False  # nothing uploaded yet


# -- 413 and 415 ----------------------------------------------------------------------------


def test_a_body_over_the_cap_is_413_by_content_length(client):
    response = client.put("/status", content=b"#" * (MAX_BODY + 1), headers=TURTLE)
    assert response.status_code == 413
    assert str(MAX_BODY) in response.text


def test_a_chunked_body_over_the_cap_is_413_on_the_bytes_read(client):
    def chunks() -> Iterator[bytes]:
        for _ in range(20):
            yield b"#" * 8192  # 160 KiB in all, no Content-Length

    response = client.put("/status", content=chunks(), headers=TURTLE)
    assert "content-length" not in {k.lower() for k in response.request.headers}
    assert response.status_code == 413


def test_a_body_at_the_cap_is_not_413(client):
    # Exactly MAX_BODY bytes of Turtle comments: parsed (an empty status), never cut off.
    response = client.put("/status", content=b"#" * MAX_BODY, headers=TURTLE)
    assert response.status_code != 413


@pytest.mark.parametrize("media", ["text/plain", "application/xml", ""])
def test_another_media_type_is_415_naming_the_accepted_ones(client, media):
    response = client.put("/status", content=b"status", headers={"Content-Type": media})
    assert response.status_code == 415
    assert "text/turtle" in response.json()["detail"]


def test_a_party_upload_route_exists_only_for_experiments(client):
    response = client.put("/party", content=b"{}", headers={"Content-Type": "application/json"})
    assert response.status_code in (404, 405)


# -- 422 and 400: a rejected upload keeps the previous state --------------------------------


def test_an_invalid_profile_is_422_with_the_report_and_the_previous_profile_stays(client):
    _configure(client)
    before = client.get("/profile/active").json()
    assert before["active"]["context_class"] == AIRPORT
    text = persona_file("A", "ethic_profiles.ttl").read_text(encoding="utf-8")
    broken = text.replace("re:gradedDisposition paper:d2 ; re:gradeValue 4",
                          "re:gradedDisposition paper:d2 ; re:gradeValue 9", 1)
    assert broken != text
    response = client.put("/profile", content=broken.encode(), headers=TURTLE)
    assert response.status_code == 422
    report = response.json()["report"]
    assert report["conforms"] is False
    assert any("9" in str(v.get("value")) for v in report["violations"])
    assert client.get("/profile/active").json() == before


def test_an_unparsable_status_is_400_naming_the_body_and_the_previous_status_stays(client):
    _configure(client)
    before = client.get("/profile/active").json()
    response = client.put("/status", content=b"@prefix : <x> . :a :b", headers=TURTLE)
    assert response.status_code == 400
    assert "request body" in response.json()["error"]
    assert client.get("/profile/active").json() == before


def test_an_empty_upload_is_400(client):
    response = client.put("/profile", content=b"  \n", headers=TURTLE)
    assert response.status_code == 400 and "empty" in response.json()["detail"]


def test_accepted_observations_switch_the_profile_and_rejected_ones_do_not(client):
    _configure(client)
    moved = client.post("/observations", content=OBSERVED_IN_WARD, headers=TURTLE)
    assert moved.status_code == 200
    active = client.get("/profile/active").json()["active"]
    assert active["context_class"] == HOSPITAL
    context = client.get("/context").json()
    bad = client.post("/observations", content=b"<urn:a> <urn:b>", headers=TURTLE)
    assert bad.status_code == 400
    assert client.get("/context").json() == context
    assert client.get("/profile/active").json()["active"] == active


@pytest.mark.parametrize("body", [{}, {"peer": 7}, {"peer": "robot-peer", "timeout": "soon"},
                                  {"peer": "robot-peer", "tasks": "not-a-list"}])
def test_a_malformed_negotiation_request_is_422_and_reaches_no_transport(robot, body):
    client, transport = robot
    response = client.post("/negotiations", json=body)
    assert response.status_code == 422, response.text
    assert transport.calls == []


def test_a_bad_goal_is_400_naming_the_known_goals(client):
    response = client.post("/goal", json={"goal": "fly-to-the-moon"})
    assert response.status_code == 400 and "reach-gate" in response.json()["error"]


# -- through the fake transport -------------------------------------------------------------


def test_negotiating_before_any_upload_is_409_and_reaches_no_transport(robot):
    client, transport = robot
    response = client.post("/negotiations", json={"peer": "robot-peer"})
    assert response.status_code == 409 and "profile" in response.json()["error"]
    assert transport.calls == []


def test_a_peer_that_never_answers_is_504_with_a_waiting_record(robot):
    client, transport = robot
    _configure(client)
    response = client.post("/negotiations", json={"peer": "robot-peer", "timeout": 1.5})
    assert response.status_code == 504
    record = response.json()
    assert record["reason"] == "peer-unreachable" and record["decision"] == "wait"
    assert record["outcome"] is None
    # The transport got the party the uploads built, and the request's bound.
    (call,) = transport.calls
    assert call["peer"] == "robot-peer" and call["timeout"] == 1.5
    assert call["party"].graded.context_class == AIRPORT
    stored = client.get(f"/negotiations/{record['id']}").json()
    assert stored["id"] == record["id"] and stored["reason"] == "peer-unreachable"
    listed = client.get("/negotiations").json()["negotiations"]
    assert [r["id"] for r in listed] == [record["id"]]


def test_an_unknown_negotiation_is_404(client):
    assert client.get("/negotiations/does-not-exist").status_code == 404


def test_the_openapi_document_lists_every_route_behind_the_token(client):
    document = client.get("/openapi.json").json()
    assert {"/profile", "/status", "/context", "/observations", "/goal", "/negotiations",
            "/negotiations/{negotiation_id}", "/profile/active", "/health"} <= set(
                document["paths"])
    assert "HTTPBearer" in document["components"]["securitySchemes"]
    assert json.dumps(document).count("/party") == 0  # not without --experiments
