"""The statements of a resource's rounds: who asks, who conceded, who holds.

Why statements and not session messages: a bilateral session's MAC convinces
only its two ends, but the resource must be convinced by what one robot says
about another (a winner forwards the loser's concession), and every robot
must be convinced by what the resource says (a grant, an order). So each
statement is signed with its author's identity key and any third party holding
the trust folder can check it (``robethichor.transport`` seals and opens
them; this module is only their content, pure data with no crypto).

Who signs what (``signers``):

* ``Request``: the robot (I want the resource; also its heartbeat);
* ``Roster``, ``Order``, ``Grant``: the resource;
* ``Accept``: the loser of a pair (it accepted the winner's offer);
* ``Agreement``: both robots of the pair;
* ``Done``: the robot (its negotiations with those peers are over, every
  loss among them already sent as an ``Accept``);
* ``Release``: the robot (it is done with the grant of that fencing number).

Times inside statements are durations in seconds, never clock readings, so
the robots' and the resource's clocks may disagree by any offset; only their
rates must agree within the bound docs/fleet.md states.

A ``Request``'s ``seq`` grows strictly per robot, across restarts too (the
robot starts it from its wall clock in microseconds): the resource ignores a
request whose seq is not above the last it saw from that robot, so a replay
does nothing, and a ``Grant`` names the request it answers, so the robot
times its lease from the moment it sent that request, before the resource
granted it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

from ._multilateral import PairOutcome

__all__ = [
    "Accept",
    "Agreement",
    "Done",
    "Grant",
    "Order",
    "Release",
    "Request",
    "Roster",
    "Statement",
    "signers",
]


@dataclass(frozen=True, slots=True)
class Request:
    """``robot`` asks ``resource`` for its next grant; sent again every poll while waiting."""

    resource: str
    robot: str
    seq: int


@dataclass(frozen=True, slots=True)
class Roster:
    """A round's members, fixed by the resource: name and arrival (seconds after the first).

    ``deadline`` is how long after this roster the resource waits for the
    pairwise proofs before deciding the missing pairs by first come.
    """

    resource: str
    round: str
    members: tuple[tuple[str, float], ...]
    deadline: float

    @property
    def arrivals(self) -> dict[str, float]:
        return dict(self.members)


@dataclass(frozen=True, slots=True)
class Accept:
    """The loser's own word: in ``round``, ``loser`` accepted ``winner``'s offer."""

    resource: str
    round: str
    winner: str
    loser: str
    rounds: int
    starter: str


@dataclass(frozen=True, slots=True)
class Agreement:
    """The same fact as ``Accept``, signed by both robots of the pair."""

    resource: str
    round: str
    winner: str
    loser: str
    rounds: int
    starter: str


@dataclass(frozen=True, slots=True)
class Done:
    """``robot``'s negotiations with ``peers`` in ``round`` are over; its losses are sent.

    Why: a pair without agreement has no concession to prove, so without this
    the resource could not tell it from one still running and would wait its
    whole deadline. A pair both of whose robots are done, and that has no
    ``Accept``, is first come, as it would be at the deadline. Withholding an
    ``Accept`` gains the loser nothing it could not get by waiting out the deadline.
    """

    resource: str
    round: str
    robot: str
    peers: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class Order:
    """A round's order of access and the outcome bits of every pair it was ranked from.

    ``outcomes`` are the pairs as ``rank`` took them (agreements proven,
    the rest first come), so a robot recomputes the order and the reason of
    every place itself (``rank``, ``places_for``) and names no condition.
    """

    resource: str
    round: str
    members: tuple[tuple[str, float], ...]
    outcomes: tuple[PairOutcome, ...]
    order: tuple[str, ...]

    @property
    def arrivals(self) -> dict[str, float]:
        return dict(self.members)


@dataclass(frozen=True, slots=True)
class Grant:
    """``holder`` may use ``resource`` for ``lease`` seconds from when it sent request ``seq``.

    ``fencing`` grows strictly with every grant the resource ever makes (also
    across its restarts): equipment that checks it refuses a stale holder.
    """

    resource: str
    round: str
    holder: str
    fencing: int
    seq: int
    lease: float


@dataclass(frozen=True, slots=True)
class Release:
    """``robot`` is done with grant ``fencing``; its requests up to ``seq`` are void."""

    resource: str
    robot: str
    fencing: int
    seq: int


Statement = Union[Request, Roster, Accept, Agreement, Done, Order, Grant, Release]  # noqa: UP007


def signers(statement: Statement) -> tuple[str, ...]:
    """Whose signatures make ``statement`` authentic, in the order a frame carries them."""
    if isinstance(statement, Request | Release | Done):
        return (statement.robot,)
    if isinstance(statement, Accept):
        return (statement.loser,)
    if isinstance(statement, Agreement):
        return (statement.winner, statement.loser)
    return (statement.resource,)
