""""No active profile" is loud, and what RobEthiChor-ROS tolerates is a warning, not a refusal.

Real files throughout: the replication personas and the paper's JSON, with
one persona's profile cut to its airport context profile, and a JSON domain
whose implication file lists a disposition twice.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from robethichor.cli import main

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "tests" / "data" / "replication" / "simulation"


@pytest.fixture()
def airport_only(tmp_path) -> Path:
    """A copy of the simulation folder where persona A has no hospital context profile."""
    root = tmp_path / "simulation"
    shutil.copytree(SIM, root)
    profile = root / "personas" / "A" / "ethic_profiles.json"
    data = json.loads(profile.read_text())
    del data["hospital"]
    profile.write_text(json.dumps(data))
    return root


def _run(capsys, *args) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_explain_warns_of_no_active_profile_and_can_require_one(capsys, airport_only):
    args = ("explain", "--profile", airport_only / "personas/A/ethic_profiles.json",
            "--status", airport_only / "personas/A/user_status_hospital.json",
            "--context", airport_only / "hospital/context.json")
    code, out, err = _run(capsys, *args)
    assert code == 0
    assert "warning: no active profile" in err and "every condition weighs 0" in err
    code, out, _ = _run(capsys, *args, "--json")
    [warning] = json.loads(out)["warnings"]
    assert "no active profile" in warning and "hos:Hospital" in warning
    code, _, _ = _run(capsys, *args, "--require-active-profile")
    assert code == 1


def test_negotiate_warns_and_its_explanation_invents_no_profile(capsys, airport_only):
    args = ("negotiate", "--context", airport_only / "hospital/context.json",
            "--user", airport_only / "personas/A/ethic_profiles.json",
            airport_only / "personas/A/user_status_hospital.json",
            "--user", airport_only / "personas/B/ethic_profiles.json",
            airport_only / "personas/B/user_status_hospital.json", "--first", "2")
    code, out, _ = _run(capsys, *args, "--json")
    payload = json.loads(out)
    assert code == 0
    assert any("no active profile" in w for w in payload["warnings"])
    assert "A's profile for" not in payload["explanation"]
    code, _, err = _run(capsys, *args)
    assert "warning: no active profile for A" in err
    assert _run(capsys, *args, "--require-active-profile")[0] == 1


@pytest.mark.slow  # seconds
def test_experiments_warn_of_personas_without_an_active_profile(capsys, airport_only):
    code, out, err = _run(capsys, "experiment", "replicate", airport_only, "--context",
                          "hospital", "--json")
    assert code == 0
    warnings = json.loads(out)["warnings"]
    assert any(w.startswith("A: no active profile in hospital") for w in warnings)
    assert "no active profile" in err
    code, _, _ = _run(capsys, "experiment", "replicate", airport_only, "--context", "hospital",
                      "--require-active-profile")
    assert code == 1


@pytest.mark.slow  # seconds
def test_the_agent_accepts_a_profile_without_an_active_one_and_says_so(airport_only):
    from fastapi.testclient import TestClient

    from robethichor.agent import Agent, create_app
    from robethichor.ontology import load_domain

    token = "w" * 32
    for required, expected in ((False, 200), (True, 422)):
        agent = Agent(name="loud", domain=load_domain([SIM / "disposition_activation.json",
                                                       SIM / "ethical_implications.json"]),
                      transport=None, require_active_profile=required)
        client = TestClient(create_app(agent, token=token))
        client.headers["Authorization"] = f"Bearer {token}"
        try:
            for route, path in (("/status", "personas/A/user_status_hospital.json"),
                                ("/context", "hospital/context.json"),
                                ("/profile", "personas/A/ethic_profiles.json")):
                answer = client.put(route, content=(airport_only / path).read_bytes(),
                                    headers={"Content-Type": "application/json"})
            assert answer.status_code == expected, answer.text
            if not required:
                active = client.get("/profile/active").json()["active"]
                assert active["context_profile"] is None
                assert any("no active profile" in w for w in active["warnings"])
        finally:
            client.close()
            agent.close()


def test_a_duplicated_implication_is_a_warning_saying_how_it_counts(capsys, tmp_path):
    shutil.copy(SIM / "disposition_activation.json", tmp_path)
    implications = json.loads((SIM / "ethical_implications.json").read_text())
    task = next(iter(implications))
    implications[task].append(implications[task][0])
    (tmp_path / "ethical_implications.json").write_text(json.dumps(implications))
    code, out, _ = _run(capsys, "validate", "--no-reasoner",
                        "--domain", tmp_path / "disposition_activation.json",
                        "--domain", tmp_path / "ethical_implications.json")
    assert code == 0
    assert "it counts 2 times, as in the original RobEthiChor-ROS" in out
    code, _, _ = _run(capsys, "validate", "--no-reasoner", "--strict",
                      "--domain", tmp_path / "disposition_activation.json",
                      "--domain", tmp_path / "ethical_implications.json")
    assert code == 1


def test_a_condition_with_no_activation_is_a_warning(capsys, tmp_path):
    activations = json.loads((SIM / "disposition_activation.json").read_text())
    activations["quiet_condition"] = []
    (tmp_path / "disposition_activation.json").write_text(json.dumps(activations))
    shutil.copy(SIM / "ethical_implications.json", tmp_path)
    code, out, _ = _run(capsys, "validate", "--no-reasoner",
                        "--domain", tmp_path / "disposition_activation.json",
                        "--domain", tmp_path / "ethical_implications.json")
    assert code == 0, out
    assert "[warning]" in out and "quiet_condition" in out and "weighs 0" in out
