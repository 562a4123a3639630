"""What a session is configured with and what it ends with: plain values, no behaviour.

Why a module of its own: the multiplexer, the Zenoh adapter, the agent and
the phase table (``_phases``) all name these types, and none of them needs
the state machine that produces them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

from robethichor.negotiation import Decision, Outcome, TranscriptEntry

from ._wire import MAX_ENVELOPE_BYTES

__all__ = ["EndReason", "SessionConfig", "SessionResult", "SessionRole"]


class EndReason(StrEnum):
    """Why a session ended."""

    AGREEMENT = "agreement"
    NO_AGREEMENT = "no-agreement"
    TIMEOUT = "timeout"
    DEADLINE = "deadline"
    PEER_LOST = "peer-lost"
    REFUSED = "refused"


class SessionRole(StrEnum):
    """Who sent the first HELLO."""

    INITIATOR = "initiator"
    RESPONDER = "responder"


@dataclass(frozen=True, slots=True)
class SessionConfig:
    """Timing of a session, in the caller's time unit (seconds for the Zenoh adapter).

    ``turn_timeout`` bounds the wait for the peer's next message,
    ``overall_timeout`` the whole session from ``start``; ``retransmit`` is the
    period at which an unanswered batch is re-sent (keep it well below
    ``turn_timeout`` so that one lost message does not end the session).
    """

    turn_timeout: float = 2.0
    overall_timeout: float = 10.0
    retransmit: float = 0.25
    max_envelope_bytes: int = MAX_ENVELOPE_BYTES

    def __post_init__(self) -> None:
        for name in ("turn_timeout", "overall_timeout", "retransmit"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"SessionConfig.{name} must be a positive number, got {value!r}")


@dataclass(frozen=True)
class SessionResult:
    """How a session ended for one party.

    ``outcome`` is the engine's outcome, ``None`` when the negotiation did not
    reach its end (timeout, peer lost, refusal). ``decision`` is what the robot
    does; ``fallback`` says it came from first-come-first-served rather than
    from an agreement. ``first_come`` names the party FCFS favours, ``None``
    when this side does not hold the agreed arrival pair. ``authenticated``
    says the peer proved its identity and liveness in this session (never
    PROCEED without it). ``tasks`` are the contended tasks both sides
    negotiated (the initiator's); ``refusal`` the responder's reason when it
    refused. ``dropped`` counts dropped input per :class:`DropReason` value.
    """

    session_id: str
    me: str
    peer: str
    outcome: Outcome | None
    decision: Decision
    fallback: bool
    reason: EndReason
    rounds: int
    starter_is_me: bool | None
    transcript: tuple[TranscriptEntry, ...]
    dropped: dict[str, int]
    first_come: str | None
    started_at: float
    ended_at: float
    role: SessionRole = SessionRole.INITIATOR
    authenticated: bool = False
    tasks: tuple[str, ...] = ()
    refusal: str | None = None
    arrivals: tuple[float, float] | None = None
    round: tuple[str, str] | None = None
    concession: bytes | None = None
    #: (ontology IRI, version IRI) pairs this robot and its peer named in their signed
    #: HELLOs: which vocabularies met (docs/interop.md); empty when a side named none.
    vocabulary: tuple[tuple[str, str], ...] = ()
    peer_vocabulary: tuple[tuple[str, str], ...] = ()
