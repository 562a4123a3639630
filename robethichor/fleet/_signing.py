"""End-to-end signatures on fleet messages: Ed25519, one key pair per robot.

Reports, requests and releases are broadcast, so a per-pair MAC would not do:
each frame is signed by its sender (``b"S" + signature(64) + body``) and every
receiver checks it against the sender's public key in its trust map before
the ``QueueMember`` sees the message. A frame whose signature does not verify,
or whose sender the trust map does not know, never reaches the state machine.
Signatures do not stop replays: the state machine does (a message names its
round, sender and receiver, and a repeated one changes nothing).

The primitives are the ``cryptography`` package's; keys are raw 32-byte
Ed25519 keys, base64 in spec files, as the bilateral identities are.
"""

from __future__ import annotations

import base64
from collections.abc import Mapping
from dataclasses import dataclass

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import (
    Ed25519PrivateKey,
    Ed25519PublicKey,
)

from robethichor.negotiation import QueueMessage, decode_queue, encode_queue

__all__ = ["FleetSigner", "new_key", "private_b64", "private_from_b64", "public_b64",
           "public_from_b64"]

_SIGNED = b"S"
_SIG = 64


def new_key() -> Ed25519PrivateKey:
    return Ed25519PrivateKey.generate()


def public_b64(key: Ed25519PrivateKey) -> str:
    raw = key.public_key().public_bytes(serialization.Encoding.Raw,
                                        serialization.PublicFormat.Raw)
    return base64.b64encode(raw).decode()


def private_b64(key: Ed25519PrivateKey) -> str:
    raw = key.private_bytes(serialization.Encoding.Raw, serialization.PrivateFormat.Raw,
                            serialization.NoEncryption())
    return base64.b64encode(raw).decode()


def private_from_b64(text: str) -> Ed25519PrivateKey:
    return Ed25519PrivateKey.from_private_bytes(base64.b64decode(text, validate=True))


def public_from_b64(text: str) -> Ed25519PublicKey:
    return Ed25519PublicKey.from_public_bytes(base64.b64decode(text, validate=True))


@dataclass(frozen=True)
class FleetSigner:
    """A robot's key and the public keys of the robots it trusts (by name)."""

    name: str
    key: Ed25519PrivateKey
    trust: Mapping[str, Ed25519PublicKey]

    def seal(self, message: QueueMessage) -> bytes:
        body = encode_queue(message)
        return _SIGNED + self.key.sign(body) + body

    def open(self, frame: bytes) -> QueueMessage | None:
        """The message if its sender is trusted and its signature verifies, else ``None``."""
        if len(frame) <= 1 + _SIG or frame[:1] != _SIGNED:
            return None
        signature, body = frame[1:1 + _SIG], frame[1 + _SIG:]
        message = decode_queue(body)
        if message is None:
            return None
        public = self.trust.get(message.sender)
        if public is None:
            return None
        try:
            public.verify(signature, body)
        except InvalidSignature:
            return None
        return message
