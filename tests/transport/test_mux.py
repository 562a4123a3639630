"""The pure session multiplexer: crossed HELLOs, deferral, replays, floods, one record each.

Two agents' multiplexers exchange frames through a hand-driven queue (no
network, no clock): each test orders the deliveries itself, so the race it
names happens every time.
"""

from __future__ import annotations

import itertools
import random
from collections.abc import Iterable

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from robethichor._model import GradedSet, StatusCondition
from robethichor.negotiation import Party
from robethichor.transport import (
    Answer,
    Channel,
    Decision,
    Identity,
    Limits,
    Multiplexer,
    Out,
    Request,
    Send,
    SessionAuth,
    SessionConfig,
    TrustStore,
)
from robethichor.transport._channel import SecureChannel

P = "https://w3id.org/robethichor/paper#"
KEYS = {name: Ed25519PrivateKey.generate() for name in ("alice", "bob")}
TRUST = TrustStore({name: [key.public_key()] for name, key in KEYS.items()})
CONFIG = SessionConfig(turn_timeout=2.0, overall_timeout=10.0, retransmit=0.5)
TASKS = (P + "t1",)


def _party(name: str) -> Party:
    weights = {P + "x": 1, P + "y": 1}
    return Party(name, GradedSet(weights), (StatusCondition(P + ("x" if name < "b" else "y"),
                                                            1),))


def _mux(name: str, *, limits: Limits | None = None, seed: int = 0) -> Multiplexer:
    rng = random.Random(f"{name}-{seed}")
    ids = itertools.count()
    mux = Multiplexer(name=name, auth=SessionAuth(Identity(name, KEYS[name]), TRUST),
                      config=CONFIG, limits=limits, random=rng.randbytes,
                      new_id=lambda: f"{name}-{seed}-{next(ids)}", wall_offset=1000.0)
    arrival = {"alice": 1.0, "bob": 2.0}[name]
    mux.serve(lambda peer, tasks: Answer(_party(name), None, arrival))
    return mux


def _request(me: str, peer: str, token: str) -> Request:
    return Request(peer, _party(me), None, {"alice": 1.0, "bob": 2.0}[me], TASKS, CONFIG, token)


class Net:
    """Frames in flight between two multiplexers, delivered when the test says so."""

    def __init__(self, *muxes: Multiplexer) -> None:
        self.muxes = {m.name: m for m in muxes}
        self.queue: list[Send] = []
        self.ended: dict[str, list] = {m.name: [] for m in muxes}
        self.now = 0.0

    def take(self, name: str, out: Out) -> None:
        self.queue += out.sends
        self.ended[name] += out.ended

    def deliver(self, send: Send) -> None:
        self.now += 0.001
        self.queue.remove(send)
        self.take(send.peer, self.muxes[send.peer].receive(send.channel, send.sid, send.data,
                                                            self.now))

    def run(self) -> None:
        while self.queue:
            self.deliver(self.queue[0])

    def decisions(self, name: str) -> list[Decision]:
        return [e.result.decision for e in self.ended[name]]


def _both_start(net: Net) -> None:
    net.take("alice", net.muxes["alice"].negotiate(_request("alice", "bob", "a"), 0.0))
    net.take("bob", net.muxes["bob"].negotiate(_request("bob", "alice", "b"), 0.0))


def _one_negotiation_each(net: Net) -> None:
    for name in ("alice", "bob"):
        assert len(net.ended[name]) == 1, net.ended
    (a,), (b,) = net.ended["alice"], net.ended["bob"]
    assert a.result.session_id == b.result.session_id
    assert sorted([a.result.decision, b.result.decision]) == [Decision.PROCEED, Decision.WAIT]
    assert a.tokens == ("a",) and b.tokens == ("b",)  # each caller got the result


def test_crossed_hellos_keep_the_smaller_names_session_in_every_order() -> None:
    orders: Iterable[str] = ("alice-first", "bob-first", "both-answered")
    for order in orders:
        net = Net(_mux("alice"), _mux("bob"))
        _both_start(net)
        hello_a, hello_b = net.queue
        if order == "alice-first":
            net.deliver(hello_a)
            net.deliver(hello_b)
        elif order == "bob-first":
            net.deliver(hello_b)
            net.deliver(hello_a)
        else:
            net = Net(_mux("alice"), _mux("bob"))
            # Bob asks first and alice answers; then alice asks too, before bob's
            # answer... and bob, his own HELLO unanswered, answers hers: each
            # side answered the other's HELLO.
            net.take("bob", net.muxes["bob"].negotiate(_request("bob", "alice", "b"), 0.0))
            net.deliver(net.queue[0])
            (bob_answer,) = net.queue
            net.queue.clear()
            net.take("alice", net.muxes["alice"].negotiate(_request("alice", "bob", "a"), 0.0))
            net.deliver(net.queue[0])
            assert len(net.muxes["alice"].running()) == len(net.muxes["bob"].running()) == 2
            net.queue.append(bob_answer)
            for send in reversed(list(net.queue)):
                net.deliver(send)
        net.run()
        _one_negotiation_each(net)
        assert net.ended["alice"][0].result.session_id.startswith("alice-"), order


def test_the_1_percent_bug_a_late_hello_after_a_crossing_opens_no_second_session() -> None:
    # Bob's HELLO reaches alice only after her own session was answered: it must not
    # be deferred and answered later (that session would decide alone).
    net = Net(_mux("alice"), _mux("bob"))
    _both_start(net)
    hello_a, hello_b = net.queue
    net.deliver(hello_a)  # bob answers alice (and drops his own)
    answer = next(s for s in net.queue if s.peer == "alice" and s.channel is Channel.SESSION)
    net.deliver(answer)  # alice's session is established
    net.deliver(hello_b)  # bob's old HELLO: superseded
    net.run()
    _one_negotiation_each(net)
    assert net.muxes["alice"].dropped["superseded"] >= 1
    assert not net.muxes["alice"].running()


def test_a_hello_that_names_the_running_session_as_previous_waits_for_its_end() -> None:
    net = Net(_mux("alice"), _mux("bob"))
    net.take("alice", net.muxes["alice"].negotiate(_request("alice", "bob", "a1"), 0.0))
    net.run()
    first = net.ended["alice"][0].result.session_id
    # Alice asks again at once; bob still lingers on the first session: the new HELLO,
    # naming the first as previous, is answered as soon as bob is free.
    net.take("alice", net.muxes["alice"].negotiate(_request("alice", "bob", "a2"), net.now))
    net.run()
    assert [e.tokens for e in net.ended["alice"]] == [("a1",), ("a2",)]
    assert net.ended["alice"][1].result.session_id != first
    assert len(net.ended["bob"]) == 2 and net.muxes["bob"].dropped["busy"] == 0


def test_a_replayed_hello_after_a_restart_neither_completes_nor_blocks_a_genuine_one() -> None:
    net = Net(_mux("alice"), _mux("bob"))
    net.take("alice", net.muxes["alice"].negotiate(_request("alice", "bob", "a1"), 0.0))
    captured = [s for s in net.queue if s.channel is Channel.HELLO]
    net.run()
    # Bob restarts (a new multiplexer: no memory of ids), the attacker replays the HELLO.
    bob = _mux("bob", seed=1)
    net2 = Net(net.muxes["alice"], bob)
    net2.now = net.now
    net2.take("bob", bob.receive(Channel.HELLO, "", captured[0].data, net2.now))
    assert len(bob.running()) == 1  # answered ... but it can never be confirmed
    net2.take("alice", net.muxes["alice"].negotiate(_request("alice", "bob", "a2"), net2.now))
    net2.run()
    # Alice dropped the answer to a session she had closed; the genuine one completed.
    assert [e.tokens for e in net2.ended["alice"]] == [("a2",)]
    assert [e.result.decision for e in net2.ended["bob"]] == [Decision.WAIT]
    bob.tick(net2.now + 30)
    assert bob.dropped["superseded"] + bob.dropped["unconfirmed"] == 1
    assert len(net2.ended["bob"]) == 1  # the replay never reached bob's controller


def test_floods_cost_no_signature_checks_for_unknown_names_and_are_rate_limited() -> None:
    limits = Limits(verify_rate=10.0, verify_burst=10.0)
    bob = _mux("bob", limits=limits)
    alice = _mux("alice")
    net = Net(alice, bob)
    net.take("alice", alice.negotiate(_request("alice", "bob", "a"), 0.0))
    (hello,) = net.queue
    body = hello.data[65:]
    for i in range(1000):
        ghost = body.replace(b'"f":"alice"', f'"f":"ghost{i}"'.encode())
        bob.receive(Channel.HELLO, "", b"S" + bytes(64) + ghost, 0.0)
    for i in range(50):  # in alice's name, bad signatures, distinct ids
        forged = body.replace(hello.sid.encode(), f"forged{i}".encode())
        bob.receive(Channel.HELLO, "", b"S" + bytes(64) + forged, 0.0)
    assert bob.dropped["untrusted"] == 1000
    assert bob.dropped["unauthenticated"] == 10 and bob.dropped["rate-limited"] == 40
    assert not bob.running()
    # A second later the bucket has refilled: alice's genuine HELLO (re-sent) gets in.
    net.now = 1.0
    net.run()
    assert net.decisions("alice") and net.decisions("bob")


def test_a_request_for_a_rounds_pair_gives_both_ends_the_losers_concession() -> None:
    """``Request.round`` reaches the session: the HELLO names it, the ACCEPT is signed."""
    from robethichor.negotiation import Accept
    from robethichor.transport import open_frame, seal

    net = Net(_mux("alice"), _mux("bob"))
    bob = Party("bob", GradedSet({P + "x": 5, P + "y": 1}), (StatusCondition(P + "y", 1),))
    # alice's x outweighs bob's y
    net.muxes["bob"].serve(lambda peer, tasks: Answer(bob, None, 2.0))
    request = Request("bob", _party("alice"), None, 1.0, TASKS, CONFIG, "a",
                      round=("lift", "2.1.00c0ffee"))
    net.take("alice", net.muxes["alice"].negotiate(request, 0.0))
    net.run()
    (a,), (b,) = net.ended["alice"], net.ended["bob"]
    assert a.result.round == b.result.round == ("lift", "2.1.00c0ffee")
    assert (a.result.decision, b.result.decision) == (Decision.PROCEED, Decision.WAIT)
    winner = a.result
    starter = winner.me if winner.starter_is_me else winner.peer
    accept = Accept("lift", "2.1.00c0ffee", winner.me, winner.peer, winner.rounds, starter)
    assert open_frame(seal(accept, winner.concession), TRUST) == accept


def test_touched_deadline_covers_every_session_whose_deadline_moved() -> None:
    """A driver keeps the earliest deadline it knows and, after each event, lowers it by
    ``touched_deadline`` only: that must cover every session the event moved or made
    (crossed HELLOs make and drop sessions on both sides), or its timer would be late."""
    net = Net(_mux("alice"), _mux("bob"))
    for mux in net.muxes.values():
        mux.touched_deadline()  # the driver starts asking: from now on events are tracked
    _both_start(net)
    for mux in net.muxes.values():
        mux.touched_deadline()
    events = 0
    while net.queue:
        send = net.queue[0]
        mux = net.muxes[send.peer]
        before = {s.session_id: s.next_deadline() for s in mux.running()}
        net.deliver(send)
        events += 1
        moved = [d for s in mux.running()
                 if (d := s.next_deadline()) is not None and before.get(s.session_id) != d]
        touched = mux.touched_deadline()
        if moved:
            assert touched is not None and touched <= min(moved), (events, touched, moved)
    assert events >= 5 and net.decisions("alice") and net.decisions("bob")


SLOW = Limits(verify_rate=1.0, verify_burst=5.0)  # a token a second: tests move time on


def _flood_in_alices_name(net: Net, body: bytes, sid: str) -> None:
    """Forged HELLOs in alice's name until bob's budget is spent, then a genuine S frame."""
    bob = net.muxes["bob"]
    for i in range(10):
        forged = body.replace(sid.encode(), f"forged{i}".encode())
        bob.receive(Channel.HELLO, "", b"S" + bytes(64) + forged, net.now)
    probe = body.replace(sid.encode(), b"probe")  # alice's own, signed: still refused
    before = bob.dropped["rate-limited"]
    bob.receive(Channel.HELLO, "", b"S" + KEYS["alice"].sign(probe) + probe, net.now)
    assert bob.dropped["rate-limited"] == before + 1 and not bob.running()


def test_after_one_session_a_peers_ticket_gets_its_hello_past_a_spent_budget() -> None:
    alice, bob = _mux("alice"), _mux("bob", limits=SLOW)
    net = Net(alice, bob)
    net.take("alice", alice.negotiate(_request("alice", "bob", "a"), net.now))
    (first,) = net.queue
    assert first.data[:1] == b"S"  # a first contact: no ticket yet
    net.run()
    assert len(net.ended["alice"]) == len(net.ended["bob"]) == 1
    _flood_in_alices_name(net, first.data[65:], first.sid)
    # Alice's next HELLO carries the ticket of their session and gets in at once.
    limited = bob.dropped["rate-limited"]
    net.take("alice", alice.negotiate(_request("alice", "bob", "a2"), net.now))
    (hello,) = net.queue
    assert hello.channel is Channel.HELLO and hello.data[:1] == b"T"
    net.run()
    assert bob.dropped["rate-limited"] == limited
    assert len(net.ended["alice"]) == len(net.ended["bob"]) == 2
    assert net.ended["bob"][1].result.authenticated
    assert sorted(net.decisions("bob")[1:] + net.decisions("alice")[1:]) == [
        Decision.PROCEED, Decision.WAIT]


def test_a_restarted_robot_knows_no_ticket_and_the_budget_decides_again() -> None:
    alice, bob = _mux("alice"), _mux("bob", limits=SLOW)
    net = Net(alice, bob)
    net.take("alice", alice.negotiate(_request("alice", "bob", "a"), net.now))
    net.run()
    bob = _mux("bob", limits=SLOW, seed=1)  # bob restarts: a fresh multiplexer
    net.muxes["bob"], net.ended["bob"] = bob, []
    net.take("alice", alice.negotiate(_request("alice", "bob", "a2"), net.now))
    (hello,) = net.queue
    assert hello.data[:1] == b"T"  # alice still holds the ticket of their last session
    _flood_in_alices_name(net, hello.data[97:], hello.sid)
    limited = bob.dropped["rate-limited"]
    net.run()  # bob knows no ticket: the tag holds nothing, the spent budget refuses
    assert bob.dropped["rate-limited"] == limited + 1 and not net.ended["bob"]
    net.now += 1.0  # a token more: the HELLO, re-sent, passes on its signature
    net.take("alice", alice.tick(net.now))
    net.run()
    assert len(net.ended["bob"]) == 1 and net.ended["bob"][0].result.authenticated


def test_a_peer_whose_hello_does_not_take_tickets_is_never_sent_one(monkeypatch) -> None:
    """A robot of an earlier release drops ``T`` frames: its peer keeps to ``S`` frames."""
    signed = SecureChannel.signed

    def as_an_earlier_release(channel, kind, payload):  # bob signs HELLOs without "tk"
        if channel._me == "bob":
            payload = {k: v for k, v in payload.items() if k != "tk"}
        return signed(channel, kind, payload)

    monkeypatch.setattr(SecureChannel, "signed", as_an_earlier_release)
    alice, bob = _mux("alice"), _mux("bob")
    net = Net(alice, bob)
    net.take("alice", alice.negotiate(_request("alice", "bob", "a"), net.now))
    (first,) = net.queue
    assert b'"tk":1' in first.data  # alice says she takes tickets ...
    net.run()
    assert len(net.ended["alice"]) == 1 and net.ended["alice"][0].result.authenticated
    net.take("alice", alice.negotiate(_request("alice", "bob", "a2"), net.now))
    (hello,) = net.queue
    assert hello.data[:1] == b"S"  # ... bob did not: her next HELLO carries none
    net.run()
    assert len(net.ended["bob"]) == 2
