"""Fleets over Zenoh routers: k-party rounds for shared resources, many robots per process.

The decisions are the pure ``QueueMember``'s (robethichor.negotiation); this
module moves its messages over Eclipse Zenoh and feeds it time and liveliness,
as the bilateral Zenoh adapter does for sessions. Robots connect as Zenoh
*clients* to one or more *routers* (``robethichor router``), so a fleet spans
floors, buildings and sites the way Zenoh routers do (docs/fleet.md).

Key expressions, for resource ``<res>`` (names as ``valid_name``):

* ``robethichor/fleet/<res>/to/<name>``: messages for robot ``name``;
* ``robethichor/fleet/<res>/all``: messages for every member of the round;
* ``robethichor/fleet/<res>/alive/<round>/<digest>/<name>[/yield|/open]``: the
  robot's liveliness tokens (``_admission``). When a robot's session dies
  (crash, cut, frozen past the lease) the router drops them, and the others
  drop the robot from the round.

A robot opens its round only on a liveliness *query* answered by its router
after its own token is there (``_admission.decide``), so two groups at one
resource never run at once even when their rosters do not know each other.

One ``FleetHost`` runs several robots in one process, one Zenoh session each
(so each has its own liveliness), with one timer thread that ticks them all;
a test or a simulation runs dozens of robots on one machine this way.

Why one module of this size: the host's timer thread, the robots' sessions and
the admission queries share one lock and one notion of "now"; split, the order
in which a robot declares its token, queries the router and opens (what makes
admission sound) would be spread over several files.

Security: with a ``FleetSigner`` in its spec, every frame a robot sends is
signed with its Ed25519 key and every frame it receives is checked against its
trust map before the state machine sees it (``_signing``); without one the
robot sends plain JSON and must rely on Zenoh's link security and ACLs alone
(docs/fleet.md).
"""

from __future__ import annotations

import hashlib
import json
import threading
import time
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import zenoh

from robethichor.negotiation import (
    BROADCAST,
    QueueConfig,
    QueueMember,
    decode_queue,
    encode_queue,
)

from ._admission import ALIVE, Admission, Token, decide, parse_token
from ._routers import client_config, open_router, router_config
from ._signing import FleetSigner

__all__ = ["FleetHost", "FleetRobot", "RobotSpec", "all_key", "alive_key", "client_config",
           "roster_digest",
           "open_router", "router_config", "to_key"]

_PREFIX = "robethichor/fleet"
_PUT: dict[str, Any] = {
    "priority": zenoh.Priority.INTERACTIVE_HIGH,
    "congestion_control": zenoh.CongestionControl.BLOCK,
    "express": True,
}


def to_key(resource: str, name: str) -> str:
    return f"{_PREFIX}/{resource}/to/{name}"


def all_key(resource: str) -> str:
    return f"{_PREFIX}/{resource}/all"


def roster_digest(roster: Mapping[str, float]) -> str:
    """A short digest of a roster, names and arrival times: part of every message's round.

    Two robots given different rosters for one round (a typo, a stale file)
    would otherwise each trust its own first-come order, and the proof of
    "never two holders" needs both to compute the same one. With the digest in
    the round, their messages are foreign to each other (dropped as
    ``wrong-round``): neither gets the other's grant, so neither holds.
    """
    canonical = json.dumps(sorted((name, float(t)) for name, t in roster.items()))
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


def alive_key(resource: str, round_id: str, digest: str, name: str, kind: str = ALIVE) -> str:
    """A robot's liveliness token of ``kind`` (``_admission.KINDS``) at ``resource``."""
    tail = "" if kind == ALIVE else f"/{kind}"
    return f"{_PREFIX}/{resource}/alive/{round_id}/{digest}/{name}{tail}"


@dataclass(frozen=True)
class RobotSpec:
    """One robot of a round: its party, the round's roster and how long it holds."""

    name: str
    party: Any
    resource: str
    round_id: str
    roster: Mapping[str, float]
    hold: float = 0.02
    crash_when_holding: bool = False
    #: the robot's key and trust map; ``None`` sends plain, unsigned JSON (insecure)
    signer: FleetSigner | None = None
    #: more Zenoh configuration for this robot's session (e.g. its user/password)
    zenoh: Mapping[str, Any] = field(default_factory=dict)


@dataclass
class _Record:
    started: float | None = None
    view_at: float | None = None
    entered: float | None = None
    exited: float | None = None
    crashed: bool = False
    lost: list[str] = field(default_factory=list)
    absent: list[str] = field(default_factory=list)
    foreign: list[str] = field(default_factory=list)
    final_view: tuple[str, ...] | None = None
    final_fallback: bool = False


class FleetRobot:
    """One robot's round over Zenoh: its ``QueueMember``, its session, its keys."""

    #: how long one admission query may take before the robot simply asks again
    query_timeout = 2.0
    #: how often an open robot asks who of its round is still here, DELETE or not
    #: (a DELETE sample is only a hint, see ``_on_alive``)
    presence_period = 0.5

    def __init__(self, spec: RobotSpec, session: zenoh.Session, *,
                 config: QueueConfig | None = None) -> None:
        self.spec = spec
        self._z = session
        self._lock = threading.RLock()
        self.digest = roster_digest(spec.roster)
        self.member = QueueMember(spec.party, me=spec.name, roster=spec.roster,
                                  round_id=f"{spec.round_id}#{self.digest}",
                                  config=config)
        self.record = _Record()
        self._suspect = False  # a token at the resource went away: look who is left
        self._checked = 0.0  # when we last looked (monotonic)
        self._missing: set[str] = set()  # roster members missing from the last answer
        self._early: deque[Any] = deque(maxlen=1024)  # messages before the round opened
        self._closed = False
        self.decision: Admission | None = None  # the last admission decision
        res = spec.resource
        self._subscribers = [
            session.declare_subscriber(to_key(res, spec.name), self._on_sample),
            session.declare_subscriber(all_key(res), self._on_sample),
            session.liveliness().declare_subscriber(f"{_PREFIX}/{res}/alive/**",
                                                    self._on_alive),
        ]
        # The token first: every admission query of ours is sent after it on the same
        # link, so the router has it in its table before it answers us (_admission).
        self._tokens: dict[str, Any] = {}
        self._declare(ALIVE)

    def _declare(self, kind: str) -> None:
        spec = self.spec
        self._tokens[kind] = self._z.liveliness().declare_token(
            alive_key(spec.resource, spec.round_id, self.digest, spec.name, kind))

    def _undeclare(self, kind: str) -> None:
        token = self._tokens.pop(kind, None)
        if token is not None:
            token.undeclare()

    # -- Zenoh callbacks ------------------------------------------------------------------

    def _on_sample(self, sample: Any) -> None:
        frame = bytes(sample.payload)
        signer = self.spec.signer
        message = decode_queue(frame) if signer is None else signer.open(frame)
        with self._lock:
            if self._closed or (message is not None and message.sender == self.spec.name):
                return  # our own broadcasts come back to us
            if message is None:  # undecodable, unsigned, unknown sender or bad signature
                reason = "malformed" if signer is None else "unauthenticated"
                self.member.dropped[reason] = self.member.dropped.get(reason, 0) + 1
                return
            if self.record.started is None:
                # not open yet (admission is a query away): keep it for the opening,
                # rather than make the sender wait for its re-send
                self._early.append(message)
                return
            self._publish(self.member.receive(message, time.monotonic()))

    def _on_alive(self, sample: Any) -> None:
        """A token at our resource went away: check who of our round is still here.

        The key a DELETE sample names is not trusted: with many sessions behind
        one router, Zenoh (1.10) has been seen to name another session's token
        when one is undeclared (a leaving robot's token reported as a live
        peer's), which would read as a death and break crash-stop. So a DELETE
        only makes the next ``tick`` ask the router (a liveliness query, whose
        answer names the tokens its table holds), and the members missing
        from that answer are the dead.
        """
        if sample.kind == zenoh.SampleKind.DELETE:
            self._suspect = True

    # -- driving --------------------------------------------------------------------------

    def ask(self) -> Any:
        """Send the admission query; ``start(asked)`` reads its answer.

        Separate so that a host can have every waiting robot's query in flight
        at once, instead of one round trip after the other.
        """
        return self._z.liveliness().get(f"{_PREFIX}/{self.spec.resource}/alive/**",
                                        timeout=self.query_timeout)

    def snapshot(self, asked: Any = None) -> list[Token] | None:
        """Every token at our resource, as our router has them now; ``None`` if unsure.

        A liveliness query (not the subscription): its answer reflects the
        router's table after our own last token change reached it.
        """
        tokens = []
        for reply in self.ask() if asked is None else asked:
            if reply.ok is None:
                return None  # a timeout or an error: decide on the next look
            token = parse_token(str(reply.ok.key_expr).split("/alive/", 1)[-1])
            if token is not None:
                tokens.append(token)
        spec = self.spec
        if Token(spec.round_id, self.digest, spec.name) not in tokens:
            # Our own token was declared before this query on the same link, so an
            # answer without it is incomplete (or the assumption of _admission fails
            # here): never decide on it.
            return None
        return tokens

    def start(self, asked: Any = None) -> bool:
        """Look once (``snapshot``) and open the round if admission allows; ``True`` if open.

        A robot that may not open yet changes its ``yield``/``open`` tokens as
        ``_admission.decide`` says and looks again on its next call. A member
        that never showed up is not declared dead: it may be alive and slow,
        and treating it as dead could let two robots hold.
        """
        if self.record.started is not None:
            return True
        tokens = self.snapshot(asked)  # outside the lock: callbacks never wait on the network
        with self._lock:
            if self._closed or tokens is None:
                return False
            spec = self.spec
            decision = decide(spec.name, spec.round_id, self.digest, spec.roster,
                              self._tokens, tokens)
            self.decision = decision
            for name in {t.name for t in tokens if t.round_id == spec.round_id
                         and t.digest != self.digest and t.name != spec.name}:
                if name not in self.record.foreign:
                    self.record.foreign.append(name)
            for kind in decision.undeclare:
                self._undeclare(kind)
            for kind in decision.declare:
                self._declare(kind)
            if not decision.open:
                return False
            now = time.monotonic()
            self.record.started = now
            out = self.member.start(now)
            # A member missing from the answer may be dead (a joining robot may open
            # after it died): the next ticks check (``_drop_missing``).
            self._suspect = True
            while self._early:
                out += self.member.receive(self._early.popleft(), now)
            self._publish(out)
            return True

    def give_up(self) -> None:
        """The round did not open in time: record who was in the way, and leave."""
        with self._lock:
            if self.record.started is None:
                blocking = self.decision.blocking if self.decision is not None else ()
                self.record.absent = sorted(blocking) or sorted(
                    set(self.spec.roster) - {self.spec.name})
        self.close()

    def _drop_missing(self, tokens: list[Token], now: float) -> list[Any]:
        """``peer_lost`` for every roster member missing from two answers in a row.

        A dead robot's tokens never come back (crash-stop), so asking twice
        costs one tick of delay and guards against one incomplete answer.
        """
        spec = self.spec
        here = {t.name for t in tokens
                if (t.round_id, t.digest, t.kind) == (spec.round_id, self.digest, ALIVE)}
        missing = set(spec.roster) - here - {spec.name} - self.member.dead
        confirmed, self._missing = missing & self._missing, missing - self._missing
        if self._missing:
            self._suspect = True  # look again on the next tick
        out: list[Any] = []
        for name in sorted(confirmed):
            self.record.lost.append(name)
            out += self.member.peer_lost(name, now)
        return out

    def tick(self) -> None:
        tokens = None
        started = self.record.started
        if started is not None and not self._closed and (
                self._suspect or time.monotonic() - self._checked >= self.presence_period):
            self._suspect = False
            self._checked = time.monotonic()
            tokens = self.snapshot()  # outside the lock, as in start()
            if tokens is None:
                self._suspect = True  # no answer: ask again on the next tick
        with self._lock:
            if self._closed or self.record.started is None:
                return
            now = time.monotonic()
            if tokens is not None:
                self._publish(self._drop_missing(tokens, now))
            if self.member.holding and self.record.entered is not None \
                    and now >= self.record.entered + self.spec.hold:
                self.record.exited = now
                self._publish(self.member.release(now))
            self._publish(self.member.tick(now))

    @property
    def done(self) -> bool:
        """Served (or crashed) and every live peer released: nothing more to say.

        The order the robot completed its round with is kept (``final_view``):
        peers leave once they are done too, and a departure after the round is
        over must not read as a death that changes the round's order.
        """
        with self._lock:
            m = self.member
            if self._closed or self.record.absent:
                return True
            complete = m.served and all(p in m.released for p in m.live if p != m.me)
            if complete and self.record.final_view is None:
                self.record.final_view = m.view
                self.record.final_fallback = m.fallback
            return complete

    def _publish(self, out: Sequence[Any]) -> None:
        member = self.member
        if member.view is not None and self.record.view_at is None:
            self.record.view_at = time.monotonic()
        if member.holding and self.record.entered is None:
            self.record.entered = time.monotonic()
            if self.spec.crash_when_holding:
                self.close(crash=True)
                return
        for message in out:
            key = all_key(self.spec.resource) if message.receiver == BROADCAST \
                else to_key(self.spec.resource, message.receiver)
            signer = self.spec.signer
            frame = encode_queue(message) if signer is None else signer.seal(message)
            self._z.put(key, frame, **_PUT)

    def close(self, *, crash: bool = False) -> None:
        """Leave: undeclare everything (a crash just stops answering and drops the session)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self.record.crashed = crash
        if not crash:
            for subscriber in self._subscribers:
                subscriber.undeclare()
            for kind in list(self._tokens):
                self._undeclare(kind)

    def result(self) -> dict[str, Any]:
        m = self.member
        r = self.record
        view = r.final_view if r.final_view is not None else m.view
        fallback = r.final_fallback if r.final_view is not None else m.fallback
        return {
            "name": self.spec.name, "resource": self.spec.resource, "round": self.spec.round_id,
            "view": list(view) if view is not None else None, "fallback": fallback,
            "started": r.started, "view_at": r.view_at, "entered": r.entered,
            "exited": r.exited, "crashed": r.crashed, "served": m.served,
            "dropped": dict(m.dropped), "lost": list(r.lost), "absent": list(r.absent),
            "foreign": list(r.foreign),
        }


class FleetHost:
    """Several robots in one process, each with its own Zenoh client session."""

    def __init__(self, specs: Sequence[RobotSpec], connect: Sequence[str], *,
                 lease_ms: int = 1000, config: QueueConfig | None = None,
                 zenoh_options: Mapping[str, Any] | None = None, linger: float = 0.5) -> None:
        self._linger = linger
        self._config = config or QueueConfig(retransmit=0.1, pair_timeout=5.0)
        self._sessions: list[zenoh.Session] = []
        self.robots: list[FleetRobot] = []
        try:
            for spec in specs:
                options = {**(zenoh_options or {}), **spec.zenoh}
                session = zenoh.open(client_config(connect, lease_ms=lease_ms,
                                                   zenoh_options=options))
                self._sessions.append(session)
                self.robots.append(FleetRobot(spec, session, config=self._config))
        except BaseException:
            self.close()
            raise

    def run(self, *, timeout: float, present_timeout: float | None = None) -> list[dict[str, Any]]:
        """Run every robot's round to its end, or until ``timeout`` seconds have passed.

        Each robot's round opens as soon as admission allows (its roster is
        present and no other group at its resource is in the way); a robot
        still waiting after
        ``present_timeout`` (default: half of ``timeout``) does not take part
        and leaves.
        A robot leaves (undeclares its token) a short linger after its round is
        complete, which is what lets the next round at its resource open.
        """
        now = time.monotonic()
        deadline = now + timeout
        present_by = now + (timeout / 2 if present_timeout is None else present_timeout)
        period = self._config.retransmit / 2
        started: set[int] = set()
        finished: set[int] = set()
        complete_at: dict[int, float] = {}
        while time.monotonic() < deadline and len(finished) < len(self.robots):
            now = time.monotonic()
            asked = {index: robot.ask() for index, robot in enumerate(self.robots)
                     if index not in started and index not in finished}
            for index, robot in enumerate(self.robots):
                if index in finished:
                    continue
                if index not in started:
                    if robot.start(asked[index]):
                        started.add(index)
                    elif now >= present_by:
                        robot.give_up()  # records who was in the way, and leaves
                        finished.add(index)
                    continue
                robot.tick()
                if robot.record.crashed:
                    self._close_session(index)  # the crash: the router drops its token
                    finished.add(index)
                elif robot.done:
                    # Linger a moment, still ticking: a peer may not have our RELEASE
                    # yet, and leaving before it has would look like a death to it.
                    complete_at.setdefault(index, now)
                    if now >= complete_at[index] + self._linger:
                        robot.close()
                        finished.add(index)
            time.sleep(period)
        return [robot.result() for robot in self.robots]

    def _close_session(self, index: int) -> None:
        session = self._sessions[index]
        if session is not None:
            session.close()
            self._sessions[index] = None  # type: ignore[call-overload]

    def close(self) -> None:
        for robot in self.robots:
            robot.close()
        for session in self._sessions:
            if session is not None:
                session.close()
        self._sessions = []
