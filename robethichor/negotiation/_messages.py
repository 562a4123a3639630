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

from dataclasses import dataclass
from enum import StrEnum

__all__ = ["Kind", "Message", "Outcome", "Role"]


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


@dataclass(frozen=True, slots=True)
class Message:
    """One turn.

    ``turn`` counts turns from 1 across both parties (the starter's first offer
    is turn 1), so a receiver can tell a duplicate or out-of-turn message from
    the one it expects. ``added`` is only meaningful for ``Kind.OFFER``;
    ``size`` is the number of conditions the whole offer holds.
    """

    kind: Kind
    turn: int
    added: tuple[str, ...] = ()
    size: int = 0
