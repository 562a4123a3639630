"""What one robot keeps of its k-party rounds: the round's state, record and holds.

The values ``ResourceRounds`` (``_rounds``) fills in as a round goes on, and
how a robot reaches resources (``StatementLink``); kept apart so that the
records file (``_records``) and the connector can name them without the
rounds' machinery. A record holds outcome bits and the robot's own holds,
never a condition.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Protocol

from robethichor.negotiation import Accept, Done, Lessee, Statement

from ._json import JsonView
from ._negotiation_manager import NegotiationRecord

__all__ = ["Hold", "RoundRecord", "RoundState", "StatementLink"]


class RoundState(StrEnum):
    """Where the robot is in its round."""

    REQUESTED = "requested"  # waiting for the resource's roster
    NEGOTIATING = "negotiating"  # pairwise sessions running, concessions going to the resource
    WAITING = "waiting"  # the order is known; the robot's turn has not come
    HOLDING = "holding"  # a grant names this robot and it has not stopped
    DONE = "done"  # this robot held and stopped (released, used up, or the lease ended)
    LEFT = "left"  # gave up: no order within the timeout, or left before its turn


class StatementLink(Protocol):
    """How the rounds reach resources: signed statements over the robot's own network.

    ``send`` signs the statement with the robot's identity and puts it in the
    resource's inbox; ``listen`` subscribes to what ``resource`` says and calls
    ``callback`` with every statement whose signature checks (a forged one
    never arrives; ``dropped`` counts it by reason).
    """

    dropped: dict[str, int]

    def send(self, resource: str, statement: Statement) -> None: ...

    def listen(self, resource: str, callback: Callable[[Statement], None]) -> None: ...


@dataclass
class Hold:
    """One interval during which this robot used the resource."""

    fencing: int
    start: float  # time.monotonic(): one clock for every process of one machine
    start_wall: float
    stop_by: float  # when the robot stops at the latest (monotonic)
    by_use: bool = False  # stop_by is the robot's own use_for, earlier than the lease
    end: float | None = None
    end_wall: float | None = None
    ended: str | None = None  # released, used, lease, closed

    def to_json(self) -> JsonView:
        return {"fencing": self.fencing, "start": self.start, "end": self.end,
                "start_wall": self.start_wall, "end_wall": self.end_wall,
                "stop_by": self.stop_by, "ended": self.ended}


@dataclass
class RoundRecord:
    """One round as this robot keeps it: outcome bits and its own holds, no condition."""

    id: str
    resource: str
    tasks: tuple[str, ...]
    requested_at: float
    use_for: float | None
    lessee: Lessee
    state: RoundState = RoundState.REQUESTED
    round: str | None = None
    roster: tuple[tuple[str, float], ...] = ()
    pairs: dict[str, NegotiationRecord] = field(default_factory=dict)
    accepts: list[Accept] = field(default_factory=list)
    accepts_sent: float = 0.0  # monotonic: when the concessions last went out
    done: Done | None = None  # sent once every pair of ours is over
    failed: set[str] = field(default_factory=set)  # pairs that could not be negotiated
    early: dict[str, NegotiationRecord] = field(default_factory=dict)
    roster_at: float | None = None  # monotonic: when the roster reached this robot
    asked_at: float = 0.0  # monotonic: the first request
    ordered_mono: float | None = None  # monotonic: when the order reached this robot
    order: tuple[str, ...] = ()
    reasons: tuple[str, ...] = ()
    fencing: int | None = None
    holds: list[Hold] = field(default_factory=list)
    error: str | None = None
    ordered_at: float | None = None  # wall clock: when the order reached this robot

    def members(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.roster)

    def to_json(self, me: str) -> JsonView:
        place = self.order.index(me) + 1 if me in self.order else None
        places = [{"position": i, "name": name, "reason": reason}
                  for i, (name, reason) in enumerate(zip(self.order, self.reasons, strict=False),
                                                     start=1)]
        return {
            "id": self.id,
            "kind": "round",
            "resource": self.resource,
            "round": self.round,
            "state": str(self.state),
            "tasks": list(self.tasks),
            "requested_at": self.requested_at,
            "ordered_at": self.ordered_at,
            "roster": [{"name": n, "arrival": a} for n, a in self.roster],
            "order": list(self.order),
            "place": place,
            "places": places,
            "holding": self.state is RoundState.HOLDING,
            "fencing": self.fencing,
            "holds": [h.to_json() for h in self.holds],
            "pairs": [_pair_json(peer, r) for peer, r in sorted(self.pairs.items())],
            "error": self.error,
            # on the machine's monotonic clock, one for every process of one machine
            "timing": {"requested": self.asked_at, "roster": self.roster_at,
                       "ordered": self.ordered_mono},
        }


def _pair_json(peer: str, record: NegotiationRecord) -> JsonView:
    """One pairwise negotiation of the round, as the robot shows it to its user."""
    return {"peer": peer, "id": record.id, "outcome": record.outcome, "reason": record.reason,
            "rounds": record.rounds, "starter": record.starter,
            "explanation": record.explanation}
