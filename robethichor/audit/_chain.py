"""The hash chain of one robot's records: what a link covers and how it is signed.

Every record is one row: a sequence number, a kind, the session it is about,
when it was recorded, its body (canonical JSON text) and the hash of the
record before it. Its own hash covers all of these and the robot's name, so
changing any field, deleting a record in the middle or swapping two breaks
the chain at that record; the robot signs each hash with its long-term
Ed25519 identity (the one of ``robethichor identity new``), so rewriting the
whole chain needs that key. The store (``_store``) writes links and the
verifier (``_verify``) checks them: both compute them here, the one home of
the format.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import Any

__all__ = ["GENESIS", "Link", "canonical", "link_hash", "signed_bytes"]

#: The ``prev`` of a chain's first record.
GENESIS = "0" * 64

_CONTEXT = b"robethichor-record-v1\n"
_ENCODER = json.JSONEncoder(separators=(",", ":"), ensure_ascii=False, allow_nan=False,
                            sort_keys=True)


def canonical(data: object) -> str:
    """The one text of ``data`` that hashes and signatures cover (sorted keys, compact)."""
    return _ENCODER.encode(data)


@dataclass(frozen=True)
class Link:
    """One stored record (a row of the ``records`` table)."""

    seq: int
    kind: str
    session: str | None
    recorded_at: float
    body: str
    prev: str
    hash: str
    signature: str | None

    def data(self) -> dict[str, Any]:  # Any: json.loads of the body; read by record kind
        """The body as JSON (always an object: ``AuditStore.append`` writes one)."""
        data: dict[str, Any] = json.loads(self.body)
        return data


def link_hash(robot: str, seq: int, kind: str, session: str | None, recorded_at: float,
              prev: str, body: str) -> str:
    """The hex SHA-256 of one record: every column but its own hash and signature.

    The body enters by its own SHA-256, so a large body is hashed once as it
    is rather than escaped into the header's JSON first.
    """
    content = hashlib.sha256(body.encode()).hexdigest()
    text = canonical([robot, seq, kind, session, recorded_at, prev, content])
    return hashlib.sha256(_CONTEXT + text.encode()).hexdigest()


def signed_bytes(hash_hex: str) -> bytes:
    """What the robot signs for a record: the context prefix and the record's hash."""
    return _CONTEXT + bytes.fromhex(hash_hex)
