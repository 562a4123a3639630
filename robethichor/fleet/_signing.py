"""End-to-end signatures on fleet messages, with the robots' identities and trust stores.

Reports, requests and releases are broadcast, so the bilateral sessions'
per-pair MACs would not do: each frame is signed by its sender with its
long-term Ed25519 identity (``b"S" + signature(64) + body``, the bilateral
signed-frame layout) and every receiver checks it against the sender's keys in
its trust store before the ``QueueMember`` sees the message. A frame whose
signature does not verify, or whose sender the trust store does not know, never
reaches the state machine. Signatures do not stop replays: the state machine
does (a message names its round, sender and receiver, and a repeated one
changes nothing).

The identities and trust stores are the bilateral ones
(``robethichor.transport.Identity`` / ``TrustStore``: ``robethichor identity
new`` writes the key files, a trust folder holds the public-key lines), so one
key per robot serves both its bilateral sessions and its fleet rounds.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from robethichor.negotiation import QueueMessage, decode_queue, encode_queue
from robethichor.transport import Identity, TrustStore

__all__ = ["FleetSigner", "fleet_identities"]

_SIGNED = b"S"
_SIG = 64


@dataclass(frozen=True)
class FleetSigner:
    """A robot's identity and the trust store it checks its peers' frames against."""

    identity: Identity
    trust: TrustStore

    @property
    def name(self) -> str:
        return self.identity.name

    def seal(self, message: QueueMessage) -> bytes:
        body = encode_queue(message)
        return _SIGNED + self.identity.sign(body) + body

    def open(self, frame: bytes) -> QueueMessage | None:
        """The message if its sender is trusted and its signature verifies, else ``None``."""
        if len(frame) <= 1 + _SIG or frame[:1] != _SIGNED:
            return None
        signature, body = frame[1:1 + _SIG], frame[1 + _SIG:]
        message = decode_queue(body)
        if message is None or not self.trust.verify(message.sender, signature, body):
            return None
        return message


def fleet_identities(names: Iterable[str]) -> dict[str, FleetSigner]:
    """Fresh in-memory identities for ``names``, each trusting all of them.

    For simulations, tests and benchmarks that run a whole fleet in one
    place; a deployment loads each robot's key file and the site's trust
    folder instead (``robethichor identity new``, ``TrustStore.load``).
    """
    identities = [Identity(name, Ed25519PrivateKey.generate()) for name in names]
    trust = TrustStore({identity.name: [identity.public] for identity in identities})
    return {identity.name: FleetSigner(identity, trust) for identity in identities}
