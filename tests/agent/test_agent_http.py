"""The REST connector of a real agent process: authentication, size cap, uploads, MAPE loop.

One agent subprocess (real uvicorn, real Zenoh session) serves the whole
module; it is configured over HTTP with persona A and observations that place
the robot at an airport gate. Every test that reads or changes that state asks
for ``baseline``, which sets it again first, so the tests pass in any order and
none has to undo what it changed. The HTTP layer's own rules are tested in
process in test_connector_http.py; here they are checked end to end.
"""

from __future__ import annotations

import json
import secrets
import shutil
import stat
import subprocess
import sys
import threading
from pathlib import Path

import httpx
import pytest
from agent_support import (
    OBSERVED_AT_GATE,
    OBSERVED_IN_WARD,
    first_line,
    persona_file,
    post_observations,
    single_agent,
)

from robethichor.agent import free_port

AIRPORT = "https://w3id.org/robethichor/airport#Airport"
HOSPITAL = "https://w3id.org/robethichor/hospital#Hospital"
MAX_BODY = 64 * 1024


pytestmark = [pytest.mark.network, pytest.mark.slow]


def _configure(running) -> None:
    """Persona A's profile and airport status, observed at the gate."""
    running.expect(running.put_file("/profile", persona_file("A", "ethic_profiles.ttl")))
    running.expect(running.put_file("/status", persona_file("A", "user_status_airport.ttl")))
    running.expect(post_observations(running, OBSERVED_AT_GATE))


@pytest.fixture(scope="module")
def agent():
    with single_agent("robot-http", args=("--max-body", str(MAX_BODY))) as running:
        _configure(running)
        yield running


@pytest.fixture
def baseline(agent):
    """The module's agent, set to the module's starting state before this test."""
    _configure(agent)
    return agent


def _bare(agent) -> httpx.Client:
    return httpx.Client(base_url=agent.url, timeout=10)


def test_readiness_line_names_the_endpoints(agent):
    assert agent.ready["name"] == "robot-http"
    assert agent.ready["http"] == agent.url and agent.url.startswith("http://127.0.0.1:")
    assert agent.ready["zenoh"]["listen"] == [agent.endpoint]
    assert agent.ready["token_file"] == str(agent.token_file)


def test_health_without_token_says_only_alive_and_with_it_reveals_no_profile(agent):
    with _bare(agent) as client:
        response = client.get("/health")
        wrong = client.get("/health", headers={"Authorization": "Bearer not-the-token"})
    assert response.status_code == wrong.status_code == 200
    assert response.json() == wrong.json() == {"status": "ok"}  # no names, peers, counters
    full = agent.expect(agent.http().get("/health"))
    assert full["name"] == "robot-http" and full["ready"] is True
    assert full["authenticated"] is True and "total" in full["dropped"]
    text = json.dumps(full)
    assert "paper#" not in text and "personas" not in text


@pytest.mark.parametrize("route", ["/profile/active", "/context", "/negotiations",
                                   "/openapi.json", "/negotiations/nope"])
def test_missing_or_wrong_token_is_401(agent, route):
    with _bare(agent) as client:
        missing = client.get(route)
        wrong = client.get(route, headers={"Authorization": "Bearer not-the-token-at-all"})
        basic = client.get(route, headers={"Authorization": f"Basic {agent.token}"})
    for response in (missing, wrong, basic):
        assert response.status_code == 401, response.text
        assert response.headers["www-authenticate"] == "Bearer"


def test_uploads_need_the_token_too(agent):
    body = persona_file("A", "ethic_profiles.ttl").read_bytes()
    with _bare(agent) as client:
        response = client.put("/profile", content=body, headers={"Content-Type": "text/turtle"})
    assert response.status_code == 401


def test_openapi_document_lists_the_routes(agent):
    document = agent.expect(agent.http().get("/openapi.json"))
    paths = set(document["paths"])
    assert {"/profile", "/status", "/context", "/observations", "/goal", "/negotiations",
            "/negotiations/{negotiation_id}", "/profile/active", "/health"} <= paths
    assert "HTTPBearer" in document["components"]["securitySchemes"]


def test_oversized_body_is_413_by_content_length(agent):
    response = agent.http().put("/status", content=b"#" * (MAX_BODY + 1),
                                headers={"Content-Type": "text/turtle"})
    assert response.status_code == 413


def test_oversized_chunked_body_is_413_on_the_streamed_size(agent):
    def chunks():
        for _ in range(20):
            yield b"#" * 8192  # 160 KiB in all, no Content-Length header

    response = agent.http().put("/status", content=chunks(),
                                headers={"Content-Type": "text/turtle"})
    assert "content-length" not in {k.lower() for k in response.request.headers}
    assert response.status_code == 413


def test_unsupported_media_type_is_415(agent):
    response = agent.http().put("/status", content=b"status", headers={"Content-Type":
                                                                       "text/plain"})
    assert response.status_code == 415


def test_unparsable_document_is_400_and_names_the_body_not_a_temp_file(agent):
    response = agent.http().put("/status", content=b"@prefix : <x> . :a :b",
                                headers={"Content-Type": "text/turtle"})
    assert response.status_code == 400
    assert "request body" in response.json()["error"]
    assert "/tmp" not in response.text


def test_uploads_are_loaded_in_memory_and_leave_nothing_in_the_temp_dir(baseline):
    agent = baseline
    # The agent runs with TMPDIR set to the folder holding its token and log
    # (AgentProcess): whatever it writes to a temporary file lands there.
    tmp = agent.token_file.parent
    marker = f"marker-{secrets.token_hex(8)}"
    profile = persona_file("A", "ethic_profiles.ttl").read_bytes() + f"\n# {marker}\n".encode()
    status = persona_file("A", "user_status_airport.ttl").read_bytes() + f"# {marker}\n".encode()
    agent.expect(agent.http().put("/profile", content=profile,
                                  headers={"Content-Type": "text/turtle"}))
    agent.expect(agent.http().put("/status", content=status,
                                  headers={"Content-Type": "text/turtle"}))
    bad = agent.http().put("/status", content=f"# {marker}\n:a :b".encode(),
                           headers={"Content-Type": "text/turtle"})
    assert bad.status_code == 400
    entries = sorted(tmp.rglob("*"))
    assert [e.name for e in entries if e.is_dir()] == []  # no scratch folder at all
    assert {e.name for e in entries} == {agent.token_file.name, agent.log_path.name}
    for entry in entries:
        assert marker.encode() not in entry.read_bytes(), entry


def test_invalid_profile_is_422_with_the_report_and_the_previous_profile_stays(baseline):
    agent = baseline
    before = agent.expect(agent.http().get("/profile/active"))
    assert before["active"]["context_class"] == AIRPORT
    text = persona_file("A", "ethic_profiles.ttl").read_text(encoding="utf-8")
    broken = text.replace("re:gradedDisposition paper:d2 ; re:gradeValue 4",
                          "re:gradedDisposition paper:d2 ; re:gradeValue 9", 1)
    assert broken != text
    response = agent.http().put("/profile", content=broken.encode(),
                                headers={"Content-Type": "text/turtle"})
    assert response.status_code == 422
    report = response.json()["report"]
    assert report["conforms"] is False and report["violations"]
    assert any("9" in str(v.get("value")) for v in report["violations"])
    after = agent.expect(agent.http().get("/profile/active"))
    assert after == before


def test_paper_json_profile_is_accepted_by_media_type(baseline):
    # The paper's JSON (application/json) goes through the same path as Turtle.
    profile = {"airport": {f"d{i}": 1 for i in range(1, 18)},
               "hospital": {f"d{i}": 2 for i in range(1, 18)}}
    response = baseline.http().put("/profile", content=json.dumps(profile).encode(),
                                   headers={"Content-Type": "application/json"})
    assert response.status_code == 200, response.text
    assert response.json()["active"]["active"]["context_class"] == AIRPORT


def test_observations_switch_the_active_profile(baseline):
    agent = baseline
    start = agent.expect(agent.http().get("/profile/active"))["active"]
    assert start["context_class"] == AIRPORT
    moved = agent.expect(post_observations(agent, OBSERVED_IN_WARD))
    assert HOSPITAL in moved["context"]["classes"]
    assert AIRPORT not in moved["context"]["classes"]
    active = agent.expect(agent.http().get("/profile/active"))["active"]
    assert active["context_class"] == HOSPITAL
    assert active["version"] > start["version"]
    context = agent.expect(agent.http().get("/context"))
    assert context["version"] == moved["context"]["version"]
    assert any("context_from_location" in i for i in context["inferences"])
    agent.expect(post_observations(agent, OBSERVED_AT_GATE))  # and back
    back = agent.expect(agent.http().get("/profile/active"))["active"]
    assert back["context_class"] == AIRPORT


def test_repeating_the_same_observations_changes_nothing(baseline):
    agent = baseline
    before = agent.expect(agent.http().get("/context"))
    again = agent.expect(post_observations(agent, OBSERVED_AT_GATE))
    assert again["context"]["version"] == before["version"]
    assert again["context"]["unchanged_observations"] == before["unchanged_observations"] + 1


def test_goal_plans_tasks_and_unknown_goal_is_400(agent):
    plan = agent.expect(agent.http().post("/goal", json={"goal": "reach-gate"}))
    assert [t["name"] for t in plan["tasks"]] == ["move-to-elevator", "use-elevator",
                                                  "move-to-gate"]
    assert plan["tasks"][1]["resource"] == "elevator"
    bad = agent.http().post("/goal", json={"goal": "fly-to-the-moon"})
    assert bad.status_code == 400 and "reach-gate" in bad.json()["error"]


def test_unknown_negotiation_is_404(agent):
    assert agent.http().get("/negotiations/does-not-exist").status_code == 404


def test_no_profile_content_in_the_log(agent):
    log = agent.log_text()
    for secret in ("paper#injured", "gradeValue", "prenatal", "paper#d2"):
        assert secret not in log


def _agent_cli(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "robethichor", "agent", *args],
                          capture_output=True, text=True, timeout=timeout, check=False)


def test_bad_name_and_missing_token_file_exit_2(tmp_path):
    bad_name = _agent_cli("--name", "robot/a", "--http", "127.0.0.1:0")
    assert bad_name.returncode == 2 and "--name" in bad_name.stderr
    missing = _agent_cli("--name", "robot-x", "--http", "127.0.0.1:0", "--insecure",
                         "--token-file", str(tmp_path / "absent.token"))
    assert missing.returncode == 2 and "absent.token" in missing.stderr


def test_busy_http_port_exits_3(agent):
    port = agent.url.rsplit(":", 1)[1]
    busy = _agent_cli("--name", "robot-busy", "--http", f"127.0.0.1:{port}",
                      "--listen", f"tcp/127.0.0.1:{free_port()}", "--insecure",
                      "--token-file", str(agent.token_file))
    assert busy.returncode == 3, (busy.returncode, busy.stderr[-2000:])


def test_without_a_token_file_a_private_random_token_is_generated_and_removed_at_exit():
    process = subprocess.Popen(
        [sys.executable, "-m", "robethichor", "agent", "--name", "robot-gen", "--insecure",
         "--http", "127.0.0.1:0", "--listen", f"tcp/127.0.0.1:{free_port()}"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,  # a few lines: no drain
    )
    try:
        line = first_line(process, what="the agent")
        ready = json.loads(line)
        token_file = Path(ready["token_file"])
        assert stat.S_IMODE(token_file.stat().st_mode) == 0o600
        token = token_file.read_text().strip()
        assert len(token) >= 32 and token not in line
        with httpx.Client(base_url=ready["http"], timeout=10) as client:
            assert client.get("/context").status_code == 401
            ok = client.get("/context", headers={"Authorization": f"Bearer {token}"})
            assert ok.status_code == 200
    finally:
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=10)
    assert process.returncode == 0  # SIGTERM is a clean stop
    removed = not token_file.parent.exists()  # the token this agent made died with it
    shutil.rmtree(token_file.parent, ignore_errors=True)
    assert removed, token_file.parent


class _ListSource:
    """A pluggable sensor source that publishes a fixed list of observation sets."""

    name = "list"

    def __init__(self, items) -> None:
        self.items = items
        self.done = threading.Event()

    def run(self, publish, stop) -> None:
        for item in self.items:
            if stop.is_set():
                return
            publish(item)
        self.done.set()


def test_a_sensor_source_feeds_the_context_manager_which_publishes_only_changes():
    # In process: the monitor and analyze steps with a pluggable source and a fake reasoner.
    from robethichor.agent import EthicalContextManager, InferredContext

    def infer(status, context, observations):
        return InferredContext(classes=frozenset({observations}) if observations else frozenset())

    manager = EthicalContextManager(infer=infer)
    seen = []

    class Listener:
        def on_context(self, change) -> None:
            if change.observations == "veto":
                raise ValueError("vetoed")
            seen.append(sorted(change.inferred.classes))

    manager.subscribe(Listener())
    source = _ListSource(["gate", "gate", "ward", "veto", "ward"])
    manager.attach(source)
    assert source.done.wait(5)
    manager.stop()
    # gate (published), gate (same: not), ward (published), veto (raised: not committed),
    # ward (same as the committed one: not published).
    assert seen == [["gate"], ["ward"]]
    assert manager.inferred.classes == {"ward"} and manager.version == 2
    assert manager.unchanged == 2


def test_json_ld_status_is_accepted_by_media_type(baseline):
    from rdflib import Graph

    agent = baseline
    graph = Graph().parse(persona_file("A", "user_status_hospital.ttl"), format="turtle")
    body = graph.serialize(format="json-ld").encode()
    before = agent.expect(agent.http().get("/profile/active"))["active"]
    response = agent.http().put("/status", content=body,
                                headers={"Content-Type": "application/ld+json"})
    assert response.status_code == 200, response.text
    during = response.json()["active"]["active"]
    # Persona A's hospital status has other true conditions than the airport one.
    assert during["conditions"] != before["conditions"]
    assert during["version"] > before["version"]
