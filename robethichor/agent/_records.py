"""The agent's records file: every negotiation kept, chained, signed and co-signed.

The Negotiation Manager hands each finished negotiation here (``stored``);
this module appends it to the robot's ``RecordStore`` (``agent --records``)
with the audit part of the record: a random salt the robot keeps, the
digest of the turns both robots saw, and salted digests of its own
disclosures and of the party it negotiated with (the profile's weights and
the status's conditions: versions by digest, never content). Then, for an
authenticated session, it starts the co-signing exchange
(``robethichor.audit.Cosigner``) and appends the co-signed outcome when the
peer's signature arrives, or why it did not.

Privacy: a record names a condition only where the Negotiation Manager's
record already does, that is only the ones this robot disclosed (the
transcript keeps no peer term); the outcome statement names none.

On start the last records come back from the file (``restore``), so
``GET /negotiations`` after a restart shows what was negotiated before it.
"""

from __future__ import annotations

import hashlib
import logging
import queue
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from robethichor.audit import (
    MEMORY,
    Cosigner,
    Half,
    Proof,
    RecordStore,
    canonical,
    compact_turns,
    new_salt,
    own_disclosures,
    record_transcript,
    salted,
    skeleton_digest,
)
from robethichor.negotiation import Party
from robethichor.transport import Identity, TrustStore

from ._json import JsonView
from ._mission_controller import Action
from ._negotiation_manager import PEER_UNREACHABLE, NegotiationRecord
from ._round_records import Hold

__all__ = ["AgentRecords", "records_at"]

_log = logging.getLogger(__name__)


class AgentRecords:
    """One agent's journal of negotiations over its ``RecordStore`` (see the module docstring).

    ``ontologies`` are the IRIs (``owl:versionIRI`` where the ontology has
    one) of the ontologies the robot loaded, stated in every outcome. With
    ``transport``, ``identity`` and ``trust`` the robot co-signs outcomes
    with its peers; without them (an agent run ``--insecure``) it only keeps
    its own, unsigned, chain.
    """

    def __init__(self, store: RecordStore, *, name: str, ontologies: Sequence[str] = (),
                 # Any: audit's PutSubscribe (put/subscribe on the robot's Zenoh session),
                 # which the audit package does not export
                 transport: Any = None, identity: Identity | None = None,
                 trust: TrustStore | None = None, give_up: float = 30.0,
                 offer_after: float = 0.03) -> None:
        self.store = store
        self.name = name
        self.ontologies = tuple(ontologies)
        self.cosigner: Cosigner | None = None
        self._party: tuple[Party, bytes, bytes] | None = None
        self._offers: queue.SimpleQueue[tuple[float, Half] | None] = queue.SimpleQueue()
        self._offer_after = offer_after
        self._closing = threading.Event()
        self._offering: threading.Thread | None = None
        if transport is not None and identity is not None and trust is not None:
            self.cosigner = Cosigner(transport, identity, trust, on_proof=self._proof,
                                     on_failure=self._unconfirmed, give_up=give_up)
            self.cosigner.start()
            self._offering = threading.Thread(target=self._offer_loop, name="cosign-offer",
                                              daemon=True)
            self._offering.start()

    def close(self) -> None:
        if self._offering is not None:
            self._closing.set()
            self._offers.put(None)
            self._offering.join(timeout=2)
        if self.cosigner is not None:
            self.cosigner.close()
        self.store.close()

    def _offer_loop(self) -> None:
        """Start co-signing ``offer_after`` seconds after each session's end (see ``stored``)."""
        assert self.cosigner is not None
        while (queued := self._offers.get()) is not None:
            ended, half = queued
            self._closing.wait(max(0.0, ended + self._offer_after - time.monotonic()))
            try:
                self.cosigner.offer(half)
            except Exception:  # one session's failure must not stop the others' co-signing
                _log.exception("co-signing negotiation %s failed", half.session)

    # -- from the Negotiation Manager -------------------------------------------------

    def stored(self, record: NegotiationRecord, party: Party | None) -> None:
        """Append ``record`` with its audit part; start co-signing an authenticated one.

        The record is committed here, before the negotiation's answer (a
        ``kill -9`` after the answer loses nothing), but the co-signing
        exchange is only queued: signing the half, sending it and, when the
        peer's half is already in, building, signing and storing the
        statement took 1.6 ms of the initiator's answer at n = 100. It starts
        ``offer_after`` seconds (30 ms) after the session's end, once the
        answer is out: a thread that signs and verifies while the answer is
        being serialised takes the GIL from it (up to the 5 ms switch
        interval each time), and starting at once cost more than the work
        itself (bench_audit, load 2-3: x 1.08-1.11 at once, x 1.00-1.02 after
        30 ms, x 1.05-1.07 inline). 30 ms is far inside the exchange's 1 s
        resend and 30 s give-up. Until it is done
        ``GET /negotiations/{id}/proof`` says ``pending``, as it does while
        the peer's signature is on its way.
        """
        salt = new_salt()
        own = own_disclosures(record.transcript)
        audit: JsonView = {
            "salt": salt,
            "skeleton": skeleton_digest(record.transcript),
            "disclosures": salted(salt, own),
            "ontologies": list(self.ontologies),
        }
        if party is not None:
            audit["profile"], audit["status"] = self._party_digests(party, salt)
        kept = record.to_json(full=False)
        kept["turns"] = compact_turns(record.transcript)
        self.store.append("negotiation", {"record": kept, "audit": audit},
                          session=record.id, sort=False)
        if self.cosigner is None or not record.authenticated \
                or record.reason == PEER_UNREACHABLE or record.protocol != "robethichor":
            return
        self._offers.put((time.monotonic(), Half(
            session=record.id, robot=self.name, peer=record.peer, role=record.role,
            outcome=record.outcome, decision=str(record.decision), rounds=record.rounds,
            tasks=tuple(record.tasks), ontologies=self.ontologies,
            skeleton=audit["skeleton"], disclosures=audit["disclosures"])))

    def _party_digests(self, party: Party, salt: str) -> tuple[str, str]:
        """Salted digests of the party's weights (the profile) and conditions (the status).

        The party's canonical texts are kept for the party in force (the same
        object from one negotiation to the next until the Ethics Manager
        executes again): with 400 weights they cost a millisecond to write.
        """
        cached = self._party
        if cached is None or cached[0] is not party:
            weights = canonical(sorted(party.graded.weights.items())).encode()
            conditions = canonical([[c.term, c.order, c.disclosable]
                                    for c in party.conditions]).encode()
            cached = self._party = (party, weights, conditions)
        pepper = bytes.fromhex(salt)
        return (hashlib.sha256(pepper + cached[1]).hexdigest(),
                hashlib.sha256(pepper + cached[2]).hexdigest())

    def annotated(self, record: NegotiationRecord) -> None:
        """The Mission Controller's action on a stored record, as a record of its own."""
        if record.action is not None:
            self.store.append("action", {"action": str(record.action)}, session=record.id)

    def round(self, round_json: JsonView, hold: Hold, grant: bytes | None = None) -> None:
        """A hold of a k-party round began or ended: the round (order, reasons, pairs) and
        the resource's grant it rests on (fencing number, interval), as the robot saw them.

        The pairs' own co-signed outcomes are kept as for any negotiation (each pair is
        a bilateral session).
        """
        body: JsonView = {"round": round_json, "hold": hold.to_json()}
        if grant is not None:
            body["grant"] = grant.hex()  # the resource's signed frame: anyone can check it
        self.store.append("round", body, session=str(round_json.get("id")))

    def forgot(self) -> None:
        """"Delete everything": the records file is emptied for real (``RecordStore.purge``)."""
        self.store.purge()

    def restore(self, keep: int) -> list[NegotiationRecord]:
        """The last ``keep`` negotiations of the file, with their actions, oldest first."""
        found: dict[str, NegotiationRecord] = {}
        for link in self.store.links(kind="negotiation", last=keep):
            try:
                data = dict(link.data()["record"])
                data["transcript"] = record_transcript(data)
                found[str(link.session)] = NegotiationRecord.from_json(data)
            except (ValueError, KeyError, TypeError):
                _log.warning("records file %s: record %d is not a negotiation record",
                             self.store.path, link.seq)
        for link in self.store.links(kind="action", last=keep):
            if link.session in found:
                try:
                    action = Action(link.data()["action"])
                except (ValueError, KeyError):
                    continue
                found[link.session] = found[link.session].with_action(action)
        return list(found.values())

    # -- co-signing -------------------------------------------------------------------

    def _proof(self, session: str, proof: Proof, parts: JsonView) -> None:
        # the same body in both robots' files: the proof and the digest's parts
        self.store.append("outcome", {"proof": proof.to_json(), "parts": parts},
                          session=session)

    def _unconfirmed(self, session: str, reason: str) -> None:
        _log.info("negotiation %s: the outcome is not co-signed (%s)", session, reason)
        self.store.append("unconfirmed", {"reason": reason}, session=session)

    def proof(self, session: str) -> JsonView | None:
        """The co-signed outcome of ``session`` (``GET /negotiations/{id}/proof``)."""
        for link in reversed(self.store.links(session=session)):
            if link.kind == "outcome":
                return dict(link.data()["proof"])
            if link.kind == "unconfirmed":
                return {"unconfirmed": link.data().get("reason")}
        return None


def records_at(path: Path | None, *, name: str, ontologies: Sequence[str],
                 identity: Identity | None, trust: TrustStore | None,
                 transport: Any,  # Any: as AgentRecords' transport
                 keep_days: float | None = None) -> AgentRecords:
    """A robot's records at ``path`` (SQLite; ``None``: in memory), signed with its identity.

    With an identity, a trust store and a ``transport`` (Any: as ``AgentRecords``) the
    robot co-signs its outcomes with its peers; a standalone agent (``robethichor agent``)
    and each robot of an ``AgentHost`` open their records here, so both keep the same.
    """
    store = RecordStore(MEMORY if path is None else path, robot=name,
                        sign=None if identity is None else identity.sign, keep_days=keep_days)
    cosign = identity is not None and trust is not None and transport is not None
    return AgentRecords(store, name=name, ontologies=ontologies,
                        transport=transport if cosign else None,
                        identity=identity if cosign else None, trust=trust)
