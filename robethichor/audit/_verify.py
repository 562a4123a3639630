"""Checking a records file as a third party: every signature, the chain and the checkpoints.

``verify`` reads the file without changing it and returns every problem in
chain order, each naming its record; ``robethichor audit verify`` prints the
first (the first broken link) and exits 1. What it checks, per record:

* its hash covers its columns and the robot's name (an edited field, or two
  records whose sequence numbers were swapped, no longer match);
* its ``prev`` is the hash of the record before it, and the numbers run on
  without a gap (a deleted record breaks the link after it);
* the robot's signature on the hash verifies with a key of the trust folder
  (a signature moved from another record does not);
* an outcome record's statement carries both robots' valid signatures, its
  transcript digest is made of the parts kept beside it, and this robot's own
  record of that negotiation (its salt, its disclosures, its turns) gives
  this robot's part: the robot's own view checks against what both signed;
* a round's hold carries the resource's grant, signed by the resource, to this
  robot, with the hold's fencing number;
* a chain that does not start at record 1 is covered by a checkpoint naming
  the last deleted record and its hash (retention deletes from the old end).

What a chain cannot show by itself is a cut at the newest end: the peer's
copy of each co-signed outcome (which names the session) is the outside
witness for that (docs/audit.md).
"""

from __future__ import annotations

import sqlite3
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from robethichor._errors import InputError
from robethichor.negotiation import Grant
from robethichor.transport import TrustStore, open_frame

from ._chain import GENESIS, Link, link_hash, signed_bytes
from ._outcome import (
    Proof,
    own_disclosures,
    record_transcript,
    salted,
    skeleton_digest,
    transcript_digest,
)
from ._store import MIGRATIONS

__all__ = ["Problem", "Verdict", "read_file", "verify"]


@dataclass(frozen=True)
class Problem:
    seq: int | None
    what: str

    def __str__(self) -> str:
        return self.what if self.seq is None else f"record {self.seq}: {self.what}"


@dataclass
class Verdict:
    robot: str | None
    records: int = 0
    outcomes: int = 0
    unconfirmed: int = 0
    checkpoints: int = 0
    problems: list[Problem] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


def read_file(path: Path) -> tuple[str | None, list[Link]]:
    """The robot's name and every record of the file, without changing the file."""
    if not Path(path).is_file():
        raise InputError("no such records file", source=path)
    try:
        db = sqlite3.connect(f"file:{Path(path).resolve()}?mode=ro", uri=True)
        try:
            version = db.execute("PRAGMA user_version").fetchone()[0]
            if version != len(MIGRATIONS):
                raise InputError(f"not a records file of schema {len(MIGRATIONS)} "
                                 f"(user_version {version})", source=path)
            found = db.execute("SELECT value FROM meta WHERE key = 'robot'").fetchone()
            rows = db.execute("SELECT * FROM records ORDER BY seq").fetchall()
        finally:
            db.close()
    except sqlite3.DatabaseError as error:
        raise InputError(f"not a records file ({error})", source=path) from None
    return (None if found is None else str(found[0])), [Link(*row) for row in rows]


def verify(path: Path, trust: TrustStore) -> Verdict:
    """Every problem of the records file at ``path`` (see the module docstring)."""
    robot, links = read_file(path)
    verdict = Verdict(robot=robot, records=len(links))
    problems = verdict.problems
    if robot is None:
        problems.append(Problem(None, "the file names no robot"))
        return verdict
    if robot not in trust:
        problems.append(Problem(None, f"robot {robot} is not in the trust folder"))
    checkpoints: dict[int, str] = {}
    negotiations: dict[str, dict[str, Any]] = {}
    previous: Link | None = None
    for link in links:
        problems.extend(Problem(link.seq, what) for what in _check_link(robot, link, trust))
        if previous is not None:
            if link.seq != previous.seq + 1:
                problems.append(Problem(link.seq, f"records {previous.seq + 1} to "
                                        f"{link.seq - 1} are missing"))
            elif link.prev != previous.hash:
                problems.append(Problem(link.seq, f"its link to record {previous.seq} is "
                                        "broken (prev is not that record's hash)"))
        try:
            data = link.data()
        except ValueError:
            problems.append(Problem(link.seq, "its body is not JSON"))
            data = {}
        if link.kind == "checkpoint":
            verdict.checkpoints += 1
            if isinstance(data.get("through"), int) and isinstance(data.get("hash"), str):
                checkpoints[data["through"]] = data["hash"]
            else:
                problems.append(Problem(link.seq, "a checkpoint without through/hash"))
        elif link.kind == "unconfirmed":
            verdict.unconfirmed += 1
        elif link.kind == "round" and "grant" in data:
            problems.extend(Problem(link.seq, what) for what in _check_grant(robot, data, trust))
        elif link.kind == "negotiation" and link.session is not None:
            negotiations[link.session] = data
        elif link.kind == "outcome":
            verdict.outcomes += 1
            problems.extend(Problem(link.seq, what) for what in _check_outcome(robot, link,
                                                                            data, trust))
            own = negotiations.get(str(link.session))
            if own is not None:
                problems.extend(Problem(link.seq, what)
                                for what in _check_own(robot, own, data))
        previous = link
    if links:
        first = links[0]
        if first.seq == 1:
            if first.prev != GENESIS:
                problems.append(Problem(1, "the first record does not start the chain"))
        elif checkpoints.get(first.seq - 1) != first.prev:
            problems.append(Problem(first.seq, f"records 1 to {first.seq - 1} are missing "
                                    "and no checkpoint covers them"))
    problems.sort(key=lambda p: -1 if p.seq is None else p.seq)
    return verdict


def _check_link(robot: str, link: Link, trust: TrustStore) -> list[str]:
    found = []
    expected = link_hash(robot, link.seq, link.kind, link.session, link.recorded_at,
                         link.prev, link.body)
    if expected != link.hash:
        found.append(f"its content does not match its hash (a field was changed: kind "
                     f"{link.kind!r}, session {link.session!r})")
    if link.signature is None:
        found.append("it is not signed")
        return found
    try:
        signature = bytes.fromhex(link.signature)
        data = signed_bytes(link.hash)
    except ValueError:
        return [*found, "its signature or hash is not hex"]
    if robot in trust and not trust.verify(robot, signature, data):
        found.append(f"{robot}'s signature does not verify")
    return found


def _check_outcome(robot: str, link: Link, data: dict[str, Any], trust: TrustStore) -> list[str]:
    try:
        proof = Proof.from_json(data.get("proof"))
    except ValueError:
        return ["an outcome record without a proof"]
    found = list(proof.problems(trust))
    if robot not in proof.robots():
        found.append(f"the outcome is not one of {robot}'s")
    if proof.statement.get("session") != link.session:
        found.append("the outcome's session is not the record's")
    parts = data.get("parts")
    if not isinstance(parts, dict):
        return [*found, "an outcome record without the parts of its transcript digest"]
    try:
        made = transcript_digest(parts["skeleton"], parts["disclosures"])
    except (KeyError, TypeError, ValueError):
        return [*found, "an outcome record without the parts of its transcript digest"]
    if made != proof.statement.get("transcript"):
        found.append("the outcome's transcript digest is not made of the parts beside it")
    return found


def _check_grant(robot: str, data: dict[str, Any], trust: TrustStore) -> list[str]:
    """A round's hold rests on a grant the resource signed, to this robot, with its fencing."""
    try:
        statement = open_frame(bytes.fromhex(data["grant"]), trust)
        fencing = data["hold"]["fencing"]
    except (KeyError, TypeError, ValueError):
        return ["a round record with an unreadable grant"]
    if not isinstance(statement, Grant):
        return [f"the resource's grant does not verify ({statement})"]
    if statement.holder != robot or statement.fencing != fencing:
        return ["the grant is not this hold's (holder or fencing number differs)"]
    return []


def _check_own(robot: str, negotiation: dict[str, Any], outcome: dict[str, Any]) -> list[str]:
    """Whether the robot's own record gives its part of the co-signed transcript digest."""
    try:
        audit, record = negotiation["audit"], negotiation["record"]
        parts = outcome["parts"]
        transcript = record_transcript(record)
        mine = salted(audit["salt"], own_disclosures(transcript))
        agree = (mine == audit["disclosures"] == parts["disclosures"][robot]
                 and skeleton_digest(transcript) == audit["skeleton"] == parts["skeleton"])
    except (KeyError, TypeError, ValueError, AttributeError):
        return ["the negotiation's audit part or the outcome's parts are missing"]
    if not agree:
        return [f"{robot}'s own record of the negotiation does not give its part of the "
                "co-signed transcript digest"]
    return []
