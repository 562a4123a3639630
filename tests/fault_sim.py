"""A fault-injection transport: two agents, one simulated network, one simulated clock.

Test support (moved out of the library, issue 19): it drives the public
``robethichor.transport`` API only (``Multiplexer``, frames, envelopes), so it
needs no internals; ``tests/test_fault_injection.py`` runs it.

The session layer claims that no fault on the wire and no message an attacker
can make lets both robots take the contended resource, and that each robot
decides within a bounded time. Claims like that are only believable after many
adversarial runs, and real networks are too slow and too polite for that, so
this module runs both agents' :class:`~robethichor.transport.Multiplexer`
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
from typing import TypeAlias

from robethichor.transport import (
    Channel,
    Ended,
    Envelope,
    FrameKind,
    Multiplexer,
    Out,
    Request,
    SessionResult,
    WireKind,
    encode,
    join_frame,
)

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
        return _Simulation(self, agents, horizon).run(requests)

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

#: What one simulated event carries: a frame, a request, an attack's kind, or nothing.
_Data: TypeAlias = "tuple[Channel, str, bytes] | Request | str | None"
#: One pending event: (time, tie-break counter, kind, receiving side, data).
_Event: TypeAlias = "tuple[float, int, int, Side, _Data]"


class _Simulation:
    """One run's state: the event heap, the clock, and what each side has been through.

    Why a class: the event loop, the network (``transmit``) and the faults share
    this state; as closures in one function they made a 168-line ``run``.
    The order of the RNG draws is the old function's, so a seed still gives
    the same run.
    """

    def __init__(self, owner: FaultInjectionTransport, agents: dict[Side, Multiplexer],
                 horizon: float) -> None:
        self.owner, self.agents, self.horizon = owner, agents, horizon
        self.plan, self.rng = owner._plan, owner._rng
        self.names = {side: mux.name for side, mux in agents.items()}
        self.side_of = {name: side for side, name in self.names.items()}
        self.report = SimulationReport(ended={s: [] for s in agents},
                                       requests={s: [] for s in agents})
        self.heap: list[_Event] = []
        self.counter = 0
        self.in_flight = 0
        self.handled = {side: 0 for side in agents}
        self.crashed: set[Side] = set()
        self.frozen_backlog: list[tuple[int, Side, _Data]] = []
        self.tick_at: dict[Side, float] = {}
        self.starts = 0
        plan = self.plan
        self.cut_from, self.cut_to = plan.cut if plan.cut is not None else (0.0, 0.0)
        # The plan's numbers, read once: ``transmit`` runs for every frame of every
        # run. ``lo + span * random()`` is what ``rng.uniform(lo, hi)`` computes, so
        # the same seed still draws the same numbers.
        self.random = self.rng.random
        self.delay_lo, self.delay_span = plan.delay[0], plan.delay[1] - plan.delay[0]

    def push(self, at: float, what: int, side: Side, data: _Data = None) -> None:
        self.counter += 1
        self.in_flight += what == _DELIVER or what == _ATTACK
        heapq.heappush(self.heap, (at, self.counter, what, side, data))

    @staticmethod
    def other(side: Side) -> Side:
        return Side.RESPONDER if side is Side.INITIATOR else Side.INITIATOR

    def in_cut(self, at: float) -> bool:
        return self.cut_from <= at < self.cut_to

    def frozen(self, side: Side, at: float) -> bool:
        plan = self.plan
        return plan.hang is side and plan.hang_at <= at < plan.hang_at + plan.hang_for

    # -- the network --------------------------------------------------------------------

    def transmit(self, side: Side, out: Out, now: float) -> None:
        """What ``side`` sent, through the faults: lost, duplicated, corrupted, delayed."""
        plan, report, random_ = self.plan, self.report, self.random
        capture = self.owner._capture
        for send in out.sends:
            peer = send.peer
            target = self.side_of.get(peer)
            report.sent += 1
            frame = (send.channel, send.sid, send.data)
            captured = capture.get(peer)
            if captured is None:
                captured = capture[peer] = []
            captured.append(frame)
            if target is None or random_() < plan.drop or self.in_cut(now):
                report.lost += 1
                continue
            copies = 2 if random_() < plan.duplicate else 1
            for _ in range(copies):
                if random_() < plan.corrupt:
                    message = (frame[0], frame[1], _corrupt(frame[2], self.rng))
                    report.lost += 1
                else:
                    message = frame  # the same tuple: the receiver never changes it
                at = now + (self.delay_lo + self.delay_span * random_())
                if random_() < plan.reorder:
                    at += plan.reorder_delay * random_()
                self.push(at, _DELIVER, target, message)
        if out.ended:
            report.ended[side].extend(out.ended)
        self.schedule_tick(side)

    def schedule_tick(self, side: Side) -> None:
        deadline = self.agents[side].next_deadline()
        if deadline is not None and deadline < self.tick_at.get(side, float("inf")):
            self.tick_at[side] = deadline
            self.push(deadline, _TICK, side)

    # -- the run ------------------------------------------------------------------------

    def seed_events(self, requests: dict[Side, Request]) -> None:
        """Junk, the adversary's frames, the liveliness losses and the starts."""
        plan, rng, horizon = self.plan, self.rng, self.horizon
        # Junk and the adversary's frames, at random times (built when they fire,
        # from what has been captured by then).
        for side in self.agents:
            for _ in range(plan.junk):
                self.push(rng.uniform(0, horizon / 2), _DELIVER, side,
                          _junk(rng, self.names[side], self.names[self.other(side)]))
        attack = plan.adversary
        for kind, count in (("replay", attack.replay), ("mutate", attack.mutate),
                            ("forge", attack.forge), ("flood", attack.flood)):
            for _ in range(count):
                self.push(rng.uniform(0, horizon / 3), _ATTACK, rng.choice(list(self.agents)),
                          kind)
        if plan.cut is not None and plan.lease is not None:
            if plan.cut[1] - plan.cut[0] > plan.lease:
                for side in self.agents:
                    self.push(plan.cut[0] + plan.lease, _LOST, side)
        if plan.hang is not None and plan.lease is not None and plan.hang_for > plan.lease:
            self.push(plan.hang_at + plan.lease, _LOST, self.other(plan.hang))
        self.push(0.0, _START, Side.INITIATOR, requests[Side.INITIATOR])
        self.starts = 1
        if Side.RESPONDER in requests:
            self.push(plan.both_at or 0.0, _START, Side.RESPONDER, requests[Side.RESPONDER])
            self.starts += 1

    def run(self, requests: dict[Side, Request]) -> SimulationReport:
        self.seed_events(requests)
        now = 0.0
        while self.heap:
            at, _, what, side, data = heapq.heappop(self.heap)
            self.in_flight -= what in (_DELIVER, _ATTACK)
            if at > self.horizon:
                break
            now = at
            self.report.events += 1
            if self.step(what, side, data, now) and self.quiet():
                break
        self.report.end_time = now
        return self.report

    def quiet(self) -> bool:
        """Nothing in flight, nothing to start, every live side idle: the run is over."""
        return not self.in_flight and not self.starts and all(
            k in self.crashed or self.agents[k].idle for k in self.agents)

    def step(self, what: int, side: Side, data: _Data, now: float) -> bool:
        """One popped event: an attack becomes a frame; a frozen side keeps it for later.

        ``False``: nothing reached a multiplexer (then the run cannot have just ended).
        """
        plan = self.plan
        if what == _TICK and self.tick_at.get(side) == now:
            del self.tick_at[side]
        if what == _ATTACK:
            assert isinstance(data, str)
            frame = self.owner._attack(data, side, self.names)
            if frame is None or self.in_cut(now):
                return False
            self.report.injected += 1
            what, data = _DELIVER, frame
        if side in self.crashed:
            return False
        if self.frozen(side, now):
            self.frozen_backlog.append((what, side, data))
            if len(self.frozen_backlog) == 1:
                self.push(plan.hang_at + plan.hang_for, _TICK, side)
            return False
        batch = [(what, side, data)]
        if self.frozen_backlog and side is plan.hang:
            batch = self.frozen_backlog + batch
            self.rng.shuffle(batch)
            self.frozen_backlog = []
        for what_, side_, data_ in batch:
            if side_ in self.crashed or self.crash_now(what_, side_, now):
                break
            self.handle(what_, side_, data_, now)
        return True

    def crash_now(self, what: int, side: Side, now: float) -> bool:
        plan = self.plan
        if plan.crash is side and what != _TICK and self.handled[side] >= plan.crash_after:
            self.crashed.add(side)
            self.report.crashed = side
            if plan.lease is not None:
                self.push(now + plan.lease, _LOST, self.other(side))
            return True
        return False

    def handle(self, what: int, side: Side, data: _Data, now: float) -> None:
        """One event reaches ``side``'s multiplexer; what it sends goes on the network."""
        mux = self.agents[side]
        if what == _DELIVER:
            assert isinstance(data, tuple)
            self.handled[side] += 1
            self.report.delivered += 1
            channel, sid, frame = data
            self.transmit(side, mux.receive(channel, sid, frame, now), now)
        elif what == _START:
            assert isinstance(data, Request)
            self.starts -= 1
            self.handled[side] += 1
            self.report.requests[side].append((data.token, now))
            self.transmit(side, mux.negotiate(data, now), now)
        elif what == _TICK:
            self.transmit(side, mux.tick(now), now)
        else:
            self.transmit(side, mux.peer_lost(self.names[self.other(side)], now), now)
