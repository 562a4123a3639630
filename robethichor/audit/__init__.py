"""Decisions anyone can audit: persistent, hash-chained, signed negotiation records.

* ``RecordStore`` — one robot's records file (SQLite, ``agent --records``):
  every record linked to the one before by its hash and signed with the
  robot's identity; retention from the old end with a signed checkpoint;
  ``purge`` for "delete everything";
* ``Half`` / ``Proof`` / ``build`` — the outcome statement both robots of a
  negotiation sign, built from what each of them knows;
* ``Cosigner`` — the post-session exchange that gets the peer's signature
  over the agent's own authenticated Zenoh session;
* ``verify`` — a third party's check of a records file against a trust folder;
* ``prov_graph`` — the records as W3C PROV-O (docs/audit.md).

This layer sits between the agent and the transport: it signs with the
transport's ``Identity`` and checks with its ``TrustStore``, and never reads
a profile or the ontology (the agent hands it digests and IRIs).
"""

from __future__ import annotations

from ._chain import GENESIS, Link, canonical
from ._cosign import Cosigner, audit_key
from ._outcome import (
    Half,
    Mismatch,
    Proof,
    build,
    compact_turns,
    expand_turns,
    new_salt,
    own_disclosures,
    parts,
    record_transcript,
    salted,
    skeleton_digest,
    transcript_digest,
)
from ._prov import AUD, prov_graph
from ._store import MEMORY, MIGRATIONS, RecordStore
from ._verify import Problem, Verdict, read_file, verify

__all__ = [
    "AUD",
    "GENESIS",
    "MEMORY",
    "MIGRATIONS",
    "Cosigner",
    "Half",
    "Link",
    "Mismatch",
    "Problem",
    "Proof",
    "RecordStore",
    "Verdict",
    "audit_key",
    "build",
    "canonical",
    "compact_turns",
    "expand_turns",
    "new_salt",
    "own_disclosures",
    "parts",
    "prov_graph",
    "read_file",
    "record_transcript",
    "salted",
    "skeleton_digest",
    "transcript_digest",
    "verify",
]
