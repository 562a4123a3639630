"""Faults between two real agent processes: a peer killed or frozen mid-negotiation, intruders.

The agents run with ``--experiments`` (a party installed over ``PUT /party``)
and a slow engine (``slow_agent.py``) so that a negotiation between two parties of 100
conditions (no offer is ever accepted: every weight is 0) lasts a few
seconds, long enough to interrupt. A raw Zenoh session, connected to both
agents, watches the session's messages to interrupt it at a known turn, and
plays the intruder.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from typing import Any

import pytest
import zenoh
from agent_support import (
    GRID_DOMAIN_ARGS,
    agent_pair,
    install_party,
    peer_record,
    synthetic_party,
    wait_for,
)

from robethichor.transport import peek_turn, zenoh_config

pytestmark = [pytest.mark.network, pytest.mark.slow]  # agent processes, Zenoh, seconds

CONDITIONS = 100
TIMEOUT = 20.0
ARGS = ("--experiments", "--timeout", str(TIMEOUT), *GRID_DOMAIN_ARGS)
TURN_DELAY = 0.02  # seconds per message received (slow_agent.py)


class Watcher:
    """A raw Zenoh peer that sees every session message between the two agents."""

    def __init__(self, endpoints: list[str]) -> None:
        self.session = zenoh.open(zenoh_config(connect=endpoints))
        self.seen: list[tuple[str, dict[str, Any]]] = []
        self.frames: list[tuple[str, bytes]] = []
        self._lock = threading.Lock()
        self._sub = self.session.declare_subscriber("robethichor/neg/*/*", self._on)

    def _on(self, sample: Any) -> None:
        data = bytes(sample.payload.to_bytes())
        # Signed (S + 64-byte signature) or MAC'd (M + 32-byte tag) frame: the body is
        # readable, only not forgeable. A binary turn (P + tag) shows its kind and turn.
        turn = peek_turn(data)
        if turn is not None:
            body: Any = {"k": turn[0].value, "n": turn[1]}
        else:
            skip = {b"S": 65, b"M": 33}.get(data[:1], 0)
            try:
                body = json.loads(data[skip:])
            except ValueError:
                return
        with self._lock:
            self.seen.append((str(sample.key_expr), body))
            self.frames.append((str(sample.key_expr), data))

    def max_turn(self) -> int:
        with self._lock:
            return max((b.get("n", 0) for _, b in self.seen if isinstance(b, dict)), default=0)

    def session_id(self) -> str | None:
        with self._lock:
            for key, _ in self.seen:
                return key.split("/")[2]
        return None

    def last_to(self, agent: str) -> tuple[str, dict[str, Any]] | None:
        with self._lock:
            for key, body in reversed(self.seen):
                if key.endswith("/" + agent) and body.get("n", 0) > 0:
                    return key, body
        return None

    def last_frame_to(self, agent: str) -> bytes:
        with self._lock:
            for key, data in reversed(self.frames):
                if key.endswith("/" + agent) and data[:1] in (b"M", b"P"):
                    return data
        raise AssertionError(f"no MAC'd frame to {agent} seen")

    def close(self) -> None:
        self._sub.undeclare()
        self.session.close()


@pytest.fixture()
def slow_pair():
    with agent_pair(("robot-a", "robot-b"), args=ARGS, turn_delay=TURN_DELAY) as (a, b):
        watcher = Watcher([a.endpoint, b.endpoint])
        try:
            yield a, b, watcher
        finally:
            watcher.close()


def _install(a, b) -> None:
    install_party(a, synthetic_party("alpha", CONDITIONS))
    install_party(b, synthetic_party("beta", CONDITIONS, first=CONDITIONS + 1))


def _negotiate_in_background(agent, **body) -> tuple[threading.Thread, dict]:
    box: dict[str, Any] = {}

    def run() -> None:
        started = time.monotonic()
        response = agent.http().post("/negotiations", json=body, timeout=TIMEOUT + 15)
        box["elapsed"] = time.monotonic() - started
        box["status"] = response.status_code
        box["record"] = response.json()
        box["ended"] = time.monotonic()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread, box


def test_peer_killed_mid_negotiation_leaves_the_survivor_with_the_fallback(slow_pair):
    a, b, watcher = slow_pair
    # Nothing installed yet: the agent cannot negotiate and says why.
    not_ready = a.http().post("/negotiations", json={"peer": "robot-b"})
    assert not_ready.status_code == 409 and "profile" in not_ready.json()["error"]
    # A ready, B not: B refuses, says why, and both record the refusal; A waits.
    install_party(a, synthetic_party("alpha", CONDITIONS))
    refused = a.expect(a.http().post("/negotiations", json={"peer": "robot-b", "timeout": 1}))
    assert refused["outcome"] is None and refused["decision"] == "wait"
    assert refused["reason"] == "refused" and "not ready" in refused["refusal"]
    assert refused["first_come"] is None
    theirs = peer_record(b, refused["id"])
    assert theirs["reason"] == "refused" and theirs["refusal"] == refused["refusal"]
    assert theirs["decision"] == "wait" and theirs["tasks"] == refused["tasks"]
    assert b.expect(b.http().get("/health"))["dropped"]["refused"] >= 1
    _install(a, b)
    thread, box = _negotiate_in_background(a, peer="robot-b", timeout=TIMEOUT)
    wait_for(lambda: watcher.max_turn() >= 10, timeout=TIMEOUT, what="turn 10")
    os.kill(b.pid, signal.SIGKILL)
    thread.join(TIMEOUT + 20)
    assert not thread.is_alive() and box["status"] == 200
    record = box["record"]
    assert record["outcome"] is None and record["reason"] in {"peer-lost", "timeout"}
    assert 10 <= record["rounds"] < 2 * CONDITIONS
    assert record["fallback"] is True
    # A asked first, so both sides' handshake data say A came first: A proceeds.
    assert record["first_come"] == "robot-a" and record["decision"] == "proceed"
    # The reason, not a clock, tells the lease from the negotiation's deadline: "peer-lost"
    # or the turn "timeout", never "deadline". How fast the lease notices is a figure of
    # benchmarks/bench_session_timing.py, not an assertion.


def test_frozen_peer_leaves_the_survivor_with_the_fallback_and_never_both_proceed(slow_pair):
    a, b, watcher = slow_pair
    _install(a, b)
    # B asks, and reached the elevator half a second before: FCFS favours B, which
    # then freezes mid-negotiation. A, the survivor, must wait.
    earlier = time.time() - 0.5
    thread, box = _negotiate_in_background(b, peer="robot-a", timeout=TIMEOUT, arrival=earlier)
    wait_for(lambda: watcher.max_turn() >= 10, timeout=TIMEOUT, what="turn 10")
    os.kill(b.pid, signal.SIGSTOP)
    try:
        sid = watcher.session_id()
        assert sid is not None
        theirs = peer_record(a, sid, timeout=TIMEOUT)
        assert theirs["outcome"] is None and theirs["fallback"] is True
        assert theirs["reason"] in {"peer-lost", "timeout"}
        assert theirs["first_come"] == "robot-b" and theirs["decision"] == "wait"
    finally:
        os.kill(b.pid, signal.SIGCONT)
    # Thawed, B ends its side too, from the same handshake data: only B proceeds.
    thread.join(TIMEOUT + 20)
    assert not thread.is_alive() and box["status"] == 200
    mine = box["record"]
    assert mine["id"] == theirs["id"] and mine["outcome"] is None and mine["fallback"] is True
    assert mine["first_come"] == "robot-b" and mine["decision"] == "proceed"
    assert [mine["decision"], theirs["decision"]].count("proceed") == 1


def test_intruder_and_replayed_messages_are_dropped_without_changing_the_outcome(slow_pair):
    a, b, watcher = slow_pair
    _install(a, b)
    thread, box = _negotiate_in_background(a, peer="robot-b", timeout=TIMEOUT)
    wait_for(lambda: watcher.max_turn() >= 6, timeout=TIMEOUT, what="turn 6")
    sid = watcher.session_id()
    assert sid is not None
    key = f"robethichor/neg/{sid}/robot-a"
    replay = watcher.last_to("robot-a")
    assert replay is not None
    genuine = watcher.last_frame_to("robot-a")
    intruder = {"v": 1, "s": sid, "f": "mallory", "t": "robot-a", "n": replay[1]["n"] + 1,
                "k": "accept", "p": {"z": 0}}
    # Published as the agents publish (congestion control BLOCK): Zenoh itself never
    # drops one of these, so every drop counted below is the agent's.
    block = zenoh.CongestionControl.BLOCK
    for _ in range(3):
        for data in (
            json.dumps(intruder).encode(),                  # a third agent, no MAC
            genuine,                                        # a replayed genuine turn
            b"{ not json",                                  # garbage
            json.dumps({**replay[1], "k": "bribe"}).encode(),
        ):
            watcher.session.put(key, data, congestion_control=block)
    thread.join(TIMEOUT + 20)
    assert not thread.is_alive() and box["status"] == 200
    record = box["record"]
    # The intruder's ACCEPT did not make A a winner: the negotiation ran to its end.
    assert record["outcome"] == "no-agreement"
    assert record["rounds"] in {2 * CONDITIONS + 1, 2 * CONDITIONS + 2}
    dropped = record["dropped"]
    assert dropped.get("unauthenticated", 0) >= 9
    assert dropped.get("duplicate", 0) + dropped.get("out-of-turn", 0) >= 3
    theirs = peer_record(b, record["id"])
    assert theirs["outcome"] == "no-agreement" and theirs["rounds"] == record["rounds"]
    assert [record["decision"], theirs["decision"]].count("proceed") == 1
    health = a.expect(a.http().get("/health"))
    assert health["dropped"]["unauthenticated"] >= 9 and a.alive()
