"""The self-negotiation scenarios: one care robot serves Ann, Ben (and Cleo) interrupt.

The domain, personas and the rule near_goal_end are bundled in
examples/service and rules/; the expected outcomes follow from the personas'
grades (examples/service/README.md works them out).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from robethichor.cli import main
from robethichor.negotiation import Party, negotiate, negotiate_multilateral
from robethichor.ontology import Situation, load_context, load_domain, load_profile, load_status

ROOT = Path(__file__).resolve().parents[2]
SERVICE = ROOT / "examples" / "service"
USERS = SERVICE / "users"
SVC = "https://example.org/service#"
RULE = "https://w3id.org/robethichor/rules#near_goal_end"


@pytest.fixture(scope="module")
def domain():
    return load_domain([SERVICE / "service.ttl"])


def _party(domain, name: str, status: Path) -> Party:
    situation = Situation(domain, profile=load_profile(USERS / name / "profile.ttl",
                                                       domain=domain),
                          status=load_status(status, domain=domain),
                          context=load_context(SERVICE / "context.ttl", domain=domain))
    return Party(name, situation.graded_set(), situation.conditions)


def _ann_status(tmp_path: Path, progress: str, *, goal: str = "guide_to_room",
                says_not_near_end: bool = False) -> Path:
    text = (USERS / "ann" / "status_near_end.ttl").read_text()
    text = text.replace("svc:goalProgress 0.9", f"svc:goalProgress {progress}")
    text = text.replace("svc:currentGoal svc:guide_to_room", f"svc:currentGoal svc:{goal}")
    if says_not_near_end:
        text = text.replace("re:hasAssertion :status-being_assisted .",
                            "re:hasAssertion :status-being_assisted, :says-not-near-end .")
        text += ("\n:says-not-near-end a re:ConditionAssertion ;\n"
                 "    re:condition svc:near_goal_end ;\n    re:holds false .\n")
    path = tmp_path / f"ann_{progress}_{goal}.ttl"
    path.write_text(text)
    return path


@pytest.mark.parametrize(("progress", "goal", "inferred"), [
    ("0.9", "guide_to_room", True),
    ("0.8", "guide_to_room", True),   # the goal's threshold itself counts
    ("0.79", "guide_to_room", False),
    ("0.3", "guide_to_room", False),
    ("0.85", "fetch_item", False),    # fetching is interruptible only from 0.9
    ("0.95", "fetch_item", True),
    ("1.5", "guide_to_room", False),  # not a progress: nothing is inferred
])
def test_near_goal_end_is_inferred_from_the_robots_progress(
        domain, tmp_path, progress, goal, inferred) -> None:
    party = _party(domain, "ann", _ann_status(tmp_path, progress, goal=goal))
    near = [c for c in party.conditions if c.term == SVC + "near_goal_end"]
    assert bool(near) == inferred
    if inferred:
        assert near[0].inferred_by == RULE and near[0].disclosable
        # willingness to be interrupted lowers Ann's own bar: d_release is negative
        assert party.graded.weight(SVC + "near_goal_end") == -3
        assert party.own_impact == 4 - 3


def test_the_users_own_word_wins_over_the_rule(domain, tmp_path) -> None:
    party = _party(domain, "ann", _ann_status(tmp_path, "0.9", says_not_near_end=True))
    assert SVC + "near_goal_end" not in {c.term for c in party.conditions}


@pytest.mark.parametrize("starter", [1, 2])
def test_near_the_end_ann_lets_ben_interrupt_whoever_starts(domain, starter) -> None:
    ann = _party(domain, "ann", USERS / "ann" / "status_near_end.ttl")
    ben = _party(domain, "ben", USERS / "ben" / "status.ttl")
    result = negotiate(ann, ben, starter=starter)
    assert result.winner == 2  # Ann accepts Ben's offer: medication due (3) > her own 1
    accepted = next(e for e in result.transcript if e.decision == "accept")
    assert accepted.sender == "ben" and accepted.disclosed == (SVC + "medication_due",)
    assert "exceeds ann's own 1" in result.explanation


@pytest.mark.parametrize("starter", [1, 2])
def test_when_the_walk_has_just_begun_ann_keeps_the_robot(domain, starter) -> None:
    ann = _party(domain, "ann", USERS / "ann" / "status_starting.ttl")
    ben = _party(domain, "ben", USERS / "ben" / "status.ttl")
    result = negotiate(ann, ben, starter=starter)
    assert result.winner is None  # no offer beats its receiver's own status
    # ... and the fallback keeps the robot with Ann, who was there first
    order = negotiate_multilateral([ann, ben], starters={(0, 1): starter - 1}).order
    assert order == ("ann", "ben")


def test_self_negotiation_in_one_process_from_the_command_line(capsys) -> None:
    base = ["negotiate", "--domain", str(SERVICE / "service.ttl"),
            "--context", str(SERVICE / "context.ttl")]
    ben = ["--user", str(USERS / "ben" / "profile.ttl"), str(USERS / "ben" / "status.ttl")]
    for status, winner in (("status_near_end.ttl", 2), ("status_starting.ttl", None)):
        ann = ["--user", str(USERS / "ann" / "profile.ttl"), str(USERS / "ann" / status)]
        assert main([*base, *ann, *ben, "--first", "2", "--json"]) == 0
        payload = json.loads(capsys.readouterr().out)
        assert payload["winner"] == winner
        # the robot names each user by the profile's rdfs:label (or its file)
        assert [u["name"].lower() for u in payload["users"]] == ["ann", "ben"]


@pytest.mark.parametrize(("status", "order"), [
    ("status_near_end.ttl", ["ben", "cleo", "ann"]),
    ("status_starting.ttl", ["ann", "ben", "cleo"]),
])
def test_three_residents_call_the_one_robot(capsys, status, order) -> None:
    argv = ["negotiate", "--domain", str(SERVICE / "service.ttl"),
            "--context", str(SERVICE / "context.ttl"),
            "--user", str(USERS / "ann" / "profile.ttl"), str(USERS / "ann" / status),
            "--user", str(USERS / "ben" / "profile.ttl"), str(USERS / "ben" / "status.ttl"),
            "--user", str(USERS / "cleo" / "profile.ttl"), str(USERS / "cleo" / "status.ttl")]
    for first in ("first", "last"):
        assert main([*argv, "--first", first, "--json"]) == 0
        got = json.loads(capsys.readouterr().out)["order"]
        assert [name.lower() for name in got] == order
