"""The outcome statement both robots sign at the end of a negotiation.

Each robot knows half of what the statement says: its own ontology versions,
its own disclosures, its own decision. So each first states its ``Half``
(signed, sent to the peer), and each builds the same statement from the two
halves (``build``): session id, both names, both robots' ontology versions,
the tasks, the winner, the rounds, each robot's decision and the digest of
the full transcript. Both sign those same bytes; the ``Proof`` (statement
and both signatures) is then byte-identical in the two robots' records.

The transcript digest binds the whole exchange without showing a condition:
it is the SHA-256 of the turns both sides saw (number, sender, kind, offer
size: the ``skeleton``) and of each robot's own disclosures, salted with a
random value only that robot keeps (so nobody can guess conditions from the
digest by trying the domain's few terms). A robot's record holds its salt
and its disclosures, so its own part can be checked against the co-signed
statement; the statement itself verifies without any condition.

What the peer cannot check at the time: that the other's disclosure digest
matches the terms it received (it keeps no peer term after the session).
Two halves that disagree on anything both sides saw (tasks, rounds, the
skeleton, who won) build no statement: ``build`` names the difference.
"""

from __future__ import annotations

import hashlib
import operator
import secrets
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from robethichor._json import JsonObject, JsonOut
from robethichor.transport import Identity, TrustStore, valid_name

from ._chain import canonical

__all__ = ["Half", "Mismatch", "Proof", "build", "compact_turns", "expand_turns", "new_salt",
           "own_disclosures", "parts", "record_transcript", "salted", "skeleton_digest",
           "transcript_digest"]

_STATEMENT = b"robethichor-outcome-v1\n"
_HALF = b"robethichor-outcome-half-v1\n"
_ROLES = ("initiator", "responder")


def new_salt() -> str:
    return secrets.token_hex(16)


def salted(salt: str, data: object) -> str:
    """The hex SHA-256 of ``salt`` and ``data``'s canonical JSON."""
    return hashlib.sha256(bytes.fromhex(salt) + canonical(data).encode()).hexdigest()


_SKELETON = operator.itemgetter("turn", "sender", "kind", "offer_size")


def skeleton_digest(transcript: Sequence[Mapping[str, JsonOut]]) -> str:
    """The digest of the turns both robots saw: number, sender, kind, offer size."""
    try:
        turns: list[Any] = list(map(_SKELETON, transcript))  # in C: 202 turns at n = 100
    except (KeyError, TypeError):
        turns = [[e.get("turn"), e.get("sender"), e.get("kind"), e.get("offer_size")]
                 for e in transcript]
    return hashlib.sha256(canonical(["robethichor-skeleton-v1", turns]).encode()).hexdigest()


def compact_turns(transcript: Sequence[Mapping[str, JsonOut]]) -> JsonObject:
    """A transcript as columns: the keys once, then one list of values per turn.

    How a records file keeps a robot's transcript: an n = 100 negotiation has
    202 turns of nine keys each, and writing the keys once halves the record
    and the time to write it. A turn whose keys differ stays a JSON object.
    """
    keys: list[str] = list(transcript[0]) if transcript else []
    if len(keys) > 1 and all(len(entry) == len(keys) for entry in transcript):
        try:
            return {"keys": keys, "rows": list(map(operator.itemgetter(*keys), transcript))}
        except KeyError:
            pass  # some turn has other keys: each turn on its own below
    rows: list[Any] = [[entry[k] for k in keys] if list(entry) == keys else dict(entry)
                       for entry in transcript]
    return {"keys": keys, "rows": rows}


def expand_turns(columns: Mapping[str, Any]) -> list[dict[str, Any]]:  # Any: a record read
    """The transcript ``compact_turns`` wrote, as the records ``GET /negotiations/{id}`` shows."""
    keys = list(columns.get("keys", ()))
    return [dict(zip(keys, row, strict=True)) if isinstance(row, list) else dict(row)
            for row in columns.get("rows", ())]


def record_transcript(record: Mapping[str, Any]) -> list[dict[str, Any]]:  # Any: as expand_turns
    """The transcript of a stored negotiation record (``turns``, or a plain ``transcript``)."""
    if "turns" in record:
        return expand_turns(record["turns"])
    return list(record.get("transcript", ()))


def own_disclosures(transcript: Sequence[Mapping[str, Any]]) -> list[list[Any]]:  # Any: as above
    """A robot's own offers in a record's transcript: turn and the terms it added."""
    return [[e.get("turn"), list(e.get("disclosed", ()))] for e in transcript
            if e.get("from") == "me" and e.get("kind") == "offer"]


class Mismatch(ValueError):
    """Two halves that cannot make one statement (the message names the field)."""


@dataclass(frozen=True)
class Half:
    """What one robot says of a finished session (see the module docstring)."""

    session: str
    robot: str
    peer: str
    role: str
    outcome: str | None
    decision: str
    rounds: int
    tasks: tuple[str, ...]
    ontologies: tuple[str, ...]
    skeleton: str
    disclosures: str

    def to_json(self) -> JsonObject:
        return {"session": self.session, "robot": self.robot, "peer": self.peer,
                "role": self.role, "outcome": self.outcome, "decision": self.decision,
                "rounds": self.rounds, "tasks": list(self.tasks),
                "ontologies": list(self.ontologies), "skeleton": self.skeleton,
                "disclosures": self.disclosures}

    @classmethod
    def from_json(cls, data: object) -> Half:
        """A half from the wire; ``ValueError`` for anything malformed."""
        if not isinstance(data, dict):
            raise ValueError("not an object")
        text = (str,)
        fields = {
            "session": text, "robot": text, "peer": text, "role": text,
            "outcome": (str, type(None)), "decision": text, "rounds": (int,),
            "tasks": (list,), "ontologies": (list,), "skeleton": text, "disclosures": text,
        }
        if set(data) != set(fields):
            raise ValueError("unexpected fields")
        for key, kinds in fields.items():
            if not isinstance(data[key], kinds) or isinstance(data[key], bool):
                raise ValueError(key)
        if not (valid_name(data["robot"]) and valid_name(data["peer"])) \
                or data["role"] not in _ROLES or data["decision"] not in ("proceed", "wait") \
                or not 0 <= data["rounds"] < 2**31 or len(data["session"]) > 128:
            raise ValueError("out of range")
        lists = data["tasks"] + data["ontologies"]
        if len(lists) > 512 or not all(isinstance(v, str) and len(v) <= 2048 for v in lists):
            raise ValueError("lists")
        return cls(data["session"], data["robot"], data["peer"], data["role"],
                   data["outcome"], data["decision"], data["rounds"], tuple(data["tasks"]),
                   tuple(data["ontologies"]), data["skeleton"], data["disclosures"])

    def body(self) -> bytes:
        return canonical(self.to_json()).encode()

    def sign(self, identity: Identity) -> bytes:
        return identity.sign(_HALF + self.body())

    def verify(self, trust: TrustStore, signature: bytes) -> bool:
        return trust.verify(self.robot, signature, _HALF + self.body())


def parts(mine: Half, theirs: Half) -> JsonObject:
    """What the transcript digest is made of: the skeleton and each robot's disclosure digest.

    Both robots hold both halves, so both keep these same parts beside the
    proof; a robot's own record (its salt, its disclosures) then checks
    against them (``_verify``).
    """
    return {"skeleton": mine.skeleton,
            "disclosures": {mine.robot: mine.disclosures, theirs.robot: theirs.disclosures}}


def transcript_digest(skeleton: str, disclosures: Mapping[str, str]) -> str:
    """The digest of the full transcript the outcome statement carries."""
    return hashlib.sha256(canonical(
        ["robethichor-transcript-v1", skeleton, dict(disclosures)]).encode()).hexdigest()


_WINNER = {("winner", "loser"): 0, ("loser", "winner"): 1}


def build(mine: Half, theirs: Half) -> JsonObject:
    """The outcome statement of two agreeing halves; ``Mismatch`` names what differs."""
    if (mine.session, mine.robot, mine.peer) != (theirs.session, theirs.peer, theirs.robot):
        raise Mismatch("the halves are not of one session between these two robots")
    for name in ("tasks", "rounds", "skeleton"):
        if getattr(mine, name) != getattr(theirs, name):
            raise Mismatch(f"the robots disagree on {name}")
    if {mine.role, theirs.role} != set(_ROLES):
        raise Mismatch("the robots disagree on roles")
    first, second = (mine, theirs) if mine.role == "initiator" else (theirs, mine)
    pair = (first.outcome, second.outcome)
    if pair in _WINNER:
        winner: str | None = (first, second)[_WINNER[pair]].robot
    elif first.outcome == second.outcome and first.outcome in ("no-agreement", None):
        winner = None
    else:
        raise Mismatch(f"the robots disagree on the outcome ({pair[0]} against {pair[1]})")
    transcript = transcript_digest(
        first.skeleton, {first.robot: first.disclosures, second.robot: second.disclosures})
    return {
        "statement": "robethichor-outcome-v1",
        "session": first.session,
        "initiator": first.robot,
        "responder": second.robot,
        "ontologies": {first.robot: list(first.ontologies),
                       second.robot: list(second.ontologies)},
        "tasks": list(first.tasks),
        "winner": winner,
        "rounds": first.rounds,
        "decision": {first.robot: first.decision, second.robot: second.decision},
        "transcript": transcript,
    }


@dataclass(frozen=True)
class Proof:
    """An outcome statement and the two robots' signatures on its canonical bytes."""

    statement: JsonObject
    signatures: dict[str, str]

    @staticmethod
    def signed_bytes(statement: Mapping[str, JsonOut]) -> bytes:
        return _STATEMENT + canonical(dict(statement)).encode()

    @staticmethod
    def signature(statement: Mapping[str, JsonOut], identity: Identity) -> bytes:
        return identity.sign(Proof.signed_bytes(statement))

    def robots(self) -> tuple[str, str]:
        return str(self.statement.get("initiator")), str(self.statement.get("responder"))

    def to_json(self) -> JsonObject:
        return {"statement": self.statement, "signatures": dict(self.signatures)}

    def text(self) -> str:
        """The proof's one canonical text (the same bytes in both robots' records)."""
        return canonical(self.to_json())

    @classmethod
    def from_json(cls, data: object) -> Proof:
        if not isinstance(data, dict) or not isinstance(data.get("statement"), dict) \
                or not isinstance(data.get("signatures"), dict):
            raise ValueError("not a proof")
        return cls(data["statement"], {str(k): str(v) for k, v in data["signatures"].items()})

    def problems(self, trust: TrustStore) -> list[str]:
        """What is wrong with the signatures (empty when both robots signed it)."""
        found = []
        signed = self.signed_bytes(self.statement)
        robots = self.robots()
        if set(self.signatures) != set(robots):
            return [f"signed by {sorted(self.signatures)}, not by {sorted(robots)}"]
        for robot in robots:
            if robot not in trust:
                found.append(f"{robot} is not in the trust folder")
                continue
            try:
                signature = bytes.fromhex(self.signatures[robot])
            except ValueError:
                signature = b""
            if not trust.verify(robot, signature, signed):
                found.append(f"{robot}'s signature on the outcome does not verify")
        return found
