"""A fault-injection transport: two sessions, one simulated network, one simulated clock.

The session layer claims that no fault on the wire can make both robots take
the contended resource, and that each robot decides within a bounded time.
Claims like that are only believable after many adversarial runs, and real
networks are too slow and too polite for that, so this module runs both sides
of a negotiation in-process on a discrete-event clock and a seeded RNG. Every
message goes through the real byte encoding and can be dropped, duplicated,
delayed, reordered or corrupted; junk, other sessions' and third agents'
messages are injected; one party can crash at a random point (liveliness then
tells the survivor after a lease) or freeze for a while (its input and timers
pile up and are handled late, in a random interleaving); the network can be cut
for an interval. Runs are reproducible from the seed.

The responder's session is created when the first HELLO reaches it, as the
Zenoh adapter does; if no HELLO ever arrives, the responder never negotiates.
"""

from __future__ import annotations

import heapq
import random
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum

from robethichor.transport._session import Session
from robethichor.transport._wire import Envelope, WireKind, decode, encode

__all__ = ["FaultInjectionTransport", "FaultPlan", "Side", "SimulationReport"]


class Side(StrEnum):
    """The two parties of a simulated negotiation."""

    INITIATOR = "initiator"
    RESPONDER = "responder"


@dataclass(frozen=True, slots=True)
class FaultPlan:
    """Which faults one simulated run injects (probabilities are per message).

    ``delay`` bounds the one-way latency; a reordered message gets up to
    ``reorder_delay`` more, so later ones overtake it. ``crash`` stops a party
    for good before it handles its ``crash_after``-th event; ``hang`` freezes
    it from ``hang_at`` for ``hang_for``; ``cut`` drops everything in
    ``[start, end)``. ``lease`` is how long after a crash, a hang or a cut the
    other side's liveliness subscriber notices (``None``: no liveliness, only
    timeouts). ``junk`` bogus messages are injected towards each party.
    """

    drop: float = 0.0
    duplicate: float = 0.0
    corrupt: float = 0.0
    reorder: float = 0.0
    delay: tuple[float, float] = (0.001, 0.01)
    reorder_delay: float = 0.2
    crash: Side | None = None
    crash_after: int = 0
    hang: Side | None = None
    hang_at: float = 0.0
    hang_for: float = 0.0
    cut: tuple[float, float] | None = None
    lease: float | None = 1.0
    junk: int = 0

    @property
    def loses_messages(self) -> bool:
        """Whether a message may be lost or a party stalled (outcomes may then differ)."""
        return bool(
            self.drop or self.corrupt or self.crash or self.hang or self.cut is not None
        )

    @property
    def max_delay(self) -> float:
        """The longest one-way latency this plan can give a message."""
        return self.delay[1] + (self.reorder_delay if self.reorder else 0.0)

    def fault_free_for(self, *, turn_timeout: float, overall_timeout: float, turns: int) -> bool:
        """Whether no message is lost and none is delayed past a timeout for ``turns`` turns.

        Then the engine must run to its end on both sides: a turn waits one
        round trip (twice ``max_delay``); the whole session ``turns`` plus the
        three handshake messages, one-way each.
        """
        return (
            not self.loses_messages
            and 2 * self.max_delay < turn_timeout
            and (turns + 3) * self.max_delay < overall_timeout
        )

    @classmethod
    def random(cls, rng: random.Random, *, horizon: float = 10.0) -> FaultPlan:
        """A random mix: about a quarter fault-free, the rest any combination."""
        if rng.random() < 0.25:
            return cls(duplicate=rng.choice((0.0, 0.2)), reorder=rng.choice((0.0, 0.3)),
                       junk=rng.randrange(3))
        side = (Side.INITIATOR, Side.RESPONDER)
        cut_start = rng.uniform(0, horizon / 3)
        cut = (cut_start, cut_start + rng.choice((0.3, 2.0, 50.0)))
        return cls(
            drop=rng.choice((0.0, 0.0, 0.05, 0.2, 0.5)),
            duplicate=rng.choice((0.0, 0.1, 0.3)),
            corrupt=rng.choice((0.0, 0.0, 0.05)),
            reorder=rng.choice((0.0, 0.2, 0.5)),
            delay=(0.001, rng.choice((0.01, 0.05, 0.3))),
            reorder_delay=rng.choice((0.1, 0.5, 3.0)),
            crash=rng.choice((None, None, None, *side)),
            crash_after=rng.randrange(12),
            hang=rng.choice((None, None, None, *side)),
            hang_at=rng.uniform(0, horizon / 3),
            hang_for=rng.choice((0.5, 3.0, horizon)),
            cut=rng.choice((None, None, None, cut)),
            lease=rng.choice((None, 0.5, 1.0)),
            junk=rng.randrange(4),
        )


@dataclass
class SimulationReport:
    """What happened in one run: each side's result (``None``: never ended), and counts."""

    initiator: Session | None
    responder: Session | None
    sent: int = 0
    lost: int = 0
    delivered: int = 0
    crashed: Side | None = None
    crashed_at: float | None = None
    end_time: float = 0.0
    events: int = 0


_DELIVER, _TICK, _LOST = 0, 1, 2


class FaultInjectionTransport:
    """Runs one initiator session against a responder built on the first HELLO."""

    def __init__(self, *, plan: FaultPlan, rng: random.Random) -> None:
        self._plan = plan
        self._rng = rng

    def run(
        self,
        initiator: Session,
        make_responder: Callable[[], Session],
        *,
        horizon: float,
    ) -> SimulationReport:
        """Simulate until both sides have ended, the network is quiet, or ``horizon``."""
        plan, rng = self._plan, self._rng
        sessions: dict[Side, Session | None] = {Side.INITIATOR: initiator, Side.RESPONDER: None}
        report = SimulationReport(initiator=initiator, responder=None)
        heap: list[tuple[float, int, int, Side, bytes | None]] = []
        counter = 0
        handled = {Side.INITIATOR: 0, Side.RESPONDER: 0}
        crashed: set[Side] = set()
        frozen_backlog: list[tuple[int, Side, bytes | None]] = []

        in_flight = 0

        def push(at: float, what: int, side: Side, data: bytes | None = None) -> None:
            nonlocal counter, in_flight
            counter += 1
            in_flight += what == _DELIVER
            heapq.heappush(heap, (at, counter, what, side, data))

        def other(side: Side) -> Side:
            return Side.RESPONDER if side is Side.INITIATOR else Side.INITIATOR

        def in_cut(at: float) -> bool:
            return plan.cut is not None and plan.cut[0] <= at < plan.cut[1]

        def transmit(out: list[Envelope], sender: Side, now: float) -> None:
            for env in out:
                data = encode(env)
                report.sent += 1
                if rng.random() < plan.drop or in_cut(now):
                    report.lost += 1
                    continue
                copies = 2 if rng.random() < plan.duplicate else 1
                for _ in range(copies):
                    payload = data
                    if rng.random() < plan.corrupt:
                        payload = _corrupt(data, rng)
                        report.lost += 1
                    at = now + rng.uniform(*plan.delay)
                    if rng.random() < plan.reorder:
                        at += rng.uniform(0, plan.reorder_delay)
                    push(at, _DELIVER, other(sender), payload)

        tick_at: dict[Side, float] = {}

        def schedule_tick(side: Side) -> None:
            # One pending timer per side is enough: when it fires the side is
            # ticked and re-scheduled, so a later deadline needs no event yet.
            session = sessions[side]
            if session is None:
                return
            deadline = session.next_deadline()
            if deadline is not None and deadline < tick_at.get(side, float("inf")):
                tick_at[side] = deadline
                push(deadline, _TICK, side)

        def frozen(side: Side, at: float) -> bool:
            return plan.hang is side and plan.hang_at <= at < plan.hang_at + plan.hang_for

        # Junk, another session's and third agents' messages, at random times.
        for side in (Side.INITIATOR, Side.RESPONDER):
            for _ in range(plan.junk):
                push(rng.uniform(0, horizon / 2), _DELIVER, side, _junk(rng, initiator, side))

        if plan.cut is not None and plan.lease is not None:
            if plan.cut[1] - plan.cut[0] > plan.lease:
                for side in (Side.INITIATOR, Side.RESPONDER):
                    push(plan.cut[0] + plan.lease, _LOST, side)
        if plan.hang is not None and plan.lease is not None and plan.hang_for > plan.lease:
            push(plan.hang_at + plan.lease, _LOST, other(plan.hang))

        transmit(initiator.start(0.0), Side.INITIATOR, 0.0)
        schedule_tick(Side.INITIATOR)
        now = 0.0
        while heap:
            at, _, what, side, data = heapq.heappop(heap)
            in_flight -= what == _DELIVER
            if at > horizon:
                break
            now = at
            report.events += 1
            if what == _TICK and tick_at.get(side) == at:
                del tick_at[side]
            if side in crashed:
                continue
            if frozen(side, now):
                frozen_backlog.append((what, side, data))
                if len(frozen_backlog) == 1:
                    # Wake up at the end of the hang and work through the backlog
                    # in a random interleaving of input and timers.
                    push(plan.hang_at + plan.hang_for, _TICK, side)
                continue
            batch = [(what, side, data)]
            if frozen_backlog and side is plan.hang:
                batch = frozen_backlog + batch
                rng.shuffle(batch)
                frozen_backlog = []
            for what_, side_, data_ in batch:
                if side_ in crashed:
                    break
                if plan.crash is side_ and what_ != _TICK and handled[side_] >= plan.crash_after:
                    crashed.add(side_)
                    report.crashed, report.crashed_at = side_, now
                    if plan.lease is not None:
                        push(now + plan.lease, _LOST, other(side_))
                    break
                session = sessions[side_]
                if what_ == _DELIVER:
                    handled[side_] += 1
                    if session is None:
                        # The responder exists from the first HELLO addressed to it.
                        if not _looks_like_hello(data_, initiator):
                            continue
                        session = sessions[side_] = make_responder()
                        report.responder = session
                        transmit(session.start(now), side_, now)
                    report.delivered += 1
                    assert data_ is not None
                    transmit(session.receive_data(data_, now), side_, now)
                elif session is not None:
                    if what_ == _TICK:
                        transmit(session.tick(now), side_, now)
                    else:
                        transmit(session.peer_lost(now), side_, now)
                schedule_tick(side_)
            if not in_flight and all(
                s is None or s.finished or k in crashed for k, s in sessions.items()
            ):
                break
        report.end_time = now
        return report


def _looks_like_hello(data: bytes | None, initiator: Session) -> bool:
    """Whether ``data`` is the initiator's HELLO (what makes an adapter create a responder)."""
    if data is None:
        return False
    env = decode(data)
    return (
        isinstance(env, Envelope)
        and env.kind is WireKind.HELLO
        and env.session == initiator.session_id
        and env.sender == initiator.me
    )


def _corrupt(data: bytes, rng: random.Random) -> bytes:
    choice = rng.randrange(3)
    if choice == 0:
        return data[: rng.randrange(len(data))]
    if choice == 1:
        i = rng.randrange(len(data))
        return data[:i] + bytes([rng.randrange(256)]) + data[i + 1 :]
    return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 64)))


def _junk(rng: random.Random, initiator: Session, towards: Side) -> bytes:
    """A message the receiving session must drop without any change of state."""
    me = initiator.me if towards is Side.INITIATOR else initiator.peer
    peer = initiator.peer if towards is Side.INITIATOR else initiator.me
    sid = initiator.session_id
    choice = rng.randrange(5)
    if choice == 0:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 80)))
    if choice == 1:
        return encode(Envelope("other-session", peer, me, 1, WireKind.OFFER, {"d": ["x"], "z": 1}))
    if choice == 2:
        return encode(Envelope(sid, "intruder", me, 1, WireKind.ACCEPT, {"z": 0}))
    if choice == 3:
        return b'{"v":1,"s":"' + sid.encode() + b'","f":"' + peer.encode() + b'","t":"' + (
            me.encode() + b'","n":1,"k":"surrender","p":{}}'
        )
    return b"x" * 70_000
