"""The session layer over real Zenoh sessions on 127.0.0.1 (explicit ports, no scouting).

Two authenticated agents in one process: a full negotiation equals the
in-memory one; bad messages on the wire are dropped and counted without
changing the outcome; a peer that closes its Zenoh session mid-negotiation
leaves the survivor with the first-come-first-served decision well within its
timeout; a claimed arrival earlier than the other robot first saw it does not
win the fallback.
"""

from __future__ import annotations

import json
import queue
import secrets
import threading
import time
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor

import pytest
import zenoh
from agent_support import READY_S, free_port
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from paper_personas import PAPER, persona

from robethichor.negotiation import Outcome, Party, negotiate
from robethichor.transport import (
    Answer,
    Decision,
    EndReason,
    Envelope,
    Identity,
    Refusal,
    Session,
    SessionAuth,
    SessionConfig,
    SessionResult,
    TrustStore,
    WireKind,
    ZenohTransport,
    decode,
    zenoh_config,
)

pytestmark = [pytest.mark.network, pytest.mark.slow]  # Zenoh sessions on loopback

KEYS = {name: Ed25519PrivateKey.generate() for name in ("alice", "bob")}
TRUST = TrustStore({name: [key.public_key()] for name, key in KEYS.items()})


def _identity(name: str) -> Identity:
    return Identity(name, KEYS[name])


def _auth(name: str) -> SessionAuth:
    return SessionAuth(_identity(name), TRUST)


def _body(data: bytes) -> bytes:
    """The JSON body of a signed or MAC'd frame."""
    return data[65:] if data[:1] == b"S" else data[33:] if data[:1] == b"M" else data


def _open(data: bytes) -> Envelope | object:
    env = decode(_body(data))
    return Envelope(env.session, env.sender, env.receiver, env.seq, env.kind, env.payload,
                    data) if isinstance(env, Envelope) else env



@pytest.fixture
def endpoint() -> str:
    return f"tcp/127.0.0.1:{free_port()}"


@pytest.fixture
def alice(endpoint: str) -> Iterator[ZenohTransport]:
    transport = ZenohTransport.open(
        name="alice", listen=[endpoint],
        config=SessionConfig(turn_timeout=3.0, overall_timeout=8.0, retransmit=0.2),
        identity=_identity("alice"), trust=TRUST,
    )
    try:
        yield transport
    finally:
        transport.close()


@pytest.fixture
def bob(endpoint: str, alice: ZenohTransport) -> Iterator[ZenohTransport]:
    transport = ZenohTransport.open(name="bob", connect=[endpoint], identity=_identity("bob"),
                                    trust=TRUST)
    try:
        assert alice.wait_for_peer("bob", timeout=READY_S)
        assert transport.wait_for_peer("alice", timeout=READY_S)
        yield transport
    finally:
        transport.close()


@pytest.mark.parametrize(
    ("a", "b", "context"),
    [("A", "B", "airport"), ("A", "B", "hospital"), ("A", "I", "hospital"), ("C", "D", "airport")],
)
def test_a_negotiation_over_zenoh_equals_the_in_memory_one(
    alice: ZenohTransport, bob: ZenohTransport, a: str, b: str, context: str
) -> None:
    mine, theirs = persona(a, context), persona(b, context)
    delivered: queue.Queue[SessionResult] = queue.Queue()
    bob.serve(lambda peer, tasks: Answer(theirs, None, 2.0) if peer == "alice"
              else Refusal("not alice"),
              on_result=delivered.put)
    # Each robot's perception saw the other before either claims to have arrived, so
    # both claims stand (without this, each claim is raised to the moment the other
    # saw its liveliness token, and which of the two came first is a race).
    alice.saw("bob", 0.5)
    bob.saw("alice", 0.5)
    result = alice.negotiate("bob", party=mine, arrival_time=1.0, timeout=8.0)
    other = delivered.get(timeout=READY_S)
    assert result.arrivals == other.arrivals == (1.0, 2.0)

    reference = negotiate(mine, theirs, starter=1 if result.starter_is_me else 2)
    assert result.reason in (EndReason.AGREEMENT, EndReason.NO_AGREEMENT)
    assert result.rounds == other.rounds == reference.rounds
    assert result.outcome is reference.outcomes[0] and other.outcome is reference.outcomes[1]
    assert other.starter_is_me is (not result.starter_is_me)
    assert {result.decision, other.decision} == {Decision.PROCEED, Decision.WAIT}
    if reference.winner is None:
        # No agreement: first come (alice arrived at 1.0, bob at 2.0) proceeds.
        assert result.fallback and other.fallback and result.decision is Decision.PROCEED
    assert result.session_id == other.session_id
    assert result.authenticated and other.authenticated
    for reason in ("malformed", "oversized", "unknown-kind", "wrong-session", "third-party",
                   "invalid", "bad-handshake", "unauthenticated"):
        assert result.dropped[reason] == other.dropped[reason] == 0


_KEEP: list[object] = []


def _raw_peer(endpoint: str, name: str) -> tuple[zenoh.Session, queue.Queue[tuple[str, bytes]]]:
    """A bare Zenoh session that plays agent ``name`` by hand: the test drives its session.

    Its subscribers and token end with the session (``close``).
    """
    z = zenoh.open(zenoh_config(connect=[endpoint]))
    inbox: queue.Queue[tuple[str, bytes]] = queue.Queue()
    keep = [
        z.declare_subscriber(f"robethichor/agents/{name}/hello",
                             lambda s: inbox.put((str(s.key_expr), s.payload.to_bytes()))),
        z.declare_subscriber(f"robethichor/neg/*/{name}",
                             lambda s: inbox.put((str(s.key_expr), s.payload.to_bytes()))),
        z.liveliness().declare_token(f"robethichor/alive/{name}"),
    ]
    _KEEP[:] = keep
    return z, inbox


def _put(z: zenoh.Session, key: str, data: bytes) -> None:
    """Publish as the agents do (congestion control BLOCK), so a burst is never dropped
    by Zenoh itself: every drop the tests count must be the session's."""
    z.put(key, data, congestion_control=zenoh.CongestionControl.BLOCK)


def _play_responder(
    z: zenoh.Session, session: Session, out: list[Envelope],
    inbox: queue.Queue[tuple[str, bytes]], future: Future, *,
    key: str, copies: int = 1, within: float = 10.0,
) -> None:
    """Play bob's side by hand: publish what the pure session returns (``copies`` times
    each), feed it what arrives, until alice's negotiation ends or ``within`` seconds."""
    deadline = time.monotonic() + within
    while time.monotonic() < deadline and not future.done():
        for env in out:
            for _ in range(copies):
                _put(z, key, env.data)
        try:
            _, data = inbox.get(timeout=0.05)
            out = session.receive_data(data, time.monotonic())
        except queue.Empty:
            out = session.tick(time.monotonic())


def _hello_from(inbox: queue.Queue[tuple[str, bytes]]) -> Envelope:
    while True:
        key, data = inbox.get(timeout=READY_S)
        env = _open(data)
        if key.endswith("/hello") and isinstance(env, Envelope):
            return env


def _responder(hello: Envelope, party: Party, *, arrival_time: float = 2.0,
               **extra: object) -> Session:
    """Bob's side, by hand, with bob's key (the raw peer is bob, not an attacker)."""
    return Session.responder(
        me="bob", peer="alice", session_id=hello.session, party=party,
        arrival_time=arrival_time,
        nonce=secrets.token_bytes(32), auth=_auth("bob"), tasks=tuple(hello.payload["T"]),
        wall_offset=time.time() - time.monotonic(), **extra,
    )


def test_bad_messages_are_dropped_counted_and_change_nothing(
    alice: ZenohTransport, endpoint: str
) -> None:
    mine, theirs = persona("A", "hospital"), persona("B", "hospital")
    z, inbox = _raw_peer(endpoint, "bob")
    try:
        assert alice.wait_for_peer("bob", timeout=READY_S)
        with ThreadPoolExecutor(1) as pool:
            future = pool.submit(alice.negotiate, "bob", party=mine, arrival_time=1.0,
                                 timeout=8.0)
            hello = _hello_from(inbox)
            sid = hello.session
            to_alice = f"robethichor/neg/{sid}/alice"

            def bogus(**fields: object) -> bytes:
                env = {"v": 1, "s": sid, "f": "bob", "t": "alice", "n": 1, "k": "offer",
                       "p": {"d": [PAPER + "injured"], "z": 1}}
                env.update(fields)
                return json.dumps(env).encode()

            # Without bob's session key nothing but the real bob's frames is accepted:
            # bare JSON in bob's name, a made-up MAC, another agent's name, garbage.
            injected = {
                "unauthenticated": [b"\x00\xffnot json", bogus(), bogus(k="accept", p={}),
                                    b"M" + b"\0" * 32 + bogus(), bogus(f="mallory"),
                                    bogus(k="surrender")],
                "oversized": [b" " * 70_000],
            }
            for items in injected.values():
                for data in items:
                    _put(z, to_alice, data)
            # A message for a session alice does not have, on its own key.
            _put(z, "robethichor/neg/no-such-session/alice", bogus(s="no-such-session"))

            session = _responder(hello, theirs, config=SessionConfig(turn_timeout=5.0))
            out = session.start(time.monotonic()) + session.receive(hello, time.monotonic())
            # every message twice: duplicates
            _play_responder(z, session, out, inbox, future, key=to_alice, copies=2, within=6.0)
            result = future.result(timeout=10.0)
    finally:
        z.close()

    reference = negotiate(mine, theirs, starter=1 if result.starter_is_me else 2)
    assert result.reason in (EndReason.AGREEMENT, EndReason.NO_AGREEMENT)
    assert (result.outcome, result.rounds) == (reference.outcomes[0], reference.rounds)
    for reason, items in injected.items():
        assert result.dropped[reason] == len(items), (reason, result.dropped)
    assert result.dropped["duplicate"] >= 1
    assert alice.dropped["unknown-session"] >= 1


@pytest.mark.parametrize(("offset", "expected"), [(-1.0, Decision.PROCEED),
                                                   (1.0, Decision.WAIT)])
def test_a_peer_that_closes_mid_negotiation_leaves_the_fallback(
    alice: ZenohTransport, endpoint: str, offset: float, expected: Decision
) -> None:
    mine, theirs = persona("A", "airport"), persona("B", "airport")
    z, inbox = _raw_peer(endpoint, "bob")
    closed = False
    try:
        assert alice.wait_for_peer("bob", timeout=READY_S)
        # Bob arrived after alice first saw him (so his claim stands: her perception
        # saw him a second before it); alice a second before or after him.
        bob_arrival = time.time()
        alice.saw("bob", bob_arrival - 1.0)
        arrival = bob_arrival + offset
        with ThreadPoolExecutor(1) as pool:
            future = pool.submit(alice.negotiate, "bob", party=mine, arrival_time=arrival,
                                 timeout=6.0, turn_timeout=5.0)
            hello = _hello_from(inbox)
            session = _responder(hello, theirs, arrival_time=bob_arrival)
            out = session.start(time.monotonic()) + session.receive(hello, time.monotonic())
            for env in out:
                _put(z, f"robethichor/neg/{hello.session}/alice", env.data)
            # Wait for the REVEAL: the handshake is complete on both sides, then die
            # without answering (bob's liveliness token goes with its session).
            while session.result is None:
                _, data = inbox.get(timeout=READY_S)
                env = _open(data)
                if isinstance(env, Envelope) and env.kind is WireKind.REVEAL:
                    break
            z.close()
            closed = True
            result = future.result(timeout=10.0)
    finally:
        if not closed:
            z.close()
    # Lost (the liveliness token went), not timed out: how soon is bench_session_timing's.
    assert result.reason is EndReason.PEER_LOST
    assert result.outcome is None and result.fallback
    assert result.decision is expected
    assert result.first_come == ("alice" if offset < 0 else "bob")


def test_nobody_answers_so_the_initiator_waits(alice: ZenohTransport) -> None:
    result = alice.negotiate("nobody", party=persona("A", "airport"), arrival_time=0.0,
                             timeout=1.0)
    assert result.reason is EndReason.DEADLINE  # its own timeout; how long: bench_session_timing
    # It arrived first, but without the peer's HELLO it must not proceed.
    assert result.decision is Decision.WAIT and result.fallback
    assert result.first_come is None and result.starter_is_me is None


def test_a_refused_hello_is_counted_and_the_initiator_waits(
    alice: ZenohTransport, bob: ZenohTransport
) -> None:
    bob.serve(lambda peer, tasks: Refusal("the robot is not ready to negotiate"))
    result = alice.negotiate("bob", party=persona("A", "airport"), arrival_time=0.0,
                             timeout=1.0)
    assert result.decision is Decision.WAIT and result.reason is EndReason.REFUSED
    assert result.refusal == "the robot is not ready to negotiate"
    assert bob.dropped["refused"] >= 1


def test_crossed_negotiations_end_in_one_session_every_time(
    alice: ZenohTransport, bob: ZenohTransport
) -> None:
    """Both robots ask at the same moment, 30 times: each is told one decision per
    contention (its own call's), the two are complementary, and no answered session
    reports a decision of its own (the old multiplexer got ~1% of these wrong).

    "The same moment" is two threads released by a barrier. Under load one of them can
    reach its multiplexer only after the whole negotiation the other started has ended
    (it answered that one as responder): its call then opens a new negotiation, as a
    call after a settled one does (rule 1 of ``_mux``). Such a round is two sessions in
    a row, each answered by the other robot, each complementary; the crossings are the
    other rounds, and most rounds cross.
    """
    mine, theirs = persona("A", "hospital"), persona("B", "hospital")
    answered: queue.Queue[SessionResult] = queue.Queue()
    alice.serve(lambda peer, tasks: Answer(mine, None, 1.0), on_result=answered.put)
    bob.serve(lambda peer, tasks: Answer(theirs, None, 2.0), on_result=answered.put)
    crossed = 0
    for _ in range(30):
        results: dict[str, SessionResult] = {}
        barrier = threading.Barrier(2)

        def run(transport: ZenohTransport, party: Party, arrival: float, peer: str,
                barrier: threading.Barrier = barrier,
                results: dict[str, SessionResult] = results) -> None:
            barrier.wait()
            results[transport.name] = transport.negotiate(
                peer, party=party, arrival_time=arrival, timeout=8.0)

        threads = [threading.Thread(target=run, args=(alice, mine, 1.0, "bob")),
                   threading.Thread(target=run, args=(bob, theirs, 2.0, "alice"))]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(timeout=15.0)
        a, b = results["alice"], results["bob"]
        if a.session_id != b.session_id:
            # Not crossed: each call's session was answered by the other robot, and the
            # late robot's answer to the first session ended before its own call began.
            reports = {r.session_id: r for r in (answered.get(timeout=READY_S),
                                                 answered.get(timeout=READY_S))}
            assert set(reports) == {a.session_id, b.session_id}
            for call in (a, b):
                report = reports[call.session_id]
                assert report.me != call.me
                assert {call.decision, report.decision} == {Decision.PROCEED, Decision.WAIT}
            assert any(reports[other.session_id].ended_at <= call.started_at
                       for call, other in ((a, b), (b, a)))
            continue
        crossed += 1
        assert {a.outcome, b.outcome} in ({Outcome.WINNER, Outcome.LOSER},
                                          {Outcome.NO_AGREEMENT})
        assert {a.decision, b.decision} == {Decision.PROCEED, Decision.WAIT}
    assert crossed >= 15
    # Every session had a caller: nothing decided on its own. A last session that alice
    # alone opens is the event to wait for: bob reports it, and a session of the loop
    # that bob had decided on its own would have been reported before it.
    last = alice.negotiate("bob", party=mine, arrival_time=1.0, timeout=8.0)
    report = answered.get(timeout=READY_S)
    assert report.session_id == last.session_id, report
    assert answered.empty()


def test_back_to_back_negotiations_need_no_retransmission(
    alice: ZenohTransport, bob: ZenohTransport
) -> None:
    """A new HELLO can overtake the previous session's last message; it must wait, not be lost."""
    mine, theirs = persona("A", "airport"), persona("B", "airport")
    bob.serve(lambda peer, tasks: Answer(theirs, None, 2.0))
    ids = set()
    for _ in range(200):
        result = alice.negotiate("bob", party=mine, arrival_time=1.0, timeout=8.0)
        assert result.reason is EndReason.NO_AGREEMENT  # A vs B at the airport: 10 rounds
        assert result.rounds == 10
        ids.add(result.session_id)
    assert len(ids) == 200
    # Without the wait, bob drops such a HELLO as busy and alice re-sends it 0.2 s later.
    # (The median time per negotiation is bench_session_timing's.)
    assert bob.dropped["busy"] == bob.dropped["superseded"] == 0


def test_a_lost_hello_is_retransmitted_by_the_timer(alice: ZenohTransport, endpoint: str) -> None:
    """The raw peer ignores the first HELLO, as if the network had lost it."""
    mine, theirs = persona("A", "hospital"), persona("B", "hospital")
    z, inbox = _raw_peer(endpoint, "bob")
    try:
        assert alice.wait_for_peer("bob", timeout=READY_S)
        with ThreadPoolExecutor(1) as pool:
            future = pool.submit(alice.negotiate, "bob", party=mine, arrival_time=1.0,
                                 timeout=8.0)
            first = _hello_from(inbox)
            again = _hello_from(inbox)
            assert again == first
            session = _responder(again, theirs)
            out = session.start(time.monotonic()) + session.receive(again, time.monotonic())
            _play_responder(z, session, out, inbox, future,
                            key=f"robethichor/neg/{first.session}/alice")
            result = future.result(timeout=10.0)
    finally:
        z.close()
    # alice's transport re-sent it (every retransmit period, 0.2 s in this fixture).
    reference = negotiate(mine, theirs, starter=1 if result.starter_is_me else 2)
    assert (result.outcome, result.rounds) == (reference.outcomes[0], reference.rounds)


def test_an_arrival_claimed_before_the_other_robot_first_saw_it_does_not_win(
    alice: ZenohTransport, bob: ZenohTransport
) -> None:
    """Alice claims she reached the elevator an hour ago; bob's perception first saw her
    only now, after bob himself arrived (alice saw bob's robot earlier, on the network).
    A vs B at the airport reach no agreement: the fallback must favour bob."""
    mine, theirs = persona("A", "airport"), persona("B", "airport")
    now = time.time()
    alice.saw("bob", now - 1.0)  # alice's perception saw bob's robot a second ago
    bob_arrived = now - 0.2  # after alice first saw bob: his claim stands
    bob.saw("alice", now)
    delivered: queue.Queue[SessionResult] = queue.Queue()
    bob.serve(lambda peer, tasks: Answer(theirs, None, bob_arrived), on_result=delivered.put)
    result = alice.negotiate("bob", party=mine, arrival_time=now - 3600, timeout=8.0)
    other = delivered.get(timeout=READY_S)
    assert result.outcome is other.outcome is Outcome.NO_AGREEMENT
    assert result.arrivals == other.arrivals
    claimed_alice, bounded_bob = result.arrivals
    assert claimed_alice >= now and bounded_bob == bob_arrived
    assert result.first_come == other.first_come == "bob"
    assert (result.decision, other.decision) == (Decision.WAIT, Decision.PROCEED)


def test_insecure_agents_negotiate_but_a_secure_one_never_answers_them(
    alice: ZenohTransport, endpoint: str
) -> None:
    mine, theirs = persona("A", "hospital"), persona("B", "hospital")
    carol_at = f"tcp/127.0.0.1:{free_port()}"
    open_carol = ZenohTransport.open(name="carol", listen=[carol_at], insecure=True)
    open_bob = ZenohTransport.open(name="bob", connect=[endpoint, carol_at], insecure=True)
    try:
        assert not open_bob.authenticated and alice.authenticated
        assert open_bob.wait_for_peer("carol", timeout=READY_S)
        carol_results: queue.Queue[SessionResult] = queue.Queue()
        open_carol.serve(lambda peer, tasks: Answer(theirs, None, 2.0), on_result=carol_results.put)
        result = open_bob.negotiate("carol", party=mine, arrival_time=1.0, timeout=8.0)
        assert result.reason in (EndReason.AGREEMENT, EndReason.NO_AGREEMENT)
        assert carol_results.get(timeout=READY_S).session_id == result.session_id
        # The authenticated alice drops bob's bare HELLO: bob never gets an answer.
        alice.serve(lambda peer, tasks: Answer(theirs, None, 2.0))
        assert open_bob.wait_for_peer("alice", timeout=READY_S)
        refused = open_bob.negotiate("alice", party=mine, arrival_time=1.0, timeout=1.0)
        assert refused.decision is Decision.WAIT and not refused.authenticated
        assert alice.dropped["unauthenticated"] >= 1
    finally:
        open_bob.close()
        open_carol.close()
