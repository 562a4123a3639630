"""One session's authenticated channel: its keys, and every frame it seals or opens.

Why apart from the state machine: what makes a frame genuine (whose
signature, which MAC key, which names the MAC binds, which concession a
loser signs) is cryptography with one job, and the session's phases are
protocol with another. The session asks this object to seal an envelope or
open a frame and gets bytes, or the ``DropReason`` to count, back.

``auth`` ``None`` is ``--insecure``: frames are bare JSON bodies and nothing
is verified. Otherwise the two HELLOs are signed with the robots' Ed25519
identities, and, once both are known, an X25519 exchange over their
ephemeral keys, salted with the hash of both HELLO bodies, gives one HMAC key
per direction (``_auth.derive_keys``); the REVEAL and JSON turns are MAC'd
over their body, binary turns over ``turn_prefix(session, sender, receiver)``
and their body (the names bound, not sent).
"""

from __future__ import annotations

import hashlib
import struct
from typing import Any  # JSON payloads as json.loads gives them, checked in _wire

from robethichor.negotiation import Accept

from . import _auth
from ._frames import Frame, FrameKind, join_frame
from ._session_types import SessionRole
from ._statements import signed_data, statement_signature
from ._wire import (
    DropReason,
    Envelope,
    WireKind,
    decode,
    encode_after,
    encode_turn,
    envelope_head,
    turn_prefix,
)

__all__ = ["SecureChannel"]

_TURN = FrameKind.TURN  # on every turn sent: a global, not an enum attribute


class SecureChannel:
    """The keys and frames of session ``sid`` from ``me`` to ``peer`` (names checked by
    the caller); ``ephemeral`` seeds the X25519 key in simulations."""

    __slots__ = ("_auth", "_eph", "_head", "_keys", "_max", "_me", "_peer", "_role", "_sid",
                 "_ticket", "_turn_keys")

    def __init__(self, *, role: SessionRole, me: str, peer: str, sid: str,
                 auth: _auth.SessionAuth | None, ephemeral: bytes | None,
                 max_size: int) -> None:
        head = envelope_head(sid, me, peer)
        assert head is not None  # the caller checked the names
        self._role, self._me, self._peer, self._sid = role, me, peer, sid
        self._head = head
        self._auth = auth
        self._max = max_size
        self._eph = _auth.ephemeral_key(ephemeral) if auth is not None else None
        self._keys: tuple[_auth.MacKey, _auth.MacKey] | None = None  # (send, receive)
        # The same two keys with the turn prefix of each direction absorbed.
        self._turn_keys: tuple[_auth.MacKey, _auth.MacKey] | None = None
        self._ticket: bytes | None = None

    @property
    def secure(self) -> bool:
        return self._auth is not None

    def ephemeral_public(self) -> str | None:
        """Our ephemeral X25519 key for our HELLO, hex (``None``: ``--insecure``)."""
        return None if self._eph is None else _auth.ephemeral_public(self._eph).hex()

    def derive(self, peer_ephemeral: str | None, hello_1: bytes, hello_2: bytes) -> None:
        """The session's MAC keys from the peer's ephemeral key and both HELLO bodies."""
        if self._eph is None or peer_ephemeral is None:
            return
        transcript = hashlib.sha256(hello_1 + hello_2).digest()
        i2r, r2i, self._ticket = _auth.derive_keys(self._eph, bytes.fromhex(peer_ephemeral),
                                                   transcript)
        send, receive = (i2r, r2i) if self._role is SessionRole.INITIATOR else (r2i, i2r)
        self._keys = (_auth.MacKey(send), _auth.MacKey(receive))
        self._turn_keys = (
            _auth.MacKey(send, turn_prefix(self._sid, self._me, self._peer)),
            _auth.MacKey(receive, turn_prefix(self._sid, self._peer, self._me)),
        )

    @property
    def ticket(self) -> bytes | None:
        """The ticket key this session's exchange gave (``None`` before it, or insecure)."""
        return self._ticket

    def forget_ephemeral(self) -> None:
        """Drop the ephemeral key at the end (the MAC keys open nothing else)."""
        self._eph = None

    # -- sealing ------------------------------------------------------------------------

    def signed(self, kind: WireKind, payload: dict[str, Any]) -> Envelope:
        """A HELLO with its frame: signed with our identity."""
        body = encode_after(self._head, 0, kind, payload)
        if self._auth is not None:
            body = join_frame(FrameKind.SIGNED, self._auth.identity.sign(body), body)
        return Envelope(self._sid, self._me, self._peer, 0, kind, payload, body)

    def sealed(self, kind: WireKind, seq: int, payload: dict[str, Any]) -> Envelope:
        """A JSON envelope with its frame: MAC'd with our direction's key."""
        body = encode_after(self._head, seq, kind, payload)
        if self._auth is not None:
            assert self._keys is not None
            body = join_frame(FrameKind.MAC, self._keys[0].tag(body), body)
        return Envelope(self._sid, self._me, self._peer, seq, kind, payload, body)

    def turn(self, kind: WireKind, seq: int, size: int, added: tuple[str, ...],
             proof: bytes = b"") -> Envelope:
        """A protocol turn: a binary turn frame when keyed and it fits, else JSON."""
        keys = self._turn_keys
        if keys is not None:
            try:
                body = encode_turn(seq, kind, size, added, proof)
            except struct.error:
                pass  # a field beyond the binary format's range: the JSON frame below
            else:
                payload = ({"z": size, "d": list(added)} if kind is WireKind.OFFER
                           else {"z": size})
                return Envelope(self._sid, self._me, self._peer, seq, kind, payload,
                                join_frame(_TURN, keys[0].tag(body), body))
        if kind is WireKind.OFFER:
            return self.sealed(kind, seq, {"z": size, "d": list(added)})
        if proof:
            return self.sealed(kind, seq, {"z": size, "g": proof.hex()})
        return self.sealed(kind, seq, {"z": size})

    # -- opening ------------------------------------------------------------------------

    def open(self, frame: Frame,
             known: tuple[bytes | None, ...]) -> tuple[Envelope, bytes] | DropReason:
        """A JSON frame's envelope and body once its signature or MAC holds.

        ``known`` are HELLO bodies verified before: a repeat costs no signature check.
        """
        body = frame.body
        if frame.kind is FrameKind.MAC and (
                self._keys is None or not self._keys[1].check(body, frame.proof)):
            return DropReason.UNAUTHENTICATED  # checked before any parsing
        env = decode(body, max_size=self._max)
        if frame.kind is FrameKind.BARE or isinstance(env, DropReason):
            return env if isinstance(env, DropReason) else (env, body)
        if frame.kind is FrameKind.MAC:
            return DropReason.BAD_HANDSHAKE if env.kind is WireKind.HELLO else (env, body)
        # A signed frame: only a HELLO is signed, and only ours to answer.
        if env.kind is not WireKind.HELLO:
            return DropReason.UNAUTHENTICATED
        if env.sender != self._peer or env.receiver != self._me or env.session != self._sid:
            return DropReason.THIRD_PARTY if env.session == self._sid else (
                DropReason.WRONG_SESSION)
        if body in known:
            return env, body
        assert self._auth is not None
        if not self._auth.verify_peer(self._peer, frame.proof, body):
            return DropReason.UNAUTHENTICATED
        return env, body

    def turn_ok(self, frame: Frame) -> bool:
        """Whether a binary turn frame's MAC holds over our view of the names and its body.

        It binds the session, sender and receiver, so a turn moved to another
        session or sent back the other way never passes.
        """
        keys = self._turn_keys
        return keys is not None and keys[1].check(frame.body, frame.proof)

    # -- concessions in a resource's round ------------------------------------------------

    def concede(self, accept: Accept) -> bytes:
        """Our signature on our concession ``accept`` (we are its loser)."""
        assert self._auth is not None
        return statement_signature(accept, self._auth.identity)

    def concession_ok(self, accept: Accept, proof: bytes) -> bool:
        """Whether ``proof`` is the peer's signature on ``accept`` (the peer its loser)."""
        assert self._auth is not None
        return self._auth.verify_peer(self._peer, proof, signed_data(accept))
