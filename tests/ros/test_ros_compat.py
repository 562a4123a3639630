"""Mixed fleets (optional mode): the RobEthiChor-ROS protocol state machine, without a network.

The published EQ1 runs of every persona pair, against the ROS engine
re-implemented from its source, are checked live in
``test_ros_compat_agent.py`` (a real agent, its real transport, a Zenoh
router). Here: the rules that keep this side safe (never a winner on a
timeout, third parties and malformed messages ignored) and what a result
carries for the agent's record (starter, rounds, a transcript that keeps
only the size of the opponent's offers).
"""

from __future__ import annotations

import json
import threading
from pathlib import Path

from ros_negotiation_peer import RosPeer

from robethichor.ros import CompatOutcome, RosCompatNegotiator


def msg(sender: str, key: str, content: object) -> str:
    return json.dumps({"id": sender, "key": key, "content": content})


def test_our_side_never_wins_on_a_timeout():
    ours = RosCompatNegotiator(engine_id="a", weights={"injured": 3}, conditions=["injured"],
                               turn_timeout=1.0, dice_timeout=1.0)
    ours.start(7, now=0.0)
    ours.tick(2.0)  # no dice from anyone
    assert ours.result.outcome is CompatOutcome.TIMEOUT
    ours = RosCompatNegotiator(engine_id="a", weights={}, conditions=["injured"],
                               turn_timeout=1.0)
    ours.start(7, now=0.0)
    sent = ours.receive(json.dumps({"id": "b", "key": "dice", "content": 3}), now=0.1)
    assert json.loads(sent[0])["key"] == "offer"  # the higher dice starts
    ours.tick(5.0)  # no decision: the ROS engine would call itself winner here
    assert ours.result.outcome is CompatOutcome.TIMEOUT


def test_malformed_and_third_party_messages_are_ignored():
    ours = RosCompatNegotiator(engine_id="a", weights={"injured": 3}, conditions=["injured"])
    ours.start(1, now=0.0)
    assert ours.receive("not json", now=0.0) == []
    assert ours.receive(json.dumps({"id": "b", "key": "dice", "content": "9"}), now=0.0) == []
    ours.receive(json.dumps({"id": "b", "key": "dice", "content": 9}), now=0.0)
    # A third engine's offer is not the opponent's.
    assert ours.receive(json.dumps({"id": "c", "key": "offer",
                                    "content": {"task": ["t1"], "conditions": ["x"]}}),
                        now=0.0) == []
    reply = ours.receive(json.dumps({"id": "b", "key": "offer",
                                     "content": {"task": ["t1"], "conditions": ["injured",
                                                                                "injured"]}}),
                         now=0.0)
    assert json.loads(reply[0]) == {"id": "a", "key": "decision", "content": "accept"}
    assert ours.result.outcome is CompatOutcome.LOSER


def test_a_result_says_who_started_and_keeps_only_the_size_of_the_opponents_offers():
    ours = RosCompatNegotiator(engine_id="a", weights={"injured": 3, "elderly": 1},
                               conditions=["injured", "elderly"])
    ours.start(1, now=0.0)
    ours.receive(msg("b", "dice", 9), now=0.0)  # b starts
    reply = ours.receive(msg("b", "offer", {"task": ["t1"], "conditions": ["pregnant"]}),
                         now=0.0)
    assert [json.loads(r)["key"] for r in reply] == ["decision", "offer"]
    assert json.loads(reply[1])["content"] == {"task": ["t1"], "conditions": ["injured"]}
    ours.receive(msg("b", "decision", "accept"), now=0.1)
    result = ours.result
    assert result.outcome is CompatOutcome.WINNER and result.starter_is_me is False
    assert result.rounds == 2 and result.opponent == "b"
    theirs, mine = result.transcript
    assert (theirs.mine, theirs.conditions, theirs.size, theirs.utility, theirs.decision) == (
        False, (), 1, -4, "reject")
    assert (mine.mine, mine.conditions, mine.size, mine.decision) == (
        True, ("injured",), 1, "accept")


def test_stop_ends_with_timeout_and_keeps_the_rounds_played():
    ours = RosCompatNegotiator(engine_id="a", weights={}, conditions=["injured"])
    ours.start(5, now=0.0)
    ours.receive(msg("b", "dice", 2), now=0.0)  # we start: one offer out, waiting
    ours.stop()
    assert ours.result.outcome is CompatOutcome.TIMEOUT
    assert ours.result.rounds == 1 and ours.result.starter_is_me is True
    assert ours.receive(msg("b", "decision", "accept"), now=0.1) == []  # too late
    assert ours.result.outcome is CompatOutcome.TIMEOUT


def test_a_dice_seen_before_start_is_the_opponents():
    ours = RosCompatNegotiator(engine_id="a", weights={}, conditions=["injured"])
    assert ours.receive(msg("b", "dice", 7), now=0.0) == []  # idle: kept
    sent = ours.start(3, now=0.0)
    assert [json.loads(t)["key"] for t in sent] == ["dice"]  # b's higher dice: we receive
    assert ours.deadline is not None


def test_the_mode_is_explicit_and_replaces_the_authenticated_transport(capsys):
    """Exit 2, a clear message and nothing opened, when the options mix the two modes."""
    from robethichor.cli import main

    router = ["--router", "tcp/127.0.0.1:7447"]
    cases = [
        (["--ros-compat"], "--router is required"),
        (["--ros-compat", *router, "--insecure"], "cannot be combined with --identity"),
        (["--ros-compat", *router, "--connect", "tcp/127.0.0.1:7448"], "not --connect"),
        (["--ros-compat", *router, "--ros-distro", "iron"], "humble or jazzy"),
        ([*router, "--insecure"], "go with --ros-compat"),
    ]
    for args, message in cases:
        assert main(["agent", "--name", "robot-a", *args]) == 2, args
        assert message in capsys.readouterr().err, args


def test_the_test_peer_counts_rounds_alike_when_a_quit_lands_right_after_its_reject():
    """The ROS engine's second race (``ros_negotiation_peer``'s docstring, docs/ros.md).

    Every reply of ours is delivered inside the peer's publish call, before its
    next line runs: the overlap that made the source end one round early under
    load. Airport, ours J against the peer's A, A starting: both sides must end
    with no agreement at the published 12 rounds.
    """
    simulation = Path(__file__).parent.parent / "data" / "replication" / "simulation"

    def read(path: Path) -> dict:
        return json.loads(path.read_text())

    implications = read(simulation / "ethical_implications.json")
    activations = read(simulation / "disposition_activation.json")
    ours_profile = read(simulation / "personas" / "J" / "ethic_profiles.json")["airport"]
    ours_status = read(simulation / "personas" / "J" / "user_status_airport.json")
    weights = {condition: sum(ours_profile.get(d, 0) for d in implications["t1"]
                              if d in dispositions)
               for condition, dispositions in activations.items()}
    ours = RosCompatNegotiator(engine_id="ours", weights=weights,
                               conditions=[c for c, held in ours_status.items() if held])
    lock = threading.RLock()
    peer: RosPeer

    def publish(text: str) -> None:  # the peer's message, answered before publish returns
        with lock:
            replies = ours.receive(text, now=0.0)
        for reply in replies:
            peer.receive(reply)

    peer_folder = simulation / "personas" / "A"
    peer = RosPeer(publish=publish, implications=implications, activations=activations,
                   active_profile=read(peer_folder / "ethic_profiles.json")["airport"],
                   user_status=read(peer_folder / "user_status_airport.json"), timeout=5.0)
    out: list[tuple[str, int]] = []
    engine = threading.Thread(target=lambda: out.append(peer.negotiate(["t1"], 2)))
    engine.start()
    with lock:
        first = ours.start(1, now=0.0)
    for text in first:
        peer.receive(text)
    engine.join(30)
    assert out == [("no-agreement", 12)]
    assert ours.result is not None
    assert (ours.result.outcome, ours.result.rounds) == (CompatOutcome.NO_AGREEMENT, 12)
