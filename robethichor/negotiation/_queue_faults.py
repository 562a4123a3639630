"""k robots, one resource, one hostile simulated network: the queue's claims under faults.

The k-party queue (``QueueMember``) claims that no fault on the wire lets two
robots hold the resource at once, and that every live robot ends with the
same order (or the same first-come fallback). Like the bilateral
fault-injection transport, this module checks those claims on a
discrete-event clock with a seeded RNG, so every run is reproducible from
its seed: messages are dropped, duplicated, delayed and reordered; robots
crash (liveliness tells the others after a lease, with a jitter per
observer); an adversary replays recorded messages (also from an earlier
round), sends as an intruder and sends malformed messages. Robots that
arrive late join a second round, which starts when the first has served
every live member.

Not simulated: a forged or corrupted message *from a member* (the signature
check in front of the state machine refuses those, so to the state machine a
corrupted frame is a dropped one), a frozen robot that wakes up after its
lease, and a partition longer than the lease (liveliness cannot tell either
from a death; a holder must stop when its own lease lapses, see
docs/fleet.md). Cuts of the whole network shorter than the lease are
simulated.
"""

from __future__ import annotations

import heapq
import random
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from ._party import Party
from ._queue import BROADCAST, QueueConfig, QueueKind, QueueMember, QueueMessage

__all__ = ["QueueFaultPlan", "QueueRunReport", "simulate_queue"]


@dataclass(frozen=True, slots=True)
class QueueFaultPlan:
    """The faults of one run (probabilities per message and recipient)."""

    drop: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    delay: tuple[float, float] = (0.001, 0.01)
    reorder_delay: float = 0.1
    crashes: int = 0
    crash_window: float = 1.0
    lease: float = 0.3
    replays: int = 0
    intruders: int = 0
    malformed: int = 0
    late: int = 0
    hold: float = 0.02
    #: robots that crash a little after their release, while others still finish (a
    #: robot that is done reports its order and may leave or die right after)
    crashes_after_release: int = 0
    #: a burst cut of the whole network, ``(start, end)`` after the round opens; kept
    #: shorter than the lease (a longer cut is a partition, see the module docstring)
    cut: tuple[float, float] | None = None

    @classmethod
    def random(cls, rng: random.Random, k: int) -> QueueFaultPlan:
        """A random hostile plan for k robots (at least one survives)."""
        return cls(
            drop=rng.choice((0.0, 0.05, 0.2, 0.4)),
            duplicate=rng.choice((0.0, 0.1, 0.3)),
            reorder=rng.choice((0.0, 0.2, 0.5)),
            crashes=rng.choice((0, 0, 1, rng.randint(0, k - 1))),
            crash_window=rng.choice((0.05, 0.3, 1.0)),
            replays=rng.choice((0, 5, 30)),
            intruders=rng.choice((0, 3, 10)),
            malformed=rng.choice((0, 3, 10)),
            late=rng.choice((0, 0, 1, 2)),
            crashes_after_release=rng.choice((0, 0, 1, rng.randint(0, k - 1))),
            cut=rng.choice((None, None, (a := rng.uniform(0, 0.3), a + rng.uniform(0, 0.25)))),
        )


@dataclass
class QueueRunReport:
    """What one simulated run showed."""

    rounds: list[dict[str, Any]] = field(default_factory=list)
    max_holders: int = 0
    stalled: bool = False
    messages: int = 0
    dropped: dict[str, int] = field(default_factory=dict)

    @property
    def same_order(self) -> bool:
        return all(r["same_order"] for r in self.rounds)


_DELIVER, _TICK, _CRASH, _LOST, _RELEASE, _INJECT = range(6)


def simulate_queue(
    parties: Sequence[Party],
    plan: QueueFaultPlan,
    rng: random.Random,
    *,
    config: QueueConfig | None = None,
    strategy: Any = None,
    max_time: float = 60.0,
) -> QueueRunReport:
    """Run the round(s) for ``parties`` under ``plan``; names must be distinct."""
    cfg = config or QueueConfig(retransmit=0.05, pair_timeout=1.0)
    names = [p.name for p in parties]
    if len(set(names)) != len(names):
        raise ValueError("party names must be distinct")
    late = min(plan.late, max(0, len(parties) - 2))
    groups = [list(parties[: len(parties) - late])]
    if late >= 2:
        groups.append(list(parties[len(parties) - late:]))
    report = QueueRunReport()
    recorded: list[QueueMessage] = []
    now = 0.0
    for index, group in enumerate(groups):
        now = _run_round(group, f"round-{index + 1}", plan, rng, cfg, strategy, now,
                         max_time, report, recorded)
        if report.stalled:
            break
    return report


def _run_round(group: Sequence[Party], round_id: str, plan: QueueFaultPlan,
               rng: random.Random, cfg: QueueConfig, strategy: Any, start: float,
               max_time: float, report: QueueRunReport,
               recorded: list[QueueMessage]) -> float:
    roster = {p.name: start + rng.random() for p in group}
    members = {p.name: QueueMember(p, me=p.name, roster=roster, round_id=round_id,
                                   strategy=strategy, config=cfg) for p in group}
    others = {n: tuple(m for m in members if m != n) for n in members}  # a broadcast's
    crashed: set[str] = set()
    holders: set[str] = set()
    served_order: list[str] = []
    heap: list[tuple[float, int, int, str, Any]] = []
    seq = 0

    heappush = heapq.heappush

    def push(at: float, what: int, target: str, payload: Any = None) -> None:
        nonlocal seq
        seq += 1
        heappush(heap, (at, seq, what, target, payload))

    # The plan's numbers, read once: ``send`` runs for every message of every run.
    # ``lo + span * random()`` is what ``rng.uniform(lo, hi)`` computes, so the same
    # seed still draws the same numbers.
    random_ = rng.random
    drop, duplicate, reorder = plan.drop, plan.duplicate, plan.reorder
    delay_lo, delay_span = plan.delay[0], plan.delay[1] - plan.delay[0]
    reorder_delay = plan.reorder_delay
    cut_from, cut_to = (start + plan.cut[0], start + plan.cut[1]) if plan.cut else (0.0, 0.0)

    def send(out: list[QueueMessage], sender: str, at: float) -> None:
        if not out:
            return
        report.messages += len(out)
        if len(recorded) < 5000:
            recorded.extend(out[:5000 - len(recorded)])
        if cut_from <= at < cut_to:
            return
        for msg in out:
            targets = others[sender] if msg.receiver == BROADCAST else (msg.receiver,)
            for target in targets:
                if random_() < drop:
                    continue
                copies = 2 if random_() < duplicate else 1
                for _ in range(copies):
                    delay = delay_lo + delay_span * random_()
                    if random_() < reorder:
                        delay += reorder_delay * random_()
                    push(at + delay, _DELIVER, target, msg)

    def after(name: str, at: float) -> None:
        if name in crashed:
            return
        member = members[name]
        if member.served and name not in finished and all(
                p in member.released for p in member.live if p != name):
            finished[name] = member.view
        if member.holding and name not in holders:
            holders.add(name)
            report.max_holders = max(report.max_holders, len(holders))
            served_order.append(name)
            push(at + plan.hold, _RELEASE, name)

    order = list(members)
    victims = rng.sample(order, min(plan.crashes, len(order) - 1))
    for victim in victims:
        push(start + rng.uniform(0, plan.crash_window), _CRASH, victim)
    spared = [n for n in order if n not in victims]
    # at least one robot never crashes, so somebody is left to finish the round
    after_release = set(rng.sample(spared, min(plan.crashes_after_release, len(spared) - 1)))
    # the order each robot reports when it is done (served, every live peer released):
    # the fleet adapter keeps it and the robot may then leave or die
    finished: dict[str, tuple[str, ...] | None] = {}
    horizon = start + 1.0
    for _ in range(plan.replays + plan.intruders + plan.malformed):
        push(start + rng.uniform(0, horizon - start), _INJECT, rng.choice(order))
    injections = (["replay"] * plan.replays + ["intruder"] * plan.intruders
                  + ["malformed"] * plan.malformed)
    rng.shuffle(injections)
    for name in order:
        send(members[name].start(start), name, start)
        after(name, start)
        push(start + cfg.retransmit * rng.random(), _TICK, name)
    pending_lost = 0
    now = start
    deadline = start + max_time
    heappop = heapq.heappop
    while heap:
        now, _, what, target, payload = heappop(heap)
        if now > deadline:
            report.stalled = True
            break
        if what == _LOST:
            pending_lost -= 1
        if target in crashed:
            continue
        member = members[target]
        if what == _DELIVER:
            send(member.receive(payload, now), target, now)
        elif what == _TICK:
            send(member.tick(now), target, now)
            if pending_lost == 0 and all(
                    m.served for n, m in members.items() if n not in crashed):
                break
            push(now + cfg.retransmit, _TICK, target)
        elif what == _CRASH:
            crashed.add(target)
            holders.discard(target)
            for observer in members:
                if observer != target and observer not in crashed:
                    pending_lost += 1
                    push(now + plan.lease + rng.uniform(0, plan.lease / 2), _LOST, observer,
                         target)
        elif what == _LOST:
            send(member.peer_lost(payload, now), target, now)
        elif what == _RELEASE:
            if member.holding:
                holders.discard(target)
                send(member.release(now), target, now)
                if target in after_release:
                    push(now + rng.uniform(0, 2 * plan.hold), _CRASH, target)
        else:
            kind = injections.pop() if injections else "replay"
            send_one = _injection(kind, rng, recorded, target, round_id, order)
            if send_one is not None:
                push(now + rng.uniform(*plan.delay), _DELIVER, target, send_one)
        after(target, now)
    live = [n for n in members if n not in crashed]
    # what each live robot reports: the order it was done with, else its current view;
    # robots that died since are left out of it (a death drops a robot, nothing more)
    views = {None if v is None else tuple(n for n in v if n not in crashed)
             for v in (finished.get(n, members[n].view) for n in live)}
    for member in members.values():
        for reason, count in member.dropped.items():
            report.dropped[reason] = report.dropped.get(reason, 0) + count
    report.rounds.append({
        "round": round_id,
        "members": list(members),
        "arrivals": dict(roster),
        "crashed": sorted(crashed),
        "served": served_order,
        "views": views,
        "same_order": len(views) == 1 and None not in views,
        "fallback": any(members[n].fallback for n in live),
        "all_served": all(members[n].served for n in live),
    })
    if not all(members[n].served for n in live):
        report.stalled = True
    return now


def _injection(kind: str, rng: random.Random, recorded: list[QueueMessage], target: str,
               round_id: str, names: list[str]) -> Any:
    """One adversarial message towards ``target``."""
    if kind == "replay":
        if not recorded:
            return None
        # Verbatim, from this or an earlier round, possibly to a robot it was not for;
        # never altered (a member's messages are authenticated, fields included).
        return rng.choice(recorded)
    if kind == "intruder":
        qkind = rng.choice(list(QueueKind))
        body: tuple[Any, ...] = ()
        if qkind is QueueKind.PAIR:
            body = ("accept", rng.randint(1, 5), (), 0)
        elif qkind is QueueKind.REPORT:
            body = tuple((n, "mallory", "agreement", 1, "mallory") for n in names)
        return QueueMessage(qkind, round_id, "mallory", rng.choice([target, BROADCAST]), body)
    sender = rng.choice(names)
    return rng.choice([
        None,
        ("grant", round_id, sender, target),
        QueueMessage("grant", round_id, sender, target, ()),  # type: ignore[arg-type]
        QueueMessage(QueueKind.GRANT, round_id, sender, target, ("extra",)),
        QueueMessage(QueueKind.PAIR, round_id, sender, target, ("offer", "1", ["x"], 1)),
        QueueMessage(QueueKind.PAIR, round_id, sender, target, ("bogus", 1, (), 0)),
        QueueMessage(QueueKind.REPORT, round_id, sender, target, ((sender, 1, 2),)),
        QueueMessage(QueueKind.REPORT, round_id, sender, target, "nope"),  # type: ignore[arg-type]
    ])
