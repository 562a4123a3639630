"""Admission of HELLOs (robethichor.transport._admission), as the pure filter it is.

No network and no session: signed HELLO envelopes built here, a clock
reading passed in, and each rule shown to refuse with its own reason, in
its order, and to let the genuine HELLO through once the cause is gone.
"""

from __future__ import annotations

import hashlib
import hmac

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from robethichor.transport import (
    Admission,
    DropReason,
    Envelope,
    FrameKind,
    Identity,
    Limits,
    SessionAuth,
    TrustStore,
    WireKind,
    encode,
    split_frame,
)

KEYS = {name: Ed25519PrivateKey.generate() for name in ("alice", "bob", "carol", "mallory")}
TRUST = TrustStore({n: [KEYS[n].public_key()] for n in ("alice", "bob", "carol")})
BOB = SessionAuth(Identity("bob", KEYS["bob"]), TRUST)
WALL = 1000.0  # the wall clock at now = 0


def _hello(sender: str = "alice", sid: str = "s1", *, created: float = WALL,
           key: str | None = None) -> tuple[Envelope, bytes, bytes]:
    env = Envelope(sid, sender, "bob", 0, WireKind.HELLO, {
        "a": 1.0, "c": "0" * 64, "T": [], "q": "", "w": created, "e": "1" * 64})
    body = encode(env)
    return env, KEYS[key or sender].sign(body), body


def _admission(**limits: float) -> Admission:
    return Admission(BOB, Limits(**limits), wall_offset=WALL)


def test_a_genuine_fresh_hello_is_admitted():
    assert _admission().admit(*_hello(), 0.0) is None


def test_an_unknown_sender_is_untrusted_before_any_signature_check():
    gate = _admission(verify_rate=1.0, verify_burst=1.0)
    for i in range(100):
        env, _, body = _hello("alice", f"g{i}")
        ghost = Envelope(env.session, f"ghost{i}", "bob", 0, WireKind.HELLO, env.payload)
        assert gate.admit(ghost, bytes(64), body, 0.0) is DropReason.UNTRUSTED
    # ... so the one-check budget is still there for the genuine HELLO.
    assert gate.admit(*_hello(), 0.0) is None


def test_a_signature_by_another_key_is_unauthenticated():
    assert _admission().admit(*_hello("alice", key="mallory"), 0.0) is DropReason.UNAUTHENTICATED
    assert _admission().admit(*_hello("alice", key="carol"), 0.0) is DropReason.UNAUTHENTICATED


def test_the_signature_budget_is_global_and_refills_with_time():
    gate = _admission(verify_rate=2.0, verify_burst=3.0)
    results = [gate.admit(*_hello("alice", f"s{i}", key="mallory"), 0.0) for i in range(5)]
    assert results == [DropReason.UNAUTHENTICATED] * 3 + [DropReason.RATE_LIMITED] * 2
    # Spent on forgeries: a genuine HELLO from carol also waits ...
    assert gate.admit(*_hello("carol", "c1"), 0.0) is DropReason.RATE_LIMITED
    # ... until the bucket refills (2 per second).
    assert gate.admit(*_hello("carol", "c2"), 0.5) is None


def test_one_trusted_peer_cannot_spend_every_other_peers_budget():
    gate = _admission(peer_rate=1.0, peer_burst=2.0)
    results = [gate.admit(*_hello("alice", f"a{i}"), 0.0) for i in range(4)]
    assert results == [None, None, DropReason.RATE_LIMITED, DropReason.RATE_LIMITED]
    assert gate.admit(*_hello("carol", "c1"), 0.0) is None
    assert gate.admit(*_hello("alice", "a9"), 1.0) is None


def test_a_hello_far_from_our_clock_is_a_replay_either_way():
    gate = _admission(freshness=60.0)
    assert gate.admit(*_hello(sid="old", created=WALL - 61.0), 0.0) is DropReason.REPLAY
    assert gate.admit(*_hello(sid="new", created=WALL + 61.0), 0.0) is DropReason.REPLAY
    assert gate.admit(*_hello(sid="ok", created=WALL - 59.0), 0.0) is None
    # The same HELLO later in our clock: now too old.
    assert gate.admit(*_hello(sid="ok2", created=WALL), 61.0) is DropReason.REPLAY


def test_a_closed_session_id_is_a_replay_and_the_memory_is_bounded():
    gate = _admission(closed_memory=3)
    gate.close("s1")
    assert gate.closed("s1")
    assert gate.admit(*_hello(sid="s1"), 0.0) is DropReason.REPLAY
    for sid in ("s2", "s3", "s4"):
        gate.close(sid)
    assert not gate.closed("s1") and gate.closed("s4")  # the oldest went first
    assert gate.admit(*_hello(sid="s1"), 0.0) is None


def test_insecure_admission_verifies_nobody_but_still_limits_and_checks_freshness():
    gate = Admission(None, Limits(peer_rate=1.0, peer_burst=1.0), wall_offset=WALL)
    env, _, body = _hello()
    assert gate.knows("nobody-we-know")
    assert gate.admit(env, b"", body, 0.0) is None
    assert gate.admit(*_hello(sid="s2"), 0.0) is DropReason.RATE_LIMITED
    assert gate.admit(*_hello(sid="s3", created=0.0), 5.0) is DropReason.REPLAY


def _spent(gate: Admission) -> None:
    """Spend the global signature budget on HELLOs in alice's name signed by mallory."""
    for i in range(10):
        gate.admit(*_hello("alice", f"forged{i}", key="mallory"), 0.0)
    assert gate.admit(*_hello("alice", "probe"), 0.0) is DropReason.RATE_LIMITED


def _tag(key: bytes, body: bytes) -> bytes:
    """The ticket tag as the wire format defines it: HMAC-SHA256 of the HELLO body."""
    return hmac.new(key, body, hashlib.sha256).digest()


def test_a_hello_whose_ticket_holds_skips_the_spent_budget_not_the_signature():
    gate = _admission(verify_rate=1.0, verify_burst=2.0)
    gate.remember_ticket("alice", b"k" * 32)
    _spent(gate)
    env, signature, body = _hello("alice", "t1")
    assert gate.admit(env, signature, body, 0.0, tag=_tag(b"k" * 32, body)) is None
    # The ticket is not a signature: a ticketed HELLO signed by another key is refused ...
    env, signature, body = _hello("alice", "t2", key="mallory")
    assert gate.admit(env, signature, body, 0.0,
                      tag=_tag(b"k" * 32, body)) is DropReason.UNAUTHENTICATED
    # ... and a replayed one is a replay (the id is closed by the caller once used).
    gate.close("t1")
    env, signature, body = _hello("alice", "t1")
    assert gate.admit(env, signature, body, 0.0, tag=_tag(b"k" * 32, body)) is DropReason.REPLAY


def test_a_tag_that_does_not_hold_goes_the_ordinary_way():
    gate = _admission(verify_rate=1.0, verify_burst=2.0)
    gate.remember_ticket("alice", b"k" * 32)
    gate.remember_ticket("carol", b"c" * 32)
    _spent(gate)
    env, signature, body = _hello("alice", "t1")
    for tag in (bytes(32), _tag(b"c" * 32, body),  # made up; carol's ticket, not alice's
                _tag(b"k" * 32, body + b" ")):     # over other bytes
        assert gate.admit(env, signature, body, 0.0, tag=tag) is DropReason.RATE_LIMITED
    # Once the budget refills, the same HELLO passes on its signature alone.
    assert gate.admit(env, signature, body, 1.0, tag=bytes(32)) is None


def test_the_last_two_tickets_of_a_peer_hold_an_older_one_does_not():
    gate = _admission(verify_rate=1.0, verify_burst=2.0)
    for key in (b"1" * 32, b"2" * 32, b"3" * 32):
        gate.remember_ticket("alice", key)
    _spent(gate)
    results = []
    for i, key in enumerate((b"3" * 32, b"2" * 32, b"1" * 32)):
        env, signature, body = _hello("alice", f"t{i}")
        results.append(gate.admit(env, signature, body, 0.0, tag=_tag(key, body)))
    assert results == [None, None, DropReason.RATE_LIMITED]


def test_tickets_are_kept_for_trusted_peers_only_and_never_in_insecure_mode():
    gate = _admission()
    gate.remember_ticket("ghost", b"g" * 32)
    _, signature, body = _hello()
    frame = b"S" + signature + body
    assert gate.ticketed("ghost", frame) == frame
    insecure = Admission(None, Limits(), wall_offset=WALL)
    insecure.remember_ticket("alice", b"k" * 32)
    assert insecure.ticketed("alice", body) == body


def test_a_held_ticket_turns_our_signed_hello_into_a_ticket_frame_of_the_same_body():
    gate = _admission()
    _, signature, body = _hello()
    frame = b"S" + signature + body
    assert gate.ticketed("alice", frame) == frame  # no ticket yet: unchanged
    gate.remember_ticket("alice", b"k" * 32)
    ticketed = gate.ticketed("alice", frame)
    split = split_frame(ticketed, {FrameKind.TICKET})
    assert not isinstance(split, DropReason)
    assert split.body == body and split.proof == _tag(b"k" * 32, body) + signature


def test_a_trusted_robot_flooding_ticketed_hellos_costs_at_most_its_own_budget_of_checks():
    gate = _admission(peer_rate=1.0, peer_burst=2.0)
    gate.remember_ticket("alice", b"k" * 32)
    results = []
    for i in range(4):  # tags that hold, signatures that do not
        env, signature, body = _hello("alice", f"t{i}", key="mallory")
        results.append(gate.admit(env, signature, body, 0.0, tag=_tag(b"k" * 32, body)))
    # Two checks (the budget), then refused before any check: rate-limited, not unauthenticated.
    assert results == [DropReason.UNAUTHENTICATED] * 2 + [DropReason.RATE_LIMITED] * 2
    assert gate.admit(*_hello("carol", "c1"), 0.0) is None  # nobody else's budget was touched
