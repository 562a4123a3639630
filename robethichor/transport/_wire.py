"""The envelope that carries one session message between two agents, and its byte format.

Everything a robot receives from the network is untrusted: another agent may be
buggy, a third agent may talk on the wrong key, a link may deliver garbage. So
decoding never raises; it returns either an :class:`Envelope` whose every field
has been checked for type and range, or the :class:`DropReason` the caller
counts. The size cap is applied to the raw bytes *before* parsing, so an
oversized message costs no JSON work.

The format is compact JSON (one object, short keys, no whitespace)::

    {"v": 1, "s": session, "f": sender, "t": receiver, "n": seq, "k": kind, "p": {...}}

JSON rather than a binary format because it needs no extra dependency, a turn is
a few hundred bytes at most, and a human can read a captured message. Payloads
per kind:

* ``hello``  — from the initiator ``{"a": arrival, "c": commitment, "T": [task
  IRIs], "q": previous session id or "", "w": creation time (wall clock), "e":
  ephemeral X25519 key, "k": [resource, round] when the session is one pair of a
  resource's round}``; from the
  responder ``{"a": arrival, "x": nonce, "h": sha256 of the HELLO answered,
  "b": the initiator's arrival as bounded by the responder, "e": ephemeral key,
  "r": refusal reason (only when refusing)}`` (hex strings; no ``e`` in
  ``--insecure`` mode); either side adds ``"tk": 1`` when it takes the ticket
  frames of ``_admission`` (a robot of an earlier release does not, and is
  never sent one);
* ``reveal`` — ``{"x": nonce, "b": the responder's bounded arrival}`` (the
  initiator opens its commitment and confirms the key);
* ``offer``  — ``{"d": [added condition IRIs...], "z": size}``;
* ``empty``, ``quit``, ``accept`` — ``{"z": size}`` or ``{}``; an ``accept`` in a
  round's session also ``"g"``: the loser's Ed25519 signature (hex) on its
  ``Accept`` statement, the proof the resource takes (docs/fleet.md).

Only what the protocol discloses crosses the wire: offered conditions, never
profiles, grades or the graded set.

Turns (the four protocol kinds) of an authenticated session travel in a
compact binary body instead (``encode_turn``), because they are almost every
message and JSON encoding, decoding and checking them was most of a turn's
cost on the receiving robot::

    seq (u32) | kind (u8: 1 offer, 2 empty, 3 quit, 4 accept) | size (u32)
    | term count (u16) | term lengths (u16 each) | the terms, UTF-8
    [| the loser's 64-byte signature: an accept in a round's session only]

big-endian. It names no session, sender or receiver: the MAC binds them
(``turn_prefix``), and the receiver fills in its own view of them. A turn
that does not fit (a sequence number or size beyond 2**32) goes as JSON.
"""

from __future__ import annotations

import functools
import json
import math
import re
import struct
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any  # JSON payloads as json.loads gives them, checked in _wire

__all__ = [
    "MAX_ENVELOPE_BYTES",
    "MAX_TASKS",
    "DropReason",
    "Envelope",
    "WireKind",
    "decode",
    "PROOF_BYTES",
    "decode_turn",
    "encode",
    "encode_turn",
    "turn_proof",
    "encode_after",
    "encode_fields",
    "envelope_head",
    "turn_prefix",
    "valid_name",
]

#: Default hard cap on one encoded envelope. An offer carries only the newly
#: added conditions (a few IRIs); 64 KiB leaves room for a batch strategy that
#: discloses hundreds at once while keeping a hostile peer from making us parse
#: megabytes.
MAX_ENVELOPE_BYTES = 64 * 1024

_VERSION = 1
_NAME = re.compile(r"[A-Za-z0-9_.\-]{1,64}")
_HEX64 = re.compile(r"[0-9a-f]{64}")
_MAX_TERM = 2048
_MAX_REASON = 300
#: Most contended tasks one negotiation may name.
MAX_TASKS = 64
#: How many (ontology, version) pairs a HELLO may name (docs/interop.md).
MAX_ONTOLOGIES = 64


_ENCODER = json.JSONEncoder(separators=(",", ":"), ensure_ascii=False, allow_nan=False)


class WireKind(StrEnum):
    """Kinds of envelope: the handshake's two, then the protocol's four (``Kind``)."""

    HELLO = "hello"
    REVEAL = "reveal"
    OFFER = "offer"
    EMPTY = "empty"
    QUIT = "quit"
    ACCEPT = "accept"


class DropReason(StrEnum):
    """Why an incoming message was dropped; the session counts each reason."""

    MALFORMED = "malformed"
    OVERSIZED = "oversized"
    UNKNOWN_KIND = "unknown-kind"
    WRONG_SESSION = "wrong-session"
    THIRD_PARTY = "third-party"
    OUT_OF_TURN = "out-of-turn"
    INVALID = "invalid"
    DUPLICATE = "duplicate"
    LATE = "late"
    BAD_HANDSHAKE = "bad-handshake"
    UNAUTHENTICATED = "unauthenticated"
    UNTRUSTED = "untrusted"
    UNKNOWN_SESSION = "unknown-session"
    REPLAY = "replay"
    RATE_LIMITED = "rate-limited"
    SUPERSEDED = "superseded"
    BUSY = "busy"


@dataclass(frozen=True, slots=True)
class Envelope:
    """One message on the wire: who to whom, in which session, which turn, what.

    ``seq`` is the protocol turn for the four protocol kinds (the starter's
    first offer is 1) and 0 for the handshake.
    """

    session: str
    sender: str
    receiver: str
    seq: int
    kind: WireKind
    payload: dict[str, Any] = field(default_factory=dict)  # Any: a peer's JSON, checked
    #: The bytes that carried (or will carry) it: signed, MAC'd or bare. Not
    #: part of equality, so a decoded envelope equals the one that was sent.
    data: bytes = field(default=b"", compare=False, repr=False)


@functools.lru_cache(maxsize=4096)
def _valid_text(name: str) -> bool:
    return _NAME.fullmatch(name) is not None


_KINDS = {kind.value: kind for kind in WireKind}


def valid_name(name: str) -> bool:
    """Whether ``name`` may be an agent name or session id.

    The characters are restricted so that a name can be spliced into a Zenoh
    key expression (no ``/``, ``*``, ``$``, ``#`` or ``?``).
    """
    return isinstance(name, str) and len(name) <= 64 and _valid_text(name)


def encode(env: Envelope) -> bytes:
    """Compact JSON bytes for ``env``."""
    return encode_fields(env.session, env.sender, env.receiver, env.seq, env.kind, env.payload)


def encode_fields(session: str, sender: str, receiver: str, seq: int, kind: WireKind,
                  payload: dict[str, Any]) -> bytes:
    """The bytes ``encode`` writes for an envelope of these fields, without building it."""
    head = envelope_head(session, sender, receiver)
    if head is not None and type(seq) is int and type(kind) is WireKind:
        return encode_after(head, seq, kind, payload)
    obj = {"v": _VERSION, "s": session, "f": sender, "t": receiver, "n": seq, "k": str(kind),
           "p": payload}
    return _ENCODER.encode(obj).encode()


def envelope_head(session: str, sender: str, receiver: str) -> str | None:
    """The fixed start of every envelope of one session and direction (``None``: invalid names).

    Valid names need no JSON escaping (see ``valid_name``), so the header can
    be spliced as text and only the payload goes through the encoder: the same
    bytes as ``encode`` in about half the time, on every message a session sends.
    """
    if valid_name(session) and valid_name(sender) and valid_name(receiver):
        return f'{{"v":{_VERSION},"s":"{session}","f":"{sender}","t":"{receiver}","n":'
    return None


def encode_after(head: str, seq: int, kind: WireKind, payload: dict[str, Any]) -> bytes:
    """``encode`` for the envelope whose ``envelope_head`` is ``head`` (``seq`` an int)."""
    return f'{head}{seq},"k":"{kind.value}","p":{_ENCODER.encode(payload)}}}'.encode()


def decode(data: bytes, *, max_size: int = MAX_ENVELOPE_BYTES) -> Envelope | DropReason:
    """Parse and check ``data``; a :class:`DropReason` instead of an exception when bad.

    ``data`` is the JSON body; a signed or MAC'd frame is split by the session
    layer (``robethichor.transport._auth``) before its body reaches here.
    """
    try:
        if len(data) > max_size:
            return DropReason.OVERSIZED
        # UTF-8 only (what ``encode`` writes); decoding first spares json its
        # encoding detection on every message.
        obj = json.loads(bytes(data).decode("utf-8"))
    except (ValueError, TypeError, RecursionError):
        return DropReason.MALFORMED
    try:
        return _check(obj)
    except (KeyError, TypeError, ValueError, AttributeError):
        return DropReason.MALFORMED


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _check(obj: object) -> Envelope | DropReason:
    if not isinstance(obj, dict) or obj.get("v") != _VERSION:
        return DropReason.MALFORMED
    session, sender, receiver = obj["s"], obj["f"], obj["t"]
    seq, kind_text, payload = obj["n"], obj["k"], obj["p"]
    if not (valid_name(session) and valid_name(sender) and valid_name(receiver)):
        return DropReason.MALFORMED
    if not _is_int(seq) or seq < 0 or not isinstance(payload, dict):
        return DropReason.MALFORMED
    if not isinstance(kind_text, str):
        return DropReason.MALFORMED
    kind = _KINDS.get(kind_text)
    if kind is None:
        return DropReason.UNKNOWN_KIND
    clean = _check_payload(kind, payload)
    if clean is None:
        return DropReason.MALFORMED
    return Envelope(session, sender, receiver, seq, kind, clean)


def _float(value: object) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


def _hex64(value: object) -> bool:
    return isinstance(value, str) and _HEX64.fullmatch(value) is not None


def _check_payload(kind: WireKind, payload: dict[str, Any]) -> dict[str, Any] | None:
    """The payload with only the fields ``kind`` defines, each checked; None when bad."""
    if kind is WireKind.HELLO:
        return _check_hello(payload)
    if kind is WireKind.REVEAL:
        bound = _float(payload["b"])
        if not _hex64(payload["x"]) or bound is None:
            return None
        return {"x": payload["x"], "b": bound}
    size = payload.get("z", 0)
    if not _is_int(size) or size < 0:
        return None
    if kind is WireKind.OFFER:
        added = payload["d"]
        if not isinstance(added, list) or not added:
            return None
        for term in added:
            if not isinstance(term, str) or not term or len(term) > _MAX_TERM:
                return None
        if len(set(added)) != len(added) or size < len(added):
            return None
        return {"d": list(added), "z": size}
    if kind is WireKind.ACCEPT and "g" in payload:
        proof = payload["g"]
        if not (isinstance(proof, str) and _PROOF_HEX.fullmatch(proof)):
            return None
        return {"z": size, "g": proof}
    return {"z": size}


def _check_hello(payload: dict[str, Any]) -> dict[str, Any] | None:
    arrival = _float(payload["a"])
    if arrival is None:
        return None
    out: dict[str, Any] = {"a": arrival}
    if "e" in payload:
        if not _hex64(payload["e"]):
            return None
        out["e"] = payload["e"]
    has_c, has_x = "c" in payload, "x" in payload
    if has_c == has_x:
        return None
    if payload.get("tk") == 1:  # either side: it takes ticket frames (``_admission``)
        out["tk"] = 1
    if "o" in payload:  # either side: the ontologies (and versions) it speaks
        vocabulary = _vocabulary(payload["o"])
        if vocabulary is None:
            return None
        out["o"] = vocabulary
    if has_c:
        # The initiator's: commitment, contended tasks, the session it ended last with us.
        tasks, previous = payload["T"], payload["q"]
        if not _hex64(payload["c"]) or not isinstance(tasks, list) or len(tasks) > MAX_TASKS:
            return None
        if not all(isinstance(t, str) and 0 < len(t) <= _MAX_TERM for t in tasks):
            return None
        if len(set(tasks)) != len(tasks):
            return None
        if not isinstance(previous, str) or (previous and not valid_name(previous)):
            return None
        created = _float(payload["w"])
        if created is None:
            return None
        out.update({"c": payload["c"], "T": list(tasks), "q": previous, "w": created})
        if "k" in payload:
            context = payload["k"]
            if not (isinstance(context, list) and len(context) == 2
                    and all(isinstance(n, str) and valid_name(n) for n in context)):
                return None
            out["k"] = list(context)
        return out
    # The responder's: nonce, hash of the HELLO it answers, the initiator's arrival
    # as bounded by what the responder observed, and a refusal reason, if any.
    bound = _float(payload["b"])
    if not _hex64(payload["x"]) or not _hex64(payload["h"]) or bound is None:
        return None
    out.update({"x": payload["x"], "h": payload["h"], "b": bound})
    if "r" in payload:
        reason = payload["r"]
        if not isinstance(reason, str) or not 0 < len(reason) <= _MAX_REASON:
            return None
        out["r"] = reason
    return out


def _vocabulary(value: Any) -> list[list[str]] | None:
    """``[[ontology IRI, version IRI or ""], ...]``: at most ``MAX_ONTOLOGIES``, each once."""
    if not isinstance(value, list) or len(value) > MAX_ONTOLOGIES:
        return None
    out = []
    for pair in value:
        if not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(t, str)
                                                                 for t in pair)):
            return None
        iri, version = pair
        if not 0 < len(iri) <= _MAX_TERM or len(version) > _MAX_TERM:
            return None
        out.append([iri, version])
    if len({iri for iri, _ in out}) != len(out):
        return None
    return out


# -- the binary turn body (authenticated sessions) ------------------------------------

_TURN_HEAD = struct.Struct(">IBIH")
#: An Ed25519 signature: the loser's proof an ACCEPT of a round's session carries.
PROOF_BYTES = 64
_PROOF_HEX = re.compile(r"[0-9a-f]{128}")
_TURN_CODES = {WireKind.OFFER: 1, WireKind.EMPTY: 2, WireKind.QUIT: 3, WireKind.ACCEPT: 4}
_CODE_KINDS = {code: kind for kind, code in _TURN_CODES.items()}
_TURN_TAG = b"robethichor-turn\0"


def turn_prefix(session: str, sender: str, receiver: str) -> bytes:
    """What a turn's MAC covers before its body: the version and the three names.

    Each name is length-prefixed, so no two triples give the same bytes.
    """
    out = bytearray(_TURN_TAG)
    out.append(_VERSION)
    for name in (session, sender, receiver):
        raw = name.encode()
        out.append(len(raw))
        out += raw
    return bytes(out)


def encode_turn(seq: int, kind: WireKind, size: int, added: tuple[str, ...] | list[str],
                proof: bytes = b"") -> bytes:
    """The binary body of one turn; ``struct.error`` when a field does not fit.

    ``proof`` (an ACCEPT only) is the loser's signature on its ``Accept``.
    """
    if proof and (kind is not WireKind.ACCEPT or len(proof) != PROOF_BYTES):
        raise ValueError("only an ACCEPT carries a proof, of 64 bytes")
    terms = list(map(str.encode, added))
    return b"".join((_TURN_HEAD.pack(seq, _TURN_CODES[kind], size, len(terms)),
                     struct.pack(f">{len(terms)}H", *map(len, terms)), *terms, proof))


def turn_proof(body: bytes) -> bytes | None:
    """The loser's signature an ACCEPT turn body ends with, ``None`` if it has none."""
    if len(body) == _TURN_HEAD.size + PROOF_BYTES \
            and _CODE_KINDS.get(body[4]) is WireKind.ACCEPT:
        return bytes(body[_TURN_HEAD.size:])
    return None


def decode_turn(body: bytes) -> tuple[WireKind, int, tuple[str, ...], int] | DropReason:
    """``(kind, seq, added, size)`` from a turn body, checked as ``decode`` checks JSON.

    Never raises; the caller has checked the MAC (and the size cap) first.
    """
    head = _TURN_HEAD.size
    if len(body) < head:
        return DropReason.MALFORMED
    seq, code, size, count = _TURN_HEAD.unpack_from(body)
    kind = _CODE_KINDS.get(code)
    if kind is None:
        return DropReason.UNKNOWN_KIND
    if kind is not WireKind.OFFER:
        plain = len(body) == head or (kind is WireKind.ACCEPT and len(body) == head + PROOF_BYTES)
        return (kind, seq, (), size) if count == 0 and plain else DropReason.MALFORMED
    start = head + 2 * count
    if count == 0 or len(body) < start or size < count:
        return DropReason.MALFORMED
    lengths = struct.unpack_from(f">{count}H", body, head)
    if start + sum(lengths) != len(body):
        return DropReason.MALFORMED
    added = []
    for length in lengths:
        try:
            term = body[start:start + length].decode("utf-8")
        except UnicodeDecodeError:
            return DropReason.MALFORMED
        if not 0 < len(term) <= _MAX_TERM:
            return DropReason.MALFORMED
        added.append(term)
        start += length
    if len(set(added)) != count:
        return DropReason.MALFORMED
    return kind, seq, tuple(added), size
