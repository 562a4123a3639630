"""A seeded, sans-I/O fault-injection harness for the resource grants (test support only).

It drives the package's own pure state machines, ``ResourceController`` and
``Lessee`` (robethichor.negotiation), on a simulated clock and a simulated
hostile network, one discrete-event run per seed:

* **crashes and restarts** of robots (a robot forgets everything; it restarts
  with a sequence base from its wall clock) and of the resource (with the
  SQLite state modelled as a durable dict, or without state), including a
  crash between writing a grant and sending it;
* **loss, duplication and reordering** (independent random delays) of every
  message, during the fault phase ``[0, fault_end)``;
* **clock skew**: each robot's clock has its own offset and a rate within
  ``1 ± rho`` of the resource's, ``rho < margin / (2 * lease)`` (the bound
  docs/fleet.md states);
* **forged presence and forgery**: a trusted but malicious robot ``M`` joins
  rounds, holds grants to their end without releasing, and sends statements
  in other robots' and the resource's names; a frame opens only if the
  signers its kind needs signed it (what ``open_frame`` checks with Ed25519,
  modelled here by the set of signers a message carries). Presence (a
  liveliness token) is no input of the controller at all;
* **replay** of any message ever sent, to anyone, at any later time;
* **two groups that never saw each other**: the honest robots may be split
  into groups that negotiate only among themselves.

Invariants checked on every run (``Violation`` names the seed):

1. never two unexpired grants: grant ``n+1`` is issued no earlier than grant
   ``n`` ended (released, or its lease over), across restarts; fencing
   numbers strictly grow;
2. no honest robot uses the resource without an unexpired grant naming it:
   each use lies within its grant's interval on the resource's clock;
3. every honest robot that is alive and wants the resource is served within
   ``bound(k)`` seconds once the faults are over and the resource is up;
4. every order is ``rank`` over its outcomes, and every agreement edge is a
   concession the loser really made (no robot claims a win not conceded).
"""

from __future__ import annotations

import heapq
import random
from dataclasses import dataclass, field
from itertools import combinations

from robethichor.negotiation import (
    Accept,
    Basis,
    Done,
    Grant,
    GrantConfig,
    Lessee,
    Order,
    Persist,
    Release,
    Request,
    ResourceController,
    Roster,
    Send,
    rank,
    signers,
)

RES = "lift"
CONFIG = GrantConfig(window=0.2, decide=1.0, lease=1.0, stale=0.5)
POLL = 0.15
MARGIN = 0.2
RHO = 0.09  # < MARGIN / (2 * lease) = 0.1
DELAY = (0.001, 0.04)  # one-way delay bounds, seconds
FAULT_END = 2.5  # after this: no loss, no crash; the resource is up


def bound(k: int) -> float:
    """Longest wait of a live robot once faults are over (docs/fleet.md derives it).

    The resource may be quiet for one lease; the robot's own round needs its
    window and at most ``decide``; ahead of it are at most ``2 (k - 1)`` grants
    (every other robot once in an earlier round and once again in its own),
    each at most a lease plus a round trip; plus a poll and delays.
    """
    d = DELAY[1]
    return CONFIG.lease + CONFIG.window + CONFIG.decide + POLL / (1 - RHO) + 3 * d \
        + 2 * (k - 1) * (CONFIG.lease + 2 * d + POLL)


class Violation(AssertionError):
    """An invariant failed in one seeded run."""


@dataclass
class _GrantRec:
    fencing: int
    holder: str
    issued: float
    end: float  # released, or issued + lease


@dataclass
class _Robot:
    name: str
    group: int
    offset: float
    rate: float
    wants: int
    honest: bool = True
    up: bool = True
    life: int = 0
    lessee: Lessee | None = None
    using: tuple[float, int] | None = None  # (global start, fencing)
    want_since: float | None = None
    polling: bool = False
    rounds_seen: set[str] = field(default_factory=set)
    pending: dict[str, set[str]] = field(default_factory=dict)  # round -> peers still running

    def clock(self, t: float) -> float:
        return self.offset + self.rate * t

    def at(self, local: float) -> float:
        return (local - self.offset) / self.rate


@dataclass
class Report:
    seed: int
    k: int
    grants: int
    uses: int
    worst_wait: float
    forged_dropped: int
    resource_restarts: int
    robot_restarts: int
    two_groups: bool
    byzantine: bool


class Sim:
    """One seeded run (see the module docstring); ``run`` returns a ``Report``."""

    def __init__(self, seed: int) -> None:
        self.seed = seed
        rng = self.rng = random.Random(seed)
        self.k = k = 2 + seed % 7
        self.byzantine = k >= 3 and rng.random() < 0.5
        honest = k - 1 if self.byzantine else k
        self.two_groups = honest >= 2 and rng.random() < 0.3
        self.keep_state = rng.random() < 0.5
        self.loss = rng.choice((0.0, 0.05, 0.2))
        self.dup = rng.choice((0.0, 0.1, 0.3))
        self.replays = rng.choice((0.0, 2.0, 10.0))  # per second
        self.robots: dict[str, _Robot] = {}
        for i in range(k):
            name = chr(ord("A") + i)
            group = (i % 2) if self.two_groups else 0
            self.robots[name] = _Robot(name, group, rng.uniform(0, 1000),
                                       rng.uniform(1 - RHO, 1 + RHO), rng.choice((1, 1, 2)))
        if self.byzantine:
            self.robots["M"] = self.robots.pop(chr(ord("A") + k - 1))
            self.robots["M"].name, self.robots["M"].honest, self.robots["M"].group = "M", False, 9
        self.honest = [r for r in self.robots.values() if r.honest]
        # the pairwise outcome of every pair that can negotiate: (winner, loser, rounds, starter)
        self.pairs: dict[frozenset[str], tuple[str, str, int, str] | None] = {}
        for a, b in combinations(sorted(r.name for r in self.honest), 2):
            if self.robots[a].group != self.robots[b].group:
                continue
            if rng.random() < 0.2:
                self.pairs[frozenset((a, b))] = None  # no agreement
            else:
                w, lo = (a, b) if rng.random() < 0.5 else (b, a)
                self.pairs[frozenset((a, b))] = (w, lo, rng.randint(1, 6), rng.choice((a, b)))
        self.events: list[tuple[float, int, str, tuple]] = []
        self._n = 0
        self.sent: list[tuple[str, object, frozenset[str]]] = []
        self.grants: list[_GrantRec] = []
        self.uses: list[tuple[str, int, float, float]] = []
        self.disk: dict[str, object] = {"runs": 0, "fencing": 0, "holder": None, "expires": 0.0}
        self.res_up = True
        self.res_life = 0
        self.controller: ResourceController | None = None
        self.timer_at = float("inf")
        self.checked: set[tuple[int, str]] = set()
        self.rosters: list[str] = []
        self.worst_wait = 0.0
        self.forged = 0
        self.res_restarts = self.robot_restarts = 0
        self.t = 0.0

    # -- plumbing ----------------------------------------------------------------------

    def at(self, t: float, kind: str, *args: object) -> None:
        self._n += 1
        heapq.heappush(self.events, (t, self._n, kind, args))

    def send(self, to: str, statement: object, by: frozenset[str]) -> None:
        """Put a message on the network: lost, delayed, duplicated (reordered by delays)."""
        if len(self.sent) < 400:
            self.sent.append((to, statement, by))
        elif self.rng.random() < 0.1:
            self.sent[self.rng.randrange(400)] = (to, statement, by)
        copies = 1 + (self.rng.random() < self.dup)
        for _ in range(copies):
            if self.t < FAULT_END and self.rng.random() < self.loss:
                continue
            self.at(self.t + self.rng.uniform(*DELAY), "deliver", to, statement, by)

    def authentic(self, statement: object, by: frozenset[str]) -> bool:
        if frozenset(signers(statement)) <= by:
            return True
        self.forged += 1
        return False

    # -- the resource ------------------------------------------------------------------

    def start_resource(self) -> None:
        t, lease = self.t, CONFIG.lease
        self.res_up, self.res_life = True, self.res_life + 1
        if self.keep_state:
            self.disk["runs"] = int(self.disk["runs"]) + 1  # type: ignore[call-overload]
            holder, expires = self.disk["holder"], float(self.disk["expires"])  # type: ignore[arg-type]
            quiet = 0.0 if holder is None else min(lease, max(0.0, expires - t))
            epoch, fencing = str(self.disk["runs"]), int(self.disk["fencing"])  # type: ignore[call-overload]
        else:
            us = int(t * 1e6) + 10**12  # the wall clock in microseconds
            epoch, fencing, quiet = f"t{us}", us, lease
        self.controller = ResourceController(RES, CONFIG, epoch=epoch, fencing=fencing,
                                             quiet_until=t + quiet if quiet > 0 else None)
        self.timer_at = float("inf")
        self.apply([])

    def apply(self, effects: list) -> None:
        assert self.controller is not None
        for effect in effects:
            if isinstance(effect, Persist):
                if self.keep_state:
                    self.disk.update(fencing=effect.fencing, holder=effect.holder,
                                     expires=self.t + effect.remaining)
                if effect.holder is None and self.grants:
                    g = self.grants[-1]
                    if g.fencing == effect.fencing:
                        g.end = min(g.end, self.t)
                elif effect.holder is not None and self.t < FAULT_END \
                        and self.rng.random() < 0.05:
                    self.crash_resource()  # written, never sent
                    return
            elif isinstance(effect, Send):
                st = effect.statement
                if isinstance(st, Grant):
                    if self.grants and st.fencing <= self.grants[-1].fencing:
                        if st.fencing != self.grants[-1].fencing:
                            raise Violation(f"seed {self.seed}: fencing went down")
                    else:
                        self.grants.append(_GrantRec(st.fencing, st.holder, self.t,
                                                     self.t + CONFIG.lease))
                if isinstance(st, Order):  # the robots here act on grants alone
                    if (self.res_life, st.round) not in self.checked:
                        self.checked.add((self.res_life, st.round))
                        self.check_order(st)
                        self.sent.append((RES, st, frozenset((RES,))))  # for replays
                    continue
                if isinstance(st, Roster):
                    self.rosters.append(st.round)
                targets = [effect.to] if effect.to is not None else list(self.robots)
                for name in targets:
                    self.send(name, st, frozenset((RES,)))
        nxt = self.controller.next_event()
        if nxt is not None and (nxt < self.timer_at or self.timer_at <= self.t):
            self.timer_at = max(nxt, self.t)
            self.at(self.timer_at, "tick", self.res_life)

    def crash_resource(self) -> None:
        self.res_up, self.controller = False, None
        self.res_restarts += 1
        restart = min(self.t + self.rng.uniform(0.05, 0.8), FAULT_END - 0.01)
        self.at(max(restart, self.t + 0.001), "res-restart")

    def check_order(self, order: Order) -> None:
        if order.order != rank(list(order.arrivals), order.arrivals, order.outcomes)[0]:
            raise Violation(f"seed {self.seed}: the order is not rank's")
        for edge in order.outcomes:
            if edge.basis is Basis.AGREEMENT:
                truth = self.pairs.get(frozenset((edge.first, edge.second)))
                if truth is None or truth[:2] != (edge.first, edge.second):
                    raise Violation(f"seed {self.seed}: {edge.first} won over {edge.second} "
                                    "without a concession")

    # -- robots ------------------------------------------------------------------------

    def want(self, r: _Robot) -> None:
        if not r.up or r.wants <= 0 or r.using is not None:
            return
        assert r.lessee is not None
        if r.want_since is None:
            r.want_since = self.t
        self.send(RES, r.lessee.request(r.clock(self.t)), frozenset((r.name,)))
        if not r.polling:
            r.polling = True
            self.at(r.at(r.clock(self.t) + POLL), "poll", r.name, r.life)

    def poll(self, r: _Robot) -> None:
        assert r.lessee is not None
        if r.using is None and r.lessee.wanting:
            if r.lessee.due(r.clock(self.t)):
                self.send(RES, r.lessee.request(r.clock(self.t)), frozenset((r.name,)))
            self.at(r.at(r.clock(self.t) + POLL), "poll", r.name, r.life)
        else:
            r.polling = False
        if not r.honest:
            self.misbehave(r)

    def on_grant(self, r: _Robot, grant: Grant) -> None:
        assert r.lessee is not None
        now = r.clock(self.t)
        if r.using is not None or not r.lessee.on_grant(grant, now):
            return
        r.using = (self.t, grant.fencing)
        if r.want_since is not None:
            wait = self.t - max(r.want_since, FAULT_END)
            if wait > 0:
                self.worst_wait = max(self.worst_wait, wait)
                if wait > bound(self.k):
                    raise Violation(f"seed {self.seed}: {r.name} waited {wait:.2f} s")
            r.want_since = None
        until = r.lessee.until or now
        if r.honest:  # mostly a short use; now and then to the lease's end
            stop = min(until, now + (self.rng.uniform(0.05, 0.6) if self.rng.random() < 0.7
                                     else 5.0))
        else:
            stop = until  # M holds to the end and never releases
        self.at(r.at(stop), "stop", r.name, r.life)

    def stop(self, r: _Robot) -> None:
        assert r.lessee is not None and r.using is not None
        start, fencing = r.using
        r.using = None
        self.uses.append((r.name, fencing, start, self.t))
        release = r.lessee.release(r.clock(self.t))
        if release is not None and r.honest:
            self.send(RES, release, frozenset((r.name,)))
        r.wants -= 1 if r.honest else 0
        if r.wants > 0 or not r.honest:
            self.at(self.t + self.rng.uniform(0.0, 0.5), "want", r.name, r.life)

    def on_roster(self, r: _Robot, roster: Roster) -> None:
        if roster.round in r.rounds_seen or r.name not in roster.arrivals or not r.honest:
            return
        r.rounds_seen.add(roster.round)
        peers = {p for p in roster.arrivals if frozenset((p, r.name)) in self.pairs}
        r.pending[roster.round] = set(peers)
        for peer in sorted(peers):
            self.at(self.t + self.rng.uniform(0.01, 0.3), "pair", r.name, r.life,
                    roster.round, peer, tuple(sorted(peers)))
        if not peers:
            self.send(RES, Done(RES, roster.round, r.name, ()), frozenset((r.name,)))

    def pair_over(self, r: _Robot, round_id: str, peer: str, peers: tuple[str, ...]) -> None:
        outcome = self.pairs[frozenset((r.name, peer))]
        if outcome is not None and outcome[1] == r.name:
            w, lo, rounds, starter = outcome
            self.send(RES, Accept(RES, round_id, w, lo, rounds, starter), frozenset((lo,)))
        left = r.pending.get(round_id, set())
        left.discard(peer)
        if not left:
            self.send(RES, Done(RES, round_id, r.name, peers), frozenset((r.name,)))

    def misbehave(self, m: _Robot) -> None:
        """M, trusted by everyone, says what only others may say (and some of its own)."""
        rng, by = self.rng, frozenset(("M",))
        victim = rng.choice(self.honest).name
        rid = rng.choice(self.rosters) if self.rosters else "1.1"
        fencing = max((g.fencing for g in self.grants), default=1)
        choice = rng.randrange(6)
        if choice == 0:
            self.send(RES, Accept(RES, rid, "M", victim, 1, "M"), by)  # victim "conceded"
        elif choice == 1:
            self.send(RES, Release(RES, victim, fencing, 1), by)  # "victim is done"
        elif choice == 2:
            self.send(victim, Grant(RES, rid, victim, fencing + 1, 1, 60.0), by)
        elif choice == 3:
            self.send(RES, Done(RES, rid, victim, ("M",)), by)
        elif choice == 4:
            self.send(RES, Request(RES, victim, 2**62), by)
        else:
            self.send(RES, Release(RES, "M", fencing, 0), by)  # its own, of a grant not its

    def crash_robot(self, r: _Robot) -> None:
        if not r.up:
            return
        if r.using is not None:
            start, fencing = r.using
            self.uses.append((r.name, fencing, start, self.t))
            r.using = None
        r.up, r.lessee, r.polling, r.pending = False, None, False, {}
        r.rounds_seen = set()
        r.life += 1
        self.robot_restarts += 1
        restart = min(self.t + self.rng.uniform(0.05, 0.8), FAULT_END - 0.01)
        self.at(max(restart, self.t + 0.001), "robot-restart", r.name)

    def start_robot(self, r: _Robot) -> None:
        r.up = True
        r.lessee = Lessee(r.name, RES, seq_base=int(r.clock(self.t) * 1e6), margin=MARGIN,
                          poll=POLL)
        r.want_since = None
        if r.wants > 0:
            self.at(self.t + self.rng.uniform(0.0, 0.3), "want", r.name, r.life)

    # -- the run -----------------------------------------------------------------------

    def run(self) -> Report:
        rng = self.rng
        self.start_resource()
        for r in self.robots.values():
            self.start_robot(r)
            self.at(rng.uniform(0, FAULT_END * 0.8), "want", r.name, r.life)
        for _ in range(rng.choice((0, 0, 1, 2))):
            self.at(rng.uniform(0, FAULT_END - 0.9), "res-crash")
        for _ in range(rng.choice((0, 1, 2, 3))):
            self.at(rng.uniform(0, FAULT_END - 0.9), "robot-crash", rng.choice(list(self.robots)))
        t = 0.0
        while self.replays and t < FAULT_END + 2.0:
            t += rng.expovariate(self.replays)
            self.at(t, "replay")
        horizon = FAULT_END + bound(self.k) + 1.0
        while self.events:
            t, _, kind, args = heapq.heappop(self.events)
            if t > horizon:
                break
            self.t = t
            self.step(kind, args)
            if t > FAULT_END and not any(r.wants > 0 for r in self.honest):
                break
        self.check()
        return Report(self.seed, self.k, len(self.grants), len(self.uses), self.worst_wait,
                      self.forged, self.res_restarts, self.robot_restarts, self.two_groups,
                      self.byzantine)

    def step(self, kind: str, args: tuple) -> None:
        if kind == "deliver":
            to, statement, by = args
            if not self.authentic(statement, by):
                return
            if to == RES:
                if self.res_up and self.controller is not None:
                    self.apply(self.controller.receive(statement, self.t))
                return
            r = self.robots[to]
            if not r.up:
                return
            if isinstance(statement, Grant):
                self.on_grant(r, statement)
            elif isinstance(statement, Roster):
                self.on_roster(r, statement)
        elif kind == "tick":
            if self.res_up and args[0] == self.res_life and self.controller is not None:
                self.apply(self.controller.tick(self.t))
        elif kind == "replay":
            if self.sent:
                _, statement, by = self.rng.choice(self.sent)
                to = self.rng.choice([RES, *self.robots])
                self.at(self.t + self.rng.uniform(*DELAY), "deliver", to, statement, by)
        elif kind == "res-crash":
            if self.res_up:
                self.crash_resource()
        elif kind == "res-restart":
            if not self.res_up:
                self.start_resource()
        elif kind == "robot-crash":
            self.crash_robot(self.robots[args[0]])
        elif kind == "robot-restart":
            self.start_robot(self.robots[args[0]])
        else:
            r = self.robots[args[0]]
            if not r.up or args[1] != r.life:
                return
            if kind == "want":
                self.want(r)
            elif kind == "poll":
                self.poll(r)
            elif kind == "stop":
                if r.using is not None:
                    self.stop(r)
            elif kind == "pair":
                self.pair_over(r, *args[2:])

    def check(self) -> None:
        seed = self.seed
        for r in self.robots.values():  # a robot still in the resource at the end stops now
            if r.using is not None:
                self.uses.append((r.name, r.using[1], r.using[0], self.t))
                r.using = None
        for a, b in zip(self.grants, self.grants[1:], strict=False):
            if b.issued < a.end:
                raise Violation(f"seed {seed}: grant {b.fencing} to {b.holder} at {b.issued:.3f} "
                                f"while {a.fencing} to {a.holder} ran to {a.end:.3f}")
            if b.fencing <= a.fencing:
                raise Violation(f"seed {seed}: fencing {b.fencing} after {a.fencing}")
        by_fencing = {g.fencing: g for g in self.grants}
        for name, fencing, start, end in self.uses:
            g = by_fencing.get(fencing)
            if not self.robots[name].honest:
                continue
            if g is None or g.holder != name or start < g.issued or end > g.end:
                raise Violation(f"seed {seed}: {name} used the lift [{start:.3f}, {end:.3f}] "
                                f"without an unexpired grant ({g})")
        honest_uses = sorted((s, e, n) for n, _, s, e in self.uses if self.robots[n].honest)
        for (_, e1, n1), (s2, _, n2) in zip(honest_uses, honest_uses[1:], strict=False):
            if s2 < e1:
                raise Violation(f"seed {seed}: {n1} and {n2} in the lift at once")
        for r in self.honest:
            if r.wants > 0 and r.up and r.want_since is not None:
                wait = self.t - max(r.want_since, FAULT_END)
                if wait > bound(self.k):
                    raise Violation(f"seed {seed}: {r.name} never served ({wait:.2f} s)")
