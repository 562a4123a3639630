"""A keyless attacker on the Zenoh network against two real, authenticated agent processes.

The attacker is a third, raw Zenoh peer connected to both agents. It holds no
robot key. It captures everything on ``**`` during a genuine negotiation, then,
while further genuine negotiations run, it:

* replays every captured frame on its original key;
* sends every captured frame again with one byte flipped;
* forges ACCEPTs, OFFERs and QUITs in either robot's name on the live
  session's keys (bare, with a made-up MAC, signed with its own key), and
  HELLOs in either robot's name claiming to have arrived at 1e18 or -1e18
  (the attack that used to make both robots proceed by first come first served);
* floods 20,000 HELLOs (made-up names, and the robots' own names with forged
  signatures, half of those as ticket frames with made-up tags) at both agents.

In every negotiation exactly one robot proceeds, both records equal the
in-memory ``negotiate()`` for the starter the handshake drew, every genuine
record stays retrievable, no phantom record appears, and the drops are
counted by reason in ``GET /health``.
"""

from __future__ import annotations

import json
import random
import threading
import time
from collections.abc import Callable
from typing import Any

import pytest
import zenoh
from agent_support import READY_S, agent_pair, install_party, peer_record, wait_for
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from paper_personas import PAPER, persona

from robethichor.agent import AgentProcess
from robethichor.agent._pair import wait_peers
from robethichor.negotiation import negotiate
from robethichor.transport import zenoh_config

pytestmark = [pytest.mark.network, pytest.mark.slow]

FLOOD = 20_000
BLOCK = zenoh.CongestionControl.BLOCK
MALLORY = Ed25519PrivateKey.generate()  # the attacker's own key: trusted by nobody


class Attacker:
    """A raw Zenoh peer without keys that records the traffic and injects frames."""

    def __init__(self, endpoints: list[str]) -> None:
        self.z = zenoh.open(zenoh_config(connect=endpoints))
        self.captured: list[tuple[str, bytes]] = []
        self.sessions: set[str] = set()
        self.heard: dict[str, int] = {}  # samples per key, recording or not
        self._lock = threading.Lock()
        self._sub = self.z.declare_subscriber("**", self._on)
        self.recording = True

    def _on(self, sample: Any) -> None:
        key = str(sample.key_expr)
        data = bytes(sample.payload.to_bytes())
        with self._lock:
            self.heard[key] = self.heard.get(key, 0) + 1
            if key.startswith("robethichor/neg/"):
                self.sessions.add(key.split("/")[2])
            if self.recording:
                self.captured.append((key, data))

    def put(self, key: str, data: bytes) -> None:
        self.z.put(key, data, congestion_control=BLOCK)

    def wait_reachable(self, agent: str, timeout: float = 30.0) -> None:
        """Until the attacker sees ``agent``'s liveliness token, and so its subscribers.

        An agent declares its subscribers before its token, and declarations travel
        in order: once the token is here, a put reaches the agent. Without this wait a
        restarted agent's routes may not have reached the attacker yet, and Zenoh
        drops a put that matches no known subscriber, so a replay would never arrive.
        """
        def seen() -> bool:
            replies = self.z.liveliness().get(f"robethichor/alive/{agent}", timeout=1.0)
            return any(reply.ok is not None for reply in replies)
        wait_for(seen, timeout=timeout, what=f"the attacker to see {agent}'s token")

    def wait_captured(self, turns: int) -> None:
        """Until at least ``turns`` session frames are recorded.

        They reach the attacker on Zenoh's own threads, independently of the HTTP
        answer that said the negotiation ended, so the test waits for them.
        """
        def enough() -> bool:
            with self._lock:
                return sum(k.startswith("robethichor/neg/") for k, _ in self.captured) >= turns
        wait_for(enough, timeout=30, what=f"the attacker to record {turns} session frames")

    def close(self) -> None:
        self._sub.undeclare()
        self.z.close()


@pytest.fixture()
def attacked():
    with agent_pair(("robot-a", "robot-b"), args=("--experiments", "--timeout", "10")) as (a, b):
        attacker = Attacker([a.endpoint, b.endpoint])
        try:
            yield a, b, attacker
        finally:
            attacker.close()


def _check_genuine(a, b, record: dict, mine, theirs) -> None:
    """Both records of one negotiation: the in-memory outcome, exactly one proceeds."""
    other = peer_record(b, record["id"])  # B records when its own session ends
    reference = negotiate(mine, theirs, starter=1 if record["starter"] == a.name else 2)
    outcomes = {1: ("winner", "loser"), 2: ("loser", "winner"),
                None: ("no-agreement", "no-agreement")}[reference.winner]
    assert (record["outcome"], other["outcome"]) == outcomes
    assert record["rounds"] == other["rounds"] == reference.rounds
    assert record["authenticated"] and other["authenticated"]
    assert [record["decision"], other["decision"]].count("proceed") == 1


def _forgeries(sid: str, rng: random.Random) -> list[tuple[str, bytes]]:
    """Frames in either robot's name for session ``sid`` and for their HELLO inboxes."""
    out = []
    for sender, receiver in (("robot-a", "robot-b"), ("robot-b", "robot-a")):
        key = f"robethichor/neg/{sid}/{receiver}"
        for seq in range(1, 12):
            for kind, payload in (("accept", {"z": 0}), ("quit", {"z": 0}),
                                  ("offer", {"d": [PAPER + "injured"], "z": 1})):
                body = json.dumps({"v": 1, "s": sid, "f": sender, "t": receiver, "n": seq,
                                   "k": kind, "p": payload}).encode()
                out += [(key, body), (key, b"M" + rng.randbytes(32) + body),
                        (key, b"S" + MALLORY.sign(body) + body)]
        for arrival in (1e18, -1e18):
            hello = json.dumps({"v": 1, "s": f"forged-{sender}-{arrival:.0e}", "f": sender,
                                "t": receiver, "n": 0, "k": "hello",
                                "p": {"a": arrival, "c": "00" * 32, "T": [], "q": "",
                                      "w": time.time(), "e": "11" * 32}}).encode()
            out.append((f"robethichor/agents/{receiver}/hello",
                        b"S" + MALLORY.sign(hello) + hello))
    return out


def _flood(attacker: Attacker, rng: random.Random, enough: Callable[[], bool],
           limit: float = 120.0) -> None:
    """At least ``FLOOD`` HELLOs, and on until ``enough()`` holds (bounded by ``limit``).

    Keeping on until ``enough()`` makes the flood overlap genuine negotiations however
    slow the machine is: a flood of fixed length can end before a loaded machine
    completes two of them, and then says nothing about negotiating under a flood.
    """
    deadline = time.monotonic() + limit
    i = 0
    while i < FLOOD or not enough():
        assert time.monotonic() < deadline, "no genuine negotiation completed under the flood"
        receiver = ("robot-a", "robot-b")[i % 2]
        sender = ("robot-b", "robot-a")[i % 2] if i % 5 == 0 else f"ghost-{i}"
        hello = json.dumps({"v": 1, "s": f"flood{i}", "f": sender, "t": receiver, "n": 0,
                            "k": "hello", "p": {"a": -1e18, "c": "22" * 32, "T": [], "q": "",
                                                "w": time.time(), "e": "33" * 32}}).encode()
        # Every other forgery in a robot's name is a ticket frame with a made-up tag.
        proof = (b"T" + rng.randbytes(96)) if i % 10 == 0 else (b"S" + rng.randbytes(64))
        attacker.put(f"robethichor/agents/{receiver}/hello", proof + hello)
        i += 1


def test_a_keyless_attacker_never_makes_both_robots_proceed(attacked):
    a, b, attacker = attacked
    rng = random.Random(7)
    mine, theirs = persona("A", "hospital"), persona("B", "hospital")
    install_party(a, mine)
    install_party(b, theirs)

    # 1. A genuine negotiation, captured.
    first = a.expect(a.http().post("/negotiations", json={"peer": "robot-b"}))
    _check_genuine(a, b, first, mine, theirs)
    attacker.wait_captured(first["rounds"])
    attacker.recording = False
    captured = list(attacker.captured)
    assert any(k.startswith("robethichor/agents/") for k, _ in captured)
    assert sum(k.startswith("robethichor/neg/") for k, _ in captured) >= first["rounds"]

    # 2. Genuine negotiations while the attacker replays, mutates, forges and floods.
    records = [first]
    stop = threading.Event()
    errors: list[BaseException] = []

    during: list[float] = []

    def negotiate_meanwhile() -> None:
        try:
            while not stop.is_set() and len(records) < 80:
                records.append(a.expect(a.http().post("/negotiations",
                                                      json={"peer": "robot-b"})))
                during.append(time.monotonic())
        except BaseException as error:  # reported by the main thread
            errors.append(error)

    worker = threading.Thread(target=negotiate_meanwhile, daemon=True)
    worker.start()
    try:
        for key, data in captured:  # replayed as captured ...
            attacker.put(key, data)
        for key, data in captured:  # ... and with one bit flipped
            i = rng.randrange(len(data))
            attacker.put(key, data[:i] + bytes([data[i] ^ 0x10]) + data[i + 1:])
        for sid in sorted(attacker.sessions):  # forged in either robot's name
            for key, data in _forgeries(sid, rng):
                attacker.put(key, data)
        began = time.monotonic()
        # Until two genuine negotiations completed under it, or the worker failed
        # (then its error, not the flood's bound, is what the test reports).
        _flood(attacker, rng, lambda: bool(errors) or sum(t > began for t in during) >= 2)
        flood_ended = time.monotonic()
        for sid in sorted(attacker.sessions):  # the sessions that started meanwhile too
            for key, data in _forgeries(sid, rng):
                attacker.put(key, data)
        # One more genuine negotiation ends after the last forgery went out (or the
        # worker has its 80), so the forgeries met live sessions.
        done = len(records)
        wait_for(lambda: len(records) > done or not worker.is_alive(), timeout=60,
                 what="a genuine negotiation after the forgeries")
    finally:
        stop.set()
        worker.join(60)
    assert not errors, errors
    # Genuine negotiations completed while the flood was on.
    assert sum(began < t <= flood_ended for t in during) >= 2, (during, began, flood_ended)

    # One more after the attack: the agents still negotiate normally.
    records.append(a.expect(a.http().post("/negotiations", json={"peer": "robot-b"})))
    for record in records:
        _check_genuine(a, b, record, mine, theirs)

    # Every genuine record is still there, on both sides, and nothing else was recorded.
    for agent in (a, b):
        listed = agent.expect(agent.http().get("/negotiations"))["negotiations"]
        assert {r["id"] for r in listed} == {r["id"] for r in records}
        assert all(r["authenticated"] for r in listed)
    assert b.expect(b.http().get("/health"))["negotiations"]["answered"] == len(records)

    # The drops, by reason, in the authenticated view of /health.
    for agent in (a, b):
        dropped = agent.expect(agent.http().get("/health"))["dropped"]
        assert dropped["untrusted"] > FLOOD // 4  # made-up names, at no cryptographic cost
        assert dropped["unauthenticated"] + dropped["rate-limited"] > FLOOD // 20
        assert dropped["unauthenticated"] > 0
        assert dropped["replay"] + dropped["late"] + dropped["duplicate"] > 0
        assert agent.alive()


def test_a_handshake_replayed_after_a_restart_never_completes(attacked):
    a, b, attacker = attacked
    mine, theirs = persona("A", "airport"), persona("B", "airport")
    install_party(a, mine)
    install_party(b, theirs)
    first = a.expect(a.http().post("/negotiations", json={"peer": "robot-b"}))
    _check_genuine(a, b, first, mine, theirs)
    attacker.wait_captured(first["rounds"])
    attacker.recording = False
    to_b = [(k, d) for k, d in attacker.captured if k.endswith("/robot-b")
            or k == "robethichor/agents/robot-b/hello"]
    assert any(k.endswith("/hello") for k, _ in to_b)
    # Robot B restarts as itself (same key, same trust folder): it remembers no session,
    # only its records (restored from its records file, docs/audit.md).
    recorded = b.expect(b.http().get("/negotiations"))["negotiations"]
    b.stop()
    again = AgentProcess("robot-b", connect=[a.endpoint],
                         args=["--log-level", "warning", "--experiments", "--timeout", "10"],
                         identity=b.identity, trust=b.trust, ready_timeout=READY_S)
    try:
        wait_peers(a, again, timeout=READY_S)
        install_party(again, theirs)
        attacker.wait_reachable("robot-b")  # else the replays may have no route yet
        hellos = [(k, d) for k, d in to_b if k.endswith("/hello")]
        rest = [(k, d) for k, d in to_b if not k.endswith("/hello")]
        sid = rest[0][0].split("/")[2]
        answer_key = f"robethichor/neg/{sid}/robot-a"
        answered = attacker.heard.get(answer_key, 0)
        # The old HELLO first, until robot B answers it: Zenoh hands each subscriber's
        # samples to its own thread, so a REVEAL sent right behind its HELLO can be
        # handled first (and dropped as unknown-session). A genuine initiator never
        # sends its REVEAL before the answer, so only a replay burst meets that race.
        for key, data in hellos:
            attacker.put(key, data)
        wait_for(lambda: attacker.heard.get(answer_key, 0) > answered, timeout=30,
                 what="robot B to answer the replayed HELLO")
        for _ in range(3):
            for key, data in to_b:  # the old HELLO again, its REVEAL and turns, as captured
                attacker.put(key, data)
        seen: dict = {}

        def settled():
            dropped = again.expect(again.http().get("/health"))["dropped"]
            seen.update(dropped)
            return dropped["unconfirmed"] >= 1 and dropped["unauthenticated"] >= 1
        # The replayed HELLO is answered, but its REVEAL (MAC'd with the old key) fails:
        # the session never completes, never proceeds, and is never recorded.
        try:
            wait_for(settled, timeout=30, what="the replayed handshake to expire")
        except AssertionError as error:
            raise AssertionError(f"{error}; robot B's drops: {seen}") from None
        health = again.expect(again.http().get("/health"))
        assert health["dropped"]["unauthenticated"] >= 1
        # Nothing new recorded, and the genuine record of that session id unchanged.
        assert again.expect(again.http().get("/negotiations"))["negotiations"] == recorded
        # The genuine robots still negotiate.
        after = a.expect(a.http().post("/negotiations", json={"peer": "robot-b"}))
        _check_genuine(a, again, after, mine, theirs)
    finally:
        again.stop()
