"""What two negotiating parties say to each other: the protocol's messages and outcomes.

A turn is one message. The counter-offer doubles as the rejection (the paper's
``reply(reject)`` followed by the next offer is a single message here), so the
messages are: an offer that discloses more conditions, the empty offer, quit,
and accept. Offers carry only the conditions *added* since the sender's
previous offer (``added``) and the size of the whole offer (``size``): the
offer itself is the union of everything the sender has disclosed so far, so
the receiver keeps a running impact and no turn re-reads earlier conditions.
Conditions are ontology terms (IRIs).
"""

from __future__ import annotations

from collections.abc import Mapping
from enum import StrEnum
from typing import NamedTuple

from robethichor._errors import InputError
from robethichor._json import JsonObject

__all__ = ["Decision", "Kind", "Message", "Outcome", "Reply", "Role"]


class Kind(StrEnum):
    """The four kinds of protocol message."""

    OFFER = "offer"
    EMPTY = "empty"
    QUIT = "quit"
    ACCEPT = "accept"


class Outcome(StrEnum):
    """How a negotiation ended for one party."""

    WINNER = "winner"
    LOSER = "loser"
    NO_AGREEMENT = "no-agreement"


class Role(StrEnum):
    """Whose turn it is: the sender sends an offer, the receiver decides with N."""

    SENDER = "sender"
    RECEIVER = "receiver"


class Decision(StrEnum):
    """What a party does with the contended resource once a negotiation has ended.

    The one definition for every layer: the session layer (``transport``) reports
    it and the Mission Controller (``agent``) acts on it, both importing it from
    ``robethichor.negotiation``. The winner proceeds and the loser waits; without
    agreement the hard-ethics fallback says who proceeds.
    """

    PROCEED = "proceed"
    WAIT = "wait"


class Reply(StrEnum):
    """What the receiver of a message did next, as a transcript reports it."""

    ACCEPT = "accept"
    COUNTER_OFFER = "counter-offer"
    EMPTY_OFFER = "empty offer"
    QUIT = "quit"
    NONE = "none"


class Message(NamedTuple):
    """One turn.

    ``turn`` counts turns from 1 across both parties (the starter's first offer
    is turn 1), so a receiver can tell a duplicate or out-of-turn message from
    the one it expects. An accept carries the number of the slot it takes (the
    accepted offer's turn + 1) although it is not counted as a turn.
    ``added`` is only meaningful for ``Kind.OFFER``; ``size`` is the number of
    conditions the whole offer holds (0 for the other kinds).

    A named tuple rather than a frozen dataclass: it is just as immutable, and
    it is built once per turn on the hot path, where a frozen dataclass costs
    several times more (n = 300 takes 602 turns).
    """

    kind: Kind
    turn: int
    added: tuple[str, ...] = ()
    size: int = 0

    def as_json(self) -> JsonObject:
        """A JSON-ready dict, for transports (``from_json`` reads it back)."""
        return {"kind": str(self.kind), "turn": self.turn, "added": list(self.added),
                "size": self.size}

    @classmethod
    def from_json(cls, data: object) -> Message:
        """Read a message from ``as_json`` output, checking every field's type.

        Raises ``InputError`` naming the bad field: a peer's bytes are input.
        """
        if not isinstance(data, Mapping):
            raise InputError(f"a message must be a JSON object, got {type(data).__name__}")
        try:
            kind = Kind(data["kind"])
        except KeyError:
            raise InputError("message has no 'kind'") from None
        except ValueError:
            raise InputError(
                f"unknown message kind {data['kind']!r}; expected one of "
                + ", ".join(k.value for k in Kind),
                term=str(data["kind"]),
            ) from None
        turn = _count(data, "turn", None)
        size = _count(data, "size", 0)
        added = data.get("added", [])
        if not isinstance(added, list | tuple) or not all(isinstance(t, str) for t in added):
            raise InputError(f"message field 'added' must be a list of strings, got {added!r}")
        return cls(kind, turn, tuple(added), size)


def _count(data: Mapping[str, object], name: str, default: int | None) -> int:
    """Field ``name`` of a peer's message as a non-negative integer (a bool is no count)."""
    value = data.get(name, default)
    if not isinstance(value, int) or isinstance(value, bool) or value < 0:
        raise InputError(f"message field {name!r} must be a non-negative integer, got {value!r}")
    return value
