"""The handshake, and its arithmetic: commitments, the starter's draw, bounded arrivals.

Pure functions both ends compute alike, kept apart from the state machine
(``_session``) so that a resource, a test or a simulation computes the same
draw and the same first-come order without a session. Which message each
side takes in which phase is the table in ``_phases``.

Handshake
---------
Three messages, in the spirit of a signed Diffie-Hellman (SIGMA / Noise XX
with static keys known in advance):

1. I -> R ``HELLO(arrival_I, commit = sha256(nonce_I), tasks, previous, e_I)``,
   signed with I's Ed25519 identity;
2. R -> I ``HELLO(arrival_R, nonce_R, h = sha256(HELLO_1), bound_I, e_R)``,
   signed with R's identity (``r = reason`` added when R refuses);
3. I -> R ``REVEAL(nonce_I, bound_R)``, MAC'd with the new session key.

Both sides derive ``HKDF(X25519(e_I, e_R), salt = sha256(HELLO_1 || HELLO_2))``,
one HMAC key per direction; every later message is MAC'd over its body, which
names the session, sender, receiver and sequence number (the REVEAL, as JSON),
or over ``turn_prefix(session, sender, receiver)`` and a binary turn body that
holds the sequence number (the turns: names bound by the MAC, not sent). The initiator knows
the responder is live and genuine on message 2 (signed over the hash of a
HELLO with a fresh commitment and key); the responder knows it of the
initiator on message 3, the first message only the holder of ``e_I`` can
MAC. A captured or replayed HELLO therefore never completes: the replaying
party cannot produce message 3. Until its peer has proved itself this way, a
session is *unauthenticated*: it never decides PROCEED, and the multiplexer
never reports it to the Mission Controller.

The starter is the parity of ``sha256(name_1, nonce_1, name_2, nonce_2)``
with the two agents ordered by name. I committed before seeing ``nonce_R``
and R chose ``nonce_R`` without seeing ``nonce_I``, so neither can steer it.
If I starts, its first offer travels with the REVEAL; if R starts, R sends it
on the REVEAL. A turn is one message; the counter-offer is the rejection.

One task set: the initiator's contended tasks travel in message 1, which it
signs; the responder negotiates about exactly those (its multiplexer asks the
robot for a party for them) or refuses with a reason, in message 2. A refusal
is confirmed by the REVEAL like any handshake, so both sides end REFUSED with
the same reason and the same tasks.

Arrival times, bounded
----------------------
A claimed arrival time never wins the fallback by itself. Each side bounds
the other's claim by what it observed: never earlier than when it first saw
the peer (``peer_seen``, e.g. its liveliness token, or the robot's own
perception), never later than the moment the claim arrived (no arrival in the
future). The wall clock is ``now + wall_offset``. R bounds I's claim and sends
the bound in message 2; I bounds R's claim and sends it in message 3. Both then
use the same pair ``(bound_I, bound_R)``: they agree even though each bounded
with its own observations.
"""

from __future__ import annotations

import hashlib

__all__ = ["bound_arrival", "commitment", "draw_starter", "first_come"]


def commitment(nonce: bytes) -> str:
    """The hex SHA-256 an initiator sends in its HELLO before revealing ``nonce``."""
    return hashlib.sha256(nonce).hexdigest()


def draw_starter(name_a: str, nonce_a: str, name_b: str, nonce_b: str) -> str:
    """The starter, from both agents' names and hex nonces; symmetric in the two agents.

    Ordering by name makes both sides hash the same bytes; parity of the last
    byte picks the first or the second name.
    """
    (n1, x1), (n2, x2) = sorted(((name_a, nonce_a), (name_b, nonce_b)))
    digest = hashlib.sha256(
        b"robethichor-starter\0" + n1.encode() + b"\0" + bytes.fromhex(x1) + n2.encode()
        + b"\0" + bytes.fromhex(x2)
    ).digest()
    return n1 if digest[-1] % 2 == 0 else n2


def first_come(name_a: str, arrival_a: float, name_b: str, arrival_b: float) -> str:
    """The agent first-come-first-served favours: earlier arrival, then smaller name."""
    return name_a if (arrival_a, name_a) < (arrival_b, name_b) else name_b


def bound_arrival(claimed: float, *, first_seen: float | None, received: float) -> float:
    """A peer's claimed arrival as this robot accepts it: within ``[first_seen, received]``.

    A robot cannot have arrived before it was first seen, nor after the moment
    its claim reached us (a claim "in the future"). ``first_seen`` ``None``:
    no observation, no lower bound.
    """
    value = min(claimed, received)
    if first_seen is not None:
        value = max(value, min(first_seen, received))
    return value
