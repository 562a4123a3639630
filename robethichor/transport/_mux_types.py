"""What the multiplexer takes and gives: requests, frames to send, ended sessions.

Plain values shared by the multiplexer, the Zenoh adapter and the
fault-injection transport; kept apart so that none of them needs the
multiplexer's rules to name what crosses its border.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from typing import NamedTuple

from robethichor.negotiation import Party, Strategy

from ._session_types import SessionConfig, SessionResult

__all__ = ["Answer", "Channel", "Ended", "Out", "Provider", "Refusal", "Request", "Send"]


@dataclass(frozen=True, slots=True)
class Answer:
    """The robot's side for a responder session: its party for the initiator's tasks,
    its strategy (``None``: the engine's default) and its arrival (wall-clock seconds)."""

    party: Party
    strategy: Strategy | None
    arrival: float


@dataclass(frozen=True, slots=True)
class Refusal:
    """The robot does not negotiate this time; ``reason`` goes to the initiator.

    Short and free of profile content: it travels in the signed answer.
    """

    reason: str


#: Given the peer and the initiator's tasks, the robot's ``Answer`` or ``Refusal``.
Provider = Callable[[str, tuple[str, ...]], Answer | Refusal]


class Channel(StrEnum):
    """Where a frame travels: an agent's HELLO inbox, or one session's key."""

    HELLO = "hello"
    SESSION = "session"


class Send(NamedTuple):
    """One frame to publish to ``peer`` (on its HELLO inbox or on session ``sid``).

    A named tuple (as immutable as a frozen dataclass, several times cheaper
    to build): one is made for every message an agent sends.
    """

    channel: Channel
    peer: str
    sid: str
    data: bytes


@dataclass(frozen=True)
class Ended:
    """A session that ended and is reported: to ``tokens`` (callers of ``negotiate``),
    or, with no tokens, as an answered negotiation (``answered``)."""

    result: SessionResult
    tokens: tuple[object, ...]

    @property
    def answered(self) -> bool:
        return not self.tokens


@dataclass
class Out:
    """What one event produced."""

    sends: list[Send] = field(default_factory=list)
    ended: list[Ended] = field(default_factory=list)

    def extend(self, other: Out) -> None:
        self.sends += other.sends
        self.ended += other.ended


@dataclass(frozen=True)
class Request:
    """One ``negotiate`` call: our side of the session, and an opaque caller token."""

    peer: str
    party: Party
    strategy: Strategy | None
    arrival: float
    tasks: tuple[str, ...]
    config: SessionConfig
    token: object = None
    round: tuple[str, str] | None = None  # (resource, round id): the loser signs its concession
