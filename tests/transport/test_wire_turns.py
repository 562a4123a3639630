"""The binary turn body of authenticated sessions: round trip, checks, and what its MAC binds."""

from __future__ import annotations

import os
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robethichor.transport import DropReason, WireKind, peek_turn
from robethichor.transport._auth import MacKey
from robethichor.transport._wire import decode_turn, encode_turn, turn_prefix

P = "https://w3id.org/robethichor/paper#"
TURN_KINDS = (WireKind.OFFER, WireKind.EMPTY, WireKind.QUIT, WireKind.ACCEPT)


@pytest.mark.parametrize("kind, seq, added, size", [
    (WireKind.OFFER, 1, (P + "injured",), 1),
    (WireKind.OFFER, 7, (P + "injured", "ü", P + "x" * 2000), 40),
    (WireKind.EMPTY, 2, (), 3),
    (WireKind.QUIT, 201, (), 100),
    (WireKind.ACCEPT, 2**32 - 1, (), 2**32 - 1),
])
def test_turns_round_trip(kind: WireKind, seq: int, added: tuple[str, ...], size: int) -> None:
    body = encode_turn(seq, kind, size, added)
    assert decode_turn(body) == (kind, seq, added, size)
    assert peek_turn(b"P" + b"\0" * 32 + body) == (kind, seq)


def test_a_turn_beyond_the_binary_range_does_not_encode() -> None:
    # The session then sends it as a JSON frame (see Session._wrap).
    with pytest.raises(struct.error):
        encode_turn(2**32, WireKind.EMPTY, 0, ())
    with pytest.raises(struct.error):
        encode_turn(1, WireKind.OFFER, 1, ("x" * 70_000,))


def _offer(*terms: bytes, size: int = 9, count: int | None = None) -> bytes:
    n = len(terms) if count is None else count
    return (struct.pack(">IBIH", 3, 1, size, n) + struct.pack(f">{len(terms)}H",
            *map(len, terms)) + b"".join(terms))


@pytest.mark.parametrize("body, reason", [
    (b"", DropReason.MALFORMED),
    (b"\0" * 10, DropReason.MALFORMED),                           # shorter than the head
    (struct.pack(">IBIH", 3, 9, 0, 0), DropReason.UNKNOWN_KIND),
    (struct.pack(">IBIH", 3, 2, 0, 0) + b"x", DropReason.MALFORMED),  # trailing byte
    (struct.pack(">IBIH", 3, 4, 0, 1) + b"\0\1x", DropReason.MALFORMED),  # accept with a term
    (_offer(), DropReason.MALFORMED),                             # an offer of nothing
    (_offer(b"a", b"a"), DropReason.MALFORMED),                   # a term twice
    (_offer(b""), DropReason.MALFORMED),                          # an empty term
    (_offer(b"a", b"b", size=1), DropReason.MALFORMED),           # size below the terms
    (_offer(b"\xff\xfe"), DropReason.MALFORMED),                  # not UTF-8
    (_offer(b"a" * 2049), DropReason.MALFORMED),                  # a term too long
    (_offer(b"abc")[:-1], DropReason.MALFORMED),                  # truncated
    (_offer(b"abc") + b"!", DropReason.MALFORMED),                # one byte too many
    (_offer(b"a", count=3), DropReason.MALFORMED),                # more terms than lengths
])
def test_bad_turn_bodies_are_dropped_with_their_reason(body: bytes, reason: DropReason) -> None:
    assert decode_turn(body) is reason


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=200))
def test_arbitrary_bytes_never_raise_from_the_turn_decoder(data: bytes) -> None:
    opened = decode_turn(data)
    assert isinstance(opened, DropReason) or (opened[0] in TURN_KINDS)
    assert peek_turn(b"P" + data) is None or isinstance(peek_turn(b"P" + data), tuple)


@settings(max_examples=100, deadline=None)
@given(st.sampled_from(TURN_KINDS), st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1),
       st.lists(st.text(min_size=1, max_size=30), max_size=5, unique=True))
def test_any_turn_round_trips(kind: WireKind, seq: int, size: int, added: list[str]) -> None:
    added = added if kind is WireKind.OFFER else []
    if kind is WireKind.OFFER and (not added or size < len(added)):
        return
    assert decode_turn(encode_turn(seq, kind, size, added)) == (kind, seq, tuple(added), size)


def test_the_mac_binds_session_sender_receiver_and_turn() -> None:
    key = os.urandom(32)
    body = encode_turn(5, WireKind.OFFER, 5, (P + "injured",))
    tag = MacKey(key, turn_prefix("s1", "alice", "bob")).tag(body)
    assert MacKey(key, turn_prefix("s1", "alice", "bob")).check(body, tag)
    for session, sender, receiver in (("s2", "alice", "bob"), ("s1", "bob", "alice"),
                                      ("s1", "alice", "carol"), ("s1a", "lice", "bob")):
        assert not MacKey(key, turn_prefix(session, sender, receiver)).check(body, tag)
    for other in (encode_turn(6, WireKind.OFFER, 5, (P + "injured",)),
                  encode_turn(5, WireKind.ACCEPT, 5, ())):
        assert not MacKey(key, turn_prefix("s1", "alice", "bob")).check(other, tag)
    # Length-prefixed names: no two triples give the same prefix.
    assert turn_prefix("ab", "c", "d") != turn_prefix("a", "bc", "d")
