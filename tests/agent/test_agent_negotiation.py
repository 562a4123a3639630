"""Two real agent processes negotiate over Zenoh after being configured over HTTP.

Robot A serves Alice (persona A), robot B serves Bob (persona B), both at the
airport. The reference semantics (docs: SEMANTICS, worked example) say the
airport negotiation between A and B ends without agreement after 10 rounds,
whoever starts, so first-come-first-served decides.
"""

from __future__ import annotations

import json
import time
from concurrent.futures import ThreadPoolExecutor

import pytest
import zenoh
from agent_support import agent_pair, configure, peer_record, wait_for

from robethichor.transport import Refusal, zenoh_config

pytestmark = [pytest.mark.network, pytest.mark.slow]  # agent processes, Zenoh, seconds


@pytest.fixture(scope="module")
def pair():
    with agent_pair(("robot-a", "robot-b")) as (a, b):
        with ThreadPoolExecutor(max_workers=2) as pool:
            for done in [pool.submit(configure, a, "A", "airport"),
                         pool.submit(configure, b, "B", "airport")]:
                done.result(timeout=90)
        yield a, b


def _negotiate(agent, **body):
    return agent.expect(agent.http().post("/negotiations", json=body))


def test_full_negotiation_between_two_agents(pair):
    a, b = pair
    mine = _negotiate(a, peer="robot-b", resource="elevator")
    theirs = peer_record(b, mine["id"])
    assert mine["role"] == "initiator" and theirs["role"] == "responder"
    for record in (mine, theirs):
        assert record["outcome"] == "no-agreement"
        assert record["rounds"] == 10
        assert record["fallback"] is True
        assert record["reason"] == "no-agreement"
    # Both hold the same handshake data, so they agree on the starter and on FCFS.
    assert mine["starter"] == theirs["starter"] in {"robot-a", "robot-b"}
    assert mine["first_come"] == theirs["first_come"] == "robot-a"  # A asked at once
    assert (mine["decision"], theirs["decision"]) == ("proceed", "wait")
    assert (mine["action"], theirs["action"]) == ("proceed", "wait")
    assert "first come first served" in mine["explanation"]
    # The transcripts are the two sides' views of the same ten turns.
    assert [e["turn"] for e in mine["transcript"]] == list(range(1, 11))
    assert [e["kind"] for e in mine["transcript"]] == [e["kind"] for e in theirs["transcript"]]


def test_first_come_first_served_follows_the_arrival_times(pair):
    a, b = pair
    # B reached the elevator half a second ago (after A first saw it on the network,
    # so the claim stands); A arrives when B asks it.
    earlier = time.time() - 0.5
    mine = _negotiate(b, peer="robot-a", resource="elevator", arrival=earlier)
    theirs = peer_record(a, mine["id"])
    assert mine["first_come"] == theirs["first_come"] == "robot-b"
    assert (mine["decision"], theirs["decision"]) == ("proceed", "wait")
    # A claim in the future is bounded by the moment it arrived: it cannot put A
    # behind B, whatever A says (here A asks, so A is first at that moment).
    mine = _negotiate(a, peer="robot-b", resource="elevator", arrival=time.time() + 3600)
    theirs = peer_record(b, mine["id"])
    assert mine["first_come"] == theirs["first_come"] == "robot-a"


def test_records_are_redacted_of_the_peer_conditions(pair):
    a, b = pair
    mine = _negotiate(a, peer="robot-b")
    theirs = peer_record(b, mine["id"])
    disclosed_by_a = {t for e in mine["transcript"] if e["from"] == "me" for t in e["disclosed"]}
    disclosed_by_b = {t for e in theirs["transcript"] if e["from"] == "me"
                      for t in e["disclosed"]}
    assert disclosed_by_a and disclosed_by_b and not disclosed_by_a & disclosed_by_b
    text_a, text_b = json.dumps(mine), json.dumps(theirs)
    assert not any(term in text_b for term in disclosed_by_a)
    assert not any(term in text_a for term in disclosed_by_b)
    # Of B's turns A keeps the size of each offer (B's own record says the same), never
    # its terms (the text check above; the connector blanks the fields as well).
    sizes_b = {e["turn"]: e["offer_size"] for e in theirs["transcript"] if e["from"] == "me"}
    kept = {e["turn"]: e["offer_size"] for e in mine["transcript"] if e["from"] == "peer"}
    assert kept == sizes_b and any(kept.values())
    # A's own view still shows the utility it computed for B's offers.
    assert any(e["utility"] is not None for e in mine["transcript"] if e["from"] == "peer")


def test_records_are_listed_and_fetched_by_id(pair):
    a, _ = pair
    mine = _negotiate(a, peer="robot-b")
    listing = a.expect(a.http().get("/negotiations"))
    assert mine["id"] in [r["id"] for r in listing["negotiations"]]
    assert all("transcript" not in r for r in listing["negotiations"])
    fetched = a.expect(a.http().get(f"/negotiations/{mine['id']}"))
    assert fetched == mine


def test_unreachable_peer_ends_in_time_with_wait(pair):
    a, _ = pair
    response = a.http().post("/negotiations", json={"peer": "robot-nobody", "timeout": 1.5})
    assert response.status_code == 504  # no negotiation took place
    record = response.json()
    assert record["outcome"] is None and record["reason"] == "peer-unreachable"
    assert record["authenticated"] is False
    # The peer's arrival time is unknown: the fallback never lets this robot proceed.
    assert record["fallback"] is True and record["decision"] == "wait"
    assert record["first_come"] is None


def test_negotiating_with_itself_is_refused(pair):
    a, _ = pair
    response = a.http().post("/negotiations", json={"peer": "robot-a"})
    assert response.status_code == 400


def test_garbage_on_the_agent_keys_is_dropped_and_counted(pair):
    a, b = pair
    raw = zenoh.open(zenoh_config(connect=[a.endpoint]))
    try:
        before = a.expect(a.http().get("/health"))["dropped"]
        hello = "robethichor/agents/robot-a/hello"
        stray = "robethichor/neg/not-a-session/robot-a"
        oversized = json.dumps({"v": 1, "pad": "x" * 100_000}).encode()
        envelope = json.dumps({"v": 1, "s": "s1", "f": "mallory", "t": "robot-a", "n": 1,
                               "k": "offer", "p": {"d": ["x"], "z": 1}}).encode()

        def counted():
            raw.put(hello, b"\x00\xffnot json")
            raw.put(hello, oversized)
            raw.put(stray, envelope)
            now = a.expect(a.http().get("/health"))["dropped"]
            # Unsigned bytes on the HELLO key, too big a message, an unknown session.
            return (now["unauthenticated"] > before["unauthenticated"]
                    and now["oversized"] > before["oversized"]
                    and now["unknown-session"] > before["unknown-session"]) and now

        after = wait_for(counted, timeout=15, what="the dropped counters to increase")
        assert after["total"] > before["total"]
    finally:
        raw.close()
    assert a.alive() and b.alive()
    record = _negotiate(a, peer="robot-b")
    assert record["outcome"] == "no-agreement" and record["rounds"] == 10


def test_the_initiators_tasks_are_the_ones_both_robots_negotiate(pair):
    a, b = pair
    task = "https://w3id.org/robethichor/airport#takeElevator"
    mine = _negotiate(a, peer="robot-b", resource="elevator", tasks=[task])
    theirs = peer_record(b, mine["id"])
    assert mine["tasks"] == theirs["tasks"] == [task]
    assert mine["rounds"] == theirs["rounds"]
    assert {mine["outcome"], theirs["outcome"]} in ({"winner", "loser"}, {"no-agreement"})
    assert [mine["decision"], theirs["decision"]].count("proceed") == 1


def test_a_task_the_responder_does_not_know_is_refused_with_the_task_named():
    # The responder's side in isolation: deriving a party for an unknown task fails
    # in the Ethics Manager's state, and the Negotiation Manager turns it into a
    # refusal reason for the wire (the session layer then records it on both sides).
    from robethichor._errors import InputError
    from robethichor.agent import NegotiationManager

    class State:
        def party_for(self, name, tasks):
            raise InputError(f"unknown task {tasks[0]!r}", term=tasks[0])

    manager = NegotiationManager(name="robot-b", transport=None)
    manager.update(State())
    answer = manager.provide("robot-a", ("https://example.org/t#fly",))
    assert answer == Refusal("unknown task https://example.org/t#fly")
    manager.update(None)
    refusal = manager.provide("robot-a", ())
    assert isinstance(refusal, Refusal) and "not ready" in refusal.reason
