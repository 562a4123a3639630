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

Offers arrive as increments, so the receiver keeps a running impact and never
re-sums: a turn costs one look-up per newly disclosed condition, which is what
keeps n = 300 (602 turns) well under a millisecond.

Privacy: the opponent's terms are used on arrival and forgotten. The only peer
state kept during a negotiation is the running impact, the offer's size and
the set of terms seen so far (to reject a peer that discloses a term twice);
the set is dropped when the negotiation ends. The machine's own record keeps
its own disclosures in full, but for received messages only turn, kind, size,
its utility and its decision.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from robethichor._errors import RuntimeFailure

from ._messages import Decision, Kind, Message, Outcome, Role
from ._party import Party
from ._strategies import DeclaredStrategy, Strategy, planned, strategy_from_name

__all__ = ["Negotiator", "ProtocolError", "TranscriptEntry"]

_OFFER = Kind.OFFER
_EMPTY = Kind.EMPTY
_QUIT = Kind.QUIT
_ACCEPT = Kind.ACCEPT
_KIND_VALUES = frozenset(k.value for k in Kind)
_EXHAUSTED = -(1 << 62)  # peer size once it sent the empty offer: no offer can follow
_new_message = tuple.__new__  # Message(...) without the Python-level __new__ frame
_DEFAULT_STRATEGY = DeclaredStrategy()

DECISION_OF_REPLY: dict[Kind, Decision] = {
    Kind.OFFER: Decision.COUNTER_OFFER,
    Kind.EMPTY: Decision.EMPTY_OFFER,
    Kind.QUIT: Decision.QUIT,
    Kind.ACCEPT: Decision.ACCEPT,
}


class ProtocolError(RuntimeFailure):
    """A message that breaks the protocol: wrong turn, a kind not allowed now, bad content.

    A runtime failure (exit code 3): it is the peer or the transport that
    misbehaved, not the user's data. The session layer avoids it by asking
    ``Negotiator.expects`` first and dropping what is not expected.
    """


@dataclass(frozen=True)
class TranscriptEntry:
    """One turn as a transcript shows it.

    ``disclosed`` holds the terms this message added (the whole offer is the
    union so far) and ``offer_size`` the size of the whole offer; ``utility``
    is the receiver's U for it (``None`` for non-offers, or when the record
    is the sender's own and the receiver's U is not known); ``decision`` is
    what the receiver did next; ``unknown`` lists the disclosed terms the
    receiver's ontologies do not know (they weigh 0).
    """

    turn: int
    sender: str
    kind: Kind
    disclosed: tuple[str, ...]
    offer_size: int
    utility: int | None
    decision: str
    unknown: tuple[str, ...] = ()

    def as_json(self) -> dict[str, Any]:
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


_new_object = object.__new__


def make_entry(
    turn: int,
    sender: str,
    kind: Kind,
    disclosed: tuple[str, ...],
    size: int,
    utility: int | None,
    decision: str,
    unknown: tuple[str, ...],
) -> TranscriptEntry:
    """A ``TranscriptEntry`` without the frozen-dataclass ``__init__`` (three times faster).

    Transcripts are built lazily, but experiments serialise thousands of them.
    """
    entry = _new_object(TranscriptEntry)
    d = entry.__dict__
    d["turn"] = turn
    d["sender"] = sender
    d["kind"] = kind
    d["disclosed"] = disclosed
    d["offer_size"] = size
    d["utility"] = utility
    d["decision"] = decision
    d["unknown"] = unknown
    return entry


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
        "_deadline",
        "_emptied",
        "_expect",
        "_fast",
        "_get",
        "_impact",
        "_last_turn",
        "_log",
        "_own",
        "_outcome",
        "_party",
        "_peer",
        "_peer_size",
        "_plan",
        "_rounds",
        "_seen",
        "_sent",
        "_sizes",
        "_starts",
        "_strategy",
    )

    def __init__(
        self,
        party: Party,
        *,
        strategy: Strategy | str | None = None,
        starts: bool,
        peer: str = "peer",
    ) -> None:
        if strategy is None:
            strategy = _DEFAULT_STRATEGY
        elif isinstance(strategy, str):
            strategy = strategy_from_name(strategy)
        self._party = party
        self._strategy = strategy
        self._peer = peer
        self._starts = bool(starts)
        plan, self._sizes = planned(strategy, party)
        self._plan = plan
        self._deadline = strategy.deadline
        # Offers below this index go out on the fast path; a deadline needs the
        # turn-dependent rule of _send for every offer.
        self._fast = len(plan) if self._deadline is None else 0
        self._get = party.graded.weights.get
        self._own = party.own_impact
        # Peer state: running impact of its offer, its size (_EXHAUSTED once it
        # sent the empty offer, so any later offer fails the size check) and
        # the terms seen, dropped at the end.
        self._impact = 0
        self._peer_size = 0
        self._seen: set[str] | None = set()
        self._sent = 0
        # Turn expected from the peer; None while none is (before start(), after the end).
        self._expect: int | None = None if self._starts else 1
        self._emptied = False  # it sent the empty offer: its last message is no offer
        self._last_turn = 0
        self._outcome: Outcome | None = None
        self._rounds = 0
        # Own sent messages (Message) and stripped received records
        # (turn, kind, size, utility), in turn order.
        self._log: list[Any] = []

    # -- read-only state ------------------------------------------------------------------

    @property
    def party(self) -> Party:
        return self._party

    @property
    def strategy(self) -> Strategy:
        return self._strategy

    @property
    def starts(self) -> bool:
        return self._starts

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
    def turn(self) -> int:
        """The number of the next message in the exchange (to receive or to send)."""
        if self._expect is not None:
            return self._expect
        return self._last_turn + 1

    @property
    def role(self) -> Role | None:
        """RECEIVER while waiting for the peer, SENDER when it must send; None when finished."""
        if self._outcome is not None:
            return None
        return Role.SENDER if self._expect is None else Role.RECEIVER

    @property
    def offers(self) -> int:
        """|O|: how many offers this party's strategy plans."""
        return len(self._plan)

    @property
    def sent_offers(self) -> int:
        return self._sent

    @property
    def transcript(self) -> tuple[TranscriptEntry, ...]:
        """This party's own record: its disclosures in full, received ones stripped."""
        own = self._party.name
        peer = self._peer
        log = self._log
        entries = []
        last = len(log) - 1
        for i, item in enumerate(log):
            if i < last:
                decision: str = DECISION_OF_REPLY[item_kind(log[i + 1])]
            else:
                decision = Decision.NONE
            if type(item) is Message:
                if item.kind is _ACCEPT:
                    continue
                entries.append(make_entry(item.turn, own, item.kind, item.added, item.size,
                                          None, decision, ()))
            else:
                turn, kind, size, utility = item
                if kind is _ACCEPT:
                    continue
                entries.append(make_entry(turn, peer, kind, (), size, utility, decision, ()))
        return tuple(entries)

    # -- protocol -------------------------------------------------------------------------

    def start(self) -> Message:
        """The starter's first message (turn 1): its first offer, or the empty offer."""
        if not self._starts:
            raise ProtocolError(f"{self._party.name}: only the starter calls start()")
        if self._log or self._outcome is not None:
            raise ProtocolError(f"{self._party.name}: start() was already called")
        return self._send(1, False)

    def expects(self, message: Message) -> bool:
        """True if ``message`` is the valid next one; never changes state.

        Checks the turn number, that its kind is allowed now and that its shape
        is consistent (an offer adds something and states the right size).
        A term disclosed twice is only caught by ``receive``.
        """
        return self._problem(message) is None

    def receive(self, message: Message) -> Message | None:
        """Take the peer's message; return the reply, or ``None`` when it has ended.

        Raises ``ProtocolError`` (and changes nothing) if ``message`` is not
        the one expected now.
        """
        try:
            kind, turn, added, size = message
        except (TypeError, ValueError):
            raise ProtocolError(f"{self._party.name}: not a protocol message: {message!r}") \
                from None
        if turn != self._expect:  # _expect is None when no message is expected
            raise ProtocolError(self._problem(message) or "unexpected message")
        log = self._log
        if kind is _OFFER:
            expected = self._peer_size + len(added)
            if size != expected or not added or expected < 1:
                raise ProtocolError(self._problem(message) or "malformed offer")
            seen = self._seen
            if len(added) == 1:  # the common case, kept lean
                term = added[0]
                try:
                    if term in seen:
                        raise ProtocolError(self._repeat(turn))
                except TypeError:  # an unhashable "term" from the wire; nothing changed
                    raise ProtocolError(self._problem(message) or "bad term") from None
                seen.add(term)
                impact = self._impact + self._get(term, 0)
            else:
                try:
                    if not seen.isdisjoint(added):
                        raise ProtocolError(self._repeat(turn))
                except TypeError:
                    raise ProtocolError(self._problem(message) or "bad term") from None
                seen.update(added)
                if len(seen) != size:  # a term listed twice in this very offer
                    seen.difference_update(added)  # none was there before: exact roll-back
                    raise ProtocolError(self._repeat(turn))
                get = self._get
                impact = self._impact
                for term in added:
                    impact += get(term, 0)
            self._impact = impact
            self._peer_size = size
            utility = impact - self._own
            log.append((turn, _OFFER, size, utility))
            if utility > 0:
                reply = _new_message(Message, (_ACCEPT, turn + 1, (), 0))
                log.append(reply)
                self._finish(Outcome.LOSER, turn, turn + 1)
                return reply
            received_empty = False
        elif kind is _EMPTY:
            if added or size or not (self._offered() or turn == 1):
                raise ProtocolError(self._problem(message) or "unexpected empty offer")
            self._peer_size = _EXHAUSTED
            log.append((turn, _EMPTY, 0, None))
            received_empty = True
        elif kind is _QUIT:
            log.append((turn, _QUIT, 0, None))
            self._finish(Outcome.NO_AGREEMENT, turn, turn)
            return None
        elif kind is _ACCEPT and self._offered():
            log.append((turn, _ACCEPT, 0, None))
            self._finish(Outcome.WINNER, turn - 1, turn)
            return None
        elif type(kind) is not Kind and isinstance(kind, str) and kind in _KIND_VALUES:
            # A transport that decoded the kind as a plain string: normalise once.
            return self.receive(message._replace(kind=Kind(kind)))
        else:
            raise ProtocolError(self._problem(message) or "unexpected message")
        # The reply; the common case (an offer left, no deadline) inline.
        turn += 1
        sent = self._sent
        if sent < self._fast:
            reply = _new_message(Message, (_OFFER, turn, self._plan[sent], self._sizes[sent]))
            self._sent = sent + 1
            log.append(reply)
            self._expect = turn + 1
            return reply
        return self._send(turn, received_empty)

    def _offered(self) -> bool:
        """Whether this party's last message was an offer (offers all come before ∅)."""
        return self._sent > 0 and not self._emptied

    def abort(self) -> None:
        """End now without agreement (timeout, lost peer), dropping the peer's terms.

        For the session layer: the outcome becomes NO_AGREEMENT and the
        hard-ethics fallback decides. A finished negotiation is left as it is.
        """
        if self._outcome is None:
            last = len(self._log)
            self._finish(Outcome.NO_AGREEMENT, last, last)

    # -- internals ------------------------------------------------------------------------

    def _send(self, turn: int, received_empty: bool) -> Message:
        """This party's message at ``turn``: next offer, empty offer or quit (any strategy)."""
        deadline = self._deadline
        if deadline is not None and turn > deadline:
            return self._quit(turn)
        sent = self._sent
        plan = self._plan
        if sent < len(plan):
            if deadline is not None and turn + 2 > deadline and sent + 1 < len(plan):
                # Last turn before the deadline: concede everything left at once.
                added = tuple(term for increment in plan[sent:] for term in increment)
                self._sent = len(plan)
                size = self._sizes[-1]
            else:
                added = plan[sent]
                self._sent = sent + 1
                size = self._sizes[sent]
            message = _new_message(Message, (_OFFER, turn, added, size))
        elif not received_empty:
            message = _new_message(Message, (_EMPTY, turn, (), 0))
        else:
            return self._quit(turn)
        if message.kind is _EMPTY:
            self._emptied = True
        self._log.append(message)
        self._expect = turn + 1
        return message

    def _quit(self, turn: int) -> Message:
        message = _new_message(Message, (_QUIT, turn, (), 0))
        self._log.append(message)
        self._finish(Outcome.NO_AGREEMENT, turn, turn)
        return message

    def _finish(self, outcome: Outcome, rounds: int, last_turn: int) -> None:
        self._outcome = outcome
        self._rounds = rounds
        self._last_turn = last_turn
        self._expect = None
        self._seen = None  # the peer's terms go with the negotiation
        self._impact = 0
        self._peer_size = 0

    def _repeat(self, turn: int) -> str:
        return f"{self._party.name}: offer at turn {turn} discloses a condition twice"

    def _problem(self, message: Message) -> str | None:
        """Why ``message`` is not the valid next one, or ``None`` if it is."""
        who = self._party.name
        if self._outcome is not None:
            return f"{who}: the negotiation has ended ({self._outcome})"
        if self._expect is None:
            return f"{who}: it is not the peer's turn (start() first)"
        try:
            kind = Kind(message.kind)
            turn = message.turn
            added = tuple(message.added)
            size = message.size
        except (AttributeError, TypeError, ValueError):
            return f"{who}: not a protocol message: {message!r}"
        if turn != self._expect:
            return f"{who}: expected turn {self._expect}, got turn {turn} ({kind})"
        if kind is _OFFER:
            if self._peer_size < 0:
                return f"{who}: offer at turn {turn} after the peer's empty offer"
            if not added:
                return f"{who}: offer at turn {turn} adds no condition"
            if not all(isinstance(term, str) for term in added):
                return f"{who}: offer at turn {turn} holds a term that is not a string"
            if size != self._peer_size + len(added):
                return (f"{who}: offer at turn {turn} states size {size}, "
                        f"expected {self._peer_size + len(added)}")
            return None
        if kind is _EMPTY:
            if not (self._offered() or turn == 1):
                return f"{who}: empty offer at turn {turn} answers no offer"
            if added or size:
                return f"{who}: empty offer at turn {turn} carries conditions"
            return None
        if kind is _ACCEPT and not self._offered():
            return f"{who}: accept at turn {turn}, but its last message was no offer"
        return None


def item_kind(item: Any) -> Kind:
    """Kind of a log item: an own ``Message`` or a stripped received record."""
    return item.kind if type(item) is Message else item[1]
