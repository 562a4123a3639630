"""The resource grants: a pure, deterministic controller for one contended resource.

Why the resource decides who holds it: mutual exclusion among peers needs
every peer to agree on who is in the round, and peers that never saw each
other cannot (docs/fleet.md). The resource's own controller sees every
request, so it fixes the roster, and if it is down nobody can use the
resource anyway: granting from it adds no point of failure. The ethics stay
between the robots: they negotiate pairwise, as in the paper, and the
controller learns only who conceded to whom (``Accept``/``Agreement``), never a
condition, a weight or a utility.

Sans-I/O, like ``Negotiator`` and h11: no clock, no network, no crypto. The
caller feeds it statements whose signatures it has already checked
(``receive``) and the passing of time (``tick``), each with ``now`` on the
resource's monotonic clock, and carries out the effects it returns, in order:
``Persist`` (write the grant state durably) *before* the ``Send`` after it.

A round:

1. **Roster.** A request from a robot that is in no open round opens a
   window of ``window`` seconds; every request received within it joins. A
   member's arrival is when its first request reached the resource (the
   resource's arrival clock, the one first come uses). A request arriving
   later opens or joins the next round.
2. **Proofs.** When the window closes the resource sends the ``Roster``; the
   members negotiate pairwise and send the loser's ``Accept`` (or a co-signed
   ``Agreement``). After ``decide`` seconds, or once every pair is proven, the
   order is ``rank`` over the roster (docs/multilateral.md unchanged; a pair
   counts as proven, too, once both its robots sent a ``Done`` naming each
   other, so a pair without agreement costs no wait): a pair
   proven by one concession is an agreement edge; a pair without proof, or
   with concessions both ways, is first come on the arrival clock.
3. **Grants.** Rounds are served in the order they opened, each in its
   order, one holder at a time: a ``Grant`` with a lease and a fencing number
   one above the last one ever issued. A ``Release`` of that fencing number,
   or the lease running out on the resource's clock, passes it on. A member
   whose last signed word (a request, or its own ``Done`` or concession in
   the round) is older than ``stale`` when its turn comes has gone: it is
   skipped (and joins a later round if it asks again). Its ``Done`` counts:
   under load its heartbeats can lag behind its negotiations, and a robot
   that has just signed that its pairs are over is not gone.

**Never two unexpired grants.** A grant is issued only in phase ``FREE``,
which is entered only by a release of the current grant, by its expiry on
the resource's clock, or, after a restart, once ``quiet_until`` has passed
(the caller sets it to the restored grant's expiry, or one full lease when it
kept no state). The robot's side (``Lessee``) times its lease from when it
sent the request the grant answers, which precedes the grant, and stops
``margin`` early, so it stops before the resource's lease ends whatever the
network delays, as long as the clocks' rates differ by less than
``margin / (2 * lease)``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from itertools import combinations

from ._multilateral import Basis, PairOutcome, rank
from ._statements import (
    Accept,
    Agreement,
    Done,
    Grant,
    Order,
    Release,
    Request,
    Roster,
    Statement,
)

__all__ = [
    "GRANT_TRANSITIONS",
    "ROUND_TRANSITIONS",
    "GrantConfig",
    "GrantPhase",
    "Lessee",
    "Persist",
    "ResourceController",
    "RoundPhase",
    "Send",
    "decide_pairs",
]


class GrantPhase(StrEnum):
    """Whether the resource may grant: after a restart it waits, then it is free or held."""

    QUIET = "quiet"
    FREE = "free"
    HELD = "held"


class RoundPhase(StrEnum):
    """Where one round is: taking requests, waiting for proofs, serving its order."""

    GATHERING = "gathering"
    NEGOTIATING = "negotiating"
    SERVING = "serving"
    DONE = "done"


#: The only moves of the grant phase: (phase, event) -> next phase.
GRANT_TRANSITIONS: dict[tuple[GrantPhase, str], GrantPhase] = {
    (GrantPhase.QUIET, "quiet-over"): GrantPhase.FREE,
    (GrantPhase.FREE, "grant"): GrantPhase.HELD,
    (GrantPhase.HELD, "release"): GrantPhase.FREE,
    (GrantPhase.HELD, "expire"): GrantPhase.FREE,
}

#: The only moves of a round: (phase, event) -> next phase.
ROUND_TRANSITIONS: dict[tuple[RoundPhase, str], RoundPhase] = {
    (RoundPhase.GATHERING, "window-closed"): RoundPhase.NEGOTIATING,
    (RoundPhase.GATHERING, "alone"): RoundPhase.SERVING,
    (RoundPhase.NEGOTIATING, "decided"): RoundPhase.SERVING,
    (RoundPhase.SERVING, "served"): RoundPhase.DONE,
}


@dataclass(frozen=True, slots=True)
class GrantConfig:
    """Timing, in seconds of the resource's clock (defaults: docs/fleet.md)."""

    window: float = 0.2
    decide: float = 5.0
    lease: float = 2.0
    stale: float = 1.0

    def __post_init__(self) -> None:
        for name in ("window", "decide", "lease", "stale"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")


@dataclass(frozen=True, slots=True)
class Send:
    """Send ``statement`` (signed by the resource) to ``to``, or to every robot if ``None``."""

    statement: Statement
    to: str | None = None


@dataclass(frozen=True, slots=True)
class Persist:
    """Write durably: the last fencing number issued, its holder, and the seconds left.

    ``holder`` is ``None`` once the grant was released or expired. The caller
    must have written it before carrying out the effects that follow it.
    """

    fencing: int
    holder: str | None
    remaining: float


Effect = Send | Persist


@dataclass
class _Round:
    id: str
    phase: RoundPhase
    opened: float
    arrivals: dict[str, float] = field(default_factory=dict)
    roster_at: float = 0.0
    proofs: dict[frozenset[str], set[tuple[str, str, int, str]]] = field(default_factory=dict)
    done: dict[str, frozenset[str]] = field(default_factory=dict)
    roster: Roster | None = None
    order: Order | None = None
    next: int = 0

    def move(self, event: str) -> None:
        self.phase = ROUND_TRANSITIONS[(self.phase, event)]

    def proven(self) -> bool:
        """Every pair has a concession, or both its robots said they are done with it."""
        pairs = combinations(sorted(self.arrivals), 2)
        return all(frozenset((a, b)) in self.proofs
                   or (b in self.done.get(a, ()) and a in self.done.get(b, ()))
                   for a, b in pairs)


def _first_come(arrivals: dict[str, float], a: str, b: str) -> tuple[str, str]:
    return (a, b) if (arrivals[a], a) < (arrivals[b], b) else (b, a)


def decide_pairs(arrivals: dict[str, float],
                 proofs: dict[frozenset[str], set[tuple[str, str, int, str]]],
                 ) -> tuple[PairOutcome, ...]:
    """One edge per pair: its one proven concession, else first come on the arrival clock."""
    outcomes = []
    for a, b in combinations(sorted(arrivals, key=lambda n: (arrivals[n], n)), 2):
        claims = proofs.get(frozenset((a, b)), set())
        directions = {(w, lo) for w, lo, _, _ in claims}
        if len(directions) == 1:
            winner, loser, rounds, starter = min(claims)
            outcomes.append(PairOutcome(winner, loser, Basis.AGREEMENT, rounds, starter))
        else:  # no proof, or concessions both ways (a robot signed two contrary ones)
            first, second = _first_come(arrivals, a, b)
            outcomes.append(PairOutcome(first, second, Basis.FIRST_COME, 0, first))
    return tuple(outcomes)


class ResourceController:
    """The controller of one resource (see the module docstring).

    ``epoch`` names this run of the controller in every round id, so a
    statement about a round of an earlier run matches no round now.
    ``fencing`` is the last fencing number ever issued (restored from the
    state); ``quiet_until`` is when it may grant again after a restart.
    ``salt`` (a caller's random source, called once per round) ends every
    round id with something nobody can guess before the roster names it: a
    robot then cannot obtain a peer's signed concession for a round that does
    not exist yet (docs/fleet.md). Without it, ids are ``<epoch>.<n>``.
    """

    def __init__(self, name: str, config: GrantConfig | None = None, *, epoch: str = "0",
                 fencing: int = 0, quiet_until: float | None = None,
                 salt: Callable[[], str] | None = None) -> None:
        self.name = name
        self._salt = salt
        self.config = config or GrantConfig()
        self.epoch = epoch
        self.fencing = int(fencing)
        self.phase = GrantPhase.FREE if quiet_until is None else GrantPhase.QUIET
        self.quiet_until = quiet_until
        self.holder: str | None = None
        self.grant: Grant | None = None
        self.granted_at = 0.0
        self.rounds: list[_Round] = []
        self.member_of: dict[str, _Round] = {}
        self.last_seq: dict[str, int] = {}
        self.heard: dict[str, float] = {}
        self.dropped: dict[str, int] = {}
        self._opened = 0

    # -- inputs ------------------------------------------------------------------------

    def receive(self, statement: Statement, now: float) -> list[Effect]:
        """A statement whose signatures the caller has checked; returns what to do."""
        if getattr(statement, "resource", None) != self.name:
            return self._drop("wrong-resource")
        out = self.tick(now)  # first what the time alone decides (a window that closed)
        if isinstance(statement, Request):
            out += self._on_request(statement, now)
        elif isinstance(statement, Accept | Agreement):
            out += self._on_proof(statement, now)
        elif isinstance(statement, Done):
            out += self._on_done(statement, now)
        elif isinstance(statement, Release):
            out += self._on_release(statement, now)
        else:  # rosters, orders and grants are the resource's own words
            return out + self._drop("not-for-the-resource")
        return out + self.tick(now)

    def tick(self, now: float) -> list[Effect]:
        """Time has passed: close windows, decide rounds, expire the lease, grant."""
        out: list[Effect] = []
        for rnd in self.rounds:
            if rnd.phase is RoundPhase.GATHERING and now >= rnd.opened + self.config.window:
                out += self._close_window(rnd, now)
            if rnd.phase is RoundPhase.NEGOTIATING and (
                    rnd.proven() or now >= rnd.roster_at + self.config.decide):
                out += self._decide(rnd)
        if self.phase is GrantPhase.QUIET and self.quiet_until is not None \
                and now >= self.quiet_until:
            self._move("quiet-over")
        if self.phase is GrantPhase.HELD and now >= self.granted_at + self.config.lease:
            out += self._end_grant("expire")
        if self.phase is GrantPhase.FREE:
            out += self._grant_next(now)
        return out

    def next_event(self) -> float | None:
        """The earliest time at which ``tick`` has something to do (for the caller's timer)."""
        times = []
        for rnd in self.rounds:
            if rnd.phase is RoundPhase.GATHERING:
                times.append(rnd.opened + self.config.window)
            elif rnd.phase is RoundPhase.NEGOTIATING:
                times.append(rnd.roster_at + self.config.decide)
        if self.phase is GrantPhase.QUIET and self.quiet_until is not None:
            times.append(self.quiet_until)
        if self.phase is GrantPhase.HELD:
            times.append(self.granted_at + self.config.lease)
        return min(times, default=None)

    # -- handlers ----------------------------------------------------------------------

    def _on_request(self, request: Request, now: float) -> list[Effect]:
        robot = request.robot
        if request.seq <= self.last_seq.get(robot, -1):
            return self._drop("stale-request")  # a replay, a duplicate, or sent before a release
        self.last_seq[robot] = request.seq
        self.heard[robot] = now
        rnd = self.member_of.get(robot)
        if rnd is None:
            rnd = next((r for r in self.rounds if r.phase is RoundPhase.GATHERING), None)
            if rnd is None:
                self._opened += 1
                rid = f"{self.epoch}.{self._opened}"
                if self._salt is not None:
                    rid = f"{rid}.{self._salt()}"
                rnd = _Round(rid, RoundPhase.GATHERING, now)
                self.rounds.append(rnd)
            rnd.arrivals[robot] = round(now - rnd.opened, 6)
            self.member_of[robot] = rnd
            return []
        # a member asking again: it may have missed what we said, so say it again
        out: list[Effect] = []
        if rnd.phase is RoundPhase.NEGOTIATING and rnd.roster is not None:
            out.append(Send(rnd.roster, robot))
        elif rnd.phase is RoundPhase.SERVING and rnd.order is not None:
            out.append(Send(rnd.order, robot))
            if self.holder == robot and self.grant is not None:
                out.append(Send(self.grant, robot))
        return out

    def _on_proof(self, proof: Accept | Agreement, now: float) -> list[Effect]:
        rnd = self.member_of.get(proof.winner)
        if rnd is None or rnd.id != proof.round or self.member_of.get(proof.loser) is not rnd:
            return self._drop("not-this-round")
        if rnd.phase is not RoundPhase.NEGOTIATING:
            return self._drop("late-proof")
        if proof.winner == proof.loser or proof.starter not in (proof.winner, proof.loser) \
                or proof.rounds < 1:
            return self._drop("invalid-proof")
        pair = frozenset((proof.winner, proof.loser))
        rnd.proofs.setdefault(pair, set()).add(
            (proof.winner, proof.loser, int(proof.rounds), proof.starter))
        self._heard(proof.loser, now)  # its own signed concession
        return []

    def _on_done(self, done: Done, now: float) -> list[Effect]:
        rnd = self.member_of.get(done.robot)
        if rnd is None or rnd.id != done.round:
            return self._drop("not-this-round")
        if rnd.phase is not RoundPhase.NEGOTIATING:
            return self._drop("late-proof")
        rnd.done[done.robot] = frozenset(done.peers)
        self._heard(done.robot, now)
        return []

    def _heard(self, robot: str, now: float) -> None:
        """A statement ``robot`` signed itself, for its round: it is still there."""
        self.heard[robot] = max(self.heard.get(robot, now), now)

    def _on_release(self, release: Release, now: float) -> list[Effect]:
        robot = release.robot
        # the robot itself says its requests up to seq are void: always safe to honour
        self.last_seq[robot] = max(self.last_seq.get(robot, -1), release.seq)
        if self.phase is GrantPhase.HELD and self.holder == robot \
                and self.grant is not None and release.fencing == self.grant.fencing:
            return self._end_grant("release")
        return self._drop("not-the-grant")

    # -- steps -------------------------------------------------------------------------

    def _close_window(self, rnd: _Round, now: float) -> list[Effect]:
        members = tuple(sorted(rnd.arrivals.items(), key=lambda m: (m[1], m[0])))
        if len(members) == 1:
            rnd.move("alone")
            rnd.order = Order(self.name, rnd.id, members, (), (members[0][0],))
            return [Send(rnd.order, members[0][0])]
        rnd.move("window-closed")
        rnd.roster_at = now
        rnd.roster = Roster(self.name, rnd.id, members, self.config.decide)
        return [Send(rnd.roster)]

    def _decide(self, rnd: _Round) -> list[Effect]:
        outcomes = decide_pairs(rnd.arrivals, rnd.proofs)
        order, _ = rank(rnd.arrivals, rnd.arrivals, outcomes)
        rnd.move("decided")
        assert rnd.roster is not None
        rnd.order = Order(self.name, rnd.id, rnd.roster.members, outcomes, order)
        rnd.proofs.clear()
        rnd.done.clear()
        return [Send(rnd.order)]

    def _grant_next(self, now: float) -> list[Effect]:
        while self.rounds:
            rnd = self.rounds[0]
            if rnd.phase is not RoundPhase.SERVING or rnd.order is None:
                return []  # rounds are served in the order they opened
            while rnd.next < len(rnd.order.order):
                robot = rnd.order.order[rnd.next]
                if self.member_of.get(robot) is not rnd:
                    rnd.next += 1  # left the round already
                    continue
                if now - self.heard.get(robot, float("-inf")) > self.config.stale:
                    rnd.next += 1  # gone: it asks again to join a later round
                    del self.member_of[robot]
                    continue
                return self._issue(rnd, robot, now)
            rnd.move("served")
            self.rounds.pop(0)
        return []

    def _issue(self, rnd: _Round, robot: str, now: float) -> list[Effect]:
        self.fencing += 1
        self.holder = robot
        self.granted_at = now
        self.grant = Grant(self.name, rnd.id, robot, self.fencing, self.last_seq[robot],
                           self.config.lease)
        self._move("grant")
        return [Persist(self.fencing, robot, self.config.lease), Send(self.grant, robot)]

    def _end_grant(self, event: str) -> list[Effect]:
        robot = self.holder
        assert robot is not None
        rnd = self.member_of.pop(robot, None)
        if rnd is not None and rnd.order is not None and rnd.next < len(rnd.order.order) \
                and rnd.order.order[rnd.next] == robot:
            rnd.next += 1
        # its requests so far were answered by this grant; only newer ones ask again
        self.holder, self.grant = None, None
        self._move(event)
        return [Persist(self.fencing, None, 0.0)]

    def _move(self, event: str) -> None:
        self.phase = GRANT_TRANSITIONS[(self.phase, event)]

    def _drop(self, reason: str) -> list[Effect]:
        self.dropped[reason] = self.dropped.get(reason, 0) + 1
        return []


class Lessee:
    """A robot's side of the grants: its requests, its lease, its release. Pure.

    ``seq_base`` should grow across the robot's restarts (its wall clock in
    microseconds), so the resource never takes a new request for a replay.
    The robot holds from a valid grant until ``margin`` before the lease ends,
    timed from when it sent the request the grant answers.
    """

    _KEEP = 512  # requests whose send time is remembered

    def __init__(self, robot: str, resource: str, *, seq_base: int = 0, margin: float = 0.2,
                 poll: float = 0.1) -> None:
        self.robot, self.resource = robot, resource
        self.margin, self.poll = margin, poll
        self.seq = int(seq_base)
        self.sent: dict[int, float] = {}
        self.grant: Grant | None = None
        self.until: float | None = None
        self.used_fencing = 0
        self.wanting = False
        self._last_sent = float("-inf")

    def request(self, now: float) -> Request:
        """A new request (a new seq); send it now. While waiting, call it every ``poll``."""
        self.wanting = True
        self.seq += 1
        self.sent[self.seq] = now
        self._last_sent = now
        while len(self.sent) > self._KEEP:
            del self.sent[min(self.sent)]
        return Request(self.resource, self.robot, self.seq)

    def due(self, now: float) -> bool:
        """Whether a waiting robot should send its next request now."""
        return self.wanting and not self.holding(now) and now - self._last_sent >= self.poll

    def on_grant(self, grant: Grant, now: float) -> bool:
        """Take a grant the resource signed; ``True`` if the robot may use the resource now."""
        if grant.resource != self.resource or grant.holder != self.robot \
                or grant.fencing <= self.used_fencing or grant.seq not in self.sent \
                or not self.wanting:
            return self.holding(now)
        until = self.sent[grant.seq] + grant.lease - self.margin
        if until <= now:
            return self.holding(now)
        self.grant, self.until, self.used_fencing = grant, until, grant.fencing
        return True

    def holding(self, now: float) -> bool:
        """Whether the robot may use the resource at ``now`` (its own monotonic clock)."""
        return self.until is not None and now < self.until

    def release(self, now: float) -> Release | None:
        """Stop using the resource; the ``Release`` to send (``None`` if nothing is held)."""
        self.wanting = False
        held, self.grant, self.until = self.grant, None, None
        self.seq += 1
        if held is None:
            return None
        return Release(self.resource, self.robot, held.fencing, self.seq)
