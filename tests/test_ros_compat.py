"""Mixed fleets (optional mode): robethichor against a RobEthiChor-ROS negotiation peer.

Our side is ``RosCompatNegotiator`` fed by the reasoner (the persona's JSON
through SHACL, rules and SPARQL to a graded set); the other side is the ROS
engine re-implemented from its source (``ros_negotiation_peer``), fed from the
same JSON files the way the ROS robot is. They talk through an in-memory
``/negotiation_msgs`` topic that delivers every message to both, in order.
For every ordered pair of the ten personas in both contexts, and both
starters, both sides must end as the published EQ1 runs recorded that pair
(outcome and rounds) for at least one of the starters.
"""

from __future__ import annotations

import csv
import json
import queue
import threading
import time
from pathlib import Path

import pytest
from ros_negotiation_peer import RosPeer

from robethichor.negotiation import Party
from robethichor.ontology import Document, Situation, load_context, load_profile, load_status
from robethichor.ros import (
    CompatOutcome,
    RosCompatNegotiator,
    compat_negotiator,
    load_bridge_domain,
)

DATA = Path(__file__).parent / "data" / "replication"
SIMULATION = DATA / "simulation"
PERSONAS = sorted(p.name for p in (SIMULATION / "personas").iterdir())


def published() -> dict[tuple[str, str, str], set[tuple[str, int]]]:
    rows: dict[tuple[str, str, str], set[tuple[str, int]]] = {}
    with (DATA / "published" / "simulation_published.csv").open() as f:
        for row in csv.DictReader(f):
            key = (row["context"], row["user"], row["opponent"])
            rows.setdefault(key, set()).add((row["result"], int(row["rounds"])))
    return rows


def read(path: Path) -> dict:
    return json.loads(path.read_text())


@pytest.fixture(scope="module")
def parties():
    """Our side for every persona and context: the reasoner's party, from the JSON files."""
    domain = load_bridge_domain()
    out = {}
    for context in ("airport", "hospital"):
        ctx = load_context(Document((SIMULATION / context / "context.json").read_text(),
                                    format="json", source=f"{context}.json"), domain=domain)
        for persona in PERSONAS:
            folder = SIMULATION / "personas" / persona
            profile = load_profile(Document((folder / "ethic_profiles.json").read_text(),
                                            format="json", source=f"{persona} profile"),
                                   domain=domain)
            status = load_status(Document((folder / f"user_status_{context}.json").read_text(),
                                          format="json", source=f"{persona} status"),
                                 domain=domain)
            situation = Situation(domain, profile=profile, status=status, context=ctx)
            party = Party(name=persona, graded=situation.graded_set(),
                          conditions=situation.conditions)
            out[persona, context] = (party, domain)
    return out


def run_pair(ours: RosCompatNegotiator, peer_of, *, our_dice: int, peer_dice: int):
    """Both sides on one in-memory topic; returns (our result, the peer's (outcome, rounds))."""
    topic: queue.Queue[str | None] = queue.Queue()
    peer = peer_of(topic.put)
    lock = threading.Lock()

    def ours_send(texts: list[str]) -> None:
        for text in texts:
            topic.put(text)

    def dispatch() -> None:
        while (text := topic.get()) is not None:
            peer.receive(text)
            with lock:
                ours_send(ours.receive(text, now=time.monotonic()))

    dispatcher = threading.Thread(target=dispatch, daemon=True)
    dispatcher.start()
    peer_result: list[tuple[str, int]] = []
    runner = threading.Thread(
        target=lambda: peer_result.append(peer.negotiate(["t1"], peer_dice)), daemon=True)
    runner.start()
    with lock:
        ours_send(ours.start(our_dice, now=time.monotonic()))
    deadline = time.monotonic() + 20
    while (ours.result is None or runner.is_alive()) and time.monotonic() < deadline:
        with lock:
            ours.tick(time.monotonic())
        time.sleep(0.001)
    topic.put(None)
    dispatcher.join(5)
    runner.join(5)
    assert ours.result is not None and peer_result, "the negotiation did not end"
    return ours.result, peer_result[0]


@pytest.mark.slow
@pytest.mark.parametrize("context", ["airport", "hospital"])
def test_both_sides_record_the_published_eq1_runs(parties, context):
    runs = published()
    activations = read(SIMULATION / "disposition_activation.json")
    implications = read(SIMULATION / "ethical_implications.json")
    for ours_name in PERSONAS:
        for peer_name in PERSONAS:
            if ours_name == peer_name:
                continue
            party, domain = parties[ours_name, context]
            folder = SIMULATION / "personas" / peer_name

            def peer_of(publish, folder=folder):
                return RosPeer(
                    publish=publish, implications=implications, activations=activations,
                    active_profile=read(folder / "ethic_profiles.json")[context],
                    user_status=read(folder / f"user_status_{context}.json"),
                )

            seen = []
            for our_dice, peer_dice in ((2, 1), (1, 2)):
                ours = compat_negotiator(party, domain, engine_id=f"robethichor-{ours_name}")
                mine, theirs = run_pair(ours, peer_of, our_dice=our_dice, peer_dice=peer_dice)
                assert mine.outcome is not CompatOutcome.TIMEOUT
                seen.append(((mine.outcome.value, mine.rounds), theirs))
            expected_ours = runs[context, ours_name, peer_name]
            expected_peer = runs[context, peer_name, ours_name]
            assert any(m in expected_ours and t in expected_peer for m, t in seen), (
                context, ours_name, peer_name, seen, expected_ours, expected_peer)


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
