"""The adversarial corpus (``tests/data/bad``): every file refused clearly, offline, in bounds.

Each file is meant as a profile, a status or a context (its name says which)
and is run through ``validate``, ``explain``, ``negotiate`` (in-process, as
the console script runs them) and the connector's ``PUT /profile``,
``/status`` or ``/context`` (FastAPI's TestClient on the real connector app).
The command line must exit 1 or 2 naming the file and the culprit
(``culprits.json``) without a traceback; REST must answer 4xx, never 500,
and keep the previous profile, status and context in force. A last test
points every URL of the corpus at a local server that accepts connections
and never answers: every load must still end, and the server must never
have been contacted.
"""

from __future__ import annotations

import json
import socket
import threading
from pathlib import Path

import pytest
from agent_support import NoNetwork

from robethichor._errors import InputError, RobEthiChorError
from robethichor.cli import main

ROOT = Path(__file__).resolve().parents[2]
BAD = ROOT / "tests" / "data" / "bad"
CULPRITS: dict[str, str] = json.loads((BAD / "culprits.json").read_text(encoding="utf-8"))
FILES = sorted(CULPRITS)
SIM = ROOT / "tests" / "data" / "replication" / "simulation"
GOOD = {
    "profile": SIM / "personas" / "A" / "ethic_profiles.json",
    "status": SIM / "personas" / "A" / "user_status_airport.json",
    "context": SIM / "airport" / "context.json",
}
PEER = (SIM / "personas" / "B" / "ethic_profiles.json",
        SIM / "personas" / "B" / "user_status_airport.json")
#: Valid on their own, refused only in a situation: a context of two unrelated classes
#: validates, but makes the active profile of a profile graded for both ambiguous.
SITUATIONAL = {"context_two_classes.ttl"}
#: Documents naming another document to load: refused with 422 over REST.
REFERENCES = {"profile_remote_context.jsonld", "profile_file_context.jsonld",
              "profile_relative_context.jsonld", "profile_import_context.jsonld",
              "profile_context_in_list.jsonld", "profile_scoped_context.jsonld",
              "status_remote_context.jsonld", "context_remote_context.jsonld",
              "context_file_context.jsonld"}
#: The URL the corpus files name; the last test points it at a silent server.
PLACEHOLDER = "http://127.0.0.1:1"


def _role(name: str) -> str:
    return name.split("_", 1)[0]


def test_the_corpus_holds_every_case_of_the_issue():
    present = {p.name for p in BAD.iterdir()} - {"culprits.json"}
    assert present == set(FILES)
    assert len(FILES) >= 60
    for needed in ("profile_remote_context.jsonld", "profile_file_context.jsonld",
                   "profile_import_context.jsonld", "profile_billion_laughs.rdf",
                   "profile_deep_nesting.json", "profile_huge_integer.json",
                   "profile_empty.ttl", "profile_is_a_status.ttl",
                   "profile_typo_hasContextProfil.ttl", "context_typo_location.json",
                   "profile_duplicate_keys.json", "profile_grade_out_of_scale.json"):
        assert needed in present, needed


def _cli(capsys, *args: object) -> tuple[int, str]:
    code = main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.out + captured.err


@pytest.mark.slow
@pytest.mark.parametrize("name", FILES)
def test_the_command_line_refuses_each_file_naming_it_and_the_culprit(capsys, name):
    role, path = _role(name), BAD / name
    chosen = {**GOOD, role: path}
    runs = {
        "validate": ("validate", f"--{role}", path),
        "explain": ("explain", "--profile", chosen["profile"], "--status", chosen["status"],
                    "--context", chosen["context"]),
        "negotiate": ("negotiate", "--context", chosen["context"],
                      "--user", chosen["profile"], chosen["status"], "--user", *PEER,
                      "--first", "1"),
    }
    for command, args in runs.items():
        code, text = _cli(capsys, *args)
        if command == "validate" and name in SITUATIONAL:
            assert code == 0, text
            continue
        assert code in (1, 2), f"{command} {name}: exit {code}\n{text}"
        assert "Traceback" not in text, f"{command} {name}\n{text}"
        assert str(path) in text, f"{command} {name} does not name the file\n{text}"
        assert CULPRITS[name] in text, f"{command} {name} does not name {CULPRITS[name]!r}\n{text}"


_MEDIA = {".ttl": "text/turtle", ".jsonld": "application/ld+json", ".json": "application/json",
          ".rdf": "application/rdf+xml"}


@pytest.fixture(scope="module")
def connector():
    from fastapi.testclient import TestClient

    from robethichor.agent import Agent, create_app
    from robethichor.ontology import load_domain

    agent = Agent(name="corpus", domain=load_domain(), transport=NoNetwork())
    client = TestClient(create_app(agent, token="t" * 32))
    client.headers["Authorization"] = "Bearer " + "t" * 32
    for role, path in GOOD.items():
        answer = client.put(f"/{role}", content=path.read_bytes(),
                            headers={"Content-Type": "application/json"})
        assert answer.status_code == 200, answer.text
    try:
        yield client
    finally:
        client.close()
        agent.close()


@pytest.mark.parametrize("name", FILES)
def test_rest_answers_4xx_and_keeps_the_previous_state(connector, name):
    before_active = connector.get("/profile/active").json()
    before_context = connector.get("/context").json()
    assert before_active["active"] is not None
    path = BAD / name
    answer = connector.put(f"/{_role(name)}", content=path.read_bytes(),
                           headers={"Content-Type": _MEDIA[path.suffix]})
    assert 400 <= answer.status_code < 500, (answer.status_code, answer.text)
    if name in REFERENCES:
        assert answer.status_code == 422, answer.text
        assert "offline catalog" in answer.json()["error"]
    assert connector.get("/profile/active").json() == before_active
    assert connector.get("/context").json() == before_context


def _load(role: str, path: Path) -> None:
    from robethichor.ontology import (
        Situation,
        load_context,
        load_domain,
        load_profile,
        load_status,
    )

    domain = load_domain()
    if role == "profile":
        load_profile(path, domain=domain)
    elif role == "status":
        load_status(path, domain=domain)
    else:
        profile = load_profile(ROOT / "examples" / "replication" / "personas" / "A" /
                               "ethic_profiles.ttl", domain=domain)
        context = load_context(path, domain=domain)
        situation = Situation(domain, profile=profile, status=None, context=context)
        assert situation.active_profile is not None  # an ambiguous one raises


@pytest.mark.slow  # waits out a silent server
@pytest.mark.network
def test_nothing_waits_on_a_server_that_never_answers(tmp_path):
    listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    listener.bind(("127.0.0.1", 0))
    listener.listen(64)
    listener.settimeout(0.2)
    host, port = listener.getsockname()
    contacted: list[object] = []
    stop = threading.Event()

    def accept_and_say_nothing() -> None:
        held = []
        while not stop.is_set():
            try:
                held.append(listener.accept()[0])
                contacted.append(held[-1])
            except TimeoutError:
                continue
        for conn in held:
            conn.close()

    server = threading.Thread(target=accept_and_say_nothing, daemon=True)
    server.start()
    try:
        for name in FILES:
            raw = (BAD / name).read_bytes()
            target = tmp_path / name
            target.write_bytes(raw.replace(PLACEHOLDER.encode(), f"http://{host}:{port}".encode()))
            outcome: list[BaseException | None] = []

            def run(role: str = _role(name), path: Path = target,
                    outcome: list[BaseException | None] = outcome) -> None:
                try:
                    _load(role, path)
                    outcome.append(None)
                except RobEthiChorError as error:
                    outcome.append(error)
                except BaseException as error:  # noqa: BLE001 - reported below
                    outcome.append(error)

            worker = threading.Thread(target=run, daemon=True)
            worker.start()
            worker.join(timeout=20)  # a bound, not a speed target: a hang fails here
            assert not worker.is_alive(), f"{name} still loading after 20 s"
            assert outcome and isinstance(outcome[0], RobEthiChorError), (name, outcome)
        assert contacted == [], "a loader connected to the silent server"
    finally:
        stop.set()
        server.join(timeout=5)
        listener.close()


def test_endless_and_special_files_are_refused_before_they_are_read():
    from robethichor.ontology import load_domain, load_profile

    for special in ("/dev/zero", "/dev/urandom"):
        with pytest.raises(InputError, match="expected a regular file, got a character device"):
            load_profile(Path(special), domain=load_domain())
    with pytest.raises(InputError, match="directory"):
        load_profile(BAD, domain=load_domain())
