"""A thin Eclipse Zenoh adapter that runs :class:`Session` state machines peer to peer.

Everything that decides anything lives in the pure session layer; this module
only moves bytes and time. Every session is touched under one lock: a Zenoh
callback (a message, a liveliness change) feeds its event to the session right
away, with ``time.monotonic()`` as ``now``, and publishes what the session
returns, so a turn costs no thread hand-over; a timer thread sleeps until the
earliest :meth:`Session.next_deadline` and ticks. Results reach blocked
:meth:`ZenohTransport.negotiate` callers through events and
:meth:`ZenohTransport.serve` callbacks through a second thread, so a slow
callback never delays a negotiation.

Key expressions (``<name>`` and ``<session>`` are restricted to
``[A-Za-z0-9_.-]``, see ``valid_name``):

* ``robethichor/agents/<name>/hello`` — an initiator's HELLO to agent ``name``;
* ``robethichor/neg/<session>/<name>`` — every other message of one session to
  agent ``name``; each agent subscribes to ``robethichor/neg/*/<its name>``;
* ``robethichor/alive/<name>`` — a liveliness token per agent. With a short
  link lease (1 s by default) a crashed, frozen or cut-off peer's token
  disappears within about a second and its sessions end with the fallback.

At most one session per peer runs at a time: ``negotiate`` with a peer that is
already negotiating with us joins that session, and two HELLOs that cross are
resolved by keeping the session the smaller agent name initiated. Ended
session ids are remembered, so a late HELLO never opens a second session (with
a second, possibly different decision) for the same negotiation.

Security: by default the endpoints are plain TCP; see ``docs/zenoh-security.md``
for TLS and user/password authentication (pass the extra keys as
``zenoh_options``). Nothing is logged but session ids, agent names, counts and
outcomes.
"""

from __future__ import annotations

import json
import logging
import queue
import secrets
import threading
import time
import uuid
from collections import OrderedDict
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import zenoh

from robethichor._errors import RuntimeFailure
from robethichor.transport._session import Session, SessionConfig, SessionResult, SessionRole
from robethichor.transport._wire import (
    DropReason,
    Envelope,
    WireKind,
    decode,
    encode,
    valid_name,
)

__all__ = ["Provider", "ZenohTransport", "zenoh_config"]

_log = logging.getLogger(__name__)

#: Given the name of a peer that asks to negotiate, the responder's
#: ``(party, strategy, arrival_time)``, or ``None`` to refuse.
Provider = Callable[[str], "tuple[Any, Any, float] | None"]

_PREFIX = "robethichor"
_CLOSED_MEMORY = 10_000
#: How long an ended session keeps answering repeats (a few peer retransmissions).
_LINGER = 2.0
#: Largest message Zenoh reassembles for us (a memory bound against a hostile peer).
_MAX_ZENOH_MESSAGE = 1 << 20
#: How every message is sent. BLOCK rather than the default DROP: a turn is worth
#: a short wait for queue space rather than a silent drop and a re-send one
#: retransmission period later; the queue only stays full on a dead link, which
#: the lease closes within about a second. Express: no batching delay.
_PUT_OPTIONS: dict[str, Any] = {
    "priority": zenoh.Priority.INTERACTIVE_HIGH,
    "congestion_control": zenoh.CongestionControl.BLOCK,
    "express": True,
}
#: HELLOs (distinct sessions) kept per peer while a session with it is still running.
_MAX_DEFERRED = 4


def hello_key(agent: str) -> str:
    return f"{_PREFIX}/agents/{agent}/hello"


def session_key(session_id: str, agent: str) -> str:
    return f"{_PREFIX}/neg/{session_id}/{agent}"


def alive_key(agent: str) -> str:
    return f"{_PREFIX}/alive/{agent}"


def zenoh_config(
    *,
    listen: Iterable[str] = (),
    connect: Iterable[str] = (),
    multicast_scouting: bool = False,
    lease_ms: int = 1000,
    keep_alive: int = 4,
    zenoh_options: Mapping[str, Any] | None = None,
) -> zenoh.Config:
    """A peer-mode Zenoh configuration from explicit endpoints.

    Multicast scouting is off unless asked for: agents find each other through
    the endpoints they are given, not by broadcasting on every network they
    join. ``lease_ms`` is the link lease (``transport/link/tx/lease``) and
    ``keep_alive`` the keep-alives per lease: a peer that stops answering is
    declared gone after one lease. Zenoh's reassembly limit
    (``transport/link/rx/max_message_size``) is lowered to 1 MiB.
    ``zenoh_options`` maps more configuration paths (e.g.
    ``"transport/link/tls/root_ca_certificate"``) to JSON values; they are
    applied last, so they can override any of the above.
    """
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps("peer"))
    config.insert_json5("listen/endpoints", json.dumps(list(listen)))
    config.insert_json5("connect/endpoints", json.dumps(list(connect)))
    config.insert_json5("scouting/multicast/enabled", json.dumps(bool(multicast_scouting)))
    config.insert_json5("transport/link/tx/lease", json.dumps(int(lease_ms)))
    config.insert_json5("transport/link/tx/keep_alive", json.dumps(int(keep_alive)))
    # Zenoh would reassemble messages of up to 1 GiB before we see them; no
    # session message comes near 1 MiB (the session layer caps them at 64 KiB).
    config.insert_json5("transport/link/rx/max_message_size", json.dumps(_MAX_ZENOH_MESSAGE))
    for path, value in (zenoh_options or {}).items():
        config.insert_json5(path, json.dumps(value))
    return config


@dataclass
class _Waiter:
    """A blocked ``negotiate`` call: its inputs (used if its session is replaced) and result."""

    peer: str
    party: Any
    strategy: Any
    arrival: float
    config: SessionConfig
    done: threading.Event
    result: SessionResult | None = None


class ZenohTransport:
    """An agent's negotiation endpoint on a Zenoh network. Use :meth:`open`.

    Thread-safe: ``negotiate`` may be called from several threads; each call
    blocks until its session ends (bounded by its timeout).
    """

    def __init__(self, *, name: str, session: zenoh.Session, config: SessionConfig) -> None:
        self._name = name
        self._z = session
        self._config = config
        self._responder_config = config
        self._cond = threading.Condition(threading.RLock())
        # Running sessions, and ended ones still answering repeats (in end order,
        # so the first one is the next to forget).
        self._sessions: dict[str, Session] = {}
        self._ended: OrderedDict[str, tuple[Session, float]] = OrderedDict()
        self._closed: OrderedDict[str, None] = OrderedDict()
        self._waiters: dict[str, list[_Waiter]] = {}
        self._deferred: dict[str, list[Envelope]] = {}
        self._publishers: dict[str, Any] = {}
        self._timer_at: float | None = None
        self._rearm = False
        self._alive: set[str] = set()
        self._alive_cond = threading.Condition()
        self._dropped: dict[str, int] = {reason.value: 0 for reason in DropReason}
        self._dropped.update({"refused": 0, "busy": 0})
        self._provider: Provider | None = None
        self._on_result: Callable[[SessionResult], None] | None = None
        self._results: queue.Queue[SessionResult | None] = queue.Queue()
        self._lock = threading.Lock()
        self._stopping = False
        self._subscribers: list[Any] = []
        self._token: Any = None
        self._driver = threading.Thread(target=self._run, name=f"robethichor-timer-{name}",
                                        daemon=True)
        self._notifier = threading.Thread(target=self._notify_results,
                                          name=f"robethichor-results-{name}", daemon=True)

    @classmethod
    def open(
        cls,
        *,
        name: str,
        listen: Iterable[str] = (),
        connect: Iterable[str] = (),
        config: SessionConfig | None = None,
        lease: float = 1.0,
        multicast_scouting: bool = False,
        zenoh_options: Mapping[str, Any] | None = None,
    ) -> ZenohTransport:
        """Open a peer-mode Zenoh session for agent ``name`` and start the driver.

        ``listen``/``connect`` are Zenoh endpoints (``tcp/127.0.0.1:7447``,
        ``tls/host:port``); ``config`` is the default session timing; ``lease``
        (seconds) how fast a silent peer is declared gone.
        """
        if not valid_name(name):
            raise ValueError(f"agent name must match [A-Za-z0-9_.-]{{1,64}}, got {name!r}")
        zconfig = zenoh_config(
            listen=listen, connect=connect, multicast_scouting=multicast_scouting,
            lease_ms=max(1, round(lease * 1000)), zenoh_options=zenoh_options,
        )
        try:
            zsession = zenoh.open(zconfig)
        except zenoh.ZError as error:
            raise RuntimeFailure(f"cannot open the Zenoh session for {name!r}: {error}") from error
        transport = cls(name=name, session=zsession, config=config or SessionConfig())
        transport._start()
        return transport

    def _start(self) -> None:
        z = self._z
        me = self._name
        put = self._event
        # Subscribers before the liveliness token: a peer that sees our token can
        # rely on our subscriptions being declared (they travel in that order).
        self._subscribers.append(z.declare_subscriber(
            hello_key(me), lambda s: put(("hello", bytes(s.payload.to_bytes())))
        ))
        self._subscribers.append(z.declare_subscriber(
            session_key("*", me),
            lambda s: put(("data", str(s.key_expr), bytes(s.payload.to_bytes()))),
        ))
        self._subscribers.append(z.liveliness().declare_subscriber(
            alive_key("*"), self._on_liveliness, history=True
        ))
        self._token = z.liveliness().declare_token(alive_key(me))
        self._driver.start()
        self._notifier.start()

    # -- public API -------------------------------------------------------------------

    @property
    def name(self) -> str:
        return self._name

    @property
    def dropped(self) -> dict[str, int]:
        """Messages dropped before reaching a session (unknown session, bad HELLO, ...)."""
        with self._lock:
            return dict(self._dropped)

    def alive_peers(self) -> set[str]:
        """Agents whose liveliness token this transport currently sees."""
        with self._alive_cond:
            return set(self._alive)

    def wait_for_peer(self, peer: str, *, timeout: float) -> bool:
        """Block until ``peer``'s liveliness token is seen, at most ``timeout`` seconds."""
        with self._alive_cond:
            return self._alive_cond.wait_for(lambda: peer in self._alive, timeout=timeout)

    def negotiate(
        self,
        peer: str,
        *,
        party: Any,
        strategy: Any = None,
        arrival_time: float,
        timeout: float = 10.0,
        turn_timeout: float | None = None,
    ) -> SessionResult:
        """Negotiate with ``peer`` as initiator; blocks until the session ends.

        Ends within ``timeout`` seconds (plus scheduling slack) with the
        agreement or the first-come-first-served fallback; never raises on a
        network fault. ``arrival_time`` is when this robot reached the
        contended resource (wall-clock seconds; both sides compare the two).
        If a session with ``peer`` is already running, this call joins it.
        """
        if not valid_name(peer) or peer == self._name:
            raise ValueError(f"not a valid peer name: {peer!r}")
        if self._stopping:
            raise RuntimeFailure("the transport is closed")
        cfg = self._config
        turn = turn_timeout if turn_timeout is not None else min(cfg.turn_timeout, timeout)
        config = SessionConfig(
            turn_timeout=turn, overall_timeout=timeout,
            retransmit=min(cfg.retransmit, turn / 4), max_envelope_bytes=cfg.max_envelope_bytes,
        )
        waiter = _Waiter(peer, party, strategy, float(arrival_time), config, threading.Event())
        self._event(("negotiate", waiter))
        if not waiter.done.wait(timeout + 5.0):
            raise RuntimeFailure(f"the negotiation with {peer!r} did not end in time")
        if waiter.result is None:
            raise RuntimeFailure(f"the transport closed during the negotiation with {peer!r}")
        return waiter.result

    def serve(
        self,
        provider: Provider,
        *,
        on_result: Callable[[SessionResult], None] | None = None,
        config: SessionConfig | None = None,
    ) -> None:
        """Answer HELLOs from now on: ``provider(peer)`` supplies our side or refuses.

        The provider runs on the driver thread and must return quickly (the
        agent keeps its graded set ready; nothing is derived per offer).
        ``on_result`` receives every responder-side result, on another thread;
        ``config`` is the responder sessions' timing (default: the transport's).
        """
        self._provider = provider
        self._on_result = on_result
        if config is not None:
            self._responder_config = config

    def close(self) -> None:
        """Stop the threads and close the Zenoh session (running sessions are abandoned)."""
        if self._stopping:
            return
        with self._cond:
            self._stopping = True
            self._cond.notify_all()
            for waiters in self._waiters.values():
                for waiter in waiters:
                    waiter.done.set()  # no result: negotiate() raises RuntimeFailure
            self._waiters.clear()
        self._driver.join(timeout=5.0)
        self._results.put(None)
        self._notifier.join(timeout=5.0)
        try:
            if self._token is not None:
                self._token.undeclare()
            for entity in [*self._subscribers, *self._publishers.values()]:
                entity.undeclare()
        except zenoh.ZError:
            pass
        self._publishers.clear()
        self._z.close()

    def __enter__(self) -> ZenohTransport:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    def publish_raw(self, key: str, data: bytes) -> None:
        """Put raw bytes on ``key`` (tests and diagnostics: inject what a bad peer would)."""
        self._z.put(key, data)

    # -- Zenoh callbacks (Zenoh threads) -----------------------------------------------

    def _on_liveliness(self, sample: Any) -> None:
        agent = str(sample.key_expr).rsplit("/", 1)[-1]
        alive = sample.kind == zenoh.SampleKind.PUT
        with self._alive_cond:
            if alive:
                self._alive.add(agent)
            else:
                self._alive.discard(agent)
            self._alive_cond.notify_all()
        if not alive:
            self._event(("lost", agent))

    # -- driver thread ----------------------------------------------------------------

    def _event(self, item: tuple[Any, ...]) -> None:
        """Feed one event to the sessions now (on the caller's thread), then re-arm the timer."""
        with self._cond:
            if self._stopping:
                if item[0] == "negotiate":
                    item[1].done.set()  # no result: negotiate() raises RuntimeFailure
                return
            try:
                self._handle(item, time.monotonic())
            except Exception:  # never let one bad event stop every negotiation
                _log.exception("robethichor transport %s: event failed", self._name)
            # Wake the timer only if a session it handled now needs a tick
            # earlier than the timer planned (``_emit`` checks): most turns push
            # deadlines later, and a needless wake-up costs a context switch and
            # the GIL on every message.
            if self._rearm:
                self._rearm = False
                self._cond.notify()

    def _run(self) -> None:
        """The timer thread: sleep until the earliest deadline, tick, repeat."""
        with self._cond:
            while not self._stopping:
                self._rearm = False
                self._timer_at = self._earliest()
                wait = None if self._timer_at is None else max(
                    0.0, self._timer_at - time.monotonic())
                self._cond.wait(wait)
                if self._stopping:
                    return
                try:
                    self._tick_all(time.monotonic())
                except Exception:
                    _log.exception("robethichor transport %s: tick failed", self._name)

    def _earliest(self) -> float | None:
        """The earliest moment a session (or a lingering one) needs a tick."""
        deadlines = [d for s in self._sessions.values() if (d := s.next_deadline()) is not None]
        if self._ended:
            deadlines.append(next(iter(self._ended.values()))[1])
        return min(deadlines) if deadlines else None

    def _handle(self, item: tuple[Any, ...], now: float) -> None:
        kind = item[0]
        if kind == "data":
            self._on_data(item[1], item[2], now)
        elif kind == "hello":
            self._on_hello(item[1], now)
        elif kind == "lost":
            for session in list(self._sessions.values()):
                if session.peer == item[1] and not session.finished:
                    self._emit(session, session.peer_lost(now), now)
        elif kind == "negotiate":
            self._start_negotiation(item[1], now)

    def _count(self, reason: str) -> None:
        with self._lock:
            self._dropped[reason] += 1

    def _running_with(self, peer: str) -> Session | None:
        for session in self._sessions.values():
            if session.peer == peer and not session.finished:
                return session
        return None

    def _start_negotiation(self, waiter: _Waiter, now: float) -> None:
        running = self._running_with(waiter.peer)
        if running is not None:
            self._waiters.setdefault(running.session_id, []).append(waiter)
            return
        sid = uuid.uuid4().hex
        session = Session.initiator(
            me=self._name, peer=waiter.peer, session_id=sid, party=waiter.party,
            strategy=waiter.strategy, arrival_time=waiter.arrival, nonce=secrets.token_bytes(32),
            config=waiter.config,
        )
        self._sessions[sid] = session
        self._waiters[sid] = [waiter]
        self._emit(session, session.start(now), now)

    def _on_hello(self, data: bytes, now: float) -> None:
        env = decode(data, max_size=self._config.max_envelope_bytes)
        if isinstance(env, DropReason):
            self._count(env.value)
            return
        if env.kind is not WireKind.HELLO or env.receiver != self._name:
            self._count(DropReason.THIRD_PARTY.value if env.receiver != self._name
                        else DropReason.OUT_OF_TURN.value)
            return
        self._on_hello_env(env, now)

    def _on_hello_env(self, env: Envelope, now: float) -> None:
        session = self._lookup(env.session)
        if session is not None:
            self._emit(session, session.receive(env, now), now)
            return
        if env.session in self._closed:
            self._count(DropReason.LATE.value)
            return
        if env.sender == self._name or "c" not in env.payload:
            self._count(DropReason.BAD_HANDSHAKE.value)
            return
        inputs = self._replace_crossed(env)
        if inputs is None:
            return
        party, strategy, arrival, config, waiters = inputs
        session = Session.responder(
            me=self._name, peer=env.sender, session_id=env.session, party=party,
            strategy=strategy, arrival_time=arrival, nonce=secrets.token_bytes(32), config=config,
        )
        self._sessions[env.session] = session
        self._waiters[env.session] = waiters
        out = session.start(now) + session.receive(env, now)
        self._emit(session, out, now)

    def _replace_crossed(
        self, hello: Envelope
    ) -> tuple[Any, Any, float, SessionConfig, list] | None:
        """Our side for a new responder session with the HELLO's sender, or None for now.

        With a session already running with that peer:

        * both sides initiated at once (ours is an unanswered HELLO): the session
          the smaller name initiated is the one both keep. If that is the
          peer's, ours is forgotten and its callers join the new one; if it is
          ours, the peer's HELLO is ignored (the peer drops its session).
        * otherwise the peer has ended its side of the running session (its
          transport runs one session per peer) and its last message is still on
          the way, e.g. the QUIT behind this HELLO: the HELLO is kept and
          answered as soon as the running session ends.
        """
        peer = hello.sender
        running = self._running_with(peer)
        if running is not None:
            crossed = running.role is SessionRole.INITIATOR and not running.handshake_complete
            if not crossed:
                waiting = self._deferred.setdefault(peer, [])
                if len(waiting) < _MAX_DEFERRED and all(h.session != hello.session
                                                        for h in waiting):
                    waiting.append(hello)
                else:
                    self._count("busy")
                return None
            if not peer < self._name:
                self._count("busy")
                return None
            sid = running.session_id
            waiters = self._waiters.pop(sid, [])
            del self._sessions[sid]
            self._forget(sid, peer)
            first = waiters[0]
            return first.party, first.strategy, first.arrival, first.config, waiters
        provider = self._provider
        if provider is None:
            self._count("refused")
            return None
        try:
            answer = provider(peer)
        except Exception:
            _log.exception("robethichor transport %s: provider failed", self._name)
            answer = None
        if answer is None:
            self._count("refused")
            return None
        party, strategy, arrival = answer
        return party, strategy, float(arrival), self._responder_config, []

    def _on_data(self, key: str, data: bytes, now: float) -> None:
        parts = key.split("/")
        sid = parts[2] if len(parts) == 4 else ""
        session = self._lookup(sid)
        if session is None:
            self._count(
                DropReason.LATE.value if sid in self._closed else DropReason.WRONG_SESSION.value
            )
            return
        env = decode(data, max_size=self._config.max_envelope_bytes)
        if isinstance(env, DropReason):
            out = session.receive_data(data, now)  # counts the reason in the session
        else:
            # A body naming another session than its key is counted as such there.
            out = session.receive(env, now)
        self._emit(session, out, now)

    def _tick_all(self, now: float) -> None:
        for session in list(self._sessions.values()):
            deadline = session.next_deadline()
            if deadline is not None and deadline <= now:
                self._emit(session, session.tick(now), now)
        while self._ended and next(iter(self._ended.values()))[1] <= now:
            sid, (session, _) = self._ended.popitem(last=False)
            self._forget(sid, session.peer)

    def _lookup(self, sid: str) -> Session | None:
        session = self._sessions.get(sid)
        if session is None and sid in self._ended:
            session = self._ended[sid][0]
        return session

    def _forget(self, sid: str, peer: str) -> None:
        """Drop a session for good: its publisher goes, its id is remembered as closed."""
        publisher = self._publishers.pop(session_key(sid, peer), None)
        if publisher is not None:
            try:
                publisher.undeclare()
            except zenoh.ZError:
                pass
        self._remember_closed(sid)

    def _remember_closed(self, sid: str) -> None:
        self._closed[sid] = None
        while len(self._closed) > _CLOSED_MEMORY:
            self._closed.popitem(last=False)

    def _emit(self, session: Session, out: list[Envelope], now: float) -> None:
        for env in out:
            try:
                if env.kind is WireKind.HELLO and session.role is SessionRole.INITIATOR:
                    self._z.put(hello_key(env.receiver), encode(env), **_PUT_OPTIONS)
                    continue
                key = session_key(env.session, env.receiver)
                publisher = self._publishers.get(key)
                if publisher is None:
                    # One declared publisher per session: a put through it costs
                    # about half of a put by key, on every turn.
                    publisher = self._publishers[key] = self._z.declare_publisher(
                        key, **_PUT_OPTIONS)
                publisher.put(encode(env))
            except zenoh.ZError:
                pass  # the session re-sends; a closed network ends in the fallback
        self._wake_by(session.next_deadline())
        result = session.result
        sid = session.session_id
        if result is not None and self._sessions.get(sid) is session:
            # Stay reachable for a while to re-send our ACCEPT or QUIT if it was lost.
            del self._sessions[sid]
            self._ended[sid] = (session, now + _LINGER)
            self._wake_by(now + _LINGER)
            for waiter in self._waiters.pop(sid, []):
                waiter.result = result
                waiter.done.set()
            if session.role is SessionRole.RESPONDER:
                self._results.put(result)
            for hello in self._deferred.pop(session.peer, []):
                self._on_hello_env(hello, now)
            _log.debug("robethichor session %s with %s ended: %s/%s", sid, result.peer,
                       result.reason, result.decision)

    def _wake_by(self, deadline: float | None) -> None:
        """Note that the timer must wake at ``deadline`` if it planned to sleep longer."""
        if deadline is not None and (self._timer_at is None or deadline < self._timer_at):
            self._rearm = True

    def _notify_results(self) -> None:
        while True:
            result = self._results.get()
            if result is None:
                return
            callback = self._on_result
            if callback is not None:
                try:
                    callback(result)
                except Exception:
                    _log.exception("robethichor transport %s: result callback failed",
                                   self._name)

