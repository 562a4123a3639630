"""One robot's side of a k-party round for one resource over an unreliable network.

Why one module of this size: the three phases below share one state (pairs,
reports, view, grants) and one safety argument (at most one holder); split
across modules, the argument would have to be read in pieces.

A pure state machine like ``Negotiator`` and the bilateral session: no I/O,
no clock, no randomness. The caller feeds it messages (``receive``), time
(``tick``), liveliness losses (``peer_lost``) and the end of its own use of
the resource (``release``), each with its ``now``, and sends what it returns.
``holding`` turns true when the robot may use the resource.

A round has a fixed roster (name -> arrival time) that every member is given
when the round opens; a robot that arrives later joins the next round. Three
phases run in every member:

1. **Pairwise negotiations.** With every peer the robot runs the bilateral
   ``Negotiator``; the earlier arrival of the pair starts. A lost message is
   re-sent every ``retransmit``; a repeated message is answered by re-sending
   the reply (so a lost ACCEPT costs a delay, not the pair). A pair without
   progress for ``pair_timeout`` is abandoned and reported *unfinished*.
2. **Reports.** When all its pairs are settled the robot broadcasts its
   report: for each peer, who preceded whom, on which basis and in how many
   rounds (outcome bits only, never a condition); the report never changes.
   A robot's *view* is ``rank`` over the whole roster once it holds every
   member's report, the dead left out afterwards. A pair both ends report
   alike gives that edge; a pair they report differently, or that either
   reports unfinished, is decided by first come first served.
   **The view is fixed once computed**: a later death only removes the dead
   robot from it, never reorders the living. A robot that is done may already
   have reported its order and left, so nothing learnt later may change it.
   **Fallback.** A member that died before its report reached this robot
   leaves a hole nobody can fill, so this robot goes by first come over the
   live members (``fallback``), computed from the roster alone. Its REQUEST
   and GRANT messages say so (body ``("first-come",)``), and a robot neither
   holding nor served that hears it adopts first come too: a holder needs every live
   peer's grant, so it learns of a live first-come robot before it is served,
   and two live robots never defer each other for ever over two orders.
   **Ranked, once served.** A robot served in the ranked order tags its
   grants and releases ``("ranked",)``, as does every robot that heard the
   tag; a robot that hears it, neither holding nor served, goes back to its
   ranked view and never adopts first come again. Every robot alive when the
   ranked robot held had the ranked view (a first-come grant would have made
   the holder adopt first come), so a first-come tag arriving afterwards is a
   dead robot's late message; without this rule two deaths at the wrong
   moments left some robots on first come and the served one on the ranked
   order (docs/fleet.md).
3. **Hand-over** (Ricart-Agrawala with irrevocable grants). With a view, the
   robot requests the resource from every live peer. A robot grants a
   request when it is not holding and either has been served or, in its
   view, the requester goes before it; otherwise it defers the request until
   that changes. A grant is a promise: the granter does not take the resource
   until the grantee has released it (RELEASE) or is dead (liveliness). A
   robot holds when it has every live peer's grant and owes no grant to a
   live peer that has not released, except to a peer that also granted it
   and whom first come first served puts after it.

**At most one holder**, whatever the views: suppose X and Z hold at once. X
holds, so Z granted X before and, not having been served, is bound by that
grant until X releases; Z nevertheless holds, so first come favours Z over X.
Symmetrically first come favours X over Z: a contradiction, since
``(arrival, name)`` is a strict order that both compute from the roster. The
argument assumes that messages are authentic (a member's grant cannot be
forged: the authenticated sessions' job) and that a robot reported dead by
liveliness is dead (crash-stop); replays, duplicates, losses, reordering and
intruders are harmless because grants and releases name the round and the
requester, and because a robot re-evaluates a request on every change. With
no crash, every view is the same (the same reports over the same roster) and
the robots hold in exactly that order; with a crash after every report had
reached every robot, they keep that order without the dead.

Privacy: the pairwise ``Negotiator`` drops the peer's terms when the pair
ends, and is itself dropped then; reports carry outcome bits only.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, NamedTuple

from ._messages import Kind, Message, Outcome, Role
from ._multilateral import Basis, PairOutcome, rank
from ._party import Party
from ._protocol import Negotiator, ProtocolError
from ._strategies import Strategy

__all__ = ["BROADCAST", "MAX_QUEUE_MESSAGE_BYTES", "QueueConfig", "QueueKind", "QueueMember",
           "QueueMessage", "UNFINISHED", "decode_queue", "encode_queue"]

_KIND_VALUES = frozenset(k.value for k in Kind)

#: Largest encoded message a member accepts from the wire (a report of 64 peers fits).
MAX_QUEUE_MESSAGE_BYTES = 64 * 1024

#: The receiver of a message for every member of the round.
BROADCAST = "*"
#: The body of a REQUEST or GRANT whose sender goes by first come (the fallback).
_FIRST_COME_TAG = ("first-come",)
#: "a robot was served in the ranked order": a served robot's grants and releases,
#: and then every message of a robot that heard it, carry it
_RANKED_TAG = ("ranked",)
_TAGS = (_FIRST_COME_TAG, _RANKED_TAG)
#: The basis a report gives a pair that was abandoned.
UNFINISHED = "unfinished"


class QueueKind(StrEnum):
    """The messages of a round."""

    PAIR = "pair"          # one bilateral protocol message: (kind, turn, added, size)
    REPORT = "report"      # the sender's pairwise outcome bits
    REQUEST = "request"    # the sender asks for the resource
    GRANT = "grant"        # the sender grants the receiver's request
    RELEASE = "release"    # the sender is done with the resource


#: The kinds that may carry a tag (``_FIRST_COME_TAG``, ``_RANKED_TAG``).
_TAGGED = frozenset((QueueKind.GRANT, QueueKind.REQUEST, QueueKind.RELEASE))
#: A pair message's kind from its wire value (a dict lookup, not ``Kind(value)``).
_KIND_OF = {k.value: k for k in Kind}


class QueueMessage(NamedTuple):
    """One message of a round; ``receiver`` is a member or ``BROADCAST``."""

    kind: QueueKind
    round: str
    sender: str
    receiver: str
    body: tuple[Any, ...] = ()


def encode_queue(message: QueueMessage) -> bytes:
    """The message as compact JSON bytes (the one wire codec of the queue)."""
    return json.dumps([str(message.kind), message.round, message.sender, message.receiver,
                       message.body], separators=(",", ":")).encode()


def _tuples(value: Any) -> Any:
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


def decode_queue(data: bytes) -> QueueMessage | None:
    """A message from the wire, or ``None`` for bytes that are not one (never raises).

    Only the shape is checked here; ``QueueMember.receive`` checks the content.
    """
    if len(data) > MAX_QUEUE_MESSAGE_BYTES:
        return None
    try:
        kind, round_id, sender, receiver, body = json.loads(data)
        if not all(isinstance(v, str) for v in (round_id, sender, receiver)) \
                or not isinstance(body, list):
            return None
        return QueueMessage(QueueKind(kind), round_id, sender, receiver, _tuples(body))
    except (ValueError, TypeError, RecursionError):
        return None


@dataclass(frozen=True, slots=True)
class QueueConfig:
    """Timing in the caller's unit: re-send period and the pair's no-progress timeout."""

    retransmit: float = 0.05
    pair_timeout: float = 2.0


class _Pair:
    __slots__ = ("last_out", "machine", "progress")

    def __init__(self, machine: Negotiator, now: float) -> None:
        self.machine: Negotiator | None = machine
        self.last_out: Message | None = None
        self.progress = now


def _first_come(arrivals: Mapping[str, float], a: str, b: str) -> str:
    return a if (arrivals[a], a) < (arrivals[b], b) else b


class QueueMember:
    """One robot in one round for one resource (see the module docstring)."""

    def __init__(
        self,
        party: Party,
        *,
        me: str,
        roster: Mapping[str, float],
        round_id: str,
        strategy: Strategy | str | None = None,
        config: QueueConfig | None = None,
    ) -> None:
        if me not in roster:
            raise ValueError(f"{me!r} is not in the round's roster")
        if len(roster) < 2:
            raise ValueError("a round needs at least two members")
        self.me = me
        self.round = round_id
        self.arrivals = {name: float(t) for name, t in roster.items()}
        self._peers = tuple(n for n in self.arrivals if n != me)  # the roster is fixed
        self._party: Party | None = party
        self._strategy = strategy
        self._cfg = config or QueueConfig()
        self.dead: set[str] = set()
        self._pairs: dict[str, _Pair] = {}
        self._settled: dict[str, tuple[str, str, int, str]] = {}
        self.reports: dict[str, dict[str, tuple[str, str, int, str]]] = {}
        self._report_body: tuple[tuple[Any, ...], ...] | None = None
        self.view: tuple[str, ...] | None = None
        self._view_key: tuple[int, int] = (-1, -1)
        self.requested = False
        self.holding = False
        self.served = False
        self.grants_from: set[str] = set()
        self.granted_to: set[str] = set()
        self.deferred: set[str] = set()
        self.released: set[str] = set()
        self.heard_request: set[str] = set()
        self.dropped: dict[str, int] = {}
        self._last_retransmit = 0.0
        self._started = False
        self._fallback = False
        self._ranked_view: tuple[str, ...] | None = None  # the ranked order, once computed
        self._ranked_final = False  # someone was served in the ranked order

    # -- read-only ---------------------------------------------------------------------

    @property
    def peers(self) -> list[str]:
        return list(self._peers)

    @property
    def live(self) -> list[str]:
        return [n for n in self.arrivals if n not in self.dead]

    @property
    def report(self) -> dict[str, tuple[str, str, int, str]] | None:
        return self.reports.get(self.me)

    # -- events ------------------------------------------------------------------------

    def start(self, now: float) -> list[QueueMessage]:
        """Open the pairwise negotiations; the starter of each pair sends its first offer."""
        if self._started:
            raise RuntimeError("round already started")
        self._started = True
        self._last_retransmit = now
        out: list[QueueMessage] = []
        assert self._party is not None
        for peer in self.peers:
            starts = _first_come(self.arrivals, self.me, peer) == self.me
            pair = _Pair(Negotiator(self._party, strategy=self._strategy, starts=starts,
                                    peer=peer), now)
            self._pairs[peer] = pair
            if starts:
                out += self._pair_send(peer, pair, pair.machine.start())  # type: ignore[union-attr]
            self._settle_if_done(peer, pair)
        return out + self._after_change()

    def receive(self, msg: Any, now: float) -> list[QueueMessage]:
        """One message from the network; anything unexpected is dropped and counted."""
        reason = self._check(msg)
        if reason is not None:
            self._drop(reason)
            return []
        kind = msg.kind
        if kind is QueueKind.PAIR:
            return self._on_pair(msg, now)
        if kind is QueueKind.REPORT:
            return self._on_report(msg)
        if msg.body == _FIRST_COME_TAG:
            self._hear_first_come()
        elif msg.body == _RANKED_TAG:
            self._hear_ranked()
        if kind is QueueKind.REQUEST:
            return self._on_request(msg.sender)
        if kind is QueueKind.GRANT:
            self.grants_from.add(msg.sender)
            return self._after_change()
        self.released.add(msg.sender)  # RELEASE
        self.granted_to.discard(msg.sender)
        return self._after_change()

    def tick(self, now: float) -> list[QueueMessage]:
        """Time passes: abandon stalled pairs; every ``retransmit``, re-send what is unanswered."""
        if not self._started:
            return []
        out: list[QueueMessage] = []
        for peer, pair in list(self._pairs.items()):
            if pair.machine is not None and now - pair.progress >= self._cfg.pair_timeout:
                pair.machine.abort()
                self._settle(peer, pair, unfinished=True)
        if now - self._last_retransmit >= self._cfg.retransmit:
            self._last_retransmit = now
            out += self._retransmit(now)
        return out + self._after_change()

    def peer_lost(self, name: str, now: float) -> list[QueueMessage]:
        """Liveliness says ``name`` is gone: drop it from the round and go on."""
        if name == self.me or name not in self.arrivals or name in self.dead:
            return []
        self.dead.add(name)
        pair = self._pairs.pop(name, None)
        if pair is not None and pair.machine is not None:
            pair.machine.abort()
        self._settled.pop(name, None)
        for group in (self.grants_from, self.granted_to, self.deferred):
            group.discard(name)
        return self._after_change()

    def release(self, now: float) -> list[QueueMessage]:
        """The robot is done with the resource: tell everyone, grant every deferred request."""
        if not self.holding:
            raise RuntimeError(f"{self.me} does not hold the resource")
        self.holding = False
        self.served = True
        if not self._fallback:
            self._ranked_final = True  # from now on our grants and releases say so
        out = [self._msg(QueueKind.RELEASE, BROADCAST, self._tag())]
        return out + self._after_change()

    # -- phases ------------------------------------------------------------------------

    def _on_pair(self, msg: QueueMessage, now: float) -> list[QueueMessage]:
        peer = msg.sender
        pair = self._pairs.get(peer)
        if pair is None:
            self._drop("late")
            return []
        kind, turn, added, size = msg.body
        message = Message(_KIND_OF[kind], turn, tuple(added), size)
        last = pair.last_out
        if last is not None and turn == last.turn - 1:
            # The peer repeats what we answered: our answer was lost; send it again.
            self._drop("duplicate")
            return [self._msg(QueueKind.PAIR, peer, tuple(last))]
        machine = pair.machine
        if machine is None or not machine.expects(message):
            self._drop("out-of-turn")
            return []
        try:
            reply = machine.receive(message)
        except ProtocolError:
            self._drop("invalid")
            return []
        pair.progress = now
        out = self._pair_send(peer, pair, reply) if reply is not None else []
        self._settle_if_done(peer, pair)
        return out + self._after_change()

    def _pair_send(self, peer: str, pair: _Pair, message: Message) -> list[QueueMessage]:
        pair.last_out = message
        return [self._msg(QueueKind.PAIR, peer, (str(message.kind), message.turn,
                                                 tuple(message.added), message.size))]

    def _settle_if_done(self, peer: str, pair: _Pair) -> None:
        if pair.machine is not None and pair.machine.finished:
            self._settle(peer, pair)

    def _settle(self, peer: str, pair: _Pair, *, unfinished: bool = False) -> None:
        machine = pair.machine
        assert machine is not None
        starter = self.me if machine.starts else peer
        if unfinished:
            entry = (_first_come(self.arrivals, self.me, peer), UNFINISHED, machine.rounds,
                     starter)
        elif machine.outcome is Outcome.WINNER:
            entry = (self.me, str(Basis.AGREEMENT), machine.rounds, starter)
        elif machine.outcome is Outcome.LOSER:
            entry = (peer, str(Basis.AGREEMENT), machine.rounds, starter)
        else:
            entry = (_first_come(self.arrivals, self.me, peer), str(Basis.FIRST_COME),
                     machine.rounds, starter)
        self._settled[peer] = entry
        pair.machine = None  # the peer's terms go with the negotiator

    def _on_report(self, msg: QueueMessage) -> list[QueueMessage]:
        if msg.sender in self.reports:
            self._drop("duplicate")
            return []
        entries: dict[str, tuple[str, str, int, str]] = {}
        for item in msg.body:
            if not (isinstance(item, tuple) and len(item) == 5):
                self._drop("malformed")
                return []
            peer, first, basis, rounds, starter = item
            if (peer not in self.arrivals or peer == msg.sender or peer in entries
                    or first not in (peer, msg.sender) or starter not in (peer, msg.sender)
                    or basis not in (Basis.AGREEMENT, Basis.FIRST_COME, UNFINISHED)
                    or not isinstance(rounds, int) or isinstance(rounds, bool) or rounds < 0):
                self._drop("malformed")
                return []
            entries[peer] = (first, basis, rounds, starter)
        self.reports[msg.sender] = entries
        return self._after_change()

    def _on_request(self, requester: str) -> list[QueueMessage]:
        self.heard_request.add(requester)
        if requester in self.granted_to:
            return [self._grant(requester)]  # our grant was lost
        self.deferred.add(requester)
        return self._after_change()

    def _may_grant(self, requester: str) -> bool:
        if self.holding or self.view is None:
            return False
        if self.served:
            return True
        view = self.view
        return requester in view and view.index(requester) < view.index(self.me)

    @property
    def fallback(self) -> bool:
        """Whether the round goes by first come (a member died before its report came)."""
        return self._fallback

    def _compute_view(self) -> tuple[str, ...] | None:
        if self.view is not None:
            # Fixed once computed: a later death drops the dead robot from the
            # hand-over and never reorders the living (a robot that is done may have
            # reported this order and left already).
            return tuple(n for n in self.view if n not in self.dead)
        members = list(self.arrivals)
        missing = [n for n in members if n not in self.reports]
        if any(n not in self.dead for n in missing):
            return None
        if missing or self._fallback:
            # A member died before its report reached us: its pairs cannot be read,
            # so the round goes by first come, from the roster alone.
            self._fallback = True
            return tuple(sorted(self.live, key=lambda n: (self.arrivals[n], n)))
        outcomes = []
        for i, a in enumerate(members):
            for b in members[i + 1:]:
                ea, eb = self.reports[a].get(b), self.reports[b].get(a)
                if ea is not None and eb is not None and ea[:2] == eb[:2] \
                        and ea[1] != UNFINISHED:
                    first, basis, rounds, starter = ea
                else:
                    first = _first_come(self.arrivals, a, b)
                    basis = Basis.FIRST_COME
                    rounds = max(ea[2] if ea else 0, eb[2] if eb else 0)
                    starter = (ea or eb or (first, "", 0, first))[3]
                second = b if first == a else a
                outcomes.append(PairOutcome(first, second, Basis(basis), rounds, starter))
        # Ranked over the whole roster, a robot dead since then included, and only
        # then are the dead left out: removing a robot never reorders the rest.
        order, _ = rank(members, self.arrivals, outcomes)
        self._ranked_view = tuple(order)
        return tuple(n for n in order if n not in self.dead)

    def _after_change(self) -> list[QueueMessage]:
        """Re-derive everything that depends on the state; return what that makes us send."""
        out: list[QueueMessage] = []
        if self.me not in self.reports and all(
                p in self._settled for p in self._peers if p not in self.dead):
            self.reports[self.me] = dict(self._settled)
            self._party = None  # negotiation is over: the robot's own data is not needed
            out.append(self._report_message())
        key = (len(self.reports), len(self.dead))  # both only ever grow
        if key != self._view_key:
            self._view_key = key
            self.view = self._compute_view()
        if self.view is not None and not self.requested and not self.served:
            self.requested = True
            out.append(self._request(BROADCAST))
        for requester in sorted(self.deferred) if self.deferred else ():
            if requester in self.dead:
                self.deferred.discard(requester)
            elif self._may_grant(requester):
                self.deferred.discard(requester)
                self.granted_to.add(requester)
                out.append(self._grant(requester))
        if not self.holding and self._may_hold():
            self.holding = True
        return out

    def _may_hold(self) -> bool:
        if self.served or not self.requested or self.view is None:
            return False
        dead, grants, released = self.dead, self.grants_from, self.released
        # a peer that released never holds again: its RELEASE stands for its grant
        if any(p not in grants and p not in released and p not in dead for p in self._peers):
            return False
        owed = [z for z in self.granted_to
                if z in self.arrivals and z not in dead and z not in released]
        return all(_first_come(self.arrivals, self.me, z) == self.me for z in owed)

    def _retransmit(self, now: float) -> list[QueueMessage]:
        out: list[QueueMessage] = []
        for peer, pair in self._pairs.items():
            last = pair.last_out
            # only a pair silent for a whole period: a busy pair is not flooded
            if pair.machine is not None and last is not None \
                    and pair.machine.role is Role.RECEIVER \
                    and now - pair.progress >= self._cfg.retransmit:
                out.append(self._msg(QueueKind.PAIR, peer, (
                    str(last.kind), last.turn, tuple(last.added), last.size)))
        live_peers = [p for p in self.live if p != self.me]
        if self.me in self.reports:
            # A peer that requested or released had a view, hence our report.
            for p in live_peers:
                if p not in self.heard_request and p not in self.released:
                    out.append(self._report_message(p))
        if self.requested and not self.served and not self.holding:
            for p in live_peers:
                if p not in self.grants_from:
                    out.append(self._request(p))
        if self.served:
            for p in live_peers:
                if p not in self.released:
                    out.append(self._msg(QueueKind.RELEASE, p, self._tag()))
        return out

    # -- helpers -----------------------------------------------------------------------

    def _report_message(self, receiver: str = BROADCAST) -> QueueMessage:
        if self._report_body is None:  # our report never changes once made
            mine = self.reports[self.me]
            self._report_body = tuple((peer, *mine[peer]) for peer in sorted(mine))
        return self._msg(QueueKind.REPORT, receiver, self._report_body)

    def _tag(self) -> tuple[Any, ...]:
        if self._fallback:
            return _FIRST_COME_TAG
        return _RANKED_TAG if self._ranked_final else ()

    def _grant(self, requester: str) -> QueueMessage:
        return self._msg(QueueKind.GRANT, requester, self._tag())

    def _request(self, receiver: str) -> QueueMessage:
        return self._msg(QueueKind.REQUEST, receiver, self._tag())

    def _hear_first_come(self) -> None:
        """A member goes by first come: follow it, unless holding or already served.

        Two live robots with different views could defer each other for ever; the
        fallback is the order both can compute, so the ranked one adopts it. A robot
        that holds or was served keeps the order it is served in (it may report it
        and leave).
        """
        if self._fallback or self.served or self.holding or self._ranked_final:
            return
        self._fallback = True
        if self.view is not None:
            self.view = tuple(sorted(self.live, key=lambda n: (self.arrivals[n], n)))

    def _hear_ranked(self) -> None:
        """Someone was served in the ranked order: keep it, or go back to it, for good.

        The robot served in the ranked order held with every live peer's grant,
        and a first-come grant would have made it adopt first come first, so
        every robot alive then had the ranked view. A first-come tag can only
        reach one afterwards late, from a robot already dead when the ranked
        robot held. So a robot that hears this tag, neither holding nor served,
        drops a first come it adopted, restores its ranked view and refuses first
        come from then on; it passes the tag on, so that every live robot does.
        """
        if self._ranked_final or self.served or self.holding:
            return
        if self._fallback:
            if self._ranked_view is None:
                return  # it never had the ranked view: cannot happen (see above)
            self._fallback = False
            self.view = tuple(n for n in self._ranked_view if n not in self.dead)
        self._ranked_final = True

    def _msg(self, kind: QueueKind, receiver: str, body: tuple[Any, ...] = ()) -> QueueMessage:
        return QueueMessage(kind, self.round, self.me, receiver, body)

    def _drop(self, reason: str) -> None:
        self.dropped[reason] = self.dropped.get(reason, 0) + 1

    def _check(self, msg: Any) -> str | None:
        """Why ``msg`` is not for this member now, or ``None`` if it may be handled."""
        if not isinstance(msg, QueueMessage) or not isinstance(msg.body, tuple):
            return "malformed"
        kind = msg.kind
        if type(kind) is not QueueKind:
            return "malformed"
        if msg.round != self.round:
            return "wrong-round"
        if msg.sender not in self.arrivals or msg.sender == self.me:
            return "third-party"
        if msg.receiver not in (self.me, BROADCAST):
            return "third-party"
        if msg.sender in self.dead:
            return "late"
        body = msg.body
        if kind is QueueKind.PAIR:
            if len(body) != 4 or body[0] not in _KIND_VALUES \
                    or not isinstance(body[1], int) or isinstance(body[1], bool) \
                    or not isinstance(body[2], tuple) \
                    or not all(isinstance(t, str) for t in body[2]) \
                    or not isinstance(body[3], int) or isinstance(body[3], bool):
                return "malformed"
        elif kind is QueueKind.GRANT and msg.receiver != self.me:
            return "third-party"
        if kind in _TAGGED and body in _TAGS:
            return None
        if kind is not QueueKind.REPORT and kind is not QueueKind.PAIR and body:
            return "malformed"
        return None
