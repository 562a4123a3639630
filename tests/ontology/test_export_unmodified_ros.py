"""``export legacy`` serves an unmodified RobEthiChor-ROS robot: its loaders, our negotiation.

``RosRobot`` below is an independent re-implementation, written for this test
from the RobEthiChor-ROS sources (github.com/gianlucafilippone/robethichor-ros,
nodes/connector, ethics_manager, context_manager, negotiation_manager and
mission_controller), of what an unmodified ROS robot does with the files:

* the negotiation manager reads ``ethical_implications.json`` and
  ``disposition_activation.json`` with ``json.load``;
* the connector's ``POST /profile`` body ``{label: {disposition: grade}}``
  is merged into the ethics manager's profiles, and the context's
  ``location`` selects the active profile by exact label;
* the connector's ``POST /status`` body ``{condition: bool}`` is the status;
  the offers are the true conditions, one more per offer, in key order;
* the mission controller always asks for the task ``t1``;
* an offer's value sums, for each task of the offer the implications know,
  each implicated disposition that an offered condition activates and the
  active profile grades; the receiver accepts when the offer's value minus
  that of its own fullest offer is > 0; the engine alternates sender and
  receiver turns, a party with no offer left quits, and each robot counts
  its turns as rounds.

The exported files must load there unchanged and give the negotiation the
Turtle path gives: the same outcome for each robot and the same rounds.
"""

from __future__ import annotations

import itertools
import json
import threading
from pathlib import Path

import pytest

from robethichor._resources import data_dir
from robethichor.cli import main
from robethichor.negotiation import Party, negotiate
from robethichor.ontology import Situation, load_context, load_domain, load_profile, load_status

EXAMPLES = data_dir("examples") / "replication"
PERSONAS = ("A", "B", "C", "D", "E", "G")
TASK = "https://w3id.org/robethichor/airport#navigateToGate"


class RosRobot:
    """One ROS robot as configured from the exported files (see the module docstring)."""

    def __init__(self, folder: Path, location: str) -> None:
        with (folder / "ethical_implications.json").open() as f:
            self.implications = json.load(f)
        with (folder / "disposition_activation.json").open() as f:
            self.activation = json.load(f)
        profiles: dict[str, dict[str, int]] = {}
        profiles.update(json.loads((folder / "ethic_profiles.json").read_text()))  # POST /profile
        self.status = json.loads((folder / "user_status.json").read_text())  # POST /status
        assert isinstance(self.status, dict) and all(
            isinstance(v, bool) for v in self.status.values())
        assert location in profiles, f"the ROS planner finds no profile for {location!r}"
        self.impacts = profiles[location]
        assert all(isinstance(v, int) for v in self.impacts.values())
        self.tasks = ["t1"]  # the ROS mission controller's request
        held = [c for c, holds in self.status.items() if holds]
        self.offers = [(self.tasks, held[: k + 1]) for k in range(len(held))]
        self.max_offer = self.offers[-1] if self.offers else (self.tasks, [])

    def value(self, offer: tuple[list[str], list[str]]) -> int:
        tasks, conditions = offer
        total = 0
        for task in tasks:
            for disposition in self.implications.get(task, []):
                for condition in conditions:
                    if (disposition in self.activation.get(condition, [])
                            and disposition in self.impacts):
                        total += self.impacts[disposition]
        return total

    def accepts(self, offer: tuple[list[str], list[str]]) -> bool:
        return self.value(offer) - self.value(self.max_offer) > 0


class RosEngine:
    """One robot's ROS negotiation engine: its sender and receiver turns, its round counter.

    As in the ROS node, a message from the peer is handled on arrival (the
    subscription callback sets the peer's offer, quit or decision and an
    event) while the engine's thread waits on the events; every sender or
    receiver turn counts one round on this robot's own counter. The waits are
    bounded (the ROS node's own 5 s), so a broken exchange fails the test.
    """

    def __init__(self, robot, name):
        self.robot, self.name = robot, name
        self.peer = None
        self.offers = list(robot.offers)
        self.quitted = False
        self.opponent_quit_seen = False
        self.opponent_offer = None
        self.opponent_quitted = False
        self.opponent_decision = None
        self.offer_event = threading.Event()
        self.decision_event = threading.Event()
        self.rounds = 0

    def deliver(self, key, content):  # the subscription callback
        if key == "offer":
            self.opponent_offer = content
            self.offer_event.set()
        elif key == "quit":
            self.opponent_quitted = True
            self.offer_event.set()
        elif key == "decision":
            self.opponent_decision = content
            self.decision_event.set()

    def sender(self):
        self.rounds += 1
        if not self.offers:
            if not self.quitted:
                self.quitted = True
                self.peer.deliver("quit", True)
            if self.opponent_quitted:
                return "no-agreement"
            return self.receiver()
        self.peer.deliver("offer", self.offers.pop(0))
        assert self.decision_event.wait(5)
        self.decision_event.clear()
        decision, self.opponent_decision = self.opponent_decision, None
        return "winner" if decision == "accept" else self.receiver()

    def receiver(self):
        self.rounds += 1
        if self.opponent_quit_seen:
            return self.sender()
        assert self.offer_event.wait(5)
        self.offer_event.clear()
        if self.opponent_quitted:
            self.opponent_quit_seen = True
            if self.quitted:
                return "no-agreement"
            return self.sender()
        offer, self.opponent_offer = self.opponent_offer, None
        if self.robot.accepts(offer):
            self.peer.deliver("decision", "accept")
            return "loser"
        self.peer.deliver("decision", "reject")
        return self.sender()


def ros_negotiation(first: RosRobot, second: RosRobot) -> tuple[str, str, int, int]:
    """Both robots' outcomes and round counters, ``first`` starting as sender."""
    a, b = RosEngine(first, "first"), RosEngine(second, "second")
    a.peer, b.peer = b, a
    results: dict[str, str] = {}
    threads = [threading.Thread(target=lambda: results.__setitem__("a", a.sender())),
               threading.Thread(target=lambda: results.__setitem__("b", b.receiver()))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(15)
    assert set(results) == {"a", "b"}, "the ROS engines did not both end"
    return results["a"], results["b"], a.rounds, b.rounds


def _export(persona: str, out: Path, *extra: str) -> None:
    folder = EXAMPLES / "personas" / persona
    code = main(["export", "legacy", "--profile", str(folder / "ethic_profiles.ttl"),
                 "--status", str(folder / "user_status_airport.ttl"),
                 "--context", str(EXAMPLES / "airport" / "context.ttl"),
                 "--tasks", "air:navigateToGate", "--out", str(out), *extra])
    assert code == 0


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    root = tmp_path_factory.mktemp("ros")
    for persona in PERSONAS:
        _export(persona, root / persona, "--as-task", "t1")
    return root


@pytest.fixture(scope="module")
def parties():
    domain = load_domain()
    context = load_context(EXAMPLES / "airport" / "context.ttl", domain=domain)
    out = {}
    for persona in PERSONAS:
        folder = EXAMPLES / "personas" / persona
        situation = Situation(
            domain, profile=load_profile(folder / "ethic_profiles.ttl", domain=domain),
            status=load_status(folder / "user_status_airport.ttl", domain=domain),
            context=context)
        out[persona] = Party(name=persona, graded=situation.graded_set([TASK]),
                             conditions=situation.conditions)
    return out


def test_exported_files_load_unchanged_in_the_ros_robot(exported):
    robot = RosRobot(exported / "A", "airport")
    assert list(robot.implications) == ["t1"]
    assert robot.implications["t1"] == ["d10", "d11"]
    assert list(robot.status)[:4] == ["injured", "pregnant", "prenatal_care", "crowd_stress"]
    assert robot.impacts["d11"] == 2


def test_ros_negotiations_equal_the_turtle_path(exported, parties):
    checked = 0
    outcomes = set()
    for x, y in itertools.permutations(PERSONAS, 2):
        first, second, rounds_a, rounds_b = ros_negotiation(
            RosRobot(exported / x, "airport"), RosRobot(exported / y, "airport"))
        ours = negotiate(parties[x], parties[y], starter=1)
        expected = {None: ("no-agreement", "no-agreement"), 1: ("winner", "loser"),
                    2: ("loser", "winner")}[ours.winner]
        assert (first, second) == expected, (x, y)
        assert rounds_a == rounds_b == ours.rounds, (x, y)
        outcomes.add(first)
        checked += 1
    assert checked == len(PERSONAS) * (len(PERSONAS) - 1)
    # Not a vacuous check: both winners and no agreement occur.
    assert outcomes == {"winner", "loser", "no-agreement"}


def test_a_task_the_ros_robot_never_asks_for_is_a_warning(tmp_path, capsys):
    _export("A", tmp_path / "A")
    err = capsys.readouterr().err
    assert "task 'navigateToGate' would never be asked for" in err
    assert "--as-task t1" in err
    robot = RosRobot(tmp_path / "A", "airport")
    assert robot.value(robot.max_offer) == 0  # what the warning is about


def test_profile_and_status_exports_for_a_domain_of_one_s_own():
    from robethichor.ontology._export import legacy_profiles, legacy_user_status

    campus = data_dir("examples") / "campus"
    domain = load_domain([campus / "campus.ttl"])
    context = load_context(campus / "context.ttl", domain=domain)

    def situation(user: str) -> Situation:
        return Situation(
            domain, profile=load_profile(campus / "users" / f"{user}_profile.ttl", domain=domain),
            status=load_status(campus / "users" / f"{user}_status.ttl", domain=domain),
            context=context)

    dana = situation("dana")
    # The ROS planner matches the context's location exactly and knows no
    # hierarchy: the profile in force is also given under the context's class.
    profiles = legacy_profiles(dana.profile, domain, situation=dana)
    assert profiles == {"UniversityCampus": {"d9": 1, "d11": 3, "d12": 2, "d_exam": 4},
                        "ExamBuilding": {"d9": 1, "d11": 3, "d12": 2, "d_exam": 4}}
    assert legacy_profiles(dana.profile, domain) == {"UniversityCampus": profiles["ExamBuilding"]}
    status, warnings = legacy_user_status(situation("eli"))
    assert status == {"disabled": True}  # the private guide dog is left out ...
    assert "travelling_with_pets" in warnings[0]  # ... and said so


def test_a_negative_implication_stops_the_domain_export(tmp_path, capsys):
    campus = data_dir("examples") / "campus"
    code = main(["export", "legacy", "--domain", str(campus / "campus.ttl"),
                 "--profile", str(campus / "users" / "eli_profile.ttl"),
                 "--status", str(campus / "users" / "eli_status.ttl"),
                 "--context", str(campus / "context.ttl"), "--out", str(tmp_path / "x")])
    assert code == 1
    assert "negative impact" in capsys.readouterr().err
