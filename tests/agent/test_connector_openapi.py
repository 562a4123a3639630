"""The connector's OpenAPI document describes every answer, and the answers match it.

In process (TestClient, a transport that opens no socket), real loading and
SHACL validation. Each route's success answer has a schema; the errors a
client must handle (401, 400, 413, 415, 422 with the SHACL report) have theirs;
and real answers validate against the models the document was made from.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from agent_support import NoNetwork, persona_file
from fastapi.testclient import TestClient

from robethichor.agent import Agent, create_app
from robethichor.agent._schemas import (
    ActiveAnswer,
    ContextView,
    ErrorBody,
    Health,
    InvalidBody,
    NegotiationList,
)
from robethichor.app import include_app
from robethichor.ontology import load_domain

TOKEN = "openapi-test-token-" + "x" * 24


@pytest.fixture(scope="module")
def client() -> Iterator[TestClient]:
    agent = Agent(name="robot-o", domain=load_domain(), transport=NoNetwork(), experiments=True)
    try:
        # As ``robethichor agent`` serves it: with RobEthiApp mounted (its GET /pairing).
        with TestClient(create_app(agent, token=TOKEN, mounts=[include_app]),
                        headers={"Authorization": f"Bearer {TOKEN}"}) as test_client:
            yield test_client
    finally:
        agent.close()


def _schema_ref(operation: dict[str, Any], status: str) -> str:
    content = operation["responses"][status]["content"]["application/json"]
    schema = content["schema"]
    return schema.get("$ref") or str(schema)


def test_every_route_documents_its_success_answer(client) -> None:
    document = client.get("/openapi.json").json()
    operations = [(path, method, op) for path, item in document["paths"].items()
                  for method, op in item.items()]
    assert len(operations) >= 12  # the connector's routes, /party and /pairing
    for path, method, operation in operations:
        assert "200" in operation["responses"], (method, path)
        ref = _schema_ref(operation, "200")
        assert ref.startswith("#/components/schemas/") or "anyOf" in ref, (method, path, ref)
    schemas = document["components"]["schemas"]
    assert {"UploadAnswer", "ContextView", "ActiveAnswer", "NegotiationView", "NegotiationList",
            "GoalAnswer", "Health", "PublicHealth", "PartyInstalled", "ShaclReport"} <= set(schemas)


def test_uploads_document_their_errors_and_422_carries_the_shacl_report(client) -> None:
    document = client.get("/openapi.json").json()
    put_profile = document["paths"]["/profile"]["put"]
    for status in ("400", "401", "413", "415", "422"):
        assert status in put_profile["responses"], status
    assert _schema_ref(put_profile, "422").endswith("/InvalidBody")
    report = document["components"]["schemas"]["InvalidBody"]["properties"]["report"]
    assert "ShaclReport" in str(report)


def test_real_answers_validate_against_the_documented_models(client) -> None:
    ContextView.model_validate(client.get("/context").json())
    ActiveAnswer.model_validate(client.get("/profile/active").json())
    NegotiationList.model_validate(client.get("/negotiations").json())
    Health.model_validate(client.get("/health").json())
    text = persona_file("A", "ethic_profiles.ttl").read_text(encoding="utf-8")
    bad = text.replace("re:gradedDisposition paper:d2 ; re:gradeValue 4",
                       "re:gradedDisposition paper:d2 ; re:gradeValue 9", 1)
    assert bad != text
    refused = client.put("/profile", content=bad.encode(), headers={"Content-Type": "text/turtle"})
    assert refused.status_code == 422
    invalid = InvalidBody.model_validate(refused.json())
    assert invalid.report is not None and not invalid.report.conforms
    assert invalid.report.violations
    missing = client.get("/negotiations/nope")
    assert missing.status_code == 404
    assert ErrorBody.model_validate(missing.json()).error == "no negotiation 'nope'"
    no_token = client.get("/context", headers={"Authorization": ""})
    assert no_token.status_code == 401 and ErrorBody.model_validate(no_token.json()).error


def test_the_agent_layer_serves_no_app_unless_one_is_mounted() -> None:
    # The app sits above the agent: only a mount (the CLI's include_app) adds /app.
    agent = Agent(name="robot-n", domain=load_domain(), transport=NoNetwork())
    try:
        with TestClient(create_app(agent, token=TOKEN),
                        headers={"Authorization": f"Bearer {TOKEN}"}) as bare:
            assert bare.get("/app/", follow_redirects=False).status_code == 404
            assert bare.get("/pairing").status_code == 404
            assert "/pairing" not in bare.get("/openapi.json").json()["paths"]
    finally:
        agent.close()
