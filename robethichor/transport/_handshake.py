"""The handshake's arithmetic: commitments, the starter's draw, bounded arrivals, FCFS.

Pure functions both ends compute alike (docs in ``_session``: "Handshake" and
"Arrival times, bounded"). Kept apart from the state machine so that a
resource, a test or a simulation computes the same draw and the same
first-come order without a session.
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
