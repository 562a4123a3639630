"""One party's side of the alternating protocol, as a pure state machine.

No I/O, threads, clock or randomness: a ``Negotiator`` turns the message it
receives into the message to send back, so the same object runs in-process
(``negotiate``), over Zenoh (the session layer) and under fault-injection
tests. The semantics are those that reproduce the published runs
(SEMANTICS.md):

* The receiver R of a non-empty offer o computes
  ``U = impact_R(o) - impact_R(own full status)``, both summed over R's own
  graded weights; the full status holds *all* R's true conditions, private
  ones included. R accepts iff ``U > 0``; otherwise it sends its next offer;
  with none left it sends the empty offer if what it received was not empty,
  and quits otherwise.
* The starter's first message (turn 1) is its first offer, or the empty offer
  if it has nothing to disclose (it has received nothing yet, so it cannot
  quit; this keeps the rounds formula below true when a party has no offers).
* Acceptance ends it: the sender of the accepted offer is the WINNER, the
  acceptor the LOSER. Quit ends it with NO_AGREEMENT for both; the
  hard-ethics fallback is the caller's business.
* ``rounds`` counts turns: offers, empty offers and the final quit, not the
  accept. Without agreement it is ``2 * max(|O_A|, |O_B|) + 1`` when the
  starter has strictly more offers and ``2 * max(|O_A|, |O_B|) + 2`` otherwise.

Which message may arrive is written once, in ``TRANSITIONS`` (state × kind →
what the message does), in the manner of h11: ``expects()`` and ``receive()``
both go through ``_check``, so they never disagree, and a message either
passes every check or changes nothing.

Offers arrive as increments, so the receiver keeps a running impact and never
re-sums: a turn costs one look-up per newly disclosed condition, which is what
keeps n = 300 (602 turns) under a millisecond (benchmarks/bench_negotiation.py).

Privacy: the opponent's terms are used on arrival and forgotten. The only peer
state kept during a negotiation is the running impact, the offer's size and
the set of terms seen so far (to reject a peer that discloses a term twice);
the set is dropped when the negotiation ends. The machine's own record keeps
its own disclosures in full, but for received messages only turn, kind, size,
its utility and its decision.
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import StrEnum
from typing import NamedTuple

from robethichor._errors import RuntimeFailure
from robethichor._json import JsonObject

from ._messages import Kind, Message, Outcome, Reply, Role
from ._party import Party
from ._strategies import Strategy, planned, resolve_strategy

__all__ = ["TRANSITIONS", "Negotiator", "ProtocolError", "State", "TranscriptEntry"]

# A kind as it may arrive: the member itself, or its value from a transport that decoded a
# plain string (a StrEnum member hashes and compares as its value, so one look-up does both;
# the members are the keys, so the usual case is found by identity).
_KIND_OF: dict[str, Kind] = {kind: kind for kind in Kind}

REPLY_TO: dict[Kind, Reply] = {
    Kind.OFFER: Reply.COUNTER_OFFER,
    Kind.EMPTY: Reply.EMPTY_OFFER,
    Kind.QUIT: Reply.QUIT,
    Kind.ACCEPT: Reply.ACCEPT,
}


class ProtocolError(RuntimeFailure):
    """A message that breaks the protocol: wrong turn, a kind not allowed now, bad content.

    A runtime failure (exit code 3): it is the peer or the transport that
    misbehaved, not the user's data. The session layer avoids it by asking
    ``Negotiator.expects`` first and dropping what is not expected.
    """


class State(StrEnum):
    """Where a party stands, named by what it may receive next.

    A ``StrEnum`` (not a plain ``Enum``) because the table is looked up by state every
    turn, and a plain ``Enum`` member hashes in Python (about 0.3 us, against a C-level
    string hash).
    """

    STARTING = "starting"  # the starter before start(): it must send, nothing may arrive
    FIRST = "first"  # the responder before turn 1
    AFTER_OFFER = "after-offer"  # its last message was an offer; the peer may still offer
    AFTER_OFFER_PEER_EMPTY = "after-offer-peer-empty"  # ... and the peer has sent ∅
    AFTER_EMPTY = "after-empty"  # its last message was the empty offer
    DONE = "done"


class Event(StrEnum):
    """What an allowed message does to the receiver."""

    OFFER = "weigh the offer"
    EMPTY = "the peer has no offer left"
    QUIT = "the peer quit: no agreement"
    ACCEPT = "the peer accepted: this party wins"


S, K, E = State, Kind, Event
TRANSITIONS: dict[State, dict[Kind, Event]] = {
    S.STARTING: {},  # the starter must send first
    # Turn 1 is the starter's first offer or its empty offer; it has received nothing to
    # accept or to quit on.
    S.FIRST: {K.OFFER: E.OFFER, K.EMPTY: E.EMPTY},
    S.AFTER_OFFER: {K.OFFER: E.OFFER, K.EMPTY: E.EMPTY, K.QUIT: E.QUIT, K.ACCEPT: E.ACCEPT},
    # Offers all come before the empty offer: a peer that sent it has no offer left.
    S.AFTER_OFFER_PEER_EMPTY: {K.EMPTY: E.EMPTY, K.QUIT: E.QUIT, K.ACCEPT: E.ACCEPT},
    # The empty offer is answered by an offer or by quitting, never accepted or echoed.
    S.AFTER_EMPTY: {K.OFFER: E.OFFER, K.QUIT: E.QUIT},
    S.DONE: {},
}
"""State × kind received → what the message does; a kind missing from a state is refused.

After the receiver's reply, the state follows from what it sent: an offer leads to
AFTER_OFFER (AFTER_OFFER_PEER_EMPTY once the peer has sent the empty offer), the empty
offer to AFTER_EMPTY (a party sends it only in answer to an offer, so never after the
peer's), accept and quit to DONE.
"""
del S, K, E

# Members bound to module names once. Python 3.11 looks ``Kind.OFFER`` up through the enum
# metaclass (about 0.3 us); the hot path names a member several times a turn, which made
# n = 300 four times slower (benchmarks/bench_negotiation.py).
_OFFER, _EMPTY, _QUIT, _ACCEPT = Kind.OFFER, Kind.EMPTY, Kind.QUIT, Kind.ACCEPT
_STARTING, _DONE = State.STARTING, State.DONE
_AFTER_OFFER, _AFTER_OFFER_PEER_EMPTY = State.AFTER_OFFER, State.AFTER_OFFER_PEER_EMPTY
_AFTER_EMPTY = State.AFTER_EMPTY
_ON_OFFER, _ON_EMPTY, _ON_QUIT = Event.OFFER, Event.EMPTY, Event.QUIT
# The two records of an ordinary turn (the offer sent, the offer received) are built with
# tuple.__new__, fields in declaration order: a named tuple's generated __new__ is one more
# Python frame, and skipping it takes n = 300 from 0.87 to 0.75 ms ("machines", min).
_new_record = tuple.__new__

_REFUSED = {
    Kind.OFFER: "offer at turn {turn} after the peer's empty offer",
    Kind.EMPTY: "empty offer at turn {turn} answers no offer",
    Kind.QUIT: "quit at turn {turn}, before any message to quit on",
    Kind.ACCEPT: "accept at turn {turn}, but its last message was no offer",
}


class Received(NamedTuple):
    """What a party keeps of a received message: never the peer's terms."""

    turn: int
    kind: Kind
    size: int
    utility: int | None


class TranscriptEntry(NamedTuple):
    """One turn as a transcript shows it.

    ``disclosed`` holds the terms this message added (the whole offer is the
    union so far) and ``offer_size`` the size of the whole offer; ``utility``
    is the receiver's U for it (``None`` for non-offers, or when the record
    is the sender's own and the receiver's U is not known); ``decision`` is
    what the receiver did next (a ``Reply``); ``unknown`` lists the disclosed
    terms the receiver's ontologies do not know (they weigh 0).

    A named tuple rather than a frozen dataclass, like ``Message``: just as
    immutable, and a transcript builds one per turn when a negotiation ends,
    on the way to the result the robot waits for (over Zenoh, before the
    last message leaves). The 202 entries of an n = 100 negotiation took
    about 0.5 ms as frozen dataclasses, a third of that as named tuples.
    """

    turn: int
    sender: str
    kind: Kind
    disclosed: tuple[str, ...]
    offer_size: int
    utility: int | None
    decision: str
    unknown: tuple[str, ...] = ()

    def as_json(self) -> JsonObject:
        return {
            "turn": self.turn,
            "sender": self.sender,
            "kind": str(self.kind),
            "disclosed": list(self.disclosed),
            "offer_size": self.offer_size,
            "utility": self.utility,
            "decision": str(self.decision),
            "unknown": list(self.unknown),
        }


class Negotiator:
    """One party's pure state machine for the alternating protocol.

    The starter calls ``start()`` once for its first message; then each party
    passes what it receives to ``receive()`` and sends what it returns, until
    ``receive()`` returns ``None`` (it received accept or quit) or the message
    it returned was accept or quit (``finished`` is then true).

    ``strategy`` may be a ``Strategy`` or its name (default ``declared``);
    ``peer`` only names the other side in the transcript.
    """

    __slots__ = (
        "_get",
        "_impact",
        "_log",
        "_outcome",
        "_own",
        "_party",
        "_peer",
        "_peer_emptied",
        "_peer_size",
        "_plan",
        "_rounds",
        "_seen",
        "_sent",
        "_sizes",
        "_starts",
        "_state",
        "_strategy",
        "_turn",
    )

    def __init__(
        self,
        party: Party,
        *,
        strategy: Strategy | str | None = None,
        starts: bool,
        peer: str = "peer",
    ) -> None:
        strategy = resolve_strategy(strategy)
        self._party = party
        self._strategy = strategy
        self._peer = peer
        self._starts = bool(starts)
        self._plan, self._sizes = planned(strategy, party)
        self._get = party.graded.weights.get
        self._own = party.own_impact
        self._state = State.STARTING if self._starts else State.FIRST
        self._turn = 1  # the number of the next message, to receive or to send
        self._sent = 0  # offers sent so far
        # Peer state, dropped at the end: running impact of its offer, its size, whether it
        # sent the empty offer, and the terms seen (to refuse one disclosed twice).
        self._impact = 0
        self._peer_size = 0
        self._peer_emptied = False
        self._seen: set[str] | None = set()
        self._outcome: Outcome | None = None
        self._rounds = 0
        # One item per message in turn order: the own Message sent, or the Received record.
        self._log: list[Message | Received] = []

    # -- read-only state ------------------------------------------------------------------

    @property
    def party(self) -> Party:
        return self._party

    @property
    def peer(self) -> str:
        """The other side's name as the transcript shows it."""
        return self._peer

    @property
    def strategy(self) -> Strategy:
        return self._strategy

    @property
    def starts(self) -> bool:
        return self._starts

    @property
    def state(self) -> State:
        return self._state

    @property
    def outcome(self) -> Outcome | None:
        """WINNER, LOSER or NO_AGREEMENT once finished; ``None`` before."""
        return self._outcome

    @property
    def finished(self) -> bool:
        return self._outcome is not None

    @property
    def rounds(self) -> int:
        """Turns taken so far (offers, empty offers, quit; the accept is not a turn)."""
        if self._outcome is not None:
            return self._rounds
        return len(self._log)

    @property
    def log(self) -> Sequence[Message | Received]:
        """One item per message in turn order: its own ``Message`` sent, or the ``Received``
        record of the peer's (a live view, for ``merge_transcript``; never the peer's terms)."""
        return self._log

    @property
    def turn(self) -> int:
        """The number of the next message in the exchange (to receive or to send)."""
        return self._turn

    @property
    def role(self) -> Role | None:
        """RECEIVER while waiting for the peer, SENDER when it must send; None when finished."""
        if self._outcome is not None:
            return None
        return Role.SENDER if self._state is State.STARTING else Role.RECEIVER

    @property
    def offers(self) -> int:
        """|O|: how many offers this party's strategy plans."""
        return len(self._plan)

    @property
    def transcript(self) -> tuple[TranscriptEntry, ...]:
        """This party's own record: its disclosures in full, received ones stripped."""
        log = self._log
        if not log:
            return ()
        me, peer = self._party.name, self._peer
        # What the receiver of each message did next: the kind of the message after it.
        decisions = [REPLY_TO[item.kind] for item in log[1:]]
        decisions.append(Reply.NONE)
        entries = []
        for item, decision in zip(log, decisions, strict=True):
            if item.kind is _ACCEPT:
                continue  # not a turn
            if isinstance(item, Message):
                entries.append(TranscriptEntry(item.turn, me, item.kind, item.added, item.size,
                                               None, decision))
            else:
                entries.append(TranscriptEntry(item.turn, peer, item.kind, (), item.size,
                                               item.utility, decision))
        return tuple(entries)

    # -- protocol -------------------------------------------------------------------------

    def start(self) -> Message:
        """The starter's first message (turn 1): its first offer, or the empty offer."""
        if not self._starts:
            raise ProtocolError(f"{self._party.name}: only the starter calls start()")
        if self._state is not State.STARTING:
            raise ProtocolError(f"{self._party.name}: start() was already called")
        return self._send()

    def expects(self, message: Message) -> bool:
        """True if ``receive(message)`` would take it; never changes state."""
        try:
            self._check(message)
        except ProtocolError:
            return False
        return True

    def receive(self, message: Message) -> Message | None:
        """Take the peer's message; return the reply, or ``None`` when it has ended.

        Raises ``ProtocolError`` (and changes nothing) if ``message`` is not
        the one expected now: exactly when ``expects(message)`` is false.
        """
        event, added, size = self._check(message)
        turn = self._turn
        log = self._log
        if event is _ON_OFFER:
            self._seen.update(added)  # type: ignore[union-attr]  # not DONE: _check passed
            impact = self._impact
            get = self._get
            for term in added:
                impact += get(term, 0)
            self._impact = impact
            self._peer_size = size
            utility = impact - self._own
            log.append(_new_record(Received, (turn, _OFFER, size, utility)))
            if utility > 0:
                reply = Message(_ACCEPT, turn + 1)
                log.append(reply)
                self._finish(Outcome.LOSER, turn, turn + 2)
                return reply
        elif event is _ON_EMPTY:
            self._peer_emptied = True
            log.append(Received(turn, _EMPTY, 0, None))
        elif event is _ON_QUIT:
            log.append(Received(turn, _QUIT, 0, None))
            self._finish(Outcome.NO_AGREEMENT, turn, turn + 1)
            return None
        else:
            log.append(Received(turn, _ACCEPT, 0, None))
            self._finish(Outcome.WINNER, turn - 1, turn + 1)
            return None
        self._turn = turn + 1
        return self._send()

    def abort(self) -> None:
        """End now without agreement (timeout, lost peer), dropping the peer's terms.

        For the session layer: the outcome becomes NO_AGREEMENT and the
        hard-ethics fallback decides. A finished negotiation is left as it is.
        """
        if self._outcome is None:
            self._finish(Outcome.NO_AGREEMENT, len(self._log), self._turn)

    # -- internals ------------------------------------------------------------------------

    def _check(self, message: Message) -> tuple[Event, tuple[str, ...], int]:
        """The one answer to "may this message arrive now?": its event, terms and size.

        Raises ``ProtocolError`` naming the reason; it never changes state, so
        ``expects`` is this check and ``receive`` applies what it returns.
        """
        state = self._state
        if state is _DONE:
            raise self._refusal(f"the negotiation has ended ({self._outcome})")
        if state is _STARTING:
            raise self._refusal("it is not the peer's turn (start() first)")
        try:
            kind, turn, added, size = message
            kind = _KIND_OF[kind]
        except (TypeError, ValueError, KeyError):
            raise self._refusal(f"not a protocol message: {message!r}") from None
        if turn != self._turn or type(turn) is not int:
            raise self._refusal(f"expected turn {self._turn}, got turn {turn!r} ({kind})")
        event = TRANSITIONS[state].get(kind)
        if event is None:
            raise self._refusal(_REFUSED[kind].format(turn=turn))
        if event is _ON_OFFER:
            if type(added) is not tuple:
                if not isinstance(added, list | tuple):
                    raise self._refusal(f"not a protocol message: {message!r}")
                added = tuple(added)
            if not added:
                raise self._refusal(f"offer at turn {turn} adds no condition")
            for term in added:
                if not isinstance(term, str):
                    raise self._refusal(f"offer at turn {turn} holds a term that is not a string")
            expected = self._peer_size + len(added)
            if type(size) is not int or size != expected:
                raise self._refusal(f"offer at turn {turn} states size {size!r}, "
                                    f"expected {expected}")
            seen = self._seen
            assert seen is not None  # not DONE: refused above
            if not seen.isdisjoint(added) or (len(added) > 1 and len(set(added)) < len(added)):
                raise self._refusal(f"offer at turn {turn} discloses a condition twice")
            return event, added, size
        if event is _ON_EMPTY and (added or size):
            raise self._refusal(f"empty offer at turn {turn} carries conditions")
        return event, (), 0

    def _refusal(self, why: str) -> ProtocolError:
        return ProtocolError(f"{self._party.name}: {why}")

    def _send(self) -> Message:
        """This party's message at the current turn: next offer, empty offer or quit."""
        turn = self._turn
        deadline = self._strategy.deadline
        if deadline is not None and turn > deadline:
            return self._quit(turn)
        sent = self._sent
        plan = self._plan
        if sent < len(plan):
            if deadline is not None and turn + 2 > deadline and sent + 1 < len(plan):
                # Last turn before the deadline: concede everything left at once.
                added = tuple(term for increment in plan[sent:] for term in increment)
                self._sent = len(plan)
                message = Message(_OFFER, turn, added, self._sizes[-1])
            else:
                self._sent = sent + 1
                message = _new_record(Message, (_OFFER, turn, plan[sent], self._sizes[sent]))
            self._state = _AFTER_OFFER_PEER_EMPTY if self._peer_emptied else _AFTER_OFFER
        elif not self._peer_emptied:  # the empty offer answers an offer, never the peer's ∅
            message = Message(_EMPTY, turn)
            self._state = _AFTER_EMPTY
        else:
            return self._quit(turn)
        self._log.append(message)
        self._turn = turn + 1
        return message

    def _quit(self, turn: int) -> Message:
        message = Message(_QUIT, turn)
        self._log.append(message)
        self._finish(Outcome.NO_AGREEMENT, turn, turn + 1)
        return message

    def _finish(self, outcome: Outcome, rounds: int, next_turn: int) -> None:
        self._outcome = outcome
        self._rounds = rounds
        self._turn = next_turn
        self._state = _DONE
        self._seen = None  # the peer's terms go with the negotiation
        self._impact = 0
        self._peer_size = 0
