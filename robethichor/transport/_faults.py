"""A fault-injection transport: two agents, one simulated network, one simulated clock.

The session layer claims that no fault on the wire and no message an attacker
can make lets both robots take the contended resource, and that each robot
decides within a bounded time. Claims like that are only believable after many
adversarial runs, and real networks are too slow and too polite for that, so
this module runs both agents' :class:`~robethichor.transport._mux.Multiplexer`
in-process on a discrete-event clock and a seeded RNG. Every frame can be
dropped, duplicated, delayed, reordered or corrupted; one agent can crash at a
random point (liveliness then tells the survivor after a lease) or freeze for
a while (its input and timers pile up and are handled late, in a random
interleaving); the network can be cut for an interval. Either robot, or both
at once (crossed HELLOs), can start the negotiation.

An adversary with no keys sits on the network next to the faults. It sees
every frame (as a subscriber on ``**`` would) and injects: replays of
captured frames (from this run, or from earlier runs: a replay after a
restart), captured frames with one byte flipped, forged ACCEPTs, OFFERs,
QUITs and HELLOs in either robot's name (bare, with a made-up MAC, or signed
with its own key), and floods of HELLOs from made-up names. Runs are
reproducible from the seed.
"""

from __future__ import annotations

import heapq
import random
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from robethichor.transport._frames import FrameKind, join_frame
from robethichor.transport._mux import Multiplexer
from robethichor.transport._mux_types import Channel, Ended, Request
from robethichor.transport._session_types import SessionResult
from robethichor.transport._wire import Envelope, WireKind, encode

__all__ = ["Adversary", "FaultInjectionTransport", "FaultPlan", "Side", "SimulationReport"]


class Side(StrEnum):
    """The two parties of a simulated negotiation."""

    INITIATOR = "initiator"
    RESPONDER = "responder"


@dataclass(frozen=True, slots=True)
class Adversary:
    """What a keyless attacker on the network injects during one run (counts of frames)."""

    replay: int = 0
    mutate: int = 0
    forge: int = 0
    flood: int = 0

    @property
    def active(self) -> bool:
        return bool(self.replay or self.mutate or self.forge or self.flood)

    @classmethod
    def random(cls, rng: random.Random) -> Adversary:
        if rng.random() < 0.3:
            return cls()
        return cls(replay=rng.choice((0, 1, 4)), mutate=rng.choice((0, 1, 4)),
                   forge=rng.choice((0, 1, 4)), flood=rng.choice((0, 0, 12)))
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
    adversary: Adversary = field(default_factory=Adversary)
    #: When the responder starts its own negotiation about the same contention
    #: too (``None``: it only answers).
    both_at: float | None = None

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
        adversary = Adversary.random(rng)
        # Simultaneous starts: before any message can arrive (the shortest delay is
        # 1 ms), or while the first HELLOs are on their way (no session can end in
        # under three hops).
        both_at = rng.choice((None, None, 0.0, rng.uniform(0, 0.001), rng.uniform(0, 0.0029)))
        if rng.random() < 0.25:
            return cls(duplicate=rng.choice((0.0, 0.2)), reorder=rng.choice((0.0, 0.3)),
                       junk=rng.randrange(3), adversary=adversary, both_at=both_at)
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
            adversary=adversary,
            both_at=both_at,
        )


@dataclass
class SimulationReport:
    """What happened in one run: what each robot's controller was told, and counts.

    ``ended[side]`` lists every session end reported to that robot (to its
    ``negotiate`` callers, or as an answered negotiation); ``requests[side]``
    the tokens of its ``negotiate`` calls with their start times.
    """

    ended: dict[Side, list[Ended]]
    requests: dict[Side, list[tuple[object, float]]]
    sent: int = 0
    lost: int = 0
    delivered: int = 0
    injected: int = 0
    crashed: Side | None = None
    crashed_at: float | None = None
    end_time: float = 0.0
    events: int = 0

    def results(self, side: Side) -> list[SessionResult]:
        return [e.result for e in self.ended[side]]


_DELIVER, _TICK, _LOST, _START, _ATTACK = 0, 1, 2, 3, 4


class FaultInjectionTransport:
    """Runs two agents' multiplexers against each other on a hostile simulated network.

    ``capture`` collects every frame sent, per receiving agent, and feeds the
    adversary's replays; pass the same one to later runs to replay across a
    "restart" (trim it as it grows).
    """

    def __init__(self, *, plan: FaultPlan, rng: random.Random,
                 capture: dict[str, list[tuple[Channel, str, bytes]]] | None = None) -> None:
        self._plan = plan
        self._rng = rng
        self._capture = capture if capture is not None else {}

    def run(
        self,
        agents: dict[Side, Multiplexer],
        requests: dict[Side, Request],
        *,
        horizon: float,
    ) -> SimulationReport:
        """Simulate until everything ended and the network is quiet, or ``horizon``.

        ``requests[INITIATOR]`` starts at 0; ``requests[RESPONDER]``, if given,
        at ``plan.both_at`` (a simultaneous start when that is about 0).
        """
        plan, rng = self._plan, self._rng
        names = {side: mux.name for side, mux in agents.items()}
        side_of = {name: side for side, name in names.items()}
        report = SimulationReport(ended={s: [] for s in agents}, requests={s: [] for s in agents})
        heap: list[tuple[float, int, int, Side, Any]] = []
        counter = 0
        in_flight = 0
        handled = {side: 0 for side in agents}
        crashed: set[Side] = set()
        frozen_backlog: list[tuple[int, Side, Any]] = []
        tick_at: dict[Side, float] = {}

        heappush = heapq.heappush

        def push(at: float, what: int, side: Side, data: Any = None) -> None:
            nonlocal counter, in_flight
            counter += 1
            in_flight += what == _DELIVER or what == _ATTACK
            heappush(heap, (at, counter, what, side, data))

        def other(side: Side) -> Side:
            return Side.RESPONDER if side is Side.INITIATOR else Side.INITIATOR

        cut_from, cut_to = plan.cut if plan.cut is not None else (0.0, 0.0)

        def in_cut(at: float) -> bool:
            return cut_from <= at < cut_to

        # The plan's numbers, read once: ``transmit`` runs for every frame of every
        # run. ``lo + span * random()`` is what ``rng.uniform(lo, hi)`` computes, so
        # the same seed still draws the same numbers.
        random_ = rng.random
        drop, duplicate, corrupt, reorder = plan.drop, plan.duplicate, plan.corrupt, plan.reorder
        delay_lo, delay_span = plan.delay[0], plan.delay[1] - plan.delay[0]
        reorder_delay = plan.reorder_delay
        capture = self._capture

        def transmit(side: Side, out: Any, now: float) -> None:
            for send in out.sends:
                peer = send.peer
                target = side_of.get(peer)
                report.sent += 1
                frame = (send.channel, send.sid, send.data)
                captured = capture.get(peer)
                if captured is None:
                    captured = capture[peer] = []
                captured.append(frame)
                if target is None or random_() < drop or in_cut(now):
                    report.lost += 1
                    continue
                copies = 2 if random_() < duplicate else 1
                for _ in range(copies):
                    if random_() < corrupt:
                        message = (frame[0], frame[1], _corrupt(frame[2], rng))
                        report.lost += 1
                    else:
                        message = frame  # the same tuple: the receiver never changes it
                    at = now + (delay_lo + delay_span * random_())
                    if random_() < reorder:
                        at += reorder_delay * random_()
                    push(at, _DELIVER, target, message)
            if out.ended:
                report.ended[side].extend(out.ended)
            schedule_tick(side)

        def schedule_tick(side: Side) -> None:
            deadline = agents[side].next_deadline()
            if deadline is not None and deadline < tick_at.get(side, float("inf")):
                tick_at[side] = deadline
                push(deadline, _TICK, side)

        def frozen(side: Side, at: float) -> bool:
            return plan.hang is side and plan.hang_at <= at < plan.hang_at + plan.hang_for

        # Junk and the adversary's frames, at random times (built when they fire,
        # from what has been captured by then).
        for side in agents:
            for _ in range(plan.junk):
                push(rng.uniform(0, horizon / 2), _DELIVER, side,
                     _junk(rng, names[side], names[other(side)]))
        attack = plan.adversary
        for kind, count in (("replay", attack.replay), ("mutate", attack.mutate),
                            ("forge", attack.forge), ("flood", attack.flood)):
            for _ in range(count):
                push(rng.uniform(0, horizon / 3), _ATTACK, rng.choice(list(agents)), kind)

        if plan.cut is not None and plan.lease is not None:
            if plan.cut[1] - plan.cut[0] > plan.lease:
                for side in agents:
                    push(plan.cut[0] + plan.lease, _LOST, side)
        if plan.hang is not None and plan.lease is not None and plan.hang_for > plan.lease:
            push(plan.hang_at + plan.lease, _LOST, other(plan.hang))

        push(0.0, _START, Side.INITIATOR, requests[Side.INITIATOR])
        starts = 1
        if Side.RESPONDER in requests:
            push(plan.both_at or 0.0, _START, Side.RESPONDER, requests[Side.RESPONDER])
            starts += 1
        now = 0.0
        while heap:
            at, _, what, side, data = heapq.heappop(heap)
            in_flight -= what in (_DELIVER, _ATTACK)
            if at > horizon:
                break
            now = at
            report.events += 1
            if what == _TICK and tick_at.get(side) == at:
                del tick_at[side]
            if what == _ATTACK:
                frame = self._attack(data, side, names)
                if frame is None or in_cut(now):
                    continue
                report.injected += 1
                what, data = _DELIVER, frame
            if side in crashed:
                continue
            if frozen(side, now):
                frozen_backlog.append((what, side, data))
                if len(frozen_backlog) == 1:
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
                mux = agents[side_]
                if what_ == _DELIVER:
                    handled[side_] += 1
                    report.delivered += 1
                    channel, sid, frame = data_
                    transmit(side_, mux.receive(channel, sid, frame, now), now)
                elif what_ == _START:
                    starts -= 1
                    handled[side_] += 1
                    report.requests[side_].append((data_.token, now))
                    transmit(side_, mux.negotiate(data_, now), now)
                elif what_ == _TICK:
                    transmit(side_, mux.tick(now), now)
                else:
                    transmit(side_, mux.peer_lost(names[other(side_)], now), now)
            if not in_flight and not starts and all(
                k in crashed or agents[k].idle for k in agents
            ):
                break
        report.end_time = now
        return report

    def _attack(self, kind: str, towards: Side,
                names: dict[Side, str]) -> tuple[Channel, str, bytes] | None:
        """One adversary frame towards ``towards`` (``None``: nothing captured yet)."""
        rng = self._rng
        me = names[towards]
        peer = next(n for s, n in names.items() if s is not towards)
        captured = self._capture.get(me, [])
        if kind in ("replay", "mutate"):
            if not captured:
                return None
            channel, sid, data = rng.choice(captured)
            if kind == "mutate" and data:
                i = rng.randrange(len(data))
                data = data[:i] + bytes([data[i] ^ (1 << rng.randrange(8))]) + data[i + 1:]
            return channel, sid, data
        if kind == "flood":
            sender = peer if rng.random() < 0.2 else f"intruder-{rng.randrange(10**6)}"
            hello = Envelope(f"f{rng.randrange(10**9)}", sender, me, 0, WireKind.HELLO, {
                "a": -1e18, "c": rng.randbytes(32).hex(), "T": [], "q": "", "w": 0.0,
                "e": rng.randbytes(32).hex()})
            return Channel.HELLO, "", join_frame(FrameKind.SIGNED, rng.randbytes(64),
                                                 encode(hello))
        # Forged: a protocol message, an answer or a HELLO in the peer's name, for a
        # session the adversary saw, with no MAC, a made-up one or a made-up signature.
        sid = rng.choice(captured)[1] if captured else "s-unknown"
        sid = sid or "s-unknown"
        choice = rng.randrange(4)
        if choice == 0:
            env = Envelope(sid, peer, me, rng.randrange(1, 30), WireKind.ACCEPT, {"z": 0})
        elif choice == 1:
            env = Envelope(sid, peer, me, rng.randrange(1, 30), WireKind.OFFER,
                           {"d": ["https://w3id.org/robethichor/paper#c0"], "z": 1})
        elif choice == 2:
            env = Envelope(sid, peer, me, rng.randrange(1, 30), WireKind.QUIT, {"z": 0})
        else:
            env = Envelope(sid, peer, me, 0, WireKind.HELLO, {
                "a": -1e18, "x": rng.randbytes(32).hex(), "h": rng.randbytes(32).hex(),
                "b": -1e18, "e": rng.randbytes(32).hex()})
        body = encode(env)
        frame = rng.choice((body, join_frame(FrameKind.MAC, rng.randbytes(32), body),
                            join_frame(FrameKind.SIGNED, rng.randbytes(64), body)))
        return Channel.SESSION, sid, frame


def _corrupt(data: bytes, rng: random.Random) -> bytes:
    choice = rng.randrange(3)
    if choice == 0:
        return data[: rng.randrange(len(data))]
    if choice == 1:
        i = rng.randrange(len(data))
        return data[:i] + bytes([rng.randrange(256)]) + data[i + 1 :]
    return rng.randbytes(rng.randrange(1, 64))  # one call, not one per byte


def _junk(rng: random.Random, me: str, peer: str) -> tuple[Channel, str, bytes]:
    """A frame the receiving agent must drop without any change of state."""
    choice = rng.randrange(5)
    if choice == 0:
        return Channel.SESSION, "s-junk", rng.randbytes(80)
    if choice == 1:
        return Channel.SESSION, "other-session", encode(
            Envelope("other-session", peer, me, 1, WireKind.OFFER, {"d": ["x"], "z": 1}))
    if choice == 2:
        return Channel.HELLO, "", encode(Envelope("s-j", "intruder", me, 1, WireKind.ACCEPT,
                                                  {"z": 0}))
    if choice == 3:
        return Channel.HELLO, "", b'{"v":1,"s":"x","f":"' + peer.encode() + b'","t":"' + (
            me.encode() + b'","n":1,"k":"surrender","p":{}}'
        )
    return Channel.HELLO, "", b"x" * 70_000
