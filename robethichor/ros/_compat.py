"""RobEthiChor-ROS's negotiation protocol on ``/negotiation_msgs`` (optional, unauthenticated).

For mixed fleets: one robethichor robot negotiating with an unmodified
RobEthiChor-ROS robot. This is that system's protocol, written from its
Negotiation Manager (``negotiation_engine.py``), as a pure state machine: no
I/O, no clock (``now`` is passed in), no randomness (the dice is an input).

The messages are ``std_msgs/String`` JSON on the absolute topic
``/negotiation_msgs``, shared by every robot of the domain:
``{"id": <engine uuid>, "key": "dice" | "offer" | "decision" | "quit",
"content": ...}``. Both sides send a dice (1..100000); the higher one starts
as sender. A sender sends its next offer ``{"task": [tasks], "conditions":
[its first i true conditions]}`` and waits for a ``"accept"`` or ``"reject"``
decision; a receiver waits for an offer and accepts when the offer's utility
minus that of its own full status is positive. A side with no offer left
sends ``quit`` once; both having quit is no agreement. Every sender or
receiver turn counts one round, on each side.

What this mode gives up (it is explicit for that reason, and warns):

* the messages are not authenticated, not tied to a session and not
  replay-protected: any node on the domain can speak for the peer;
* the first dice seen is taken as the opponent's, so a third robot
  negotiating at the same time mixes in; equal dice stall both sides;
* the ROS side declares itself winner on any timeout. This side never does:
  a timeout ends with ``timeout`` and the robot waits, so at least this
  robot never proceeds without the peer's accept.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # annotations only: the wire protocol itself needs neither at run time
    from robethichor.negotiation import Party
    from robethichor.ontology import Domain

__all__ = [
    "NEGOTIATION_TOPIC",
    "CompatOutcome",
    "CompatResult",
    "CompatTurn",
    "RosCompatNegotiator",
    "compat_negotiator",
]

NEGOTIATION_TOPIC = "/negotiation_msgs"
#: The ROS engine's waits: 50 s for the opponent's dice, 5 s for anything else.
DICE_TIMEOUT = 50.0
TURN_TIMEOUT = 5.0


class CompatOutcome(StrEnum):
    """How it ended, for this side: the ROS outcomes, and ``timeout`` (this side waits)."""

    WINNER = "winner"
    LOSER = "loser"
    NO_AGREEMENT = "no-agreement"
    TIMEOUT = "timeout"


@dataclass(frozen=True, slots=True)
class CompatTurn:
    """One offer or quit, as this side's record keeps it (the agent's transcript is built from it).

    ``mine`` says who sent it; ``conditions`` are this side's offer (RobEthiChor-ROS
    names; empty for the opponent's, of which only the ``size`` is kept); ``utility`` is
    this side's for an offer it received (offer minus own full status);
    ``decision`` is the receiver's answer: ``accept``, ``reject`` or ``none``.
    """

    turn: int
    mine: bool
    kind: str
    conditions: tuple[str, ...]
    size: int
    utility: int | None
    decision: str


@dataclass(frozen=True, slots=True)
class CompatResult:
    """How it ended: ``starter_is_me`` is None when no dice came (nobody started)."""

    outcome: CompatOutcome
    rounds: int
    opponent: str | None
    starter_is_me: bool | None = None
    transcript: tuple[CompatTurn, ...] = ()


class _State(StrEnum):
    IDLE = "idle"
    DICE = "dice"
    DECISION = "decision"  # sender, waiting for the decision on its offer
    OFFER = "offer"  # receiver, waiting for an offer or a quit
    DONE = "done"


@dataclass
class RosCompatNegotiator:
    """One side of one negotiation in the RobEthiChor-ROS protocol.

    ``weights`` maps a condition's RobEthiChor-ROS name to its weight for the
    contended tasks under the active profile (0 for one it does not know);
    ``conditions`` are the user's true, disclosable conditions in disclosure
    order; ``engine_id`` is this side's ``id`` on the wire. ``start`` and
    ``receive`` return the messages (JSON texts) to publish.
    """

    engine_id: str
    weights: Mapping[str, int]
    conditions: Sequence[str]
    tasks: Sequence[str] = ("t1",)
    #: True conditions the user keeps private: never offered, counted in the own full status.
    private: Sequence[str] = ()
    dice_timeout: float = DICE_TIMEOUT
    turn_timeout: float = TURN_TIMEOUT
    result: CompatResult | None = None
    _state: _State = _State.IDLE
    _dice: int = 0
    _opponent: str | None = None
    _opponent_dice: int = 0
    _offers: list[list[str]] = field(default_factory=list)
    _quitted: bool = False
    _opponent_quitted: bool = False
    _quit_seen: bool = False
    _offer: list[str] | None = None
    _decision: str | None = None
    _rounds: int = 0
    _deadline: float = 0.0
    _turns: list[list[Any]] = field(default_factory=list)

    # -- inputs -------------------------------------------------------------------

    def start(self, dice: int, *, now: float) -> list[str]:
        """Send the dice (1..100000, drawn by the caller) and wait for the opponent's."""
        if not 1 <= dice <= 100_000:
            raise ValueError("the dice is a number from 1 to 100000")
        self._dice = dice
        self._offers = [list(self.conditions[: i + 1]) for i in range(len(self.conditions))]
        self._state = _State.DICE
        self._deadline = now + self.dice_timeout
        out = [self._message("dice", dice)]
        if self._opponent_dice:  # the opponent's dice came first
            out += self._begin(now)
        return out

    def receive(self, text: str, *, now: float) -> list[str]:
        """Take one message seen on the topic (own ones and malformed ones are ignored)."""
        try:
            message = json.loads(text)
            sender, key, content = message["id"], message["key"], message["content"]
        except (ValueError, KeyError, TypeError):
            return []
        if sender == self.engine_id or self._state is _State.DONE:
            return []
        if self._opponent is None and key == "dice" and isinstance(content, int) \
                and not isinstance(content, bool) and content > 0:
            self._opponent, self._opponent_dice = str(sender), content
            return self._begin(now) if self._state is _State.DICE else []
        if sender != self._opponent:
            return []
        if key == "offer" and isinstance(content, dict):
            conditions = content.get("conditions")
            if isinstance(conditions, list) and all(isinstance(c, str) for c in conditions):
                self._offer = conditions
                if self._state is _State.OFFER:
                    return self._on_offer(now)
        elif key == "quit":
            self._opponent_quitted = True
            if self._state is _State.OFFER:
                return self._on_offer(now)
        elif key == "decision" and content in ("accept", "reject"):
            self._decision = content
            if self._state is _State.DECISION:
                return self._on_decision(now)
        return []

    def tick(self, now: float) -> list[str]:
        """Let time pass: past the current wait's deadline, end with ``timeout``."""
        if self._state in (_State.DICE, _State.DECISION, _State.OFFER) and now >= self._deadline:
            self._end(CompatOutcome.TIMEOUT)
        return []

    def stop(self) -> None:
        """End now with ``timeout`` (the caller's overall bound has passed)."""
        if self._state is not _State.DONE:
            self._end(CompatOutcome.TIMEOUT)

    @property
    def deadline(self) -> float | None:
        return None if self._state in (_State.IDLE, _State.DONE) else self._deadline

    # -- the engine ---------------------------------------------------------------

    def _message(self, key: str, content: Any) -> str:
        return json.dumps({"id": self.engine_id, "key": key, "content": content})

    def _end(self, outcome: CompatOutcome) -> None:
        self._state = _State.DONE
        starter = None if not self._opponent_dice or not self._dice \
            else self._dice > self._opponent_dice
        self.result = CompatResult(outcome, self._rounds, self._opponent, starter,
                                   tuple(CompatTurn(*turn) for turn in self._turns))

    def _turn(self, mine: bool, kind: str, conditions: Sequence[str],
              utility: int | None = None, decision: str = "none") -> None:
        kept = tuple(conditions) if mine else ()
        self._turns.append([len(self._turns) + 1, mine, kind, kept, len(conditions), utility,
                            decision])

    def _begin(self, now: float) -> list[str]:
        if self._dice > self._opponent_dice:
            return self._sender(now)
        return self._receiver(now)

    def _utility(self, conditions: Sequence[str]) -> int:
        return sum(self.weights.get(c, 0) for c in conditions)

    def _sender(self, now: float) -> list[str]:
        self._rounds += 1
        out: list[str] = []
        if not self._offers:
            if not self._quitted:
                self._quitted = True
                self._turn(True, "quit", ())
                out.append(self._message("quit", True))
            if self._opponent_quitted:
                self._end(CompatOutcome.NO_AGREEMENT)
                return out
            return out + self._receiver(now)
        offer = self._offers.pop(0)
        self._turn(True, "offer", offer)
        out.append(self._message("offer", {"task": list(self.tasks), "conditions": offer}))
        self._state, self._deadline = _State.DECISION, now + self.turn_timeout
        if self._decision is not None:
            out += self._on_decision(now)
        return out

    def _on_decision(self, now: float) -> list[str]:
        decision, self._decision = self._decision, None
        if self._turns and self._turns[-1][1]:
            self._turns[-1][6] = decision
        if decision == "accept":
            self._end(CompatOutcome.WINNER)
            return []
        return self._receiver(now)

    def _receiver(self, now: float) -> list[str]:
        self._rounds += 1
        if self._quit_seen:
            return self._sender(now)
        self._state, self._deadline = _State.OFFER, now + self.turn_timeout
        if self._offer is not None or self._opponent_quitted:
            return self._on_offer(now)
        return []

    def _on_offer(self, now: float) -> list[str]:
        if self._opponent_quitted and not self._quit_seen:
            self._quit_seen = True
            self._turn(False, "quit", ())
            if self._quitted:
                self._end(CompatOutcome.NO_AGREEMENT)
                return []
            return self._sender(now)
        offer, self._offer = self._offer, None
        if offer is None:
            return []
        full = [*self.conditions, *self.private]
        utility = self._utility(offer) - self._utility(full)
        if utility > 0:
            self._turn(False, "offer", offer, utility, "accept")
            self._end(CompatOutcome.LOSER)
            return [self._message("decision", "accept")]
        self._turn(False, "offer", offer, utility, "reject")
        return [self._message("decision", "reject"), *self._sender(now)]


def compat_negotiator(party: Party, domain: Domain, *, engine_id: str,
                      tasks: Sequence[str] = ("t1",)) -> RosCompatNegotiator:
    """A negotiator for ``party`` (a ``robethichor.negotiation.Party``), in RobEthiChor-ROS names.

    Weights are the party's graded set (derived by the reasoner for the
    contended tasks); names are the terms' ``re:legacyName`` in ``domain``,
    else their local names, as ``export legacy`` writes them.
    """
    from robethichor._model import local_name

    def name(term: str) -> str:
        return domain.legacy_name(term) or local_name(term)

    weights = {name(term): weight for term, weight in party.graded.weights.items()}
    ordered = sorted(party.conditions, key=lambda c: (c.order, c.term))
    return RosCompatNegotiator(
        engine_id=engine_id, weights=weights, tasks=tuple(tasks),
        conditions=[name(c.term) for c in ordered if c.disclosable],
        private=[name(c.term) for c in ordered if not c.disclosable],
    )
