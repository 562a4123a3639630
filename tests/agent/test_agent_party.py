"""``PUT /party`` (``agent --experiments``) checks a party against the agent's domain.

In process (TestClient, no socket): a party whose terms the domain defines is
installed; a typo, another domain's term, an unknown task or a duplicate
condition is refused with 422 naming it, and the party in force stays.
"""

from __future__ import annotations

import json
from collections.abc import Iterator

import pytest
from agent_support import NoNetwork
from fastapi.testclient import TestClient

from robethichor.agent import Agent, create_app
from robethichor.ontology import load_domain

TOKEN = "party-test-token-" + "x" * 24
PAPER = "https://w3id.org/robethichor/paper#"
JSON = {"Content-Type": "application/json"}


@pytest.fixture(scope="module")
def domain():
    return load_domain()


@pytest.fixture
def robot(domain) -> Iterator[tuple[TestClient, Agent]]:
    agent = Agent(name="robot-p", domain=domain, transport=NoNetwork(), experiments=True)
    try:
        with TestClient(create_app(agent, token=TOKEN),
                        headers={"Authorization": f"Bearer {TOKEN}"}) as client:
            yield client, agent
    finally:
        agent.close()


def _party(terms: list[str], *, tasks: list[str] = (), orders: list[int] | None = None) -> bytes:
    orders = orders or list(range(1, len(terms) + 1))
    return json.dumps({
        "weights": {t: 2 for t in terms}, "tasks": list(tasks), "profile": None,
        "context_class": None,
        "conditions": [{"term": t, "order": o} for t, o in zip(terms, orders, strict=True)],
    }).encode()


def test_a_party_in_the_domains_vocabulary_is_installed(robot, domain) -> None:
    client, agent = robot
    terms = sorted(domain.conditions)[:3]
    answer = client.put("/party", content=_party(terms, tasks=sorted(domain.tasks)[:1]),
                        headers=JSON)
    assert answer.status_code == 200 and answer.json() == {"installed": True, "conditions": 3}
    assert agent.negotiation_manager.ready


@pytest.mark.parametrize(("change", "named"), [
    (lambda t: [*t, PAPER + "eldery"], PAPER + "eldery"),  # a typo of paper:elderly
    (lambda t: [*t, "https://example.org/other#tired"], "https://example.org/other#tired"),
])
def test_a_party_outside_the_domain_is_refused_and_the_previous_one_stays(
        robot, domain, change, named) -> None:
    client, agent = robot
    good = sorted(domain.conditions)[:2]
    assert client.put("/party", content=_party(good), headers=JSON).status_code == 200
    before = agent.negotiation_manager._party(None)
    refused = client.put("/party", content=_party(change(good)), headers=JSON)
    assert refused.status_code == 422
    assert named in refused.json()["error"]
    assert agent.negotiation_manager._party(None) is before


def test_an_unknown_task_or_order_below_one_is_refused(robot, domain) -> None:
    client, _ = robot
    terms = sorted(domain.conditions)[:1]
    task = client.put("/party", content=_party(terms, tasks=[PAPER + "fly"]), headers=JSON)
    assert task.status_code == 422 and PAPER + "fly" in task.json()["error"]
    order = client.put("/party", content=_party(terms, orders=[0]), headers=JSON)
    assert order.status_code == 422 and "order 0" in order.json()["error"]
