"""The one frame codec (robethichor.transport._frames): layout, caps, refusals.

Pure: no keys are checked here (the session and the trust folder do that);
what is checked is that every kind splits back into the proof and body it was
joined from, and that a frame of the wrong kind, too short or too large is
refused with the reason the receivers count.
"""

from __future__ import annotations

import pytest

from robethichor.transport import DropReason
from robethichor.transport._frames import (
    Frame,
    FrameKind,
    frame_body,
    join_frame,
    split_frame,
)

BODY = b'{"v":1}'
ALL = frozenset(FrameKind) - {FrameKind.BARE}


@pytest.mark.parametrize(("kind", "proof"), [
    (FrameKind.SIGNED, b"s" * 64), (FrameKind.MAC, b"m" * 32), (FrameKind.TURN, b"t" * 32),
    (FrameKind.STATEMENT, b"a" * 64 + b"b" * 64),
])
def test_every_kind_splits_back_into_what_it_was_joined_from(kind, proof):
    data = join_frame(kind, proof, BODY)
    assert data[0] == kind
    assert split_frame(data, ALL) == Frame(kind, proof, BODY)
    assert frame_body(data) == BODY


def test_statement_signatures_come_back_in_order():
    data = join_frame(FrameKind.STATEMENT, b"a" * 64 + b"b" * 64, b"[]")
    opened = split_frame(data, {FrameKind.STATEMENT})
    assert isinstance(opened, Frame) and opened.signatures() == [b"a" * 64, b"b" * 64]


def test_a_bare_frame_is_its_body_and_takes_no_proof():
    assert join_frame(FrameKind.BARE, b"", BODY) == BODY
    assert split_frame(b"S" + BODY, {FrameKind.BARE}) == Frame(FrameKind.BARE, b"", b"S" + BODY)
    with pytest.raises(ValueError, match="BARE frame carries 0"):
        join_frame(FrameKind.BARE, b"x", BODY)


@pytest.mark.parametrize(("kind", "proof"), [
    (FrameKind.SIGNED, b"s" * 63), (FrameKind.MAC, b""), (FrameKind.STATEMENT, b"a" * 65),
    (FrameKind.STATEMENT, b""),
])
def test_a_proof_of_the_wrong_size_is_never_joined(kind, proof):
    with pytest.raises(ValueError):
        join_frame(kind, proof, BODY)


def test_refusals_name_their_reason():
    signed = join_frame(FrameKind.SIGNED, bytes(64), BODY)
    # a kind the receiver does not take lacks the proof it needs
    assert split_frame(signed, {FrameKind.MAC, FrameKind.TURN}) is DropReason.UNAUTHENTICATED
    assert split_frame(b"X" + bytes(64) + BODY, ALL) is DropReason.UNAUTHENTICATED
    # too short to hold the proof, or no body after it
    assert split_frame(b"S" + bytes(64), ALL) is DropReason.UNAUTHENTICATED
    assert split_frame(b"P" + bytes(5), ALL) is DropReason.UNAUTHENTICATED
    assert split_frame(b"", ALL) is DropReason.MALFORMED
    # a statement's signature count is layout: a bad one is malformed
    assert split_frame(b"G\x00" + BODY, ALL) is DropReason.MALFORMED
    assert split_frame(b"G\x02" + bytes(64) + BODY, ALL) is DropReason.MALFORMED
    assert split_frame(b"G", ALL) is DropReason.MALFORMED
    # the cap comes before everything, bare frames included
    assert split_frame(signed, ALL, max_size=len(signed) - 1) is DropReason.OVERSIZED
    assert split_frame(b"{" * 10, {FrameKind.BARE}, max_size=9) is DropReason.OVERSIZED
