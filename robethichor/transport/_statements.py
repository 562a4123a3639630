"""Signed statements: the one frame codec of requests, proofs, rosters, orders and grants.

A bilateral session's MAC convinces its two ends only. A resource must be
convinced by a loser's concession that the winner forwards, and every robot
by the resource's grant, so these frames are signed with the authors'
long-term Ed25519 identities (the ones of ``robethichor identity new`` and
the ``--trust`` folder) and anyone holding the trust folder can check them.

Frame (laid out by the one codec, ``_frames``): ``b"G" + n (u8) + n
signatures (64 bytes each) + body``, where the body is compact JSON, one
list per statement (``[kind, fields...]``), and every signature covers
``b"robethichor-statement-v1\\n" + body``. The prefix
keeps a statement signature from ever passing for a HELLO signature (a HELLO
body is a JSON object, so it starts with ``{``) and back. The signers and
their order are fixed by the statement's kind
(``robethichor.negotiation.signers``): a frame opens only if each of them is
in the trust folder and signed it.

Decoding never raises: ``open_frame`` returns the checked statement or the
``DropReason`` to count. The size cap is applied before parsing. What it
cannot check (a replay, a round that is over) is the state machine's job.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from typing import Any  # JSON payloads as json.loads gives them, checked in _wire

from robethichor.negotiation import (
    Accept,
    Agreement,
    Basis,
    Done,
    Grant,
    Order,
    PairOutcome,
    Release,
    Request,
    Roster,
    Statement,
    signers,
)

from ._auth import Identity, TrustStore
from ._frames import SIGNATURE_BYTES, FrameKind, join_frame, split_frame
from ._wire import MAX_ENVELOPE_BYTES, DropReason, valid_name

__all__ = ["STATEMENT_FRAME", "open_frame", "resource_alive_key", "resource_inbox",
           "resource_outbox", "seal", "signed_data", "statement_body", "statement_signature"]

STATEMENT_FRAME = int(FrameKind.STATEMENT)
_STATEMENTS = frozenset({FrameKind.STATEMENT})
_CONTEXT = b"robethichor-statement-v1\n"
_MAX_INT = 2**63 - 1
_MAX_MEMBERS = 256

_ENCODER = json.JSONEncoder(separators=(",", ":"), ensure_ascii=False, allow_nan=False)

_KIND = {Request: "request", Roster: "roster", Accept: "accept", Agreement: "agreement",
         Order: "order", Grant: "grant", Release: "release", Done: "done"}


def _fields(st: Statement) -> list[Any]:
    if isinstance(st, Request):
        return [st.resource, st.robot, st.seq]
    if isinstance(st, Roster):
        return [st.resource, st.round, [list(m) for m in st.members], st.deadline]
    if isinstance(st, Accept | Agreement):
        return [st.resource, st.round, st.winner, st.loser, st.rounds, st.starter]
    if isinstance(st, Order):
        return [st.resource, st.round, [list(m) for m in st.members],
                [[e.first, e.second, str(e.basis), e.rounds, e.starter] for e in st.outcomes],
                list(st.order)]
    if isinstance(st, Grant):
        return [st.resource, st.round, st.holder, st.fencing, st.seq, st.lease]
    if isinstance(st, Done):
        return [st.resource, st.round, st.robot, list(st.peers)]
    return [st.resource, st.robot, st.fencing, st.seq]


def statement_body(statement: Statement) -> bytes:
    """The statement's body bytes (what a frame carries after its signatures)."""
    return _ENCODER.encode([_KIND[type(statement)], *_fields(statement)]).encode()


def signed_data(statement: Statement) -> bytes:
    """The bytes every signature on ``statement`` covers (the context prefix and the body)."""
    return _CONTEXT + statement_body(statement)


def statement_signature(statement: Statement, identity: Identity) -> bytes:
    """``identity``'s signature on ``statement``: one robot's half of a co-signed ``Agreement``."""
    return identity.sign(_CONTEXT + statement_body(statement))


def seal(statement: Statement, *signatures: Identity | bytes) -> bytes:
    """The frame of ``statement``, signed by each of its signers in order.

    Each argument is an ``Identity`` (it signs now, and must be the expected
    signer) or a signature made earlier with ``statement_signature``.
    """
    expected = signers(statement)
    if len(signatures) != len(expected):
        raise ValueError(f"{type(statement).__name__} needs {len(expected)} signature(s): "
                         f"{', '.join(expected)}")
    body = statement_body(statement)
    parts = []
    for who, given in zip(expected, signatures, strict=True):
        if isinstance(given, Identity):
            if given.name != who:
                raise ValueError(f"{type(statement).__name__} must be signed by {who!r}, "
                                 f"not {given.name!r}")
            given = given.sign(_CONTEXT + body)
        if len(given) != SIGNATURE_BYTES:
            raise ValueError("a signature is 64 bytes")
        parts.append(bytes(given))
    return join_frame(FrameKind.STATEMENT, b"".join(parts), body)


def open_frame(frame: bytes, trust: TrustStore, *,
               max_size: int = MAX_ENVELOPE_BYTES) -> Statement | DropReason:
    """The statement in ``frame`` if every signer it needs is trusted and signed it."""
    split = split_frame(frame, _STATEMENTS, max_size=max_size)
    if isinstance(split, DropReason):
        # A frame of another kind is no statement at all (not a missing proof).
        return DropReason.MALFORMED if split is DropReason.UNAUTHENTICATED else split
    statement = _decode(split.body)
    if statement is None:
        return DropReason.MALFORMED
    needed = signers(statement)
    signatures = split.signatures()
    if len(needed) != len(signatures):
        return DropReason.MALFORMED
    data = _CONTEXT + split.body
    for who, signature in zip(needed, signatures, strict=True):
        if who not in trust:
            return DropReason.UNTRUSTED
        if not trust.verify(who, signature, data):
            return DropReason.UNAUTHENTICATED
    return statement


# -- where statements travel on Zenoh (the routers' ACL grants each name its own keys) -----

_RESOURCE = "robethichor/resource"


def resource_inbox(resource: str, robot: str) -> str:
    """Where ``robot`` puts its statements for ``resource`` (requests, proofs, releases)."""
    return f"{_RESOURCE}/{resource}/in/{robot}"


def resource_outbox(resource: str, robot: str | None = None) -> str:
    """Where ``resource`` puts what it says to every robot, or to ``robot`` alone (a grant)."""
    return f"{_RESOURCE}/{resource}/out" + ("" if robot is None else f"/{robot}")


def resource_alive_key(resource: str, name: str) -> str:
    """A liveliness token at ``resource`` in ``name``'s own name: it decides nothing."""
    return f"{_RESOURCE}/{resource}/alive/{name}"


# -- decoding: every field checked for type and range ---------------------------------


def _name(value: object) -> str:
    if not (isinstance(value, str) and valid_name(value)):
        raise ValueError
    return value


def _int(value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= _MAX_INT:
        raise ValueError
    return value


def _seconds(value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) \
            or not math.isfinite(value) or value < 0:
        raise ValueError
    return float(value)


def _members(value: object) -> tuple[tuple[str, float], ...]:
    if not isinstance(value, list) or not 0 < len(value) <= _MAX_MEMBERS:
        raise ValueError
    members = []
    for item in value:
        if not isinstance(item, list) or len(item) != 2:
            raise ValueError
        members.append((_name(item[0]), _seconds(item[1])))
    if len({m[0] for m in members}) != len(members):
        raise ValueError
    return tuple(members)


def _peers(value: object) -> tuple[str, ...]:
    if not isinstance(value, list) or len(value) > _MAX_MEMBERS:
        raise ValueError
    peers = tuple(_name(v) for v in value)
    if len(set(peers)) != len(peers):
        raise ValueError
    return peers


def _outcome(value: object, names: set[str]) -> PairOutcome:
    if not isinstance(value, list) or len(value) != 5:
        raise ValueError
    first, second, basis, rounds, starter = value
    edge = PairOutcome(_name(first), _name(second), Basis(basis), _int(rounds), _name(starter))
    if not {edge.first, edge.second} <= names or edge.first == edge.second \
            or edge.starter not in (edge.first, edge.second):
        raise ValueError
    return edge


def _order(fields: list[Any]) -> Order:
    resource, round_id, members, outcomes, order = fields
    members = _members(members)
    names = {m[0] for m in members}
    if not isinstance(outcomes, list) or not isinstance(order, list):
        raise ValueError
    edges = tuple(_outcome(e, names) for e in outcomes)
    ranked = tuple(_name(n) for n in order)
    if sorted(ranked) != sorted(names):
        raise ValueError
    return Order(_name(resource), _name(round_id), members, edges, ranked)


_DECODERS: dict[str, tuple[int, Callable[[list[Any]], Statement]]] = {
    "request": (3, lambda f: Request(_name(f[0]), _name(f[1]), _int(f[2]))),
    "roster": (4, lambda f: Roster(_name(f[0]), _name(f[1]), _members(f[2]), _seconds(f[3]))),
    "accept": (6, lambda f: Accept(_name(f[0]), _name(f[1]), _name(f[2]), _name(f[3]),
                                   _int(f[4]), _name(f[5]))),
    "agreement": (6, lambda f: Agreement(_name(f[0]), _name(f[1]), _name(f[2]), _name(f[3]),
                                     _int(f[4]), _name(f[5]))),
    "order": (5, _order),
    "grant": (6, lambda f: Grant(_name(f[0]), _name(f[1]), _name(f[2]), _int(f[3]),
                                 _int(f[4]), _seconds(f[5]))),
    "release": (4, lambda f: Release(_name(f[0]), _name(f[1]), _int(f[2]), _int(f[3]))),
    "done": (4, lambda f: Done(_name(f[0]), _name(f[1]), _name(f[2]), _peers(f[3]))),
}


def _decode(body: bytes) -> Statement | None:
    try:
        obj = json.loads(body)
        if not isinstance(obj, list) or not obj or not isinstance(obj[0], str):
            return None
        arity, build = _DECODERS[obj[0]]
        if len(obj) != 1 + arity:
            return None
        statement = build(obj[1:])
    except (ValueError, TypeError, KeyError, RecursionError):
        return None
    if isinstance(statement, Accept | Agreement) and statement.winner == statement.loser:
        return None
    return statement
