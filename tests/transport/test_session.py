"""The pure session layer: handshake, bad input, timeouts, fallback, privacy, wire format."""

from __future__ import annotations

import hashlib
import json
import random
from collections.abc import Callable

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from hypothesis import given, settings
from hypothesis import strategies as st

from robethichor._model import GradedSet, StatusCondition
from robethichor.negotiation import Outcome, Party, negotiate
from robethichor.transport import (
    MAX_ENVELOPE_BYTES,
    Decision,
    DropReason,
    EndReason,
    Envelope,
    Identity,
    Session,
    SessionAuth,
    SessionConfig,
    TrustStore,
    WireKind,
    bound_arrival,
    decode,
    draw_starter,
    encode,
    peek_turn,
)

P = "https://w3id.org/robethichor/paper#"
CONFIG = SessionConfig(turn_timeout=2.0, overall_timeout=10.0, retransmit=0.5)


def _party(name: str, weights: dict[str, int], true: list[str]) -> Party:
    return Party(
        name,
        GradedSet({P + k: v for k, v in weights.items()}),
        tuple(StatusCondition(P + k, i) for i, k in enumerate(true, 1)),
    )


# Bob's full status weighs 7: alice's first offer (5) is not enough, her second (9) is.
WEIGHTS = {"injured": 5, "pregnant": 4, "elderly": 6, "lost": 1, "pets": 0}
ALICE = _party("alice", WEIGHTS, ["injured", "pregnant"])
BOB = _party("bob", WEIGHTS, ["lost", "elderly"])


KEYS = {name: Ed25519PrivateKey.generate() for name in ("alice", "bob", "mallory")}
TRUST = TrustStore({n: [KEYS[n].public_key()] for n in ("alice", "bob")})
TASKS = (P + "t1",)


def _auth(name: str) -> SessionAuth:
    return SessionAuth(Identity(name, KEYS[name]), TRUST)


def _pair(
    *, seed: int = 0, a: Party = ALICE, b: Party = BOB, arrivals: tuple[float, float] = (1.0, 2.0),
    config: SessionConfig = CONFIG, secure: bool = True, seen: tuple[float | None, ...] = (None,
                                                                                        None),
    refusal: str | None = None,
) -> tuple[Session, Session]:
    """An initiator and a responder; authenticated unless ``secure`` is False (--insecure).

    The wall clock is ``now + 100``: every arrival below is in the past.
    """
    rng = random.Random(seed)
    common = {"session_id": "s1", "config": config, "tasks": TASKS, "wall_offset": 100.0}
    ini = Session.initiator(me="alice", peer="bob", party=a, arrival_time=arrivals[0],
                            nonce=rng.randbytes(32), auth=_auth("alice") if secure else None,
                            peer_seen=seen[0], ephemeral=rng.randbytes(32), **common)
    res = Session.responder(me="bob", peer="alice", party=None if refusal else b,
                            arrival_time=arrivals[1], nonce=rng.randbytes(32),
                            auth=_auth("bob") if secure else None, peer_seen=seen[1],
                            refusal=refusal, ephemeral=rng.randbytes(32), **common)
    return ini, res


def _pump(
    ini: Session, res: Session, *, now: float = 0.0,
    until: Callable[[], bool] | None = None,
) -> float:
    """Deliver every message at once, in order, until both end (or ``until`` holds)."""
    queue: list[tuple[Session, Envelope]] = [(res, e) for e in ini.start(now)]
    res.start(now)
    while queue and not (until and until()):
        target, env = queue.pop(0)
        now += 0.001
        other = ini if target is res else res
        queue.extend((other, e) for e in target.receive(env, now))
    return now


def _starter_seed(want_initiator: bool, *, shift: int = 0) -> int:
    for seed in range(shift * 100, shift * 100 + 100):
        ini, res = _pair(seed=seed)
        _pump(ini, res)
        assert ini.result is not None
        if ini.result.starter_is_me is want_initiator:
            return seed
    raise AssertionError("the draw never gave that starter")


# -- handshake -----------------------------------------------------------------------------


def test_the_starter_draw_is_symmetric_and_fair() -> None:
    rng = random.Random(1)
    firsts = 0
    for _ in range(4000):
        x, y = rng.randbytes(32).hex(), rng.randbytes(32).hex()
        starter = draw_starter("alice", x, "bob", y)
        assert starter == draw_starter("bob", y, "alice", x)
        firsts += starter == "alice"
    assert 0.46 < firsts / 4000 < 0.54
    # Equal nonces are no tie: the draw still names exactly one of the two.
    same = "11" * 32
    assert draw_starter("alice", same, "bob", same) in {"alice", "bob"}
    assert draw_starter("alice", same, "bob", same) == draw_starter("bob", same, "alice", same)


def test_the_initiator_commits_before_it_sees_the_responder_nonce() -> None:
    ini, res = _pair(seed=3)
    (hello,) = ini.start(0.0)
    assert set(hello.payload) == {"a", "c", "T", "q", "w", "e", "tk"}  # commitment, no nonce
    assert hello.payload["T"] == list(TASKS)
    res.start(0.0)
    (answer,) = res.receive(hello, 0.01)
    assert set(answer.payload) == {"a", "x", "h", "b", "e", "tk"}
    assert answer.payload["h"] == hashlib.sha256(hello.data[65:]).hexdigest()
    reveal = ini.receive(answer, 0.02)[0]
    assert reveal.kind is WireKind.REVEAL
    assert hashlib.sha256(bytes.fromhex(reveal.payload["x"])).hexdigest() == hello.payload["c"]
    # Signed HELLOs, MAC'd from the REVEAL on; both sides authenticated by the end.
    assert hello.data[:1] == b"S" and answer.data[:1] == b"S" and reveal.data[:1] == b"M"
    res.receive(reveal, 0.03)
    assert ini.authenticated and res.authenticated


def test_a_reveal_that_does_not_open_the_commitment_is_dropped() -> None:
    ini, res = _pair(seed=3, secure=False)
    (hello,) = ini.start(0.0)
    res.start(0.0)
    res.receive(hello, 0.01)
    forged = Envelope("s1", "alice", "bob", 0, WireKind.REVEAL, {"x": "ab" * 32, "b": 2.0})
    assert res.receive(forged, 0.02) == []
    assert res.dropped["bad-handshake"] == 1
    # Still waiting for the real reveal: the initiator never proved itself, so the
    # responder waits, whoever came first.
    res.tick(5.0)
    assert res.result is not None and res.result.starter_is_me is None
    assert res.result.decision is Decision.WAIT and res.result.first_come is None
    assert not res.result.authenticated


def test_a_second_hello_with_another_arrival_time_is_ignored() -> None:
    ini, res = _pair(seed=3, arrivals=(5.0, 2.0), secure=False)
    (hello,) = ini.start(0.0)
    res.start(0.0)
    (answer,) = res.receive(hello, 0.01)
    res.receive(ini.receive(answer, 0.02)[0], 0.03)
    earlier = Envelope("s1", "alice", "bob", 0, WireKind.HELLO, {**hello.payload, "a": 0.5})
    assert res.receive(earlier, 0.04) == []
    assert res.dropped["bad-handshake"] == 1
    res.peer_lost(0.05)
    assert res.result is not None
    assert res.result.first_come == "bob" and res.result.decision is Decision.PROCEED


def test_a_claimed_arrival_is_bounded_by_what_the_other_robot_observed() -> None:
    # Alice claims 1.0, but bob first saw her at 50.0; bob arrived at 40.0. Alice saw
    # bob at 10.0, so his claim stands. Both agree on (50.0, 40.0): bob came first.
    ini, res = _pair(arrivals=(1.0, 40.0), seen=(10.0, 50.0), a=_party("alice", {"x": 1}, ["x"]),
                     b=_party("bob", {"x": 1}, ["x"]))
    _pump(ini, res)
    for side in (ini.result, res.result):
        assert side is not None and side.outcome is Outcome.NO_AGREEMENT
        assert side.arrivals == (50.0, 40.0) and side.first_come == "bob"
    assert ini.result.decision is Decision.WAIT and res.result.decision is Decision.PROCEED
    # A claim in the future is bounded by the moment it arrived.
    assert bound_arrival(1e18, first_seen=None, received=100.0) == 100.0
    assert bound_arrival(-1e18, first_seen=20.0, received=100.0) == 20.0


def test_a_responder_that_refuses_records_the_same_refusal_on_both_sides() -> None:
    ini, res = _pair(refusal="unknown task " + TASKS[0])
    _pump(ini, res)
    for side in (ini.result, res.result):
        assert side is not None and side.reason is EndReason.REFUSED
        assert side.refusal == "unknown task " + TASKS[0] and side.tasks == TASKS
        assert side.decision is Decision.WAIT and side.outcome is None and side.authenticated


def test_forged_replayed_and_mutated_frames_are_unauthenticated_and_change_nothing() -> None:
    ini, res, offer = _mid_negotiation()
    before = _state(res)
    body = encode(offer)
    _, _, other_offer = _mid_negotiation(seed_shift=1)
    flipped = bytearray(offer.data)
    flipped[-3] ^= 1
    frames = [
        body,                                     # no MAC at all
        b"M" + b"\0" * 32 + body,                 # a made-up MAC
        bytes(flipped),                           # one bit flipped
        other_offer.data,                         # a genuine frame of another session
        b"S" + KEYS["mallory"].sign(body) + body,  # signed, but not by alice
    ]
    for i, frame in enumerate(frames):
        assert res.receive_data(frame, 0.4 + i * 0.01) == []
        assert _state(res) == before
    assert res.dropped["unauthenticated"] == len(frames)
    assert res.receive(offer, 0.5)  # the genuine one still counts


def test_turns_travel_as_binary_frames_whose_every_bit_is_authenticated() -> None:
    ini, res, offer = _mid_negotiation()
    assert offer.data[:1] == b"P" and peek_turn(offer.data) == (WireKind.OFFER, offer.seq)
    before = _state(res)
    frames = [bytes(offer.data[:i]) + bytes([offer.data[i] ^ (1 << bit)]) + offer.data[i + 1:]
              for i in range(len(offer.data)) for bit in (0, 7)]
    frames += [offer.data[:-1], offer.data + b"!"]
    for i, frame in enumerate(frames):
        assert res.receive_data(frame, 0.31 + i * 1e-4) == []
        assert _state(res) == before
    assert res.dropped["unauthenticated"] == len(frames)
    reply = res.receive(offer, 0.4)
    assert reply and reply[0].data[:1] == b"P"
    # The responder's own turn sent back to it (same session, reverse direction) is
    # not the initiator's: the MAC binds the direction.
    assert res.receive_data(reply[0].data, 0.41) == []
    assert res.dropped["unauthenticated"] == len(frames) + 1
    assert ini.receive(reply[0], 0.42) is not None and ini.dropped["unauthenticated"] == 0


def test_a_replayed_handshake_never_completes() -> None:
    ini, res = _pair(seed=5)
    capture: list[Envelope] = []
    hello = ini.start(0.0)[0]
    res.start(0.0)
    answer = res.receive(hello, 0.1)[0]
    reveal = ini.receive(answer, 0.2)[0]
    capture += [hello, reveal]
    # The responder restarts (fresh nonce and key); the attacker replays the capture.
    _, fresh = _pair(seed=6)
    fresh.start(10.0)
    assert fresh.receive(capture[0], 10.1)  # a signed HELLO: answered ...
    assert fresh.receive(capture[1], 10.2) == []  # ... but the old REVEAL's MAC fails
    assert fresh.dropped["unauthenticated"] == 1 and not fresh.authenticated
    fresh.tick(20.0)
    assert fresh.result is not None and fresh.result.decision is Decision.WAIT
    assert not fresh.result.authenticated and fresh.result.first_come is None


def test_a_hello_from_an_untrusted_key_is_dropped() -> None:
    _, res = _pair()
    res.start(0.0)
    mallory = Session.initiator(me="alice", peer="bob", session_id="s1", party=ALICE,
                                arrival_time=0.0, nonce=b"\1" * 32, tasks=TASKS,
                                auth=SessionAuth(Identity("alice", KEYS["mallory"]), TRUST))
    (hello,) = mallory.start(0.0)
    assert res.receive(hello, 0.1) == []
    assert res.dropped["unauthenticated"] == 1


# -- no fault ------------------------------------------------------------------------------


def test_without_faults_both_follow_the_engine_for_either_starter() -> None:
    for want in (True, False):
        ini, res = _pair(seed=_starter_seed(want))
        _pump(ini, res)
        a, b = ini.result, res.result
        assert a is not None and b is not None
        reference = negotiate(ALICE, BOB, starter=1 if want else 2)
        assert a.starter_is_me is want and b.starter_is_me is (not want)
        assert (a.outcome, b.outcome) == reference.outcomes
        assert a.rounds == b.rounds == reference.rounds
        assert a.reason is EndReason.AGREEMENT and not a.fallback
        assert {a.decision, b.decision} == {Decision.PROCEED, Decision.WAIT}
        assert (a.decision is Decision.PROCEED) is (a.outcome is Outcome.WINNER)


def test_no_agreement_falls_back_to_first_come_with_ties_broken_by_name() -> None:
    # Nobody's offer outweighs the receiver's own status: no agreement.
    weights = {"x": 1, "y": 1}
    a, b = _party("alice", weights, ["x"]), _party("bob", weights, ["y"])
    for arrivals, first in (((1.0, 2.0), "alice"), ((3.0, 2.0), "bob"), ((2.0, 2.0), "alice")):
        ini, res = _pair(a=a, b=b, arrivals=arrivals)
        _pump(ini, res)
        assert ini.result is not None and res.result is not None
        for r in (ini.result, res.result):
            assert r.outcome is Outcome.NO_AGREEMENT and r.fallback
            assert r.first_come == first
            assert r.decision is (Decision.PROCEED if r.me == first else Decision.WAIT)


# -- bad input -----------------------------------------------------------------------------


def _mid_negotiation(
    *, secure: bool = True, seed_shift: int = 0
) -> tuple[Session, Session, Envelope]:
    """A pair after the handshake where alice starts; returns alice's first offer."""
    ini, res = _pair(seed=_starter_seed(True, shift=seed_shift), secure=secure)
    (hello,) = ini.start(0.0)
    res.start(0.0)
    (answer,) = res.receive(hello, 0.1)
    reveal, offer = ini.receive(answer, 0.2)
    assert res.receive(reveal, 0.3) == []
    return ini, res, offer


def _state(session: Session) -> tuple[object, ...]:
    machine = session._machine
    return (machine.turn, machine.rounds, machine.role, session.next_deadline(),
            session.finished, list(session._pending))


def test_bad_input_is_dropped_counted_and_changes_nothing() -> None:
    # --insecure: the checks behind authentication, reason by reason.
    ini, res, offer = _mid_negotiation(secure=False)
    good = encode(offer)
    base = json.loads(good)

    def variant(**fields: object) -> bytes:
        return json.dumps({**base, **fields}).encode()

    cases: dict[DropReason, bytes] = {
        DropReason.MALFORMED: b"\x00\x01 definitely not json",
        DropReason.OVERSIZED: b"[" + b" " * MAX_ENVELOPE_BYTES + b"]",
        DropReason.UNKNOWN_KIND: variant(k="bribe"),
        DropReason.WRONG_SESSION: variant(s="s2"),
        DropReason.THIRD_PARTY: variant(f="mallory"),
        DropReason.OUT_OF_TURN: variant(n=3),
    }
    before = _state(res)
    for i, (reason, data) in enumerate(cases.items()):
        assert res.receive_data(data, 0.4 + i * 0.01) == []
        assert res.dropped[reason.value] == 1, reason
        # Same turn, same role, same deadlines: junk does not even keep it alive.
        assert _state(res) == before, reason
    assert res.dropped[DropReason.MALFORMED.value] == 1
    # The real offer is still welcome, once; its duplicate is dropped.
    reply = res.receive_data(good, 0.5)
    assert reply and res.receive_data(good, 0.51) == []
    assert res.dropped["duplicate"] == 1


def test_an_offer_repeating_a_disclosed_condition_is_invalid() -> None:
    ini, res, offer = _mid_negotiation(secure=False)
    counter = res.receive(offer, 0.4)[0]
    assert counter.kind is WireKind.OFFER
    # Alice's next offer would be turn 3; one that repeats "injured" breaks the protocol.
    repeat = Envelope("s1", "alice", "bob", 3, WireKind.OFFER,
                      {"d": list(offer.payload["d"]), "z": 2})
    before = _state(res)
    assert res.receive(repeat, 0.5) == []
    # Dropped with no trace (the engine refuses it in receive(), or already in expects()).
    assert res.dropped["invalid"] + res.dropped["out-of-turn"] == 1 and _state(res) == before


def test_handshake_messages_from_the_wrong_role_are_dropped() -> None:
    ini, res = _pair(secure=False)
    ini.start(0.0)
    res.start(0.0)
    fake = Envelope("s1", "bob", "alice", 0, WireKind.HELLO,
                    {"a": 0.0, "c": "00" * 32, "T": [], "q": "", "w": 0.0})
    assert ini.receive(fake, 0.1) == []
    assert ini.dropped["bad-handshake"] == 1 and not ini.handshake_complete


# -- timeouts, peer loss, the ACCEPT sender ------------------------------------------------


def test_an_unanswered_initiator_waits_even_if_it_came_first() -> None:
    ini, _ = _pair(arrivals=(0.0, 9.0))
    ini.start(0.0)
    assert ini.tick(0.6)  # retransmits its HELLO
    assert ini.next_deadline() == 1.1
    ini.tick(1.999)
    assert not ini.finished
    ini.tick(2.0)
    r = ini.result
    assert r is not None and r.reason is EndReason.TIMEOUT and r.ended_at == 2.0
    assert r.decision is Decision.WAIT and r.first_come is None and r.outcome is None


def test_only_an_authenticated_side_applies_first_come_on_timeout() -> None:
    for arrivals, decision in (((2.0, 1.0), Decision.WAIT), ((1.0, 2.0), Decision.PROCEED)):
        ini, res = _pair(arrivals=arrivals)
        (hello,) = ini.start(0.0)
        res.start(0.0)
        (answer,) = res.receive(hello, 0.0)
        ini.receive(answer, 0.1)  # the REVEAL is lost
        res.tick(2.0)
        ini.tick(2.1)
        # The responder never saw the initiator prove itself: it waits, always.
        assert res.result is not None and res.result.reason is EndReason.TIMEOUT
        assert res.result.decision is Decision.WAIT and not res.result.authenticated
        # The initiator holds the agreed pair: first come first served.
        assert ini.result is not None and ini.result.decision is decision
        assert ini.result.fallback and ini.result.authenticated


def test_the_overall_deadline_bounds_a_slow_but_alive_peer() -> None:
    config = SessionConfig(turn_timeout=5.0, overall_timeout=3.0, retransmit=1.0)
    ini, res = _pair(config=config, seed=_starter_seed(True))
    (hello,) = ini.start(0.0)
    res.start(0.0)
    reveal_offer = ini.receive(res.receive(hello, 1.0)[0], 2.0)
    res.receive(reveal_offer[0], 2.9)
    ini.tick(3.0)
    assert ini.result is not None and ini.result.reason is EndReason.DEADLINE
    assert ini.result.ended_at == 3.0 and ini.result.decision is Decision.PROCEED


def test_peer_loss_ends_at_once_with_the_fallback() -> None:
    ini, res, offer = _mid_negotiation()
    ini.peer_lost(0.7)
    assert ini.result is not None and ini.result.reason is EndReason.PEER_LOST
    assert ini.result.ended_at == 0.7 and ini.result.decision is Decision.PROCEED


def test_the_accept_sender_is_loser_waits_and_only_repeats_its_accept() -> None:
    # Bob accepts alice's offer "injured" (5) > bob's full status "lost" (1).
    a, b = _party("alice", WEIGHTS, ["injured"]), _party("bob", WEIGHTS, ["lost"])
    ini, res = _pair(a=a, b=b, seed=_starter_seed(True), arrivals=(9.0, 1.0))
    (hello,) = ini.start(0.0)
    res.start(0.0)
    reveal, offer = ini.receive(res.receive(hello, 0.1)[0], 0.2)
    res.receive(reveal, 0.3)
    (accept,) = res.receive(offer, 0.4)
    assert accept.kind is WireKind.ACCEPT
    r = res.result
    assert r is not None and r.outcome is Outcome.LOSER and r.decision is Decision.WAIT
    # It arrived first, but having accepted it never falls back to proceeding.
    res.tick(100.0)
    res.peer_lost(101.0)
    assert res.result == r and r.first_come == "bob"
    # The accept was lost: alice repeats her offer and bob repeats the accept, nothing else.
    assert res.receive(offer, 102.0) == [accept]
    assert res.receive(reveal, 103.0) == []
    assert res.dropped["late"] == 1
    ini.receive(accept, 0.5)
    assert ini.result is not None and ini.result.outcome is Outcome.WINNER
    assert ini.result.decision is Decision.PROCEED and not ini.result.fallback


def test_after_the_end_the_peer_conditions_are_gone_from_the_session() -> None:
    ini, res = _pair()
    _pump(ini, res)
    peer_terms = {c.term for c in ALICE.conditions}

    def strings(obj: object, seen: set[int]) -> set[str]:
        if id(obj) in seen:
            return set()
        seen.add(id(obj))
        if isinstance(obj, str):
            return {obj}
        found: set[str] = set()
        if isinstance(obj, dict):
            for k, v in obj.items():
                found |= strings(k, seen) | strings(v, seen)
        elif isinstance(obj, list | tuple | set | frozenset):
            for v in obj:
                found |= strings(v, seen)
        elif hasattr(obj, "__dict__") or hasattr(obj, "__slots__"):
            names = list(getattr(obj, "__dict__", {}))
            names += [n for cls in type(obj).__mro__ for n in getattr(cls, "__slots__", ())]
            for name in names:
                if hasattr(obj, name):
                    found |= strings(getattr(obj, name), seen)
        return found

    state = {k: v for k, v in vars(res).items() if k != "_result"}
    assert not peer_terms & strings(state, set())
    # The transcript handed over in the result only records sizes for received offers.
    assert res.result is not None
    assert not peer_terms & strings(res.result.transcript, set())


# -- wire format ---------------------------------------------------------------------------


def test_envelopes_round_trip() -> None:
    for env in (
        Envelope("s1", "a", "b", 0, WireKind.HELLO,
                 {"a": 0.1 + 0.2, "c": "0f" * 32, "T": [P + "t1"], "q": "", "w": 5.0}),
        Envelope("s1", "a", "b", 0, WireKind.HELLO,
                 {"a": 1.0, "x": "0f" * 32, "h": "1a" * 32, "b": 0.5, "r": "no"}),
        Envelope("s1", "a", "b", 0, WireKind.REVEAL, {"x": "aa" * 32, "b": 2.0}),
        Envelope("s1", "a", "b", 7, WireKind.OFFER, {"d": [P + "injured", "ü"], "z": 4}),
        Envelope("s1", "a", "b", 8, WireKind.QUIT, {"z": 0}),
    ):
        assert decode(encode(env)) == env


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=300))
def test_arbitrary_bytes_never_raise(data: bytes) -> None:
    assert isinstance(decode(data), Envelope | DropReason)


_json = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=3), inner,
                                                                max_size=4),
    max_leaves=20,
)


@pytest.mark.slow  # 200 examples: seconds
@settings(max_examples=200, deadline=None)
@given(
    st.fixed_dictionaries(
        {"v": st.just(1), "s": st.just("s1"), "f": st.just("alice"), "t": st.just("bob")},
        optional={"n": _json, "k": st.sampled_from([k.value for k in WireKind]) | _json,
                  "p": _json},
    )
)
def test_arbitrary_json_envelopes_never_raise_out_of_the_session(obj: dict) -> None:
    ini, res = _pair()
    (hello,) = ini.start(0.0)
    res.start(0.0)
    res.receive(hello, 0.0)
    data = json.dumps(obj).encode()
    res.receive_data(data, 0.1)
    assert sum(res.dropped.values()) <= 1
