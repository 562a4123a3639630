"""The one frame codec: how a body and its proof of origin are laid out on the wire.

Every byte string a robot or a resource puts on the network is one *frame*:
a kind byte, the proof (signatures or a MAC tag), then the body. Who checks
the proof differs (the session holds the MAC keys, the trust folder the
public keys), but the layout is one, so it is split and joined here and
nowhere else. The session layer, the multiplexer's HELLO inbox and the
resource's statements all go through :func:`split_frame` and :func:`join_frame`.

Kinds:

* ``S`` — ``b"S" + signature(64) + body``: a HELLO, signed with the sender's
  Ed25519 identity (the body is JSON, so it starts with ``{``);
* ``T`` — ``b"T" + tag(32) + signature(64) + body``: a signed HELLO that also
  carries a *ticket* tag, an HMAC under a key the two robots derived in their
  last completed session (``_admission``: it lets a known peer's HELLO past
  the signature budget a keyless flood spends; ``proof`` is tag + signature);
* ``M`` — ``b"M" + tag(32) + body``: a JSON envelope MAC'd with the session
  key of its direction (the REVEAL, a turn too large for the binary body);
* ``P`` — ``b"P" + tag(32) + turn``: a binary turn body (``_wire.encode_turn``),
  MAC'd together with ``_wire.turn_prefix`` (the names are bound, not sent);
* ``G`` — ``b"G" + n (u8) + n signatures(64 each) + body``: a statement of a
  resource's round (``_statements``), signed by each of its signers;
* no kind byte at all in ``--insecure`` mode: the frame is the JSON body.

Splitting never raises and never parses the body: the size cap and the
layout are checked first, so a hostile frame costs a few comparisons. A
frame of a kind the receiver does not accept is ``unauthenticated`` (it lacks
the proof the receiver needs), whatever its bytes; one too short to hold its
proof, likewise, except a statement, whose signature count is part of its
layout and makes a bad one ``malformed``.
"""

from __future__ import annotations

from collections.abc import Collection
from enum import IntEnum
from typing import NamedTuple

from ._wire import MAX_ENVELOPE_BYTES, DropReason

__all__ = [
    "SIGNATURE_BYTES",
    "TAG_BYTES",
    "Frame",
    "FrameKind",
    "frame_body",
    "join_frame",
    "split_frame",
]

SIGNATURE_BYTES = 64
TAG_BYTES = 32


class FrameKind(IntEnum):
    """The kind byte a frame starts with (``BARE``: none, an ``--insecure`` body)."""

    BARE = 0
    SIGNED = ord("S")
    TICKET = ord("T")
    MAC = ord("M")
    TURN = ord("P")
    STATEMENT = ord("G")


#: Proof bytes after the kind byte, for the kinds with a fixed proof.
_PROOF = {FrameKind.SIGNED: SIGNATURE_BYTES, FrameKind.TICKET: TAG_BYTES + SIGNATURE_BYTES,
          FrameKind.MAC: TAG_BYTES,
          FrameKind.TURN: TAG_BYTES, FrameKind.BARE: 0}
_KINDS = {int(kind): kind for kind in FrameKind if kind is not FrameKind.BARE}
# Every frame a robot receives goes through ``split_frame``: module constants and
# one look-up per frame (an enum attribute costs ten times a global).
_BARE, _STATEMENT = FrameKind.BARE, FrameKind.STATEMENT
_LAYOUT = {int(kind): (kind, 1 + _PROOF[kind]) for kind in _KINDS.values()
           if kind is not FrameKind.STATEMENT}
_OVERSIZED, _MALFORMED = DropReason.OVERSIZED, DropReason.MALFORMED
_UNAUTHENTICATED = DropReason.UNAUTHENTICATED
_HEAD = {kind: bytes((kind,)) for kind in _PROOF}
_tuple = tuple.__new__


class Frame(NamedTuple):
    """A frame split into its parts; ``proof`` holds a statement's signatures end to end."""

    kind: FrameKind
    proof: bytes
    body: bytes

    def signatures(self) -> list[bytes]:
        """The proof cut into 64-byte signatures (a statement's, in signer order)."""
        return [self.proof[i:i + SIGNATURE_BYTES]
                for i in range(0, len(self.proof), SIGNATURE_BYTES)]


def join_frame(kind: FrameKind, proof: bytes, body: bytes) -> bytes:
    """The frame of ``body`` with ``proof``; ``ValueError`` when the proof does not fit."""
    size = _PROOF.get(kind)
    if size is None:  # a statement: its signature count is part of the layout
        count, rest = divmod(len(proof), SIGNATURE_BYTES)
        if rest or not 0 < count < 256:
            raise ValueError("a statement carries 1 to 255 signatures of 64 bytes")
        return bytes((kind, count)) + proof + body
    if len(proof) != size:
        raise ValueError(f"a {kind.name} frame carries {size} proof bytes")
    return body if kind is _BARE else _HEAD[kind] + proof + body


def split_frame(data: bytes, accept: Collection[FrameKind], *,
                max_size: int = MAX_ENVELOPE_BYTES) -> Frame | DropReason:
    """``data`` as a :class:`Frame` of one of the ``accept`` kinds, or why it is dropped.

    ``accept`` containing ``BARE`` means ``--insecure``: every frame is a bare
    body (a kind byte in front of JSON makes it malformed JSON, not a frame).
    """
    if len(data) > max_size:
        return _OVERSIZED
    if _BARE in accept:
        return _tuple(Frame, (_BARE, b"", bytes(data)))
    if not data:
        return _MALFORMED
    layout = _LAYOUT.get(data[0])
    if layout is None:
        if data[0] != _STATEMENT or _STATEMENT not in accept:
            return _UNAUTHENTICATED
        count = data[1] if len(data) > 1 else 0
        start = 2 + count * SIGNATURE_BYTES
        if count == 0 or len(data) <= start:
            return _MALFORMED
        return _tuple(Frame, (_STATEMENT, bytes(data[2:start]), bytes(data[start:])))
    kind, start = layout
    if kind not in accept:
        return _UNAUTHENTICATED
    if len(data) <= start:
        return _UNAUTHENTICATED
    return _tuple(Frame, (kind, bytes(data[1:start]), bytes(data[start:])))


def frame_body(data: bytes) -> bytes:
    """The body of a well-formed frame this process built (no checks: our own bytes)."""
    kind = _KINDS.get(data[0]) if data else None
    if kind is None:
        return data
    if kind is FrameKind.STATEMENT:
        return data[2 + data[1] * SIGNATURE_BYTES:]
    return data[1 + _PROOF[kind]:]
