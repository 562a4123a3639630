"""The robot's side of a k-party round at a resource: request, negotiate, prove, follow grants.

A resource (a lift, a corridor's infrastructure node) runs its own controller,
``robethichor resource``: it fixes each round's roster from the requests it
receives, collects the proven pairwise outcomes, computes the order
(docs/multilateral.md) and grants the resource to one holder at a time, with
a lease and a fencing number (docs/fleet.md). This module is what one robot
does in such a round:

1. ``join`` sends the robot's signed ``Request``, and a new one every
   ``poll`` while it waits (the request is also its heartbeat: a robot that
   stops asking is passed over). The resource answers with its view of the
   round, so a lost statement costs one poll;
2. on the ``Roster`` it negotiates with every other member, pairwise, over
   the robot's own authenticated bilateral sessions (the Negotiation
   Manager's, unchanged), all pairs at once. A session a peer opened with us
   while we are in the round counts as that pair's negotiation (``claim``), so
   a pair is negotiated once whoever asked first;
3. a pair this robot lost by agreement is reported with its proof, the
   ``Accept`` it signs (the loser's own word, which a third party can check);
   a pair without agreement needs nothing: the resource decides it by first
   come on its own arrival clock. Outcome bits only: no condition, weight or
   utility ever leaves the robot;
4. on the ``Order`` it keeps the order and the reason of every place,
   recomputed from the outcome bits (``rank``, ``places_for``);
5. it follows the grants (``Lessee``). The robot *uses* the resource only
   between a ``Grant`` naming it and the first of: its release (``release``,
   or ``use_for`` seconds after the grant), or the lease's end minus the
   margin, timed from when it sent the request the grant answers (before the
   resource granted), so it has stopped before the resource may grant anyone
   else whatever the delays. Then it sends its ``Release``.

Every hold is kept (``holds``: fencing number, start and end on the
machine's monotonic clock and the wall clock) and told to ``on_hold`` as it
starts and as it ends, so a test can check from every robot's own intervals
that no two robots ever held at once.

Nothing here decides who goes first: the order and the grants are the
resource's signed statements, the pairwise outcomes the bilateral sessions'.
A pairwise session's PROCEED (its winner's decision) never lets the robot use
the resource; only a grant does.
"""

from __future__ import annotations

import logging
import threading
import time
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor

from robethichor._errors import InputError, RobEthiChorError
from robethichor.negotiation import (
    Accept,
    Done,
    Grant,
    Lessee,
    Order,
    Roster,
    Statement,
    places_for,
    rank,
)
from robethichor.transport import valid_name

from ._negotiation_manager import NegotiationManager, NegotiationRecord
from ._round_records import Hold, RoundRecord, RoundState, StatementLink

__all__ = ["Hold", "ResourceRounds", "RoundRecord", "RoundState", "StatementLink"]

_log = logging.getLogger(__name__)


class ResourceRounds:
    """Every k-party round of one robot, one at a time per resource (see the module docstring).

    ``manager`` runs the pairwise sessions; ``link`` carries the statements.
    ``margin`` (seconds) is how long before the lease ends the robot stops;
    ``poll`` how often a waiting robot asks again: four times within the
    resource's ``stale`` second, and no more, since every request costs the
    resource a signature check and an answer (at 0.1 s, thirty robots and five
    resources on two loaded cores answered so late that no robot held within a
    minute: tests/fleet/test_fleet_mesh.py); ``pair_timeout`` bounds
    each pairwise negotiation; ``repeat`` how often concessions are sent again
    until the order comes (a resource that restarted has lost them).
    """

    repeat = 1.0
    #: how long the later arrival waits for the earlier one's session before it opens the
    #: pair itself: two sessions of one pair crossing cost both a turn timeout, so long
    #: enough for a loaded host to get its HELLO out (a dead peer is decide's business)
    answer_wait = 8.0

    def __init__(
        self,
        *,
        name: str,
        manager: NegotiationManager,
        link: StatementLink,
        margin: float = 0.2,
        poll: float = 0.25,
        pair_timeout: float = 10.0,
        on_hold: Callable[[str, RoundRecord, Hold], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
        wall: Callable[[], float] = time.time,
    ) -> None:
        self.name = name
        self._manager = manager
        self._link = link
        self.margin = margin
        self.poll = poll
        self.pair_timeout = pair_timeout
        self._on_hold = on_hold
        #: called with (robot name, record) as the robot learns an order (a watcher's hook)
        self.on_order: Callable[[str, RoundRecord], None] | None = None
        self._clock = clock
        self._wall = wall
        self._lock = threading.RLock()
        self._changed = threading.Condition(self._lock)
        self._rounds: dict[str, RoundRecord] = {}  # id -> record, oldest first
        self._active: dict[str, RoundRecord] = {}  # resource -> the round not yet over
        self._listening: set[str] = set()
        self._pool = ThreadPoolExecutor(max_workers=32, thread_name_prefix=f"rounds-{name}")
        self._stopping = False
        self._timer = threading.Thread(target=self._run, name=f"rounds-{name}", daemon=True)
        self._timer.start()

    # -- the robot's requests ---------------------------------------------------------

    def join(self, resource: str, *, tasks: Sequence[str] = (), timeout: float = 30.0,
             use_for: float | None = None) -> RoundRecord:
        """Join ``resource``'s next round; return once the order is known (or ``timeout``).

        A robot already in a round at ``resource`` waits on that round.
        """
        if not valid_name(resource):
            raise InputError(f"not a resource name: {resource!r} ([A-Za-z0-9_.-]{{1,64}})",
                             term=resource)
        with self._lock:
            if self._stopping:
                raise InputError("the robot is shutting down")
            listen = resource not in self._listening
            self._listening.add(resource)
        if listen:
            self._link.listen(resource, self._on_statement)
        with self._lock:
            record = self._active.get(resource)
            if record is None:
                lessee = Lessee(self.name, resource, seq_base=time.time_ns() // 1000,
                                margin=self.margin, poll=self.poll)
                record = RoundRecord(id=uuid.uuid4().hex, resource=resource,
                                     tasks=tuple(tasks), requested_at=self._wall(),
                                     use_for=use_for, lessee=lessee)
                record.asked_at = self._clock()
                self._rounds[record.id] = record
                self._active[resource] = record
                self._trim()
                self._send(record, lessee.request(record.asked_at))
                self._changed.notify_all()
            deadline = self._clock() + timeout
            while not record.order and record.state is not RoundState.LEFT:
                left = deadline - self._clock()
                if left <= 0:
                    break
                self._changed.wait(left)
            if not record.order and record.state is not RoundState.LEFT:
                self._leave(record, f"no order from {resource} within {timeout:g} s")
            return record

    def release(self, resource: str) -> RoundRecord:
        """Stop using ``resource`` now and hand it on; before its turn, leave the round."""
        with self._lock:
            record = self._active.get(resource)
            if record is None:
                raise InputError(f"this robot is in no round at {resource!r}", term=resource)
            if record.state is RoundState.HOLDING:
                self._stop(record, "released")
            else:
                self._leave(record, "left the round before its turn")
            return record

    def record(self, round_id: str) -> RoundRecord | None:
        with self._lock:
            return self._rounds.get(round_id)

    def records(self) -> list[RoundRecord]:
        with self._lock:
            return list(self._rounds.values())

    def holding(self) -> list[str]:
        """The resources this robot holds now."""
        with self._lock:
            return sorted(r.resource for r in self._active.values()
                          if r.state is RoundState.HOLDING)

    def wait(self, record: RoundRecord, until: Callable[[RoundRecord], bool], *,
             timeout: float) -> bool:
        """Block until ``until(record)`` holds (checked on every change), at most ``timeout``."""
        with self._lock:
            return self._changed.wait_for(lambda: until(record), timeout=timeout)

    def in_round_with(self, peer: str) -> RoundRecord | None:
        """The active round whose roster has ``peer`` and no outcome for it yet."""
        with self._lock:
            for record in self._active.values():
                if record.state is RoundState.NEGOTIATING and peer in record.members() \
                        and peer not in record.pairs:
                    return record
            return None

    def close(self) -> None:
        """Stop: a holding robot stops using the resource and releases it."""
        with self._lock:
            if self._stopping:
                return
            self._stopping = True
            for record in list(self._active.values()):
                if record.state is RoundState.HOLDING:
                    self._stop(record, "closed")
            self._changed.notify_all()
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._timer.join(timeout=5.0)

    # -- from the session layer -------------------------------------------------------

    def claim(self, record: NegotiationRecord) -> bool:
        """A session a peer opened with us ended: that pair's outcome, if we share a round.

        Returns whether a round took it (the Mission Controller then must not
        act on its decision: only a grant lets the robot use the resource).
        """
        with self._lock:
            current = self.in_round_with(record.peer)
            if current is not None:
                self._take(current, record.peer, record)
                return True
            # A peer that got the roster before us may have negotiated already: keep it
            # for the roster we are waiting for.
            for waiting in self._active.values():
                if waiting.state is RoundState.REQUESTED:
                    waiting.early[record.peer] = record
                    return True
            return False

    # -- from the resource ------------------------------------------------------------

    def _on_statement(self, statement: Statement) -> None:
        with self._lock:
            if self._stopping:
                return
            record = self._active.get(getattr(statement, "resource", ""))
            if record is None:
                if isinstance(statement, Order):
                    self._late_order(statement)
                return  # not a round of ours (late, or we left)
            if isinstance(statement, Grant):
                self._on_grant(record, statement)
            elif isinstance(statement, Order):
                self._on_order(record, statement)
            elif isinstance(statement, Roster):
                self._on_roster(record, statement)

    def _on_roster(self, record: RoundRecord, roster: Roster) -> None:
        names = [name for name, _ in roster.members]
        if self.name not in names or roster.round == record.round:
            return
        if record.state not in (RoundState.REQUESTED, RoundState.NEGOTIATING,
                                RoundState.WAITING):
            return  # holding or done: this round is ours until we stop
        # A first roster, or a new round: the resource restarted and forgot the old one
        # (our requests put us in the new one), so everything starts over.
        record.round = roster.round
        record.roster = tuple(roster.members)
        record.pairs, record.accepts, record.done, record.failed = {}, [], None, set()
        record.order, record.reasons, record.ordered_at = (), (), None
        record.ordered_mono = None
        record.state = RoundState.NEGOTIATING
        record.roster_at = self._clock()
        # Each pair is opened by its earlier arrival (the roster's order); the later one
        # answers, and opens it itself only if no session came within ``answer_wait``
        # (its peer may be slow or gone). Sessions that ended before our roster came
        # (``_early``) are the pairs' too.
        me = names.index(self.name)
        for peer, result in list(record.early.items()):
            if peer in names:
                self._take(record, peer, result)
        record.early.clear()
        for index, peer in enumerate(names):
            if peer != self.name and peer not in record.pairs:
                delay = 0.0 if index > me else self.answer_wait
                self._pool.submit(self._negotiate, record, roster.round, peer, delay)
        self._check_done(record)
        self._changed.notify_all()

    def _negotiate(self, record: RoundRecord, round_id: str, peer: str, delay: float) -> None:
        with self._lock:
            if delay > 0:  # the peer opens this pair; we wait for its session to end
                self._changed.wait_for(lambda: record.round != round_id or peer in record.pairs
                                       or self._stopping, timeout=delay)
            if record.round != round_id or peer in record.pairs or self._stopping:
                return
        try:
            result = self._manager.negotiate(peer, tasks=record.tasks or None,
                                             resource=record.resource,
                                             timeout=self.pair_timeout)
        except RobEthiChorError as error:
            _log.info("round %s at %s: no negotiation with %s (%s)", round_id,
                      record.resource, peer, type(error).__name__)
            with self._lock:
                if record.round == round_id:
                    record.failed.add(peer)  # unfinished: the resource decides it by first come
                    self._check_done(record)
            return
        with self._lock:
            if record.round == round_id:
                self._take(record, peer, result)

    def _take(self, record: RoundRecord, peer: str, result: NegotiationRecord) -> None:
        """One pair is over: keep its outcome; a loss goes to the resource, signed."""
        if peer in record.pairs or record.round is None:
            return
        record.pairs[peer] = result
        if result.outcome == "loser":
            starter = result.starter or peer
            accept = Accept(record.resource, record.round, winner=peer, loser=self.name,
                            rounds=result.rounds, starter=starter)
            record.accepts.append(accept)
            record.accepts_sent = self._clock()
            self._send(record, accept)
        self._check_done(record)
        self._changed.notify_all()

    def _check_done(self, record: RoundRecord) -> None:
        """Every pair of ours is over: say so (signed), so the resource need not wait."""
        peers = [p for p in record.members() if p != self.name]
        if record.done is not None or any(p not in record.pairs and p not in record.failed
                                          for p in peers):
            return
        assert record.round is not None
        record.done = Done(record.resource, record.round, self.name, tuple(sorted(peers)))
        record.accepts_sent = self._clock()
        self._send(record, record.done)

    def _on_order(self, record: RoundRecord, order: Order) -> None:
        members = [name for name, _ in order.members]
        if order.round != record.round:
            # The resource put us in a later round: it passed us over (a request of ours
            # came late under load, or a grant's lease ran out before it reached us) and
            # our next request joined a new one. A round of one has no roster, and a lost
            # roster is not sent again once the order is known: the order alone says we
            # are in it. Until our turn, a later round replaces the one we waited in.
            if self.name not in members or record.state not in (
                    RoundState.REQUESTED, RoundState.NEGOTIATING, RoundState.WAITING):
                return
            record.round, record.roster = order.round, tuple(order.members)
            record.pairs, record.accepts, record.done, record.failed = {}, [], None, set()
            record.order = ()
        elif record.order:
            return
        _, overruled = rank(members, order.arrivals, order.outcomes)
        record.order = tuple(order.order)
        record.reasons = tuple(p.reason for p in places_for(order.order, order.outcomes,
                                                             overruled))
        record.ordered_at = self._wall()
        record.ordered_mono = self._clock()
        if record.state in (RoundState.REQUESTED, RoundState.NEGOTIATING):
            record.state = RoundState.WAITING
        self._changed.notify_all()
        if self.on_order is not None:
            try:
                self.on_order(self.name, record)
            except Exception:  # an observer's bug must not stop the round
                _log.exception("order observer failed")

    def _late_order(self, order: Order) -> None:
        """The order of a round this robot has already finished, arriving after its grant.

        The order is broadcast, a grant sent to its holder: Zenoh delivers the two on
        different subscriptions, so the first in the order can get, use and release
        its grant before the order reaches it (seen under load). The record still
        learns the order it was served in, and ``join`` returns with it; nothing
        else changes (the round is over for this robot).
        """
        for record in reversed(self._rounds.values()):
            if record.resource == order.resource and record.round == order.round:
                if not record.order and self.name in (n for n, _ in order.members):
                    self._on_order(record, order)
                return

    def _on_grant(self, record: RoundRecord, grant: Grant) -> None:
        if grant.holder != self.name or record.state not in (
                RoundState.REQUESTED, RoundState.NEGOTIATING, RoundState.WAITING):
            return
        now = self._clock()
        if not record.lessee.on_grant(grant, now) or record.lessee.until is None:
            return  # stale, replayed, or a lease already over: never a reason to use it
        record.fencing = grant.fencing
        record.state = RoundState.HOLDING
        hold = Hold(fencing=grant.fencing, start=now, start_wall=self._wall(),
                    stop_by=record.lessee.until)
        if record.use_for is not None and now + record.use_for < hold.stop_by:
            hold.stop_by, hold.by_use = now + record.use_for, True
        record.holds.append(hold)
        self._changed.notify_all()
        self._tell(record, hold)

    # -- holding ----------------------------------------------------------------------

    def _stop(self, record: RoundRecord, why: str) -> None:
        """Stop using the resource: the interval ends *before* the release leaves."""
        hold = record.holds[-1]
        hold.end = self._clock()
        hold.end_wall = self._wall()
        hold.ended = why
        record.state = RoundState.DONE
        self._active.pop(record.resource, None)
        self._changed.notify_all()
        self._tell(record, hold)
        release = record.lessee.release(self._clock())
        if release is not None:
            self._send(record, release)

    def _leave(self, record: RoundRecord, why: str) -> None:
        record.state = RoundState.LEFT
        record.error = why
        record.lessee.release(self._clock())  # stop asking: the resource passes us over
        if self._active.get(record.resource) is record:
            self._active.pop(record.resource)
        self._changed.notify_all()

    def _send(self, record: RoundRecord, statement: Statement) -> None:
        try:
            self._link.send(record.resource, statement)
        except Exception:  # the network is gone: the next poll tries again
            _log.exception("sending to %s failed", record.resource)

    def _tell(self, record: RoundRecord, hold: Hold) -> None:
        if self._on_hold is not None:
            try:
                self._on_hold(self.name, record, hold)
            except Exception:  # an observer's bug must not keep the robot holding
                _log.exception("hold observer failed")

    def _run(self) -> None:
        """The timer: stop in time; ask again while waiting (and repeat our concessions)."""
        with self._lock:
            while not self._stopping:
                now = self._clock()
                wake = now + self.poll
                for record in list(self._active.values()):
                    lessee = record.lessee
                    if record.state is RoundState.HOLDING:
                        hold = record.holds[-1]
                        if now >= hold.stop_by or not lessee.holding(now):
                            self._stop(record, "used" if hold.by_use else "lease")
                        else:
                            wake = min(wake, hold.stop_by)
                        continue
                    if lessee.due(now):
                        self._send(record, lessee.request(now))
                    said: list[Statement] = [*record.accepts,
                                             *([record.done] if record.done else [])]
                    if said and not record.order and now - record.accepts_sent >= self.repeat:
                        record.accepts_sent = now
                        for statement in said:  # lost, or a restarted resource
                            self._send(record, statement)
                self._changed.wait(max(0.001, wake - self._clock()))

    def _trim(self, keep: int = 200) -> None:
        while len(self._rounds) > keep:
            oldest = next(iter(self._rounds))
            if self._rounds[oldest] in self._active.values():
                break
            del self._rounds[oldest]
